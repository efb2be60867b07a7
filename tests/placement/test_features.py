"""Response features (peak, RMS, band RMS) and their noise model; reading a signal dataset."""

import json

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import quad

from pipeline.io import SignalWriter
from pipeline.placement.features import (band_noise_variance, condition_labels, extract_features,
                                         feature_names, feature_noise_std, passage_features,
                                         run_features)
from pipeline.sensors.models import colored_noise, default_spec, noise_psd

FS = 1000.0
BANDS = ((0.5, 20.0), (20.0, 200.0), (200.0, 500.0))


def _sine(a, f0, n=2000, fs=FS, phase=0.0):
    t = np.arange(n) / fs
    return a * np.sin(2 * np.pi * f0 * t + phase)


def test_feature_names_order():
    assert feature_names(BANDS) == ("peak_abs", "rms", "band_rms_0.5_20_hz", "band_rms_20_200_hz",
                                    "band_rms_200_500_hz")


def test_sine_peak_rms_and_band_rms_exact():
    """Reference: closed form. A sine of amplitude A over whole periods (f0 on a DFT bin,
    a sample at the crest) has peak A and RMS A/sqrt(2); by Parseval its band RMS is
    A/sqrt(2) in the band holding f0 and 0 elsewhere. Tolerance 1e-12 relative to A."""
    a, f0 = 3.7e-4, 50.0                       # 100 periods in 2 s; crest at sample 5
    f = passage_features(_sine(a, f0), FS, BANDS)[:, 0]
    np.testing.assert_allclose(f[0], a, rtol=1e-12)
    np.testing.assert_allclose(f[1], a / np.sqrt(2), rtol=1e-12)
    np.testing.assert_allclose(f[2:], [0.0, a / np.sqrt(2), 0.0], atol=1e-12 * a, rtol=1e-12)


