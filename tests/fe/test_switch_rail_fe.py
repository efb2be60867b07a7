"""The planed switch rail of the FE track model (pipeline.fe.switch_rail, build_track_fe).

References: section properties of the same outline by Green's theorem
(pipeline.fe.section_mesh.polygon_second_moments); Timoshenko cantilever with
unsymmetric bending; static equilibrium; the contact model's switch-rail head
(pipeline.contact.profiles.switch_rail_profile); the plain model's DOF count before the
switch rail was added (12 276 with the coarse mesh, measured at commit 299c200); the
MBS stage's discretely supported Timoshenko track (pipeline.track.dynamics) with the
switch rail's section; the 60E1 outline for the clearances of switch rail and chairs.
"""

from functools import lru_cache

import numpy as np
import pytest

from pipeline.config import load_config
from pipeline.contact.profiles import rail_profile, switch_rail_profile
from pipeline.fe import HexMesh, StaticSolver, assemble, dofs
from pipeline.fe.assembly import Material
from pipeline.fe.section_mesh import polygon_second_moments
from pipeline.fe.switch_rail import switch_merge_map, switch_rail_section_quads, switch_section_counts
from pipeline.fe.track_model import QUALITY_LIMITS, build_track_fe
from pipeline.track import build_turnout
from pipeline.track.switch_rail_section import min_head_width_m, switch_geometry, switch_rail_outline
from pipeline.track.switch_panel import seat_flexibility_m_per_N

COARSE = {"fe.section_element_size_m": 0.03, "fe.length_element_min_m": 0.1,
          "fe.length_element_max_m": 0.15, "fe.far_rail_section_element_size_m": 0.04,
          "fe.n_bays": 4, "fe.substructure_element_size_m": 0.15, "fe.sleeper_layers": 1}
SWITCH_X_M = 4.82  # the default run's top hotspot, on the diverging route's switch rail
PLAIN_X_M = -15.0
PLAIN_COARSE_N_DOF = 13716  # build_track_fe at PLAIN_X_M with COARSE (12 276 before the rail section got nodes at the flat foot-bottom ends)


@lru_cache
def switch_model(switch_rail=True):
    cfg = load_config(overrides={**COARSE, "fe.switch_rail": switch_rail})
    layout = build_turnout(cfg)
    return build_track_fe(cfg, layout, SWITCH_X_M), cfg, layout


def _quad_props(q):
    """A, yc, zc, Iyy = ∫(z-zc)², Izz = ∫(y-yc)², Iyz of a quad mesh (each straight-sided
    quad is its 4-node polygon: exact)."""
    P = q.nodes_m[q.quads]
    y, z = P[..., 0], P[..., 1]
    y1, z1 = np.roll(y, -1, axis=1), np.roll(z, -1, axis=1)
    c = y * z1 - y1 * z
    A = 0.5 * c.sum()
    yc = ((y + y1) * c).sum() / (6 * A)
    zc = ((z + z1) * c).sum() / (6 * A)
    Iyy = ((z ** 2 + z * z1 + z1 ** 2) * c).sum() / 12 - A * zc ** 2
    Izz = ((y ** 2 + y * y1 + y1 ** 2) * c).sum() / 12 - A * yc ** 2
    Iyz = ((y * z1 + 2 * y * z + 2 * y1 * z1 + y1 * z) * c).sum() / 24 - A * yc * zc
    return A, yc, zc, Iyy, Izz, Iyz


def test_section_properties_against_outline_polygon():
    """Quad mesh (h = 8 mm) against Green's theorem on the same outline: A, I_yy, I_zz
    within 1 % at the full, the hotspot's and the minimum head width (fixed topology:
    one node count for all); the area falls strictly as the head is planed narrower."""
    geo = switch_geometry()
    widths = np.linspace(0.072, min_head_width_m(geo), 6)
    dz = np.zeros_like(widths)  # full height here; a lowered head below
    counts = switch_section_counts(0.008, widths[0], 0.0, geo)
    merge = switch_merge_map(widths[0], 0.0, counts, geo)
    areas, n_nodes = [], set()
    for w, d in zip(widths, dz):
        q = switch_rail_section_quads(w, d, counts, geo, merge_map=merge)
        n_nodes.add(len(q.nodes_m))
        A, _, _, Iyy, Izz, _ = _quad_props(q)
        A_ref, _, _, Iyy_ref, Izz_ref = polygon_second_moments(switch_rail_outline(w, d, geo))
        assert A == pytest.approx(A_ref, rel=0.01)
        assert Iyy == pytest.approx(Iyy_ref, rel=0.01)
        assert Izz == pytest.approx(Izz_ref, rel=0.01)
        areas.append(A)
    assert len(n_nodes) == 1
    assert np.all(np.diff(areas) < 0)
    # lowered head (hotspot station: w = 59.2 mm, 0.7 mm low) by the same check
    q = switch_rail_section_quads(0.0592, 0.0007, counts, geo, merge_map=merge)
    A_ref, *_ = polygon_second_moments(switch_rail_outline(0.0592, 0.0007, geo))
    assert _quad_props(q)[0] == pytest.approx(A_ref, rel=0.01)


