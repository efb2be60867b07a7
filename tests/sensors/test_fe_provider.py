"""The FE-backed response provider on a coarse real FE track model (pipeline.fe.track_model).

Static wheel loads are standing wheels (x constant, suspension force m g - Q): the FE
passage starts from the static state under the wheel, and the state stays static, so
the provider's responses are the static FE solution read through the sensor geometry.
"""

from functools import lru_cache

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from pipeline.config import load_config
from pipeline.fe.wheel_input import GRAVITY_MPS2, WheelInput, WheelParams
from pipeline.fe.track_model import build_track_fe
from pipeline.sensors.candidates import measurement_terms
from pipeline.sensors.dataset import candidate_measurands
from pipeline.faults.inject import faulted_provider
from pipeline.faults.kinds import StructuralParams, SwitchRailCrackParams
from pipeline.faults.scenario import scenario_of
from pipeline.fe.provider import FEResponseProvider, FEWheel, snap_into_section
from pipeline.sensors.stage import stage_candidates
from pipeline.track import build_turnout
from pipeline.track.dynamics import assemble_track, rail_section_forces
from pipeline.track.model import plain_line_supports, rail_beam
from pipeline.track.section import rail_section

COARSE = {"fe.section_element_size_m": 0.02, "fe.length_element_min_m": 0.05,
          "fe.length_element_max_m": 0.1, "fe.far_rail_section_element_size_m": 0.04,
          "fe.n_bays": 6, "fe.substructure_element_size_m": 0.15, "fe.sleeper_layers": 1}
CENTRE_X_M = -15.0  # plain line of the default turnout's approach


@lru_cache(maxsize=None)
def case():
    cfg = load_config(overrides=COARSE)
    m = build_track_fe(cfg, build_turnout(cfg), CENTRE_X_M)
    j = len(m.sleeper_x_m) // 2
    cands = stage_candidates(cfg, cfg.sensors, m.sleeper_x_m, m.sleeper_x_m[j], 1.0)
    return cfg, m, j, cands


@lru_cache(maxsize=None)
def healthy_structure():
    """One healthy LinearStructure: its Newmark factorisation is shared by all providers."""
    from pipeline.fe.provider import healthy_structure as hs
    return hs(case()[1])


def standing(m, x, Q=100e3, Y=0.0, y=0.0, rail=0, structure=None):
    w = WheelParams()
    t = np.arange(3) * 1e-4
    o = np.ones(3)
    inp = WheelInput(t, x * o, y * o, (w.mass_kg * GRAVITY_MPS2 - Q) * o, 0 * o, 0 * o, Q * o, Y * o, w)
    return FEResponseProvider(m, [FEWheel("w0_r0", rail, inp)], t, structure=structure or healthy_structure())


def test_snap_into_section_moves_outside_points_to_the_boundary():
    """Unit square: an inside point stays; (1.5, 0.5) goes to (1, 0.5) minus the inset;
    (2, 2) to the corner (1, 1) (exact nearest boundary points)."""
    q = np.array([[[0, 0], [1, 0], [1, 1], [0, 1]]], dtype=float)
    p, moved = snap_into_section([[0.3, 0.4], [1.5, 0.5], [2.0, 2.0]], q, inset_m=1e-6)
    assert np.allclose(p[0], [0.3, 0.4]) and moved[0] == 0
    assert np.allclose(p[1], [1.0, 0.5], atol=2e-6) and p[1, 0] < 1.0
    assert np.allclose(p[2], [1.0, 1.0], atol=2e-6) and moved[2] == pytest.approx(np.sqrt(2), abs=1e-5)


