"""The population's design, wheel states, short-passage timing and detection statistics.

References and tolerances are stated per test; none needs the FE model or exudyn (the
MBS window check against a full passage is the validation test at the end).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from pipeline.config import load_config
from pipeline.config.fields import ConfigError
from pipeline.config.loader import config_from_dict
from pipeline.contact.profiles import s1002
from pipeline.faults.kinds import fault_kind
from pipeline.population.design import assign, draw_passages, fault_conditions, site_of, split_passages
from pipeline.population.stage import longest_first, merge_parts, passage_parts
from pipeline.population.passage import (END_MARGIN_M, contact_tables_for, feature_noise_std,
                                         reaches_crossing, window_end_s)
from pipeline.population.units import feature_units
from pipeline.population.statistics import covariates, population_feature_set
from pipeline.population.wheels import HOLLOW_CENTRE_M, HOLLOW_HALF_WIDTH_M, hollow_worn
from pipeline.mbs.wheel_rail import ContactTables, KPTrack, build_kp_track
from pipeline.track.turnout import build_turnout
from pipeline.vehicle import manchester_passenger


def _section(**kw):
    return dataclasses.replace(load_config(None).population, **kw)


def test_draws_are_seeded_and_within_their_ranges():
    sec = _section(n_passages=200)
    a, b, c = draw_passages(sec, 1), draw_passages(sec, 1), draw_passages(sec, 2)
    assert a == b and a != c
    load = np.array([d.axle_load_N for d in a])
    speed = np.array([d.speed_mps for d in a])
    mu = np.array([d.friction for d in a])
    depth = np.array([d.hollow_depth_m for d in a])
    assert sec.axle_load_min_N <= load.min() and load.max() <= sec.axle_load_max_N
    assert sec.speed_min_mps <= speed.min() and speed.max() <= sec.speed_max_mps
    assert sec.friction_min <= mu.min() and mu.max() <= sec.friction_max
    worn = depth > 0
    # binomial(200, 0.5): the worn share within 4 sd (0.14) of 0.5
    assert abs(worn.mean() - sec.worn_share) < 0.14
    assert sec.hollow_depth_min_m <= depth[worn].min() and depth[worn].max() <= sec.hollow_depth_max_m
    # one irregularity realisation by default: every passage on the same track geometry
    assert len({d.irregularity_seed for d in a}) == 1


def test_fault_grid_covers_every_place_and_severity():
    sec = _section(fault_half_length_m=1.0, fault_rails=[0, 1], crack_spacing_m=0.5)
    sleepers = np.arange(0.925, 8.2, 0.6)
    centre = 4.824
    conds = fault_conditions(sec, sleepers, centre, (4.0, 5.6), 0, 4)
    bearers = sleepers[np.abs(sleepers - centre) <= 1.0]
    by = pd.Series([c.fault_kind for c in conds]).value_counts()
    assert by["pad_deterioration"] == len(bearers) * 2 * len(sec.pad_severities)
    assert by["loose_fastening"] == len(bearers) * 2 * len(sec.fastening_severities)
    assert by["voided_sleeper"] == len(bearers) * len(sec.void_severities)
    # 4.0 .. 5.6 at 0.5 m: 4 positions, centred in the range (4.05, 4.55, 5.05, 5.55)
    cracks = sorted({c.location_m for c in conds if c.fault_kind == "transverse_crack"})
    assert np.allclose(cracks, [4.05, 4.55, 5.05, 5.55])
    assert by["transverse_crack"] == 4 * len(sec.crack_depths_m)
    assert by["wheel_flat"] == 4 * len(sec.flat_severities_m)
    assert len({c.scenario_id for c in conds}) == len(conds)
    for c in conds:
        assert fault_kind(c.fault_kind).severity.admits(c.severity)
    assert "rail_dip" not in by                       # no crossing in the region
    at_nose = fault_conditions(sec, sleepers, centre, (4.0, 5.6), 0, 4, dip_place=(4.7, 1))
    dips = [c for c in at_nose if c.fault_kind == "rail_dip"]
    assert [c.severity for c in dips] == list(sec.nose_dip_depths_m)
    assert {(c.location_m, c.params.rail, c.params.size_m) for c in dips} == {(4.7, 1, sec.nose_dip_length_m)}
    assert all(c.params.depth_m == c.severity for c in dips) and len(at_nose) == len(conds) + len(dips)


def test_split_interleaves_and_assign_is_round_robin():
    fit, held = split_passages(12, 1 / 3)
    assert len(held) == 4 and len(fit) == 8 and set(fit) | set(held) == set(range(12))
    assert np.all(np.diff(held) == 3)
    work = assign(list(range(10)), fit, 2)
    counts = [len(v) for v in work.values()]
    assert sum(counts) == 20 and max(counts) - min(counts) <= 1
    # every condition on two different passages
    where = {j: [p for p, js in work.items() if j in js] for j in range(10)}
    assert all(len(set(v)) == 2 for v in where.values())
    # fault conditions: every severity of a place on the same passage, the places round robin
    sec = _section()
    conds = fault_conditions(sec, np.arange(0.925, 8.2, 0.6), 4.824, (4.0, 5.6), 0, 4)
    work = assign(conds, fit, 1)
    where = {c.scenario_id: p for p, cs in work.items() for c in cs}
    assert len(where) == len(conds)
    by_site = {}
    for c in conds:
        by_site.setdefault(site_of(c), set()).add(where[c.scenario_id])
    assert all(len(ps) == 1 for ps in by_site.values())
    assert len({next(iter(ps)) for ps in by_site.values()}) == len(fit)      # every fit passage used


def test_cluster_starts_the_passages_with_most_faults_first():
    """longest_first: most conditions first, ties (and passages without faults) in draw
    order; every passage once. Reference: the default fit/held-out assignment, whose
    held-out passages carry every condition (held_out_fault_passages = 3 of 3)."""
    draws = draw_passages(_section(), 7)
    fit, held = split_passages(len(draws), 0.25)
    conds = list(range(40))
    work = assign(conds, fit, 1)
    for p_, extra in assign(conds, held, len(held), offset=1).items():
        work.setdefault(p_, []).extend(extra)
    order = [d.index for d in longest_first(draws, work)]
    assert sorted(order) == [d.index for d in draws]
    n = [len(work.get(i, [])) for i in order]
    assert n == sorted(n, reverse=True) and n[0] == len(conds)
    assert order[:len(held)] == sorted(held)
    for a, b in zip(order, order[1:]):
        if len(work.get(a, [])) == len(work.get(b, [])):
            assert a < b


def test_a_passage_splits_into_parts_and_merges_back_in_order():
    """passage_parts: at most `size` conditions a part, in order, the healthy features
    with the first (a passage without faults: one healthy part); merge_parts: the first
    part's healthy features and loads, every part's faults in order, timings summed.
    Reference: the definitions (exact)."""
    assert passage_parts([], 4) == [([], True)]
    parts = passage_parts(list(range(10)), 4)
    assert parts == [([0, 1, 2, 3], True), ([4, 5, 6, 7], False), ([8, 9], False)]
    assert passage_parts(list(range(3)), 16) == [([0, 1, 2], True)]
    with pytest.raises(ValueError, match="size"):
        passage_parts([1], 0)

    def part(ids, healthy, s):
        return {"healthy": np.ones(2) if healthy else None, "faults": {i: np.full(2, float(ord(i))) for i in ids},
                "wheel_Q_max_N": np.array([1.0, 2.0]) if healthy else np.zeros(2),
                "timings": {"fe_healthy_s": 5.0 if healthy else 0.0, "fe_faults_s": s, "n_faults": len(ids),
                            "passage_s": s + (5.0 if healthy else 0.0)}}
    mbs_t = {"mbs_s": 20.0, "contact_tables_s": 1.0, "t_end_s": 0.5, "passage_s": 21.0}
    r = merge_parts("draw", mbs_t, [part(["a", "b"], True, 3.0), part(["c"], False, 2.0)])
    assert list(r["faults"]) == ["a", "b", "c"] and r["draw"] == "draw"
    assert np.array_equal(r["healthy"], np.ones(2)) and np.array_equal(r["wheel_Q_max_N"], [1.0, 2.0])
    t = r["timings"]
    assert (t["fe_healthy_s"], t["fe_faults_s"], t["n_faults"], t["passage_s"]) == (5.0, 5.0, 3, 31.0)
    assert (t["mbs_s"], t["contact_tables_s"], t["t_end_s"]) == (20.0, 1.0, 0.5)


@pytest.mark.validation
def test_cluster_parts_give_the_features_of_one_part(default_run, monkeypatch):
    """The population on a cluster of 2 workers with its fault conditions in parts of 2 (3
    parts for 5 conditions) against the same cluster with each passage in one part: the
    same healthy and faulted features to the bit, the same wheel loads (a condition's
    features do not depend on the others computed with it). Against the first passage
    computed in this process (run_passage; this process's BLAS may run two threads, the
    workers run one): within 1e-6 relative (measured 2.2e-7, round-off grown in the
    peak-to-peak of the smallest signals). Two short passages of the default traffic on the default run's
    FE model, one condition of each kind and two more."""
    import pipeline.population.stage as pst
    from pipeline.fe.passage_stage import fe_stage_result
    from pipeline.runner.execute import run_stage_values
    from tests.conftest import run_default_stage

    report = run_default_stage(default_run, "sensors")
    v = run_stage_values(report.run_dir, ("track", "fe_model", "fe_passage", "sensors"))
    cfg = load_config(None)
    fe = fe_stage_result(v["fe_model"], v["fe_passage"])
    model, layout, cands = fe.model, v["track"], v["sensors"]["candidates"]
    sec = dataclasses.replace(cfg.population, n_passages=2)
    draws = draw_passages(sec, 3)
    (lo, hi), rail = pst.crack_range(model, float(model.centre_x_m), sec.fault_half_length_m)
    conds = fault_conditions(sec, model.sleeper_x_m, float(model.centre_x_m), (lo, hi), rail,
                             2 * cfg.sensors.fe_wheelsets)
    kinds = {}
    for c in conds:
        kinds.setdefault(c.fault_kind, c)
    chosen = list(kinds.values()) + [c for c in conds if c not in kinds.values()][:2]
    work = {0: chosen[:5], 1: chosen[5:7]}
    fe_x_max = float(np.asarray(model.rail_station_x_m[0])[-1])
    runs = {}
    for size in (2, 16):
        monkeypatch.setattr(pst, "FAULTS_PER_TASK", size)
        assert len(pst.passage_parts(work[0])) == (3 if size == 2 else 1)
        runs[size] = pst.run_population(cfg, fe, layout, cands, draws, work, fe_x_max, 2)
    for d, a, b in zip(draws, runs[2], runs[16]):
        assert a["draw"] == b["draw"] == d
        assert list(a["faults"]) == list(b["faults"]) == [c.scenario_id for c in work[d.index]]
        assert np.array_equal(a["healthy"], b["healthy"]) and np.array_equal(a["wheel_Q_max_N"], b["wheel_Q_max_N"])
        for sid in a["faults"]:
            assert np.array_equal(a["faults"][sid], b["faults"][sid]), sid
        assert a["timings"]["n_faults"] == len(work[d.index])
    one = pst.run_passage(cfg, fe, layout, cands, draws[0], work[0], fe_x_max)
    got = np.array([runs[2][0]["healthy"]] + list(runs[2][0]["faults"].values()))
    ref = np.array([one["healthy"]] + list(one["faults"].values()))
    rel = np.max(np.abs(got - ref) / np.maximum(np.abs(ref), 1e-300))
    print(f"cluster against this process: max relative difference {rel:.3g}")
    assert rel <= 1e-6


def test_hollow_worn_profile_removes_the_stated_depth():
    new = s1002()
    worn = hollow_worn(0.002)
    dz = np.asarray(worn.z_m) - np.asarray(new.z_m)
    y = np.asarray(new.y_m)
    # the cos^2 window: the full depth at its centre (to the profile's point spacing), none
    # beyond the half width
    assert dz.max() == pytest.approx(0.002, rel=1e-3)
    assert abs(y[np.argmax(dz)] - HOLLOW_CENTRE_M) < 1e-3
    assert np.all(dz[np.abs(y - HOLLOW_CENTRE_M) >= HOLLOW_HALF_WIDTH_M] == 0.0)
    assert hollow_worn(0.0) is not None and np.array_equal(hollow_worn(0.0, new).z_m, new.z_m)
    with pytest.raises(ValueError, match="hollow depth"):
        hollow_worn(0.01)


def test_short_passage_stops_on_a_step_of_the_full_passage_past_the_region():
    cfg = load_config(None)
    layout = build_turnout(cfg)
    veh = manchester_passenger()
    t = window_end_s(cfg, layout, veh, 8.425, 2)
    from pipeline.mbs.passage import passage_extent, passage_segments, step_end_times_s

    g = veh.geometry
    half = g.bogie_semi_spacing_m + g.semi_wheelbase_m
    s0, s1, _ = passage_extent(layout, "diverging", "facing", half)
    t_full = (s1 - s0) / cfg.scenario.speed_mps
    # the full passage's steps (pipeline.mbs.passage.passage_segments): whole default steps
    # up to its first crossing zone, which starts on a multiple of the step; the window
    # ends there, before it, on one of them
    segments, intervals, t_end = passage_segments(cfg, layout, veh, cfg.mbs.time_step_s, cfg.mbs.crossing_step_s())
    h = cfg.mbs.time_step_s
    assert t_end == pytest.approx(t_full, rel=1e-12) and t < intervals[0][0]
    assert t / h == pytest.approx(round(t / h), abs=1e-9)
    assert np.min(np.abs(step_end_times_s(segments) - t)) < 1e-12
    # the second wheelset (2 a behind the first) is past the region's end by the margin,
    # to one step of travel
    x2 = s0 + half - 2 * g.semi_wheelbase_m + cfg.scenario.speed_mps * t
    assert 8.425 + END_MARGIN_M <= x2 < 8.425 + END_MARGIN_M + cfg.scenario.speed_mps * h + 1e-9
    assert t < 0.35 * t_full


def test_population_section_rejects_bad_ranges_in_one_line():
    with pytest.raises(ConfigError, match="population.speed_min_mps"):
        config_from_dict({"population": {"speed_min_mps": 14.0, "speed_max_mps": 10.0}}, "x.toml")
    with pytest.raises(ConfigError, match="population.vehicle_presets"):
        config_from_dict({"population": {"vehicle_presets": ["ice3"]}}, "x.toml")


def _synthetic_population(n=40, seed=0, noise=0.02, r=0.1):
    """Features linear in axle load and speed plus independent noise; one fault multiplying
    sensor 0's feature by 1 + r on each fit passage."""
    rng = np.random.default_rng(seed)
    load = rng.uniform(95e3, 125e3, n)
    speed = rng.uniform(8.3, 12.5, n)
    ids = ["s0", "s1", "s2"]
    base = np.column_stack([1e-4 * load / 1e5, 2e-4 * load / 1e5 + 1e-5 * speed, 5.0 + 0.5 * speed])
    H = base * (1 + noise * rng.standard_normal(base.shape))
    passages = pd.DataFrame({"index": np.arange(n), "axle_load_N": load, "speed_mps": speed,
                             "held_out": np.zeros(n, bool)})
    rows = []
    for p in range(n):
        rows.append({"passage": p, "scenario_id": "healthy", "fault_kind": "healthy", "location_m": np.nan,
                     "severity": 0.0, "severity_unit": "1", "held_out": False, **dict(zip(ids, H[p]))})
    for p in range(0, n, 4):
        f = H[p].copy()
        f[0] *= 1 + r
        rows.append({"passage": p, "scenario_id": "pad-x", "fault_kind": "pad_deterioration", "location_m": 4.5,
                     "severity": 0.5, "severity_unit": "1", "held_out": False, **dict(zip(ids, f))})
    cond = pd.DataFrame({"scenario_id": ["pad-x"], "fault_kind": ["pad_deterioration"], "location_m": [4.5],
                         "severity": [0.5], "severity_unit": ["1"]})
    cand = pd.DataFrame({"sensor_id": ids, "kind": ["strain_gauge", "strain_gauge", "accelerometer"]})
    return {"features": pd.DataFrame(rows), "passages": passages, "conditions": cond, "candidates": cand,
            "noise_std": np.zeros(3)}, H