def test_cantilever_of_switch_rail_against_beam_theory():
    """The extruded switch-rail section alone (w = 59.2 mm, 0.7 mm low; 2 m, 20
    incompatible-mode hexahedra along x), clamped at x = 0, vertical tip load P on the
    end face by area: the area-weighted mean vertical tip deflection against
    Timoshenko, unsymmetric bending (lateral deflection free):
    δ = P L³ Izz / (3 E (Iyy Izz - Iyz²)) + P L / (κ G A), κ = 0.4 (I-like section; the
    shear term is 1 % of δ, so κ hardly matters), properties of the same mesh. Tolerance 3 %."""
    geo = switch_geometry()
    counts = switch_section_counts(0.012, 0.0592, 0.0007, geo)
    q = switch_rail_section_quads(0.0592, 0.0007, counts, geo)
    L, n = 2.0, 20
    x = np.linspace(0.0, L, n + 1)
    ns = len(q.nodes_m)
    nodes = np.column_stack([np.repeat(x, ns), np.tile(q.nodes_m, (n + 1, 1))])
    base = (np.arange(n) * ns)[:, None, None]
    el = np.concatenate([q.quads[None] + base, q.quads[None] + base + ns], axis=2).reshape(-1, 8)
    mesh = HexMesh(nodes, el, np.zeros(len(el), dtype=np.int64))
    E, nu = 210e9, 0.3
    K, _, _ = assemble(mesh, [Material(E, nu, 7850.0)])
    # tip face nodal shares of the section area (uniform traction)
    p = q.nodes_m[q.quads]
    a = 0.5 * np.abs((p[:, 2, 0] - p[:, 0, 0]) * (p[:, 3, 1] - p[:, 1, 1])
                     - (p[:, 3, 0] - p[:, 1, 0]) * (p[:, 2, 1] - p[:, 0, 1]))
    w = np.zeros(ns)
    np.add.at(w, q.quads.ravel(), np.repeat(a / 4, 4))
    w /= w.sum()
    tip = n * ns + np.arange(ns)
    P = 1000.0
    F = np.zeros(mesh.n_dof)
    F[3 * tip + 2] = -P * w
    u = StaticSolver(K, dofs(np.arange(ns))).solve(F)
    delta_fe = -float(w @ u[3 * tip + 2])
    A, _, _, Iyy, Izz, Iyz = _quad_props(q)
    G = E / (2 * (1 + nu))
    delta_ref = P * L ** 3 * Izz / (3 * E * (Iyy * Izz - Iyz ** 2)) + P * L / (0.4 * G * A)
    assert delta_fe == pytest.approx(delta_ref, rel=0.03)