def test_foot_gauge_static_load_vs_two_layer_beam():
    """100 kN standing wheel at mid-crib on rail 0, foot-bottom gauge under it.
    Reference: the two-layer discretely supported Timoshenko track (pipeline.track.dynamics)
    with the same rail (60E1 outline, E), rail seats, sleepers and ballast (plain line), the
    FE model's sleepers and overhang, 24 elements per bay; static solve, M from the element
    end forces; eps = M z_c / (E I). An 8-node brick has constant bending strain along its
    length, so the reference is M averaged over the FE element holding each gauge point
    (trapezoid weights of the gauge). Tolerance 5 %. Measured: -1.6 % (the coarse section's
    I is 1.8 % low). The point value M(x_wheel) z_c / EI is 7.5 % above the FE: the solid
    spreads the wheel load over about the rail height, rounding the moment peak."""
    cfg, m, j, cands = case()
    xs = m.sleeper_x_m
    x_load = 0.5 * (xs[j] + xs[j + 1])
    foot = cands[(cands.face == "foot_bottom") & (cands.rail == 0)].reset_index(drop=True)
    g = int(np.argmin(np.abs(foot.x_m - x_load)))
    assert abs(foot.x_m[g] - x_load) < 1e-9
    gauge = foot.iloc[[g]].reset_index(drop=True)
    pr = standing(m, x_load)
    eps_fe = candidate_measurands(pr, gauge)[1][0, 0]
    rb = rail_beam(cfg.track)
    tr = assemble_track(rb, xs, plain_line_supports(cfg.track, 2), n_rails=2, rail_spacing_m=2 * m.rail_y_m[0],
                        elements_per_bay=24, overhang_m=xs[0] - m.mesh.nodes_m[:, 0].min())
    idx, w = tr.load_vector_indices_weights([x_load], "vertical", 0)
    F = np.zeros(tr.n_dof)
    np.add.at(F, idx[0], -100e3 * w[0])
    M, _ = rail_section_forces(tr, spla.spsolve(tr.K.tocsc(), F))
    xe = np.stack([tr.node_x_m[:-1], tr.node_x_m[1:]], axis=1).ravel()
    Mx = M.ravel()
    zc = rail_section(cfg.track.rail).centroid_m[1]
    terms = measurement_terms(gauge)
    from pipeline.fe.response import response_points
    from pipeline.fe.provider import part_mesh
    rp = response_points(part_mesh(m, m.element_sets["rail0"]), m.materials, terms.points_m)
    ex = m.mesh.nodes_m[m.mesh.elements[m.element_sets["rail0"]][rp.element_ids], 0]
    ref = 0.0
    for (a, b), wt in zip(zip(ex.min(axis=1), ex.max(axis=1)), terms.weight):
        s = np.linspace(a, b, 201)
        ref += wt * np.trapezoid(np.interp(s, xe, Mx), s) / (b - a)
    ref *= zc / (rb.young_Pa * rb.I_vertical_m4)
    assert eps_fe == pytest.approx(ref, rel=0.05)
    point = np.interp(x_load, xe, Mx) * zc / (rb.young_Pa * rb.I_vertical_m4)
    assert 0.85 < eps_fe / point < 1.0


def test_shear_bridge_linear_and_nearly_independent_of_lateral_position():
    """Standing wheel at the crib centre between the bridge's circuits. Linearity: output /
    load constant within 1 % over 20-140 kN (measured 3e-5: the bridge equation's own
    nonlinearity; the FE is linear). Lateral position of the load +-12 mm (the coarse head
    mesh holds the contact point up to about that): the full bridge changes by < 1 %
    (measured 0.34 %: on the FE the load's torsion cancels between the web faces but the
    3-D load path through the head shifts slightly), while one web face's +45 gauge
    alone changes by > 1 %."""
    cfg, m, j, cands = case()
    xs = m.sleeper_x_m
    x_load = 0.5 * (xs[j] + xs[j + 1])
    sb = cands[(cands.kind == "shear_bridge") & (cands.rail == 0)].reset_index(drop=True)
    b = sb.iloc[[int(np.argmin(np.abs(sb.x_m - x_load)))]].reset_index(drop=True)
    per_N = np.array([candidate_measurands(standing(m, x_load, Q), b)[1][0, 0] / Q for Q in (20e3, 60e3, 140e3)])
    assert np.ptp(per_N) / abs(per_N.mean()) < 0.01
    assert abs(per_N[0]) > 1e-9                                       # a real signal (~5.9e-9 per N)
    out = np.array([candidate_measurands(standing(m, x_load, 100e3, y=y), b)[1][0, 0] for y in (-0.012, 0.0, 0.012)])
    assert np.max(np.abs(out / out[1] - 1)) < 0.01
    pt = np.array([[b.x_m[0] - 0.1, m.rail_y_m[0] + 0.00825, rail_section(cfg.track.rail).centroid_m[1]]])
    d = np.array([[np.sqrt(0.5), 0.0, np.sqrt(0.5)]])
    one = [standing(m, x_load, 100e3, y=y).response(pt, "strain", d)[1][0, 0] for y in (0.0, 0.012)]
    assert abs(one[1] / one[0] - 1) > 0.01


