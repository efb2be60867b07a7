"""Receptance of the finite track (pipeline.track.receptance) against the independent
infinite periodic model (pipeline.track.periodic) and REFERENCE.md's published numbers.

Track: REFERENCE.md's first ballasted set (UIC60, pad 300 MN/m eta 0.25, half sleeper
162 kg, ballast 50 MN/m eta 1.0, spacing 0.6 m).  Lateral (assumed, from configs
default): pad 75 MN/m (two 150 MN/m pads in series), ballast 20 MN/m, same loss factors,
kappa_lateral 0.54, I_z 512.3 cm^4; lateral bending is uncoupled from torsion in both
models (lateral pad at the shear centre).

Comparisons exclude +-8 % bands around the pinned-pinned frequencies (vertical 1068 and
2863 Hz, lateral 555 and 1967 Hz): there the Floquet wave has nodes at the supports and
zero group velocity, the undamped rail gives very sharp features whose height depends on
the model's length and mesh.
"""

import numpy as np
import pytest

from pipeline.track.dynamics import (RailSection, SupportParams, assemble_track, extend_sleepers,
                                     sleeper_positions)
from pipeline.track.periodic import (PeriodicTrack, infinite_timoshenko_receptance,
                                     periodic_receptance, pinned_pinned_frequency_hz)
from pipeline.track.receptance import (peak_frequencies_hz, receptance,
                                       receptance_table)

RAIL = RailSection.uic60()
SPACING = 0.6
SECTION = {"vertical": (210e9 * 3038.3e-8, 0.40 * 81e9 * 76.70e-4, 7850 * 3038.3e-8),
           "lateral": (210e9 * 512.3e-8, 0.54 * 81e9 * 76.70e-4, 7850 * 512.3e-8)}
RHOA = 7850 * 76.70e-4
SEAT = {"vertical": (300e6, 50e6), "lateral": (75e6, 20e6)}
SUPPORTS = SupportParams(pad_vertical_N_per_m=300e6, ballast_vertical_N_per_m=50e6, sleeper_mass_kg=162.0,
                         pad_lateral_N_per_m=75e6, ballast_lateral_N_per_m=20e6,
                         pad_vertical_loss_factor=0.25, ballast_vertical_loss_factor=1.0,
                         pad_lateral_loss_factor=0.25, ballast_lateral_loss_factor=1.0)
ALPHA_PER_S = 3000.0


def periodic_track(direction):
    EI, kGA, rhoI = SECTION[direction]
    pad, ballast = SEAT[direction]
    return PeriodicTrack(EI, kGA, RHOA, rhoI, SPACING, pad, 162.0, ballast, 0.25, 1.0)


def pinned_pinned(direction, mode=1):
    EI, kGA, rhoI = SECTION[direction]
    return pinned_pinned_frequency_hz(EI, kGA, RHOA, rhoI, SPACING, mode)


def away_from_pinned_pinned(f, direction, band=0.08):
    return np.all([np.abs(f / pinned_pinned(direction, m) - 1) > band for m in (1, 2)], axis=0)


def finite_track(region_m, absorbing_m, elements_per_bay, alpha=ALPHA_PER_S):
    """Sleepers over +-region_m around x = 0, plus the absorbing layer outside it."""
    n = int(round(2 * region_m / SPACING)) + 1
    x = extend_sleepers(sleeper_positions(n, SPACING, -region_m), absorbing_m)
    return assemble_track(RAIL, x, SUPPORTS, elements_per_bay=elements_per_bay,
                          absorbing_length_m=absorbing_m, absorbing_alpha_per_s=alpha)


F_HZ = np.geomspace(10.0, 2000.0, 240)
X_LOAD = np.array([0.0, 0.3])  # over a sleeper, mid-span


@pytest.fixture(scope="module")
def fe_and_periodic():
    """FE: +-9 m region, 15 m absorbing layers, 12 elements per bay (5 000 DOF), splu."""
    track = finite_track(9.0, 15.0, 12)
    out = {}
    for direction in ("vertical", "lateral"):
        fe = receptance(track, F_HZ, X_LOAD, direction=direction)
        per = np.stack([periodic_receptance(periodic_track(direction), F_HZ, x) for x in X_LOAD], 1)
        out[direction] = (fe, per)
    return out


