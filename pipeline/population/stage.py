"""The population stage: a healthy traffic population and a fault population on one FE model.

For the ``[population]`` section (pipeline.config.population_section) the stage draws the
passages (:func:`pipeline.population.design.draw_passages`, from the stage's seed), lists
the fault conditions (:func:`~pipeline.population.design.fault_conditions`: every place in
the region, every severity), assigns each condition to ``fault_passages`` fit passages and
to ``held_out_fault_passages`` held-out passages (round robin over the places, a place's
severities together: :func:`~pipeline.population.design.assign`), and runs each passage on Dask
(dask.distributed, one single-threaded worker process per core, as pipeline.sweep does):
the short MBS passage (:func:`pipeline.population.passage.population_mbs`) as one task and
the features of its healthy and faulted responses over the base scenario's FE model
(:func:`~pipeline.population.passage.passage_features`) as tasks of at most
``FAULTS_PER_TASK`` conditions on its result, the longest first. The FE model is the
``fe_model`` stage's, computed once: the population never changes the region (it is the
base scenario's, centred on its hotspot) and no passage reads a traffic key into it.

Outputs (each written atomically by the runner):

* ``population/passages.parquet``: one row per passage: its draw (vehicle, axle_load_N,
  speed_mps, friction, hollow_depth_m, irregularity_seed), ``held_out``, the peak load of
  each FE wheel, the simulated time and the timings;
* ``population/features.parquet``: one row per (passage, condition) simulated: passage,
  scenario_id ("healthy" or the fault condition), fault_kind, location_m, severity,
  severity_unit, held_out, then one column per candidate (peak-to-peak of its noise-free
  signal, the candidate's unit; of the MEMS bearer displacement, m, for a sleeper-top
  accelerometer; the crossing condition indicator, m/s^2, for one on a bearer of the
  crossing transition in a region at the crossing: pipeline.population.units; each
  column's field metadata ``feature`` names its feature);
* ``population/conditions.parquet``: the fault conditions' labels (as
  ``sensors/labels.parquet``: kind, place, severity and its unit, params).

The stage's value hands these to the placement stage, which takes its healthy statistics
and fault signatures from them (pipeline.population.statistics).
"""

from __future__ import annotations

import logging
import time
from operator import itemgetter

import numpy as np
import pandas as pd

from pipeline import progress
from pipeline.faults.scenario import labels_table
from pipeline.fe.passage_stage import fe_stage_result
from pipeline.fe.structure import rail_part
from pipeline.population.design import assign, draw_passages, fault_conditions, split_passages
from pipeline.population.passage import (crossing_indicator_candidates, feature_noise_std, passage_features,
                                         population_mbs)
from pipeline.population.units import feature_kinds, feature_units
from pipeline.runner.plausibility import declare_not_applicable
from pipeline.runner.stage import Stage, StageInputs, StageResult

__all__ = ["population_stage", "run_passage", "run_population", "longest_first", "passage_mbs", "passage_part",
           "passage_parts", "merge_parts", "FAULTS_PER_TASK", "POPULATION_STAGE", "crack_range"]

PASSAGES_PATH = "population/passages.parquet"
FEATURES_PATH = "population/features.parquet"
CONDITIONS_PATH = "population/conditions.parquet"
declare_not_applicable(FEATURES_PATH, {"location_m": "the healthy passage, or a fault without a place (wheel flat)"})
declare_not_applicable(CONDITIONS_PATH, {"location_m": "a fault without a place on the track (wheel flat)"})


def crack_range(model, centre_x_m: float, half_length_m: float) -> tuple[tuple[float, float], int]:
    """Range (m) of switch-rail crack positions within ``half_length_m`` of the centre and
    the FE rail they are on: the planed switch rail's running range where the model has
    one (its side's rail index, pipeline.faults.structural.crack_rail then puts the crack
    in the switch rail), else the hotspot rail over the whole half length."""
    lo, hi = centre_x_m - half_length_m, centre_x_m + half_length_m
    sw = getattr(model, "switch_rail", None)
    if sw is None:
        return (lo, hi), int(model.hotspot_rail)
    part = rail_part(model, "switch")
    return (max(lo, float(part.running_x_min_m) + 0.05), min(hi, float(part.station_x_m[-1]) - 0.05)), int(sw["rail"])


