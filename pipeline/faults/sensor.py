"""Sensor faults: defects of a channel's signal, applied in the sensor chain.

Each sensor fault kind of :mod:`pipeline.faults.kinds` has an effect class here
(registered with :func:`sensor_effect`) with ``apply(row, t, active, rng)``, which changes
one channel's samples in place where ``active`` and returns what its label records
beyond its parameters. Analogue effects act before the ADC (they are quantised and
clipped with the signal), digital ones after it (:attr:`analogue`).

Kinds and parameters (measurand units: strain, or m/s^2):

* bias (offset: added), gain (factor: multiplies the signal; factor = 1 + severity),
  drift (rate_per_s: ramp from 0 at onset), spikes (rate_hz: Poisson rate; amplitude:
  each spike a single sample of +-amplitude, random sign): analogue;
* stuck (output held at the last sample before onset), dropout (NaN): digital.

These are the usual sensor-fault classes of data-driven monitoring studies (e.g. Kullaa,
"Detection, identification, and quantification of sensor fault in a sensor network",
MSSP 40 (2013): bias, gain, drift, precision loss, complete failure).
"""

from __future__ import annotations

import abc
import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar, Sequence

import numpy as np

from pipeline.faults.kinds import SensorFaultParams, fault_kind

__all__ = ["SensorFault", "sensor_faults_for", "Bias", "Gain", "Drift", "Stuck", "Dropout", "Spikes", "sensor_effect",
           "apply_faults", "SENSOR_EFFECTS"]

#: kind name -> effect class
SENSOR_EFFECTS: dict[str, type] = {}


def sensor_effect(name: str):
    """Class decorator: the effect of sensor fault kind ``name`` (a registered sensor kind)."""
    def register(cls):
        if fault_kind(name).category != "sensor":
            raise ValueError(f"{name!r} is not a sensor fault kind")
        cls.kind = name
        SENSOR_EFFECTS[name] = cls
        return cls
    return register


class _Effect(abc.ABC):
    kind: ClassVar[str]
    analogue: ClassVar[bool] = True

    def params(self) -> dict[str, float]:
        """The effect's parameters (label fields)."""
        return {k: float(v) for k, v in dataclasses.asdict(self).items()}

    @abc.abstractmethod
    def apply(self, row: np.ndarray, t: np.ndarray, active: np.ndarray, onset_s: float,
              rng: np.random.Generator) -> dict[str, Any]:
        """Change ``row`` (one channel, measurand units) in place where ``active`` (the fault
        is on; it starts at ``onset_s``, s); returns the label's extra fields."""


@sensor_effect("bias")
@dataclass(frozen=True)
class Bias(_Effect):
    """Constant offset (measurand units)."""

    offset: float

    @classmethod
    def from_params(cls, p: SensorFaultParams) -> "Bias":
        return cls(offset=p.severity)

    def apply(self, row, t, active, onset_s, rng):
        row[active] += self.offset
        return {}


@sensor_effect("gain")
@dataclass(frozen=True)
class Gain(_Effect):
    """Gain error: the signal times ``factor``."""

    factor: float

    @classmethod
    def from_params(cls, p):
        return cls(factor=1.0 + p.severity)

    def apply(self, row, t, active, onset_s, rng):
        row[active] *= self.factor
        return {}


@sensor_effect("drift")
@dataclass(frozen=True)
class Drift(_Effect):
    """Linear drift ``rate_per_s (t - onset)`` (measurand units per second)."""

    rate_per_s: float

    @classmethod
    def from_params(cls, p):
        return cls(rate_per_s=p.severity)

    def apply(self, row, t, active, onset_s, rng):
        row[active] += self.rate_per_s * (t[active] - onset_s)
        return {}


@sensor_effect("stuck")
@dataclass(frozen=True)
class Stuck(_Effect):
    """Output held at the last sample before onset (the first active one if none)."""

    analogue: ClassVar[bool] = False

    @classmethod
    def from_params(cls, p):
        return cls()

    def apply(self, row, t, active, onset_s, rng):
        before = np.nonzero(t < onset_s)[0]
        held = row[before[-1]] if before.size else row[np.argmax(active)]
        row[active] = held
        return {"stuck_value": float(held)}