def test_periodic_model_without_supports_equals_infinite_timoshenko_beam():
    """Reference: closed-form Green's function of the free infinite Timoshenko beam (Graff 1975),
    point and transfer receptance, rail loss factor 0.02 (needed for outgoing waves in the
    Floquet split); tol 1e-9 rel at 10-3000 Hz."""
    EI, kGA, rhoI = SECTION["vertical"]
    eta = 0.02
    free = PeriodicTrack(EI, kGA, RHOA, rhoI, SPACING, 0.0, 162.0, 50e6, rail_loss_factor=eta)
    f = np.array([10.0, 100.0, 1000.0, 3000.0])
    x = np.array([0.1, 0.5, 1.3, -2.0])
    got = periodic_receptance(free, f, 0.1, x)
    exact = np.stack([infinite_timoshenko_receptance(EI * (1 + 1j * eta), kGA * (1 + 1j * eta), RHOA, rhoI,
                                                     f, xi - 0.1) for xi in x], 1)
    assert np.allclose(got, exact, rtol=1e-9, atol=0)


def test_vertical_receptance_fe_vs_periodic(fe_and_periodic):
    """Reference: infinite periodic Floquet model.  Over a sleeper and at mid-span: the
    full-track and rail-on-pad resonance frequencies within 2 % (measured 0.02 %); |alpha|
    within 5 % from 10 to 2000 Hz outside the pinned-pinned band (measured 2.5 % over a
    sleeper at 1175 Hz, 1.3 % mid-span)."""
    fe, per = fe_and_periodic["vertical"]
    away = away_from_pinned_pinned(F_HZ, "vertical")
    for j in range(2):
        peaks_fe = peak_frequencies_hz(F_HZ, np.abs(fe[:, j]))[:2]
        peaks_per = peak_frequencies_hz(F_HZ, np.abs(per[:, j]))[:2]
        assert np.allclose(peaks_fe, peaks_per, rtol=0.02)
        err = np.abs(np.abs(fe[away, j]) / np.abs(per[away, j]) - 1)
        assert err.max() < 0.05


def test_vertical_receptance_vs_published_numbers(fe_and_periodic):
    """Reference: REFERENCE.md (set 1, discrete Timoshenko two-layer model, over a sleeper):
    peaks near 76 Hz and 493 Hz within 5 % (measured 76.1, 492.6 Hz); 7.7e-9 m/N at 20 Hz
    within 5 % (measured 7.67e-9); the pinned-pinned peak in the mid-span receptance within
    5 % of the published 1050-1070 Hz range and within 1 % of the closed-form simply
    supported Timoshenko span (1067.9 Hz; measured 1075 Hz, the finite model splits the
    sharp peak into 1035 and 1075 Hz)."""
    fe, _ = fe_and_periodic["vertical"]
    peaks = peak_frequencies_hz(F_HZ, np.abs(fe[:, 0]))
    assert peaks[0] == pytest.approx(76.0, rel=0.05)
    assert peaks[1] == pytest.approx(493.0, rel=0.05)
    assert np.interp(20.0, F_HZ, np.abs(fe[:, 0])) == pytest.approx(7.7e-9, rel=0.05)
    band = (F_HZ > 950) & (F_HZ < 1200)
    mid = np.abs(fe[:, 1])
    f_pp = peak_frequencies_hz(F_HZ[band], mid[band])
    f_pp = f_pp[np.argmax(np.interp(f_pp, F_HZ, mid))]
    assert 1050 * 0.95 < f_pp < 1070 * 1.05
    assert f_pp == pytest.approx(pinned_pinned("vertical"), rel=0.01)


