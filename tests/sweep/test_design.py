"""SWEEP.toml schema and expansion: validation messages, grid and Latin hypercube designs,
content-derived scenario ids."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from pipeline.config import ConfigError
from pipeline.sweep import DEFAULT_KEYS, expand, load_sweep, scenario_id, sweep_from_dict
from tests.sweep import SynthConfig, sweep_table


def _design(table):
    return sweep_from_dict(table, "t.toml", config_class=SynthConfig)


def test_grid_is_the_cartesian_product():
    """Grid: 5 kinds x 3 speeds (linspace 10..20) x 2 seeds = 30 scenarios, each once.

    Reference: itertools.product of the level lists (hand-written levels 10, 15, 20).
    """
    table = {"sweep": {"design": "grid"}, "fixed": {"scenario.route": "through"},
             "factors": {"fault_kind": {"key": "synth.fault_kind",
                                        "values": ["healthy", "pad", "void", "crack", "wheel_flat"]},
                         "speed": {"min": 10.0, "max": 20.0, "levels": 3},
                         "noise_seed": {"key": "synth.noise_seed", "values": [1, 2]}}}
    scenarios = expand(_design(table))
    got = {(s.factors["fault_kind"], s.factors["speed"], s.factors["noise_seed"]) for s in scenarios}
    want = set(itertools.product(["healthy", "pad", "void", "crack", "wheel_flat"],
                                 [10.0, 15.0, 20.0], [1, 2]))
    assert got == want and len(scenarios) == 30
    assert all(s.overrides["scenario.speed_mps"] == s.factors["speed"] for s in scenarios)


def test_log_levels_and_integer_ranges():
    """Log levels: geomspace(1e2, 1e4, 3) = 100, 1000, 10000; integer 3..6 -> 3, 4, 5, 6."""
    table = {"sweep": {"design": "grid"},
             "factors": {"axle_load": {"key": "synth.axle_load_N", "min": 100.0, "max": 1e4,
                                       "levels": 3, "scale": "log"},
                         "noise_seed": {"key": "synth.noise_seed", "min": 3, "max": 6,
                                        "integer": True}}}
    scenarios = expand(_design(table))
    assert sorted({s.factors["axle_load"] for s in scenarios}) == [100.0, 1000.0, 10000.0]
    assert sorted({s.factors["noise_seed"] for s in scenarios}) == [3, 4, 5, 6]


def test_latin_hypercube_one_sample_per_stratum():
    """LHS property (McKay et al. 1979): with n samples, each of a continuous factor's n
    equal strata holds exactly one sample; integer and listed factors are balanced
    (counts differ by at most one). Tolerance: exact."""
    n = 60
    table = sweep_table(n, seed=3)
    scenarios = expand(_design(table))
    assert len(scenarios) == n
    speed = np.array([s.factors["speed"] for s in scenarios])
    strata = np.floor((speed - 8.0) / (20.0 - 8.0) * n).astype(int)
    assert sorted(strata) == list(range(n))
    counts = np.unique([s.factors["fault_kind"] for s in scenarios], return_counts=True)[1]
    assert counts.max() - counts.min() <= 1


def test_ids_depend_on_content_only():
    """Reordering the factors gives the same ids; another design seed gives others; the
    id is the hash of the overrides (recomputed independently)."""
    table = sweep_table(40, seed=11)
    ids = [s.scenario_id for s in expand(_design(table))]
    reordered = dict(table, factors=dict(reversed(list(table["factors"].items()))))
    assert [s.scenario_id for s in expand(_design(reordered))] == ids
    assert len(set(ids)) == 40
    other = {s.scenario_id for s in expand(_design(sweep_table(40, seed=12)))}
    assert not other & set(ids)
    s = expand(_design(table))[0]
    assert s.scenario_id == scenario_id(dict(reversed(list(s.overrides.items()))))


def test_fixed_overrides_apply_to_every_scenario():
    """[fixed] keys (nested or dotted) reach every scenario's config."""
    table = sweep_table(5)
    table["fixed"] = {"scenario": {"route": "through"}, "synth.noise_rms": 0.1}
    design = _design(table)
    for s in expand(design):
        config = design.config_for(s)
        assert config.scenario.route == "through" and config.synth.noise_rms == 0.1


