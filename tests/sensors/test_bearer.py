"""MEMS bearer displacement (pipeline.sensors.bearer) against closed-form displacements."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.sensors.bearer import bearer_displacement, bearer_displacement_noise_std, bearer_displacement_ptp

FS = 5000.0


@pytest.mark.parametrize("f0", [3.0, 10.0, 30.0])
def test_sine_displacement_recovered(f0):
    """d(t) = A (1 - cos wt) over whole periods of a 12 s record (at rest before and after):
    a = A w^2 cos wt. The chain removes the mean A, so away from the record's ends
    (4-8 s) it returns -A cos wt. Reference: the closed form; tolerance 1 % of A
    (measured 0.5 % at 3 and 10 Hz, 0.8 % at 30 Hz: trapezoidal integration error and the
    edges' step in acceleration)."""
    A, w = 1e-3, 2 * np.pi * f0
    t = np.arange(int(12 * FS) + 1) / FS
    d = bearer_displacement(A * w * w * np.cos(w * t), FS)
    inner = (t > 4) & (t < 8)
    assert np.abs(d[inner] + A * np.cos(w * t[inner])).max() < 0.01 * A


def _winkler_bogie(t, v, x0=3.0, axle_spacing_m=2.5, L=0.8, w0=1e-3):
    """Closed-form deflection of a beam on a Winkler foundation under two axles
    (Timoshenko: w(x) = w0 e^-|x|/L (cos |x|/L + sin |x|/L)), seen at a point x0 ahead."""
    def shape(x):
        b = np.abs(x) / L
        return np.exp(-b) * (np.cos(b) + np.sin(b))
    return w0 * (shape(v * t - x0) + shape(v * t - x0 - axle_spacing_m))


@pytest.mark.parametrize("v", [8.33, 10.0, 12.5])
def test_passage_pulse_peak_to_peak(v):
    """A bogie's deflection bowl (two axles, Winkler beam, 1.2 s record at the population's
    speeds): the peak-to-peak of the displacement from its twice-differentiated
    acceleration is the bowl's within 6 % at the default 0.25 Hz corner (measured
    0.95-1.01); 1 Hz loses a third of it (why the default is low)."""
    t = np.arange(int(1.2 * FS)) / FS
    d = _winkler_bogie(t, v)
    a = np.gradient(np.gradient(d, 1 / FS), 1 / FS)
    assert bearer_displacement_ptp(a, FS) == pytest.approx(np.ptp(d), rel=0.06)
    assert bearer_displacement_ptp(a, FS, 1.0) < 0.75 * np.ptp(d)


def test_vectorised_over_sensors_and_checks_input():
    """Rows are sensors: the same result as one at a time; bad input raises naming it."""
    t = np.arange(6000) / FS
    a = np.vstack([np.sin(2 * np.pi * 7 * t), 2 * np.sin(2 * np.pi * 11 * t)])
    both = bearer_displacement(a, FS)
    assert np.allclose(both[1], bearer_displacement(a[1], FS), rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="high-pass corner"):
        bearer_displacement(a, FS, 0.0)
    with pytest.raises(ValueError, match="finite"):
        bearer_displacement(np.r_[np.nan, a[0]], FS)


def test_noise_std_against_monte_carlo():
    """Noise through the chain at a 2 Hz corner: white noise of PSD S_w (corner 0: no 1/f
    part) simulated (40 records of 8 s, the middle 4 s of each) against the integral
    sqrt(int S |H|^12 / (2 pi f)^4 df); tolerance 15 % (sampling error of 40 short
    records, and their own mean removed by std: measured ratio 0.969)."""
    rng = np.random.default_rng(5)
    sw = (1e-3) ** 2
    fs = 1000.0
    sigma = np.sqrt(sw * fs / 2)
    stds = [bearer_displacement(rng.normal(0, sigma, int(8 * fs)), fs, 2.0)[2000:-2000].std() for _ in range(40)]
    ref = bearer_displacement_noise_std(sw, 0.0, fs, 80.0, 2.0)
    assert np.sqrt(np.mean(np.square(stds))) == pytest.approx(ref, rel=0.15)