def test_band_rms_parseval_and_ideal_filter():
    """References: (1) Parseval: bands that partition [0, fs/2] add up to the RMS in
    quadrature (1e-12 relative); (2) a second method: the RMS of the signal band-passed
    by zeroing DFT bins outside [lo, hi) (numpy rfft/irfft), 1e-12 relative."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=(1999, 3)) * [1.0, 1e-5, 40.0] + [0.3, 0.0, -2.0]   # odd n, offsets
    bands = ((0.0, 20.0), (20.0, 200.0), (200.0, 500.0))
    f = passage_features(x, FS, bands)
    np.testing.assert_allclose(np.sum(f[2:] ** 2, axis=0), f[1] ** 2, rtol=1e-12)
    spec = np.fft.rfft(x, axis=0)
    freq = np.fft.rfftfreq(x.shape[0], 1 / FS)
    for j, (lo, hi) in enumerate(bands[:2]):
        keep = (freq >= lo) & (freq < hi)
        xb = np.fft.irfft(spec * keep[:, None], n=x.shape[0], axis=0)
        np.testing.assert_allclose(f[2 + j], np.sqrt(np.mean(xb ** 2, axis=0)), rtol=1e-12)


def test_vectorised_equals_per_sensor_and_nyquist_band_nan():
    """Second method: the (n_t, n_sensors) call equals the per-column calls exactly
    (1e-14); a band wholly above Nyquist is NaN, one straddling it is clipped."""
    rng = np.random.default_rng(1)
    x = rng.normal(size=(500, 4))
    bands = ((10.0, 100.0), (400.0, 800.0), (600.0, 900.0))
    f = passage_features(x, FS, bands)
    for j in range(4):
        np.testing.assert_allclose(f[:, j], passage_features(x[:, j], FS, bands)[:, 0], rtol=1e-14)
    assert np.all(np.isnan(f[4])) and np.all(np.isfinite(f[:4]))
    full = passage_features(x, FS, ((0.0, 400.0), (400.0, 800.0)))
    np.testing.assert_allclose(full[2] ** 2 + full[3] ** 2, full[1] ** 2, rtol=1e-12)


def test_bad_input_raises():
    with pytest.raises(ValueError, match="fs_hz"):
        passage_features(np.zeros(10), 0.0)
    with pytest.raises(ValueError, match="bands_hz"):
        passage_features(np.zeros(10), FS, ((5.0, 1.0),))
    with pytest.raises(ValueError, match="finite"):
        passage_features(np.array([0.0, np.nan, 1.0]), FS)
    with pytest.raises(ValueError, match="duration_s"):
        feature_noise_std(1.0, 0.0, FS, 0.0)


def test_band_noise_variance_vs_quadrature():
    """Reference: numerical integration (scipy quad) of noise_psd (pipeline.sensors.models)
    over the band; tolerance 1e-9 relative."""
    sw, fc = 4.5e-17, 10.0
    for lo, hi in ((0.5, 20.0), (20.0, 200.0), (1.0, 500.0)):
        ref, _ = quad(lambda f: float(noise_psd(f, 1.0, fc)), lo, hi, epsabs=0, epsrel=1e-12)
        np.testing.assert_allclose(band_noise_variance(sw, fc, lo, hi), sw * ref, rtol=1e-9)


def test_feature_noise_std_vs_monte_carlo():
    """Reference: Monte Carlo over 400 noise realisations (pipeline.sensors.models.colored_noise)
    on a 120 Hz sine of amplitude 1e-4 (signal >> noise). RMS and band-RMS feature std
    within 12 % of the model sigma_B / sqrt(2 B T) (MC standard error of a std from 400
    draws: 3.5 %); white and 1/f noise. Peak: MC std below the one-sample sigma (bound)."""
    rng = np.random.default_rng(5)
    n, reps = 2000, 400
    sig = _sine(1e-4, 120.0, n)
    band = ((50.0, 500.0),)
    for sw, fc in ((1e-14, 0.0), (1e-14, 30.0)):
        noise = colored_noise(n, FS, np.full(reps, sw), fc, rng)
        feats = passage_features(sig[:, None] + noise.T, FS, band)
        model = feature_noise_std(sw, fc, FS, n / FS, band)[:, 0]
        mc = feats.std(axis=1, ddof=1)
        np.testing.assert_allclose(mc[1], model[1], rtol=0.12)
        np.testing.assert_allclose(mc[2], model[2], rtol=0.12)
        assert 0.1 * model[0] < mc[0] < model[0]


def test_feature_noise_std_quantisation_and_nyquist():
    """Reference: white quantisation noise of variance lsb^2/12 over [0, fs/2]: with
    S_w = 0 the one-sample sigma is lsb/sqrt(12) * sqrt(1 - 2/(fs T)) (band from 1/T),
    1e-12 relative; a band above Nyquist gives NaN."""
    lsb, T = 1e-6, 2.0
    s = feature_noise_std(0.0, 0.0, FS, T, ((600.0, 700.0),), lsb=lsb)[:, 0]
    np.testing.assert_allclose(s[0], lsb / np.sqrt(12) * np.sqrt(1 - 2 / (FS * T)), rtol=1e-12)
    assert np.isnan(s[2])
    assert np.isnan(feature_noise_std(1e-14, 1.0, FS, 0.5, ((0.1, 1.0),))[2, 0])   # band below 1/T


def test_condition_labels_group_passages():
    """Scenarios differing only in passage parameters (speed) share a condition label;
    healthy ones are 'healthy'; a scenario without passage keys keeps its id."""
    labels = pd.DataFrame({
        "scenario_id": ["h1", "h2", "p1", "p2", "p3", "b"],
        "fault_kind": ["healthy", "healthy", "pad_deterioration", "pad_deterioration",
                       "pad_deterioration", "bias"],
        "params": [json.dumps({"speed_mps": 10}), json.dumps({"speed_mps": 20}),
                   json.dumps({"severity": 0.5, "speed_mps": 10}),
                   json.dumps({"severity": 0.5, "speed_mps": 20}),
                   json.dumps({"severity": 0.8, "speed_mps": 10}), json.dumps({"severity": 1e-5})],
    })
    c = condition_labels(labels)
    assert c["h1"] == c["h2"] == "healthy"
    assert c["p1"] == c["p2"] != c["p3"]
    assert c["p1"].startswith("pad_deterioration-") and c["b"] == "b"
    with pytest.raises(ValueError, match="lacks columns"):
        condition_labels(labels.drop(columns="fault_kind"))


def _mini_run(tmp_path):
    """Two tables (strain 1 kHz with a passage column, accelerometer 2 kHz), 2 scenarios."""
    sensors = tmp_path / "sensors"
    cand = pd.DataFrame({"sensor_id": ["sg0", "sg1", "ac0"],
                         "kind": ["strain_gauge", "strain_gauge", "accelerometer"],
                         "x_m": [0.0, 0.5, 0.0], "rail": [0, 1, 0], "face": "foot_bottom"})
    labels = pd.DataFrame({"scenario_id": ["healthy", "crack"], "fault_kind": ["healthy", "crack"],
                           "location_m": [np.nan, 0.5], "severity": [0.0, 0.3],
                           "onset_s": 0.0, "params": ["{}", "{}"]})
    sensors.mkdir(parents=True)
    cand.to_parquet(sensors / "candidates.parquet")
    labels.to_parquet(sensors / "labels.parquet")
    amp = {"healthy": 1e-4, "crack": 2e-4}
    for sid, a in amp.items():
        with SignalWriter(sensors / "signals", sid, 1000.0,
                          {"passage": {"unit": "1"}, "sg0": {"unit": "1"}, "sg1": {"unit": "1"}},
                          dtype="float64") as w:
            for p in range(3):
                w.write(np.column_stack([np.full(1000, p), _sine(a * (1 + p), 50.0, 1000),
                                         _sine(a, 100.0, 1000)]))
        with SignalWriter(sensors / "signals_2000hz", sid, 2000.0,
                          {"passage": {"unit": "1"}, "ac0": {"unit": "m/s^2"}}, dtype="float64") as w:
            for p in range(3):
                w.write(np.column_stack([np.full(2000, p), _sine(a * 1e4, 100.0, 2000, fs=2000.0)]))
    return tmp_path, cand, labels, amp


def test_extract_features_from_a_run(tmp_path):
    """Reads both tables, splits passages by the passage column, puts the sensors in the
    candidates' order; values against the closed form (peak = amplitude, 1e-6 for float64
    round trips); noise std from the sensor specs (default_spec) in each feature's unit."""
    run, cand, labels, amp = _mini_run(tmp_path)
    fs, cand_read, _ = run_features(run, BANDS)
    assert fs.sensor_ids == ("sg0", "sg1", "ac0") and fs.units == ("1", "1", "m/s^2")
    s = fs.samples
    assert len(s) == 6 and set(s["label"]) == {"healthy", "crack"}
    assert s.groupby("scenario_id")["passage"].apply(list).to_dict() == {"crack": [0, 1, 2],
                                                                        "healthy": [0, 1, 2]}
    peak = fs.values[:, :, 0]
    expect_sg0 = np.array([amp[r.scenario_id] * (1 + r.passage) for r in s.itertuples()])
    np.testing.assert_allclose(peak[:, 0], expect_sg0, rtol=1e-9)
    np.testing.assert_allclose(fs.values[:, 2, 1], [amp[i] * 1e4 / np.sqrt(2) for i in s.scenario_id],
                               rtol=1e-9)
    np.testing.assert_allclose(s["duration_s"], 1.0)
    strain = default_spec("strain_gauge")
    lsb = 2 * strain.full_scale / 2**strain.adc_bits
    ref = feature_noise_std(strain.noise_white_psd, strain.noise_corner_hz, 1000.0, 1.0, BANDS, lsb)
    np.testing.assert_allclose(fs.noise_std[0], ref[:, 0], rtol=1e-12)
    assert fs.noise_std[2, 1] > 100 * fs.noise_std[0, 1]         # m/s^2 against strain
    x, noise = fs.matrix()                                       # default: peak strain, accel RMS
    np.testing.assert_allclose(x[:, 0], peak[:, 0])
    np.testing.assert_allclose(x[:, 2], fs.values[:, 2, 1])
    with pytest.raises(ValueError, match="feature must be one of"):
        fs.matrix("kurtosis")
    with pytest.raises(ValueError, match="lacks kinds"):
        fs.matrix({"strain_gauge": "rms"})
    with pytest.raises(ValueError, match="without signals"):
        extract_features([run / "sensors" / "signals"], cand, labels)
    with pytest.raises(ValueError, match="run_dir has no sensors"):
        run_features(tmp_path / "nowhere")


