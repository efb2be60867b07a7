"""One passage of a traffic population: a short MBS passage and its features on the shared FE model.

A population passage is the base scenario's passage with the passage's own operating
condition (:class:`PassageDraw`: axle load, speed, friction, wheel hollow depth,
irregularity realisation), run over the FE model of the base scenario (its region is
centred on the base scenario's hotspot: the population pins the region, so no passage
rebuilds the model).

Only the FE window matters, so the MBS passage is cut short (:func:`window_end_s`): it
starts where the full passage starts (the vehicle in static equilibrium on plain track,
its leading wheelset ``mbs.passage._MARGIN_M`` = 1 m before the switch toe) and ends once
the last of the FE passage's wheelsets has left the FE region plus
:data:`END_MARGIN_M`. The integration is the full passage's up to that time (same fixed
step, same start, the same contact tables: :func:`contact_tables_for`), so the wheel
loads in the FE window are the full passage's; the population's validation test compares
them with the mbs stage's (tests/population/test_population.py).

Features of a passage (:func:`passage_features`): per candidate, the peak-to-peak of its
noise-free signal at the sensor's rate (the sensors stage's placement feature); for a
sleeper-top accelerometer, with ``population.bearer_highpass_hz`` > 0, the peak-to-peak
of the bearer displacement double-integrated from its acceleration (MEMS bearer
monitoring, pipeline.sensors.bearer: the indicator of voided and hanging sleepers), or on
a bearer of the crossing transition in a region at the crossing the crossing condition
indicator (:func:`crossing_indicator_candidates`, pipeline.sensors.crossing_indicator), for the
healthy track and for each fault condition assigned to the passage, re-analysed on the
same wheel loads (pipeline.faults.inject.faulted_provider).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline.faults.inject import faulted_provider
from pipeline.fe.provider import fe_setup
from pipeline.mbs.damage import damage_along_track
from pipeline.mbs.passage import passage_extent, passage_segments, simulate_passage, step_end_times_s
from pipeline.mbs.plausibility import check_passage, derailment_shift_m
from pipeline.mbs.stage import MBSResult, vehicle_data
from pipeline.mbs.wheel_rail import build_contact_tables, build_kp_track
from pipeline.population.units import bearer_candidates, transition_bearer_candidates
from pipeline.population.wheels import wheel_profile
from pipeline.sensors.bearer import bearer_displacement_ptp, bearer_displacement_noise_std
from pipeline.sensors.candidates import spec_kind
from pipeline.sensors.crossing_indicator import crossing_indicator, crossing_indicator_noise_std
from pipeline.sensors.dataset import candidate_measurands, noise_std, sensor_specs
from pipeline.sensors.models import resample

__all__ = ["PassageDraw", "passage_config", "window_end_s", "population_mbs", "passage_features",
           "END_MARGIN_M", "contact_tables_for", "feature_noise_std", "crossing_indicator_candidates"]

#: Distance (m) the last FE wheelset runs past the FE region's end before the MBS stops.
END_MARGIN_M = 1.0
#: Record length (s) of the bearer displacement's noise integral: the FE window of the
#: default population (12 bays and 2 wheelsets at 8-13 m/s: 0.8-1.2 s).
BEARER_NOISE_RECORD_S = 1.0
#: Process-local contact tables per wheel hollow depth (m): building them costs ~1 s per
#: switch station (pipeline.mbs.wheel_rail.build_contact_tables), and a population has
#: two or three wheel states.
_TABLES: dict = {}


@dataclass(frozen=True)
class PassageDraw:
    """The operating condition of one population passage (SI units).

    index: passage number in the population; vehicle: preset name; axle_load_N: static
    axle load (N); speed_mps: speed (m/s); friction: wheel-rail friction coefficient (-);
    hollow_depth_m: wheel hollow depth (m, 0 = S1002 new); irregularity_seed: seed of
    the track irregularity realisation (used when the population has a spectrum).
    """

    index: int
    vehicle: str
    axle_load_N: float
    speed_mps: float
    friction: float
    hollow_depth_m: float
    irregularity_seed: int

    def to_dict(self) -> dict:
        """The draw as JSON values."""
        return dataclasses.asdict(self)


def passage_config(config, draw: PassageDraw, irregularity: str):
    """The base config with the passage's operating condition (vehicle preset and axle
    load, speed, friction, irregularity spectrum and realisation seed)."""
    sc = dataclasses.replace(config.scenario, speed_mps=float(draw.speed_mps), friction=float(draw.friction),
                             irregularity=irregularity, irregularity_seed=int(draw.irregularity_seed))
    veh = dataclasses.replace(config.vehicle, preset=draw.vehicle, axle_load_N=float(draw.axle_load_N))
    return dataclasses.replace(config, scenario=sc, vehicle=veh)


def window_end_s(config, layout, vehicle, fe_x_max_m: float, n_wheelsets: int) -> float:
    """Time (s) at which the MBS passage may stop: the ``n_wheelsets``-th wheelset of the
    vehicle (the last the FE passage uses) has run :data:`END_MARGIN_M` past the FE
    region's end ``fe_x_max_m`` (m along the route; the diverging route's x and arc
    length differ by < 1 mm over the switch panel, well inside the margin).

    Facing moves only (the population's base scenario; a trailing move reaches the region
    with the other bogie first).
    """
    sc = config.scenario
    if sc.move != "facing":
        raise ValueError(f"population: scenario.move must be 'facing' (the short MBS passage), got {sc.move!r}")
    g = vehicle.geometry
    half = g.bogie_semi_spacing_m + g.semi_wheelbase_m
    s0, _, _ = passage_extent(layout, sc.route, sc.move, half)
    # wheelsets of the leading bogie: at +half and +half - 2 a from the vehicle centre
    behind = 0.0 if n_wheelsets <= 1 else 2.0 * g.semi_wheelbase_m
    if n_wheelsets > 2:
        behind = 2.0 * g.bogie_semi_spacing_m + 2.0 * g.semi_wheelbase_m
    travel = fe_x_max_m + END_MARGIN_M - (s0 + half - behind)
    # stop on a step of the full passage (its own segments and steps,
    # pipeline.mbs.passage.passage_segments), so that the short integration takes exactly
    # the full one's first steps
    segments, _, _ = passage_segments(config, layout, vehicle, config.mbs.time_step_s,
                                      config.mbs.crossing_step_s())
    times = step_end_times_s(segments)
    k = int(np.searchsorted(times, travel / sc.speed_mps - 1e-12))
    return float(times[min(k, len(times) - 1)])


def reaches_crossing(config, layout, vehicle, t_end_s: float) -> bool:
    """Whether a passage of ``t_end_s`` s reaches the crossing panel (1 m margin): the
    leading axle's last route position in a facing move; a trailing move starts beyond it."""
    sc = config.scenario
    if sc.move != "facing" or getattr(layout, "crossing", None) is None:
        return True
    g = vehicle.geometry
    half = g.bogie_semi_spacing_m + g.semi_wheelbase_m
    s0, _, _ = passage_extent(layout, sc.route, sc.move, half)
    r = layout.routes[layout.routes.route == sc.route]
    x_start = layout.crossing_nose_x_m - layout.crossing_panel_length_m / 2
    s_start = float(np.interp(x_start, r.x_m, r.s_m))
    return s0 + half + sc.speed_mps * t_end_s >= s_start - 1.0


