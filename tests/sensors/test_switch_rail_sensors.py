"""Sensor candidates on the planed switch rail, read by the FE provider.

Coarse switch-panel model of the default config at x = 4.82 m (as
tests/fe/test_switch_rail_passage.py). References: the strain of the FE field at the
gauge points evaluated directly (pipeline.fe.strain.strain_at in the switch rail's
elements; pipeline.fe.response.rail_response_points), tolerance 1e-9 relative; the
switch rail's own node sets for the candidate geometry.
"""

from functools import lru_cache

import numpy as np
import pytest

from pipeline.config import load_config
from pipeline.fe import passage as ps
from pipeline.fe import structure as fs
from pipeline.fe import wheel_input as wi
from pipeline.fe.mesh import HexMesh
from pipeline.fe.response import rail_response_points
from pipeline.fe.strain import locate, strain_at
from pipeline.fe.track_model import build_track_fe
from pipeline.sensors.candidates import RailGeometry, generate_candidates, measurement_terms, switch_rail_candidates
from pipeline.fe.provider import FEResponseProvider, FEWheel
from pipeline.track import build_turnout

from tests.fe.test_switch_rail_passage import COARSE, Q0  # noqa: E402  (the same coarse model)
from tests.fe.test_switch_rail_passage import SWITCH_X_M as CENTRE_X_M  # noqa: E402


@lru_cache
def case():
    cfg = load_config(overrides=COARSE)
    m = build_track_fe(cfg, build_turnout(cfg), CENTRE_X_M)
    return m, cfg


def wheel(x0, speed, duration, dt=1e-4):
    t = np.arange(0, duration + 1e-12, dt)
    w = wi.WheelParams()
    z = np.zeros_like(t)
    return wi.WheelInput(t, x0 + speed * t, z, np.full_like(t, w.mass_kg * wi.GRAVITY_MPS2 - Q0), z, z, z, z, w)


@lru_cache
def provider():
    m, _ = case()
    inp = wheel(4.70, 25.0, 0.004)
    return FEResponseProvider(m, [FEWheel("w0_switch", "switch", inp)], inp.time_s, method="newmark")


def foot_candidate():
    m, _ = case()
    c = switch_rail_candidates(m, CENTRE_X_M, 0.9)
    foot = c[(c.face == "foot_bottom") & (c.kind == "strain_gauge")]
    return c, foot.iloc[[int(np.argmin(np.abs(foot.x_m - CENTRE_X_M)))]].reset_index(drop=True)


def test_switch_rail_candidates_named_and_on_the_switch_rail():
    """Candidates: ids SGsw_/SBsw_/ACsw_, rail_label "switch", rail = the switch side (0);
    gauges, a web shear bridge and accelerometers; every measurement point (gauge
    points, both web faces of the bridge) is read in the switch rail by the provider's
    geometry; the foot-bottom gauge lies on the FE switch rail's foot-bottom plane and
    under its web centre (1e-12 m). The stock rails' candidates stay on rails 0/1."""
    m, cfg = case()
    c, foot = foot_candidate()
    assert set(c.kind) == {"strain_gauge", "shear_bridge", "accelerometer"}
    assert (c.rail_label == "switch").all() and (c.rail == 0).all()
    assert c.sensor_id.str.match(r"^(SG|SB|AC)sw_").all()
    X = m.mesh.nodes_m
    assert foot.z_m[0] == pytest.approx(X[m.node_sets["switch_rail_foot_bottom"], 2].min(), abs=1e-12)
    assert foot.y_m[0] == pytest.approx(float(fs.rail_part(m, "switch").y_at(foot.x_m[0])), abs=1e-12)
    pv = provider()
    t = measurement_terms(c)
    assert set(pv.point_parts(t.points_m)) == {"switch"}
    from pipeline.track.section import rail_section
    sec = rail_section(cfg.track.rail)
    half = cfg.track.gauge_m / 2 + sec.head_width_m / 2
    rails = [RailGeometry(0, "stock", m.rail_y_m[0], sec), RailGeometry(1, "stock", -half, sec)]
    all_c = generate_candidates(rails, m.sleeper_x_m, CENTRE_X_M, 0.6, fe_model=m)
    stock = all_c[all_c.rail_label == "stock"]
    ts = measurement_terms(stock[stock.kind != "accelerometer"].reset_index(drop=True))
    parts = pv.point_parts(ts.points_m)
    rail_of = stock[stock.kind != "accelerometer"].rail.to_numpy()[ts.candidate]
    below = ts.points_m[:, 2] < 0
    assert all(p == r for p, r, b in zip(parts, rail_of, below) if not b)
    assert len(all_c) == len(generate_candidates(rails, m.sleeper_x_m, CENTRE_X_M, 0.6)) + \
        len(switch_rail_candidates(m, CENTRE_X_M, 0.6))


