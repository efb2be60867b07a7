"""FE wheel passage on the planed switch rail (simulate_fe_passage(..., rail="switch")).

Coarse switch-panel model of the default config at x = 4.82 m (the default run's top
hotspot, left rail, diverging route; mesh overrides as tests/fe/test_switch_rail_fe.py).
References, each test: the static solve of the same model under the same nodal load
(K u = F, model.static_solver()); a second time integrator (modal superposition vs
Newmark); the pre-change code path (rails 0 and 1 bit-identical); the meshed range.
"""

from functools import lru_cache

import numpy as np
import pytest

from pipeline.config import load_config
from pipeline.fe import passage as ps
from pipeline.fe import structure as fs
from pipeline.fe import wheel_input as wi
from pipeline.fe.response import point_responses, rail_response_points, static_point_response
from pipeline.fe.solve import modal
from pipeline.fe.track_model import build_track_fe
from pipeline.track import build_turnout

COARSE = {"fe.section_element_size_m": 0.03, "fe.length_element_min_m": 0.1,
          "fe.length_element_max_m": 0.15, "fe.far_rail_section_element_size_m": 0.04,
          "fe.n_bays": 4, "fe.substructure_element_size_m": 0.15, "fe.sleeper_layers": 1}
SWITCH_X_M = 4.82
Q0 = 75e3


@lru_cache
def case():
    """(model, structure with 100 modes + the model's static factor) -- built once (~10 s)."""
    cfg = load_config(overrides=COARSE)
    m = build_track_fe(cfg, build_turnout(cfg), SWITCH_X_M)
    st = fs.LinearStructure(m.K, m.M, m.C, m.fixed_dofs, basis=modal(m.K, m.M, n_modes=100),
                            static=m.static_solver())
    return m, st


def wheel_input(x0, speed, duration, dt=1e-4):
    t = np.arange(0, duration + 1e-12, dt)
    w = wi.WheelParams()
    z = np.zeros_like(t)
    return wi.WheelInput(t, x0 + speed * t, z, np.full_like(t, w.mass_kg * wi.GRAVITY_MPS2 - Q0), z, z, z, z, w)


def irregularity(x_m):
    """0.3 mm harmonic rail-surface irregularity, wavelength 0.8 m (37.5 Hz at 30 m/s)."""
    return 0.3e-3 * np.sin(2 * np.pi * np.asarray(x_m) / 0.8)


def crib_foot_point(m, x_m):
    """Switch-rail foot bottom under its web centre (0.1 mm inside) at x."""
    part = fs.rail_part(m, "switch")
    from pipeline.track.switch_rail_section import FOOT_BOTTOM_Z_M
    return np.array([[x_m, float(part.y_at(x_m)), FOOT_BOTTOM_Z_M + 1e-4]])


def test_rail_part_of_the_switch_rail():
    """rail_part("switch") is the model's switch_rail data (same arrays), its section
    origin the web centre (mean of the two web neutral-axis nodes, to 1e-12 m)."""
    m, _ = case()
    p = fs.rail_part(m, "switch")
    sw = m.switch_rail
    assert p.name == "switch_rail" and p.side == sw["rail"] == 0
    np.testing.assert_array_equal(p.station_x_m, sw["station_x_m"])
    np.testing.assert_array_equal(p.station_nodes, sw["station_nodes"])
    web = np.isin(p.station_nodes, m.node_sets["switch_rail_web_neutral_axis"])
    y_web = m.mesh.nodes_m[p.station_nodes[web].reshape(len(p.station_x_m), 2), 1].mean(axis=1)
    np.testing.assert_allclose(p.y_m, y_web, atol=1e-12)
    assert fs.rail_part(m, 0).name == "rail0" and fs.rail_part(m, "rail1").key == 1
    with pytest.raises(ValueError, match="rail must be"):
        fs.rail_part(m, 2)