@sensor_effect("dropout")
@dataclass(frozen=True)
class Dropout(_Effect):
    """Output missing (NaN)."""

    analogue: ClassVar[bool] = False

    @classmethod
    def from_params(cls, p):
        return cls()

    def apply(self, row, t, active, onset_s, rng):
        row[active] = np.nan
        return {}


@sensor_effect("spikes")
@dataclass(frozen=True)
class Spikes(_Effect):
    """Single-sample spikes of +-amplitude (random sign) at Poisson rate ``rate_hz``."""

    rate_hz: float
    amplitude: float

    @classmethod
    def from_params(cls, p):
        return cls(rate_hz=p.rate_hz, amplitude=p.severity)

    def apply(self, row, t, active, onset_s, rng):
        idx = np.nonzero(active)[0]
        dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
        k = rng.poisson(self.rate_hz * idx.size * dt)
        pos = np.sort(rng.choice(idx, size=min(k, idx.size), replace=False)) if idx.size else idx
        row[pos] += self.amplitude * rng.choice([-1.0, 1.0], size=pos.size)
        return {"spike_times_s": t[pos].tolist()}


@dataclass(frozen=True)
class SensorFault:
    """A labelled sensor fault on one channel, active for ``onset_s <= t < end_s``.

    ``effect`` is one of the effect classes above (its kind is ``effect.kind``).
    """

    effect: Any
    channel: int
    onset_s: float
    end_s: float = float("inf")

    def __post_init__(self):
        if type(self.effect) not in SENSOR_EFFECTS.values():
            raise ValueError(f"effect must be a registered sensor effect, got {self.effect!r}")
        if not self.end_s > self.onset_s:
            raise ValueError(f"end_s must be > onset_s, got onset_s={self.onset_s}, end_s={self.end_s}")

    @property
    def kind(self) -> str:
        return self.effect.kind

    @property
    def analogue(self) -> bool:
        """True for faults acting before the ADC (bias, gain, drift, spikes)."""
        return self.effect.analogue

    @classmethod
    def of_scenario(cls, kind: str, params: SensorFaultParams, channel: int) -> "SensorFault":
        """The sensor fault of a scenario of sensor kind ``kind`` on channel ``channel``."""
        return cls(SENSOR_EFFECTS[kind].from_params(params), channel, params.onset_s)


def apply_faults(y: np.ndarray, t_s: np.ndarray, faults: Sequence[SensorFault], rng: np.random.Generator,
                 sensor_ids: Sequence[str] | None = None) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """Apply sensor faults to signals (n_channels, n_samples); returns (new array, labels).

    Faults apply in the order given. Each label is a dict with ``kind``, ``channel``,
    ``sensor_id``, ``onset_s``, ``end_s``, the fault's parameters and what its effect
    records (``stuck_value``; for spikes ``spike_times_s``, the drawn arrival times).
    """
    out = np.array(y, dtype=np.float64, copy=True)
    t = np.asarray(t_s, dtype=np.float64)
    if out.ndim != 2 or t.shape != (out.shape[1],):
        raise ValueError(f"y must be (n_channels, n) with t_s (n,), got {out.shape} and {t.shape}")
    labels = []
    for fault in faults:
        if not 0 <= fault.channel < out.shape[0]:
            raise ValueError(f"fault channel must be in [0, {out.shape[0]}), got {fault.channel}")
        active = (t >= fault.onset_s) & (t < fault.end_s)
        label = {"kind": fault.kind, "channel": fault.channel, "onset_s": fault.onset_s, "end_s": fault.end_s}
        label["sensor_id"] = None if sensor_ids is None else sensor_ids[fault.channel]
        label.update(fault.effect.params())
        label.update(fault.effect.apply(out[fault.channel], t, active, fault.onset_s, rng))
        labels.append(label)
    return out, labels


def sensor_faults_for(scenario, sensor_ids: Sequence[str]) -> list[SensorFault]:
    """The :class:`SensorFault` of a sensor-fault scenario (channel: the index of its
    sensor in ``sensor_ids``); empty for other scenarios and for a sensor not among
    ``sensor_ids`` (a sensor of another sample rate's table)."""
    if scenario.category != "sensor":
        return []
    ids = list(sensor_ids)
    sid = scenario.params.sensor_id
    if sid not in ids:
        return []
    return [SensorFault.of_scenario(scenario.fault_kind, scenario.params, ids.index(sid))]

