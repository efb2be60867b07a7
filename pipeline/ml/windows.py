"""Fixed-length labelled windows of a run's sensor signals (a training feed).

Reads the hive-partitioned signal table ``<run>/sensors/signals/scenario=<id>/part-*``
(pipeline.io layout) lazily through ``pyarrow.dataset``: only Parquet footers are read
when the index is built, and a window reads only the row groups it overlaps (a small
LRU cache of decoded row groups bounds the memory). Labels come from
``<run>/sensors/labels.parquet``, one row per scenario (docs/data_dictionary.md: its
columns are scenario_id, fault_kind, category, location_m, severity, severity_unit,
onset_s and params; a sweep's adds sweep_scenario_id): a window takes the label of its
scenario's fault when the fault is active at the window's centre time (``onset_s <= t``,
and ``t < end_s`` for a labels table that has an ``end_s`` column; the labels the
pipeline writes have none: a fault lasts to the end of the record; the most severe if
several rows apply), and ``"healthy"`` (0 for a numeric label) where none is active. The
signal tables' partition key is ``scenario``; it holds the labels' ``scenario_id``.

``SensorWindows`` has ``__len__`` and ``__getitem__`` returning ``(x, label)`` with
``x`` a float32 array (n_sensors, n_samples), the protocol torch's DataLoader accepts.
"""

from __future__ import annotations

import collections
import math
import re
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from pipeline.io.parquet import signals_dataset

__all__ = ["SensorWindows", "window_starts", "signal_tables", "signal_table_of"]

_PART_RE = re.compile(r"part-(\d+)\.parquet$")


def window_starts(n_samples: int, window: int, hop: int) -> np.ndarray:
    """Start indices of the windows of ``window`` samples every ``hop`` samples.

    ``floor((n_samples - window) / hop) + 1`` windows, none if the record is shorter
    than one window; every window lies wholly inside the record.
    """
    if window < 1 or hop < 1:
        raise ValueError(f"window and hop must be >= 1 sample, got {window}, {hop}")
    if n_samples < window:
        return np.zeros(0, dtype=np.int64)
    return np.arange(0, n_samples - window + 1, hop, dtype=np.int64)


def signal_tables(run_dir) -> dict[str, list[str]]:
    """Signal tables of a run (``sensors/signals*``, one per sample rate) -> their sensor
    columns (read from one file's schema)."""
    out = {}
    for root in sorted((Path(run_dir) / "sensors").glob("signals*")):
        part = next(root.glob("scenario=*/part-*.parquet"), None)
        if part is not None:
            out[root.name] = [n for n in pq.read_schema(part).names if n not in ("time_s", "scenario")]
    return out


def signal_table_of(run_dir, sensors: Sequence[str] | None) -> str:
    """The table holding all of ``sensors`` ("signals", the strain-rate table, for None);
    a ValueError naming them when they span sample rates or are unknown."""
    if sensors is None:
        return "signals"
    tables = signal_tables(run_dir)
    holding = [t for t, cols in tables.items() if set(sensors) <= set(cols)]
    if holding:
        return holding[0]
    found = {s: t for t, cols in tables.items() for s in cols if s in set(sensors)}
    if set(found) == set(sensors):
        raise ValueError(f"sensors span several sample rates ({', '.join(sorted(set(found.values())))}); "
                         f"choose sensors of one table")
    return "signals"   # the unknown ones are reported with the table's columns


