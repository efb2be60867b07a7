"""The compiled wheel-rail law and coupling (pipeline.mbs.wheel_rail_compiled) against
their numpy references (WheelRailContact.evaluate, TrackCoupling.force / .jacobian,
the vehicle coupling's bump stops).

The compiled code repeats the references' arithmetic in the same order, so forces agree
to rounding: the tolerance 1e-9 relative (to the largest value of the quantity) leaves
three orders of magnitude (measured: <= 3e-13). The Jacobians are central differences
of the two, amplified rounding of 1e-16 / 1e-7 relative: tolerance 1e-8.
"""

import numpy as np
import pytest

exu = pytest.importorskip("exudyn")

from pipeline.config import load_config  # noqa: E402
from pipeline.contact.profiles import s1002  # noqa: E402
from pipeline.mbs.irregularities import track_irregularity  # noqa: E402
from pipeline.mbs.passage import _extended_layout, simulate_passage  # noqa: E402
from pipeline.mbs.track_coupling import NoWheelRailForces, attach_flexible_track  # noqa: E402
from pipeline.mbs.vehicle_model import (P_WHEELSET, WHEELSET_REF_ANGLES, WheelsetState,  # noqa: E402
                                        build_vehicle_model, rotxyz_matrix)
from pipeline.mbs.wheel_rail import RouteFrame, WheelRailContact, build_contact_tables  # noqa: E402
from pipeline.mbs.wheel_rail_compiled import CompiledTrackCoupling, CompiledWheelRail  # noqa: E402
from pipeline.track.model import route_track_model  # noqa: E402
from pipeline.track.turnout import build_turnout  # noqa: E402
from pipeline.vehicle import manchester_passenger  # noqa: E402

REL = 1e-9


@pytest.fixture(scope="module")
def setting():
    """Default config and vehicle, the layout lengthened for the passage, the diverging
    route's tables at test resolution (121 lateral positions, stations 1 m apart)."""
    cfg = load_config()
    veh = manchester_passenger()
    half = veh.geometry.bogie_semi_spacing_m + veh.geometry.semi_wheelbase_m
    cfg, layout, _ = _extended_layout(cfg, build_turnout(cfg), 2 * half + 3.0)
    tables = build_contact_tables(s1002(), layout, "diverging", n_y=121, station_step_m=1.0)
    return cfg, layout, veh, tables, half


def _frame(layout, direction, s0):
    r = layout.routes[layout.routes.route == "diverging"]
    return RouteFrame.from_plan(r.s_m.to_numpy(), r.x_m.to_numpy(), r.y_m.to_numpy(),
                                r.heading_rad.to_numpy(), direction, s0)


def _assert_same_forces(ref, got):
    """Each output (force, moment, rail forces) within REL of the largest |value| of it."""
    for a, b, name in zip(ref, got, ("force", "moment", "rail_fz", "rail_fy", "s")):
        scale = max(np.abs(a).max(), 1e-300)
        assert np.abs(a - b).max() <= REL * scale, (name, np.abs(a - b).max() / scale)


