"""Jenkins et al. (1974) impact loads and their parameters (pipeline.mbs.impact).

References and tolerances:
* P1 and P2 against a hand evaluation of the formulas (REFERENCE.md) with typical numbers
  (rtol 1e-12), and against their own mechanical models solved independently: P2 the peak
  spring force of the combined mass after momentum sharing (closed form of the damped
  oscillator; exact without damping, within 1 % at 5 % damping, the formula's
  first-order damping term), P1 and P2 by time integration of the two-mass model
  (scipy solve_ivp; P1 within 0.5 %, P2 within 3 % with a stiff contact spring);
* the linearised Hertz stiffness against the sphere-on-flat closed form (Johnson 1985,
  eq. 4.23: delta^3 = 9 N^2 / (16 R E*^2), k = 1.5 N / delta; rtol 1e-6);
* the single-DOF fit recovering a mass-spring-damper from its own closed-form receptance
  (rtol 1e-9), and the MBS plain-line track's fitted stiffness equal to its quasi-static
  point stiffness (2 %);
* the dip angle of a synthetic piecewise-linear and a rounded trajectory (1e-12; 3 %).
The validation test compares the MBS peak Q at the crossing with Jenkins' P2 (issue #22:
within 25 %).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pipeline.config import load_config
from pipeline.mbs import impact
from pipeline.track.model import plain_track_model
from pipeline.track.receptance import receptance
from tests.scripts import load_script


# ------------------------------------------------------------------- formulas by hand

def test_p2_against_a_hand_evaluation():
    # P0 50 kN, 2 alpha 0.02 rad, V 20 m/s, M_u 500 kg, M_t 245 kg, K_t 150 MN/m,
    # C_t 55.4 kN s/m: sqrt(500/745) = 0.819232, sqrt(150e6 * 745) = 334290.3,
    # pi 55.4e3 / (4 * 334290.3) = 0.130156, sqrt(150e6 * 500) = 273861.28;
    # 0.02 * 20 * 0.819232 * (1 - 0.130156) * 273861.28 = 78063 N
    mu, mt, kt, ct = 500.0, 245.0, 150e6, 55.4e3
    by_hand = 50e3 + 0.4 * math.sqrt(mu / (mu + mt)) * (
        1 - math.pi * ct / (4 * math.sqrt(kt * (mu + mt)))) * math.sqrt(kt * mu)
    assert by_hand == pytest.approx(50e3 + 78063, abs=2.0)
    assert impact.jenkins_p2_N(50e3, 0.02, 20.0, mu, mt, kt, ct) == pytest.approx(by_hand, rel=1e-12)


def test_p1_against_a_hand_evaluation():
    # k_H 1.4 GN/m, m_e 30 kg, m_u 500 kg: sqrt(1.4e9 * 30 / (1 + 30/500)) = 199056 N s/m;
    # 0.4 m/s of it is 79622 N
    assert impact.jenkins_p1_N(50e3, 0.02, 20.0, 1.4e9, 30.0, 500.0) == pytest.approx(
        50e3 + 0.4 * math.sqrt(1.4e9 * 30 / (1 + 30 / 500)), rel=1e-12)
    assert impact.jenkins_p1_N(0.0, 0.02, 20.0, 1.4e9, 30.0, 500.0) == pytest.approx(79622, abs=2)


@pytest.mark.parametrize("bad", [dict(unsprung_mass_kg=0.0), dict(track_mass_kg=-1.0),
                                 dict(track_stiffness_N_per_m=np.nan), dict(track_damping_N_s_per_m=-5.0)])
def test_p2_rejects_bad_parameters(bad):
    args = dict(static_load_N=50e3, dip_angle_rad=0.02, speed_mps=20.0, unsprung_mass_kg=500.0,
                track_mass_kg=245.0, track_stiffness_N_per_m=150e6, track_damping_N_s_per_m=55e3)
    args.update(bad)
    with pytest.raises(ValueError, match=next(iter(bad))):
        impact.jenkins_p2_N(**args)


# ------------------------------------------------------------ formulas by their models

@pytest.mark.parametrize("zeta", [0.0, 0.02, 0.05])
def test_p2_is_the_combined_mass_peak_spring_force(zeta):
    """Exact peak of K x for the oscillator M x'' + C x' + K x = 0, x'(0) = v0:
    x_max = v0/w exp(-zeta/sqrt(1-zeta^2) atan(sqrt(1-zeta^2)/zeta))."""
    mu, mt, kt, dv = 900.0, 300.0, 146e6, 0.3
    m = mu + mt
    ct = 2 * zeta * math.sqrt(kt * m)
    v0 = dv * mu / m
    w = math.sqrt(kt / m)
    decay = 1.0 if zeta == 0 else math.exp(-zeta / math.sqrt(1 - zeta ** 2)
                                           * math.atan(math.sqrt(1 - zeta ** 2) / zeta))
    exact = kt * v0 / w * decay
    p2 = impact.jenkins_p2_N(0.0, dv, 1.0, mu, mt, kt, ct)
    assert p2 == pytest.approx(exact, rel=1e-12 if zeta == 0 else 0.01)


def _two_mass_peaks(mu, mt, kc, kt, ct, dv, t_end):
    """Wheel mass mu at -dv (down) onto the track mass mt at rest, a linear contact spring
    kc between them, the track on kt, ct: peak contact force and peak track spring force."""
    def rhs(_t, y):
        zu, zt, vu, vt = y
        fc = kc * (zt - zu)                      # compression positive: pushes the wheel up
        return [vu, vt, fc / mu, (-fc - kt * zt - ct * vt) / mt]
    sol = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0, -dv, 0.0], method="DOP853",
                    rtol=1e-10, atol=1e-14, max_step=2e-6)
    zu, zt = sol.y[0], sol.y[1]
    return float(np.max(kc * (zt - zu))), float(np.max(-kt * zt))


def test_p1_and_p2_against_the_two_mass_model_integrated():
    mu, me, kc, dv = 900.0, 27.0, 1.2e9, 0.3
    # P1: the contact spring's first peak, before the track spring acts (kt -> 0)
    p1_num, _ = _two_mass_peaks(mu, me, kc, 0.0, 0.0, dv, 2e-3)
    assert p1_num == pytest.approx(impact.jenkins_p1_N(0.0, dv, 1.0, kc, me, mu), rel=0.005)
    # P2: the track spring's peak, the masses moving together on a much stiffer contact
    mt, kt, ct = 300.0, 146e6, 40e3
    _, p2_num = _two_mass_peaks(mu, mt, 1e11, kt, ct, dv, 0.02)
    assert p2_num == pytest.approx(impact.jenkins_p2_N(0.0, dv, 1.0, mu, mt, kt, ct), rel=0.03)


# ----------------------------------------------------------------------- Hertz spring

def test_hertz_linear_stiffness_sphere_on_flat():
    r, e, nu, n = 0.46, 210e9, 0.3, 60e3
    e_star = e / (2 * (1 - nu ** 2))
    delta = (9 * n ** 2 / (16 * r * e_star ** 2)) ** (1 / 3)
    # wheel radius r along, coned across; rail crown r across, straight along: A = B = 1/(2r)
    k = impact.hertz_linear_stiffness_N_per_m(n, r, r, e, nu)
    assert k == pytest.approx(1.5 * n / delta, rel=1e-6)


# ------------------------------------------------------------------------ SDOF fit

@pytest.mark.parametrize("damping_at_hz", [None, 50.0])
def test_sdof_fit_recovers_a_mass_spring_damper(damping_at_hz):
    m, k, c = 320.0, 146e6, 1.3e5
    f = np.geomspace(5, 200, 60)
    fit = impact.fit_sdof_receptance(f, impact.sdof_receptance(f, m, k, c), (10.0, 80.0),
                                     damping_at_hz=damping_at_hz)
    assert (fit.mass_kg, fit.stiffness_N_per_m, fit.damping_N_s_per_m) == pytest.approx(
        (m, k, c), rel=1e-9)
    assert fit.max_relative_error < 1e-9
    assert fit.resonance_hz == pytest.approx(math.sqrt(k / m) / (2 * math.pi), rel=1e-9)


def test_sdof_fit_rejects_a_band_without_data():
    f = np.geomspace(5, 200, 60)
    with pytest.raises(ValueError, match="band_hz"):
        impact.fit_sdof_receptance(f, impact.sdof_receptance(f, 1.0, 1.0, 1.0), (300.0, 400.0))


@pytest.fixture(scope="module")
def plain_track():
    return plain_track_model(load_config(), n_sleepers=61, n_rails=1, elements_per_bay=2)


def test_track_fit_stiffness_is_the_quasi_static_point_stiffness(plain_track):
    fit = impact.track_equivalent_sdof(plain_track, 0.0, 0, unsprung_mass_kg=900.0)
    static = 1.0 / abs(receptance(plain_track, [0.5], [0.0])[0, 0])
    assert fit.stiffness_N_per_m == pytest.approx(static, rel=0.02)
    assert fit.mass_kg > 0 and fit.damping_N_s_per_m > 0


def test_p1_effective_mass_is_mass_like_at_its_frequency(plain_track):
    kh, mu = 1.2e9, 900.0
    me, f1 = impact.effective_mass_at_p1(plain_track, 0.0, 0, kh, mu)
    # the P1 frequency is the Hertz spring's on the two masses, and m_e reproduces the
    # track's real dynamic stiffness there
    assert f1 == pytest.approx(math.sqrt(kh * (1 / me + 1 / mu)) / (2 * math.pi), rel=0.01)
    d = 1 / receptance(plain_track, [f1], [0.0])[0, 0]
    assert -d.real / (2 * math.pi * f1) ** 2 == pytest.approx(me, rel=0.02)


# ----------------------------------------------------------------------- dip angle

def test_dip_angle_of_a_piecewise_linear_trajectory():
    x = np.linspace(-0.5, 0.5, 201)
    x0, s1, s2 = 0.1, -0.008, 0.014
    z = np.where(x < x0, s1 * (x - x0), s2 * (x - x0)) + 0.46
    d = impact.dip_angle_rad(x, z, fit_length_m=0.2)
    assert d.x_min_m == pytest.approx(x0, abs=1e-12)
    assert (d.slope_before, d.slope_after) == pytest.approx((s1, s2), rel=1e-9)
    assert d.angle_rad == pytest.approx(math.atan(s2) - math.atan(s1), rel=1e-12)


def test_dip_angle_of_a_rounded_trajectory():
    """The V rounded by a parabola over +-10 mm: the fits over 0.2 m see the straight
    slopes within a few per cent."""
    x = np.linspace(-0.5, 0.5, 1001)
    s1, s2, h = -0.008, 0.014, 0.01
    lin = np.where(x < 0, s1 * x, s2 * x)
    par = s1 * x + (s2 - s1) * (x + h) ** 2 / (4 * h)
    z = np.where(np.abs(x) < h, par, lin)
    d = impact.dip_angle_rad(x, z, fit_length_m=0.2, search_range_m=(-0.3, 0.3))
    assert d.angle_rad == pytest.approx(math.atan(s2) - math.atan(s1), rel=0.03)


def test_dip_angle_needs_samples_on_both_sides():
    x = np.linspace(0, 1, 50)
    with pytest.raises(ValueError, match="fit_length_m"):
        impact.dip_angle_rad(x, x, fit_length_m=0.2)     # lowest point at the first sample


# ------------------------------------------------------------------- MBS vs Jenkins

@pytest.fixture(scope="module")
def crossing_study():
    """The study's setup (through route, facing) and the geometric dip of the crossing:
    the leading crossing-side wheel's path in a quasi-static 2 m/s passage."""
    s = load_script("crossing_impact_study")
    cfg, layout, track, veh, side, rail = s.crossing_setup("through", "facing", 10.0)
    dt = cfg.mbs.time_step_s
    res, _ = s.run_crossing_passage(s.at_speed(cfg, 2.0), layout, track, veh, 2.0, dt,
                                    before_m=1.0, after_m=0.6, bogie_axles=1)
    b = veh.geometry.contact_semi_spacing_m
    dip = s.dip_of(s.wheel_path(res, track.crossing_tnp_s_m, side, 0, b), 0.1)
    return s, cfg, layout, track, veh, side, rail, dip


