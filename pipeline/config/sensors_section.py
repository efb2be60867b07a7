"""Config section `[sensors]`: candidate sensors, sensor chain overrides, fault scenarios.

Sensor-chain defaults (noise, ADC, sample rate) come from
:func:`pipeline.sensors.models.default_spec` (sources stated there); a value here left
at ``none`` keeps that default, a number overrides it for every sensor of the kind.
Fault scenarios are an array of tables::

    [[sensors.faults]]
    kind = "pad_deterioration"      # see FAULT_SCENARIO_KINDS
    location_m = 0.3                # along the track, from the FE region's centre
    severities = [0.5, 0.8]         # one scenario per severity
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pipeline.config.fields import ConfigError, field

__all__ = ["FaultScenarioConfig", "SensorsConfig", "FAULT_SCENARIO_KINDS"]

#: Structural, vehicle-side and sensor fault kinds a scenario may name.
FAULT_SCENARIO_KINDS = (
    "switch_rail_crack", "pad_deterioration", "voided_sleeper", "loose_fastening",
    "wheel_flat",
    "bias", "gain", "drift", "stuck", "dropout", "spikes",
)


@dataclass(frozen=True)
class FaultScenarioConfig:
    """One fault kind at one place, at one or several severities (one scenario each).

    Meaning of ``severity`` per kind (dimensionless unless stated): switch_rail_crack:
    fraction of bending stiffness lost over ``size_m``; pad_deterioration: fraction of
    pad stiffness lost; voided_sleeper: fraction of ballast stiffness lost (1 = hanging);
    loose_fastening: fraction of fastening restraint lost; wheel_flat: flat length (m);
    bias: offset (measurand units); gain: factor - 1; drift: rate (unit/s); stuck,
    dropout: unused (any value); spikes: amplitude (measurand units).
    """

    kind: str = field("pad_deterioration", choices=FAULT_SCENARIO_KINDS, doc="fault kind")
    location_m: float = field(0.0, unit="m", ge=-100.0, le=100.0,
                              doc="position along the track from the FE region's centre")
    rail: int = field(0, ge=0, le=3, doc="rail index the fault is on (structural faults)")
    severities: list[float] = field(default_factory=lambda: (0.5,), ge=-1e3, le=1e3,
                                    doc="severities; one scenario per entry")
    onset_s: float = field(0.0, unit="s", ge=0.0, le=1e4,
                           doc="fault onset time (structural faults are present throughout)")
    size_m: float = field(0.05, unit="m", gt=0.0, le=2.0,
                          doc="length of the crack's stiffness-loss zone along the rail")
    depth_m: float = field(0.01, unit="m", ge=0.0, le=0.2, doc="crack depth from the head top")
    wheel: int = field(0, ge=0, le=31, doc="wheel index of a wheel flat")
    sensor_id: str = field("", doc="sensor id of a sensor fault ('' = first candidate)")
    rate_hz: float = field(5.0, unit="Hz", gt=0.0, le=1e4, doc="spike arrival rate (spikes)")

    def check(self, prefix: str) -> None:
        if not self.severities:
            raise ConfigError(f"{prefix}.severities", "must list at least one severity")
        if self.kind in ("switch_rail_crack", "pad_deterioration", "voided_sleeper",
                         "loose_fastening"):
            bad = [s for s in self.severities if not 0.0 <= s < 1.0]
            if bad:
                raise ConfigError(f"{prefix}.severities",
                                  f"must be in [0, 1) for {self.kind}, got {bad}")
        if self.kind == "wheel_flat":
            bad = [s for s in self.severities if not 0.0 < s <= 0.2]
            if bad:
                raise ConfigError(f"{prefix}.severities",
                                  f"wheel flat lengths must be in (0, 0.2] m, got {bad}")


def _default_faults() -> tuple[FaultScenarioConfig, ...]:
    return (
        FaultScenarioConfig(kind="pad_deterioration", location_m=0.0, severities=(0.7,)),
        FaultScenarioConfig(kind="voided_sleeper", location_m=0.0, severities=(0.9,)),
        FaultScenarioConfig(kind="loose_fastening", location_m=0.0, severities=(0.8,)),
        FaultScenarioConfig(kind="switch_rail_crack", location_m=0.3, severities=(0.3,)),
        FaultScenarioConfig(kind="wheel_flat", severities=(0.05,)),
        FaultScenarioConfig(kind="bias", severities=(20e-6,), onset_s=0.2),
    )


@dataclass(frozen=True)
class SensorsConfig:
    """Virtual sensors: candidate set, sensor chain settings and fault scenarios."""

    strain_sample_rate_hz: float = field(1000.0, unit="Hz", gt=10.0, le=100e3,
                                         doc="sample rate of strain gauges and shear bridges")
    accel_sample_rate_hz: float = field(5000.0, unit="Hz", gt=10.0, le=100e3,
                                        doc="sample rate of accelerometers")
    accelerometer_kind: str = field("accelerometer_iepe",
                                    choices=("accelerometer_iepe", "accelerometer_mems"),
                                    doc="accelerometer technology (sets noise, range, ADC)")
    strain_noise_asd_per_rthz: float | None = field(
        None, unit="1/sqrt(Hz)", gt=0.0, le=1e-3,
        doc="strain white-noise amplitude spectral density; none = sensor default")
    accel_noise_asd_mps2_per_rthz: float | None = field(
        None, unit="m/s^2/sqrt(Hz)", gt=0.0, le=10.0,
        doc="acceleration white-noise amplitude spectral density; none = sensor default")
    strain_full_scale: float | None = field(None, gt=0.0, le=0.1,
                                            doc="strain ADC range +-full scale; none = default")
    accel_full_scale_mps2: float | None = field(None, unit="m/s^2", gt=0.0, le=1e5,
                                                doc="acceleration ADC range; none = default")
    adc_bits: int | None = field(None, ge=8, le=32, doc="ADC resolution of every channel; none = default")
    noise_seed: int | None = field(None, ge=0, le=2 ** 32 - 1,
                                   doc="seed of the sensor noise; none = the sensors stage's own seed "
                                       "(derived from run.seed and the scenario)")
    gauge_length_m: float = field(0.006, unit="m", gt=0.0005, le=0.2,
                                  doc="active grid length of the strain gauges")
    candidate_spacing_m: float = field(0.3, unit="m", gt=0.01, le=5.0,
                                       doc="spacing of candidate cross-sections along the track")
    candidate_half_length_m: float = field(1.8, unit="m", gt=0.1, le=50.0,
                                           doc="candidates within this distance of the FE centre")
    shear_bridge_spacing_m: float = field(0.2, unit="m", gt=0.02, le=1.0,
                                          doc="distance between the two shear circuits of a "
                                              "wheel-load bridge in a crib")
    candidates_csv: Path | None = field(None, unit="path", must_exist=True,
                                        doc="user candidates CSV (columns of candidates.parquet)")
    generate_candidates: bool = field(True, doc="generate the standard candidate set")
    include_healthy: bool = field(True, doc="add the healthy (fault-free) scenario")
    faults: list[FaultScenarioConfig] = field(default_factory=_default_faults,
                                              doc="fault scenarios")
    signal_dtype: str = field("float32", choices=("float32", "float64"),
                              doc="storage type of the signal columns")
    preview_rate_hz: float = field(50.0, unit="Hz", ge=0.0, le=1000.0,
                                   doc="rate of the MCAP /preview samples (0 = none)")
    mcap_block_s: float = field(0.1, unit="s", gt=0.001, le=10.0,
                                doc="duration of one MCAP /sensors block message")
    write_mcap: bool = field(True, doc="write logs/<scenario>.mcap per scenario")
    write_figures: bool = field(True, doc="draw figures/sensor_candidates.png and sensor_signals.png "
                                          "(about 0.6 s; sweeps turn it off)")
    fe_wheelsets: int = field(2, ge=1, le=16,
                              doc="wheelsets (both wheels each) of the MBS passage run over the FE "
                                  "model, the first to reach it")
    fe_method: str = field("modal", choices=("newmark", "modal"),
                           doc="FE passage integrator of the sensor responses: 'modal' (the FE "
                               "stage's modes to 3 kHz with static correction; faults by Ritz "
                               "enrichment, ~25x faster on the default model, scripts/bench_sensors.py) "
                               "or 'newmark' (direct, on the factorised effective matrix)")
    beam_time_step_s: float = field(2e-4, unit="s", gt=1e-6, le=1e-2,
                                    doc="time step of the beam-track stand-in (only without the FE stage)")
    beam_elements_per_bay: int = field(8, ge=2, le=48,
                                       doc="rail elements per bay of the beam-track stand-in")
    n_axles: int = field(2, ge=1, le=16,
                         doc="axles of the beam stand-in's synthetic passage (only without the FE stage)")

    def check(self, prefix: str) -> None:
        if not (self.generate_candidates or self.candidates_csv is not None):
            raise ConfigError(f"{prefix}.generate_candidates",
                              "no candidates: set generate_candidates or candidates_csv")
        if not (self.include_healthy or self.faults):
            raise ConfigError(f"{prefix}.faults", "no scenarios: add faults or include_healthy")