def test_normalisation_removes_load_and_speed_and_keeps_the_signature():
    value, H = _synthetic_population()
    fs, info = population_feature_set(value)
    # reference: the features are exactly linear in (1, load, speed) times (1 + 2 % noise),
    # so the residual CV is the noise's 2 % (sampling tolerance for 40 passages: +-30 %)
    # while the raw CV holds the load and speed spread (>= 5 % for sensors 0 and 1)
    assert np.all(info["cv_raw"][:2] > 0.05)
    assert np.allclose(info["cv_residual"], 0.02, rtol=0.3)
    # the signature: r x mean healthy feature on sensor 0, nothing elsewhere (exact)
    sig = fs.values[fs.labels == "pad-x"][0, :, 0]
    assert sig[0] == pytest.approx(0.1 * H[:, 0].mean(), rel=1e-12)
    assert np.all(sig[1:] == 0.0)
    # healthy residuals have zero mean (OLS with an intercept), to rounding
    res = fs.values[fs.labels == "healthy"][:, :, 0]
    assert np.allclose(res.mean(axis=0), 0.0, atol=1e-12 * np.abs(H).max())
    assert covariates(value["passages"]).shape == (40, 3)


@pytest.mark.validation
def test_short_passage_wheel_loads_equal_the_full_passage(default_run):
    """Reference: the mbs stage's own whole passage of the default config (the session's
    default run, mbs.contact_law = kik_piotrowski). The short passage's rows and wheel
    loads over its window equal it: the same start, fixed step and contact tables, stopped
    on a step of the full passage (measured: 13753 rows each, max |dQ| = 0 N; with the
    KP track built without the crossing, whose wheel lacks the inner face, 12.6 N).
    Tolerance 1 N (1e-5 of a wheel load)."""
    from pipeline.fe.passage_stage import fe_stage_result  # noqa: F401  (heavy: validation tier)
    from pipeline.mbs.stage import vehicle_data
    from pipeline.population.passage import PassageDraw, population_mbs

    run_dir, _ = default_run
    cfg = load_config(None)
    assert cfg.mbs.contact_law == "kik_piotrowski"
    layout = build_turnout(cfg)
    veh = vehicle_data(cfg)
    d = PassageDraw(0, cfg.vehicle.preset, veh.total_mass_kg * 9.81 / 4, cfg.scenario.speed_mps,
                    cfg.scenario.friction, 0.0, 1)
    short, tim = population_mbs(cfg, layout, d, "none", 8.425, 2)
    a = pd.read_parquet(run_dir / "mbs" / "wheel_rail.parquet")
    b = short.wheel_rail
    b = b[b.time_s <= tim["t_end_s"] + 1e-9]
    a = a[a.time_s <= b.time_s.max() + 1e-9]
    # the short passage stops at its window's end on the fixed 1 ms grid; where the full
    # passage retried a step just before it, its next instant lies past that end: compare
    # up to the last instant both hold
    b = b[b.time_s <= a.time_s.max() + 1e-9]
    assert b.time_s.max() > 1.0          # the window: 1.17 s of the 4.06 s passage
    assert len(a) == len(b)
    # the same instants (exudyn's clock sums the steps: rounding differs by ~1e-14 s)
    assert np.abs(a["time_s"].to_numpy() - b["time_s"].to_numpy()).max() < 1e-9
    dq = np.abs(a["Q_N"].to_numpy() - b["Q_N"].to_numpy()).max()
    print(f"short passage: {len(b)} rows over {b.time_s.max():.4f} s, max |dQ| = {dq:.3g} N")
    assert dq < 1.0