def _scenario(kind, x, severity, **extra):
    cls = SwitchRailCrackParams if extra else StructuralParams
    return scenario_of(kind, cls(severity=severity, onset_s=0.0, location_m=float(x), rail=0, **extra))


def test_structural_faults_change_fe_responses_in_expected_direction():
    """Faults through faulted_provider (re-analysis reusing the healthy factors) on the
    FE, standing wheel 100 kN down + 30 kN lateral over the centre sleeper j. Expected:
    pad at 50 % and a voided sleeper raise the rail-foot deflection there (softer support;
    measured +2.2 % and +72 %), the voided sleeper also the sleeper's own deflection
    (+104 %); a loose fastening (pad-top shear x 0.1) raises the lateral rail-foot
    displacement (measured +28 %); a crack (head E x 0.1 over 0.2 m, 40 mm deep) at the wheel raises the
    compressive strain of the head-side gauge in the cracked zone (the head carries the
    same stress with a tenth of the modulus; measured +90 %; the point is on the rail's centre line, clear
    of the lateral bending)."""
    cfg, m, j, cands = case()
    x0 = float(m.sleeper_x_m[j])
    healthy = standing(m, x0, 100e3, Y=30e3)
    def make(sc):
        return faulted_provider(healthy, sc)
    H = rail_section(cfg.track.rail).height_m
    y0 = m.rail_y_m[0]
    pts = np.array([[x0, y0, 0.0], [x0, y0, 0.0], [x0, y0 - 0.25, -0.045], [x0, y0, H - 0.02]])
    dirs = np.array([[0, 0, 1.0], [0, 1.0, 0], [0, 0, 1.0], [1.0, 0, 0]])

    def read(pr):
        dz = pr.response(pts[[0]], "displacement", dirs[[0]])[1][0, 0]
        dy = pr.response(pts[[1]], "displacement", dirs[[1]])[1][0, 0]
        sz = pr.response(pts[[2]], "displacement", dirs[[2]])[1][0, 0]
        eh = pr.response(pts[[3]], "strain", dirs[[3]])[1][0, 0]
        return dz, dy, sz, eh
    h = read(healthy)
    pad = read(make(_scenario("pad_deterioration", x0, 0.5)))
    void = read(make(_scenario("voided_sleeper", x0, 1.0)))
    loose = read(make(_scenario("loose_fastening", x0, 0.9)))
    crack = read(make(_scenario("switch_rail_crack", x0, 0.9, size_m=0.2, depth_m=0.04)))
    assert h[0] < 0 and pad[0] < 1.01 * h[0] and void[0] < 1.3 * h[0]       # deflection (down) larger
    assert h[2] < 0 and void[2] < 1.5 * h[2]                               # the sleeper sinks more
    assert abs(loose[1]) > 1.1 * abs(h[1])                                 # lateral restraint lost
    assert h[3] < 0 and crack[3] < 1.5 * h[3]                              # head compression larger