def test_lateral_receptance_fe_vs_periodic(fe_and_periodic):
    """Reference: the lateral version of the periodic model (uncoupled lateral bending).
    Resonances within 2 % (measured 47.5 and 252.8 Hz in both); |alpha| within 5 % from 10 to
    2000 Hz outside the lateral pinned-pinned bands (measured 1.6 % over a sleeper, 0.9 %
    mid-span)."""
    fe, per = fe_and_periodic["lateral"]
    away = away_from_pinned_pinned(F_HZ, "lateral")
    for j in range(2):
        assert np.allclose(peak_frequencies_hz(F_HZ, np.abs(fe[:, j]))[:2],
                           peak_frequencies_hz(F_HZ, np.abs(per[:, j]))[:2], rtol=0.02)
        err = np.abs(np.abs(fe[away, j]) / np.abs(per[away, j]) - 1)
        assert err.max() < 0.05


def test_absorbing_ends_short_model_matches_much_longer_one():
    """Reference: a much longer model (+-90 m region, 30 m absorbing layers).  A short model
    (+-6 m region and 12 m graded absorbing layers, alpha_max 3000 1/s) matches it within 2 %
    vertically (measured 0.5 %) and 5 % laterally (measured 2.4 %), 10-3000 Hz outside the
    pinned-pinned bands; the same 36 m model without the layer is off by > 20 %
    (measured 67 %), so the layer is what removes the end reflections.  8 elements per
    bay in all three; banded solver."""
    f = np.geomspace(10.0, 3000.0, 100)
    short = finite_track(6.0, 12.0, 8)
    bare = finite_track(6.0, 12.0, 8, alpha=0.0)
    long = finite_track(90.0, 30.0, 8)
    for direction, tol in (("vertical", 0.02), ("lateral", 0.05)):
        away = away_from_pinned_pinned(f, direction)
        ref = receptance(long, f, X_LOAD, direction=direction, method="banded")
        err = np.abs(np.abs(receptance(short, f, X_LOAD, direction=direction, method="banded")) / np.abs(ref) - 1)
        assert err[away].max() < tol
        if direction == "vertical":
            err_bare = np.abs(np.abs(receptance(bare, f, X_LOAD, direction=direction, method="banded")) / np.abs(ref) - 1)
            assert err_bare[away].max() > 0.2


def test_transfer_receptance_is_reciprocal_and_solvers_agree():
    """Reference: Maxwell-Betti reciprocity, alpha(x1 <- x2) = alpha(x2 <- x1) for the symmetric
    D(w) (tol 1e-10 rel); splu and LAPACK banded LU give the same answer (tol 1e-10 rel)."""
    track = finite_track(3.0, 6.0, 4)
    f = np.array([50.0, 700.0, 2500.0])
    x = np.array([-0.7, 0.0, 0.45])
    a = receptance(track, f, x, x)
    assert np.allclose(a, a.transpose(0, 2, 1), rtol=1e-10, atol=0)
    b = receptance(track, f, x, x, method="banded")
    assert np.allclose(a, b, rtol=1e-10, atol=1e-10 * np.abs(a).max())


def test_viscous_equivalent_matches_hysteretic_at_reference_frequency():
    """Reference: c = eta k / w_ref makes i w c = i eta k exactly at w = w_ref, so the two
    damping forms give the same receptance there (tol 1e-10); at 10 Hz the viscous form
    has far less damping and the magnitudes differ by > 5 %."""
    track = finite_track(3.0, 6.0, 4)
    f_ref = 493.0
    hyst = receptance(track, [f_ref, 10.0], [0.0])
    visc = receptance(track, [f_ref, 10.0], [0.0], damping="viscous", omega_ref_rad_per_s=2 * np.pi * f_ref)
    assert visc[0, 0] == pytest.approx(hyst[0, 0], rel=1e-10)
    assert abs(abs(visc[1, 0]) / abs(hyst[1, 0]) - 1) > 0.05


