"""Stages keyed on upstream values (Stage.key_inputs): the FE model is not recomputed when
only the traffic changes.

Reference: the runner contract of issue 23 point 1 - a stage's cache hash holds the values
its ``key_inputs`` derives from its ``keyed_upstream`` stages instead of their hashes, the
stage receives only those values, so an upstream change that leaves them alone is a cache
hit; any change of them, or of the stage's own config sections, is a recompute.

The first tests use small synthetic stages (milliseconds); the last runs the real
``fe_model`` and ``fe_passage`` stages on a coarse 4-bay region behind a stand-in MBS stage
(the synthetic MBS passage of tests/fe/test_stage.py, whose tables follow the speed and
vehicle of the config and whose hotspot does not): one FE model, two passages, about 40 s.
"""

from __future__ import annotations

import dataclasses
import json

import pytest

from pipeline.config import load_config
from pipeline.fe.model_stage import FE_MODEL_STAGE, fe_model_key
from pipeline.fe.passage_stage import FE_PASSAGE_STAGE
from pipeline.runner import (Stage, StageError, StageResult, UpstreamPending, UpstreamValues,
                             cached_values, plan_hashes, run_stages)
from pipeline.runner.registry import pipeline_stages
from pipeline.sweep import run_sweep, sweep_from_dict
from pipeline.track.stage import TRACK_STAGE
from tests.fe.test_stage import COARSE, synthetic_mbs_result
from tests.runner.synthetic import CALLS, model_stage, peak_key, synthetic_stages

def statuses(report) -> dict[str, str]:
    return {s.name: s.status for s in report.stages}


def test_keyed_stage_is_a_cache_hit_when_only_the_upstream_value_it_ignores_changes(tmp_path):
    """Speed 10 -> 12 m/s: source and use recompute, model is a cache hit (same peak);
    route changed (peak moves) or the model's own key fe.n_bays changed: model recomputes.
    The model function gets the derived values, never the source's value."""
    CALLS.clear()
    stages, cache = synthetic_stages(), tmp_path / "cache"
    runs = {}
    for label, over in (("v10", {"scenario.speed_mps": 10.0}), ("v12", {"scenario.speed_mps": 12.0}),
                        ("route", {"scenario.speed_mps": 12.0, "scenario.route": "through"}),
                        ("bays", {"scenario.speed_mps": 12.0, "fe.n_bays": 14})):
        runs[label] = run_stages(load_config(overrides=over), stages, tmp_path / label, ["use"],
                                 cache_dir=cache)
    assert statuses(runs["v10"]) == {"source": "computed", "model": "computed", "use": "computed"}
    assert statuses(runs["v12"]) == {"source": "computed", "model": "cached", "use": "computed"}
    assert statuses(runs["route"])["model"] == "computed"
    assert statuses(runs["bays"])["model"] == "computed"
    h = {k: {s.name: s.hash for s in r.stages} for k, r in runs.items()}
    assert h["v10"]["model"] == h["v12"]["model"] != h["route"]["model"]
    assert h["v10"]["use"] != h["v12"]["use"]          # downstream still chains the source's hash
    assert runs["v12"].values["use"] == (4.0, 12.0)
    model_calls = [c for c in CALLS if c[0] == "model"]
    assert model_calls[0] == ("model", {"x_m": 4.0}, [])  # no upstream value handed on
    assert len(model_calls) == 3


def test_plan_hashes_before_and_after_the_upstream_ran(tmp_path):
    """Before the source has a cache entry the keyed model's hash (and its downstream's)
    is unknown (None) unless the key reads no upstream value (fe.centre pinned); with
    the cached source value it is the hash the run then uses."""
    stages, cache = synthetic_stages(), tmp_path / "cache"
    cfg = load_config(overrides={"scenario.speed_mps": 10.0})
    plan = plan_hashes(cfg, stages, ["use"], value_of=cached_values(cache))
    assert plan["source"] is not None and plan["model"] is None and plan["use"] is None
    pinned = load_config(overrides={"scenario.speed_mps": 10.0, "fe.centre": 1.5})
    assert plan_hashes(pinned, stages, ["use"])["model"] is not None
    report = run_stages(cfg, stages, tmp_path / "run", ["use"], cache_dir=cache)
    after = plan_hashes(cfg, stages, ["use"], value_of=cached_values(cache))
    assert after == {s.name: s.hash for s in report.stages}
    # a rerun resolves every hash before it starts: nothing is recomputed or removed
    again = run_stages(cfg, stages, tmp_path / "run", ["use"], cache_dir=cache)
    assert set(statuses(again).values()) == {"cached"}