@pytest.mark.validation   # long: the validation tier keeps the default run within its 10 minutes
def test_short_passage_tables_follow_the_law_and_leave_out_an_unreached_crossing():
    """Reference: the layout's own geometry and the mbs stage's tables. A facing passage
    cut after the default region (8.4 m past the toe) ends with the leading axle well
    before the crossing panel (nose at the layout's crossing_nose_x_m), so its multi-Hertz
    tables leave the crossing out (no crossing stations: crossing_s_range_m empty); the
    whole passage reaches it; a trailing move always does. The tables are the law of
    mbs.contact_law; the Kik-Piotrowski track keeps the crossing either way and is the one
    the mbs stage builds (build_kp_track on the whole layout: the same wheel samples, the
    wheel continued up its inner face, so the same forces from the first step)."""
    cfg = load_config(None)
    layout = build_turnout(cfg)
    veh = manchester_passenger()
    t_short = window_end_s(cfg, layout, veh, 8.425, 2)
    assert not reaches_crossing(cfg, layout, veh, t_short)
    assert reaches_crossing(cfg, layout, veh, 10 * t_short)
    trailing = dataclasses.replace(cfg, scenario=dataclasses.replace(cfg.scenario, move="trailing"))
    assert reaches_crossing(trailing, layout, veh, t_short)
    mh = dataclasses.replace(cfg, mbs=dataclasses.replace(cfg.mbs, contact_law="multi_hertz"))
    tables = contact_tables_for(mh, layout, 0.0, with_crossing=False)
    assert isinstance(tables, ContactTables)
    assert not np.isfinite(tables.crossing_s_range_m[0])
    kp = dataclasses.replace(cfg, mbs=dataclasses.replace(cfg.mbs, contact_law="kik_piotrowski"))
    track = contact_tables_for(kp, layout, 0.0, with_crossing=False)
    assert isinstance(track, KPTrack)
    assert contact_tables_for(kp, layout, 0.0) is track
    stage = build_kp_track(s1002(), layout, cfg.scenario.route)
    assert track.rail.cross_s.size > 0 and np.isfinite(track.crossing_s_range_m[0])
    assert np.array_equal(track.rail.wheel_z, stage.rail.wheel_z)
    assert np.array_equal(track.rail.reals, stage.rail.reals)
    # without the crossing the wheel has no inner face: its samples start elsewhere
    bare = build_kp_track(s1002(), dataclasses.replace(layout, crossing=None), cfg.scenario.route)
    assert bare.rail.wheel_z.size < track.rail.wheel_z.size


