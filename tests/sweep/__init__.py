"""Synthetic test stages for the sweep machinery, the training feed and the report.

The real MBS, FE and sensor stages are built elsewhere; these small stages stand in for
them so that sweeps, resume, the windows feed and the detector are tested now:

* ``track``: the real track stage (pipeline.track).
* ``synth_model``: shared across scenarios (reads only the track config): the Winkler
  beam parameter beta = (k / (4 E I))**0.25 of the rail on its pads (the role the FE
  model and modal basis play in a real sweep).
* ``synth_signals``: seeded, per scenario: six strain-gauge-like channels over the first
  sleepers after the switch toe, the Winkler deflection line of four axles passing at the
  scenario speed, a fault-dependent signature (pad: softer and wider line; void: 35 Hz
  ringing as axles cross the fault; crack: 180 Hz ringing; wheel flat: 60 Hz impacts
  once per wheel turn) and seeded white noise; written in pipeline.io's layout
  (sensors/signals/scenario=<id>/part-0.parquet, sensors/labels.parquet).

The config used is :class:`SynthConfig`: the project's Config plus the ``synth``
section these stages read.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline.config.fields import field
from pipeline.config.schema import Config
from pipeline.runner.stage import Stage, StageInputs, StageResult
from pipeline.track.stage import TRACK_STAGE

FAULT_KINDS = ("healthy", "pad", "void", "crack", "wheel_flat")
#: axle offsets behind the first axle (m): two bogies, 2.56 m wheelbase, 19 m centres
AXLE_OFFSETS_M = np.array([0.0, 2.56, 19.0, 21.56])
WHEEL_CIRCUMFERENCE_M = 2 * np.pi * 0.46


@dataclass(frozen=True)
class SynthSection:
    """Keys of the synthetic stages (one section, so it never collides with the
    project's own sections as they grow)."""

    fault_kind: str = field("healthy", choices=FAULT_KINDS, doc="fault kind")
    severity: float = field(0.0, ge=0.0, le=1.0, doc="fault severity (0 none, 1 severe)")
    location_m: float = field(1.5, unit="m", ge=-10.0, le=20.0, doc="fault position along the track")
    noise_seed: int = field(0, ge=0, le=2**31, doc="sensor noise seed")
    sample_rate_hz: float = field(1000.0, unit="Hz", gt=10.0, le=20000.0, doc="sample rate")
    duration_s: float = field(2.0, unit="s", gt=0.1, le=60.0, doc="record length")
    n_sensors: int = field(6, ge=1, le=64, doc="strain gauges on consecutive sleepers after the toe")
    noise_rms: float = field(0.05, ge=0.0, le=10.0, doc="noise RMS relative to the static peak")
    axle_load_N: float = field(100e3, unit="N", gt=0.0, le=400e3, doc="static axle load")
    fail_on_purpose: bool = field(False, doc="test hook: the signals stage raises")


@dataclass(frozen=True)
class SynthConfig(Config):
    """The project's Config plus the ``synth`` section the synthetic stages read."""

    synth: SynthSection = field(default_factory=SynthSection, doc="synthetic stages")


def model_stage(inputs: StageInputs) -> StageResult:
    """Winkler beta of the rail on pads: beta = (k / (4 E I))**0.25, k = k_pad / spacing."""
    track = inputs.config.track
    layout = inputs.upstream["track"]
    spacing_m = float(np.median(layout.sleepers["spacing_m"]))
    k_N_per_m2 = track.railpad.stiffness_N_per_m / spacing_m
    ei_N_m2 = track.rail_material.young_Pa * 3038.3e-8
    beta = (k_N_per_m2 / (4.0 * ei_N_m2)) ** 0.25
    return StageResult(value={"beta_1_per_m": beta, "k_N_per_m2": k_N_per_m2},
                       documents={"synth_model/model.json": {"beta_1_per_m": beta}},
                       metrics={"beta_1_per_m": beta})


def _ring(t_s, t_hit_s, freq_hz, decay_s):
    """Damped sinusoids starting at each ``t_hit_s`` (..., n_hits) summed over hits."""
    dt = t_s[..., None, :] - t_hit_s[..., :, None]
    return np.sum(np.where(dt >= 0, np.exp(-np.maximum(dt, 0) / decay_s)
                           * np.sin(2 * np.pi * freq_hz * dt), 0.0), axis=-2)


def synth_signals(config, scenario_id: str, seed: int, beta_1_per_m: float,
                  sensor_x_m: np.ndarray) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The synthetic record (time_s + one column per gauge) and its labels table."""
    s = f = p = config.synth
    v = config.scenario.speed_mps
    t = np.arange(int(round(s.duration_s * s.sample_rate_hz))) / s.sample_rate_hz
    x0 = sensor_x_m.mean() - 0.3 * v * s.duration_s
    xa = x0 + v * t[None, :] - AXLE_OFFSETS_M[:, None]                      # (4, n)
    kind = f.fault_kind
    w = f.severity * np.exp(-((sensor_x_m - f.location_m) / 1.5) ** 2)        # (m,)
    if kind == "healthy":
        w = np.zeros_like(w)
    beta = beta_1_per_m * (1 - 0.3 * w if kind == "pad" else np.ones_like(w))
    u = np.abs(xa[:, None, :] - sensor_x_m[None, :, None]) * beta[None, :, None]
    line = np.exp(-u) * (np.cos(u) + np.sin(u))                               # (4, m, n)
    amp = 1.0 + (1.5 * w if kind == "pad" else 0.8 * w if kind == "void" else 0.0 * w)
    y = (p.axle_load_N / 100e3) * amp[:, None] * line.sum(axis=0)             # (m, n)
    t_cross = (f.location_m - x0 + AXLE_OFFSETS_M) / v                        # (4,)
    if kind in ("void", "crack"):
        freq, decay = (35.0, 0.05) if kind == "void" else (180.0, 0.02)
        y = y + 0.6 * w[:, None] * _ring(t, t_cross, freq, decay)[None, :]
    if kind == "wheel_flat":
        hits = np.arange(0.0, s.duration_s, WHEEL_CIRCUMFERENCE_M / v) + 0.013
        y = y + 0.8 * f.severity * line.max(axis=0) * _ring(t, hits, 60.0, 0.015)[None, :]
    rng = np.random.default_rng(np.random.SeedSequence([seed, s.noise_seed]))
    y = y + s.noise_rms * rng.standard_normal(y.shape)
    frame = pd.DataFrame({"time_s": t})
    for j in range(y.shape[0]):
        frame[f"sg{j:02d}"] = (1e-5 * y[j]).astype(np.float32)
    labels = pd.DataFrame({"scenario_id": [scenario_id], "fault_kind": [kind],
                           "location_m": [f.location_m], "severity": [f.severity],
                           "onset_s": [0.0], "end_s": [np.inf],
                           "parameters": [json.dumps({"axle_load_N": p.axle_load_N})]})
    return frame, labels


def signals_stage(inputs: StageInputs) -> StageResult:
    """Seeded synthetic signals of one scenario in pipeline.io's signal layout."""
    config = inputs.config
    if config.synth.fail_on_purpose:
        raise RuntimeError("synthetic failure on purpose")
    layout = inputs.upstream["track"]
    x = layout.sleepers["x_m"].to_numpy()
    sensor_x_m = x[x >= layout.toe_x_m][: config.synth.n_sensors]
    frame, labels = synth_signals(config, inputs.scenario_id, inputs.seed,
                                  inputs.upstream["synth_model"]["beta_1_per_m"], sensor_x_m)
    sid = inputs.scenario_id
    return StageResult(tables={f"sensors/signals/scenario={sid}/part-0.parquet": frame,
                               "sensors/labels.parquet": labels},
                       value={"n_samples": len(frame)},
                       metrics={"n_samples": len(frame), "fault_kind": config.synth.fault_kind})


MODEL_STAGE = Stage("synth_model", model_stage, ("track.railpad", "track.rail_material"),
                    upstream=("track",), description="synthetic shared model")
SIGNALS_STAGE = Stage("synth_signals", signals_stage, ("synth", "scenario"),
                      upstream=("track", "synth_model"), uses_seed=True,
                      description="synthetic signals")


def synth_stages() -> dict[str, Stage]:
    """track + synth_model + synth_signals."""
    return {s.name: s for s in (TRACK_STAGE, MODEL_STAGE, SIGNALS_STAGE)}


def sweep_table(n_samples: int = 200, seed: int = 7, **extra_factors) -> dict:
    """A Latin-hypercube SWEEP table over the synthetic config's factors."""
    factors = {
        "fault_kind": {"key": "synth.fault_kind", "values": list(FAULT_KINDS)},
        "fault_severity": {"key": "synth.severity", "min": 0.6, "max": 1.0},
        "fault_location": {"key": "synth.location_m", "min": 0.5, "max": 3.0},
        "speed": {"min": 8.0, "max": 20.0},
        "axle_load": {"key": "synth.axle_load_N", "min": 80e3, "max": 120e3},
        "noise_seed": {"key": "synth.noise_seed", "min": 0, "max": 1000, "integer": True},
    }
    factors.update(extra_factors)
    # the through route: 20 m/s is above the diverging route's curving limit (12.6 m/s on
    # R 160 m, pipeline.config.limits); the synthetic stages do not read the route
    return {"sweep": {"name": "synthetic", "design": "lhs", "samples": n_samples, "seed": seed},
            "fixed": {"scenario.route": "through"}, "factors": factors}


# -- helpers shared by the sweep, ml and report tests ----------------------------

import atexit  # noqa: E402
import hashlib  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

_SESSION: dict = {}


def session_root() -> Path:
    """A temporary folder for this test process (removed at exit)."""
    if "root" not in _SESSION:
        root = Path(tempfile.mkdtemp(prefix="snc-sweep-tests-"))
        atexit.register(shutil.rmtree, root, True)
        _SESSION["root"] = root
    return _SESSION["root"]


def shared_cache() -> Path:
    """One stage cache for every test sweep (the track stage is computed once)."""
    return session_root() / "cache"


def synthetic_design(n_samples: int = 200, seed: int = 7, **extra_factors):
    """The validated synthetic LHS design."""
    from pipeline.sweep import sweep_from_dict

    return sweep_from_dict(sweep_table(n_samples, seed, **extra_factors), "synthetic.toml",
                           config_class=SynthConfig)


def run_synthetic(out, workers: int = 2, n_samples: int = 200, scheduler=None,
                  scenario_ids=None, progress=False):
    """Run the synthetic sweep (shared test cache) and return its SweepReport."""
    from pipeline.sweep import run_sweep

    return run_sweep(synthetic_design(n_samples), out, workers=workers, scheduler=scheduler,
                     stages=synth_stages(), cache_dir=shared_cache(), progress=progress,
                     scenario_ids=scenario_ids)


def reference_sweep() -> Path:
    """The uninterrupted 200-scenario, 2-worker synthetic sweep (run once per process)."""
    if "reference" not in _SESSION:
        out = session_root() / "reference"
        report = run_synthetic(out, workers=2)
        assert report.done == 200 and not report.failed, report.failed[:3]
        _SESSION["reference"] = out
    return _SESSION["reference"]


def content_hashes(out) -> dict[str, str]:
    """scenario id -> SHA-256 over its data files (path and bytes), read from disk.

    Independent of the sweep's own records: walks ``scenarios/<id>/`` and hashes every
    file except manifest.json and scenario.json (timings, versions) and the cache.
    """
    result = {}
    for folder in sorted((Path(out) / "scenarios").iterdir()):
        h = hashlib.sha256()
        for path in sorted(folder.rglob("*")):
            rel = path.relative_to(folder).as_posix()
            if (path.is_dir() or rel.startswith(".cache/") or rel in (
                    "manifest.json", "scenario.json", ".lock")):
                continue
            h.update(rel.encode() + b"\0" + path.read_bytes())
        result[folder.name] = h.hexdigest()
    return result


def trained_sweep() -> Path:
    """A copy (hard links) of the reference sweep's dataset with `snc train` run on it,
    once with all sensors and once with a two-sensor ranking (sg02, sg03)."""
    if "trained" not in _SESSION:
        import argparse
        import os

        import pandas as pd

        from pipeline.ml.detector import add_train_parser

        out = session_root() / "trained"
        shutil.copytree(reference_sweep() / "sensors", out / "sensors", copy_function=os.link)
        shutil.copy(reference_sweep() / "sweep_manifest.json", out / "sweep_manifest.json")
        ranking = out / "ranking.parquet"
        pd.DataFrame({"rank": [2, 1, 3], "sensor_id": ["sg03", "sg02", "sg05"]}).to_parquet(ranking)
        parser = argparse.ArgumentParser()
        add_train_parser(parser.add_subparsers())
        args = parser.parse_args(["train", str(out), "--sensors", str(ranking), "--top", "2"])
        assert args.func(args) == 0
        _SESSION["trained"] = out
    return _SESSION["trained"]
