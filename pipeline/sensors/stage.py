"""The sensors stage: responses at candidates -> sensor chain -> Parquet signals and MCAP logs.

Responses come from a :class:`~pipeline.sensors.provider.ResponseProvider`:

* with the FE stage's result (``inputs.upstream["fe"]``, the calibrated
  :class:`~pipeline.fe.track_model.TrackFEModel`): :class:`~pipeline.sensors.fe_provider.FEResponseProvider`,
  driven by the MBS stage's wheel-rail forces and wheelset motion
  (``inputs.upstream["mbs"]``; without it the FE stage's own leading-wheel input);
  structural faults by re-analysis reusing the healthy factorisations, the wheel flat as
  a geometric input of its wheel's passage;
* without the FE stage (a stage function called on its own, e.g. in tests or scripts):
  the beam-track stand-in :mod:`pipeline.sensors.beam_stand_in`, recorded as
  ``response_model = "beam_track"`` in the value and the metrics. In ``snc run`` the
  registry declares ``fe`` upstream, so the runner always hands the FE result over.

Streaming outputs (signal partitions, MCAP logs) go to ``inputs.output_dir`` (inside the
runner's atomic cache entry); the stage refuses to run without it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

# re-exports: the stage module's public names before the split into modules
from pipeline.sensors.beam_stand_in import (BeamTrackResponse, beam_setup, beam_track_model,  # noqa: F401
                                            scenario_provider, section_shear_table)
from pipeline.sensors.dataset import (SignalGroup, candidate_measurands, features_table,  # noqa: F401
                                      noise_std, passage_events, scenario_signals, sensor_specs,
                                      table_root, write_scenario, write_sensor_dataset)
from pipeline.sensors.figures import example_ids, plot_candidates, plot_example_signals  # noqa: F401
from pipeline.sensors.provider import ResponseProvider, WheelRailInput, synthetic_passage  # noqa: F401

__all__ = [
    "ResponseProvider", "WheelRailInput", "synthetic_passage", "BeamTrackResponse",
    "beam_track_model", "section_shear_table", "sensor_specs", "candidate_measurands",
    "SignalGroup", "scenario_signals", "table_root", "write_scenario", "passage_events",
    "features_table", "write_sensor_dataset", "stage_candidates", "beam_setup",
    "scenario_provider", "plot_candidates", "plot_example_signals", "sensors_stage",
    "SENSORS_STAGE",
]

#: Candidates keep this far from the FE region's ends (m): gauges, shear-bridge circuits
#: (+-0.1 m) and the wheels' passage margin (0.15 m) fit inside.
FE_END_CLEARANCE_M = 0.4


def _rails(config, fe_model=None) -> list:
    """The two instrumented rails: nominal centre lines, or the FE model's (in the switch
    panel the FE stock rail lies towards the field by the switch rail's head width)."""
    from pipeline.sensors.candidates import RailGeometry
    from pipeline.track.section import rail_section

    sec = rail_section(config.track.rail)
    half = config.track.gauge_m / 2 + sec.head_width_m / 2
    y = (half, -half) if fe_model is None else tuple(float(v) for v in np.asarray(fe_model.rail_y_m)[:2])
    return [RailGeometry(0, "stock", y[0], sec), RailGeometry(1, "stock", y[1], sec)]


def stage_candidates(config, section, sleeper_x_m, centre_x_m: float, half_length_m: float | None = None,
                     x_range_m: tuple[float, float] | None = None, fe_model=None) -> pd.DataFrame:
    """Generated and/or user candidates of the ``[sensors]`` section, validated.

    ``half_length_m`` (default ``section.candidate_half_length_m``) bounds the generated
    set; ``x_range_m`` (the FE region) bounds user candidates. With an FE model that has
    the planed switch rail, candidates on the switch rail are generated too
    (:func:`pipeline.sensors.candidates.switch_rail_candidates`, rail_label "switch").
    """
    from pipeline.sensors.candidates import generate_candidates, load_candidates_csv

    half = section.candidate_half_length_m if half_length_m is None else half_length_m
    frames = []
    if section.generate_candidates:
        frames.append(generate_candidates(_rails(config, fe_model), sleeper_x_m, centre_x_m, half,
                                          section.candidate_spacing_m, section.gauge_length_m,
                                          section.shear_bridge_spacing_m,
                                          baseplate_length_m=config.track.baseplate.length_m,
                                          fe_model=fe_model))
    if section.candidates_csv is not None:
        frames.append(load_candidates_csv(section.candidates_csv, n_rails=2, x_range_m=x_range_m))
    frame = pd.concat(frames, ignore_index=True)
    if frame["sensor_id"].duplicated().any():
        raise ValueError(f"sensors.candidates_csv: sensor ids clash with generated ones: "
                         f"{sorted(frame.sensor_id[frame.sensor_id.duplicated()])[:5]}")
    return frame