def test_quasi_static_switch_rail_passage_against_static_solve():
    """1 m/s over the crib at x = 4.825 m (between slide chairs) with the Hertz wheel:
    contact force = static wheel load within 1 %; peak switch-rail foot bending strain
    (eps_xx at the foot bottom under the web, at the crib centre) against the static
    solve of the same model under the same nodal load (contact weights of the instant of
    the peak, its force) within 2 %. Measured: Q within 0.58 % of 75 kN, peak strain
    2.622e-4 vs static 2.658e-4 (-1.4 %: the lightly damped track's residual vibration
    at 1 m/s with 0.5 ms steps)."""
    m, st = case()
    x_c = 0.5 * (m.sleeper_x_m[2] + m.sleeper_x_m[3])
    inp = wheel_input(x_c - 0.05, 1.0, 0.1, dt=5e-4)
    rp = rail_response_points(m, crib_foot_point(m, x_c), "switch")
    p = ps.simulate_fe_passage(m, inp, rail="switch", method="newmark", dt_s=5e-4, structure=st,
                               observe=rp.operator, lateral=False)
    assert np.abs(p.contact_force_N - Q0).max() < 0.01 * Q0
    eps = point_responses(p, rp).strain[:, 0, 0]
    k = int(np.argmax(eps))
    assert 0 < k < len(eps) - 1 and eps[k] > 0      # the peak is interior: the wheel passes over the point
    nodes, w = fs.contact_weights(m, p.x_m[k:k + 1], "switch")
    F = np.zeros(m.n_dof)
    F[3 * nodes[0] + 2] = -p.contact_force_N[k] * w[0]
    eps_ref = static_point_response(rp, m.static_solver().solve(F))[1][0, 0]
    print(f"Q max dev {np.abs(p.contact_force_N - Q0).max() / Q0:.2e}, eps {eps[k]:.4e} vs static {eps_ref:.4e}")
    assert eps[k] == pytest.approx(eps_ref, rel=0.02)
    # the switch rail carries it: its foot bends more than the stock rail's beside it
    stock = rail_response_points(m, [[x_c, m.rail_y_m[0], 1e-4]], 0)
    assert eps_ref > static_point_response(stock, m.static_solver().solve(F))[1][0, 0]


def test_rigid_static_load_case_on_the_switch_rail():
    """load="static", substructure="rigid" (slide-chair seats fixed): contact force is
    the static wheel load (1 %, here exact by construction) and the rail under the wheel
    deflects less than a tenth of the calibrated switch rail's (static solve)."""
    m, st = case()
    inp = wheel_input(4.6, 10.0, 0.02)
    rig = ps.simulate_fe_passage(m, inp, rail="switch", substructure="rigid", load="static", method="newmark")
    assert np.abs(rig.contact_force_N - Q0).max() <= 0.01 * Q0
    cal = ps.simulate_fe_passage(m, inp, rail="switch", load="static", method="newmark", structure=st)
    assert np.abs(rig.rail_z_m).max() < 0.1 * np.abs(cal.rail_z_m).max()


def test_modal_and_newmark_agree_on_the_switch_rail():
    """30 m/s over a 0.3 mm irregularity on the switch rail (x 4.6 -> 5.2 m, 200 steps of
    0.1 ms): modal superposition (100 modes + static correction) against Newmark on the
    factorised effective matrix; peak contact force within 2 % (issue 5's criterion, as
    tests/fe/test_passage.py on rail 0). Measured: 93.92 kN vs 92.92 kN (1.1 %)."""
    m, st = case()
    inp = wheel_input(4.6, 30.0, 0.02)
    res = {k: ps.simulate_fe_passage(m, inp, rail="switch", method=k, structure=st, irregularity=irregularity)
           for k in ("modal", "newmark")}
    Qp = {k: r.contact_force_N.max() for k, r in res.items()}
    print(f"peak Q modal {Qp['modal']:.1f} N, newmark {Qp['newmark']:.1f} N")
    assert Qp["modal"] == pytest.approx(Qp["newmark"], rel=0.02)
    assert np.ptp(res["newmark"].contact_force_N) > 0.01 * Q0  # the irregularity is felt