class SensorWindows:
    """Labelled fixed-length windows of every scenario of a run.

    Parameters
    ----------
    run_dir : str or Path
        Run directory (or a sweep folder) with ``sensors/signals`` and
        ``sensors/labels.parquet``.
    window_s, hop_s : float
        Window length and hop (s); rounded to whole samples at the record's rate.
    sensors : sequence of str, optional
        Sensor columns to use, in this order (default: all, in table order).
    label : str
        Labels column giving each window's label (default ``"fault_kind"``).
    cache_row_groups : int
        Decoded row groups kept in memory (LRU).
    table : str, optional
        Signal table (``"signals"``: strain rate; ``"signals_5000hz"``: accelerometers);
        default: the one holding ``sensors`` (:func:`signal_table_of`), else "signals".

    Attributes
    ----------
    sensors : list of str
    sample_rate_hz : float
    window_samples, hop_samples : int
    labels : ndarray (n_windows,)      label of every window
    groups : ndarray (n_windows,)      scenario id of every window
    split_units : ndarray (n_windows,) what a split keeps together: the sweep scenario id
                                       (labels column ``sweep_scenario_id``) or the scenario
    starts : ndarray (n_windows,)      first sample of every window in its scenario
    classes : ndarray                  sorted distinct labels
    codes : ndarray (n_windows,)       index of each label in ``classes``
    """

    def __init__(self, run_dir, window_s: float, hop_s: float,
                 sensors: Sequence[str] | None = None, label: str = "fault_kind",
                 cache_row_groups: int = 8, table: str | None = None):
        for name, value in (("window_s", window_s), ("hop_s", hop_s)):
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        self.run_dir = Path(run_dir)
        self.table = table if table is not None else signal_table_of(self.run_dir, sensors)
        root = self.run_dir / "sensors" / self.table
        if not root.is_dir():
            raise ValueError(f"run_dir has no sensors/{self.table} folder: {str(self.run_dir)!r}")
        dataset = signals_dataset(root)
        columns = [n for n in dataset.schema.names if n not in ("time_s", "scenario")]
        if sensors is None:
            self.sensors = columns
        else:
            unknown = [s for s in sensors if s not in columns]
            if unknown or not sensors:
                raise ValueError(f"sensors: unknown {unknown or 'empty list'}; the run has "
                                 f"{', '.join(columns[:8])}{' ...' if len(columns) > 8 else ''}")
            self.sensors = list(sensors)
        self._index_row_groups(dataset)
        self.window_samples = int(round(window_s * self.sample_rate_hz))
        self.hop_samples = int(round(hop_s * self.sample_rate_hz))
        if self.window_samples < 1 or self.hop_samples < 1:
            raise ValueError(f"window_s and hop_s must span >= 1 sample at "
                             f"{self.sample_rate_hz:g} Hz, got {window_s}, {hop_s}")
        self._index_windows()
        self.label = label
        self._label_windows(label)
        self._cache: collections.OrderedDict = collections.OrderedDict()
        self._cache_size = max(int(cache_row_groups), 1)

    # -- index -------------------------------------------------------------------
    def _index_row_groups(self, dataset: ds.Dataset) -> None:
        rows = []
        for frag in dataset.get_fragments():
            sid = ds.get_partition_keys(frag.partition_expression)["scenario"]
            meta = frag.metadata
            t_col = meta.schema.names.index("time_s")
            part = int(_PART_RE.search(frag.path).group(1))
            for g in range(meta.num_row_groups):
                rg = meta.row_group(g)
                stats = rg.column(t_col).statistics
                rows.append((sid, part, g, frag.path, rg.num_rows, stats.min, stats.max))
        if not rows:
            raise ValueError(f"run_dir has no signal files: {str(self.run_dir)!r}")
        rg = pd.DataFrame(rows, columns=["scenario", "part", "group", "path", "n", "t_min", "t_max"])
        rg = rg.sort_values(["scenario", "part", "group"], kind="stable").reset_index(drop=True)
        rg["row0"] = rg.groupby("scenario")["n"].cumsum() - rg["n"]
        per = rg.groupby("scenario", sort=True).agg(n=("n", "sum"), t0=("t_min", "min"),
                                                    t1=("t_max", "max"))
        multi = per["n"] > 1
        rates = (per["n"][multi] - 1) / (per["t1"][multi] - per["t0"][multi])
        if rates.empty:
            raise ValueError("run_dir: every record has a single sample; no sample rate")
        fs = float(np.median(rates))
        if not np.allclose(rates, fs, rtol=1e-6):
            raise ValueError(f"run_dir: sample rates differ between scenarios "
                             f"({rates.min():g} to {rates.max():g} Hz); use one table per rate")
        self.sample_rate_hz = fs
        self._row_groups = rg
        self._scenarios = per.index.to_numpy()
        self._n_samples = per["n"].to_numpy(np.int64)
        self._t0_s = per["t0"].to_numpy(float)

    def _index_windows(self) -> None:
        counts = np.array([window_starts(n, self.window_samples, self.hop_samples).size
                           for n in self._n_samples], dtype=np.int64)
        self._scenario_of = np.repeat(np.arange(counts.size), counts)
        first = np.repeat(np.cumsum(counts) - counts, counts)
        self.starts = (np.arange(counts.sum(), dtype=np.int64) - first) * self.hop_samples
        self.groups = self._scenarios[self._scenario_of]

    def _label_windows(self, label: str) -> None:
        path = self.run_dir / "sensors" / "labels.parquet"
        table = pq.read_table(path).to_pandas() if path.is_file() else pd.DataFrame()
        if label not in table.columns:
            raise ValueError(f"label must be a column of sensors/labels.parquet "
                             f"({', '.join(map(str, table.columns)) or 'missing file'}), got {label!r}")
        numeric = pd.api.types.is_numeric_dtype(table[label])
        default = 0.0 if numeric else "healthy"
        centre_s = (self._t0_s[self._scenario_of]
                    + (self.starts + (self.window_samples - 1) / 2) / self.sample_rate_hz)
        win = pd.DataFrame({"scenario_id": self.groups, "w": np.arange(len(self.groups)),
                            "t": centre_s})
        lab = pd.DataFrame({"scenario_id": table["scenario_id"].astype(str),
                            "value": table[label],
                            "onset": table.get("onset_s", pd.Series(0.0, index=table.index)),
                            "end": table.get("end_s", pd.Series(np.inf, index=table.index)),
                            "severity": table.get("severity", pd.Series(0.0, index=table.index))})
        lab["end"] = lab["end"].fillna(np.inf)
        lab["onset"] = lab["onset"].fillna(0.0)
        joined = win.merge(lab, on="scenario_id", how="inner")
        active = joined[(joined["onset"] <= joined["t"]) & (joined["t"] < joined["end"])]
        best = active.sort_values(["w", "severity"], ascending=[True, False],
                                  kind="stable").drop_duplicates("w")
        values = np.full(len(self.groups), default, dtype=object)
        values[best["w"].to_numpy()] = best["value"].to_numpy()
        self.labels = values.astype(float) if numeric else values.astype(str)
        self.classes, self.codes = np.unique(self.labels, return_inverse=True)
        self._default_label = default
        # split unit of each record: its sweep scenario when the labels name one (the
        # healthy and faulted passages of one sweep scenario share its vehicle passage
        # and must sit on the same side of a split), else the record itself
        owner = {} if "sweep_scenario_id" not in table.columns else dict(zip(
            table["scenario_id"].astype(str), table["sweep_scenario_id"].astype(str)))
        unit = np.array([owner.get(str(s), str(s)) for s in self._scenarios], dtype=object)
        self.split_units = unit[self._scenario_of]

    # -- reading -----------------------------------------------------------------
    def __len__(self) -> int:
        return int(self.starts.size)

    def _row_group(self, path: str, group: int) -> np.ndarray:
        key = (path, group)
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        table = pq.ParquetFile(path).read_row_group(group, columns=self.sensors)
        block = np.stack([table.column(s).to_numpy().astype(np.float32, copy=False)
                          for s in self.sensors])
        self._cache[key] = block
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return block

    def read(self, scenario_id: str, row0: int, row1: int) -> np.ndarray:
        """Samples ``row0 <= i < row1`` of one scenario as float32 (n_sensors, n)."""
        rg = self._row_groups[self._row_groups["scenario"] == scenario_id]
        ends = (rg["row0"] + rg["n"]).to_numpy()
        first = int(np.searchsorted(ends, row0, side="right"))
        pieces = []
        for _, g in rg.iloc[first:].iterrows():
            if g["row0"] >= row1:
                break
            block = self._row_group(g["path"], int(g["group"]))
            pieces.append(block[:, max(row0 - g["row0"], 0): row1 - g["row0"]])
        return np.concatenate(pieces, axis=1) if len(pieces) > 1 else pieces[0]

    def __getitem__(self, index) -> tuple[np.ndarray, object]:
        i = int(index)
        if not -len(self) <= i < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} windows")
        i %= len(self)
        start = int(self.starts[i])
        x = self.read(self.groups[i], start, start + self.window_samples)
        return x, self.labels[i]

    def iter_batches(self, indices: Sequence[int] | None = None,
                     max_windows: int = 512) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Yield ``(window indices, windows (k, n_sensors, n_samples))`` scenario by scenario.

        Each batch reads one contiguous stretch of one scenario once and cuts the
        windows out of it as strided views, so features of many windows are cheap.
        """
        idx = np.arange(len(self)) if indices is None else np.asarray(indices, dtype=np.int64)
        idx = idx[np.lexsort((self.starts[idx], self._scenario_of[idx]))]
        bounds = np.flatnonzero(np.diff(self._scenario_of[idx])) + 1
        for chunk in np.split(idx, bounds):
            for k in range(0, chunk.size, max_windows):
                part = chunk[k:k + max_windows]
                row0 = int(self.starts[part].min())
                row1 = int(self.starts[part].max()) + self.window_samples
                block = self.read(self.groups[part[0]], row0, row1)
                views = np.lib.stride_tricks.sliding_window_view(
                    block, self.window_samples, axis=1)            # (m, n_pos, w)
                yield part, np.transpose(views[:, self.starts[part] - row0, :], (1, 0, 2))

    # -- splits ------------------------------------------------------------------
    def group_split(self, test_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """Train and test window indices, split by scenario (a passage is on one side).

        The split unit is the scenario, or the sweep scenario when the labels have a
        ``sweep_scenario_id`` column (:attr:`split_units`: its healthy and faulted
        passages go to the same side). Units are stratified by their most frequent
        window label other than the healthy one (the healthy label if it is all they
        have): within each label a seeded shuffle puts ``round(test_fraction * n)`` units
        in the test set (at least one when the label has two or more, never all).
        """
        if not isinstance(test_fraction, (int, float)) or not 0 < test_fraction < 1:
            raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction!r}")
        rng = np.random.default_rng(seed)
        frame = pd.DataFrame({"u": self.split_units, "y": self.labels})
        default = self._default_label

        def stratum(v: pd.Series):
            faulty = v[v != default]
            return (faulty if faulty.size else v).value_counts().index[0]

        major = frame.groupby("u", sort=True)["y"].agg(stratum)
        test_units = []
        for _, members in major.groupby(major, sort=True):
            ids = rng.permutation(members.index.to_numpy())
            n_test = min(max(int(round(test_fraction * ids.size)), 1 if ids.size > 1 else 0),
                         ids.size - 1)
            test_units.extend(ids[:n_test])
        is_test = np.isin(self.split_units, np.asarray(test_units, dtype=object))
        return np.flatnonzero(~is_test), np.flatnonzero(is_test)