def contact_tables_for(config, layout, hollow_depth_m: float, with_crossing: bool = True):
    """Contact tables of the route for the wheel of a hollow depth (m) and the law of
    ``mbs.contact_law``, as the mbs stage's passage builds them, once per process.

    Kik-Piotrowski: the KPTrack of the whole layout, crossing included, whatever
    ``with_crossing`` says: with a crossing, the track's wheel is continued up its inner
    face for the check rail (pipeline.mbs.wheel_rail.build_kp_track), which shifts the
    wheel's sampling grid everywhere, so a track without the crossing gives forces that
    differ from the full passage's from the first step (measured on the default passage:
    max |dQ| 12.6 N in the FE window, 0 N with the crossing kept); keeping it costs
    ~0.01 s a wheel (0.35 s on a process's first track).

    Multi-Hertz: without the crossing's stations if ``with_crossing`` is False (a
    passage that stops before the crossing: the closure stations equal the plain table,
    so the forces before it are the same); those stations cost ~1 s each
    (pipeline.mbs.wheel_rail.build_contact_tables).
    """
    law = config.mbs.contact_law
    kp = law == "kik_piotrowski"
    if not with_crossing and not kp and getattr(layout, "crossing", None) is not None:
        layout = dataclasses.replace(layout, crossing=None)
    whole = with_crossing or kp
    key = (round(float(hollow_depth_m), 9), config.scenario.route, law, id(layout) if whole else
           ("no crossing", id(getattr(layout, "routes", None))))
    if key not in _TABLES:
        wheel = wheel_profile(hollow_depth_m)
        if kp:     # the law of mbs.contact_law, as the mbs stage's passage
            tables = build_kp_track(wheel, layout, config.scenario.route)
        else:
            tables = build_contact_tables(wheel, layout, config.scenario.route,
                                          young_Pa=config.track.rail_material.young_Pa,
                                          poisson=config.track.rail_material.poisson)
        _TABLES[key] = (layout, tables)
    return _TABLES[key][1]


