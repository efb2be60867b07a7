"""The planed switch rail of the FE track model (pipeline.fe.switch_rail, build_track_fe).

References: section properties of the same outline by Green's theorem
(pipeline.fe.section_mesh.polygon_second_moments); Timoshenko cantilever with
unsymmetric bending; static equilibrium; the contact model's switch-rail head
(pipeline.contact.profiles.switch_rail_profile); the plain model's DOF count before the
switch rail was added (12 276 with the coarse mesh, measured at commit 299c200).
"""

from functools import lru_cache

import numpy as np
import pytest

from pipeline.config import load_config
from pipeline.contact.profiles import rail_profile, switch_rail_profile
from pipeline.fe import HexMesh, StaticSolver, assemble, dofs
from pipeline.fe.assembly import Material
from pipeline.fe.section_mesh import polygon_second_moments
from pipeline.fe.switch_rail import (min_head_width_m, switch_geometry, switch_merge_map,
                                     switch_rail_outline, switch_rail_section_quads,
                                     switch_section_counts)
from pipeline.fe.track_model import QUALITY_LIMITS, build_track_fe
from pipeline.track import build_turnout

COARSE = {"fe.section_element_size_m": 0.03, "fe.length_element_min_m": 0.1,
          "fe.length_element_max_m": 0.15, "fe.far_rail_section_element_size_m": 0.04,
          "fe.n_bays": 4, "fe.substructure_element_size_m": 0.15, "fe.sleeper_layers": 1}
SWITCH_X_M = 4.82  # the default run's top hotspot, on the diverging route's switch rail
PLAIN_X_M = -15.0
PLAIN_COARSE_N_DOF = 12276  # build_track_fe at PLAIN_X_M with COARSE before this change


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
    every station = the contact model's switch-rail head (switch_rail_profile of the
    upright 60E1, lowered by height_below_stock_m) within 0.1 mm; its planed face at the
    stock rail's gauge point (switch_station_parts) within 0.1 mm."""
    m, cfg, layout = switch_model()
    q = m.calibration["mesh"]["quality"]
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
    crown = np.array([switch_rail_profile(w, d, stock).z_m.max() for w, d in
                      zip(sw["head_width_m"], sw["height_below_stock_m"])])
    np.testing.assert_allclose(X[top, 2], 0.172 + crown, atol=1e-4)
    planed = X[m.node_sets["switch_rail_head_side_field"], 1]
    from pipeline.fe.switch_rail import switch_geometry as sg
    np.testing.assert_allclose(planed, m.rail_y_m[0] + sg().f_gauge_m, atol=1e-4)
    # static load over the sleeper nearest the centre (it carries a slide chair)
    j = int(np.argmin(np.abs(m.sleeper_x_m - SWITCH_X_M)))
    assert j in m.calibration["switch_rail"]["chair_seats"]
    n_load = top[np.argmin(np.abs(X[top, 0] - m.sleeper_x_m[j]))]
    P = 1e4
    F = np.zeros(m.n_dof)
    F[3 * n_load + 2] = -P
    u = m.static_solver().solve(F)
    stock_top = m.node_sets["rail0_running_top"]
    n_stock = stock_top[np.argmin(np.abs(X[stock_top, 0] - X[n_load, 0]))]
    assert u[3 * n_load + 2] < 0 and u[3 * n_stock + 2] < 0
    rp = m.element_sets["railpad"]
    K_rp, _, _ = assemble(HexMesh(X, m.mesh.elements[rp], m.mesh.material_ids[rp]), m.materials)
    f = K_rp @ u
    bottom = np.unique(m.mesh.elements[rp])
    bottom = bottom[np.isclose(X[bottom, 2], -cfg.track.railpad.thickness_m)]
    assert -f[3 * bottom + 2].sum() == pytest.approx(-P, rel=1e-6)
    b = m.ballast[m.ballast.direction == "vertical"]
    assert float((b.k_N_per_m.to_numpy() * u[b.dof.to_numpy()]).sum()) == pytest.approx(-P, rel=1e-6)


def test_chair_seat_calibration_reaches_mbs_seat_stiffness():
    """The seat with a slide chair, both rails on it, on a rigid sleeper: its stiffness
    after the second calibration stage equals the MBS rail-seat stiffness within 0.1 %
    (the secant iteration's last evaluation; reference cfg.track.rail_seat_stiffness)."""
    m, cfg, _ = switch_model()
    c = m.calibration["switch_rail"]["chair_seat_calibration"]
    assert c["iterations"][-1]["k_N_per_m"] == pytest.approx(cfg.track.rail_seat_stiffness_N_per_m(), rel=1e-3)


def test_plain_line_and_switch_off_models_unchanged():
    """Outside the switch panel (x = -15 m) the model has the DOF count it had before
    (12 276, coarse mesh) and no switch rail; in the panel with fe.switch_rail = false
    too (the stock rail stays at the nominal position)."""
    cfg = load_config(overrides=COARSE)
    m = build_track_fe(cfg, build_turnout(cfg), PLAIN_X_M)
    assert m.n_dof == PLAIN_COARSE_N_DOF
    assert m.switch_rail is None and "switch_rail" not in m.calibration
    assert not any(k.startswith("switch_rail") for k in m.node_sets)
    off = switch_model(switch_rail=False)[0]
    assert off.n_dof == PLAIN_COARSE_N_DOF and off.switch_rail is None