@pytest.mark.validation
@pytest.mark.parametrize("speed_mps", [
    10.0,
    pytest.param(30.0, marks=pytest.mark.xfail(
        strict=True, reason="issue #22 not met at 30 m/s: MBS nose peak 1.40 x Jenkins P2 "
                            "(scripts/crossing_impact_study.py docstring)")),
])
def test_mbs_nose_peak_against_jenkins_p2(crossing_study, speed_mps):
    """Issue #22: the MBS peak Q on the nose (leading axle, crossing-side wheel, default
    steps: 1 ms, 0.5 ms in the crossing zone) within 25 % of Jenkins' P2 for the dip angle
    of the MBS wheel path and the MBS model's M_u, M_t, K_t, C_t. Holds at 10 m/s (1.20);
    not at 30 m/s (1.40, strict xfail: it fails once the comparison is met, and the mark
    must go)."""
    s, cfg, layout, track, veh, side, rail, dip = crossing_study
    res, _ = s.run_crossing_passage(s.at_speed(cfg, speed_mps), layout, track, veh, speed_mps,
                                    cfg.mbs.time_step_s)
    lead = s.wheel_path(res, track.crossing_tnp_s_m, side, 0, veh.geometry.contact_semi_spacing_m)
    x = lead.x_m
    p0 = float(lead.Q_N[(x >= s.P0_WINDOW_M[0]) & (x <= s.P0_WINDOW_M[1])].mean())
    assert p0 == pytest.approx(veh.total_mass_kg * 9.81 / 8, rel=0.03)   # the static wheel load
    par = s.track_parameters(cfg, layout, "through", rail,
                             track.crossing_tnp_s_m + s.TRANSFER_S_FROM_TNP_M, p0, veh)
    p2 = s.p2_of(par, p0, dip.angle_rad, speed_mps)
    peak = float(lead.Q_nose_N.max())
    assert peak / p2 == pytest.approx(1.0, abs=0.25), (peak, p2, dip.angle_rad)