def population_mbs(config, layout, draw: PassageDraw, irregularity: str, fe_x_max_m: float,
                   n_wheelsets: int, t_end_s: float | None = None) -> tuple[MBSResult, dict]:
    """The MBS passage of one draw, cut after the FE window (``t_end_s`` overrides).

    Returns the :class:`~pipeline.mbs.stage.MBSResult` the FE provider reads (damage of
    the short passage, no hotspots or receptance) and timings (s). Raises
    :class:`pipeline.mbs.plausibility.ImplausiblePassage` for a derailed passage.
    """
    cfg = passage_config(config, draw, irregularity)
    vehicle = vehicle_data(cfg)
    t_end = window_end_s(cfg, layout, vehicle, fe_x_max_m, n_wheelsets) if t_end_s is None else t_end_s
    t0 = time.perf_counter()
    tables = contact_tables_for(cfg, layout, draw.hollow_depth_m,
                                with_crossing=reaches_crossing(cfg, layout, vehicle, t_end))
    t1 = time.perf_counter()
    seeded = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, seed=int(draw.irregularity_seed)))
    mc = cfg.mbs
    passage = simulate_passage(seeded, layout, vehicle, tables, t_step_s=mc.time_step_s,
                               crossing_time_step_s=mc.crossing_step_s(), record_every=mc.record_every, elements_per_bay=mc.elements_per_bay,
                               t_end_s=t_end)
    tc = cfg.track
    check_passage(passage.wheelsets, passage.wheel_rail, passage.static_wheel_loads_N, passage.energy,
                  shift_limit_m=derailment_shift_m(tc.rail, tc.inclination, tc.gauge_m, cfg.vehicle.flange_back_m))
    empty = pd.DataFrame()
    result = MBSResult(cfg.scenario.route, cfg.scenario.move, cfg.scenario.speed_mps, passage.wheel_rail,
                       passage.wheelsets, damage_along_track(passage.wheel_rail, bin_m=mc.damage_bin_m),
                       empty, empty, passage.static_wheel_loads_N, {}, vehicle=vehicle,
                       track_omega_ref_rad_per_s={})
    return result, {"contact_tables_s": t1 - t0, "mbs_s": time.perf_counter() - t1, "t_end_s": t_end}


def crossing_indicator_candidates(population_section, model, layout, candidates: pd.DataFrame) -> np.ndarray:
    """Mask of the candidates whose population feature is the crossing condition indicator:
    the sleeper-top accelerometers on the bearers of the crossing transition
    (pipeline.population.units.transition_bearer_candidates; the transition is the
    layout's :attr:`~pipeline.track.crossing.CrossingGeometry.transition_s_m` from the
    crossing nose's x), when the FE region is at the crossing (its switch-rail slot holds
    the nose, pipeline.fe.crossing_fe) and ``crossing_indicator_wavelengths_m`` is set."""
    none = np.zeros(len(candidates), bool)
    crossing = getattr(layout, "crossing", None)
    if (not list(population_section.crossing_indicator_wavelengths_m) or crossing is None
            or (getattr(model, "switch_rail", None) or {}).get("kind") != "crossing"):
        return none
    s0, s1 = crossing.transition_s_m
    x0 = float(layout.crossing_nose_x_m)
    return transition_bearer_candidates(candidates, model.sleeper_x_m, (x0 + s0, x0 + s1))


def feature_noise_std(candidates: pd.DataFrame, sensors_section, bearer_highpass_hz: float,
                      indicator=None, population_section=None) -> np.ndarray:
    """Noise standard deviation of each candidate's population feature, its unit: the
    white noise at the sensor's rate (pipeline.sensors.dataset.noise_std), and for a
    bearer displacement the noise through the integration chain
    (pipeline.sensors.bearer.bearer_displacement_noise_std, the 1/f part included, over
    a record of BEARER_NOISE_RECORD_S: slower noise is an offset of the record, which the
    peak-to-peak does not see); for the crossing indicator (the mask ``indicator``) the
    indicator of the noise alone at the population's highest speed
    (``population_section.speed_max_mps``: the widest band,
    pipeline.sensors.crossing_indicator.crossing_indicator_noise_std), which bounds its
    scatter."""
    specs = sensor_specs(sensors_section)
    noise = noise_std(candidates, specs, sensors_section.accelerometer_kind)
    bearer = bearer_candidates(candidates, bearer_highpass_hz, indicator)
    spec = specs[spec_kind("accelerometer", sensors_section.accelerometer_kind)]
    if bearer.any():
        noise = noise.copy()
        noise[bearer] = bearer_displacement_noise_std(spec.noise_white_psd, spec.noise_corner_hz,
                                                      spec.sample_rate_hz, BEARER_NOISE_RECORD_S,
                                                      bearer_highpass_hz)
    if indicator is not None and np.any(indicator):
        if population_section is None:
            raise ValueError("feature_noise_std: the crossing indicator's noise needs the population section")
        noise = noise.copy()
        noise[np.asarray(indicator, bool)] = crossing_indicator_noise_std(
            spec.noise_white_psd, spec.noise_corner_hz, spec.sample_rate_hz,
            float(population_section.speed_max_mps), population_section.crossing_indicator_wavelengths_m)
    return noise