def test_switch_panel_model_quality_equilibrium_and_head_height():
    """Default switch-panel model (coarse mesh) at x = 4.82 m: quality within
    QUALITY_LIMITS; 10 kN down on the switch-rail crown over the sleeper nearest the
    centre: switch rail and stock rail both deflect down, the railpads (stock pads and
    slide-chair pads) pass on the load (sum of their bottom-node forces = P to 1e-6
    relative, statics) and so do the ballast springs. Crown of the FE switch rail at
    every station of its running range = the contact model's switch-rail head
    (switch_rail_profile of the upright 60E1 with the layout's head width, lowered by
    height_below_stock_m) within 0.1 mm, on the stub toe-side of it that of the
    minimum head width; its planed face at the stock rail's gauge point
    (switch_station_parts) within 0.1 mm at every station."""
    m, cfg, layout = switch_model()
    q = m.calibration.mesh.quality
    assert q["min_detJ_gauss"] > QUALITY_LIMITS["min_detJ_gauss"]
    assert q["min_scaled_jacobian"] >= QUALITY_LIMITS["min_scaled_jacobian"]
    assert q["max_aspect_ratio"] <= QUALITY_LIMITS["max_aspect_ratio"]
    sw = m.switch_rail
    assert sw is not None and sw["rail"] == 0  # diverging, right-hand turnout: left rail
    X = m.mesh.nodes_m
    top = m.node_sets["switch_rail_running_top"]
    assert np.all(np.diff(X[top, 0]) > 0)
    # head height and planed face against the contact model's geometry
    stock = rail_profile("60E1", 0.0)
    sl = layout.switch_slices
    w_head = np.maximum(np.interp(sw["station_x_m"], sl.x_m, sl.head_width_m), min_head_width_m())
    run = sw["station_x_m"] >= sw["running_x_min_m"] - 1e-9
    np.testing.assert_allclose(w_head[run], np.interp(sw["station_x_m"][run], sl.x_m, sl.head_width_m), atol=1e-12)
    crown = np.array([switch_rail_profile(w, d, stock).z_m.max() for w, d in zip(w_head, sw["height_below_stock_m"])])
    np.testing.assert_allclose(X[top, 2], 0.172 + crown, atol=1e-4)
    planed = X[m.node_sets["switch_rail_head_side_field"], 1]
    from pipeline.track.switch_rail_section import switch_geometry as sg
    np.testing.assert_allclose(planed, m.rail_y_m[0] + sg().f_gauge_m, atol=1e-4)
    # static load over the sleeper nearest the centre (it carries a slide chair)
    j = int(np.argmin(np.abs(m.sleeper_x_m - SWITCH_X_M)))
    assert j in m.calibration.switch_rail.chair_seats
    n_load = top[np.argmin(np.abs(X[top, 0] - m.sleeper_x_m[j]))]
    P = 1e4
    F = np.zeros(m.n_dof)
    F[3 * n_load + 2] = -P
    u = m.static_solver().solve(F)
    stock_top = m.node_sets["rail0_running_top"]
    n_stock = stock_top[np.argmin(np.abs(X[stock_top, 0] - X[n_load, 0]))]
    assert u[3 * n_load + 2] < 0 and u[3 * n_stock + 2] < 0
    # everything between the rails and the baseplates' top (railpads, slide chairs and
    # the chair pads on them, and the fastening clamps beside the railpads) passes the
    # whole load on
    rp = np.union1d(m.element_sets["railpad"], m.element_sets["slide_chair"])
    K_rp, _, _ = assemble(HexMesh(X, m.mesh.elements[rp], m.mesh.material_ids[rp]), m.materials)
    f = K_rp @ u + m.parts.K_clips @ u
    bottom = np.unique(m.mesh.elements[rp])
    bottom = bottom[np.isclose(X[bottom, 2], -cfg.track.railpad.thickness_m)]
    assert -f[3 * bottom + 2].sum() == pytest.approx(-P, rel=1e-6)
    b = m.ballast[m.ballast.direction == "vertical"]
    assert float((b.k_N_per_m.to_numpy() * u[b.dof.to_numpy()]).sum()) == pytest.approx(-P, rel=1e-6)


def test_chair_seat_calibration_reaches_the_mbs_two_beam_seat():
    """The seat with a slide chair on a rigid sleeper: after the second calibration stage
    its flexibility for a load on the stock rail alone and on the switch rail alone
    equals the MBS two-beam seat's (pipeline.track.switch_panel.seat_flexibility_m_per_N:
    each rail's railpad share in series with the shared baseplate pad) within 1e-4
    (Newton's last evaluation); the coupling term, not fitted, within 25 %."""
    m, cfg, _ = switch_model()
    c = m.calibration.switch_rail.chair_seat_calibration
    target = seat_flexibility_m_per_N(cfg)
    last = c.iterations[-1]
    assert last.flexibility_stock_m_per_N == pytest.approx(target[0, 0], rel=1e-4)
    assert last.flexibility_switch_m_per_N == pytest.approx(target[1, 1], rel=1e-4)
    assert last.flexibility_coupling_m_per_N == pytest.approx(target[0, 1], rel=0.25)
    assert np.allclose(c.target_flexibility_m_per_N, target)