def test_switch_foot_gauge_reads_the_fe_strain_at_its_points():
    """The provider's strain operator of the switch-rail foot gauge's points (along x)
    applied to a static state (75 kN on the switch rail's crown at the gauge's x)
    equals eps_xx of strain_at in the switch rail's elements at the same points, 1e-9
    relative; and its passage response equals the direct passage observed by
    rail_response_points(model, points, "switch"), 1e-9 relative."""
    m, _ = case()
    _, foot = foot_candidate()
    t = measurement_terms(foot)
    pv = provider()
    op = pv._operator(t.points_m, "strain", t.directions)
    nodes, w = fs.contact_weights(m, [foot.x_m[0]], "switch")
    F = np.zeros(m.n_dof)
    F[3 * nodes[0] + 2] = -Q0 * w[0]
    u = m.static_solver().solve(F)
    el = np.asarray(m.element_sets["switch_rail"])
    eid, xi = locate(HexMesh(m.mesh.nodes_m, m.mesh.elements[el], m.mesh.material_ids[el]), t.points_m)
    ref = strain_at(m.mesh, m.materials, u, el[eid], xi)[:, 0]
    got = op @ u
    assert ref.min() > 0        # bending: the foot bottom in tension under the load
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=0)
    # passage: provider (wheel on rail "switch") against the direct FE passage
    ts, vals = pv.response(t.points_m, "strain", t.directions)
    rp = rail_response_points(m, t.points_m, "switch")
    inp = pv.wheels[0].wheel_input
    direct = ps.simulate_fe_passage(m, inp, rail="switch", method="newmark", dt_s=pv.dt_s, structure=pv.structure,
                                    observe=rp.operator, use_lateral_position=True)
    eps_direct = direct.observed_u.reshape(len(ts), len(t.points_m), 9)[:, :, 3]
    np.testing.assert_allclose(vals, eps_direct.T, rtol=1e-9, atol=1e-9 * np.abs(eps_direct).max())


def test_explicit_parts_and_errors():
    """parts= selects the body: "switch" for a point on the switch rail's stub (its body
    meshed toe-side of running_x_min_m, not run on) reads the switch rail's elements:
    eps_xx of strain_at there under a static state (75 kN on the switch rail's crown
    0.1 m past running_x_min_m), 1e-9 relative; a point outside the FE region raises a
    ValueError naming the region; a point on the stock rail's foot read as rail 0 by
    the geometry."""
    m, _ = case()
    pv = provider()
    p_stock = np.array([[CENTRE_X_M, m.rail_y_m[0], 1e-4]])
    assert pv.point_parts(p_stock) == [0]
    sw, part = m.switch_rail, fs.rail_part(m, "switch")
    x_stub = 3.8                                                       # 0.125 m toe-side
    assert sw["station_x_m"][0] < x_stub < sw["running_x_min_m"]
    pt = np.array([[x_stub, float(part.y_at(x_stub)), 0.05]])          # in the switch-rail foot
    op = pv._operator(pt, "strain", [[1.0, 0, 0]], parts="switch")
    nodes, w = fs.contact_weights(m, [sw["running_x_min_m"] + 0.1], "switch")
    F = np.zeros(m.n_dof)
    F[3 * nodes[0] + 2] = -Q0 * w[0]
    u = m.static_solver().solve(F)
    el = np.asarray(m.element_sets["switch_rail"])
    eid, xi = locate(HexMesh(m.mesh.nodes_m, m.mesh.elements[el], m.mesh.material_ids[el]), pt)
    ref = strain_at(m.mesh, m.materials, u, el[eid], xi)[:, 0]
    assert ref[0] > 1e-5                                # the stub bends: its foot in tension near the load
    np.testing.assert_allclose(op @ u, ref, rtol=1e-9, atol=0)
    with pytest.raises(ValueError, match="FE region"):
        pv._operator([[float(sw["station_x_m"][0]) - 0.1, float(part.y_m[0]), 0.05]], "strain", [[1.0, 0, 0]],
                     parts="switch")


def test_wheel_hands_over_from_stock_to_switch_rail():
    """Reference: the x_range contract of FEWheel (a wheel split into a stock-rail and a
    switch-rail passage at x_sw, pipeline.fe.provider.fe_wheels_from_mbs): the
    two windows are disjoint, adjacent and together cover the wheel's path on the
    region; each lies on its own rail's running range (the switch rail's from
    running_x_min_m)."""
    m, _ = case()
    x_sw = float(m.switch_rail["running_x_min_m"]) + 0.15
    inp = wheel(x_sw - 0.3, 25.0, 0.024)
    side = int(m.switch_rail["rail"])
    stock = FEWheel("w0_left", side, inp, x_range_m=(-np.inf, x_sw))
    sw = FEWheel("w0_left_switch", "switch", inp, x_range_m=(x_sw, np.inf))
    p = FEResponseProvider(m, [stock, sw], inp.time_s, method="newmark")
    a, b = p._window(stock), p._window(sw)
    x = np.asarray(inp.x_m)
    assert a.size > 2 and b.size > 2
    assert np.intersect1d(a, b).size == 0
    assert x[a].max() < x_sw <= x[b].min()
    assert b[0] == a[-1] + 1                       # adjacent: no step of the path is lost


def test_stage_candidates_lie_in_the_switch_panel_fe_sections():
    """Reference: the FE sections themselves (the provider's snap limit, 10 mm). In the
    switch panel the FE stock rail lies towards the field by the switch rail's head width;
    the sensors stage's candidates (both stock rails and the switch rail) must be placed
    on the FE model's rails, so every measurement point gets an operator row (the
    default run failed with a point 60 mm outside rail 0 before this)."""
    from pipeline.sensors.candidates import measurement_terms
    from pipeline.sensors.stage import stage_candidates
    m, cfg = case()
    section = cfg.sensors
    xs = m.rail_station_x_m[0]
    c = stage_candidates(cfg, section, np.asarray(m.sleeper_x_m), CENTRE_X_M, 0.6,
                         (float(xs[0] + 0.3), float(xs[-1] - 0.3)), fe_model=m)
    assert (c.rail_label == "switch").any() and (c.rail == 1).any()
    terms = measurement_terms(c)
    p = provider()
    for q in ("strain", "acceleration"):
        sel = terms.quantity == q
        S = p._operator(terms.points_m[sel], q, terms.directions[sel])
        assert S.shape[0] > 0
    assert p.max_snap_used_m <= p.max_snap_m
