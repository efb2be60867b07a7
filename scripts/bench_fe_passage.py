"""Benchmark: FE wheel passage, modal vs Newmark, and fault re-analysis, reuse vs full.

Builds the calibrated FE model of pipeline.fe.track_model (coarse settings by default,
``--full`` for the config's), drives the leading wheel with a synthetic MBS input (the
wheel on the two-layer plain-line track of pipeline.track.model), and prints:

- DOFs, modal basis time, passage time and peak contact force / foot strain for the
  modal and the Newmark method;
- per structural fault: re-analysis reusing the healthy factorisation / modal basis
  (Woodbury, Ritz) against a full re-analysis (refactorisation, new eigensolution),
  times and the largest relative difference.

Run: OMP_NUM_THREADS=1 python scripts/bench_fe_passage.py [--full] [--modes N] [--steps N]

Measured (coarse, 26 607 DOFs, 2 cores, --modes 120 --steps 150): modal 4 ms/step,
Newmark 133 ms/step; with 120 modes (to 959 Hz only) modal and Newmark differ by 2.3 %
in peak Q and 2.9 % in peak foot strain (more modes needed). Reuse re-analysis agrees
with full to ~1e-12, but is SLOWER than refactorising at this size: Woodbury costs one
healthy solve per rank (pad 204, crack 108, voided sleeper 860) against a 2.6 s
refactorisation; the Ritz basis (112 s) against a new eigensolution (27 s).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pipeline.config.loader import load_config
from pipeline.faults import structural as fl
from pipeline.fe import reanalysis as ra
from pipeline.fe import passage as ps
from pipeline.fe import structure as fs
from pipeline.fe import wheel_input as wi
from pipeline.fe import response as rs
from pipeline.fe.solve import modal
from pipeline.fe.track_model import build_track_fe
from pipeline.track.model import plain_track_model
from pipeline.track.turnout import build_turnout

COARSE = {"fe.n_bays": 4, "fe.section_element_size_m": 0.02, "fe.far_rail_section_element_size_m": 0.03,
          "fe.length_element_min_m": 0.05, "fe.length_element_max_m": 0.15}


def _timed(f, *a, **k):
    t0 = time.perf_counter()
    out = f(*a, **k)
    return out, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true", help="config's mesh sizes instead of coarse")
    ap.add_argument("--modes", type=int, default=150)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--speed", type=float, default=30.0)
    a = ap.parse_args()
    cfg = load_config(overrides=None if a.full else COARSE)
    lay = build_turnout(cfg)
    x0 = float(np.median(lay.sleepers.x_m))
    model, t_build = _timed(build_track_fe, cfg, lay, x0)
    j = int(np.argmin(np.abs(model.sleeper_x_m - model.centre_x_m)))
    xs = float(model.sleeper_x_m[j])
    print(f"model: {model.n_dof} DOFs, built in {t_build:.1f} s; sleeper {j} at x = {xs:.3f} m")
    basis, t_modal = _timed(modal, model.K, model.M, n_modes=a.modes, fixed_dofs=model.fixed_dofs)
    print(f"modal basis: {a.modes} modes to {basis.freqs_hz[-1]:.0f} Hz in {t_modal:.1f} s")
    st = fs.LinearStructure(model.K, model.M, model.C, model.fixed_dofs, basis=basis,
                            static=model.static_solver())
    dt = cfg.fe.passage_time_step_s
    dur = a.steps * dt
    track = plain_track_model(cfg, n_rails=1)
    x_start = -0.5 * a.speed * dur
    (wr, ws), t_syn = _timed(ps.synthetic_mbs_tables, track, speed_mps=a.speed, x_start_m=x_start,
                             duration_s=dur, dt_s=dt)
    inp = wi.wheel_input_from_mbs(wr, ws, x_offset_m=xs)
    print(f"synthetic MBS input (two-layer track, {len(ws)} steps): {t_syn:.2f} s")
    yr = float(model.rail_y_m[0])
    rp = rs.response_points(model.mesh, model.materials,
                            [[xs, yr, 1e-4], [xs + 0.3, yr, 1e-4]], names=["foot_seat", "foot_mid"])
    print("\npassage over the centre sleeper (calibrated, MBS load):")
    res = {}
    for meth in ("modal", "newmark"):
        p, t = _timed(ps.simulate_fe_passage, model, inp, method=meth, structure=st, dt_s=dt,
                      observe=rp.operator, lateral=False)
        r = rs.point_responses(p, rp)
        res[meth] = (p.contact_force_N.max(), r.strain[:, :, 0].max())
        print(f"  {meth:8s} {t:7.2f} s  ({1e3 * t / len(p.time_s):.2f} ms/step)  peak Q {res[meth][0] / 1e3:.3f} kN"
              f"  peak foot strain {res[meth][1]:.4e}")
    dq = res["modal"][0] / res["newmark"][0] - 1
    de = res["modal"][1] / res["newmark"][1] - 1
    print(f"  modal - newmark: peak Q {100 * dq:+.3f} %, peak foot strain {100 * de:+.3f} %")
    rig, t = _timed(ps.simulate_fe_passage, model, inp, substructure="rigid", load="static", method="newmark",
                    dt_s=dt, lateral=False)
    cal = ps.simulate_fe_passage(model, inp, method="modal", structure=st, dt_s=dt, lateral=False)
    print(f"  RMS(Q - Q_mbs): calibrated {cal.rms_force_error_N() / 1e3:.2f} kN, rigid/static "
          f"{rig.rms_force_error_N() / 1e3:.2f} kN ({t:.1f} s)")

    print("\nfault re-analysis, reuse (Woodbury / Ritz) against full (refactorise / new eigensolution):")
    F = np.zeros(model.n_dof)
    nodes, w = fs.contact_weights(model, [xs])
    F[3 * nodes[0] + 2] = -100e3 * w[0]
    changes = {"pad": fl.pad_fault(model, j, 0.5), "voided": fl.voided_sleeper_fault(model, j, 1.0),
               "crack": fl.crack_fault(model, xs + 0.3, 0.02, 0.1, 0.9),
               "loose": fl.loose_fastening_fault(model, j, 0.9)}
    for k, ch in changes.items():
        up = ra.reanalysis(st, ch)
        u_r, t_r = _timed(up.static_solve, F)
        full, t_f0 = _timed(ra.full_reanalysis, st, ch)
        u_f, t_f = _timed(full.static_solve, F)
        err = np.abs(u_r - u_f).max() / np.abs(u_f).max()
        print(f"  {k:7s} rank {up.static.solver.rank:4d}: static reuse {t_r:6.2f} s, full {t_f0 + t_f:6.2f} s,"
              f" max rel diff {err:.1e}")
    ch = changes["voided"]
    up = ra.reanalysis(st, ch)
    b_r, t_r = _timed(lambda: up.basis)
    b_f, t_f = _timed(modal, up.K, up.M, n_modes=a.modes, fixed_dofs=model.fixed_dofs)
    print(f"  voided modal basis: Ritz {t_r:.2f} s against eigensolution {t_f:.2f} s;"
          f" first freqs {b_r.freqs_hz[:3].round(2)} vs {b_f.freqs_hz[:3].round(2)} Hz")
    full = fs.LinearStructure(up.K, up.M, up.C, model.fixed_dofs, basis=b_f)
    for meth in ("modal", "newmark"):
        pr, t1 = _timed(ps.simulate_fe_passage, model, inp, method=meth, structure=up, dt_s=dt,
                        observe=rp.operator, lateral=False)
        pf, t2 = _timed(ps.simulate_fe_passage, model, inp, method=meth, structure=full, dt_s=dt,
                        observe=rp.operator, lateral=False)
        er = [rs.point_responses(p, rp).strain[:, 0, 0].max() for p in (pr, pf)]
        print(f"  voided passage {meth:8s}: reuse {t1:6.2f} s, full {t2:6.2f} s (+ factor/eigen), "
              f"peak Q diff {100 * (pr.contact_force_N.max() / pf.contact_force_N.max() - 1):+.4f} %, "
              f"foot strain diff {100 * (er[0] / er[1] - 1):+.4f} %")


if __name__ == "__main__":
    main()