def test_plain_line_and_switch_off_models_unchanged():
    """Outside the switch panel (x = -15 m) the model has the DOF count it had before
    (12 276, coarse mesh) and no switch rail; in the panel with fe.switch_rail = false
    too (the stock rail stays at the nominal position)."""
    cfg = load_config(overrides=COARSE)
    m = build_track_fe(cfg, build_turnout(cfg), PLAIN_X_M)
    assert m.n_dof == PLAIN_COARSE_N_DOF
    assert m.switch_rail is None and m.calibration.switch_rail is None and "switch_rail" not in m.calibration.to_dict()
    assert not any(k.startswith("switch_rail") for k in m.node_sets)
    off = switch_model(switch_rail=False)[0]
    assert off.n_dof == PLAIN_COARSE_N_DOF and off.switch_rail is None


def _beam_deflection_m(cfg, layout, sleeper_ids, I_m4, A_m2, x_m, P_N):
    """Static deflection (m, up) of the MBS two-layer track under a point load P_N (down)
    at x_m on rail 0: the exudyn stage's discretely supported Timoshenko beam
    (pipeline.track.dynamics.assemble_track, two rails on the route supports of the
    given bearers), with the rail's vertical I and area replaced."""
    import dataclasses
    import scipy.sparse.linalg as spla
    from pipeline.track.dynamics import assemble_track
    from pipeline.track.model import rail_beam, route_supports
    sl = layout.sleepers.iloc[sleeper_ids].reset_index(drop=True)
    beam = dataclasses.replace(rail_beam(cfg.track), I_vertical_m4=I_m4, area_m2=A_m2)
    tr = assemble_track(beam, sl.x_m.to_numpy(), route_supports(cfg.track, sl), n_rails=2,
                        rail_spacing_m=cfg.track.gauge_m + 0.072, elements_per_bay=8)
    idx, w = tr.load_vector_indices_weights([x_m], "vertical", 0)
    F = np.zeros(tr.n_dof)
    np.add.at(F, idx[0], -P_N * w[0])
    u = spla.spsolve(tr.K.tocsc(), F)
    return float(w[0] @ u[idx[0]])


def _fe_deflection_m(m, x_m, rail, P_N):
    """Static FE deflection (m, up) of the running surface under P_N (down) at x_m."""
    from pipeline.fe.structure import contact_weights
    nodes, w = contact_weights(m, [x_m], rail)
    F = np.zeros(m.n_dof)
    F[3 * nodes[0] + 2] = -P_N * w[0]
    u = m.static_solver().solve(F)
    return float(w[0] @ u[3 * nodes[0] + 2])


