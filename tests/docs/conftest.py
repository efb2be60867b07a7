"""A small run directory made by the runner in seconds, for the documentation tests.

The track and placement stages are the product's; the sensors stage is its own body
(:func:`pipeline.sensors.stage.sensors_from_context`) on the beam-track response context
(tests/support/beam_track.py: one axle, coarse elements) instead of the FE model, so the
run has every table, log and figure of the track, sensors and placement stages of a
default run, written by the same writers, without the minutes of the MBS and FE stages.
"""

from __future__ import annotations

import dataclasses

import pytest

from pipeline.config import load_config
from pipeline.config.sensors_section import FaultScenarioConfig, SensorsConfig
from pipeline.placement.stage import PLACEMENT_STAGE
from pipeline.runner import Stage, run_stages
from pipeline.sensors.stage import sensors_from_context
from pipeline.track.stage import TRACK_STAGE
from tests.support.beam_track import beam_context

#: Sensor faults on one strain gauge and one accelerometer of the small candidate set
#: (generated ids around x = 0: docs/sensor_ids.md), so that the labels carry a
#: measurand unit of each kind and a dropout leaves NaN in a signal table.
STRAIN_ID = "SG0_web_field_z_p00000"
ACCEL_ID = "AC0_sleeper_top_z_p00000"


def small_section() -> SensorsConfig:
    """The [sensors] section of the small run: few candidates, low rates, one fault of each
    category (and the sensor faults whose severity units differ)."""
    return SensorsConfig(
        candidate_half_length_m=0.6, candidate_spacing_m=0.6, strain_sample_rate_hz=500.0,
        accel_sample_rate_hz=2000.0,
        faults=(FaultScenarioConfig(kind="pad_deterioration", severities=(0.6,)),
                FaultScenarioConfig(kind="wheel_flat", severities=(0.04,)),
                FaultScenarioConfig(kind="bias", sensor_id=STRAIN_ID, severities=(2e-5,), onset_s=0.05),
                FaultScenarioConfig(kind="drift", sensor_id=ACCEL_ID, severities=(3.0,), onset_s=0.05),
                FaultScenarioConfig(kind="dropout", sensor_id=ACCEL_ID, onset_s=0.1)))


def _beam_sensors(inputs):
    """The sensors stage's body on the beam track (one axle, 0.5 ms steps, 4 elements a bay)."""
    ctx = beam_context(inputs.config, inputs.config.sensors, n_axles=1, time_step_s=5e-4, elements_per_bay=4)
    return sensors_from_context(inputs, ctx)


def small_stages() -> dict:
    """track (the product's), sensors (beam-backed), placement (the product's)."""
    sensors = Stage(name="sensors", func=_beam_sensors, config_sections=("track", "sensors"),
                    upstream=("track",), description="sensors stage body on the beam track (tests)")
    return {"track": TRACK_STAGE, "sensors": sensors, "placement": PLACEMENT_STAGE}


@pytest.fixture(scope="session")
def small_run(tmp_path_factory):
    """A run directory of the small stages (every table of track, sensors and placement)."""
    base = load_config()
    config = dataclasses.replace(base, sensors=small_section(),
                                 placement=dataclasses.replace(base.placement, k=4))
    run_dir = tmp_path_factory.mktemp("small") / "run"
    run_stages(config, small_stages(), run_dir, ["placement"])
    return run_dir
