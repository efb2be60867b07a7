"""Fault scenarios: stable ids and labels, the wheel-flat impact model, structural faults."""

import json
import re

import numpy as np
import pytest
from scipy import signal as sps

from pipeline.config import load_config
from pipeline.config.sensors_section import FaultScenarioConfig, SensorsConfig
from pipeline.faults.scenario import build_scenarios, labels_table
from pipeline.faults.sensor import sensor_faults_for
from pipeline.faults.vehicle import WheelFlatModel, flat_depth_m, flat_profile_m, wheel_flat_force
from pipeline.sensors.provider import WheelRailInput
from tests.support.beam_track import BeamTrackResponse, apply_structural_fault, beam_track_model
from pipeline.track.model import plain_line_supports
from pipeline.track.section import rail_section

CFG = load_config()
SEC = rail_section("60E1")
IDS = ["SG0_a", "SG0_b", "AC0_c"]


def test_ids_stable_unique_and_labels_match():
    """Same parameters -> same id (a hash, independent of order and run); any parameter
    change -> a new id; ids are valid partition names; the labels table has one row per
    scenario with its kind, location (absolute), severity, onset and the parameters."""
    sec = SensorsConfig()
    a = build_scenarios(sec, 5.0, IDS)
    b = build_scenarios(sec, 5.0, IDS)
    assert [s.scenario_id for s in a] == [s.scenario_id for s in b]
    assert len({s.scenario_id for s in a}) == len(a) == 1 + len(sec.faults)
    assert all(re.match(r"^[A-Za-z0-9_.\-]+$", s.scenario_id) for s in a)
    moved = build_scenarios(sec, 5.3, IDS)
    assert {s.scenario_id for s in moved if s.category == "structural"}.isdisjoint(
        {s.scenario_id for s in a if s.category == "structural"})
    lab = labels_table(a)
    assert list(lab.columns) == ["scenario_id", "fault_kind", "category", "location_m", "severity",
                                 "severity_unit", "onset_s", "params"]
    assert lab.fault_kind.tolist() == ["healthy"] + [f.kind for f in sec.faults]
    pad = lab[lab.fault_kind == "pad_deterioration"].iloc[0]
    assert pad.location_m == 5.0 and pad.severity == 0.7 and json.loads(pad.params)["rail"] == 0
    two = SensorsConfig(faults=(FaultScenarioConfig(kind="voided_sleeper", severities=(0.3, 0.9)),))
    s2 = build_scenarios(two, 0.0, IDS)
    assert [s.severity for s in s2] == [0.0, 0.3, 0.9]
    with pytest.raises(ValueError, match="duplicate"):
        build_scenarios(SensorsConfig(faults=(FaultScenarioConfig(kind="gain", severities=(0.1, 0.1)),)), 0.0, IDS)
    with pytest.raises(ValueError, match="sensor_id"):
        build_scenarios(SensorsConfig(faults=(FaultScenarioConfig(kind="bias", sensor_id="nope"),)), 0.0, IDS)


def test_sensor_fault_scenarios_map_to_sensor_faults():
    """A bias scenario becomes the sensor-model fault on the named channel, offset = severity."""
    sec = SensorsConfig(include_healthy=False,
                        faults=(FaultScenarioConfig(kind="bias", severities=(2e-5,), onset_s=0.1, sensor_id="SG0_b"),))
    (s,) = build_scenarios(sec, 0.0, IDS)
    (f,) = sensor_faults_for(s, IDS)
    assert (f.kind, f.channel, f.onset_s, f.effect.params()) == ("bias", 1, 0.1, {"offset": 2e-5})


def test_flat_depth_and_profile():
    """Reference: the exact sagitta of a chord L on a circle R, R - sqrt(R^2 - L^2/4); the
    fresh flat's small-angle d = L^2/(8 R) agrees within 0.1 % for L = 50 mm, R = 0.46 m; a
    rounded flat sqrt(2) L long has the same depth (Jergéus). The rounded profile is 0 at
    the flat's ends, d/2 at L/4, d at L/2, and repeats every 2 pi R."""
    R, L = 0.46, 0.05
    assert flat_depth_m(L, R, rounded=False) == pytest.approx(R - np.sqrt(R * R - L * L / 4), rel=1e-3)
    assert flat_depth_m(np.sqrt(2) * L, R) == pytest.approx(flat_depth_m(L, R, rounded=False), rel=1e-12)
    d = flat_depth_m(L, R)
    s = np.array([0.0, L / 4, L / 2, L, 2 * np.pi * R + L / 2])
    assert np.allclose(flat_profile_m(s, L, R), [0.0, d / 2, d, 0.0, d], atol=1e-15)


def _linear_reference(t, v, L, q0, m: WheelFlatModel):
    """Linearised model (Hertz tangent stiffness 3/2 Q0/delta0) by scipy.signal.lsim."""
    delta0 = (q0 / m.hertz_N_per_m1p5) ** (2 / 3)
    kh = 1.5 * q0 / delta0
    A = np.array([[0, 1, 0, 0], [-kh / m.m_unsprung_kg, 0, kh / m.m_unsprung_kg, 0], [0, 0, 0, 1],
                  [kh / m.m_track_kg, 0, -(kh + m.k_track_N_per_m) / m.m_track_kg, -m.c_track_N_s_per_m / m.m_track_kg]])
    B = np.array([[0], [-kh / m.m_unsprung_kg], [0], [kh / m.m_track_kg]])
    C = np.array([[-kh, 0, kh, 0]])
    D = np.array([[-kh]])
    r = flat_profile_m(v * t, L, m.wheel_radius_m, 0.0)
    _, y, _ = sps.lsim((A, B, C, D), r, t)
    return y


