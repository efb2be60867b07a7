"""Time-step convergence of the MBS passage through the switch panel.

Runs the default vehicle (diverging facing move, default config) from the leading
axle 0.5 m before the toe for 0.6 s (through the flange contact on the switch rail and
the load transfer) at several time steps and compares the leading wheelset's summed
vertical contact force Q per wheel with the finest step: RMS difference of the time
histories (interpolated to the coarse times), against the dynamic RMS of Q, and peaks.

    OMP_NUM_THREADS=1 python scripts/mbs_time_step_study.py [--steps 2e-3 1e-3 5e-4]

Measured 2026-12-13 (loaded 2-core machine; bearers sharing their mass among rail seats,
before the whole-bearer change): switch-side wheel, RMS difference to 0.5 ms
17.1 kN at 2 ms (14 retried steps, 48 s wall), 7.6 kN at 1 ms (no retries, 34 s wall),
against a dynamic RMS of 24-26 kN; peaks 230 / 194 / 201 kN. The 2 ms step is not
converged in the switch panel and, with its retries, is slower there than 1 ms: the
default is 1 ms.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from pipeline.config import load_config
from pipeline.contact.profiles import s1002
from pipeline.mbs.passage import _extended_layout, simulate_passage
from pipeline.mbs.wheel_rail import build_contact_tables
from pipeline.track.turnout import build_turnout
from pipeline.vehicle import manchester_passenger


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=float, nargs="+", default=[2e-3, 1e-3, 5e-4])
    p.add_argument("--t-end", type=float, default=0.6)
    p.add_argument("--lead-start", type=float, default=-0.5, help="leading axle start, m from the toe")
    a = p.parse_args()
    cfg = load_config()
    layout = build_turnout(cfg)
    veh = manchester_passenger()
    half = veh.geometry.bogie_semi_spacing_m + veh.geometry.semi_wheelbase_m
    _, layout_x, _ = _extended_layout(cfg, layout, 2 * half + 3.0)
    tables = build_contact_tables(s1002(), layout_x, cfg.scenario.route)
    runs = {}
    for dt in sorted(a.steps, reverse=True):
        t0 = time.perf_counter()
        r = simulate_passage(cfg, layout, veh, tables, t_step_s=dt, t_end_s=a.t_end,
                             s_start_m=a.lead_start - half, record_every=1)
        wr = r.wheel_rail[r.wheel_rail.wheelset == 0]
        q = wr.groupby(["side", "time_s"]).Q_N.sum()
        runs[dt] = q
        print(f"step {dt * 1e3:.2f} ms: wall {time.perf_counter() - t0:.1f} s, retried steps "
              f"{r.info['step_retries']}, newton iterations/step "
              f"{r.info['newton_iterations'] / r.info['steps_taken']:.2f}", flush=True)
    fine = min(runs)
    print(f"\nleading wheelset, Q per wheel against the {fine * 1e3:.2f} ms run (kN):")
    print(f"{'step ms':>8} {'side':>6} {'RMS diff':>9} {'dyn RMS':>8} {'peak':>7} {'peak fine':>9}")
    for dt, q in sorted(runs.items(), reverse=True):
        if dt == fine:
            continue
        for side in q.index.get_level_values(0).unique():
            a_, b_ = q[side], runs[fine][side]
            qb = np.interp(a_.index.to_numpy(), b_.index.to_numpy(), b_.to_numpy())
            d = np.sqrt(np.mean((a_.to_numpy() - qb) ** 2))
            print(f"{dt * 1e3:8.2f} {side:>6} {d / 1e3:9.2f} {a_.std() / 1e3:8.2f} "
                  f"{a_.max() / 1e3:7.1f} {b_.max() / 1e3:9.1f}")


if __name__ == "__main__":
    main()
