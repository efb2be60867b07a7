"""The fe_model stage cold, where its time goes, and `snc modes --n 20` against CalculiX.

Usage: PYTHONPATH=. python scripts/bench_calibration.py [--centre-x X] [--eta-study] [--arpack]
       [--no-ccx] [--no-stage] [--work DIR]

1. The fe_model stage function (pipeline.fe.model_stage.fe_model_stage) once, cold (fresh
   process, no memo), at fe.centre = X (default 4.824 m, the default MBS hotspot), with its
   own timings (build, modal basis, receptance table, deck export) and the process CPU
   time next to the wall time (the machine is shared: CPU time is the load-independent
   figure with OMP_NUM_THREADS=1).
2. With --eta-study: the η study (fe.pad_damping = "eta_study") on the same model and
   basis, and the receptance misfit at the declared dashpot's β = c/k (the default) next
   to the study's best η. With --arpack: the former modal method (ARPACK per slice) on the
   same K, M, for the speed and the frequencies.
3. Unless --no-ccx: `snc export-inp` (default centre: the approach plain line), `ccx`
   on the deck (OMP_NUM_THREADS=1) and `snc modes --n 20` (python -m pipeline, this tree),
   each timed as a whole process, in the same run; their 20 frequencies compared.
Prints the machine load (os.getloadavg) before and after.

Measured 2026-12-21/22, session 16, on the otherwise idle 2-core VM (OMP_NUM_THREADS=1;
run-to-run spread on this VM 10-15 %, its host is shared):
* before (a6b1b13, one sequence of slices, tol 1e-10): stage 78.1 s wall, modal basis 64.8 s;
  `snc modes --n 20` 6.44 s CPU, ccx 12.31 s CPU, ratio 0.52; frequencies within 0.628 %
  (mode 18, 81.70 Hz).
* two frequency ranges in threads (53245f5, tol 1e-10): stage 58.5 / 65.6 / 62.3 s wall in
  three runs, modal basis 46.9 / 50.9 / 48.8 s wall (87-90 s CPU); --one-range in the last
  run: one sequence 64.2 s, the same 755 modes within 3.5e-11. The two threads slow each
  other (CPU 64 -> 87 s: the reorthogonalisation's tall-skinny products share the memory
  bus), so two ranges gain 1.3-1.75 x, not 2 x.
* with the model's tolerance 1e-8 (MODAL_TOLERANCE, 9c32dd8): in the default run's fe_model
  stage 53.6 s, the modal basis 40 s. `snc modes` is unchanged (ARPACK, its own
  tolerance): 7.68 s CPU against ccx's 13.90 s in that session's later run, ratio 0.55.
  The 0.628 % is the element: CalculiX's C3D8I keeps the bubble modes as mass-carrying
  DOFs, ours condenses them without mass (tests/fe/test_export_inp.py).

Measured 2026-12-22, session 17, quiet VM: `snc modes --n 20` before (7d517d6) and after
(fc9332f: pipeline.fe's lazy exports, the hex8 kernels' adjugate inverse and blocks),
alternating three times, user + system CPU: before 6.38 / 6.00 / 5.96 s, after 5.38 / 4.96 /
4.63 s. ccx on the same deck 11.9-13.1 s CPU in this session's four bench runs, so the ratio
went from 0.47-0.52 to 0.38-0.44 (this bench: 0.44 and 0.48 in two later runs). Frequencies
unchanged (0.628 %). Where the rest goes (plain-line region, 31 980 DOF): imports 1.1-1.3 s,
model build 1.9 s (the MBS plain-line reference receptance for beta 0.5 s), shift-invert LU
0.5-0.6 s (8.9 M entries in L + U), ARPACK 66-92 single-vector solves of 13-20 ms.

Measured 2026-12-21 06:14-06:22 UTC, session 10 (OMP_NUM_THREADS=1, numba cache warm,
load average 7-12 on 2 cores: wall times are 2x inflated, and even CPU times vary by ~10 %
from run to run, the modal basis by 65-70 s for the same code), CPU seconds per part,
before (a79a977) -> after (fe-speed): build 4.3 -> 3.3, modal basis 65.2 -> 70.4 (code
unchanged: noise), local MBS references 7.0 -> 2.2 (one table for the viscous and the
hysteretic reference, one factorisation per frequency for both directions), FE receptance
table 6.1 -> 5.9 (no inverse of the eigenvector matrix), mode table 0.9 -> 0.7, deck 0.2
-> 0.3; the parts other than the modal basis 19.2 -> 13.9 s. Whole stage 84.4 -> 84.3 s CPU,
193.2 -> 162.4 s wall. An earlier pair at load 6-8 (05:47-05:53): 95.5 -> 77.6 s CPU,
188.1 -> 165.8 s wall. `snc modes --n 20` (from /work/scratch, load ~7): 5.64 s CPU
against ccx's 14.10 s, ratio 0.40 (wall 11.79 / 30.22 s, 0.39); before 8.83 / 13.84 s CPU
(0.64) in the same way (that run included a numba compilation; two further pairs of
`snc modes` alone: 8.2 and 6.5 s CPU before, 7.1 and 5.9 s after). Frequencies 0.628 %
worst, unchanged.

Measured 2026-12-21 03:13-03:21 UTC (OMP_NUM_THREADS=1; machine shared, load average 2.0
before, 5.9 after, 2 cores: wall times are inflated, CPU times are the comparable ones):
fe_model stage cold 109.4 s wall, 86.8 s CPU (47 883 DOFs, 755 modes to 2998 Hz, declared
pad damping beta 8.3333e-05 s = eta 0.2540): build 4.5 s, modal basis 84.6 s, receptance
table and mode table 19.0 s, deck 0.4 s (wall). The former modal method (ARPACK per
slice) on the same K, M: 193.0 s wall, 140.6 s CPU, same 755 modes, frequencies within
4.9e-11. `snc modes --n 20` 10.11 s, ccx on the exported deck 17.74 s: ratio 0.57; the
20 frequencies within 0.628 % (mode 18, 81.70 Hz; C3D8I against pipeline.fe's
Taylor-corrected incompatible-mode element).
--eta-study (02:45-02:52 UTC, load 6-7): the study's 10 values 59.9 s wall; best eta 0.4
(beta 1.3122e-04 s) misfit 2.0395 dB, the declared c/k 2.0732 dB (+0.0337 dB).
Before this session (scripts/bench_calibration.py of 2026-12-21 00:21 UTC, load 2-3,
42 969 DOFs): calibration 166.2 s = build 3.5 + reference 2.7 + modal basis 117.4 (ARPACK)
+ eta study 42.6; the stage about 200 s (170-210 s in default runs). cProfile of the former
stage at load 3-4 (254 s wall): modal basis 166 s, eta study 57 s (dense eig 29 s, inverse
14 s), MBS reference receptances 20 s, mode table 8 s, copies of F-ordered mode matrices
in sparse products 11 s, figures 3 s, build 6 s.
"""

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits


def _children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _timed(cmd, cwd=None):
    """Run ``cmd``: (wall s, stdout, CPU s of the child: user + system)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    t, c = time.perf_counter(), _children_cpu_s()
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env)
    dt, dc = time.perf_counter() - t, _children_cpu_s() - c
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({r.returncode}): {(r.stderr or r.stdout)[-500:]}")
    return dt, r.stdout, dc


def _cpu_timed_parts() -> dict:
    """Process CPU time of the stage's parts, by wrapping the functions the stage calls
    (pipeline.fe.model_stage's names and TrackFEModel.modal_basis): {part: seconds}."""
    from pipeline.fe import model_stage
    from pipeline.fe.track_model import TrackFEModel
    parts = {}

    def timed(name, f):
        def run(*a, **k):
            c = time.process_time()
            try:
                return f(*a, **k)
            finally:
                parts[name] = parts.get(name, 0.0) + time.process_time() - c
        return run
    model_stage.calibrated_track_fe = timed("build", model_stage.calibrated_track_fe)
    TrackFEModel.modal_basis = timed("modal basis", TrackFEModel.modal_basis)
    model_stage.local_reference_receptance = timed("local MBS references", model_stage.local_reference_receptance)
    model_stage.receptance_comparison = timed("FE receptance table", model_stage.receptance_comparison)
    model_stage.mode_table = timed("mode table", model_stage.mode_table)
    model_stage.write_inp = timed("deck", model_stage.write_inp)
    return parts


def stage_bench(x, eta_study, arpack, one_range=False):
    from pipeline.config import load_config
    from pipeline.fe.model_stage import fe_model_stage
    from pipeline.runner.stage import StageInputs
    from pipeline.track import build_turnout

    cfg = load_config(overrides={"fe.centre": x})
    layout = build_turnout(cfg)
    out = Path(tempfile.mkdtemp(prefix="bench_fe_model_"))
    inputs = StageInputs(config=cfg, upstream={"track": layout}, seed=0, output_dir=out,
                         derived={"centre_x_m": x, "fe_rail": 0})
    cpu_parts = _cpu_timed_parts()
    t, c = time.perf_counter(), time.process_time()
    res = fe_model_stage(inputs)
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    shutil.rmtree(out, ignore_errors=True)
    m = res.metrics
    print(f"fe_model stage (cold, in-process): {wall:.1f} s wall, {cpu:.1f} s CPU; "
          f"{m['n_dof']} DOFs, {m['n_modes']} modes to {m['modes_max_hz']:.0f} Hz, eta {m['eta_chosen']:.4f} "
          f"(beta {m['pad_beta_s']:.4e} s)", flush=True)
    print("  wall: " + ", ".join(f"{k[5:]} {v:.1f} s" for k, v in m.items() if k.startswith("time_")), flush=True)
    rest = cpu - sum(cpu_parts.values())
    print("  CPU: " + ", ".join(f"{k} {v:.1f} s" for k, v in cpu_parts.items()) + f", rest (figures, tables) {rest:.1f} s",
          flush=True)
    model = res.value.model
    basis = model.modal_basis()
    if eta_study:
        from pipeline.fe.calibration import choose_eta, eta_study as study_of, receptance_misfit_db
        from pipeline.fe.receptance import ModalReceptanceCache, point_receptance
        from pipeline.fe.reference import local_reference_receptance
        from pipeline.track.model import route_reference_omegas
        omegas = route_reference_omegas(cfg, layout, cfg.scenario.route, cfg.mbs.elements_per_bay)
        ref = local_reference_receptance(cfg, layout, model.receptance_points_m(), 0, "viscous", omegas)
        cache = ModalReceptanceCache()
        t = time.perf_counter()
        study = study_of(model, ref, cfg.fe.eta_candidates, rail=0, basis=basis, f_min_hz=cfg.fe.misfit_f_min_hz,
                         f_max_hz=cfg.fe.misfit_f_max_hz, cache=cache)
        t_eta = time.perf_counter() - t
        eta = choose_eta(study)
        row = study[study.eta == eta].iloc[0]
        sel = ref[ref.direction == "vertical"]
        f = np.sort(sel.frequency_hz.unique())
        h_ref = np.column_stack([sel[sel.location == loc].sort_values("frequency_hz").receptance_abs_m_per_N
                                 .to_numpy() for loc in ("sleeper", "midspan")])
        h = point_receptance(model, f, model.receptance_points_m(), "vertical", rail=0, basis=basis, cache=cache)
        mis = receptance_misfit_db(f, h, h_ref, cfg.fe.misfit_f_min_hz, cfg.fe.misfit_f_max_hz)
        print(f"eta study (not run by default): {len(study)} values, {t_eta:.1f} s; best eta {eta:g} "
              f"(beta {row.beta_s:.4e} s) misfit {row.misfit_db:.4f} dB; declared c/k (beta "
              f"{model.calibration.pad_beta_s:.4e} s = eta {model.eta:.4f}) misfit {mis:.4f} dB "
              f"({mis - row.misfit_db:+.4f} dB)", flush=True)
    if one_range:
        from pipeline.fe.sliced_modal import MODAL_RANGES, MODAL_TOLERANCE, sliced_modal
        t, c = time.perf_counter(), time.process_time()
        with threadpool_limits(limits=1, user_api="blas"):
            a = sliced_modal(model.K, model.M, model.modes_max_frequency_hz, tol=MODAL_TOLERANCE, ranges=1)
        print(f"modal basis in one sequence of slices (the stage uses {MODAL_RANGES} ranges in threads): "
              f"{time.perf_counter() - t:.1f} s wall, {time.process_time() - c:.1f} s CPU; {len(a.freqs_hz)} modes; "
              f"max |f_ranges / f_one - 1| "
              f"{np.max(np.abs(basis.freqs_hz / a.freqs_hz - 1)) if len(a.freqs_hz) == len(basis.freqs_hz) else np.nan:.1e}",
              flush=True)
    if arpack:
        from pipeline.fe.sliced_modal import sliced_modal
        t, c = time.perf_counter(), time.process_time()
        a = sliced_modal(model.K, model.M, model.modes_max_frequency_hz, method="arpack")
        print(f"modal basis, former method (ARPACK per slice): {time.perf_counter() - t:.1f} s wall, "
              f"{time.process_time() - c:.1f} s CPU; {len(a.freqs_hz)} modes; max |f_block / f_arpack - 1| "
              f"{np.max(np.abs(basis.freqs_hz / a.freqs_hz - 1)) if len(a.freqs_hz) == len(basis.freqs_hz) else np.nan:.1e}",
              flush=True)


def ccx_bench(work):
    from pipeline.fe.export_inp import read_ccx_frequencies_hz
    if shutil.which("ccx") is None:
        print("ccx not on PATH: CalculiX comparison skipped")
        return
    work.mkdir(parents=True, exist_ok=True)
    py = [sys.executable, "-m", "pipeline"]
    t_exp, _, _ = _timed(py + ["export-inp", "--out", str(work / "model.inp"), "--n", "20"])
    t_ccx, _, c_ccx = _timed(["ccx", "-i", "model"], cwd=work)
    t_snc, out, c_snc = _timed(py + ["modes", "--n", "20", "--json"])
    f_snc = np.array(json.loads(out))
    f_ccx = read_ccx_frequencies_hz(work / "model.dat")
    dev = 100 * (f_snc / f_ccx - 1)
    print(f"snc modes --n 20: {t_snc:.2f} s wall, {c_snc:.2f} s CPU; ccx on the exported deck: {t_ccx:.2f} s wall, "
          f"{c_ccx:.2f} s CPU (export {t_exp:.2f} s); ratio {t_snc / t_ccx:.2f} wall, {c_snc / c_ccx:.2f} CPU; "
          f"max |f_snc / f_ccx - 1| {np.max(np.abs(dev)):.3f} % "
          f"(mode {int(np.argmax(np.abs(dev))) + 1}, {f_ccx[int(np.argmax(np.abs(dev)))]:.2f} Hz)", flush=True)
    print("  deviation per mode (%): " + " ".join(f"{d:+.3f}" for d in dev))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--centre-x", type=float, default=4.824268547276321)
    ap.add_argument("--eta-study", action="store_true")
    ap.add_argument("--arpack", action="store_true")
    ap.add_argument("--one-range", action="store_true",
                    help="also the modal basis in one sequence of slices (no threads), same model")
    ap.add_argument("--no-ccx", action="store_true")
    ap.add_argument("--no-stage", action="store_true", help="only the snc modes / ccx comparison")
    ap.add_argument("--work", default=None, help="folder for the CalculiX deck (default: a temporary one)")
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()}", flush=True)
    if not args.no_stage:
        stage_bench(args.centre_x, args.eta_study, args.arpack, args.one_range)
    if not args.no_ccx:
        ccx_bench(Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="bench_ccx_")))
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