def test_bearer_feature_units_and_noise():
    """Sleeper-top accelerometers carry the bearer displacement (unit m) when
    population.bearer_highpass_hz > 0, and its noise is the integration chain's
    (pipeline.sensors.bearer.bearer_displacement_noise_std over a 1 s record: 4.2e-6 m
    for the default IEPE accelerometer, against its 6.9e-3 m/s^2 acceleration noise);
    0 keeps the acceleration's peak-to-peak."""
    cfg = load_config(None)
    cands = pd.DataFrame({"sensor_id": ["SG0_foot_bottom_x_p00000", "AC0_foot_top_field_z_p00000",
                                        "AC0_sleeper_top_z_p00000"],
                          "kind": ["strain_gauge", "accelerometer", "accelerometer"],
                          "face": ["foot_bottom", "foot_top_field", "sleeper_top"]})
    units = feature_units(cands, 0.25)
    assert list(units.values()) == ["1", "m/s^2", "m"]
    assert list(feature_units(cands, 0.0).values()) == ["1", "m/s^2", "m/s^2"]
    noise = feature_noise_std(cands, cfg.sensors, 0.25)
    plain = feature_noise_std(cands, cfg.sensors, 0.0)
    assert noise[:2] == pytest.approx(plain[:2], rel=0)
    assert noise[2] == pytest.approx(4.16e-6, rel=0.02)


