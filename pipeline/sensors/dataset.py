"""Signals of a scenario: candidates -> measurands -> sensor chain -> Parquet + MCAP.

:func:`candidate_measurands` turns any :class:`~pipeline.sensors.provider.ResponseProvider`
into each candidate's true measurand (bridge strain or acceleration);
:func:`scenario_signals` runs the sensor chains (:mod:`pipeline.sensors.models`);
:func:`write_scenario` streams one scenario's partitions (pipeline.io.SignalWriter) and
MCAP log (pipeline.io.ScenarioLog: /sensors, /preview, /wheel_rail, /events);
:func:`write_sensor_dataset` does it for every scenario.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd
import scipy.sparse as sp

from pipeline import progress
from pipeline.config.sensors_section import SensorsConfig
from pipeline.faults.sensor import sensor_faults_for
from pipeline.io.mcap_log import ScenarioLog
from pipeline.io.parquet import SignalWriter
from pipeline.runner.hashing import derive_seed
from pipeline.runner.outputs import json_default
from pipeline.sensors.candidates import measurement_terms, spec_kind
from pipeline.sensors.models import bridge_output, default_spec, indicated_strain, resample, sensor_chain
from pipeline.sensors.provider import ResponseProvider, WheelRailInput

__all__ = ["sensor_specs", "candidate_measurands", "SignalGroup", "scenario_signals", "table_root",
           "write_scenario", "passage_events", "features_table", "write_sensor_dataset", "noise_std"]


def sensor_specs(section=None) -> dict:
    """Sensor-chain spec per spec kind, with the ``[sensors]`` overrides applied.

    Keys "strain_gauge" and the configured accelerometer kind. Noise overrides are
    white amplitude spectral densities (unit/sqrt(Hz)), squared into the PSD.
    """

    sec = section or SensorsConfig()
    strain = default_spec("strain_gauge").with_(sample_rate_hz=sec.strain_sample_rate_hz,
                                                gauge_length_m=sec.gauge_length_m)
    accel = default_spec(sec.accelerometer_kind).with_(sample_rate_hz=sec.accel_sample_rate_hz)
    if sec.strain_noise_asd_per_rthz is not None:
        strain = strain.with_(noise_white_psd=sec.strain_noise_asd_per_rthz**2)
    if sec.accel_noise_asd_mps2_per_rthz is not None:
        accel = accel.with_(noise_white_psd=sec.accel_noise_asd_mps2_per_rthz**2)
    if sec.strain_full_scale is not None:
        strain = strain.with_(full_scale=sec.strain_full_scale)
    if sec.accel_full_scale_mps2 is not None:
        accel = accel.with_(full_scale=sec.accel_full_scale_mps2)
    if sec.adc_bits is not None:
        strain, accel = strain.with_(adc_bits=sec.adc_bits), accel.with_(adc_bits=sec.adc_bits)
    return {"strain_gauge": strain, accel.kind: accel}


def candidate_measurands(provider: ResponseProvider, candidates: pd.DataFrame, *,
                         gauge_factor: float = 2.0, n_gauge_points: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """True measurand of every candidate over the passage.

    Strain gauges and shear bridges: the indicated strain ``4/k Vo/Ve`` of their
    Wheatstone bridge (exact bridge equation, :func:`pipeline.sensors.models.bridge_output`)
    from the gauge-averaged arm strains; accelerometers: acceleration along the axis
    (m/s^2). Returns (time_s (n_t,), values (n_candidates, n_t)).
    """

    terms = measurement_terms(candidates, n_gauge_points)
    n_c = len(candidates)
    if hasattr(provider, "combined_response"):
        return _combined_measurands(provider, candidates, terms, gauge_factor)
    if hasattr(provider, "prefetch"):   # one passage for all quantities (FE provider)
        provider.prefetch([(terms.points_m[terms.quantity == q], q, terms.directions[terms.quantity == q])
                           for q in ("strain", "acceleration") if np.any(terms.quantity == q)])
    out, time_s = None, None
    arms = None
    for quantity in ("strain", "acceleration"):
        sel = np.flatnonzero(terms.quantity == quantity)
        if sel.size == 0:
            continue
        time_s, vals = provider.response(terms.points_m[sel], quantity, terms.directions[sel])
        if out is None:
            out = np.zeros((n_c, time_s.size))
        contrib = terms.weight[sel, None] * vals
        if quantity == "strain":
            arms = np.zeros((n_c, 4, time_s.size))
            np.add.at(arms, (terms.candidate[sel], terms.arm[sel]), contrib)
        else:
            np.add.at(out, terms.candidate[sel], contrib)
    if arms is not None:
        strain = np.flatnonzero(candidates["kind"].isin(("strain_gauge", "shear_bridge")).to_numpy())
        out[strain] = indicated_strain(bridge_output(arms[strain], gauge_factor, axis=1), gauge_factor)
    return time_s, out


def _combined_measurands(provider, candidates: pd.DataFrame, terms, gauge_factor: float):
    """:func:`candidate_measurands` with the linear sums (gauge points into bridge arms,
    accelerometer terms into candidates) done on the provider's observation rows
    (``combined_response``): one passage for both quantities, one recorded row per arm
    instead of per gauge point (the FE passage's output product is ~6x smaller on the
    default candidates); the bridge equation is applied to the arms as before."""


    n_c = len(candidates)
    reqs = {}
    for quantity in ("strain", "acceleration"):
        sel = np.flatnonzero(terms.quantity == quantity)
        if sel.size == 0:
            continue
        if quantity == "strain":
            grp, inv = np.unique(np.stack([terms.candidate[sel], terms.arm[sel]], axis=1), axis=0,
                                 return_inverse=True)
        else:
            grp, inv = np.unique(terms.candidate[sel], return_inverse=True)
        W = sp.csr_matrix((terms.weight[sel], (np.ravel(inv), np.arange(sel.size))), shape=(len(grp), sel.size))
        reqs[quantity] = (terms.points_m[sel], terms.directions[sel], grp, W)
    if not reqs:
        return None, None
    provider.prefetch([(p, q, d, None, W) for q, (p, d, _, W) in reqs.items()])
    out, arms, time_s = None, None, None
    for quantity, (p, d, grp, W) in reqs.items():
        time_s, vals = provider.combined_response(p, quantity, d, W)
        if out is None:
            out = np.zeros((n_c, time_s.size))
        if quantity == "strain":
            arms = np.zeros((n_c, 4, time_s.size))
            arms[grp[:, 0], grp[:, 1]] = vals
        else:
            out[grp] = vals
    if arms is not None:
        strain = np.flatnonzero(candidates["kind"].isin(("strain_gauge", "shear_bridge")).to_numpy())
        out[strain] = indicated_strain(bridge_output(arms[strain], gauge_factor, axis=1), gauge_factor)
    return time_s, out


@dataclass
class SignalGroup:
    """The signals of one sample rate: ids, units, time (n,), values (n_channels, n)."""

    spec_kind: str
    sample_rate_hz: float
    sensor_ids: list
    units: list
    time_s: np.ndarray
    values: np.ndarray
    clean: np.ndarray
    labels: list = field(default_factory=list)


def scenario_signals(time_s: np.ndarray, measurand: np.ndarray, candidates: pd.DataFrame, specs: dict,
                     seed: int, scenario, accelerometer_kind: str = "accelerometer_iepe") -> list[SignalGroup]:
    """Run each sensor kind's channels through its chain (noise, drift, ADC, faults).

    Random numbers: one generator per spec kind seeded with
    ``derive_seed(seed, scenario_id, spec_kind)`` (pipeline.runner), so a scenario's
    signals do not depend on the other scenarios or on the order they run in.
    ``clean`` holds the measurand resampled to the sensor rate without noise (for
    features).
    """

    kinds = np.array([spec_kind(k, accelerometer_kind) for k in candidates["kind"]])
    fs_in = 1.0 / float(time_s[1] - time_s[0])
    groups = []
    for sk in sorted(set(kinds)):
        rows = np.flatnonzero(kinds == sk)
        spec = specs[sk]
        ids = candidates["sensor_id"].to_numpy()[rows].tolist()
        rng = np.random.default_rng(derive_seed(int(seed), scenario.scenario_id, sk))
        clean = resample(measurand[rows], fs_in, spec.sample_rate_hz, spec.attenuation_db, spec.passband_frac)
        res = sensor_chain(measurand[rows], fs_in, spec, rng, faults=sensor_faults_for(scenario, ids),
                           sensor_ids=ids, t0_s=float(time_s[0]), resampled=clean)
        groups.append(SignalGroup(sk, spec.sample_rate_hz, ids, [spec.unit] * len(ids), res["time_s"],
                                  res["values"], clean, res["labels"]))
    return groups


def table_root(spec_kind: str, sample_rate_hz: float) -> str:
    """Relative root of a signal table: ``sensors/signals`` for strain, else
    ``sensors/signals_<fs>hz`` (one table per sample rate)."""
    return "sensors/signals" if spec_kind == "strain_gauge" else f"sensors/signals_{int(round(sample_rate_hz))}hz"


def _sensor_meta(candidates: pd.DataFrame, ids, unit: str) -> dict:
    keys = ["kind", "x_m", "rail", "face", "y_m", "z_m", "direction", "gauge_length_m"]
    rows = candidates.set_index("sensor_id").loc[list(ids), keys]
    # one conversion of the rows to Python scalars (per-cell .at costs ~0.4 s a scenario)
    return {s: dict({"unit": unit}, **rec) for s, rec in zip(rows.index, rows.to_dict("records"))}


def write_scenario(run_dir, scenario, groups: Sequence[SignalGroup], candidates: pd.DataFrame, *,
                   dtype: str = "float32", run: dict | None = None, wheels: WheelRailInput | None = None,
                   events: Sequence[tuple[float, str]] = (), config: Any = None, write_mcap: bool = True,
                   block_s: float = 0.1, preview_rate_hz: float = 50.0, mcap_encoding: str = "protobuf",
                   start_time_ns: int = 0) -> dict:
    """Write one scenario's signal partitions (one per sample rate) and its MCAP log.

    Both get the same samples, cast to ``dtype`` once. MCAP: /sensors and /preview per
    channel, /wheel_rail per contact (decimated to at most 1 kHz), /events (axle
    passing, fault onset), the labels in the metadata record, the config attached;
    ``mcap_encoding`` "protobuf" or "json" (pipeline.io.ScenarioLog); ``start_time_ns`` the
    log time of simulation time 0 (ns since the Unix epoch, ``sensors.record_start_utc``).
    Returns {"parquet": [partition dirs], "mcap": path or None}.
    """

    run_dir = Path(run_dir)
    labels = [dict(_scenario_label(scenario))] + [lab for g in groups for lab in g.labels]
    parts = []
    for g in groups:
        vals = np.ascontiguousarray(g.values.T.astype(dtype))
        meta = dict(run or {}, scenario_labels=labels)
        with SignalWriter(run_dir / table_root(g.spec_kind, g.sample_rate_hz), scenario.scenario_id,
                          g.sample_rate_hz, _sensor_meta(candidates, g.sensor_ids, g.units[0]), dtype=dtype,
                          run=json.loads(json.dumps(meta, default=json_default)), t0_s=float(g.time_s[0])) as w:
            w.write(vals)
        parts.append(w.partition_dir)
    mcap = None
    if write_mcap:
        mcap = run_dir / "logs" / f"{scenario.scenario_id}.mcap"
        mcap.parent.mkdir(parents=True, exist_ok=True)
        cfg = config if config is not None else {}
        with ScenarioLog(mcap, scenario.scenario_id, labels=json.loads(json.dumps(labels, default=json_default)),
                         config=cfg, block_s=block_s, preview_rate_hz=preview_rate_hz, encoding=mcap_encoding,
                         start_time_ns=start_time_ns) as log:
            for g in groups:
                log.add_signals(float(g.time_s[0]), g.sample_rate_hz, g.values.T.astype(dtype), g.sensor_ids, g.units)
            if wheels is not None:
                step = max(1, int(round(1e-3 / wheels.dt_s)))
                for c in range(np.shape(wheels.Q_N)[0]):
                    name = wheels.labels[c] if wheels.labels else f"c{c}"
                    log.add_wheel_rail(name, wheels.time_s[::step], Q_N=np.asarray(wheels.Q_N[c])[::step],
                                       Y_N=np.asarray(wheels.Y_N[c])[::step])
            for t_ev, msg in sorted(events):
                log.add_event(float(t_ev), msg, level="WARNING" if msg.startswith("fault") else "INFO")
    return {"parquet": parts, "mcap": mcap}


def _scenario_label(scenario) -> dict:
    loc = scenario.location_m
    return {"scenario_id": scenario.scenario_id, "fault_kind": scenario.fault_kind, "category": scenario.category,
            "location_m": None if not np.isfinite(loc) else loc, "severity": scenario.severity,
            "onset_s": scenario.onset_s, "params": scenario.params_dict()}


def passage_events(wheels: WheelRailInput, x_ref_m: float, scenario=None) -> list[tuple[float, str]]:
    """Events: each contact passing ``x_ref_m`` (axle passing) and the fault onset."""
    ev = []
    t = np.asarray(wheels.time_s)
    for c in range(np.shape(wheels.x_m)[0]):
        x = np.asarray(wheels.x_m[c])
        k = np.flatnonzero((x[:-1] < x_ref_m) & (x[1:] >= x_ref_m))
        if k.size:
            ev.append((float(t[k[0] + 1]), f"axle passing x = {x_ref_m:.3f} m: {wheels.labels[c] if wheels.labels else c}"))
    if scenario is not None and scenario.category != "healthy":
        ev.append((max(float(scenario.onset_s), float(t[0])), f"fault onset: {scenario.scenario_id}"))
    return ev


def features_table(scenarios, features_by_scenario: dict, sensor_ids) -> pd.DataFrame:
    """One row per scenario, one column per candidate: the peak-to-peak of its noise-free
    signal at the sensor rate (a placement feature, candidate units)."""
    rows = [features_by_scenario[s.scenario_id] for s in scenarios]
    frame = pd.DataFrame(np.array(rows), columns=list(sensor_ids))
    frame.insert(0, "scenario_id", [s.scenario_id for s in scenarios])
    return frame


def write_sensor_dataset(run_dir, candidates: pd.DataFrame, scenarios, provider_for, *, section=None,
                         seed: int = 1, wheels_for=None, x_ref_m: float = 0.0, config: Any = None,
                         run: dict | None = None) -> dict:
    """The sensor stage's streaming outputs: per scenario, signals (Parquet) and log (MCAP).

    Parameters
    ----------
    run_dir : path
        Run directory (``sensors/signals*/scenario=<id>/``, ``logs/<id>.mcap`` below it).
    candidates : DataFrame
        Candidate table (:func:`pipeline.sensors.candidates.generate_candidates`).
    scenarios : sequence of Scenario
    provider_for : callable Scenario -> ResponseProvider
        The response of the track with the scenario's structural / vehicle fault.
    section : SensorsConfig, optional
    seed : int
        The stage seed (runner: ``derive_seed(master, run scenario, "sensors")``).
    wheels_for : callable Scenario -> WheelRailInput, optional
        Wheel loads for the /wheel_rail topic and the axle-passing events (default:
        the provider's ``wheels`` attribute, if any).
    x_ref_m : float
        Position whose passing is logged as an event (the FE centre).
    config, run : optional
        Config attached to the MCAP log; run metadata for the Parquet schema.

    Returns
    -------
    dict: ``features`` scenario_id -> peak-to-peak of each candidate's noise-free signal
    (n_candidates,), in candidate order; ``groups`` scenario_id -> list of SignalGroup;
    ``paths`` scenario_id -> written partitions and log.
    """

    sec = section or SensorsConfig()
    specs = sensor_specs(sec)
    out = {"groups": {}, "paths": {}, "features": {}}
    order = {s: i for i, s in enumerate(candidates["sensor_id"])}
    scenarios = list(scenarios)
    step = progress.task("scenarios", total=len(scenarios), unit="scenarios")
    for sc in scenarios:
        step.update(step.done, detail=sc.scenario_id)
        provider = provider_for(sc)
        t, meas = candidate_measurands(provider, candidates, gauge_factor=specs["strain_gauge"].gauge_factor or 2.0)
        groups = scenario_signals(t, meas, candidates, specs, seed, sc, sec.accelerometer_kind)
        wheels = wheels_for(sc) if wheels_for is not None else getattr(provider, "wheels", None)
        events = passage_events(wheels, x_ref_m, sc) if wheels is not None else []
        run_meta = dict(run or {}, seed=int(seed), record_start_utc=sec.record_start_utc)
        out["paths"][sc.scenario_id] = write_scenario(
            run_dir, sc, groups, candidates, dtype=sec.signal_dtype, run=run_meta, wheels=wheels, events=events,
            config=config, write_mcap=sec.write_mcap, block_s=sec.mcap_block_s, preview_rate_hz=sec.preview_rate_hz,
            mcap_encoding=sec.mcap_encoding, start_time_ns=sec.record_start_ns)
        out["groups"][sc.scenario_id] = groups
        feats = np.zeros(len(candidates))
        for g in groups:
            feats[[order[s] for s in g.sensor_ids]] = np.ptp(g.clean, axis=1)
        out["features"][sc.scenario_id] = feats
        step.advance()
    step.close()
    return out



def noise_std(candidates: pd.DataFrame, specs: dict, accelerometer_kind: str) -> np.ndarray:
    """White-noise standard deviation of each candidate at its sample rate, sqrt(S_w fs / 2)."""

    return np.array([np.sqrt(specs[spec_kind(k, accelerometer_kind)].noise_white_psd
                             * specs[spec_kind(k, accelerometer_kind)].sample_rate_hz / 2)
                     for k in candidates["kind"]])