def _fe_context(cfg, section, fe, mbs, layout):
    """(provider, make, centre, sleepers, candidate half length, x range, wheels_for)."""
    from pipeline.sensors.fe_provider import fe_scenario_provider, fe_setup

    model = fe.model
    centre = float(getattr(fe, "centre_x_m", model.centre_x_m))
    from pipeline.runner import memo

    # a sweep worker (memo enabled) builds the provider and its healthy passages once per
    # upstream objects (themselves memoised by cache entry); the memo holds the objects
    # in the key's tuple alive, so their ids cannot be reused while the entry lives
    dt = float(cfg.fe.passage_time_step_s)
    key = ("sensors.fe_provider", id(fe), id(mbs), id(layout), section.fe_wheelsets, section.fe_method, dt)
    _, provider = memo.get_or_make(key, lambda: ((fe, mbs, layout), fe_setup(
        cfg, fe, mbs, layout, n_wheelsets=section.fe_wheelsets, method=section.fe_method)))
    xs = model.rail_station_x_m[0]
    room = min(centre - xs[0], xs[-1] - centre) - FE_END_CLEARANCE_M
    if not room > 0:
        raise ValueError(f"FE region [{xs[0]:.2f}, {xs[-1]:.2f}] m leaves no room for candidates around {centre:.2f} m")
    half = min(section.candidate_half_length_m, room)
    x_range = (float(xs[0] + FE_END_CLEARANCE_M), float(xs[-1] - FE_END_CLEARANCE_M))
    return (provider, fe_scenario_provider(provider), centre, np.asarray(model.sleeper_x_m), half, x_range,
            lambda sc: provider.wheels_loads)


def sensors_stage(inputs):
    """Stage 3: candidates, labelled scenarios, virtual signals (Parquet, MCAP), figures.

    Reads ``inputs.config.sensors``; ``inputs.upstream``: "fe" (FE model; see the module
    docstring for the beam stand-in without it), "mbs" (wheel-rail forces and wheelset
    motion), "track" (layout: route x of the MBS arc lengths, sleepers). Writes
    ``sensors/signals*/scenario=<id>/part-0.parquet`` and ``logs/<id>.mcap`` into
    ``inputs.output_dir``; returns the candidates, labels and features tables, the
    figures, and the value for the placement stage.
    """
    from pipeline.config.fields import to_dict
    from pipeline.runner.stage import StageResult
    from pipeline.sensors.scenarios import build_scenarios, labels_table

    out_dir = getattr(inputs, "output_dir", None)
    if out_dir is None:
        raise ValueError("sensors stage: inputs.output_dir is required (signal partitions and MCAP logs "
                         "are streamed there; the runner provides it)")
    cfg = inputs.config
    section = cfg.sensors
    layout = inputs.upstream.get("track")
    fe, mbs = inputs.upstream.get("fe"), inputs.upstream.get("mbs")
    if fe is not None:
        provider, make, centre, sleeper_x, half, x_range, wheels_for = _fe_context(cfg, section, fe, mbs, layout)
        response_model = "fe" + ("+mbs" if mbs is not None and layout is not None else "")
    else:
        centre = cfg.fe.centre_x_m if cfg.fe.centre_x_m is not None else (
            0.5 * layout.heel_x_m if layout is not None else 0.0)
        layout_x = None if layout is None else layout.sleepers.x_m.to_numpy()
        track, supports, provider, _ = beam_setup(cfg, section, centre, layout_x)
        make = scenario_provider(provider, supports, cfg.scenario.speed_mps)
        sleeper_x, half, x_range, wheels_for = track.sleeper_x_m, None, None, None
        response_model = "beam_track"
    candidates = stage_candidates(cfg, section, sleeper_x, centre, half, x_range,
                                  fe_model=None if fe is None else fe.model)
    examples = example_ids(candidates, centre)
    scenarios = build_scenarios(section, centre, candidates.sensor_id.tolist(),
                                default_sensor_id=examples[0] if examples else None)
    noise_seed = inputs.seed if section.noise_seed is None else section.noise_seed
    res = write_sensor_dataset(out_dir, candidates, scenarios, make, section=section, seed=noise_seed,
                               wheels_for=wheels_for, x_ref_m=centre, config=to_dict(cfg),
                               run={"scenario_id": inputs.scenario_id, "response_model": response_model})
    labels = labels_table(scenarios)
    features = features_table(scenarios, res["features"], candidates.sensor_id)
    tables = {"sensors/candidates.parquet": candidates, "sensors/labels.parquet": labels,
              "sensors/features.parquet": features}
    shown = {s.scenario_id: res["groups"][s.scenario_id] for s in scenarios[:4]}
    figures = {"figures/sensor_candidates.png": plot_candidates(candidates, sleeper_x),
               "figures/sensor_signals.png": plot_example_signals(shown, examples)} if section.write_figures else {}
    value = {"candidates": candidates, "labels": labels, "features": features,
             "noise_std": noise_std(candidates, sensor_specs(section), section.accelerometer_kind),
             "centre_x_m": centre, "response_model": response_model}
    metrics = {"n_candidates": int(len(candidates)), "n_scenarios": len(scenarios),
               "response_model": response_model, "mcap_written": bool(section.write_mcap)}
    if fe is not None:
        metrics.update(n_fe_wheels=len(provider.wheels), record_s=float(provider.time_s[-1] - provider.time_s[0]),
                       max_point_snap_m=float(provider.max_snap_used_m))
    return StageResult(tables=tables, figures=figures, value=value, metrics=metrics)


def draws_noise(config) -> bool:
    """Whether the sensors stage draws its noise (and every other random sensor effect)
    from the stage seed: unless ``sensors.noise_seed`` pins it."""
    return config.sensors.noise_seed is None


def _sensors_stage_def():
    from pipeline.runner.stage import Stage

    return Stage(name="sensors", func=sensors_stage,
                 config_sections=("track", "turnout", "scenario", "fe", "sensors"),
                 upstream=("track", "mbs", "fe"), uses_seed=draws_noise,
                 description="virtual sensors on the FE model driven by the MBS passage: candidates, "
                             "fault scenarios, signals (Parquet, MCAP)")


def __getattr__(name):
    if name == "SENSORS_STAGE":
        return _sensors_stage_def()
    raise AttributeError(name)