def nose_dip_place(model, layout) -> tuple[float, int] | None:
    """Where the population's nose dip goes in a region at the crossing (its switch-rail
    slot holds the nose, pipeline.fe.crossing_fe): the centre of the crossing transition
    (:attr:`pipeline.track.crossing.CrossingGeometry.transition_s_m` from the nose's x, m)
    and the nose's FE rail; None for any other region."""
    sw = getattr(model, "switch_rail", None) or {}
    crossing = getattr(layout, "crossing", None)
    if sw.get("kind") != "crossing" or crossing is None:
        return None
    s0, s1 = crossing.transition_s_m
    return float(layout.crossing_nose_x_m) + 0.5 * (s0 + s1), int(sw["rail"])


#: Fault conditions per cluster task at most. A held-out passage re-analyses every
#: condition (120 on the default run: about 6 min on one worker); in tasks of this many
#: (about a minute each) the cluster shares them out like the other passages' and the
#: progress line moves. Each extra task sets the FE provider up again (about 3 s).
FAULTS_PER_TASK = 16


def passage_mbs(config, layout, draw, fe_x_max_m: float):
    """The short MBS passage of one draw (a cluster task): (MBSResult, timings, s)."""
    t0 = time.perf_counter()
    mbs, mbs_t = population_mbs(config, layout, draw, config.population.irregularity, fe_x_max_m,
                                config.sensors.fe_wheelsets)
    return mbs, {**mbs_t, "passage_s": time.perf_counter() - t0}


def passage_part(config, fe, mbs, layout, candidates, scenarios, with_healthy: bool) -> dict:
    """Features of a part of one passage's work (a cluster task): its healthy features
    (``with_healthy``) and those of ``scenarios``
    (:func:`pipeline.population.passage.passage_features`)."""
    t0 = time.perf_counter()
    out = passage_features(config, fe, mbs, layout, candidates, scenarios, with_healthy=with_healthy)
    out["timings"]["passage_s"] = time.perf_counter() - t0
    return out


def passage_parts(scenarios, size: int | None = None) -> list[tuple[list, bool]]:
    """One passage's work as (scenarios, with_healthy) parts of at most ``size`` (default
    FAULTS_PER_TASK) conditions, in order; the first part also computes the healthy
    features (a passage without faults is that part alone)."""
    size = FAULTS_PER_TASK if size is None else int(size)
    if size < 1:
        raise ValueError(f"size must be >= 1, got {size}")
    sc = list(scenarios)
    chunks = [sc[i:i + size] for i in range(0, len(sc), size)] or [[]]
    return [(c, i == 0) for i, c in enumerate(chunks)]


def merge_parts(draw, mbs_timings: dict, parts: list[dict]) -> dict:
    """One passage's result from its MBS timings and its parts' results (in order): the
    healthy features and peak wheel loads of the first part, every part's faults in
    order, timings summed (passage_s: the MBS and every part's seconds)."""
    first = parts[0]
    faults = {}
    for p in parts:
        faults.update(p["faults"])
    timings = dict(mbs_timings)
    timings["fe_healthy_s"] = first["timings"]["fe_healthy_s"]
    timings["fe_faults_s"] = sum(p["timings"]["fe_faults_s"] for p in parts)
    timings["n_faults"] = len(faults)
    timings["passage_s"] = mbs_timings["passage_s"] + sum(p["timings"]["passage_s"] for p in parts)
    return {"healthy": first["healthy"], "faults": faults, "wheel_Q_max_N": first["wheel_Q_max_N"],
            "timings": timings, "draw": draw}


def run_passage(config, fe, layout, candidates, draw, scenarios, fe_x_max_m: float) -> dict:
    """One population passage in this process: MBS, then healthy and faulted features in
    one part (a cluster splits them: :func:`passage_parts`; the features are the same)."""
    mbs, mbs_t = passage_mbs(config, layout, draw, fe_x_max_m)
    return merge_parts(draw, mbs_t, [passage_part(config, fe, mbs, layout, candidates, scenarios, True)])


def longest_first(draws, work: dict) -> list:
    """The passages in the order a cluster should start them: most fault conditions to
    re-analyse first (the cost of a passage grows with them, about 3 s each on the default
    model against about 35 s for its MBS and healthy features), ties in draw order. Longest
    processing time first: with tasks of unequal length on a few workers this bounds the
    wall time by 4/3 of the optimum (Graham 1969)."""
    return sorted(draws, key=lambda d: (-len(work.get(d.index, [])), d.index))


