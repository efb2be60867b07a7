"""SWEEP.toml: the schema of a scenario sweep and its expansion into scenarios.

A sweep file names a base config, a design (a full grid, or a seeded Latin hypercube
from :class:`scipy.stats.qmc.LatinHypercube`) and factors. Each factor sets one config
key (a dotted key path); a scenario is the set of config overrides of one design point,
and its ``scenario_id`` is a hash of those overrides, so ids do not depend on the order
of expansion, on the factor order in the file, or on how many workers run the sweep.

Example::

    [sweep]
    name = "example"
    base_config = "default.toml"   # relative to this file; embedded default if absent
    design = "lhs"                 # "grid" or "lhs"
    samples = 200                  # lhs: number of scenarios
    seed = 7                       # lhs: design seed

    [fixed]                        # overrides applied to every scenario
    "scenario.route" = "through"

    [factors.speed]                # known factor names have a default key
    min = 5.0                      # a range: continuous (lhs) or `levels` points (grid)
    max = 30.0
    levels = 3

    [factors.fault_kind]
    values = ["healthy", "crack"]  # a list of values (both designs)

Known factor names and their default keys are in :data:`DEFAULT_KEYS`; any other name
needs ``key``. Every scenario's config is validated against the config schema when the
sweep is loaded; errors are one line naming the key path, as in :mod:`pipeline.config`.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import math
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import qmc

from pipeline.config.fields import ConfigError, build, to_dict
from pipeline.config.loader import canonical_json, default_config_text
from pipeline.config.schema import Config

__all__ = ["DEFAULT_KEYS", "Factor", "Scenario", "SweepDesign", "load_sweep",
           "sweep_from_dict", "expand", "scenario_id", "config_hash", "apply_overrides",
           "build_config"]

#: Default config key of the known factors (fault, load and seed keys are where the
#: stages that read them put them; a factor can always name its own ``key``).
DEFAULT_KEYS = {
    "fault_kind": "sensors.faults[0].kind",
    "fault_severity": "sensors.faults[0].severities[0]",
    "fault_location": "sensors.faults[0].location_m",
    "speed": "scenario.speed_mps",
    "axle_load": "vehicle.axle_load_N",
    "friction": "scenario.friction",
    "irregularity_seed": "scenario.irregularity_seed",
    "noise_seed": "sensors.noise_seed",
}

_SWEEP_KEYS = ("name", "base_config", "design", "samples", "seed", "targets")
_FACTOR_KEYS = ("key", "values", "min", "max", "levels", "scale", "integer")
_TOP_KEYS = ("sweep", "fixed", "factors")
#: Significant digits kept of a sampled number (ids and configs stay readable).
SIGNIFICANT_DIGITS = 6


@dataclasses.dataclass(frozen=True)
class Factor:
    """One swept config key: a list of ``values``, or a range ``[min, max]``.

    A range is sampled continuously by the Latin hypercube and at ``levels`` evenly
    spaced points (log-spaced for ``scale="log"``) by the grid; ``integer`` rounds
    down to integers (seeds), each integer in ``[min, max]`` equally likely.
    """

    name: str
    key: str
    values: tuple | None = None
    min: float | None = None
    max: float | None = None
    levels: int | None = None
    scale: str = "linear"
    integer: bool = False

    def grid_values(self) -> tuple:
        """The factor's values in a grid design."""
        if self.values is not None:
            return self.values
        if self.integer and self.levels is None:
            return tuple(range(int(self.min), int(self.max) + 1))
        if self.scale == "log":
            points = np.geomspace(self.min, self.max, self.levels)
        else:
            points = np.linspace(self.min, self.max, self.levels)
        return tuple(_tidy(p, self.integer) for p in points)

    def from_unit(self, u: np.ndarray) -> list:
        """Map uniform samples ``u`` in [0, 1) to factor values (Latin hypercube column)."""
        u = np.clip(np.asarray(u, float), 0.0, np.nextafter(1.0, 0.0))
        if self.values is not None:
            return [self.values[i] for i in np.floor(u * len(self.values)).astype(int)]
        if self.integer:
            lo, hi = int(self.min), int(self.max)
            return [int(v) for v in lo + np.floor(u * (hi - lo + 1)).astype(np.int64)]
        if self.scale == "log":
            x = np.exp(np.log(self.min) + u * (np.log(self.max) - np.log(self.min)))
        else:
            x = self.min + u * (self.max - self.min)
        return [_tidy(v, False) for v in x]