def test_upstream_values_refuse_pending_and_unknown_names():
    """UpstreamValues is not a Mapping: a pending value raises UpstreamPending (no silent
    .get default), a name that is not upstream raises KeyError."""
    def pending(name):
        raise UpstreamPending(name)
    values = UpstreamValues(("source",), pending)
    assert "source" in values and "other" not in values
    with pytest.raises(UpstreamPending):
        values["source"]
    with pytest.raises(KeyError):
        values["other"]
    assert not hasattr(values, "get")


def test_key_inputs_failure_is_the_stage_failure(tmp_path):
    """A key_inputs that raises fails its stage by name (StageError), after the upstream ran."""
    def bad_key(config, upstream):
        raise ValueError("no hotspot")
    stages = synthetic_stages()
    stages["model"] = dataclasses.replace(stages["model"], key_inputs=bad_key)
    with pytest.raises(StageError, match="stage 'model' failed: ValueError: no hotspot"):
        run_stages(load_config(), stages, tmp_path / "run", ["use"])


def test_stage_declaration_is_checked():
    """keyed_upstream must be upstream, and goes with key_inputs."""
    with pytest.raises(ValueError, match="not in upstream"):
        Stage("m", model_stage, (), upstream=("a",), key_inputs=peak_key, keyed_upstream=("b",))
    with pytest.raises(ValueError, match="go together"):
        Stage("m", model_stage, (), upstream=("a",), keyed_upstream=("a",))


def _speed_sweep(centre) -> object:
    table = {"sweep": {"name": "keyed", "design": "grid"},
             "fixed": {"fe.centre": centre},
             "factors": {"speed": {"key": "scenario.speed_mps", "values": [8.0, 10.0, 12.0]}}}
    return sweep_from_dict(table, "keyed.toml")


@pytest.mark.parametrize("centre", [1.5, "hotspot"])
def test_sweep_over_speed_shares_the_keyed_model_when_its_key_is_known_up_front(tmp_path, centre):
    """A sweep over the speed with the model's key known from the config (fe.centre
    pinned): the model is one shared entry, computed once by a warm task, a cache hit in
    every scenario. With "hotspot" the key needs each scenario's source value: the sweep
    manifest holds null for it, and each scenario hashes it after its source ran - the
    same hash in all three (the peak does not move with the speed)."""
    stages = synthetic_stages()
    report = run_sweep(_speed_sweep(centre), tmp_path / "sweep", workers=1, stages=stages,
                       progress=False)
    assert report.done == 3 and not report.failed
    manifest = json.loads((tmp_path / "sweep" / "sweep_manifest.json").read_text())
    planned = [sc["stage_hashes"]["model"] for sc in manifest["scenarios"]]
    records = [json.loads((tmp_path / "sweep" / "scenarios" / sc["scenario_id"] / "scenario.json").read_text())
               for sc in manifest["scenarios"]]
    got = [r["stages"]["model"] for r in records]
    assert len({g["hash"] for g in got}) == 1
    if centre == "hotspot":
        assert planned == [None] * 3
        assert [g["status"] for g in got] == ["computed"] * 3
    else:
        assert len(set(planned)) == 1 and planned[0] == got[0]["hash"]
        assert f"model/{planned[0]}" in manifest["shared_entries"]
        assert [g["status"] for g in got] == ["cached"] * 3
    assert len({r["stages"]["source"]["hash"] for r in records}) == 3


# -- the real FE stages ---------------------------------------------------------------
def test_fe_model_reads_no_traffic_key():
    """The registered fe_model stage: its config sections hold no traffic key (vehicle,
    speed, friction, irregularity, wheel profile), only the route of the scenario, and
    it is keyed on the MBS value only through the region (fe_model_key); the pinned
    fe.centre reads no upstream value at all."""
    stage = pipeline_stages()["fe_model"]
    assert stage.keyed_upstream == ("mbs",) and stage.key_inputs is fe_model_key
    sections = set(stage.config_sections)
    assert not any(s == "vehicle" or s.startswith("vehicle.") for s in sections)
    assert {s for s in sections if s.startswith("scenario")} == {"scenario.route"}
    assert "fe.passage_time_step_s" not in sections and "fe.n_bays" in sections
    assert stage.hashed_upstream == ("track",)

    def nothing(name):
        raise AssertionError(f"read {name}")
    assert fe_model_key(load_config(overrides={"fe.centre": -15.0}),
                        UpstreamValues(("track", "mbs"), nothing)) == {"centre_x_m": -15.0, "fe_rail": 0}


