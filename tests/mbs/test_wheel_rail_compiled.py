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
    rz, ry = st["rail_z_m"].reshape(-1, 2), st["rail_y_m"].reshape(-1, 2)
    ref = law.evaluate(states, rz, ry, details=True)
    _assert_same_forces(ref[:5], CompiledWheelRail(law).evaluate(states, rz, ry))
    info = ref[5]
    on = info["active"]
    # the stretch exercises the switch rail, flange contact and two-point contact
    assert (on & (info["part"] == 1) & info["in_switch"][..., None]).any()
    assert (on & (info["contact_angle_rad"] > 0.35)).any()
    assert (on.sum(axis=2) >= 2).any()
    assert nt >= 250 and nw == 4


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


def test_coupling_force_and_jacobian_equal_reference(coupled):
    """Reference: TrackCoupling.force, .contact_state and .jacobian (its numpy law and
    shape-function gather and scatter) on five states from the approach into the switch
    panel with random track deflections: forces and rail displacements within 1e-9,
    Jacobian within 1e-8 relative."""
    tc, cc = coupled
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
