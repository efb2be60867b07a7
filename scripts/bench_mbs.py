"""Benchmark of the MBS passage: real-time factor and where the time goes.

Runs the default passage (Manchester vehicle, default config, whole turnout) with the
flexible track and prints wall times of the contact tables, the static solve and the
integration, split into exudyn (assembly, sparse factorisation and solves), the
coupling user functions (wheel-rail law = contact evaluation, shape-function gather /
scatter = track interface), the vehicle's own user functions and the recorder. With
``--compare`` it first runs a short stretch with full and with modified Newton.

    OMP_NUM_THREADS=1 python scripts/bench_mbs.py [--step S] [--t-end T] [--compare]
        [--lead-start S]   # leading axle's start, route m from the toe (default: passage start)

Measured 2026-12-13, whole default passage (diverging facing, 4.055 s, 1 ms steps, the
default; 3831 track DOFs), quiet 2-core machine: integration 167.4 s, total with contact
tables and set-up 176.2 s, real-time factor 0.024; 6.0 Newton iterations and 0.65
Jacobians per step; wheel-rail law 45 % of the integration (31 361 calls, 2.4 ms each),
exudyn 30 %, vehicle user functions 8 %. Same run with another process on the second
core: 341.9 s.

Earlier (loaded 2-core machine, 2 ms steps, 0.1 s on the approach, 3831 track DOFs):
full Newton 45 ms/step (2.7 iterations, 2.8 Jacobians per step; exudyn's Jacobian
assembly + sparse LU ~9 ms each), modified Newton with one Jacobian per step 27 ms/step
(the default), without per-step update 28 ms/step (5.7 iterations). Contact tables of
the diverging route: 10-30 s depending on load.
"""
from __future__ import annotations

import argparse
import dataclasses
import time

from pipeline.config import load_config
from pipeline.contact.profiles import s1002
from pipeline.mbs.passage import simulate_passage
from pipeline.mbs.wheel_rail import build_contact_tables
from pipeline.track.turnout import build_turnout
from pipeline.vehicle import manchester_passenger


def report(label, res, extra_s=0.0):
    t = res.timings_s
    wall = t["integration_s"]
    print(f"\n== {label}")
    print(f"steps {res.info['steps']}, simulated {res.info['t_end_s']:.3f} s, integration wall "
          f"{wall:.1f} s -> real-time factor {res.real_time_factor:.4f}; total incl. set-up "
          f"{wall + t['static_s'] + t['build_s'] + extra_s:.1f} s")
    print(f"newton iterations {res.info['newton_iterations']} "
          f"({res.info['newton_iterations'] / res.info['steps']:.2f}/step), force calls "
          f"{res.info['force_calls']}, jacobians {res.info['jacobian_calls']}, law calls "
          f"{res.info['law_calls']}, track DOFs {res.info['track_dofs']}")
    for k in ("exudyn_s", "law_s", "force_uf_s", "jacobian_uf_s", "track_scatter_s",
              "vehicle_uf_s", "recorder_s"):
        print(f"  {k:16s} {t[k]:8.2f} s  ({100 * t[k] / wall:5.1f} % of integration)")
    print("  (law_s is inside force_uf_s + jacobian_uf_s)")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--step", type=float, default=None, help="time step, s (default mbs.time_step_s)")
    p.add_argument("--t-end", type=float, default=None, help="shorter run (s)")
    p.add_argument("--compare", action="store_true", help="full vs modified Newton first")
    p.add_argument("--lead-start", type=float, default=None,
                   help="leading axle start (route m from the toe)")
    a = p.parse_args()
    cfg = load_config()
    a.step = a.step or cfg.mbs.time_step_s
    layout = build_turnout(cfg)
    veh = manchester_passenger()
    t0 = time.perf_counter()
    from pipeline.mbs.passage import _extended_layout
    half = veh.geometry.bogie_semi_spacing_m + veh.geometry.semi_wheelbase_m
    cfg_x, layout_x, _ = _extended_layout(cfg, layout, 2 * half + 3.0)
    tables = build_contact_tables(s1002(), layout_x, cfg.scenario.route)
    t_tab = time.perf_counter() - t0
    print(f"contact tables ({cfg.scenario.route}): {t_tab:.1f} s")
    s_start = None if a.lead_start is None else a.lead_start - half
    if a.compare:
        for modified in (False, True):
            res = simulate_passage(cfg, layout, veh, tables, t_step_s=a.step, t_end_s=0.2,
                                   modified_newton=modified, s_start_m=s_start)
            report(f"0.2 s, {'modified' if modified else 'full'} Newton", res)
    res = simulate_passage(cfg, layout, veh, tables, t_step_s=a.step, t_end_s=a.t_end,
                           s_start_m=s_start)
    report("default passage" if a.t_end is None else f"{a.t_end} s", res, t_tab)
    wr = res.wheel_rail
    print("\npeak T-gamma per rail (N):")
    print(wr.groupby("rail").tgamma_N.max().round(1).to_string())
    print(dataclasses.asdict(cfg.scenario))


if __name__ == "__main__":
    main()