def _stand_in_mbs(inputs):
    """The MBS stage's stand-in: the synthetic passage at the config's speed and vehicle."""
    return StageResult(value=synthetic_mbs_result(inputs.config, inputs.upstream["track"]))


# one eta (no sensitivity study), and the MBS patch's stress from the half-space alone (the
# FE submodel, ~10 s a passage, is run and checked by tests/fe/test_stage.py)
FAST = {**COARSE, "fe.eta": 0.5, "fe.subsurface_submodel": False}


@pytest.fixture(scope="module")
def fe_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("fe_split")
    stages = {"track": TRACK_STAGE,
              "mbs": Stage("mbs", _stand_in_mbs, ("track", "turnout", "vehicle", "scenario", "mbs"),
                           upstream=("track",)),
              "fe_model": FE_MODEL_STAGE, "fe_passage": FE_PASSAGE_STAGE}
    # the speed-only run stops at fe_model (its fe_passage would be a third ~15 s passage):
    # that a changed mbs hash recomputes the downstream stage is the runner's chaining,
    # checked on the synthetic stages above ("use") and here by the vehicle run
    runs = {}
    for label, over, target in (
            ("base", {}, "fe_passage"), ("speed", {"scenario.speed_mps": 12.0}, "fe_model"),
            ("vehicle", {"scenario.speed_mps": 12.0, "vehicle.axle_load_N": 120e3}, "fe_passage")):
        runs[label] = run_stages(load_config(overrides={**FAST, **over}), stages, root / label,
                                 [target], cache_dir=root / "cache")
    return runs


def test_speed_or_vehicle_change_recomputes_mbs_and_passage_not_the_fe_model(fe_runs):
    """Changing only the speed (run up to fe_model), then only the vehicle (axle load, run
    up to fe_passage): mbs is recomputed, fe_model is a cache hit with the same hash, and
    fe_passage is recomputed; the passage really ran on the new traffic (its speed follows
    the MBS value, its FE wheel is the preset's)."""
    base, speed, vehicle = fe_runs["base"], fe_runs["speed"], fe_runs["vehicle"]
    assert statuses(base) == dict.fromkeys(("track", "mbs", "fe_model", "fe_passage"), "computed")
    assert statuses(speed) == {"track": "cached", "mbs": "computed", "fe_model": "cached"}
    assert statuses(vehicle) == {"track": "cached", "mbs": "computed", "fe_model": "cached",
                                 "fe_passage": "computed"}
    h = {k: {s.name: s.hash for s in r.stages} for k, r in fe_runs.items()}
    assert h["base"]["fe_model"] == h["speed"]["fe_model"] == h["vehicle"]["fe_model"]
    assert h["base"]["fe_passage"] != h["vehicle"]["fe_passage"] and len({h[k]["mbs"] for k in h}) == 3
    speeds = {k: fe_runs[k].values["fe_passage"].calibration["fe_region"]["speed_mps"]
              for k in ("base", "vehicle")}
    assert speeds == {"base": load_config().scenario.speed_mps, "vehicle": 12.0}
    wheel = {k: fe_runs[k].values["fe_passage"].calibration["wheel"]["mass_kg"] for k in ("base", "vehicle")}
    assert wheel["base"] == wheel["vehicle"]  # the wheelset is the preset's in both
    assert vehicle.values["mbs"].vehicle.total_mass_kg != speed.values["mbs"].vehicle.total_mass_kg
    # fe.subsurface_submodel false: the patch's half-space columns without the submodel's
    patch = base.values["fe_passage"].calibration["subsurface"]["mbs_patch"]
    assert "tau_max_halfspace_Pa" in patch and "tau_max_submodel_Pa" not in patch


def test_a_keyed_upstream_the_key_does_not_read_is_not_run(tmp_path):
    """--only model with the key pinned (fe.centre an x): the source stage is not run at
    all (its value is not needed); with "hotspot" it is. Downstream of both (use), the
    source runs as before."""
    CALLS.clear()
    stages = synthetic_stages()
    pinned = load_config(overrides={"fe.centre": 2.5})
    report = run_stages(pinned, stages, tmp_path / "pinned", ["model"])
    assert statuses(report) == {"model": "computed"} and report.values["model"]["x_m"] == 2.5
    assert [c[0] for c in CALLS] == ["model"]
    hotspot = run_stages(load_config(), stages, tmp_path / "hotspot", ["model"])
    assert statuses(hotspot) == {"source": "computed", "model": "computed"}
    both = run_stages(pinned, stages, tmp_path / "pinned", ["use"])
    assert statuses(both) == {"source": "computed", "model": "cached", "use": "computed"}