def run_population(config, fe, layout, candidates, draws, work: dict, fe_x_max_m: float,
                   workers: int) -> list[dict]:
    """Run every passage: inline with one worker, else on a local Dask cluster of
    ``workers`` single-threaded processes (the FE model scattered to each once), each
    passage as its MBS task and its parts (:func:`passage_parts`, at most
    FAULTS_PER_TASK conditions each, on the MBS task's result). The progress counts
    analyses: a passage's healthy features and each of its fault conditions.
    Returns the passages' results in draw order."""
    n_units = sum(1 + len(work.get(d.index, [])) for d in draws)
    step = progress.task("analyses of healthy passages and fault conditions", total=n_units)
    if workers <= 1 or len(draws) <= 1:
        results = {}
        for d in draws:
            results[d.index] = run_passage(config, fe, layout, candidates, d, work.get(d.index, []), fe_x_max_m)
            step.advance(1 + len(work.get(d.index, [])))
        step.close()
        return [results[d.index] for d in draws]
    # dask.distributed is imported only when a cluster is started (about 1.2 s of imports)
    from distributed import Client, LocalCluster, as_completed

    order = longest_first(draws, work)
    split = {d.index: passage_parts(work.get(d.index, [])) for d in draws}
    cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    try:
        with Client(cluster) as client:
            fe_f, layout_f, cand_f, cfg_f = client.scatter([fe, layout, candidates, config], broadcast=True)
            # the MBS passages first, those with the most fault conditions first, each
            # followed by its healthy part (the progress moves from the first minute);
            # then the other parts, the largest first (their priority, the condition
            # count, is below every MBS one), so that no worker starts a long one last
            # while the other idles
            prio = {d.index: len(order) - k + n_units for k, d in enumerate(order)}
            mbs_f, mbs_t_f = {}, {}
            for d in order:
                pair = client.submit(passage_mbs, cfg_f, layout_f, d, fe_x_max_m, key=f"population-mbs-{d.index}",
                                     pure=False, priority=prio[d.index])
                # the MBS result stays on the cluster for the passage's parts; the client
                # takes only its timings
                mbs_f[d.index] = client.submit(itemgetter(0), pair, key=f"population-mbs-result-{d.index}",
                                               priority=prio[d.index])
                mbs_t_f[d.index] = client.submit(itemgetter(1), pair, key=f"population-mbs-timings-{d.index}",
                                                 priority=prio[d.index])
            where, pending = {}, []       # part key -> (draw, part number)
            for d in order:
                for j, (sc, first) in enumerate(split[d.index]):
                    fut = client.submit(passage_part, cfg_f, fe_f, mbs_f[d.index], layout_f, cand_f, sc, first,
                                        key=f"population-features-{d.index}-{j}", pure=False,
                                        priority=prio[d.index] - 0.5 if first else len(sc))
                    where[fut.key] = (d, j)
                    pending.append(fut)
            left = {i: len(p) for i, p in split.items()}
            parts = {}
            for fut in as_completed(pending):
                d, j = where[fut.key]
                r = fut.result()
                parts[(d.index, j)] = r
                step.advance(len(r["faults"]) + (r["healthy"] is not None))
                left[d.index] -= 1
                if not left[d.index]:
                    # the passage's last part is done: the cluster may drop its MBS result
                    # (the wheel-rail table with the contact details of every step)
                    mbs_f.pop(d.index).release()
            del pending
            mbs_t = {i: f.result() for i, f in mbs_t_f.items()}
    finally:
        cluster.close()
        step.close()
    return [merge_parts(d, mbs_t[d.index], [parts[(d.index, j)] for j in range(len(split[d.index]))])
            for d in draws]


def _tables(results, conditions, held: set, candidates, units: dict, features: dict):
    ids = candidates["sensor_id"].astype(str).tolist()
    by_id = {c.scenario_id: c for c in conditions}
    unit_of = dict(zip(labels_table(conditions)["scenario_id"], labels_table(conditions)["severity_unit"])) \
        if conditions else {}
    passages, rows, values = [], [], []
    for r in results:
        d = r["draw"]
        rec = d.to_dict()
        rec["held_out"] = d.index in held
        for i, q in enumerate(r["wheel_Q_max_N"]):
            rec[f"wheel{i}_Q_max_N"] = float(q)
        rec.update({k: float(v) for k, v in r["timings"].items()})
        passages.append(rec)
        for sid, f in [("healthy", r["healthy"])] + list(r["faults"].items()):
            c = by_id.get(sid)
            rows.append({"passage": d.index, "scenario_id": sid,
                         "fault_kind": "healthy" if c is None else c.fault_kind,
                         "location_m": np.nan if c is None else c.location_m,
                         "severity": 0.0 if c is None else c.severity,
                         "severity_unit": "1" if c is None else unit_of[sid],
                         "held_out": d.index in held})
            values.append(f)
    meta = pd.DataFrame(rows)
    feats = pd.concat([meta, pd.DataFrame(np.array(values).reshape(len(rows), len(ids)), columns=ids)], axis=1)
    feats.attrs["units"] = {**{c: u for c, u in units.items() if c in ids}, "location_m": "m", "held_out": "1"}
    feats.attrs["features"] = {c: f for c, f in features.items() if c in ids}
    table = pd.DataFrame(passages)
    table.attrs["units"] = {"axle_load_N": "N", "speed_mps": "m/s", "hollow_depth_m": "m", "held_out": "1",
                            **{c: ("N" if c.endswith("_N") else "s") for c in table.columns
                               if c.endswith("_N") or c.endswith("_s")}}
    return table, feats


