"""Where the FE calibration's time goes, and the pad damping taken from the declared c/k.

Usage: PYTHONPATH=. python scripts/bench_calibration.py [--centre-x X]

Times, on the fe_model stage's own calls at fe.centre = X (default 4.824 m, the default
MBS hotspot): the build (mesh, seat calibration, assembly), the MBS reference receptance,
the modal basis to fe.modes_max_frequency_hz (sliced shift-invert Lanczos,
pipeline.fe.track_model.sliced_modal), and the eta study's per-eta first-order modal
decomposition and receptance (pipeline.fe.receptance). Then the misfit at the pad
damping of the declared dashpots, beta = c/k of the railpad (track.railpad.damping_N_s_per_m
/ stiffness_N_per_m; both pads have the same c/k by default), i.e. eta = beta omega_i,
next to the eta study's choice. Prints the machine load (os.getloadavg) before and after.

Measured 2026-12-21 00:21 UTC (default config, 42 969 DOFs, 719 modes to 3 kHz,
OMP_NUM_THREADS=1, load average 2.1 before, 2.7 after, 2 cores): build 3.5 s, reference
2.7 s, modal basis 117.4 s, eta study 42.6 s (10 decompositions, 4.3 s per eta);
calibration 166.2 s; misfits as below (identical).
Measured 2026-12-20 (same, machine heavily shared: load average 16.2 before, 10.5 after, on 2 cores): build 26.4 s,
reference 22.7 s, modal basis 736.6 s, eta study 292.9 s (10 decompositions, 29.3 s per
eta); calibration 1078.6 s. Chosen eta 0.2 (beta 6.5611e-05 s), misfit 2.7370 dB; the
declared c/k (beta 8.3333e-05 s = eta 0.2540) gives 2.7587 dB (+0.0217 dB). A cProfile of
the same calls at load ~5 (272 s in all): modal basis 202 s (9 slices; 3 939 SuperLU
single-vector solves 104 s, ARPACK's own work 65 s, 9 factorisations 20 s), eta study
61 s (dense eig of the 1 438-state reduced system 35 s, its inverse 15 s).
"""

import argparse
import os
import time

import numpy as np

from pipeline.config import load_config
from pipeline.fe.calibration import eta_study, choose_eta, receptance_misfit_db
from pipeline.fe.receptance import ModalReceptanceCache, point_receptance
from pipeline.fe.reference import local_reference_receptance
from pipeline.fe.track_model import build_track_fe
from pipeline.track import build_turnout
from pipeline.track.model import route_reference_omegas


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--centre-x", type=float, default=4.824268547276321)
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()}")
    x = args.centre_x
    cfg = load_config(overrides={"fe.centre": x})
    layout = build_turnout(cfg)
    t0 = time.perf_counter()
    model = build_track_fe(cfg, layout, x, hotspot_rail=0)
    t_build = time.perf_counter() - t0
    t = time.perf_counter()
    omegas = route_reference_omegas(cfg, layout, cfg.scenario.route, cfg.mbs.elements_per_bay)
    ref = local_reference_receptance(cfg, layout, model.receptance_points_m(), 0, "viscous", omegas)
    t_ref = time.perf_counter() - t
    t = time.perf_counter()
    basis = model.modal_basis()
    t_modal = time.perf_counter() - t
    cache = ModalReceptanceCache()
    t = time.perf_counter()
    study = eta_study(model, ref, cfg.fe.eta_candidates, rail=0, basis=basis, f_min_hz=cfg.fe.misfit_f_min_hz,
                      f_max_hz=cfg.fe.misfit_f_max_hz, cache=cache)
    t_eta = time.perf_counter() - t
    total = time.perf_counter() - t0
    print(f"DOFs {model.n_dof}, {len(basis.freqs_hz)} modes to {basis.freqs_hz[-1]:.0f} Hz")
    print(f"build {t_build:.1f} s, reference {t_ref:.1f} s, modal basis {t_modal:.1f} s, "
          f"eta study ({len(study)} values, {cache.misses} decompositions) {t_eta:.1f} s "
          f"({t_eta / len(study):.1f} s per eta); calibration total {total:.1f} s")
    eta = choose_eta(study)
    row = study[study.eta == eta].iloc[0]
    print(f"eta study: chosen eta {eta:g}, beta {row.beta_s:.4e} s, misfit {row.misfit_db:.4f} dB "
          f"(sleeper {row.misfit_sleeper_db:.4f}, mid-span {row.misfit_midspan_db:.4f})")
    rp = cfg.track.railpad
    beta_decl = rp.damping_N_s_per_m / rp.stiffness_N_per_m
    eta_decl = beta_decl * model.calibration.omega_pad_rad_per_s
    sel = ref[ref.direction == "vertical"]
    f = np.sort(sel.frequency_hz.unique())
    h_ref = np.column_stack([sel[sel.location == loc].sort_values("frequency_hz").receptance_abs_m_per_N.to_numpy()
                             for loc in ("sleeper", "midspan")])
    m = model.with_eta(eta_decl)
    h = point_receptance(m, f, model.receptance_points_m(), "vertical", rail=0, basis=basis, cache=cache)
    mis = receptance_misfit_db(f, h, h_ref, cfg.fe.misfit_f_min_hz, cfg.fe.misfit_f_max_hz)
    print(f"declared c/k: beta {beta_decl:.4e} s = eta {eta_decl:.4f} at omega_i "
          f"{model.calibration.omega_pad_rad_per_s:.1f} rad/s; misfit {mis:.4f} dB "
          f"({mis - row.misfit_db:+.4f} dB against the eta study's choice)")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