def test_switch_rail_near_its_running_start_against_discretely_supported_beam(monkeypatch):
    """60 kN static on the switch rail 0.3 m past running_x_min_m (x = 4.225 m, mid-span),
    coarse model with 8 bays (region 1.825..7.225 m: 2.1 m of stub toe-side of 3.925 m).

    Reference: the MBS track's discretely supported Timoshenko beam on the FE region's
    bearers (route supports: the MBS rail-seat spring, half the bearer's ballast per
    seat, pipeline.track.dynamics) with I and A of the FE switch-rail section at x
    (Green's theorem on its outline: 1119 cm⁴, 51.6 cm²); no FE data enter it.
    Tolerance 30 %: the same comparison for the plain 60E1 (FE rail 1 against the beam
    with 60E1's I and A, same x) is checked to 15 % (measured -0.627 against -0.586 mm,
    +7 %: the FE seat's 3-D pads and bearer rocking); the switch rail's I varies by
    -7 %..+9 % within a bay of the load (1045 cm⁴ on the stub 0.6 m toe-side, 1221 cm⁴
    0.6 m heel-side: about ±2 % on the deflection, w ~ I^-1/4) and its slide-chair seat
    (chair pad beside the stock railpad on one baseplate) is not the plain rail seat.
    Measured: FE -0.832 mm, beam -0.758 mm (+9.8 %). With the stub off (the free cut at
    running_x_min_m it replaced, track_model._SWITCH_STUB = False) the FE gives
    -2.333 mm (3.1x the beam): that model must fail the 30 % criterion."""
    from pipeline.fe import track_model as tm
    from pipeline.track.switch_rail_section import switch_rail_outline
    cfg = load_config(overrides={**COARSE, "fe.n_bays": 8})
    layout = build_turnout(cfg)
    P = 60e3

    def case():
        m = build_track_fe(cfg, layout, SWITCH_X_M)
        sw = m.switch_rail
        x = sw["running_x_min_m"] + 0.3
        ids = tm.select_sleepers(layout.sleepers.x_m.to_numpy(), SWITCH_X_M, cfg.fe.n_bays)
        w, dz = (float(np.interp(x, sw["station_x_m"], sw[k])) for k in ("head_width_m", "height_below_stock_m"))
        A, _, _, I, _ = polygon_second_moments(switch_rail_outline(w, dz))
        return m, x, ids, A, I

    m, x, ids, A, I = case()
    assert m.switch_rail["running_x_min_m"] == pytest.approx(3.925)
    assert m.switch_rail["station_x_m"][0] == pytest.approx(m.rail_station_x_m[0][0])  # the stub reaches the end
    from pipeline.track.section import rail_section
    sec = rail_section(cfg.track.rail)
    plain_fe, plain_beam = _fe_deflection_m(m, x, 1, P), _beam_deflection_m(cfg, layout, ids, sec.iy_m4, sec.area_m2, x, P)
    sw_fe, sw_beam = _fe_deflection_m(m, x, "switch", P), _beam_deflection_m(cfg, layout, ids, I, A, x, P)
    print(f"x {x:.3f} m: I {I * 1e8:.0f} cm4; plain FE {plain_fe * 1e3:.3f} mm, beam {plain_beam * 1e3:.3f} mm; "
          f"switch FE {sw_fe * 1e3:.3f} mm, beam {sw_beam * 1e3:.3f} mm")
    assert plain_fe == pytest.approx(plain_beam, rel=0.15)
    assert sw_fe == pytest.approx(sw_beam, rel=0.30)
    # the free cut (no stub): the criterion catches it
    monkeypatch.setattr(tm, "_SWITCH_STUB", False)
    m0, x0, _, _, _ = case()
    assert m0.switch_rail["station_x_m"][0] == pytest.approx(3.925) and x0 == pytest.approx(x)
    cut_fe = _fe_deflection_m(m0, x, "switch", P)
    print(f"free cut: switch FE {cut_fe * 1e3:.3f} mm")
    assert not cut_fe == pytest.approx(sw_beam, rel=0.30)
    assert cut_fe < 2 * sw_beam                         # 2x softer or more (deflections are negative)


def _penetration_m(outline, y, z):
    """Depth (m) of (y, z) inside the closed outline, 0 outside: the smaller of the
    vertical and the lateral distance to the outline along the lines through the point
    (the vertical line at y cuts it at z_1 < z_2 < ..., inside between z_1 and z_2, ...)."""
    from pipeline.sensors.candidates import _crossings

    def depth(c, v):
        c = np.sort(c)
        return max([min(v - a, b - v) for a, b in zip(c[::2], c[1::2]) if a < v < b], default=0.0)
    return min(depth(_crossings(outline, 0, y), z), depth(_crossings(outline, 1, z), y))