def _features(provider, candidates: pd.DataFrame, specs: dict, accelerometer_kind: str,
              bearer_highpass_hz: float = 0.0, indicator=None, speed_mps: float = 0.0,
              wavelengths_m=()) -> np.ndarray:
    """Peak-to-peak of each candidate's noise-free signal resampled to its sensor rate;
    of the bearer displacement for the sleeper-top accelerometers (:func:`bearer_candidates`);
    the crossing indicator at ``speed_mps`` for the mask ``indicator``."""
    t, meas = candidate_measurands(provider, candidates, gauge_factor=specs["strain_gauge"].gauge_factor or 2.0)
    fs_in = 1.0 / float(t[1] - t[0])
    kinds = np.array([spec_kind(k, accelerometer_kind) for k in candidates["kind"]])
    ind = np.zeros(len(candidates), bool) if indicator is None else np.asarray(indicator, bool)
    bearer = bearer_candidates(candidates, bearer_highpass_hz, ind)
    out = np.zeros(len(candidates))
    for sk in sorted(set(kinds)):
        rows = np.flatnonzero(kinds == sk)
        spec = specs[sk]
        clean = resample(meas[rows], fs_in, spec.sample_rate_hz, spec.attenuation_db, spec.passband_frac)
        out[rows] = np.ptp(clean, axis=1)
        b = bearer[rows]
        if b.any():
            out[rows[b]] = bearer_displacement_ptp(clean[b], spec.sample_rate_hz, bearer_highpass_hz)
        c = ind[rows]
        if c.any():
            out[rows[c]] = crossing_indicator(clean[c], spec.sample_rate_hz, speed_mps, wavelengths_m)
    return out


def passage_features(config, fe, mbs: MBSResult, layout, candidates: pd.DataFrame, scenarios,
                     with_healthy: bool = True) -> dict:
    """Features of one passage: healthy (unless ``with_healthy`` is False) and with each of
    ``scenarios`` (fault conditions). A scenario's features do not depend on the others
    computed with it, so a passage's scenarios may be split over several calls.

    Returns {"healthy": (n_candidates,) or None, "faults": {scenario_id: (n_candidates,)},
    "wheel_Q_max_N": peak vertical load of each FE wheel in the window (N),
    "timings": {...} (s; the FE set-up counts to fe_healthy_s, or to fe_faults_s without
    the healthy features)}. Features in :func:`pipeline.population.units.feature_units`
    (strain, m/s^2; m for a bearer displacement).
    """
    section = config.sensors
    specs = sensor_specs(section)
    t0 = time.perf_counter()
    provider = fe_setup(config, fe, mbs, layout, n_wheelsets=section.fe_wheelsets, method=section.fe_method)
    pop = config.population
    f_hp = float(pop.bearer_highpass_hz)
    indicator = crossing_indicator_candidates(pop, fe.model, layout, candidates)
    kw = dict(indicator=indicator, speed_mps=float(mbs.speed_mps), wavelengths_m=pop.crossing_indicator_wavelengths_m)
    healthy = _features(provider, candidates, specs, section.accelerometer_kind, f_hp, **kw) if with_healthy else None
    t1 = time.perf_counter() if with_healthy else t0
    faults = {}
    for sc in scenarios:
        faults[sc.scenario_id] = _features(faulted_provider(provider, sc), candidates, specs,
                                           section.accelerometer_kind, f_hp, **kw)
    loads = provider.wheels_loads
    return {"healthy": healthy, "faults": faults,
            "wheel_Q_max_N": np.asarray(loads.Q_N).max(axis=1) if loads is not None else np.zeros(0),
            "timings": {"fe_healthy_s": t1 - t0, "fe_faults_s": time.perf_counter() - t1,
                        "n_faults": len(faults)}}