def test_factor_into_a_fixed_list_of_tables_leaves_the_fixed_value_alone():
    """A [fixed] list of tables (one ``sensors.faults`` entry) with factors indexing into
    it: every scenario's config gets its own values, and neither the design's fixed
    value nor any scenario's recorded overrides are mutated by expanding or building.

    Reference: the fixed entry as written in the file; a shared (not copied) list would
    carry the last-built scenario's values into every record (the defect this guards).
    """
    from pipeline.sweep import load_sweep

    design = load_sweep(Path(__file__).resolve().parents[2] / "configs" / "sweep_faults.toml")
    fixed = [{"kind": "pad_deterioration", "location_m": 0.0, "severities": [0.5]}]
    assert design.fixed["sensors.faults"] == fixed
    scenarios = expand(design)
    seen = {s.factors["fault_kind"] for s in scenarios}  # the first 20 need not draw all 4
    for s in scenarios[:20]:
        config = design.config_for(s)
        fault = config.sensors.faults[0]
        assert len(config.sensors.faults) == 1 and config.sensors.include_healthy
        assert (fault.kind, fault.location_m, fault.severities[0], fault.rail) == (
            s.factors["fault_kind"], s.factors["fault_location"], s.factors["fault_severity"],
            s.factors["fault_rail"])
        assert config.sensors.noise_seed == s.factors["noise_seed"]
        assert s.overrides["sensors.faults"] == fixed
    assert design.fixed["sensors.faults"] == fixed and len(seen) == 4
    assert [s.scenario_id for s in expand(design)] == [s.scenario_id for s in scenarios]


@pytest.mark.parametrize("mutate, key_path, text", [
    (lambda t: t["sweep"].update(design="lhc"), "sweep.design", "did you mean 'lhs'"),
    (lambda t: t["sweep"].pop("samples"), "sweep.samples", "missing required key"),
    (lambda t: t["sweep"].update(samples=0), "sweep.samples", "must be >= 1"),
    (lambda t: t["sweep"].update(seeds=1), "sweep.seeds", "did you mean 'seed'"),
    (lambda t: t.update(factor={}), "factor", "did you mean 'factors'"),
    (lambda t: t["factors"]["speed"].update(min=30.0), "factors.speed.max", "must be > min"),
    (lambda t: t["factors"]["speed"].update(max=-1.0, min=-5.0), "factors.speed.min",
     "scenario.speed_mps: must be > 0, got -5"),
    (lambda t: t["factors"].update(wind={"values": [1]}), "factors.wind.key",
     "missing required key"),
    (lambda t: t["factors"].update(wind={"key": "scenario..x", "values": [1]}),
     "factors.wind.key", "must be a dotted config key path"),
    (lambda t: t["factors"].update(wind={"key": "run[3].seed", "values": [1]}),
     "factors.wind.values[0]", "run[3]: 'run' is not a list"),
    (lambda t: t["factors"].update(wind={"key": "scenario.wind", "values": [1]}),
     "factors.wind.values[0]", "scenario.wind: unknown key"),
    (lambda t: t["factors"]["fault_kind"].update(values=["pad", "dent"]),
     "factors.fault_kind.values[1]", "synth.fault_kind: must be one of"),
    (lambda t: t["factors"]["fault_kind"].update(values=[]), "factors.fault_kind.values",
     "must be a non-empty list"),
    (lambda t: t["factors"]["fault_kind"].update(values=["pad", "pad"]),
     "factors.fault_kind.values", "must not repeat"),
    (lambda t: t["factors"]["speed"].update(values=[1.0]), "factors.speed.values",
     "either values or min/max"),
    (lambda t: t["factors"]["speed"].update(scale="cubic"), "factors.speed.scale",
     "must be one of linear, log"),
    (lambda t: t["factors"]["speed"].update(levls=3), "factors.speed.levls",
     "did you mean 'levels'"),
    (lambda t: t["factors"]["noise_seed"].update(max=1.5), "factors.noise_seed.max",
     "must be an integer"),
    (lambda t: t["factors"].update(speed2={"key": "scenario.speed_mps", "values": [3.0]}),
     "factors.speed2.key", "already set by factors.speed"),
    (lambda t: t["sweep"].update(base_config="nowhere.toml"), "sweep.base_config",
     "file not found"),
])
def test_bad_sweep_input_names_the_key_path(mutate, key_path, text):
    """Each bad input raises ConfigError whose one-line message starts with the file and
    the key path (the style of pipeline.config)."""
    table = sweep_table(10)
    mutate(table)
    with pytest.raises(ConfigError) as info:
        _design(table)
    message = str(info.value)
    assert info.value.key_path == key_path, message
    assert message.startswith(f"t.toml: {key_path}: ") and text in message, message
    assert "\n" not in message