def test_wheel_flat_force_vs_linear_system_and_contact_loss():
    """References: (a) for a small flat (L = 3 mm, d = 1.2 um; force change ~2 % of Q0) the
    nonlinear Hertz model equals the linearised two-mass system solved independently by
    scipy.signal.lsim within 2 % of the peak; (b) a 50 mm flat at 40 km/h unloads the wheel
    completely (contact loss: Q - Q0 = -Q0 exactly) and then hits with a peak increment of
    the order of the static load (measured +98 kN on 54.5 kN)."""
    m = WheelFlatModel()
    t = np.arange(0.0, 0.02, 2e-5)
    got = wheel_flat_force(t, 11.11, 0.003, 54.5e3, m)
    ref = _linear_reference(t, 11.11, 0.003, 54.5e3, m)
    assert 0.005 * 54.5e3 < np.max(np.abs(ref)) < 0.05 * 54.5e3
    assert np.max(np.abs(got - ref)) < 0.02 * np.max(np.abs(ref))
    tt = np.arange(0.0, 0.08, 1e-4)
    big = wheel_flat_force(tt, 11.11, 0.05, 54.5e3, m, start_m=0.1)
    assert big.min() == -54.5e3
    assert 0.5 * 54.5e3 < big.max() < 4 * 54.5e3
    assert np.all(big[tt * 11.11 < 0.1] == pytest.approx(0.0, abs=1e-6))


def _provider(wheel_x=0.0, Q=100e3, Y=0.0):
    track = beam_track_model(CFG, 0.0, 0.9, elements_per_bay=8)
    t = np.array([0.0, 1.0])
    w = WheelRailInput(t, np.full((1, 2), wheel_x), np.array([0]), np.full((1, 2), Q), np.full((1, 2), Y),
                       np.zeros((1, 2)))
    return track, BeamTrackResponse(track, SEC, w, method="static")


def _scenario(kind, severity, x=0.0, **extra):
    sec = SensorsConfig(include_healthy=False,
                        faults=(FaultScenarioConfig(kind=kind, location_m=x, severities=(severity,), **extra),))
    return build_scenarios(sec, 0.0, IDS)[0]


def test_structural_faults_change_responses_in_the_expected_direction():
    """The beam-track test fixture's faults (tests/support/beam_track.py). Physical expectations on the beam track (static 100 kN over the faulty seat):
    deteriorated pad (70 % loss) -> rail deflection over it larger, sleeper deflection
    smaller (less load reaches it); voided sleeper (90 %) -> rail deflection larger, sleeper
    deflection 1.79 times (the neighbours take load; asserted > 1.5); loose fastening (80 %) -> lateral rail deflection under a lateral 20 kN load
    larger; crack (30 % E loss over 50 mm) -> foot strain at it larger by ~1/(1 - 0.3) =
    1.43 (same moment, softer section; within 5 %), and nearly unchanged 0.15 m away (measured -5 %, asserted within 10 %)."""
    sup = plain_line_supports(CFG.track, 2)
    track, base = _provider()
    y0 = track.rail_y_m[0]
    rail_pt = np.array([[0.0, y0, 0.1]])
    sl_pt = np.array([[0.0, y0 + 0.25, -0.045]])
    up = np.array([[0.0, 0.0, 1.0]])

    def disp(p, pt, d=up):
        return p.response(pt, "displacement", d)[1][0, 0]

    pad = apply_structural_fault(base, _scenario("pad_deterioration", 0.7), sup)
    assert disp(pad, rail_pt) < 1.1 * disp(base, rail_pt) < 0      # downwards: more negative
    assert abs(disp(pad, sl_pt)) < abs(disp(base, sl_pt))
    void = apply_structural_fault(base, _scenario("voided_sleeper", 0.9), sup)
    assert disp(void, rail_pt) < 1.1 * disp(base, rail_pt)
    assert abs(disp(void, sl_pt)) > 1.5 * abs(disp(base, sl_pt))      # measured 1.79x
    _, lat = _provider(Q=100e3, Y=20e3)
    side = np.array([[0.0, 1.0, 0.0]])
    loose = apply_structural_fault(lat, _scenario("loose_fastening", 0.8), sup)
    assert abs(disp(loose, rail_pt, side)) > 1.1 * abs(disp(lat, rail_pt, side))
    _, crib = _provider(wheel_x=0.3)
    crack = apply_structural_fault(crib, _scenario("switch_rail_crack", 0.3, x=0.3, size_m=0.05), sup)
    foot = np.array([[0.3, y0, 0.0], [0.45, y0, 0.0]])
    along = np.array([[1.0, 0.0, 0.0]] * 2)
    e0 = crib.response(foot, "strain", along)[1][:, 0]
    e1 = crack.response(foot, "strain", along)[1][:, 0]
    assert e1[0] / e0[0] == pytest.approx(1 / 0.7, rel=0.05)
    assert e1[1] / e0[1] == pytest.approx(1.0, rel=0.10)   # measured 0.95
