"""One MBS passage of the vehicle through the turnout on the flexible track (exudyn).

`simulate_passage` builds the route's two-layer track model (pipeline.track.model),
the contact tables along the route, the vehicle (pipeline.mbs.vehicle_model) and the
vehicle-track coupling object (pipeline.mbs.track_coupling), solves the static
equilibrium on the flexible track, integrates the passage (generalized-alpha, sparse
solver) and evaluates the per-contact output on the recorded states.

Run extent. Facing: the leading axle starts 1 m before the toe (all axles on the
approach), the run ends when the last axle is 1 m past the crossing nose. Trailing:
the leading axle starts 1 m beyond the crossing panel, the run ends when the last
axle is 1 m past the toe. If the layout's approach or run-off is shorter than the
vehicle plus 3 m, the layout is rebuilt from the config with ``approach_length_m`` /
``run_off_length_m`` lengthened to that (plain line; the turnout itself is
unchanged) so that no axle runs in the track model's absorbing end layers.

Time steps. The passage runs at ``t_step_s`` and, while a wheelset is in the crossing
zone (`CROSSING_ZONE_M` about the theoretical nose point), at ``crossing_time_step_s``:
one generalized-alpha solver integrates the segments in turn (`solve_in_segments`).
The recorded history holds each state at its own time (the initial state, every n-th
step, the final state), so it stays continuous across the step changes.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import exudyn as exu
import numpy as np
import pandas as pd

from pipeline import progress
from pipeline.contact.profiles import s1002
from pipeline.mbs.irregularities import track_irregularity
from pipeline.mbs.track_coupling import NoWheelRailForces, attach_flexible_track, solve_static_sparse
from pipeline.mbs.vehicle_model import build_vehicle_model
from pipeline.mbs.wheel_rail import (ContactTables, KPContactLaw, KPTrack, RouteFrame,
                                     WheelRailContact, build_contact_tables, build_kp_track)
from pipeline.mbs.wheel_rail_compiled import CompiledKPWheelRail, CompiledTrackCoupling
from pipeline.track.model import route_track_model
from pipeline.track.turnout import build_turnout

__all__ = ["PassageResult", "simulate_passage", "passage_extent", "crossing_intervals_s",
           "step_segments", "segment_steps", "step_end_times_s", "passage_segments", "solve_in_segments",
           "wheelset_offsets_m", "CROSSING_ZONE_M"]

_MARGIN_M = 1.0
#: Smallest time step exudyn's adaptive stepping may reach, as a fraction of the step of
#: the stretch being integrated (t_step_s, or crossing_time_step_s in the crossing zone).
MAX_STEP_REDUCTION = 64
#: The crossing zone integrated at ``crossing_time_step_s``: route arc length from the
#: theoretical nose point (TNP), m. The wing-to-nose transfer and its P1 peak come 0.19-
#: 0.22 m past the TNP (scripts/figure_crossing_transfer.py); at 20-30 m/s the wheel then
#: leaves the rail and lands again on it up to 1.0 m past the TNP
#: (scripts/crossing_impact_study.py). 0.5 m before the TNP the wheel is still on the
#: wing rail's straight run-in, so the step changes where the contact is steady.
CROSSING_ZONE_M = (-0.5, 1.0)


@dataclass
class PassageResult:
    """Output of one passage.

    Attributes
    ----------
    wheel_rail : DataFrame, one row per wheel, contact slot and recorded step
    wheelsets : DataFrame, one row per wheelset and recorded step
    wheelset_states : dict of the law's inputs on the recorded steps (field comment)
    static_wheel_loads_N : (n_ws, 2) vertical wheel loads at static equilibrium
    energy : dict of energy-balance terms (J) of the track subsystem and the vehicle
    real_time_factor : simulated time / wall time of the integration
    timings_s : dict wall times (build, static, integration, callback, ...)
    info : dict (steps, layout extension, track DOFs, ...)
    """

    wheel_rail: pd.DataFrame
    wheelsets: pd.DataFrame
    static_wheel_loads_N: np.ndarray
    energy: dict
    real_time_factor: float
    timings_s: dict
    info: dict = field(default_factory=dict)
    #: the recorded wheelset states: time_s (nt,), coordinates and velocities of the
    #: wheelset nodes q, v (nt, n_ws, 6), rail displacement under each wheel rail_z_m,
    #: rail_y_m (nt, n_ws, 2) -- the inputs of the law on each recorded step
    wheelset_states: dict = field(default_factory=dict)


def _vehicle_half_length(vehicle) -> float:
    g = vehicle.geometry
    return g.bogie_semi_spacing_m + g.semi_wheelbase_m


def passage_extent(layout, route: str, move: str, half_length_m: float):
    """Route arc lengths of the vehicle centre at start and end, and the direction.

    Returns
    -------
    s_start_m, s_end_m : float
    direction : +1 (facing) or -1 (trailing)
    """
    if move not in ("facing", "trailing"):
        raise ValueError(f"move: must be 'facing' or 'trailing', got {move!r}")
    r = layout.routes[layout.routes.route == route]
    s_nose = float(np.interp(layout.crossing_nose_x_m, r.x_m, r.s_m))
    if move == "facing":
        return -_MARGIN_M - half_length_m, s_nose + _MARGIN_M + half_length_m, 1
    s_cross_end = float(np.interp(layout.crossing_nose_x_m + layout.crossing_panel_length_m / 2,
                                  r.x_m, r.s_m))
    return s_cross_end + _MARGIN_M + half_length_m, -_MARGIN_M - half_length_m, -1


def wheelset_offsets_m(vehicle) -> np.ndarray:
    """Longitudinal position of each wheelset ahead of the vehicle centre (m), leading
    first: bogie semi-spacing +- semi-wheelbase (pipeline.mbs.vehicle_model)."""
    g = vehicle.geometry
    b, a = g.bogie_semi_spacing_m, g.semi_wheelbase_m
    return np.array([b + a, b - a, -b + a, -b - a])


def crossing_intervals_s(layout, route: str, s_start_m: float, direction: int, speed_mps: float,
                         wheelset_offsets: np.ndarray, t_end_s: float, t_step_s: float,
                         zone_m: tuple = CROSSING_ZONE_M) -> list[tuple[float, float]]:
    """Time intervals (s) in which some wheelset is in the crossing zone.

    A wheelset ``i`` is at route arc length ``s_start_m + direction (offset_i + v t)``
    (the vehicle centre starts at ``s_start_m`` and runs at ``speed_mps``; the wheelsets'
    creep and yaw move them by millimetres, which the zone's margins cover). The zone is
    ``zone_m`` (m) from the layout's theoretical nose point on ``route``. Intervals are
    widened to whole multiples of ``t_step_s`` (so that the default-step stretches keep
    whole steps), clipped to [0, t_end_s] and merged where they touch. Empty without a
    crossing in the layout or when no wheelset reaches the zone in the run.
    """
    if getattr(layout, "crossing", None) is None:
        return []
    r = layout.routes[layout.routes.route == route]
    s_tnp = float(np.interp(layout.crossing_nose_x_m, r.x_m, r.s_m))
    lo, hi = s_tnp + zone_m[0], s_tnp + zone_m[1]
    out = []
    for x in np.asarray(wheelset_offsets, float):
        # travelled distance u at which the wheelset's s = s_start + direction (x + u) is lo / hi
        u = sorted((direction * (lo - s_start_m) - x, direction * (hi - s_start_m) - x))
        t0, t1 = u[0] / speed_mps, u[1] / speed_mps
        t0 = max(0.0, np.floor(t0 / t_step_s + 1e-9) * t_step_s)
        t1 = min(t_end_s, np.ceil(t1 / t_step_s - 1e-9) * t_step_s)
        if t1 > t0:
            out.append((float(t0), float(t1)))
    out.sort()
    merged = []
    for t0, t1 in out:
        if merged and t0 <= merged[-1][1] + 1e-12:
            merged[-1] = (merged[-1][0], max(merged[-1][1], t1))
        else:
            merged.append((t0, t1))
    return merged


def step_segments(t_end_s: float, t_step_s: float, crossing_time_step_s: float | None, intervals):
    """[(segment end time s, step s)] covering (0, t_end_s]: the crossing ``intervals``
    [(t0, t1)] (s, sorted, disjoint: `crossing_intervals_s`) at ``crossing_time_step_s``,
    the rest at ``t_step_s``; one segment when there is no crossing step or interval."""
    if crossing_time_step_s is None or crossing_time_step_s == t_step_s or not intervals:
        return [(t_end_s, t_step_s)]
    seg, t = [], 0.0
    for t0, t1 in intervals:
        if t0 > t + 1e-12:
            seg.append((t0, t_step_s))
        seg.append((t1, crossing_time_step_s))
        t = t1
    if t_end_s > t + 1e-12:
        seg.append((t_end_s, t_step_s))
    return seg


def segment_steps(segments):
    """(start s, end s, steps, step s) of each of ``segments`` [(end time s, step s)]: whole
    steps in each, its length over round(length / step) steps (as exudyn's own
    t_end / numberOfSteps for a single segment; `solve_in_segments` integrates them)."""
    out, t_prev = [], 0.0
    for t_seg, h in segments:
        n = max(1, int(round((t_seg - t_prev) / h)))
        out.append((t_prev, t_seg, n, (t_seg - t_prev) / n))
        t_prev = t_seg
    return out


def step_end_times_s(segments) -> np.ndarray:
    """Times (s) at the end of every step of ``segments`` (`segment_steps`), increasing."""
    return np.concatenate([t0 + h * np.arange(1, n + 1) for t0, _, n, h in segment_steps(segments)])


def passage_segments(config, layout, vehicle_data, t_step_s: float, crossing_time_step_s: float | None = None,
                     *, s_start_m: float | None = None, t_end_s: float | None = None):
    """The time steps `simulate_passage` takes with these arguments: ([(end time s, step
    s)] (`step_segments`), the crossing intervals (`crossing_intervals_s`), t_end_s): its
    start and end (`passage_extent` on the layout lengthened as it lengthens it), its
    wheelsets' crossing zone, its steps. A shorter passage from the same start stops on a
    step of the longer one when it ends on one of ``step_end_times_s`` (the population's
    short passages, pipeline.population.passage.window_end_s)."""
    config, layout, _, s0, direction, t_end_s = _passage_span(config, layout, vehicle_data, s_start_m, t_end_s)
    segments, intervals = _crossing_segments(config.scenario, layout, vehicle_data, s0, direction, t_end_s,
                                             t_step_s, crossing_time_step_s)
    return segments, intervals, t_end_s


def _passage_span(config, layout, vehicle_data, s_start_m, t_end_s):
    """(config, layout, extended, s0, direction, t_end_s) of a passage: the layout
    lengthened for the vehicle (`_extended_layout`), its start (``s_start_m`` or
    `passage_extent`'s), direction and end time (``t_end_s`` or the whole extent's)."""
    sc = config.scenario
    half = _vehicle_half_length(vehicle_data)
    config, layout, extended = _extended_layout(config, layout, 2 * half + 3.0)
    s0, s1, direction = passage_extent(layout, sc.route, sc.move, half)
    if s_start_m is not None:
        s0 = float(s_start_m)
    if t_end_s is None:
        t_end_s = abs(s1 - s0) / sc.speed_mps
    return config, layout, extended, s0, direction, t_end_s


def _crossing_segments(scenario, layout, vehicle_data, s0, direction, t_end_s, t_step_s, crossing_time_step_s):
    """(`step_segments`, `crossing_intervals_s`) of a passage from ``s0`` in ``direction``."""
    intervals = crossing_intervals_s(layout, scenario.route, s0, direction, scenario.speed_mps,
                                     wheelset_offsets_m(vehicle_data), t_end_s, t_step_s)
    return step_segments(t_end_s, t_step_s, crossing_time_step_s, intervals), intervals


def _extended_layout(config, layout, need_m: float):
    t = config.turnout
    approach = max(t.approach_length_m, need_m)
    run_off = max(t.run_off_length_m, need_m)
    if approach == t.approach_length_m and run_off == t.run_off_length_m and layout is not None:
        return config, layout, False
    cfg = dataclasses.replace(config, turnout=dataclasses.replace(
        t, approach_length_m=approach, run_off_length_m=run_off))
    return cfg, build_turnout(cfg), True


#: wheel-rail laws of `simulate_passage`
CONTACT_LAWS = ("kik_piotrowski", "multi_hertz")


def simulate_passage(config, layout, vehicle_data, contact_tables: ContactTables | KPTrack | None = None, *,
                     t_step_s: float = 1e-3, crossing_time_step_s: float | None = None,
                     record_every: int = 2, t_end_s: float | None = None,
                     s_start_m: float | None = None, irregularity=None,
                     elements_per_bay: int = 2, newton_tolerance_N: float = 10.0,
                     newton_relative_tolerance: float = 1e-6, modified_newton: bool = True,
                     jacobian_update_per_step: bool = False, newton_contractivity: float = 0.5,
                     compiled: bool = True, contact_law: str = "multi_hertz"):
    """Simulate one passage of ``vehicle_data`` over ``config.scenario``'s route and move.

    Parameters
    ----------
    config : Config
    layout : TurnoutLayout
        From ``build_turnout(config)``; extended if its plain ends are too short.
    vehicle_data : VehicleData
    contact_tables : ContactTables or KPTrack, optional
        The rails of the law: `ContactTables` for the multi-Hertz table law, `KPTrack` for
        the Kik-Piotrowski law (its type selects the law). Default: built for
        ``contact_law`` with S1002 on 60E1 1:40 and the switch slices.
    contact_law : {'multi_hertz', 'kik_piotrowski'}
        The wheel-rail law when ``contact_tables`` is None: the table-blended multi-Hertz
        law (`WheelRailContact`, the default) or the Kik-Piotrowski method on rail strips
        (:class:`pipeline.mbs.wheel_rail.KPContactLaw`, compiled; config
        ``mbs.contact_law``).
    t_step_s : float
        Time step (s).
    crossing_time_step_s : float, optional
        Time step (s) while a wheelset is in the crossing zone (`CROSSING_ZONE_M` from the
        theoretical nose point; intervals from `crossing_intervals_s`), at most
        ``t_step_s``; None: ``t_step_s`` throughout. The passage is integrated in
        segments by one exudyn solver (`exudyn.MainSolverImplicitSecondOrder`:
        ``SolveSteps`` per segment with its own step size), so the generalized-alpha
        state (positions, velocities, accelerations and the algorithmic accelerations)
        carries over from segment to segment unchanged: the same integrator as a
        single solve, only the step changes (with one step throughout the segments give
        the single solve's states to the last bit). The wing-to-nose transfer's P1 peak
        (~1 kHz) needs about 0.5 ms where the rest of the passage converges at 1 ms
        (config ``mbs.crossing_time_step_s``; scripts/mbs_time_step_study.py --t-end 2.8,
        its crossing table).
    record_every : int
        Record every n-th step.
    t_end_s : float, optional
        Shorter run (tests); default: the whole passage (module docstring).
    s_start_m : float, optional
        Start arc length of the vehicle centre (tests); default from `passage_extent`.
    irregularity : callable, optional
        ``f(s) -> (z (n, 2), y (n, 2))`` rail irregularities; default from
        ``config.scenario.irregularity`` (`pipeline.mbs.irregularities`), seeded by
        ``config.run.seed``.
    elements_per_bay : int
        Rail beam elements between sleepers.
    newton_tolerance_N, newton_relative_tolerance : float
        Newton tolerances of the time integration (absolute, N; relative).
    modified_newton, jacobian_update_per_step : bool
        exudyn's modified Newton: the Jacobian (and its sparse factorisation) is reused
        over iterations and, without the per-step update (the default), over steps, and
        recomputed only when an iteration contracts the residual by less than
        ``newton_contractivity``. Chosen by measurement with the compiled law
        (scripts/bench_mbs.py's docstring: the whole default passage takes 6.0
        iterations and 0.65 Jacobians a step; a Jacobian every step, every 2nd or 3rd
        step, full Newton and other contractivities cost 0.95-2.7 times as much: in
        flange contact the law changes within a step by more than a fresh Jacobian
        captures, and one Jacobian (sparse LU of the whole track) costs about ten
        iterations). Newton's absolute goal of 10 N on the residual norm is 1e-4 of a
        wheel load; 100 N and a relative goal of 1e-4 change peak Q by < 20 N and save
        < 10 % (measured with the numpy law).
    newton_contractivity : float
        exudyn's ``modifiedNewtonContractivity``.
    compiled : bool
        Evaluate the wheel-rail coupling with the compiled law
        (:mod:`pipeline.mbs.wheel_rail_compiled`, the default) or with its numpy
        reference (`TrackCoupling`'s user functions; same forces within 1e-9, ~50 x
        slower).

    Returns
    -------
    PassageResult
    """

    sc = config.scenario
    if not 0 < t_step_s <= 0.01:
        raise ValueError(f"t_step_s: must be in (0, 0.01] s, got {t_step_s!r}")
    if crossing_time_step_s is not None and not 0 < crossing_time_step_s <= t_step_s:
        raise ValueError(f"crossing_time_step_s: must be in (0, t_step_s = {t_step_s:g}] s or "
                         f"None, got {crossing_time_step_s!r}")
    if int(record_every) != record_every or record_every < 1:
        raise ValueError(f"record_every: must be an integer >= 1, got {record_every!r}")
    timings = {}
    t0 = time.perf_counter()
    config, layout, extended, s0, direction, t_end_s = _passage_span(config, layout, vehicle_data,
                                                                     s_start_m, t_end_s)
    if not t_end_s > 0:
        raise ValueError(f"t_end_s: must be > 0, got {t_end_s!r}")
    track = route_track_model(config, layout, sc.route, elements_per_bay=elements_per_bay)
    timings["track_model_s"] = time.perf_counter() - t0
    if contact_law not in CONTACT_LAWS:
        raise ValueError(f"contact_law: must be one of {CONTACT_LAWS}, got {contact_law!r}")
    if contact_tables is None:
        t1 = time.perf_counter()
        if contact_law == "kik_piotrowski":
            contact_tables = build_kp_track(s1002(), layout, sc.route)
        else:
            contact_tables = build_contact_tables(s1002(), layout, sc.route,
                                                  young_Pa=config.track.rail_material.young_Pa,
                                                  poisson=config.track.rail_material.poisson)
        timings["contact_tables_s"] = time.perf_counter() - t1
    r = layout.routes[layout.routes.route == sc.route]
    frame = RouteFrame.from_plan(r.s_m.to_numpy(), r.x_m.to_numpy(), r.y_m.to_numpy(),
                                 r.heading_rad.to_numpy(), direction, s0)
    if irregularity is None and sc.irregularity != "none":
        irregularity = track_irregularity((track.node_x_m[0], track.node_x_m[-1]),
                                          sc.irregularity, seed=config.run.seed)
    steel = dict(friction=sc.friction, shear_modulus_Pa=config.track.rail_material.shear_modulus_Pa,
                 poisson=config.track.rail_material.poisson, irregularity=irregularity)
    if isinstance(contact_tables, KPTrack):
        # the compiled law also gives the recorded per-contact details (its numpy
        # reference, KPContactLaw.evaluate, is for tests: ~0.1 s a wheelset state)
        law = CompiledKPWheelRail(KPContactLaw(contact_tables, frame, **steel))
    else:
        law = WheelRailContact(contact_tables, frame, **steel)
    model = build_vehicle_model(vehicle_data, NoWheelRailForces(), speed_mps=sc.speed_mps)
    tc = attach_flexible_track(model, track, law)
    uf = CompiledTrackCoupling(tc).install() if compiled else tc
    timings["build_s"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    solve_static_sparse(model)
    timings["static_s"] = time.perf_counter() - t1
    mbs = model.mbs
    ltg = np.asarray(mbs.systemData.GetObjectLTGODE2(tc.object_number))
    static = _static_loads(model, tc, ltg)

    segments, intervals = _crossing_segments(sc, layout, vehicle_data, s0, direction, t_end_s, t_step_s,
                                             crossing_time_step_s)
    rec = _Recorder(model, tc, ltg, int(record_every), uf if compiled else tc)
    mbs.SetPreStepUserFunction(rec)
    ss = model.simulation_settings(t_end_s, t_step_s)
    ss.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    # contact forces ~1e5 N from piecewise-linear tables: 1 N absolute (1e-5 relative) is
    # far below the output's accuracy; tighter goals only chase the tables' kinks
    ss.timeIntegration.newton.absoluteTolerance = newton_tolerance_N
    ss.timeIntegration.newton.relativeTolerance = newton_relative_tolerance
    ss.timeIntegration.newton.useModifiedNewton = modified_newton
    ss.timeIntegration.newton.modifiedNewtonJacUpdatePerStep = jacobian_update_per_step
    ss.timeIntegration.newton.modifiedNewtonContractivity = newton_contractivity
    # Let exudyn halve a step a few times on a hard contact transition, but not crawl at
    # microsecond steps for hours: below this it stops and the passage fails clearly.
    ss.timeIntegration.minimumStepSize = t_step_s / MAX_STEP_REDUCTION
    # the step reduction (adaptiveStep) also lets exudyn's time follow each segment's step
    # from the current time (it.currentTime += step) rather than from the step index
    ss.timeIntegration.adaptiveStep = True
    if compiled:
        # the solver's initial accelerations use the forces of the initial state
        uf.refresh(exu.ConfigurationType.Initial)
    vehicle_uf_before = model.coupling.time_force_s + model.coupling.time_jacobian_s
    # counters and timers of the integration alone (the static solve used them too)
    calls_before = (uf.force_calls, uf.jacobian_calls, uf.law_calls)
    times_before = (uf.time_law_s, uf.time_force_s, uf.time_jacobian_s)
    t1 = time.perf_counter()
    c1 = time.process_time()
    # progress: simulated time against the passage's, in steps per second (the recorder's call)
    rec.ticker = progress.task("time integration", total=t_end_s, unit="s simulated",
                               rate_unit="steps/s", rate_per_unit=1.0 / t_step_s, digits=3)
    solver = solve_in_segments(mbs, ss, segments, f" (route {sc.route}, {sc.move})")
    rec.ticker.close()
    rec(mbs, t_end_s, final=True)
    wall = time.perf_counter() - t1
    timings["integration_cpu_s"] = time.process_time() - c1
    law_s, force_s, jacobian_s = (now - before for now, before in zip(
        (uf.time_law_s, uf.time_force_s, uf.time_jacobian_s), times_before))
    timings.update(integration_s=wall, law_s=law_s, force_uf_s=force_s,
                   jacobian_uf_s=jacobian_s, track_scatter_s=tc.time_track_s,
                   vehicle_uf_s=(model.coupling.time_force_s + model.coupling.time_jacobian_s
                                 - vehicle_uf_before),
                   recorder_s=rec.time_s)
    timings["exudyn_s"] = wall - force_s - jacobian_s - timings["vehicle_uf_s"] - rec.time_s
    t1 = time.perf_counter()
    wheel_rail, wheelsets = _tables(rec, tc, law)
    timings["output_s"] = time.perf_counter() - t1
    steps = sum(n for _, _, n, _ in segment_steps(segments))
    refined_s = sum(t1 - t0 for t0, t1 in intervals) if len(segments) > 1 else 0.0
    info = {"steps": steps, "t_end_s": t_end_s, "track_dofs": track.n_dof,
            "time_step_s": t_step_s,
            "crossing_time_step_s": (crossing_time_step_s if crossing_time_step_s is not None
                                     else t_step_s),
            "crossing_refined_time_s": float(refined_s),
            "crossing_intervals_s": [list(iv) for iv in intervals] if refined_s else [],
            "layout_extended": extended, "approach_length_m": config.turnout.approach_length_m,
            "run_off_length_m": config.turnout.run_off_length_m, "direction": direction,
            "s_start_m": s0, "force_calls": uf.force_calls - calls_before[0],
            "jacobian_calls": uf.jacobian_calls - calls_before[1],
            "law_calls": uf.law_calls - calls_before[2], "steps_taken": rec.k,
            "step_retries": rec.retries,
            "newton_iterations": int(solver.it.newtonStepsCount),
            "jacobians": int(solver.it.newtonJacobiCount)}
    states = {"time_s": np.asarray(rec.t), "q": np.stack(rec.q), "v": np.stack(rec.v),
              "rail_z_m": np.stack(rec.rz), "rail_y_m": np.stack(rec.ry)}
    return PassageResult(wheel_rail, wheelsets, static, rec.energy(track), t_end_s / wall,
                         timings, info, states)


def solve_in_segments(mbs, ss, segments, where: str = ""):
    """Integrate (generalized-alpha) through ``segments`` [(end time s, step s)] with one
    exudyn solver: initialised once, then ``SolveSteps`` per segment with its step size
    (exudyn starts each call at ``it.maxStepSize`` and ends it at the settings' end time;
    the step is adjusted to fit a whole number of steps into the segment), finalised
    once. Returns the solver (its ``it`` counts Newton iterations and Jacobians
    over all segments). Raises RuntimeError naming the time where Newton failed even at
    the segment's smallest step."""
    ti = ss.timeIntegration
    solver = exu.MainSolverImplicitSecondOrder()
    mbs.sys["dynamicSolver"] = solver
    ti.endTime = segments[0][0]
    if not solver.InitializeSolver(mbs, ss):
        raise RuntimeError(f"MBS time integration: exudyn could not initialise the solver "
                           f"({solver.GetErrorString()})")
    try:
        # whole steps in each segment (segment_steps; the crossing segments and those
        # between them are whole default steps long already)
        for _, t_seg, _, h in segment_steps(segments):
            ti.endTime = t_seg                  # exudyn re-reads it every step
            solver.it.endTime = t_seg
            solver.it.maxStepSize = h
            solver.it.minStepSize = h / MAX_STEP_REDUCTION
            ok = solver.SolveSteps(mbs, ss)
            t_reached = float(mbs.systemData.GetTime())
            if not ok or t_reached < t_seg - 0.5 * h:
                raise RuntimeError(
                    f"MBS time integration did not converge: stopped at t = {t_reached:.4f} s "
                    f"of {segments[-1][0]:.4f} s{where}; Newton failed even at a step of "
                    f"{h / MAX_STEP_REDUCTION:.2e} s")
    finally:
        solver.FinalizeSolver(mbs, ss)
    return solver


def _static_loads(model, tc, ltg) -> np.ndarray:
    """Vertical wheel loads (n_ws, 2) at the static state (zero velocities)."""
    q = model.mbs.systemData.GetODE2Coordinates(exu.ConfigurationType.Initial)[ltg]
    qw, _, rz, ry = tc.contact_state(0.0, q, 0 * q)
    st = tc._states(0.0, qw, 0 * qw)
    return tc.law.evaluate(st, rz, ry, details=True)[5]["Q_N"].sum(axis=2)


#: Times closer than this are the same instant (a retried step restarts at the same t,
#: up to rounding); far below the smallest step exudyn may take (t_step / MAX_STEP_REDUCTION).
TIME_EPS_S = 1e-9


class _Recorder:
    """Pre-step user function: stores the converged state of every n-th step (and
    reports the simulated time to ``ticker``, a :func:`pipeline.progress.task`).

    exudyn calls the pre-step function with the time at the END of the step it is about
    to take while the system still holds the state at its start (the last converged
    one): the state is recorded with its own time, the start-of-step state's, so the
    history holds the initial state, every n-th converged step and (the final call) the
    last state, each at its time, whatever the step sizes. A retried step (exudyn resets
    the state and calls again with a reduced step) shows the same start-of-step state
    again: it is not recorded twice, so every recorded time is unique and increasing."""

    def __init__(self, model, tc, ltg, every: int, state_of=None):
        self.model, self.tc, self.ltg, self.every = model, tc, ltg, every
        # contact_state(t, q, v) of the coupling (the compiled one's is the same, faster)
        self.state_of = tc if state_of is None else state_of
        self.k = 0
        self.t, self.q, self.v, self.rz, self.ry = [], [], [], [], []
        self.u, self.ut = None, None
        self.power_t, self.track_power = [], []
        self.first_track = None
        self.time_s = 0.0
        self.last_call_t = -np.inf
        self.retries = 0
        self.ticker = progress.NULL_TASK
        names = list(model.nodes)
        self.node_idx = {k: int(model.mbs.GetNodeODE2Index(model.nodes[k])) for k in names}

    def __call__(self, mbs, t, final: bool = False):
        t0 = time.perf_counter()
        sd = mbs.systemData
        # the state's own time: the start of the step exudyn is about to take
        t = float(sd.GetTime(exu.ConfigurationType.Current if final
                             else exu.ConfigurationType.StartOfStep))
        if t <= self.last_call_t + TIME_EPS_S:
            if not final:
                self.retries += 1
            return True          # a retried step (its start state already seen)
        self.last_call_t = t
        self.ticker.update(t)
        if final or self.k % self.every == 0:
            q_all = sd.GetODE2Coordinates(exu.ConfigurationType.Current)
            v_all = sd.GetODE2Coordinates_t(exu.ConfigurationType.Current)
            q, v = q_all[self.ltg], v_all[self.ltg]
            qw, vw, rz, ry = self.state_of.contact_state(t, q, v)
            self.t.append(t)
            self.q.append(qw.copy())
            self.v.append(vw.copy())
            self.rz.append(rz)
            self.ry.append(ry)
            u = q[self.tc.n_ws:]
            ut = v[self.tc.n_ws:]
            self._track_energy(t, u, ut)
            self.bodies = getattr(self, "bodies", [])
            self.bodies.append({k: (q_all[i:i + 6].copy(), v_all[i:i + 6].copy())
                                for k, i in self.node_idx.items()})
        if not final:
            self.k += 1          # steps taken: one per new start-of-step state
        self.time_s += time.perf_counter() - t0
        return True

    def _track_energy(self, t, u, ut):
        """Track energy and the power of the contact forces and of the damping."""
        tr = self.tc.track
        e = 0.5 * ut @ (tr.M @ ut) + 0.5 * u @ (tr.K @ u)
        self.track_power.append(e)
        self.power_t.append(t)
        if self.first_track is None:
            self.first_track = (u.copy(), ut.copy())
        self.u, self.ut = u, ut

    def energy(self, track) -> dict:
        """Track-subsystem and vehicle energy terms at the recorded steps (J)."""
        e = np.asarray(self.track_power)
        out = {"time_s": np.asarray(self.power_t), "track_energy_J": e}
        ke = []
        veh = self.model.vehicle
        for b in self.bodies:
            k = 0.0
            for name, (_, v) in b.items():
                body = veh.wheelset if name.startswith("ws") else (
                    veh.carbody if name == "carbody" else veh.bogie)
                k += 0.5 * body.mass_kg * float(v[:3] @ v[:3])
            ke.append(k)
        out["vehicle_translational_kinetic_J"] = np.asarray(ke)
        g = 9.81
        z = [sum((veh.wheelset if n.startswith("ws") else veh.carbody if n == "carbody"
                  else veh.bogie).mass_kg * g * q[2] for n, (q, _) in b.items()) for b in self.bodies]
        out["gravity_work_J"] = -(np.asarray(z) - z[0])
        return out


def _of_part(per_part, part, K):
    """Per contact (n, 2, K) the value (n, 2 wheels, 2 parts) of its rail part (part 0 for
    an empty slot)."""
    p = np.clip(part, 0, 1)
    return np.take_along_axis(np.repeat(per_part[:, :, None, :], K, axis=2), p[..., None],
                              axis=3)[..., 0]


def _tables(rec: _Recorder, tc, law):
    """Per-contact and per-wheelset DataFrames from the recorded states."""
    nt = len(rec.t)
    nw = tc.nw
    t = np.repeat(np.asarray(rec.t), nw)
    q = np.concatenate(rec.q)
    v = np.concatenate(rec.v)
    rz = np.concatenate(rec.rz)
    ry = np.concatenate(rec.ry)
    st = tc.vc.wheelset_state(0.0, q, v)
    *_, info = law.evaluate(st, rz, ry, details=True)
    K = info["n_slots"]
    ws = np.tile(np.arange(nw), nt)
    # per contact rows: the active contacts, and slot 0 of a wheel without any (one row per
    # wheel and instant at least; a wheel whose contacts sit in later slots - on the switch
    # rail's or the nose's part only - must not get a second row numbered contact 0)
    shape = (nt * nw, 2, K)
    tt = np.broadcast_to(t[:, None, None], shape)
    wsi = np.broadcast_to(ws[:, None, None], shape)
    side = np.broadcast_to(np.array(["left", "right"], dtype=object)[None, :, None], shape)
    slot = np.broadcast_to(np.arange(K)[None, None, :], shape)
    keep = info["active"] | ((slot == 0) & ~info["active"].any(axis=2, keepdims=True))
    s = np.broadcast_to(info["s_m"][:, None, None], shape)
    rail = _rail_names(law, info, shape)
    part = info["part"]
    flange = info["contact_angle_rad"] > 0.35        # ~20 deg: flange root and flange
    # contact index: 0 for the first active contact on the wheel, 1 for a second point
    order = np.cumsum(info["active"], axis=2) - 1
    contact = np.where(info["active"], np.clip(order, 0, None), 0)
    cols = {"time_s": tt, "wheelset": wsi, "side": side, "contact": contact, "x_m": s,
            "y_contact_m": info["y_contact_m"], "rail": rail,
            "wheel_part": np.where(flange, "flange", "tread").astype(object),
            "Q_N": info["Q_N"], "Y_N": info["Y_N"], "Tx_N": info["Tx_N"],
            "creep_long": info["creep_long"], "creep_lat": info["creep_lat"],
            "spin_per_m": info["spin_per_m"], "a_m": info["a_m"], "b_m": info["b_m"],
            "p0_Pa": info["p0_Pa"], "tgamma_N": info["tgamma_N"],
            "contact_angle_rad": info["contact_angle_rad"],
            "rolling_radius_m": info["rolling_radius_m"], "rail_part": part,
            # elastic displacement of the rail under the wheel (the track model's), m:
            # vertical up, lateral to the vehicle's left
            "rail_dz_m": _of_part(rz, part, K), "rail_dy_m": _of_part(ry, part, K)}
    wheel_rail = pd.DataFrame({k: np.asarray(val)[keep] for k, val in cols.items()})
    vz = v[:, 2]
    pz = _primary_forces(rec, tc)
    wheelsets = pd.DataFrame({"time_s": t, "wheelset": ws, "x_m": info["s_m"],
                              "y_m": info["lateral_m"], "z_m": st.position_m[:, 2],
                              "yaw_rad": info["yaw_rad"], "roll_rad": info["roll_rad"],
                              "vz_mps": vz, "primary_force_z_N": pz})
    return wheel_rail, wheelsets


def _rail_names(law, info, shape) -> np.ndarray:
    """'stock'/'switch' in the switch panel, 'closure'/'crossing' on the turnout side in
    those zones, 'plain' elsewhere."""
    zone = law.tables.zone(info["s_m"])                       # (n,)
    d = law.route.direction
    m = law.tables.switch_side * d                            # +1: turnout side is the left
    turnout_side = np.array([m == 1, m == -1])                # per wheel (left, right)
    zone3 = np.broadcast_to(zone[:, None, None], shape)
    ts = np.broadcast_to(turnout_side[None, :, None], shape)
    part = info["part"]
    # the law's variable-table range also covers the closure and crossing stations
    in_sw = np.broadcast_to(info["in_switch"][..., None], shape) & (zone3 == "switch")
    out = np.full(shape, "plain", dtype=object)
    out[in_sw] = "stock"
    out[in_sw & ts & (part == 1)] = "switch"
    out[(zone3 == "closure") & ts] = "closure"
    out[(zone3 == "crossing") & ts] = "crossing"
    return out


def _primary_forces(rec: _Recorder, tc) -> np.ndarray:
    """Vertical primary suspension force per wheelset, compression positive (N): minus
    the sum over both axleboxes of k_z dz + c_z dvz (dz = bogie seat minus axle vertical
    displacement, small-angle pitch), from the recorded node states."""
    veh = tc.model.vehicle
    g = veh.geometry
    kz, cz = veh.primary.stiffness_N_per_m[2], veh.primary.damping_N_s_per_m[2]
    out = []
    for b in rec.bodies:
        row = []
        for i in range(tc.nw):
            j = i // 2
            xw = g.semi_wheelbase_m if i % 2 == 0 else -g.semi_wheelbase_m
            qb, vb = b[f"bogie{j}"]
            qw_, vw_ = b[f"ws{i}"]
            # bogie seat vertical displacement: z + pitch/roll contributions (small angles)
            dz = (qb[2] - xw * qb[4]) - qw_[2]
            dvz = (vb[2] - xw * vb[4]) - vw_[2]
            row.append(-2 * (kz * dz + cz * dvz))
        out.append(row)
    return np.asarray(out).ravel()
