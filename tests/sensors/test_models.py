"""Tests of the virtual sensor signal chain against closed forms and exact properties."""

import numpy as np
import pytest
from scipy import signal as sps

from pipeline.faults.sensor import Bias, Drift, Dropout, Gain, SensorFault, Spikes, Stuck, apply_faults
from pipeline.sensors import (
    adc_codes,
    adc_convert,
    bridge_output,
    colored_noise,
    default_spec,
    design_antialias,
    direction_strain,
    gauge_average,
    indicated_strain,
    noise_psd,
    resample,
    sensor_chain,
    shear_bridge_arms,
)


# -- gauge averaging --------------------------------------------------------------
def test_gauge_average_of_sine_is_sinc_scaled():
    """Reference: mean of sin(kx) over [c-L/2, c+L/2] = sin(kc) sin(kL/2)/(kL/2).
    Field sampled at 4001 points and taken piecewise linear: the error of the trapezoid
    integral is about (k h)^2/12 of the amplitude, so the tolerance is (k h)^2/8 (1.2e-4)."""
    x = np.linspace(0.0, 1.0, 4001)
    k = 2 * np.pi / 0.05  # 50 mm wavelength
    times = np.array([1.0, -0.5])[:, None]  # two "time steps" scale the field
    field = times * np.sin(k * x)[None, :]
    c = np.array([0.2, 0.3137, 0.5])
    L = np.array([6e-3, 20e-3, 50e-3])  # the last averages a full wavelength -> 0
    got = gauge_average(field, x, c, L)
    exact = times * np.sin(k * c) * np.sin(k * L / 2) / (k * L / 2)
    h = x[1] - x[0]
    assert np.allclose(got, exact, rtol=0, atol=(k * h) ** 2 / 8)
    assert abs(got[0, 2]) < (k * h) ** 2 / 8


def test_gauge_average_exact_for_linear_field_and_bad_input():
    """A linear field is integrated exactly (trapezoid rule exact): mean = value at centre, 1e-12."""
    x = np.array([0.0, 0.1, 0.25, 1.0])
    f = 3.0 + 2.0 * x
    got = gauge_average(f, x, [0.2, 0.6], 0.08)
    assert np.allclose(got, 3.0 + 2.0 * np.array([0.2, 0.6]), rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="gauges must lie"):
        gauge_average(f, x, [0.99], 0.1)
    with pytest.raises(ValueError, match="gauge_length_m"):
        gauge_average(f, x, [0.5], 0.0)


# -- bridges ----------------------------------------------------------------------
def test_quarter_bridge_exact_nonlinearity():
    """Reference: quarter bridge Vo/Ve = k eps / (4 + 2 k eps) (Hoffmann, HBM 1989);
    compared with the resistor-network formula to 1e-15; linearised to k eps/4 exactly."""
    eps = np.array([-5e-3, -1e-4, 0.0, 2e-4, 5e-3])
    k = 2.1
    arms = np.zeros((eps.size, 4))
    arms[:, 0] = eps
    exact = bridge_output(arms, k)
    assert np.allclose(exact, k * eps / (4 + 2 * k * eps), rtol=0, atol=1e-15)
    assert np.allclose(bridge_output(arms, k, linear=True), k * eps / 4, rtol=0, atol=1e-18)
    assert np.allclose(indicated_strain(k * eps / 4, k), eps, rtol=1e-14, atol=0)


def test_full_bridge_bending_is_linear_and_four_times_quarter():
    """Reference: full bridge with +e, -e, +e, -e arms: Vo/Ve = k e exactly (the nonlinear
    terms cancel for equal and opposite arms); tolerance 1e-15."""
    e = np.linspace(-3e-3, 3e-3, 7)
    arms = np.stack([e, -e, e, -e], axis=-1)
    assert np.allclose(bridge_output(arms, 2.0), 2.0 * e, rtol=0, atol=1e-15)