def test_noise_from_the_runs_sensor_specs(tmp_path):
    """The noise model follows the run's [sensors] section: a strain noise override and
    MEMS accelerometers (pipeline.sensors.dataset.sensor_specs) replace the defaults;
    reference: feature_noise_std of those specs' parameters (1e-12). rank_run reads the
    section from the run's manifest.json."""
    from dataclasses import replace

    from pipeline.config import load_config
    from pipeline.config.fields import to_dict
    from pipeline.placement.stage import _run_config, _specs_for
    from pipeline.sensors.dataset import sensor_specs

    run, cand, labels, _ = _mini_run(tmp_path)
    cfg = load_config(None)
    cfg = replace(cfg, sensors=replace(cfg.sensors, strain_noise_asd_per_rthz=2e-8,
                                       accelerometer_kind="accelerometer_mems"))
    specs = sensor_specs(cfg.sensors)
    fs, _, _ = run_features(run, BANDS, specs=specs)
    st, ac = specs["strain_gauge"], specs["accelerometer_mems"]
    for j, sp, f_hz in ((0, st, 1000.0), (2, ac, 2000.0)):
        ref = feature_noise_std(sp.noise_white_psd, sp.noise_corner_hz, f_hz, 1.0, BANDS,
                                2 * sp.full_scale / 2**sp.adc_bits)
        np.testing.assert_allclose(fs.noise_std[j], ref[:, 0], rtol=1e-12)
    np.testing.assert_allclose(st.noise_white_psd, 4e-16, rtol=1e-12)
    (run / "manifest.json").write_text(json.dumps({"config": to_dict(cfg)}, default=str))
    got = _specs_for(_run_config(run))
    assert got["strain_gauge"].noise_white_psd == st.noise_white_psd and "accelerometer_mems" in got
