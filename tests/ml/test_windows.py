"""SensorWindows: exact window counts, shapes, values and labels on a known record; the
grouped split; a DataLoader-style loop."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.io.parquet import SignalWriter
from pipeline.ml import SensorWindows, window_starts
from tests.sweep import reference_sweep

FS_HZ = 1000.0
N_A = 1234


@pytest.fixture(scope="module")
def known_run(tmp_path_factory):
    """Scenario A: 1234 samples of 3 sensors, value = sample index + 10000 * sensor
    (exact in float32), written in 300-row groups over 600-row part files; scenario B:
    99 samples (shorter than one window). Labels: A has bias from 0.5 s on (severity 1)
    and drift for 0.8 <= t < 1.0 s (severity 2); B has no label rows."""
    run = tmp_path_factory.mktemp("known")
    root = run / "sensors" / "signals"
    sensors = {f"c{j}": {"unit": "1"} for j in range(3)}
    for sid, n in (("A", N_A), ("B", 99)):
        with SignalWriter(root, sid, FS_HZ, sensors, row_group_rows=300, rows_per_file=600) as w:
            i = np.arange(n, dtype=np.float64)
            w.write(np.stack([i + 10000 * j for j in range(3)], axis=1))
    pd.DataFrame({"scenario_id": ["A", "A"], "fault_kind": ["bias", "drift"],
                  "location_m": [0.0, 0.0], "severity": [1.0, 2.0], "onset_s": [0.5, 0.8],
                  "end_s": [np.inf, 1.0], "parameters": ["{}", "{}"]}
                 ).to_parquet(run / "sensors" / "labels.parquet")
    return run


def test_window_count_shape_and_values_exact(known_run):
    """Reference: floor((1234 - 100) / 50) + 1 = 23 windows for A, 0 for B (99 < 100);
    each window equals the known record's slice exactly (across row groups and files)."""
    w = SensorWindows(known_run, window_s=0.1, hop_s=0.05)
    assert (w.window_samples, w.hop_samples, w.sample_rate_hz) == (100, 50, FS_HZ)
    assert len(w) == (N_A - 100) // 50 + 1 == 23
    assert set(w.groups) == {"A"}
    for k in range(len(w)):
        x, _ = w[k]
        start = 50 * k
        want = np.stack([np.arange(start, start + 100) + 10000 * j for j in range(3)])
        assert x.shape == (3, 100) and x.dtype == np.float32
        np.testing.assert_array_equal(x, want)
    np.testing.assert_array_equal(w[-1][0], w[22][0])
    with pytest.raises(IndexError):
        w[23]


def test_labels_at_window_centre(known_run):
    """Reference: centre t = (start + 49.5) / 1000 s; drift where 0.8 <= t < 1.0 (more
    severe), bias where t >= 0.5 otherwise, healthy before 0.5 s."""
    w = SensorWindows(known_run, window_s=0.1, hop_s=0.05)
    t = (50 * np.arange(23) + 49.5) / FS_HZ
    want = np.where((t >= 0.8) & (t < 1.0), "drift", np.where(t >= 0.5, "bias", "healthy"))
    np.testing.assert_array_equal(w.labels, want)
    assert [w[k][1] for k in range(23)] == list(want)
    assert list(w.classes) == ["bias", "drift", "healthy"]
    np.testing.assert_array_equal(w.classes[w.codes], w.labels)
    sev = SensorWindows(known_run, 0.1, 0.05, label="severity")
    np.testing.assert_array_equal(sev.labels, np.where(want == "drift", 2.0,
                                                       np.where(want == "bias", 1.0, 0.0)))


def test_sensor_subset_and_bad_input(known_run):
    """A sensor subset keeps the given order; bad arguments raise ValueError naming them."""
    w = SensorWindows(known_run, 0.1, 0.05, sensors=["c2", "c0"])
    np.testing.assert_array_equal(w[1][0], np.stack([np.arange(50, 150) + 20000.0,
                                                     np.arange(50, 150) + 0.0]))
    with pytest.raises(ValueError, match="sensors: unknown"):
        SensorWindows(known_run, 0.1, 0.05, sensors=["nope"])
    with pytest.raises(ValueError, match="window_s must be a finite number > 0, got -1"):
        SensorWindows(known_run, -1, 0.05)
    with pytest.raises(ValueError, match="label must be a column"):
        SensorWindows(known_run, 0.1, 0.05, label="colour")
    with pytest.raises(ValueError, match="no sensors/signals"):
        SensorWindows(known_run / "nowhere", 0.1, 0.05)
    assert window_starts(99, 100, 50).size == 0
    np.testing.assert_array_equal(window_starts(250, 100, 50), [0, 50, 100, 150])


def test_iter_batches_equal_getitem(known_run):
    """Batched strided windows equal the one-by-one reads (exact)."""
    w = SensorWindows(known_run, 0.1, 0.05)
    seen = []
    for idx, x in w.iter_batches(max_windows=7):
        for k, i in enumerate(idx):
            np.testing.assert_array_equal(x[k], w[int(i)][0])
        seen.extend(idx.tolist())
    assert sorted(seen) == list(range(len(w)))