def test_list_items_are_addressed_by_index():
    """Keys may index lists of tables (``sensors.faults[0].kind`` style): the override
    reaches that item and leaves the others as in the base config."""
    from pipeline.sweep.design import build_config

    base = {"synth": {"fault_kind": "pad"}, "run": {"seed": 1}}
    config = build_config(base, {"synth.severity": 0.5}, SynthConfig)
    assert config.synth.severity == 0.5 and config.synth.fault_kind == "pad"
    table = {"a": [{"b": 1}, {"b": 2}]}
    from pipeline.sweep.design import apply_overrides

    assert apply_overrides(table, {"a[1].b": 5}) == {"a": [{"b": 1}, {"b": 5}]}
    assert table == {"a": [{"b": 1}, {"b": 2}]}  # the base table is not modified
    with pytest.raises(ConfigError, match=r"a\[4\]: index out of range \(2 items\)"):
        apply_overrides(table, {"a[4].b": 5})


def test_grid_range_needs_levels():
    """A continuous range in a grid has no natural level count: levels is required."""
    with pytest.raises(ConfigError, match="factors.speed.levels: missing required key"):
        _design({"sweep": {"design": "grid"}, "factors": {"speed": {"min": 5.0, "max": 9.0}}})


def test_load_sweep_file_and_base_config(tmp_path):
    """A file with a relative base_config is read relative to the sweep file."""
    (tmp_path / "base.toml").write_text('[run]\nname = "b"\nseed = 4\n')
    (tmp_path / "s.toml").write_text('[sweep]\nbase_config = "base.toml"\ndesign = "grid"\n'
                                     '[factors.friction]\nvalues = [0.2, 0.4]\n')
    design = load_sweep(tmp_path / "s.toml")
    scenarios = expand(design)
    assert len(scenarios) == 2
    assert {design.config_for(s).scenario.friction for s in scenarios} == {0.2, 0.4}
    assert all(design.config_for(s).run.seed == 4 for s in scenarios)
    (tmp_path / "bad.toml").write_text("[sweep\n")
    with pytest.raises(ConfigError, match="malformed TOML"):
        load_sweep(tmp_path / "bad.toml")


def test_example_sweep_file_is_valid():
    """configs/sweep_example.toml validates against the project's config schema."""
    from pathlib import Path

    design = load_sweep(Path(__file__).resolve().parents[2] / "configs" / "sweep_example.toml")
    assert len(expand(design)) >= 2


def test_seed_factor_keys_exist_in_the_config():
    """Reference: pipeline.sweep.design.DEFAULT_KEYS. The seed factors' default keys are
    config fields: a sweep over irregularity_seed and noise_seed validates and sets them."""
    from pipeline.config import load_config
    cfg = load_config(overrides={"scenario.irregularity_seed": 5, "sensors.noise_seed": 9})
    assert cfg.scenario.irregularity_seed == 5 and cfg.sensors.noise_seed == 9
    assert DEFAULT_KEYS["irregularity_seed"] == "scenario.irregularity_seed"
    assert DEFAULT_KEYS["noise_seed"] == "sensors.noise_seed"