@pytest.mark.parametrize("rail", [0, 1])
def test_rails_0_and_1_unchanged(rail):
    """rail=0/1 against the pre-change code path rebuilt here: linear interpolation
    between the two neighbouring ``rail{r}_running_top`` nodes and the integrator fed
    with those DOFs/weights directly (_run_newmark on a _Contact). Arrays identical."""
    m, st = case()
    inp = wheel_input(4.6, 30.0, 0.005)
    X = m.mesh.nodes_m
    top = m.node_sets[f"rail{rail}_running_top"]
    top = top[np.argsort(X[top, 0], kind="stable")]
    xs, x = X[top, 0], np.asarray(inp.x_m)
    i = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, len(xs) - 2)
    s = np.clip((x - xs[i]) / (xs[i + 1] - xs[i]), 0.0, 1.0)
    nodes, w = np.stack([top[i], top[i + 1]], axis=1), np.stack([1 - s, s], axis=1)
    n_new, w_new = fs.contact_weights(m, x, rail)
    np.testing.assert_array_equal(n_new, nodes)
    np.testing.assert_array_equal(w_new, w)
    r = irregularity(x)
    ref = ps._run_newmark(st, ps._Contact(3 * nodes + 2, w, None, np.zeros_like(x), r), inp, 1e-4, None, False)
    p = ps.simulate_fe_passage(m, inp, rail=rail, method="newmark", structure=st, irregularity=irregularity,
                               lateral=False)
    np.testing.assert_array_equal(p.contact_force_N, ref["Q"])
    np.testing.assert_array_equal(p.rail_z_m, ref["w"])


def test_switch_rail_range_and_selector_errors():
    """x on the switch rail's stub (meshed toe-side of running_x_min_m = 3.925 m, where
    the layout's head is < 50.3 mm wide, with the head clamped to that width) raises a
    ValueError naming the running range [3.925, 6.025] m, as outside the model; an
    unknown selector and "switch" on a model without a switch rail raise too. The
    switch rail's RailPart carries the model's running start, a plain rail's is its
    first station."""
    m, st = case()
    x_run = float(m.switch_rail["running_x_min_m"])
    assert float(m.switch_rail["station_x_m"][0]) < x_run - 0.3      # the stub is meshed
    assert fs.rail_part(m, "switch").running_x_min_m == x_run
    assert fs.rail_part(m, 1).running_x_min_m == float(m.rail_station_x_m[1][0])
    inp = wheel_input(x_run - 0.3, 10.0, 0.01)                         # on the stub
    with pytest.raises(ValueError, match=r"switch rail's running range \[3\.925, 6\.025\]"):
        ps.simulate_fe_passage(m, inp, rail="switch", structure=st)
    with pytest.raises(ValueError, match=r"running range"):
        fs.contact_weights(m, [x_run - 0.01], "switch")
    assert fs.contact_weights(m, [x_run], "switch")[1][0] == pytest.approx([1.0, 0.0])
    with pytest.raises(ValueError, match="rail must be"):
        ps.simulate_fe_passage(m, inp, rail="stock", structure=st)
    from types import SimpleNamespace
    with pytest.raises(ValueError, match="no switch rail"):
        fs.rail_part(SimpleNamespace(switch_rail=None, rail_y_m=m.rail_y_m), "switch")


def test_faults_on_a_model_with_a_switch_rail():
    """Crack on the switch rail changes only switch-rail elements; a crack on rail 0 at
    the same x no switch-rail element (the rails share one material); chair-pad
    deterioration under the switch rail; loose fastening on it is refused."""
    from pipeline.faults import structural as fl
    m, _ = case()
    sw = set(m.element_sets["switch_rail"].tolist())
    c = fl.crack_fault(m, 4.825, depth_m=0.02, length_m=0.2, severity=0.5, rail="switch")
    assert c.element_ids.size and set(c.element_ids.tolist()) <= sw
    c0 = fl.crack_fault(m, 4.825, depth_m=0.02, length_m=0.2, severity=0.5, rail=0)
    assert c0.element_ids.size and not (set(c0.element_ids.tolist()) & sw)
    assert set(c0.element_ids.tolist()) <= set(m.element_sets["rail0"].tolist())
    j = m.calibration.switch_rail.chair_seats[0]
    pf = fl.pad_fault(m, j, 0.5, rail="switch")
    np.testing.assert_array_equal(np.sort(pf.element_ids), np.sort(m.element_sets[f"chair_pad_s{j}"]))
    with pytest.raises(ValueError, match="slide"):
        fl.loose_fastening_fault(m, j, 0.5, rail="switch")
