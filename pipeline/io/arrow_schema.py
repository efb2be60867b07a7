"""Arrow schema helpers: units and sensor metadata on fields, run metadata on schemas.

Conventions (docs/data_dictionary.md): a column's unit is in its name's suffix
and in the Arrow field metadata under the key ``unit``; other per-column metadata
(sensor kind, position, ...) are stored as UTF-8 strings beside it. Run metadata
(scenario, seed, versions, ...) is one JSON document in the schema metadata under
the key ``snc.run``.
"""

from __future__ import annotations

import json
from typing import Any, Mapping

import pyarrow as pa

__all__ = [
    "RUN_METADATA_KEY",
    "SUFFIX_UNITS",
    "unit_from_name",
    "signal_field",
    "field_unit",
    "field_metadata",
    "with_run_metadata",
    "run_metadata",
]

RUN_METADATA_KEY = "snc.run"

# Longest suffix first so "_m_per_N" wins over "_N" and "_kg_per_m" over "_per_m" and
# "_m"; a bare "_per_m" is a quantity per metre (spin, curvature: 1/m).
_SUFFIX_UNITS = (
    ("_kg_per_m", "kg/m"),
    ("_1_per_m", "1/m"),
    ("_m_per_N", "m/N"),
    ("_N_per_m", "N/m"),
    ("_per_m", "1/m"),
    ("_mps2", "m/s^2"),
    ("_mps", "m/s"),
    ("_rad", "rad"),
    ("_kg", "kg"),
    ("_Pa", "Pa"),
    ("_hz", "Hz"),
    ("_V", "V"),
    ("_m", "m"),
    ("_s", "s"),
    ("_N", "N"),
)

#: The suffix rules as a read-only table: name suffix -> unit, longest first (the data
#: dictionary, docs/data_dictionary.md, lists them).
SUFFIX_UNITS: tuple[tuple[str, str], ...] = _SUFFIX_UNITS


def unit_from_name(name: str) -> str | None:
    """Unit implied by a column name's suffix (``time_s`` -> ``"s"``), or None.

    Parameters
    ----------
    name : str
        Column name following the project's unit-suffix convention.

    Returns
    -------
    str or None
        Unit string, or None when the name carries no known suffix (e.g. a
        dimensionless strain column). Suffixes are matched longest first:
        ``wear_per_vehicle_kg_per_m`` is kg/m, ``spin_per_m`` and
        ``curvature_1_per_m`` are 1/m, ``ballast_stiffness_N_per_m`` is N/m.
    """
    for suffix, unit in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    return None


def _as_str(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def signal_field(name: str, dtype: Any, unit: str, **metadata: Any) -> pa.Field:
    """Arrow field with ``unit`` and extra metadata stored as UTF-8 strings.

    Parameters
    ----------
    name : str
        Column name (non-empty).
    dtype : pyarrow.DataType or numpy dtype-like
        Column type.
    unit : str
        Unit of the values, "1" for dimensionless (strain).
    **metadata
        Further per-column metadata; non-string values are JSON-encoded.

    Returns
    -------
    pyarrow.Field
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    if not isinstance(unit, str) or not unit:
        raise ValueError(f"unit must be a non-empty string, got {unit!r}")
    arrow_type = dtype if isinstance(dtype, pa.DataType) else pa.from_numpy_dtype(dtype)
    meta = {"unit": unit}
    meta.update({str(k): _as_str(v) for k, v in metadata.items()})
    return pa.field(name, arrow_type, metadata=meta)


def field_metadata(field: pa.Field) -> dict[str, str]:
    """Field metadata decoded to a ``str -> str`` dict (empty if none)."""
    return {k.decode(): v.decode() for k, v in (field.metadata or {}).items()}


def field_unit(field: pa.Field) -> str | None:
    """Unit stored in a field's metadata, else the unit implied by its name."""
    return field_metadata(field).get("unit", unit_from_name(field.name))


def with_run_metadata(schema: pa.Schema, run: Mapping[str, Any]) -> pa.Schema:
    """Return ``schema`` with ``run`` stored as JSON under :data:`RUN_METADATA_KEY`.

    Existing schema metadata is kept; ``run`` must be JSON-serialisable.
    """
    if not isinstance(run, Mapping):
        raise ValueError(f"run must be a mapping, got {type(run).__name__}")
    meta = dict(schema.metadata or {})
    meta[RUN_METADATA_KEY.encode()] = json.dumps(dict(run), sort_keys=True).encode()
    return schema.with_metadata(meta)


def run_metadata(schema: pa.Schema) -> dict[str, Any]:
    """Run metadata stored by :func:`with_run_metadata` (empty dict if absent)."""
    raw = (schema.metadata or {}).get(RUN_METADATA_KEY.encode())
    return {} if raw is None else json.loads(raw)