def test_crossing_indicator_feature_units_noise_and_metadata_round_trip():
    """A sleeper-top accelerometer marked for the crossing indicator keeps the acceleration
    unit (m/s^2, not the bearer displacement's m) and the noise of the indicator of the
    noise alone at population.speed_max_mps (crossing_indicator_noise_std, exactly); the
    features table's field metadata `feature` carries the mark (table_to_arrow) and
    indicator_from_schema / run_feature_units read it back."""
    from pipeline.population.units import (BEARER_DISPLACEMENT, CROSSING_INDICATOR, PEAK_TO_PEAK, feature_kinds,
                                           indicator_from_schema, run_feature_units)
    from pipeline.runner.outputs import table_to_arrow
    from pipeline.sensors.crossing_indicator import crossing_indicator_noise_std
    from pipeline.sensors.dataset import sensor_specs

    cfg = load_config(None)
    cands = pd.DataFrame({"sensor_id": ["SG0_foot_bottom_x_p00000", "AC0_sleeper_top_z_p00000",
                                        "AC0_sleeper_top_z_p00600"],
                          "kind": ["strain_gauge", "accelerometer", "accelerometer"],
                          "face": ["foot_bottom", "sleeper_top", "sleeper_top"]})
    ind = np.array([False, False, True])
    assert list(feature_units(cands, 0.25, ind).values()) == ["1", "m", "m/s^2"]
    assert list(feature_kinds(cands, 0.25, ind).values()) == [PEAK_TO_PEAK, BEARER_DISPLACEMENT, CROSSING_INDICATOR]
    noise = feature_noise_std(cands, cfg.sensors, 0.25, ind, cfg.population)
    acc = sensor_specs(cfg.sensors)["accelerometer_iepe"]
    want = crossing_indicator_noise_std(acc.noise_white_psd, acc.noise_corner_hz, acc.sample_rate_hz,
                                        cfg.population.speed_max_mps, cfg.population.crossing_indicator_wavelengths_m)
    assert noise[2] == want and noise[1] == feature_noise_std(cands, cfg.sensors, 0.25)[1]
    with pytest.raises(ValueError, match="population section"):
        feature_noise_std(cands, cfg.sensors, 0.25, ind)
    frame = pd.DataFrame(np.ones((2, 3)), columns=cands.sensor_id)
    frame.attrs["units"] = feature_units(cands, 0.25, ind)
    frame.attrs["features"] = feature_kinds(cands, 0.25, ind)
    schema = table_to_arrow(frame).schema
    assert indicator_from_schema(cands, schema).tolist() == ind.tolist()
    feats = {f.name: (f.metadata or {}).get(b"feature", b"").decode() for f in schema}
    assert list(run_feature_units(cands, {"population": {"bearer_highpass_hz": 0.25}}, feats).values()) == \
        ["1", "m", "m/s^2"]


def test_crossing_indicator_wavelengths_are_checked_in_one_line():
    """population.crossing_indicator_wavelengths_m: [] or two increasing positive values."""
    for bad in ([1.0, 0.1], [0.5]):
        with pytest.raises(ConfigError) as err:
            load_config(overrides={"population.crossing_indicator_wavelengths_m": bad})
        assert err.value.key_path == "population.crossing_indicator_wavelengths_m"
    assert list(load_config(overrides={"population.crossing_indicator_wavelengths_m": []})
                .population.crossing_indicator_wavelengths_m) == []