def test_receptance_table_columns_and_bad_input():
    """The table holds both directions and locations with the point receptance values
    (the table factorises D(w) once for both directions: the same complex values as
    :func:`receptance` per direction, to round-off 1e-12)."""
    track = finite_track(3.0, 6.0, 4)
    f = np.array([20.0, 500.0])
    table = receptance_table(track, f, 0.0, 0.3)
    assert len(table) == 8
    for direction in ("vertical", "lateral"):
        direct = receptance(track, f, [0.0, 0.3], direction=direction)
        for j, location in enumerate(("sleeper", "midspan")):
            row = table[(table.direction == direction) & (table.location == location)]
            h = row.receptance_real_m_per_N.to_numpy() + 1j * row.receptance_imag_m_per_N.to_numpy()
            np.testing.assert_allclose(h, direct[:, j], rtol=1e-12)
            assert np.allclose(row.receptance_abs_m_per_N, np.abs(direct[:, j]), rtol=1e-12)
    with pytest.raises(ValueError, match="frequency_hz"):
        receptance(track, [-1.0], [0.0])
    with pytest.raises(ValueError, match="damping"):
        receptance(track, [10.0], [0.0], damping="coulomb")
    with pytest.raises(ValueError, match="omega_ref"):
        receptance(track, [10.0], [0.0], damping="viscous")
    with pytest.raises(ValueError, match="method"):
        receptance(track, [10.0], [0.0], method="dense")
    with pytest.raises(ValueError, match="spacing_m"):
        PeriodicTrack(1.0, 1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0)


def _newmark_point_response(track, dt_s, n_steps, pulse_s, omega_ref):
    """Average-acceleration Newmark (beta 1/4, gamma 1/2) with the time-domain matrices
    M, K and C + H/omega_ref; 100 kN half-sine pulse at x = 0; rail deflection at x = 0."""
    import scipy.sparse.linalg as spl
    from pipeline.track.dynamics import load_vector_indices_weights
    M, K = track.M.tocsc(), track.K.tocsc()
    C = track.time_domain_damping(omega_ref).tocsc()
    idx, w = load_vector_indices_weights(track, [0.0])
    p = np.zeros(track.n_dof)
    np.add.at(p, idx[0], w[0])
    b, g = 0.25, 0.5
    lu = spl.splu((K + g / (b * dt_s) * C + M / (b * dt_s**2)).tocsc())
    u, v, a = (np.zeros(track.n_dof) for _ in range(3))
    out = np.zeros(n_steps + 1)
    for n in range(1, n_steps + 1):
        t = n * dt_s
        f = -1e5 * np.sin(np.pi * t / pulse_s) * (t < pulse_s) * p
        rhs = (f + M @ (u / (b * dt_s**2) + v / (b * dt_s) + (0.5 / b - 1) * a)
               + C @ (g / (b * dt_s) * u + (g / b - 1) * v + dt_s * (g / (2 * b) - 1) * a))
        u_new = lu.solve(rhs)
        a_new = (u_new - u) / (b * dt_s**2) - v / (b * dt_s) - (0.5 / b - 1) * a
        v = v + dt_s * ((1 - g) * a + g * a_new)
        u, a = u_new, a_new
        out[n] = w[0] @ u[idx[0]]
    return out


@pytest.mark.validation
def test_pulse_response_shows_no_end_reflection():
    """Reference: the same pulse on a much longer track (+-60 m region + 20 m layers), where no
    reflection returns within 40 ms.  Time domain with the equivalent viscous damping
    (omega_ref: pad 2 pi 493, ballast 2 pi 76 rad/s).  The short model (+-6 m + 12 m layers)
    differs by < 0.1 % of the peak deflection over 40 ms (measured 0.03 %).  Note: the bare
    36 m model also stays below 0.1 % here: in a transient the track's own pad and ballast
    damping already kills the reflection; only the steady state near the pinned-pinned
    frequency needs the layer (test_absorbing_ends_short_model_matches_much_longer_one)."""
    omega_ref = {"rail": 1.0, "pad": 2 * np.pi * 493, "ballast": 2 * np.pi * 76}
    args = (5e-5, 800, 1e-3, omega_ref)
    u_short = _newmark_point_response(finite_track(6.0, 12.0, 8), *args)
    u_long = _newmark_point_response(finite_track(60.0, 20.0, 8), *args)
    peak = np.abs(u_long).max()
    assert 1e-4 < peak < 1e-3  # ~0.26 mm under a 100 kN pulse
    assert np.abs(u_short - u_long).max() < 1e-3 * peak
