"""Labelled scenarios: the healthy passage and one scenario per fault severity.

A :class:`Scenario` carries a stable ``scenario_id`` (the fault kind and a SHA-256 of the
parameters that made it, so the same parameters always give the same id), the kind, its
category, the absolute location (m along the track; NaN without a place), severity (in
the kind's unit, :mod:`pipeline.faults.kinds`), onset and the typed parameters.
:func:`labels_table` is ``sensors/labels.parquet``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from pipeline.faults.kinds import FaultConfigError, FaultParams, PlaceContext, fault_kind

__all__ = ["Scenario", "HEALTHY", "make_scenario_id", "build_scenarios", "labels_table", "severity_unit",
           "SEVERITY_COLUMN_UNIT"]


@dataclass(frozen=True)
class Scenario:
    """One labelled scenario; ``params`` the kind's params dataclass (None when healthy)."""

    scenario_id: str
    fault_kind: str
    category: str
    location_m: float
    severity: float
    onset_s: float
    params: FaultParams | None = None

    def params_dict(self) -> dict:
        """The parameters as JSON values (``{}`` for the healthy scenario)."""
        return {} if self.params is None else self.params.to_dict()


#: The fault-free scenario.
HEALTHY = Scenario("healthy", "healthy", "healthy", float("nan"), 0.0, 0.0, None)


def make_scenario_id(fault_kind_name: str, params: dict) -> str:
    """Stable id: ``<kind>-<first 10 hex of SHA-256 of the canonical JSON of kind and
    params>``; ``"healthy"`` for the healthy scenario."""
    if fault_kind_name == "healthy":
        return "healthy"
    text = json.dumps({"kind": fault_kind_name, **params}, sort_keys=True, separators=(",", ":"))
    return f"{fault_kind_name}-{hashlib.sha256(text.encode()).hexdigest()[:10]}"


def scenario_of(kind_name: str, params: FaultParams) -> Scenario:
    """The scenario of one fault (its id from the kind and the parameters)."""
    kind = fault_kind(kind_name)
    d = params.to_dict()
    loc = float(getattr(params, "location_m", float("nan")))
    return Scenario(make_scenario_id(kind.name, d), kind.name, kind.category, loc, float(params.severity),
                    float(params.onset_s), params)


def build_scenarios(section, centre_x_m: float, sensor_ids: Sequence[str],
                    default_sensor_id: str | None = None, n_wheels: int | None = None,
                    key: str = "sensors.faults") -> list[Scenario]:
    """Scenarios of a ``[sensors]`` section: healthy (if asked) and one per fault severity.

    ``location_m`` in the config is relative to ``centre_x_m`` (the FE centre); the
    scenario's location is absolute (m along the track). A sensor fault names a candidate
    (``sensor_id``; default ``default_sensor_id``, else the first candidate); a wheel flat
    a wheel below ``n_wheels`` when given. Errors are :class:`FaultConfigError` naming
    the record's key (``sensors.faults[i].sensor_id``).
    """
    place = PlaceContext(float(centre_x_m), tuple(sensor_ids), default_sensor_id, n_wheels)
    out = [HEALTHY] if section.include_healthy else []
    for i, record in enumerate(section.faults):
        kind = fault_kind(record.kind)
        for sev in record.severities:
            params = kind.params_type.from_record(record, sev, place, f"{key}[{i}]")
            out.append(scenario_of(kind.name, params))
    ids = [s.scenario_id for s in out]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise FaultConfigError(key, f"duplicate scenarios {dup} (same kind and parameters)")
    return out


#: Unit of the labels' ``severity`` column in its field metadata: the unit differs by
#: row, and ``severity_unit`` gives it.
SEVERITY_COLUMN_UNIT = "per row: severity_unit"
#: The time derivative of a measurand unit, for a "measurand/s" severity (drift rate).
_PER_SECOND = {"1": "1/s", "m/s^2": "m/s^3", "m/s": "m/s^2", "m": "m/s"}


def severity_unit(scenario: Scenario, sensor_units: Mapping[str, str] | None = None) -> str:
    """The unit of ``scenario.severity``: the fault kind's (:mod:`pipeline.faults.kinds`),
    with "measurand" and "measurand/s" resolved to the faulted sensor's unit (and its
    time rate) when ``sensor_units`` (sensor id -> measurand unit) names the sensor;
    ``"1"`` for the healthy scenario (severity 0)."""
    if scenario.params is None:
        return "1"
    unit = fault_kind(scenario.fault_kind).severity.unit
    if not unit.startswith("measurand") or sensor_units is None:
        return unit
    sid = getattr(scenario.params, "sensor_id", None)
    if sid not in sensor_units:
        raise ValueError(f"scenario {scenario.scenario_id}: sensor_units has no unit for its sensor {sid!r}")
    measurand = str(sensor_units[sid])
    if unit == "measurand":
        return measurand
    return _PER_SECOND.get(measurand, f"{measurand}/s")


def labels_table(scenarios: Sequence[Scenario], sensor_units: Mapping[str, str] | None = None) -> pd.DataFrame:
    """``sensors/labels.parquet``: scenario_id, fault_kind, category, location_m (m, NaN
    without a place), severity, severity_unit (:func:`severity_unit`: the kind's unit, a
    sensor fault's in the faulted sensor's measurand given by ``sensor_units``), onset_s
    (s), params (JSON). The severity column's unit metadata is
    :data:`SEVERITY_COLUMN_UNIT` (``frame.attrs["units"]``, read by the table writer)."""
    frame = pd.DataFrame({
        "scenario_id": [s.scenario_id for s in scenarios],
        "fault_kind": [s.fault_kind for s in scenarios],
        "category": [s.category for s in scenarios],
        "location_m": np.array([s.location_m for s in scenarios], dtype=float),
        "severity": np.array([s.severity for s in scenarios], dtype=float),
        "severity_unit": [severity_unit(s, sensor_units) for s in scenarios],
        "onset_s": np.array([s.onset_s for s in scenarios], dtype=float),
        "params": [json.dumps(s.params_dict(), sort_keys=True) for s in scenarios],
    })
    frame.attrs["units"] = {"severity": SEVERITY_COLUMN_UNIT}
    return frame
