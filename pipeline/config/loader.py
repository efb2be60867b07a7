"""Reading and validating TOML configs, and the embedded default."""

from __future__ import annotations

import json
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from pipeline.config.fields import ConfigError, build, describe, to_dict
from pipeline.config.schema import Config

__all__ = ["load_config", "default_config_text", "config_from_dict", "config_to_toml",
           "canonical_json"]


def default_config_text() -> str:
    """The embedded default config (a package copy of configs/default.toml)."""
    return resources.files("pipeline.config").joinpath("default.toml").read_text(encoding="utf-8")


def config_from_dict(table: dict, source: str | None = None, base_dir: Path | None = None) -> Config:
    """Validate a parsed TOML table into a :class:`Config`; errors name ``source``."""
    try:
        return build(Config, table, "", base_dir or Path.cwd())
    except ConfigError as err:
        raise ConfigError(err.key_path, err.message, source) from None


def load_config(path: str | Path | None = None, overrides: dict | None = None) -> Config:
    """Load and validate a config file (the embedded default when ``path`` is None).

    ``overrides`` maps dotted key paths to values applied before validation, e.g.
    ``{"run.seed": 7}``. Raises :class:`ConfigError` with a one-line message naming the
    file and the key path.
    """
    if path is None:
        text, source, base_dir = default_config_text(), "default.toml", Path.cwd()
    else:
        path = Path(path)
        source = str(path)
        if not path.is_file():
            raise ConfigError("", "config file not found", source)
        try:
            # utf-8-sig: a byte-order mark (Windows editors write one) is not TOML text
            text = path.read_text(encoding="utf-8-sig")
        except (OSError, UnicodeDecodeError) as err:
            raise ConfigError("", f"cannot read config: {err}", source) from None
        base_dir = path.resolve().parent
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError("", f"malformed TOML: {err}", source) from None
    except ValueError as err:  # tomllib's int() of an integer of more than 4300 digits
        raise ConfigError("", f"malformed TOML: {str(err).splitlines()[0]}", source) from None
    for dotted, value in (overrides or {}).items():
        _set_dotted(table, dotted, value)
    return config_from_dict(table, source, base_dir)


def _set_dotted(table: dict, dotted: str, value: Any) -> None:
    *parents, leaf = dotted.split(".")
    for key in parents:
        table = table.setdefault(key, {})
    table[leaf] = value


def canonical_json(data: Any) -> str:
    """Canonical JSON (sorted keys, no spaces) used for content hashes."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)


def _toml_value(value: Any) -> str:
    if value is None:
        return '""  # none'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float):
        text = f"{value:.10g}"
        return text if any(c in text for c in ".eEn") else text + ".0"
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return str(value)


def config_to_toml(config: Config, with_units: bool = True) -> str:
    """The resolved config as TOML text, each key commented with its unit and meaning.

    Lists of tables (e.g. ``sensors.faults``) are written as ``[[section.key]]`` arrays
    at the end of their section.
    """
    lines: list[str] = []
    pending: list[str] = []
    section = None
    for key, value, unit, doc in describe(config):
        head, _, leaf = key.rpartition(".")
        if head != section:
            lines.extend(pending)
            pending = []
            lines.append(f"\n[{head}]")
            section = head
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            pending.append(f"# {leaf}: {doc}")
            for item in value:
                pending.append(f"[[{head}.{leaf}]]")
                pending.extend(f"{k} = {_toml_value(v)}" for k, v in item.items())
            continue
        if value is None:
            line = f"# {leaf} = (not set)"
        else:
            line = f"{leaf} = {_toml_value(value)}"
        if with_units:
            line = f"{line:<44} # [{unit}] {doc}"
        lines.append(line)
    lines.extend(pending)
    return "\n".join(lines).lstrip() + "\n"


def config_dict(config: Config) -> dict:
    """The resolved config as plain data (for the manifest and hashes)."""
    return to_dict(config)