def test_compiled_law_equals_reference_over_switch_panel_passage(setting):
    """Reference: WheelRailContact.evaluate. A compiled passage of 0.25 s from the leading
    axle 1 m past the toe (the load transfer to the switch rail, flange contact) records
    the wheelset states and rail displacements; both laws evaluate the same states."""
    cfg, layout, veh, tables, half = setting
    res = simulate_passage(cfg, layout, veh, tables, t_step_s=1e-3, t_end_s=0.25,
                           s_start_m=1.0 - half, record_every=1)
    st = res.wheelset_states
    nt, nw = st["q"].shape[:2]
    frame = _frame(layout, 1, 1.0 - half)
    law = WheelRailContact(tables, frame, friction=cfg.scenario.friction,
                           shear_modulus_Pa=cfg.track.rail_material.shear_modulus_Pa,
                           poisson=cfg.track.rail_material.poisson)
    model = build_vehicle_model(veh, NoWheelRailForces(), speed_mps=cfg.scenario.speed_mps)
    states = model.coupling.wheelset_state(0.0, st["q"].reshape(-1, 6), st["v"].reshape(-1, 6))
    rz, ry = st["rail_z_m"].reshape(-1, 2, 2), st["rail_y_m"].reshape(-1, 2, 2)
    ref = law.evaluate(states, rz, ry, details=True)
    _assert_same_forces(ref[:5], CompiledWheelRail(law).evaluate(states, rz, ry))
    info = ref[5]
    on = info["active"]
    # the stretch exercises the switch rail, flange contact and two-point contact
    assert (on & (info["part"] == 1) & info["in_switch"][..., None]).any()
    assert (on & (info["contact_angle_rad"] > 0.35)).any()
    assert (on.sum(axis=2) >= 2).any()
    # the switch rail moving on its own (two-beam track): part-1 inputs displaced by
    # +-0.2 mm; both laws the same, per-part rail forces summing to the per-wheel ones
    rng = np.random.default_rng(3)
    rz2, ry2 = rz.copy(), ry.copy()
    rz2[..., 1] += rng.normal(0, 2e-4, rz2.shape[:2])
    ry2[..., 1] += rng.normal(0, 2e-4, ry2.shape[:2])
    ref2 = law.evaluate(states, rz2, ry2)
    _assert_same_forces(ref2, CompiledWheelRail(law).evaluate(states, rz2, ry2))
    assert ref2[2].shape == (nt * nw, 2, 2)
    assert np.abs(ref2[0] - ref[0]).max() > 1e2            # part 1 does carry load
    tot = law.evaluate(states, rz2.mean(axis=2), ry2.mean(axis=2))
    assert tot[2].shape == (nt * nw, 2)
    assert nt >= 250 and nw == 4