def test_shear_bridge_rejects_normal_strain_and_reads_shear():
    """Reference: Mohr's circle, eps(+45) - eps(-45) = gamma_xy; a full shear bridge
    outputs k/4 (gamma_A + gamma_B) and ignores eps_xx, eps_yy (bending, axial,
    temperature). Linear output to 1e-18; the exact output differs from it by second-order
    terms only, bounded by k^2 max|arm strain|^2."""
    rng = np.random.default_rng(3)
    exx = rng.normal(0, 5e-4, (50, 2))
    eyy = -0.3 * exx + 1e-5  # Poisson + a thermal strain
    gxy = rng.normal(0, 3e-4, (50, 2))
    arms = shear_bridge_arms(exx, eyy, gxy)
    lin = bridge_output(arms, 2.0, linear=True)
    assert np.allclose(lin, 0.5 * (gxy[:, 0] + gxy[:, 1]), rtol=0, atol=1e-18)
    exact = bridge_output(arms, 2.0)
    assert np.abs(exact - lin).max() <= 4.0 * np.abs(arms).max() ** 2
    # pure bending/axial strain gives zero output
    zero = bridge_output(shear_bridge_arms(exx, eyy, 0 * gxy), 2.0, linear=True)
    assert np.abs(zero).max() < 1e-18
    assert np.isclose(direction_strain(1.0, 0.0, 0.0, np.pi / 3), 0.25)


def test_bridge_output_arm_axis_equals_last_axis_layout():
    """The arms along axis 1 of (n, 4, n_samples) (the sensors stage's layout) give the
    same bridge output as the same strains along the last axis (exact), and a quarter
    bridge's output is the closed form k e / (4 + 2 k e) (Hoffmann 1989; 1e-15)."""
    rng = np.random.default_rng(2)
    arms = rng.standard_normal((5, 4, 300)) * 1e-3
    a = bridge_output(arms, 2.1, axis=1)
    b = bridge_output(np.moveaxis(arms, 1, -1), 2.1)
    assert a.shape == (5, 300) and np.array_equal(a, b)
    q = np.zeros((3, 4, 50))
    q[:, 0] = rng.standard_normal((3, 50)) * 1e-3
    k = 2.1
    assert np.allclose(bridge_output(q, k, axis=1), k * q[:, 0] / (4 + 2 * k * q[:, 0]), rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="axis 1 of 4 arms"):
        bridge_output(arms[:, :3], k, axis=1)


# -- anti-alias filter ------------------------------------------------------------
@pytest.mark.parametrize("fs_in, fs_out", [(10000.0, 1000.0), (10000.0, 4000.0), (48000.0, 5000.0)])
def test_antialias_attenuation_as_designed(fs_in, fs_out):
    """Reference: the design spec. |H(f)| <= -90 dB for f >= fs_out/2 on a dense grid,
    passband ripple <= 10^(-90/20) * 2 up to 0.4 fs_out (Kaiser design: equal ripple)."""
    h, up, down = design_antialias(fs_in, fs_out, 90.0)
    assert up * fs_in / down == pytest.approx(fs_out)
    fs_up = up * fs_in
    f = np.linspace(0, fs_up / 2, 60001)
    _, H = sps.freqz(h, worN=f, fs=fs_up)
    stop = f >= fs_out / 2
    assert 20 * np.log10(np.abs(H[stop]).max()) <= -90.0
    passband = f <= 0.4 * fs_out
    assert np.abs(np.abs(H[passband]) - 1).max() <= 2 * 10 ** (-90 / 20)


def test_resample_end_to_end_alias_rejection_and_phase():
    """End to end through resample(): a tone at 0.7 fs_out (aliases to 0.3 fs_out) is
    attenuated by >= 90 dB; a 0.2 fs_out tone passes with amplitude 1 +- 1e-4 and zero
    phase (sample-aligned, 1e-4). Amplitudes by least-squares fit on the record's middle."""
    fs_in, fs_out = 10000.0, 1000.0
    t_in = np.arange(40000) / fs_in
    f_pass, f_alias = 200.0, 700.0
    x = np.stack([np.sin(2 * np.pi * f_pass * t_in), np.sin(2 * np.pi * f_alias * t_in)])
    y = resample(x, fs_in, fs_out, 90.0)
    t = np.arange(y.shape[1]) / fs_out
    mid = slice(500, -500)
    pas = y[0, mid] - np.sin(2 * np.pi * f_pass * t[mid])
    assert np.abs(pas).max() < 1e-4
    f_al = abs(f_alias - fs_out)  # 300 Hz
    basis = np.stack([np.sin(2 * np.pi * f_al * t[mid]), np.cos(2 * np.pi * f_al * t[mid])], axis=1)
    coef, *_ = np.linalg.lstsq(basis, y[1, mid], rcond=None)
    assert 20 * np.log10(np.hypot(*coef)) <= -90.0