def population_stage(inputs: StageInputs) -> StageResult:
    """Runner stage: the population's passages and features (module docstring).

    ``inputs.upstream``: "track" (layout), "fe_model" and "fe_passage" (the shared FE
    model), "sensors" (its candidates and noise). With ``population.n_passages = 0`` the
    stage returns an empty value and the placement uses the sensors stage's scenarios.
    """
    cfg = inputs.config
    sec = cfg.population
    if sec.n_passages == 0:
        return StageResult(value=None, metrics={"n_passages": 0})
    fem, fep, layout, sensors = (inputs.upstream.get(k) for k in ("fe_model", "fe_passage", "track", "sensors"))
    if fem is None or fep is None or layout is None or sensors is None:
        raise ValueError("population stage: needs the track, fe_model, fe_passage and sensors stages' results")
    fe = fe_stage_result(fem, fep)
    model = fe.model
    centre = float(getattr(fe, "centre_x_m", model.centre_x_m))
    candidates = sensors["candidates"]
    t0 = time.perf_counter()
    draws = draw_passages(sec, inputs.seed)
    fit, held = split_passages(len(draws), sec.held_out_share)
    (c_lo, c_hi), c_rail = crack_range(model, centre, sec.fault_half_length_m)
    n_wheels = 2 * int(cfg.sensors.fe_wheelsets)
    conditions = fault_conditions(sec, model.sleeper_x_m, centre, (c_lo, c_hi), c_rail, n_wheels,
                                  dip_place=nose_dip_place(model, layout))
    work = assign(conditions, fit, sec.fault_passages)
    for p, extra in assign(conditions, held, sec.held_out_fault_passages, offset=1).items():
        work.setdefault(p, []).extend(extra)
    fe_x_max = float(np.asarray(model.rail_station_x_m[0])[-1])
    results = run_population(cfg, fe, layout, candidates, draws, work, fe_x_max, sec.workers)
    indicator = crossing_indicator_candidates(sec, model, layout, candidates)
    units = feature_units(candidates, sec.bearer_highpass_hz, indicator)
    passages, feats = _tables(results, conditions, set(int(h) for h in held), candidates, units,
                              feature_kinds(candidates, sec.bearer_highpass_hz, indicator))
    labels = labels_table(conditions)
    wall = time.perf_counter() - t0
    metrics = {"n_passages": len(draws), "n_fit": int(len(fit)), "n_held_out": int(len(held)),
               "n_conditions": len(conditions), "n_fault_passages": int(len(feats) - len(draws)),
               "wall_s": wall, "workers": int(sec.workers),
               "mbs_s_total": float(passages["mbs_s"].sum()),
               "fe_healthy_s_total": float(passages["fe_healthy_s"].sum()),
               "fe_faults_s_total": float(passages["fe_faults_s"].sum()),
               "crossing_indicator_sensors": int(np.count_nonzero(indicator))}
    for kind, n in labels.groupby("fault_kind").size().items():
        metrics[f"conditions {kind}"] = int(n)
    value = {"passages": passages, "features": feats, "conditions": labels, "candidates": candidates,
             "noise_std": feature_noise_std(candidates, cfg.sensors, sec.bearer_highpass_hz, indicator, sec),
             "centre_x_m": centre}
    return StageResult(tables={PASSAGES_PATH: passages, FEATURES_PATH: feats, CONDITIONS_PATH: labels},
                       value=value, metrics=metrics)


#: The registered population stage.
POPULATION_STAGE = Stage(name="population", func=population_stage,
                         config_sections=("track", "turnout", "vehicle", "scenario", "mbs", "fe", "sensors",
                                          "population"),
                         upstream=("track", "fe_model", "fe_passage", "sensors"), uses_seed=True,
                         description="healthy traffic population and fault population over the shared FE model "
                                     "(short MBS passages and re-analysed faults on Dask)")