def test_switch_rail_part_shift_against_table_geometry(setting):
    """Reference: the contact table's own rigid-profile geometry. For a wheel whose
    contacts all lie on the switch rail (part 1), moving part 1 alone (the law's
    first-order normal projection, `part_gap_shift`) must change the wheel's forces as
    moving the whole rail does (the table looked up at the shifted lateral position):
    vertical shift 1e-9 (both exact); lateral shift 5 um: the vertical rail force's change
    within 10 %, the lateral one's within 20 % (the projection keeps the contact point
    where it is; the lookup also moves it on the profiles, which changes the creep
    forces). Wheelsets lowered onto rigid rails to 100 kN each at 1-9 mm lateral
    offsets; measured 4-6 % and 15 %."""
    cfg, layout, veh, tables, half = setting
    frame = _frame(layout, 1, 1.0 - half)
    law = WheelRailContact(tables, frame)
    model = build_vehicle_model(veh, NoWheelRailForces(), speed_mps=cfg.scenario.speed_mps)
    n = 80
    q = np.zeros((n, 6))
    s_ref = law.route.locate(model.coupling.wheelset_state(0.0, q, q).position_m)[0]
    q[:, 0] = np.repeat(np.linspace(2.0, 7.0, n // 8), 8) - s_ref   # along the switch panel
    target = np.tile(np.linspace(-9e-3, 9e-3, 8), n // 8)           # towards either rail
    for _ in range(3):                     # on the curved route's frame, not the x axis
        lat = law.route.locate(model.coupling.wheelset_state(0.0, q, q).position_m)[1]
        q[:, 1] += target - lat
    v = np.zeros((n, 6))
    v[:, 0] = cfg.scenario.speed_mps
    v[:, 5] = -cfg.scenario.speed_mps / 0.46
    # each wheelset lowered onto the rigid rails until they carry 100 kN (bisection)
    lo, hi = np.full(n, -3e-3), np.full(n, 3e-3)
    for _ in range(50):
        q[:, 2] = 0.5 * (lo + hi)
        fz = law.evaluate(model.coupling.wheelset_state(0.0, q, v))[0][:, 2]
        heavy = fz > 1e5
        lo, hi = np.where(heavy, q[:, 2], lo), np.where(heavy, hi, q[:, 2])
    st = model.coupling.wheelset_state(0.0, q, v)
    info = law.evaluate(st, details=True)[5]
    only1 = ((info["active"] & (info["part"] == 1)).any(axis=2)
             & ~(info["active"] & (info["part"] == 0)).any(axis=2))        # (n, 2)
    # wheels carrying a plausible load (the bisection cannot unload a wheelset whose
    # flange overlaps the rail at every height: those states are left out)
    Nw = (info["N_N"] * info["active"]).sum(axis=2)
    only1 &= (Nw > 2e4) & (Nw < 2e5)
    assert only1.sum() >= 4, "no wheel with switch-rail contact only"
    i, wh = np.nonzero(only1)
    zero = np.zeros((n, 2, 2))
    base = law.evaluate(st, zero, zero)
    for dz, dy in ((5e-6, 0.0), (0.0, 5e-6), (0.0, -5e-6)):
        whole_z, whole_y = zero.copy(), zero.copy()
        whole_z[i, wh, :] += dz
        whole_y[i, wh, :] += dy
        part_z, part_y = zero.copy(), zero.copy()
        part_z[i, wh, 1] += dz
        part_y[i, wh, 1] += dy
        fw = law.evaluate(st, whole_z, whole_y)
        fp = law.evaluate(st, part_z, part_y)
        # the wheel's vertical and lateral rail force on part 1
        for k in (2, 3):
            d_whole = fw[k][i, wh, 1] - base[k][i, wh, 1]
            d_part = fp[k][i, wh, 1] - base[k][i, wh, 1]
            scale = np.abs(d_whole).max()
            assert scale > 0
            tol = 1e-9 if dy == 0 else (0.1 if k == 2 else 0.2)
            assert np.abs(d_part - d_whole).max() <= tol * scale, (dz, dy, k,
                                                                  np.abs(d_part - d_whole).max() / scale)


@pytest.mark.parametrize("direction", [1, -1])
def test_compiled_law_equals_reference_on_varied_states(setting, direction):
    """Reference: WheelRailContact.evaluate on 600 wheelset states spread over the
    approach, the switch panel and the closure (lateral shift +-8 mm, yaw, roll, rail
    displacements, penetrations up to 0.1 mm), facing and trailing, with a German-high
    irregularity and without the roll-rate slip."""
    cfg, layout, veh, tables, half = setting
    s0 = -5.0 if direction == 1 else 20.0
    frame = _frame(layout, direction, s0)
    rng = np.random.default_rng(5)
    n = 600
    s = s0 + direction * rng.uniform(0, 22, n)
    px, py = np.interp(s, frame.s_m, frame.x_m), np.interp(s, frame.s_m, frame.y_m)
    h = np.interp(s, frame.s_m, frame.heading_rad)
    lat = rng.uniform(-0.008, 0.008, n)
    z = 0.46 - rng.uniform(0.0, 1e-4, n)
    pos = np.stack([px - np.sin(h) * lat, py + np.cos(h) * lat, z], 1)
    ang = np.stack([WHEELSET_REF_ANGLES[0] + rng.normal(0, 2e-3, n), rng.normal(0, 1e-3, n),
                    h + rng.normal(0, 3e-3, n)], 1)
    R = rotxyz_matrix(ang) @ P_WHEELSET
    V = cfg.scenario.speed_mps
    vel = np.stack([V * np.cos(h), V * np.sin(h), rng.normal(0, 0.01, n)], 1)
    omg = (-V / 0.46) * R[:, :, 1] + rng.normal(0, 0.05, (n, 3))
    states = WheelsetState(0.0, pos, R, vel, omg)
    rz, ry = rng.normal(0, 1e-4, (n, 2)), rng.normal(0, 1e-4, (n, 2))
    irr = track_irregularity((-40.0, 60.0), "german_high", seed=3)
    for kw in ({}, {"irregularity": irr}, {"include_roll_rate": False}):
        law = WheelRailContact(tables, frame, **kw)
        ref = law.evaluate(states, rz, ry)
        assert np.count_nonzero(ref[0][:, 2]) > n // 2        # most states in contact
        _assert_same_forces(ref, CompiledWheelRail(law).evaluate(states, rz, ry))


def test_compiled_law_needs_a_sampled_irregularity(setting):
    """A generic callable cannot be compiled: a clear error naming the key."""
    cfg, layout, veh, tables, half = setting
    law = WheelRailContact(tables, _frame(layout, 1, -5.0), irregularity=lambda s: (0 * s, 0 * s))
    with pytest.raises(ValueError, match="irregularity"):
        CompiledWheelRail(law)


@pytest.fixture(scope="module")
def coupled(setting):
    """The default vehicle on the route's flexible track, the numpy coupling and the
    compiled one on the same exudyn object."""
    cfg, layout, veh, tables, half = setting
    track = route_track_model(cfg, layout, "diverging", elements_per_bay=2)
    law = WheelRailContact(tables, _frame(layout, 1, 1.0 - half))
    model = build_vehicle_model(veh, NoWheelRailForces(), speed_mps=cfg.scenario.speed_mps)
    tc = attach_flexible_track(model, track, law)
    return tc, CompiledTrackCoupling(tc)


@pytest.fixture(scope="module")
def coupled_two_beam(setting):
    """As `coupled`, on the track with the closed switch rail as its own beam."""
    cfg, layout, veh, tables, half = setting
    track = route_track_model(cfg, layout, "diverging", elements_per_bay=2, switch_rail_beam=True)
    assert track.switch_rail is not None
    law = WheelRailContact(tables, _frame(layout, 1, 1.0 - half))
    model = build_vehicle_model(veh, NoWheelRailForces(), speed_mps=cfg.scenario.speed_mps)
    tc = attach_flexible_track(model, track, law)
    return tc, CompiledTrackCoupling(tc)


def _perturbed(tc, rng, shift_m):
    q, v = np.zeros(tc.n), np.zeros(tc.n)
    qw, vw = q[:tc.n_ws].reshape(-1, 6), v[:tc.n_ws].reshape(-1, 6)
    qw[:, 0] = shift_m
    qw[:, 1] = rng.normal(0, 3e-3, tc.nw)
    qw[:, 2] = -5e-5 + rng.normal(0, 1e-5, tc.nw)
    qw[:, 3:5] = rng.normal(0, 2e-3, (tc.nw, 2))
    vw[:, 0] = 11.1
    vw[:, 1] = rng.normal(0, 0.01, tc.nw)
    vw[:, 5] = -11.1 / 0.46 + rng.normal(0, 0.1, tc.nw)
    q[tc.n_ws:] = rng.normal(0, 2e-5, tc.n - tc.n_ws)
    v[tc.n_ws:] = rng.normal(0, 1e-3, tc.n - tc.n_ws)
    return q, v


def _dense(mc, n):
    trip = np.asarray(mc.GetPythonObject()["triplets"]) if hasattr(mc, "GetPythonObject") else mc
    out = np.zeros((n, n))
    np.add.at(out, (trip[:, 0].astype(int), trip[:, 1].astype(int)), trip[:, 2])
    return out


@pytest.mark.parametrize("which", ["coupled", "coupled_two_beam"])
def test_coupling_force_and_jacobian_equal_reference(which, request):
    """Reference: TrackCoupling.force, .contact_state and .jacobian (its numpy law and
    shape-function gather and scatter) on five states from the approach into the switch
    panel with random track deflections: forces and rail displacements within 1e-9,
    Jacobian within 1e-8 relative; on the one-beam and on the two-beam track."""
    tc, cc = request.getfixturevalue(which)
    rng = np.random.default_rng(1)
    for shift in (0.0, 3.0, 6.0, 9.0, 12.0):
        q, v = _perturbed(tc, rng, shift)
        ref = tc.force(None, 0.0, 0, q, v)
        got = cc.force_vector(q, v)
        assert np.abs(ref - got).max() <= REL * np.abs(ref).max()
        assert np.abs(ref[tc.n_ws:]).max() > 1e4          # the rails are loaded
        for a, b in zip(tc.contact_state(0.0, q, v), cc.contact_state(0.0, q, v)):
            assert np.abs(a - b).max() <= REL * np.abs(a).max()
        Jr = _dense(tc.jacobian(None, 0.0, 0, q, v, 2.5e6, 1.6e3), tc.n)
        Jc = _dense(cc.jacobian_triplets(q, v, 2.5e6, 1.6e3), tc.n)
        assert np.abs(Jr - Jc).max() <= 1e-8 * np.abs(Jr).max()


def test_two_beam_coupling_gather_jacobian_and_equilibrium(coupled_two_beam):
    """On the two-beam track, with the leading wheelset in the switch panel:
    - gather: part 1 of the switch-side wheel = pipeline.track.dynamics
      .load_vector_indices_weights(part=1) (the track model's own shape functions), 1e-12;
    - Newton's third law through the shape functions: the vertical nodal loads on rail
      and switch-rail DOFs sum to minus the wheelsets' vertical contact force (1e-9);
    - Jacobian: central differences of the force function itself (h 1e-8 m) in the
      columns of the switch rail's vertical and lateral DOFs and the stock rail's vertical
      DOF under the wheel and of the wheelset's vertical coordinate, 1e-5 relative (its
      lateral coordinate is not compared: on the curved route it moves the wheel along the
      rail, whose shape-function change the Jacobian leaves out, scripts/bench_mbs.py)."""
    from pipeline.track.dynamics import load_vector_indices_weights
    tc, cc = coupled_two_beam
    rng = np.random.default_rng(5)
    sw = tc.track.switch_rail
    for shift in (3.0, 6.0):
        q, v = _perturbed(tc, rng, shift)
        qw = q[:tc.n_ws].reshape(-1, 6)
        st = tc._states(0.0, qw, v[:tc.n_ws].reshape(-1, 6))
        s = tc.law.route.locate(st.position_m)[0]
        g = tc.gather(s)
        assert g.own.any()
        i, wh = np.nonzero(g.own)
        for k, direction in enumerate(("vertical", "lateral")):
            idx, w = load_vector_indices_weights(tc.track, s[i], direction, sw.rail, part=1)
            assert np.array_equal(g.idx[i, wh, 1, k], idx)
            sign = 1.0 if k == 0 else tc.direction
            assert np.allclose(g.wts[i, wh, 1, k], sign * w, rtol=0, atol=1e-12)
        f = tc.force(None, 0.0, 0, q, v)
        table = tc.track.dof_table()
        z = (table["name"] == "w") & np.isin(table["kind"], ["rail", "switch_rail"])
        fz_ws = f[:tc.n_ws].reshape(-1, 6)[:, 2].sum()
        assert abs(f[tc.n_ws:][z].sum() + fz_ws) <= 1e-9 * abs(fz_ws)
        assert table["kind"][g.idx[i[0], wh[0], 1, 0, 0]] == "switch_rail"
    # the Jacobian where a wheel bears on the switch rail's own beam: the wheelsets
    # shifted towards the switch rail until one does (its DOF column then non-zero)
    loaded = 0
    for shift, lateral in ((3.0, 0.0), (3.0, 4e-3), (3.0, -4e-3), (6.0, 4e-3), (6.0, -4e-3)):
        q, v = _perturbed(tc, rng, shift)
        q[:tc.n_ws].reshape(-1, 6)[:, 1] = lateral
        st = tc._states(0.0, q[:tc.n_ws].reshape(-1, 6), v[:tc.n_ws].reshape(-1, 6))
        g = tc.gather(tc.law.route.locate(st.position_m)[0])
        J = None
        for i, wh in zip(*np.nonzero(g.own)):
            cols = (tc.n_ws + g.idx[i, wh, 1, 0, 0], tc.n_ws + g.idx[i, wh, 1, 1, 0],
                    tc.n_ws + g.idx[i, wh, 0, 0, 0], 6 * i + 2)
            for j in cols:
                h = 1e-8 if j >= tc.n_ws else 1e-7
                e = np.zeros_like(q)
                e[j] = h
                fd = -(tc.force(None, 0, 0, q + e, v) - tc.force(None, 0, 0, q - e, v)) / (2 * h)
                if j == cols[0]:
                    if not np.abs(fd).max() > 0:
                        break                   # this wheel does not touch the switch rail
                    loaded += 1
                    J = _dense(tc.jacobian(None, 0.0, 0, q, v, 1.0, 0.0), tc.n) if J is None else J
                # noise floor: 1e-9 of the largest entry (the contact stiffness, ~1e9 N/m)
                assert np.abs(J[:, j] - fd).max() <= 1e-5 * np.abs(fd).max() + 1e-9 * np.abs(J).max(), \
                    (shift, lateral, j)
    assert loaded >= 1


def test_coupling_reads_the_system_state(coupled):
    """The pre-residual path: refresh() writes TrackCoupling.force of the system's
    current coordinates into the object's forceVector."""
    tc, cc = coupled
    mbs = tc.model.mbs
    sd = mbs.systemData
    q0 = sd.GetODE2Coordinates()
    q = q0.copy()
    q[cc.ltg[:tc.n_ws]] += np.tile([0.0, 1e-3, -4e-5, 0.0, 0.0, 0.0], tc.nw)
    sd.SetODE2Coordinates(q)
    try:
        cc.refresh()
        fv = np.asarray(mbs.GetObjectParameter(tc.object_number, "forceVector"))
        ref = tc.force(None, 0.0, 0, q[cc.ltg], sd.GetODE2Coordinates_t()[cc.ltg])
        assert np.abs(fv - ref).max() <= REL * np.abs(ref).max()
    finally:
        sd.SetODE2Coordinates(q0)


def test_bump_stops_compiled_equal_reference():
    """Reference: the vehicle coupling's numpy bump stops (_Coupling._bump_terms): force
    vector and Gauss-Newton stiffness, inside the 25 mm clearance and in contact (carbody
    30 mm off the bogies), 1e-12 relative."""
    model = build_vehicle_model(manchester_passenger(), NoWheelRailForces(), speed_mps=11.1)
    c = model.coupling
    rng = np.random.default_rng(0)
    qn = rng.normal(0, 1e-3, (c.n_coords // 6, 6))
    carbody = list(model.nodes).index("carbody")
    for shift in (0.0, 0.03, -0.05):
        q = qn.copy()
        q[carbody, 1] += shift
        Qr, Kr = c._bump_terms(q, with_jacobian=True)
        Qc, Kc = c._bump_terms_compiled(q, with_jacobian=True)
        assert np.abs(Qr - Qc).max() <= 1e-12 * max(np.abs(Qr).max(), 1.0)
        assert np.abs(Kr - Kc).max() <= 1e-12 * max(np.abs(Kr).max(), 1.0)
        assert (np.abs(Qr).max() > 1e3) == (shift != 0.0)


def test_compiled_passage_equals_numpy_passage(setting):
    """Reference: the same passage with the numpy law (simulate_passage(compiled=False)),
    40 steps from the leading axle 1 m past the toe: every wheel's Q within 1 N (the
    Newton goal is 10 N on the residual) -- the two integrate the same model."""
    cfg, layout, veh, tables, half = setting
    kw = dict(t_step_s=1e-3, t_end_s=0.04, s_start_m=1.0 - half, record_every=1)
    a = simulate_passage(cfg, layout, veh, tables, compiled=True, **kw)
    b = simulate_passage(cfg, layout, veh, tables, compiled=False, **kw)
    qa = a.wheel_rail.groupby(["time_s", "wheelset", "side"]).Q_N.sum()
    qb = b.wheel_rail.groupby(["time_s", "wheelset", "side"]).Q_N.sum()
    assert qa.index.equals(qb.index)
    assert np.abs(qa.to_numpy() - qb.to_numpy()).max() < 1.0
    assert a.info["newton_iterations"] == b.info["newton_iterations"]