def test_switch_rail_stub_geometry_chairs_and_clearances():
    """The stub (default coarse model, region 3.025..6.025 m): the switch rail is meshed
    at every rail station of the region (toe to heel inside the switch slices, which hold
    the whole region), with one section node count; running_x_min_m (3.925 m) is the
    first station where the layout's head (switch_slices) is >= min_head_width_m, the
    station before it narrower; head width = max(layout, w_min) and the lowering = the
    layout's at every station (1e-12 m). Every seat of the region carries a slide chair.
    Clearances against the 60E1 outline of the stock rail (0.1 mm): no node of the
    switch rail's foot and web at any station and no chair node at any seat inside the
    stock rail; the chairs' lower parts (below the shelf) gauge-side of the stock rail's
    foot edge by the chair clearance (5 mm). The planed head overlaps the stock head by
    at most 0.7 mm (its vertical face lies on the gauge point, 14 mm below the crown;
    the 60E1 head is 0.6 mm wider at its under-head corner, the unlowered head of the
    running range; the lowered stub head meets the narrower under-head slope)."""
    from pipeline.track.switch_rail_section import min_head_width_m
    from pipeline.fe.track_model import CHAIR_CLEARANCE_M, SHELF_BOTTOM_Z_M
    from pipeline.track.section import rail_section
    m, cfg, layout = switch_model()
    sw = m.switch_rail
    xs, x_st = sw["station_x_m"], m.rail_station_x_m[0]
    sl = layout.switch_slices
    np.testing.assert_array_equal(xs, x_st[(x_st >= sl.x_m.iloc[0]) & (x_st <= sl.x_m.iloc[-1])])
    assert xs[0] == x_st[0] and sw["running_x_min_m"] == pytest.approx(3.925)
    w_lay = np.interp(xs, sl.x_m, sl.head_width_m)
    w_min = min_head_width_m()
    run = xs >= sw["running_x_min_m"] - 1e-9
    assert np.all(w_lay[run] >= w_min) and np.all(w_lay[~run] < w_min) and np.count_nonzero(~run) >= 5
    np.testing.assert_allclose(sw["head_width_m"], np.maximum(w_lay, w_min), atol=1e-12)
    np.testing.assert_allclose(sw["height_below_stock_m"], np.interp(xs, sl.x_m, sl.height_below_stock_m), atol=1e-12)
    ns = sw["station_nodes"].shape[1]
    assert sw["station_nodes"].shape == (len(xs), ns) and len(np.unique(sw["station_nodes"])) == len(xs) * ns
    assert m.calibration.switch_rail.chair_seats == tuple(range(len(m.sleeper_x_m)))
    sec = rail_section(cfg.track.rail)
    r = sw["rail"]
    s = 1.0 if r == 0 else -1.0                      # towards the field of rail r
    y_st = m.rail_y_m[r]
    outline = sec.outline_m * np.array([s, 1.0])     # stock-rail outline in s * (y - y_stock), z
    X = m.mesh.nodes_m
    from pipeline.track.switch_rail_section import switch_geometry
    z_head = switch_geometry().z_hb_m                # under-head corner of the unlowered head
    for i in range(len(xs)):
        nodes = X[sw["station_nodes"][i]]
        d = np.array([_penetration_m(outline, s * (y - y_st), z) for _, y, z in nodes])
        body = nodes[:, 2] < z_head - sw["height_below_stock_m"][i] - 1e-9
        assert d[body].max() <= 1e-4 and d.max() <= 7e-4, (xs[i], d[body].max(), d.max())
    half_foot = float(np.max(np.abs(sec.outline_m[:, 0])))
    for j in m.calibration.switch_rail.chair_seats:
        chair = X[np.unique(m.mesh.elements[m.element_sets[f"slide_chair_s{j}"]])]
        f = s * (chair[:, 1] - y_st)                 # stock-rail local, towards the field
        assert max(_penetration_m(outline, fi, z) for fi, z in zip(f, chair[:, 2])) <= 1e-4, j
        low = chair[:, 2] < SHELF_BOTTOM_Z_M - 1e-9
        assert f[low].max() <= -half_foot - CHAIR_CLEARANCE_M + 1e-9, j


def test_toe_inside_the_region_is_a_free_end():
    """A region holding the switch toe (coarse, 8 bays at x = 2.0 m: region -0.4..4.4 m):
    the stub starts at the first station at or past the toe (x = 0), its end face there
    is a real free end (no viscous boundary: no end-dashpot entry on its DOFs), the
    heel-side end face has one; the running surface starts at 3.925 m as elsewhere."""
    from pipeline.fe.mesh import dofs as node_dofs
    cfg = load_config(overrides={**COARSE, "fe.n_bays": 8})
    layout = build_turnout(cfg)
    m = build_track_fe(cfg, layout, 2.0)
    sw = m.switch_rail
    x_st = m.rail_station_x_m[0]
    x0 = float(layout.switch_slices.x_m.iloc[0])
    assert x_st[0] < x0 and sw["station_x_m"][0] == x_st[x_st >= x0 - 1e-9][0]
    assert sw["running_x_min_m"] == pytest.approx(3.925)
    C = m.parts.C_ends.tocsr()
    toe, heel = (node_dofs(m.node_sets[f"switch_rail_end_{k}"]) for k in ("min", "max"))
    assert C[toe].nnz == 0 and C[heel].nnz > 0
    assert m.calibration.mesh.quality["max_aspect_ratio"] <= QUALITY_LIMITS["max_aspect_ratio"]