@pytest.mark.parametrize("fs_in, fs_out, n", [(10000.0, 1000.0, 9061), (10000.0, 5000.0, 9061),
                                             (10000.0, 2560.0, 4001), (1000.0, 5000.0, 777),
                                             (10000.0, 1000.0, 10)])
def test_resample_equals_scipy_polyphase(fs_in, fs_out, n):
    """Reference: scipy.signal.resample_poly with the same taps (its zero-padded,
    centre-aligned polyphase filter), which resample() replaces by one FFT convolution
    sliced every down samples. Decimation 10:1 and 2:1, a rational 64/250 ratio, 5x
    upsampling and a record shorter than the filter; random signals on 3 channels.
    Tolerance 1e-12 of the output's peak (FFT round-off; measured ~2e-15)."""
    rng = np.random.default_rng(4)
    x = rng.standard_normal((3, n))
    h, up, down = design_antialias(fs_in, fs_out, 90.0)
    ref = sps.resample_poly(x, up, down, axis=-1, window=h)
    got = resample(x, fs_in, fs_out, 90.0)
    assert got.shape == ref.shape == (3, -(-n * up // down))
    assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max()


def test_sensor_chain_with_shared_resampling_equals_its_own():
    """The chain given the measurand already resampled (how the sensors stage shares one
    resampling with the noise-free copy) gives the same samples as resampling itself,
    for the same generator state (exact); a resampled array of the wrong shape is refused."""
    spec = default_spec("strain_gauge")
    x = 1e-4 * np.sin(2 * np.pi * 15.0 * np.arange(5000) / 10000.0)[None, :].repeat(2, axis=0)
    y = resample(x, 10000.0, spec.sample_rate_hz, spec.attenuation_db, spec.passband_frac)
    a = sensor_chain(x, 10000.0, spec, np.random.default_rng(3))
    b = sensor_chain(x, 10000.0, spec, np.random.default_rng(3), resampled=y)
    assert np.array_equal(a["values"], b["values"])
    assert np.array_equal(y, resample(x, 10000.0, spec.sample_rate_hz, spec.attenuation_db, spec.passband_frac))
    with pytest.raises(ValueError, match="resampled must have shape"):
        sensor_chain(x, 10000.0, spec, np.random.default_rng(3), resampled=y[:, :-1])


# -- noise --------------------------------------------------------------------------
def test_noise_psd_recovered_by_welch_white_and_pink():
    """Reference: the configured one-sided PSD S(f) = S_w (1 + f_c/f). Welch (Hann,
    nperseg 2^14, 2^21 samples ~ 255 averages) band-averaged ratio estimate/model within
    10 % in the pink band [f_c/10, f_c/2] and the white band [5 f_c, 0.45 fs], for two
    channels with different parameters."""
    fs = 1000.0
    sw = np.array([4.5e-17, (10e-6 * 9.80665) ** 2])
    fc = np.array([10.0, 25.0])
    x = colored_noise(2**21, fs, sw, fc, np.random.default_rng(42))
    f, p = sps.welch(x, fs=fs, nperseg=2**14, axis=-1)
    for ch in range(2):
        model = noise_psd(f, sw[ch], fc[ch])
        for lo, hi in ((fc[ch] / 10, fc[ch] / 2), (5 * fc[ch], 0.45 * fs)):
            band = (f >= lo) & (f <= hi)
            ratio = np.mean(p[ch, band] / model[band])
            assert abs(ratio - 1) < 0.10, (ch, lo, hi, ratio)
        assert np.mean(p[ch, f > 5 * fc[ch]] / model[f > 5 * fc[ch]]) == pytest.approx(1, abs=0.03)


def test_noise_is_seeded_and_variance_matches_integral():
    """Same seed -> identical noise; white-only variance = integral of PSD = S_w fs/2 (Parseval),
    within 2 % for 2^18 samples (std of a variance estimate ~ sqrt(2/N) = 0.3 %)."""
    a = colored_noise(2**18, 2000.0, 1e-6, 0.0, np.random.default_rng(7))
    b = colored_noise(2**18, 2000.0, 1e-6, 0.0, np.random.default_rng(7))
    assert np.array_equal(a, b)
    assert np.var(a) == pytest.approx(1e-6 * 2000.0 / 2, rel=0.02)
    with pytest.raises(ValueError, match="rng"):
        colored_noise(10, 1.0, 1.0, 0.0, 42)


# -- ADC ------------------------------------------------------------------------------
def test_adc_quantisation_and_clipping_exact():
    """Exact: LSB = 2 FS / 2^bits; values are integer multiples of the LSB, error <= LSB/2
    inside the range, saturation at -FS and FS - LSB outside; codes round half to even."""
    fs, bits = 1.0, 8
    lsb = 2 * fs / 2**bits
    x = np.linspace(-1.5, 1.5, 100001)
    y, clipped = adc_convert(x, fs, bits)
    codes = adc_codes(x, fs, bits)
    assert np.array_equal(y, codes * lsb)
    assert codes.min() == -128 and codes.max() == 127
    inside = (x >= -fs - lsb / 2) & (x < fs - lsb / 2)
    assert np.abs(y[inside] - x[inside]).max() <= lsb / 2 + 1e-15
    assert np.all(y[x < -fs - lsb / 2] == -fs)
    assert np.all(y[x >= fs - lsb / 2] == fs - lsb)
    assert np.array_equal(clipped, ~inside)
    assert np.array_equal(adc_codes(np.array([0.5, 1.5, 2.5]) * lsb, fs, bits), [0, 2, 2])
    yn, cn = adc_convert(np.array([np.nan, 0.1]), fs, bits)
    assert np.isnan(yn[0]) and not cn[0]
    with pytest.raises(ValueError, match="bits"):
        adc_convert(x, fs, 1)


def test_adc_quantisation_noise_variance():
    """Reference: uniform quantisation error, variance LSB^2/12 (Widrow), within 2 %
    for 10^6 samples of a busy signal."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.9, 0.9, 10**6)
    y, _ = adc_convert(x, 1.0, 12)
    lsb = 2 / 2**12
    assert np.var(y - x) == pytest.approx(lsb**2 / 12, rel=0.02)


# -- faults ---------------------------------------------------------------------------
def _base(n=2000, fs=1000.0):
    t = np.arange(n) / fs
    y = np.stack([np.sin(2 * np.pi * 5 * t), np.cos(2 * np.pi * 3 * t)])
    return t, y


def test_each_fault_does_what_its_label_says():
    """Exact checks per fault on a known signal: outside [onset, end) the signal is
    untouched; inside, bias adds offset, gain multiplies, drift adds rate*(t-onset),
    stuck holds the last pre-onset sample, dropout is NaN, spikes add +-amplitude at the
    labelled times only."""
    t, y = _base()
    faults = [
        SensorFault(Bias(offset=0.5), 0, 0.2, 0.4),
        SensorFault(Gain(factor=1.5), 1, 0.3, 0.5),
        SensorFault(Drift(rate_per_s=2.0), 0, 0.6, 0.9),
        SensorFault(Stuck(), 1, 0.8, 1.0),
        SensorFault(Dropout(), 0, 1.2, 1.3),
        SensorFault(Spikes(rate_hz=20.0, amplitude=3.0), 1, 1.5),
    ]
    out, labels = apply_faults(y, t, faults, np.random.default_rng(5), ["a", "b"])
    assert [lab["kind"] for lab in labels] == ["bias", "gain", "drift", "stuck", "dropout", "spikes"]
    on = lambda a, b: (t >= a) & (t < b)  # noqa: E731
    assert np.array_equal(out[0, on(0.2, 0.4)], y[0, on(0.2, 0.4)] + 0.5)
    assert np.array_equal(out[1, on(0.3, 0.5)], y[1, on(0.3, 0.5)] * 1.5)
    assert np.allclose(out[0, on(0.6, 0.9)], y[0, on(0.6, 0.9)] + 2.0 * (t[on(0.6, 0.9)] - 0.6), rtol=0, atol=1e-15)
    held = y[1, np.nonzero(t < 0.8)[0][-1]]
    assert np.all(out[1, on(0.8, 1.0)] == held) and labels[3]["stuck_value"] == held
    assert np.all(np.isnan(out[0, on(1.2, 1.3)])) and np.isnan(out).sum() == on(1.2, 1.3).sum()
    spikes = np.isin(t, labels[5]["spike_times_s"])
    assert spikes.sum() == len(labels[5]["spike_times_s"]) > 5
    assert np.all(t[spikes] >= 1.5)
    assert np.allclose(np.abs(out[1, spikes] - y[1, spikes]), 3.0)
    touched = on(0.2, 0.4) | on(0.6, 0.9) | on(1.2, 1.3)
    assert np.array_equal(out[0, ~touched], y[0, ~touched])
    touched1 = on(0.3, 0.5) | on(0.8, 1.0) | spikes
    assert np.array_equal(out[1, ~touched1], y[1, ~touched1])
    assert labels[0]["sensor_id"] == "a" and labels[0]["offset"] == 0.5


def test_spike_count_follows_poisson_rate():
    """Reference: Poisson arrivals, E[count] = rate * duration; 200 Hz over 100 s ->
    20000 expected, within 3 % (std 0.7 %)."""
    t = np.arange(10**6) / 1e4
    out, labels = apply_faults(np.zeros((1, t.size)), t, [SensorFault(Spikes(rate_hz=200.0, amplitude=1.0), 0, 0.0)], np.random.default_rng(1))
    assert len(labels[0]["spike_times_s"]) == pytest.approx(200 * 100, rel=0.03)


def test_fault_validation():
    with pytest.raises(ValueError, match="registered sensor effect"):
        SensorFault("melted", 0, 0.0)
    with pytest.raises(TypeError, match="offset"):
        Bias()
    with pytest.raises(ValueError, match="end_s"):
        SensorFault(Dropout(), 0, 1.0, 0.5)


# -- whole chain -------------------------------------------------------------------------
def test_sensor_chain_faults_and_clipping_against_healthy_run():
    """Same seed, with and without faults: outside the fault windows the outputs are
    identical; a bias fault shifts the (quantised) output by the offset within one LSB;
    a dropout is NaN; a signal beyond the range clips at the ADC limit."""
    spec = default_spec("strain_gauge").with_(adc_bits=16)
    fs_in = 10000.0
    t_in = np.arange(30000) / fs_in
    x = np.stack([2e-4 * np.sin(2 * np.pi * 4 * t_in), 8e-3 * np.sin(2 * np.pi * 2 * t_in)])
    healthy = sensor_chain(x, fs_in, spec, np.random.default_rng(9))
    faults = [SensorFault(Bias(offset=1e-4), 0, 1.0, 2.0), SensorFault(Dropout(), 0, 2.5, 2.6)]
    faulty = sensor_chain(x, fs_in, spec, np.random.default_rng(9), faults=faults, sensor_ids=["sg1", "sg2"])
    t = faulty["time_s"]
    lsb = 2 * spec.full_scale / 2**16
    win = (t >= 1.0) & (t < 2.0)
    drop = (t >= 2.5) & (t < 2.6)
    assert np.array_equal(faulty["values"][0, ~(win | drop)], healthy["values"][0, ~(win | drop)])
    assert np.abs(faulty["values"][0, win] - healthy["values"][0, win] - 1e-4).max() <= lsb
    assert np.all(np.isnan(faulty["values"][0, drop]))
    assert healthy["clipped"][1].any() and not healthy["clipped"][0].any()
    assert healthy["values"][1].max() == spec.full_scale - lsb
    assert [lab["sensor_id"] for lab in faulty["labels"]] == ["sg1", "sg1"]
    assert t.size == 3000 and t[1] - t[0] == pytest.approx(1 / spec.sample_rate_hz)


def test_default_specs_exist_and_are_consistent():
    """Defaults: each kind's noise floor is above its ADC's quantisation noise (else the
    ADC, not the sensor, would set the floor): LSB^2/12/(fs/2) < S_w."""
    for kind in ("strain_gauge", "accelerometer_iepe", "accelerometer_mems"):
        s = default_spec(kind)
        lsb = 2 * s.full_scale / 2**s.adc_bits
        assert lsb**2 / 12 / (s.sample_rate_hz / 2) < s.noise_white_psd, kind
    with pytest.raises(ValueError, match="kind"):
        default_spec("thermometer")