def _tidy(value: float, integer: bool) -> float | int:
    if integer:
        return int(math.floor(value + 1e-9))
    return float(f"{float(value):.{SIGNIFICANT_DIGITS}g}")


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One design point: its id, the factor values and the config overrides."""

    scenario_id: str
    factors: dict
    overrides: dict


@dataclasses.dataclass(frozen=True)
class SweepDesign:
    """A validated sweep: base config table, design, factors, fixed overrides."""

    name: str
    design: str
    factors: tuple[Factor, ...]
    fixed: dict
    base_table: dict
    base_source: str
    base_dir: Path
    samples: int | None = None
    seed: int = 0
    targets: tuple[str, ...] | None = None
    config_class: type = Config

    def to_dict(self) -> dict:
        """Plain data (for the sweep manifest)."""
        return {"name": self.name, "design": self.design, "samples": self.samples,
                "seed": self.seed, "targets": list(self.targets) if self.targets else None,
                "base_config": self.base_source, "fixed": dict(self.fixed),
                "factors": [dataclasses.asdict(f) for f in self.factors]}

    def config_for(self, scenario: Scenario) -> Any:
        """The validated config of one scenario (an instance of ``config_class``)."""
        return build_config(self.base_table, scenario.overrides, self.config_class,
                            self.base_dir)


def _err(path: str, message: str, source: str | None) -> ConfigError:
    return ConfigError(path, message, source)


def _unknown(keys, valid, prefix, source):
    for key in keys:
        if key not in valid:
            hint = difflib.get_close_matches(key, valid, n=1, cutoff=0.5)
            extra = f"; did you mean '{hint[0]}'?" if hint else f"; valid keys: {', '.join(valid)}"
            raise _err(f"{prefix}{key}", f"unknown key{extra}", source)


def _number(value, path, source, integer=False) -> float:
    ok = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok:
        kind = "an integer" if integer else "a number"
        raise _err(path, f"must be {kind}, got {value!r}", source)
    if not math.isfinite(value):
        raise _err(path, f"must be a finite number, got {value}", source)
    return value


def _factor(name: str, table: Any, design: str, source: str | None) -> Factor:
    path = f"factors.{name}"
    if not isinstance(table, dict):
        raise _err(path, f"must be a table, got {type(table).__name__} {table!r}", source)
    _unknown(table, _FACTOR_KEYS, f"{path}.", source)
    key = table.get("key", DEFAULT_KEYS.get(name))
    if key is None:
        raise _err(f"{path}.key", "missing required key (no default key for factor "
                   f"'{name}'; known factors: {', '.join(DEFAULT_KEYS)})", source)
    if not isinstance(key, str) or not key or any(not _INDEX_RE.match(p) for p in key.split(".")):
        raise _err(f"{path}.key", f"must be a dotted config key path, got {key!r}", source)
    scale = table.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise _err(f"{path}.scale", f"must be one of linear, log, got {scale!r}", source)
    integer = table.get("integer", False)
    if not isinstance(integer, bool):
        raise _err(f"{path}.integer", f"must be true or false, got {integer!r}", source)
    if "values" in table:
        if any(k in table for k in ("min", "max", "levels")):
            raise _err(f"{path}.values", "give either values or min/max, not both", source)
        values = table["values"]
        if not isinstance(values, list) or not values:
            raise _err(f"{path}.values", f"must be a non-empty list, got {values!r}", source)
        if len({canonical_json(v) for v in values}) != len(values):
            raise _err(f"{path}.values", f"must not repeat a value, got {values!r}", source)
        return Factor(name, key, values=tuple(values), scale=scale, integer=integer)
    for bound in ("min", "max"):
        if bound not in table:
            raise _err(f"{path}.{bound}", "missing required key (a factor needs values "
                       "or min and max)", source)
    lo = _number(table["min"], f"{path}.min", source, integer)
    hi = _number(table["max"], f"{path}.max", source, integer)
    if not hi > lo:
        raise _err(f"{path}.max", f"must be > min ({lo:g}), got {hi:g}", source)
    if scale == "log" and lo <= 0:
        raise _err(f"{path}.min", f"must be > 0 for scale = log, got {lo:g}", source)
    levels = table.get("levels")
    if levels is not None:
        levels = _number(levels, f"{path}.levels", source, integer=True)
        if levels < 2:
            raise _err(f"{path}.levels", f"must be >= 2, got {levels}", source)
    elif design == "grid" and not integer:
        raise _err(f"{path}.levels", "missing required key (a range in a grid design "
                   "needs levels)", source)
    return Factor(name, key, min=lo, max=hi, levels=levels, scale=scale, integer=integer)


def _sweep_section(table: Any, source: str | None) -> dict:
    if not isinstance(table, dict):
        raise _err("sweep", f"must be a table, got {type(table).__name__}", source)
    _unknown(table, _SWEEP_KEYS, "sweep.", source)
    out = {"name": table.get("name", "sweep"), "design": table.get("design", "grid"),
           "samples": table.get("samples"), "seed": table.get("seed", 0),
           "base_config": table.get("base_config"), "targets": table.get("targets")}
    if not isinstance(out["name"], str) or not out["name"]:
        raise _err("sweep.name", f"must be a non-empty string, got {out['name']!r}", source)
    # the default output folder is datasets/sweeps/<name>: a plain folder name, as run.name
    if any(c in out["name"] for c in "/\\:\0") or out["name"].startswith("."):
        raise _err("sweep.name", f"must be a plain folder name, got {out['name']!r}", source)
    if out["design"] not in ("grid", "lhs"):
        hint = difflib.get_close_matches(str(out["design"]), ("grid", "lhs"), n=1)
        extra = f" (did you mean '{hint[0]}'?)" if hint else ""
        raise _err("sweep.design", f"must be one of grid, lhs, got {out['design']!r}{extra}",
                   source)
    seed = _number(out["seed"], "sweep.seed", source, integer=True)
    if not 0 <= seed < 2**63:
        raise _err("sweep.seed", f"must be >= 0 and < 2**63, got {seed}", source)
    if out["design"] == "lhs":
        if out["samples"] is None:
            raise _err("sweep.samples", "missing required key (design = lhs)", source)
        n = _number(out["samples"], "sweep.samples", source, integer=True)
        if not 1 <= n <= 1_000_000:
            raise _err("sweep.samples", f"must be >= 1 and <= 1000000, got {n}", source)
    elif out["samples"] is not None:
        raise _err("sweep.samples", "only for design = lhs (a grid has every combination)",
                   source)
    targets = out["targets"]
    if targets is not None and (not isinstance(targets, list) or not targets
                                or not all(isinstance(t, str) for t in targets)):
        raise _err("sweep.targets", f"must be a non-empty list of stage names, got {targets!r}",
                   source)
    return out


def _base_table(base: Any, base_dir: Path, source: str | None) -> tuple[dict, str, Path]:
    if base is None:
        return tomllib.loads(default_config_text()), "(embedded default)", Path.cwd()
    if not isinstance(base, str) or not base:
        raise _err("sweep.base_config", f"must be a file path string, got {base!r}", source)
    path = Path(base).expanduser()
    path = path if path.is_absolute() else (base_dir / path).resolve()
    if not path.is_file():
        raise _err("sweep.base_config", f"file not found: {path}", source)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8")), str(path), path.parent
    except tomllib.TOMLDecodeError as err:
        raise _err("sweep.base_config", f"malformed TOML in {path}: {err}", source) from None


_INDEX_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


def apply_overrides(table: dict, overrides: dict) -> dict:
    """A copy of ``table`` with dotted-key ``overrides`` set.

    A key path is dot-separated names, each optionally followed by list indices:
    ``scenario.speed_mps``, ``sensors.faults[0].kind``. Missing tables are created;
    a missing list item is an error. Raises :class:`ConfigError` naming the path.
    """
    table = _deep_copy(table)
    for dotted, value in overrides.items():
        steps: list = []
        for part in dotted.split("."):
            match = _INDEX_RE.match(part)
            if match is None:
                raise ConfigError(dotted, f"'{part}' is not a key name (optionally with [index])")
            steps.append(match.group(1))
            steps += [int(i) for i in re.findall(r"\d+", match.group(2))]
        node: Any = table
        where = ""
        for step, nxt in zip(steps[:-1], steps[1:]):
            where = f"{where}[{step}]" if isinstance(step, int) else (
                f"{where}.{step}" if where else step)
            node = _child(node, step, isinstance(nxt, int), dotted, where)
        last = steps[-1]
        if isinstance(last, int):
            _check_index(node, last, dotted, where)
        elif not isinstance(node, dict):
            raise ConfigError(dotted, f"{where}: is a value, not a table")
        node[last] = _deep_copy(value)  # a later override into it must not mutate the caller's
    return table


def _check_index(node: Any, index: int, dotted: str, where: str) -> None:
    if not isinstance(node, list):
        name = where.rsplit(".", 1)[-1]
        raise ConfigError(dotted, f"{where}[{index}]: '{name}' is not a list")
    if index >= len(node):
        raise ConfigError(dotted, f"{where}[{index}]: index out of range ({len(node)} items)")


def _child(node: Any, step: Any, want_list: bool, dotted: str, where: str) -> Any:
    if isinstance(step, int):
        parent = where[: where.rfind("[")]
        _check_index(node, step, dotted, parent)
        return node[step]
    if not isinstance(node, dict):
        raise ConfigError(dotted, f"{where}: parent is a value, not a table")
    if step not in node:
        if want_list:
            raise ConfigError(dotted, f"{where}[...]: '{step}' is not a list")
        node[step] = {}
    return node[step]


def build_config(base_table: dict, overrides: dict, config_class: type = Config,
                 base_dir: Path | None = None) -> Any:
    """Validate ``base_table`` with dotted-key ``overrides`` applied into ``config_class``.

    Raises :class:`ConfigError` naming the key path of the first bad value.
    """
    return build(config_class, apply_overrides(base_table, overrides), "",
                 base_dir or Path.cwd())


def _deep_copy(table: Any) -> Any:
    if isinstance(table, dict):
        return {k: _deep_copy(v) for k, v in table.items()}
    if isinstance(table, list):
        return [_deep_copy(v) for v in table]
    return table


def sweep_from_dict(table: dict, source: str | None = None, base_dir: Path | None = None,
                    config_class: type = Config) -> SweepDesign:
    """Validate a parsed SWEEP.toml table into a :class:`SweepDesign`.

    Every scenario the design produces is validated against ``config_class`` (the
    project's :class:`~pipeline.config.Config` unless a test extends it); raises
    :class:`ConfigError` with the key path on the first problem.
    """
    base_dir = base_dir or Path.cwd()
    if not isinstance(table, dict):
        raise _err("", f"a sweep must be a TOML table, got {type(table).__name__}", source)
    _unknown(table, _TOP_KEYS, "", source)
    head = _sweep_section(table.get("sweep", {}), source)
    fixed = table.get("fixed", {})
    if not isinstance(fixed, dict):
        raise _err("fixed", f"must be a table of dotted keys, got {fixed!r}", source)
    fixed = _flatten(fixed)
    factors_table = table.get("factors", {})
    if not isinstance(factors_table, dict) or not factors_table:
        raise _err("factors", "must be a table with at least one factor", source)
    factors = tuple(_factor(n, t, head["design"], source) for n, t in factors_table.items())
    seen: dict[str, str] = {}
    for f in factors:
        if f.key in seen or f.key in fixed:
            other = f"factors.{seen[f.key]}" if f.key in seen else "fixed"
            raise _err(f"factors.{f.name}.key", f"'{f.key}' is already set by {other}", source)
        seen[f.key] = f.name
    base, base_source, config_dir = _base_table(head["base_config"], base_dir, source)
    design = SweepDesign(name=head["name"], design=head["design"], factors=factors,
                         fixed=fixed, base_table=base, base_source=base_source,
                         base_dir=config_dir, samples=head["samples"], seed=head["seed"],
                         targets=tuple(head["targets"]) if head["targets"] else None,
                         config_class=config_class)
    _validate_values(design, source)
    return design


def _flatten(table: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in table.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, f"{path}."))
        else:
            out[path] = value
    return out


def _validate_values(design: SweepDesign, source: str | None) -> None:
    """Build the base config with the fixed overrides, then with each value of each
    factor alone (range ends for ranges), so an error names the value that caused it."""

    def check(overrides: dict, where: str) -> None:
        try:
            build_config(design.base_table, overrides, design.config_class, design.base_dir)
        except ConfigError as err:
            raise _err(where, f"{err.key_path}: {err.message}" if err.key_path else err.message,
                       source) from None

    check(dict(design.fixed), "fixed" if design.fixed else "sweep.base_config")
    for f in design.factors:
        if f.values is not None:
            points = [(v, f"factors.{f.name}.values[{i}]") for i, v in enumerate(f.values)]
        else:
            points = [(_tidy(f.min, f.integer), f"factors.{f.name}.min"),
                      (_tidy(f.max, f.integer), f"factors.{f.name}.max")]
        for value, where in points:
            check({**design.fixed, f.key: value}, where)


def load_sweep(path: str | Path, config_class: type = Config) -> SweepDesign:
    """Read and validate a SWEEP.toml file (see the module docstring for its schema)."""
    path = Path(path)
    source = str(path)
    if not path.is_file():
        raise ConfigError("", "sweep file not found", source)
    try:
        table = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError("", f"cannot read sweep file: {err}", source) from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError("", f"malformed TOML: {err}", source) from None
    return sweep_from_dict(table, source, path.resolve().parent, config_class)


def scenario_id(overrides: dict) -> str:
    """Stable id of a scenario: ``s`` + 12 hex digits of the SHA-256 of its overrides.

    The overrides are hashed as canonical JSON (sorted keys), so the id depends only on
    the content of the scenario, not on the order of factors or of expansion.
    """
    return "s" + hashlib.sha256(canonical_json(overrides).encode()).hexdigest()[:12]


def config_hash(config: Any) -> str:
    """SHA-256 (16 hex digits) of a resolved config's canonical JSON."""
    return hashlib.sha256(canonical_json(to_dict(config)).encode()).hexdigest()[:16]


def _points(design: SweepDesign) -> list[dict]:
    if design.design == "grid":
        grids = [f.grid_values() for f in design.factors]
        return [dict(zip(design.factors, combo)) for combo in itertools.product(*grids)]
    factors = sorted(design.factors, key=lambda f: f.name)  # columns independent of file order
    sampler = qmc.LatinHypercube(d=len(factors), rng=np.random.default_rng(design.seed))
    u = sampler.random(design.samples)
    columns = [f.from_unit(u[:, j]) for j, f in enumerate(factors)]
    return [dict(zip(factors, row)) for row in zip(*columns)]


def expand(design: SweepDesign) -> list[Scenario]:
    """The scenarios of a design, sorted by id, duplicates (same overrides) merged.

    A grid has one scenario per combination of factor values; a Latin hypercube has
    ``samples`` points (Latin hypercube sampling, McKay, Beckman & Conover 1979: each
    factor's range split into ``samples`` equal strata, each stratum sampled once),
    fewer if discrete factors make some points coincide.
    """
    out: dict[str, Scenario] = {}
    for point in _points(design):
        overrides = dict(design.fixed)
        overrides.update({f.key: v for f, v in point.items()})
        sid = scenario_id(overrides)
        out.setdefault(sid, Scenario(sid, {f.name: v for f, v in point.items()}, overrides))
    return [out[k] for k in sorted(out)]