@lru_cache(maxsize=None)
def modal_provider():
    """Three moving wheels (two on rail 0, one starting later by its x range; one on rail 1,
    lateral forces on all) on the coarse model's first 40 modes."""
    from pipeline.fe.structure import structure_of
    cfg, m, j, cands = case()
    st = structure_of(m, "calibrated", n_modes=40)
    w = WheelParams()
    t = np.arange(160) * 1e-4
    x0 = float(m.sleeper_x_m[j]) - 0.25

    def inp(x_start, Q, Y, f_hz):
        o = np.ones_like(t)
        dz = 2e-5 * np.sin(2 * np.pi * f_hz * t)
        return WheelInput(t, x_start + 30.0 * t, 0 * o, (w.mass_kg * GRAVITY_MPS2 - Q) * o, dz,
                          2e-5 * 2 * np.pi * f_hz * np.cos(2 * np.pi * f_hz * t), Q * o, Y * o, w)
    wheels = [FEWheel("a", 0, inp(x0, 90e3, 10e3, 300.0)),
              FEWheel("b", 0, inp(x0 - 0.1, 70e3, -5e3, 150.0), x_range_m=(x0 + 0.02, np.inf)),
              FEWheel("c", 1, inp(x0 + 0.05, 80e3, 8e3, 220.0))]
    return FEResponseProvider(m, wheels, t, method="modal", structure=st), cands, j


def test_modal_provider_superposition_equals_per_wheel_passages():
    """The provider's modal run (superposed_modal_passages: the wheels' modal states summed,
    then one product with the observation rows) against the per-wheel run it replaced
    (_run_each: one simulate_fe_passage per wheel recording the rows, summed), for strain
    and acceleration rows of the candidates near the wheels; wheel b starts 40 steps
    into the record. Reference: _run_each; tolerance 1e-9 of each field's peak (measured
    5e-16 strain, 6e-15 acceleration)."""
    p, cands, j = modal_provider()
    terms = measurement_terms(cands)
    S = {"u": p._operator(terms.points_m[terms.quantity == "strain"], "strain",
                          terms.directions[terms.quantity == "strain"]),
         "a": p._operator(terms.points_m[terms.quantity == "acceleration"], "acceleration",
                          terms.directions[terms.quantity == "acceleration"])}
    fast = p._run(S)
    offsets = [i0 for _, i0, _ in p.passage_results]
    ref = p._run_each(S)
    assert offsets[1] > 0
    for k in S:
        assert np.abs(fast[k] - ref[k]).max() < 1e-9 * np.abs(ref[k]).max()


def test_combined_response_equals_combining_the_point_responses():
    """candidate_measurands through the FE provider's combined_response (gauge points summed
    into bridge arms, accelerometer terms into candidates, on the observation rows before
    the passage) against the generic path (per-point responses combined afterwards, as for
    any ResponseProvider). Reference: the generic path on the same provider; tolerance
    1e-9 of each candidate's peak (measured up to 3e-10 for a shear bridge whose output
    is a small difference of its arms' strains; ~1e-12 of each kind's peak). A provider
    derived by modified() reuses the operators (no new point location)."""
    p, cands, j = modal_provider()

    class Plain:                      # the FE provider seen through the protocol only
        def __init__(self, inner):
            self.inner = inner

        def response(self, *a):
            return self.inner.response(*a)

    t1, fast = candidate_measurands(p, cands)
    t2, ref = candidate_measurands(Plain(p), cands)
    np.testing.assert_array_equal(t1, t2)
    peak = np.abs(ref).max(axis=1, keepdims=True)
    assert np.all(np.abs(fast - ref) <= 1e-9 * peak)
    q = p.modified(wheels=p.wheels[:1])
    assert q._ops is p._ops
    calls = []
    q._operator = lambda *a, **k: calls.append(a)
    candidate_measurands(q, cands)
    assert calls == []