def test_group_split_never_mixes_scenarios():
    """On the 200-scenario sweep: train and test scenarios are disjoint and cover all
    windows; each fault kind has round(0.3 n) of its n scenarios in the test set;
    the split is a function of the seed."""
    w = SensorWindows(reference_sweep(), 0.5, 0.25)
    train, test = w.group_split(0.3, seed=5)
    assert not set(w.groups[train]) & set(w.groups[test])
    assert np.array_equal(np.sort(np.concatenate([train, test])), np.arange(len(w)))
    per_kind = pd.DataFrame({"s": w.groups, "y": w.labels}).drop_duplicates("s")
    test_scn = set(w.groups[test])
    for kind, grp in per_kind.groupby("y"):
        assert sum(s in test_scn for s in grp["s"]) == round(0.3 * len(grp)), kind
    again, _ = w.group_split(0.3, seed=5)
    other, _ = w.group_split(0.3, seed=6)
    assert np.array_equal(again, train) and not np.array_equal(other, train)
    with pytest.raises(ValueError, match="test_fraction must be in"):
        w.group_split(1.0, 0)


def test_dataloader_style_loop():
    """A minimal DataLoader (shuffled index batches of 32, default-collate by np.stack)
    sees every window once with shape (32, 6, 500) and the dataset's labels."""
    w = SensorWindows(reference_sweep(), 0.5, 0.25)
    order = np.random.default_rng(0).permutation(len(w))
    seen = 0
    for b in range(0, 4 * 32, 32):            # a few batches keep the test short
        idx = order[b:b + 32]
        items = [w[i] for i in idx]
        xb = np.stack([x for x, _ in items])
        yb = np.array([y for _, y in items])
        assert xb.shape == (32, 6, 500) and xb.dtype == np.float32
        np.testing.assert_array_equal(yb, w.labels[idx])
        seen += len(idx)
    assert seen == 128 and len(w) == 200 * 7


def test_group_split_keeps_a_sweep_scenarios_passages_together(tmp_path):
    """Labels with ``sweep_scenario_id`` (a sweep's consolidated labels): the healthy and
    faulted passages of one sweep scenario land on the same side, and units are
    stratified by their fault (not by the healthy passage every unit has).

    Reference: the split contract; 12 sweep scenarios x (healthy + one of 3 faults),
    test fraction 0.25 -> 1 unit per fault kind in the test set (round(0.25 x 4) = 1).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from pipeline.ml import SensorWindows

    rows = []
    for i in range(12):
        sid, kind = f"s{i:02d}", ("pad", "void", "crack")[i % 3]
        for run_id, label in (("healthy", "healthy"), (f"{kind}-x", kind)):
            pid = f"{sid}.{run_id}"
            part = tmp_path / "sensors" / "signals" / f"scenario={pid}" / "part-0.parquet"
            part.parent.mkdir(parents=True)
            t = np.arange(400) / 1000.0
            pq.write_table(pa.table({"time_s": t, "sg0": np.sin(t).astype(np.float32)}), part)
            rows.append({"scenario_id": pid, "fault_kind": label, "severity": 0.5,
                         "onset_s": 0.0, "end_s": np.inf, "sweep_scenario_id": sid})
    pq.write_table(pa.Table.from_pylist(rows), tmp_path / "sensors" / "labels.parquet")
    w = SensorWindows(tmp_path, 0.1, 0.1)
    train, test = w.group_split(0.25, seed=3)
    assert not set(w.split_units[train]) & set(w.split_units[test])
    test_units = sorted(set(w.split_units[test]))
    assert len(test_units) == 3
    assert sorted({lab for lab in w.labels[test] if lab != "healthy"}) == ["crack", "pad", "void"]
    assert "healthy" in set(w.labels[test]) and "healthy" in set(w.labels[train])


def test_sensors_choose_their_sample_rate_table(tmp_path):
    """Sensors of the accelerometer-rate table select it (its own sample rate); sensors
    spanning the strain and accelerometer tables are refused with a one-line error.

    Reference: the run layout (sensors/signals = strain rate, signals_<fs>hz others);
    expected rates 1000 and 5000 Hz exactly (record of 400 and 2000 samples)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from pipeline.ml import SensorWindows

    for table, fs, col in (("signals", 1000.0, "sg0"), ("signals_5000hz", 5000.0, "ac0")):
        for sid in ("a", "b"):
            part = tmp_path / "sensors" / table / f"scenario={sid}" / "part-0.parquet"
            part.parent.mkdir(parents=True)
            t = np.arange(int(0.4 * fs)) / fs
            pq.write_table(pa.table({"time_s": t, col: np.cos(t).astype(np.float32)}), part)
    pq.write_table(pa.Table.from_pylist([
        {"scenario_id": "a", "fault_kind": "healthy"}, {"scenario_id": "b", "fault_kind": "pad"}]),
        tmp_path / "sensors" / "labels.parquet")
    acc = SensorWindows(tmp_path, 0.1, 0.1, sensors=["ac0"])
    assert acc.table == "signals_5000hz" and acc.sample_rate_hz == pytest.approx(5000.0)
    assert acc[0][0].shape == (1, 500)
    assert SensorWindows(tmp_path, 0.1, 0.1).sample_rate_hz == pytest.approx(1000.0)
    with pytest.raises(ValueError, match="span several sample rates"):
        SensorWindows(tmp_path, 0.1, 0.1, sensors=["sg0", "ac0"])
