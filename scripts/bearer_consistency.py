"""Is the FE's sleeper-top acceleration the second derivative of its sleeper displacement?

The population's bearer feature (pipeline.sensors.bearer) double-integrates the FE
provider's acceleration at the sleeper-top accelerometers. On a run's cached FE model and
MBS passage this prints, per sleeper-top accelerometer, the peak-to-peak of

* ``ptp_u``: the FE provider's displacement at the same point and direction (m, shown mm);
* ``int_a``: the bearer chain (high-pass 0.25 Hz, integrate twice) on the FE acceleration;
* ``int_d2u``: the same chain on the second central difference of ``ptp_u``'s record (the
  independent reference: what the acceleration is if the displacement is right),

for all the provider's wheels together and for each wheel (FEWheel: one wheel on one
rail, over its window) alone, at the FE step (no sensor resampling).

Usage: ``PYTHONPATH=. python scripts/bearer_consistency.py RUN_DIR`` (a finished default
run with its .cache, e.g. /work/runs/s10-final-default; read only).

Measured on /work/runs/s10-final-default (valfix, 2026-12-21), all wheels (mm)::

    x      y       ptp_u  int_a  int_d2u
    5.125  +1.075  0.573  1.181  0.550
    5.725  +1.075  0.531  0.698  0.509
    6.325  +1.075  0.528  0.499  0.531
    6.925  +1.075  0.545  0.656  0.533
    7.525  +1.075  0.562  0.638  0.561
    8.125  +1.075  0.583  0.949  0.613
    5.125  -1.004  0.446  0.545  0.424
    8.125  -1.004  0.471  0.728  0.615

The second difference of the displacement reproduces it (within 5 % but at 8.125 m); the
acceleration does not. Per wheel: a wheel on one rail from the record's start (w0_right)
agrees within 3 % everywhere but at the last sleeper (8.125 m: 0.535 vs 0.416 mm);
the wheel segments that end inside the record (w0_left, w1_left: stock rail until the
hand-over to the switch rail at x = 4.075 m) give 3-7 x their displacement (5.125 m:
0.964 vs 0.285 mm).

Cause: pipeline.fe.passage.superposed_modal_passages (and the provider's per-wheel
Newmark path alike) keeps a wheel segment's track state only over its own steps. At the
stock-to-switch hand-over the stock-rail segment's state is dropped and the switch-rail
segment starts from its own static equilibrium; at the region's end the state is
dropped. The displacement record jumps there (and the sleeper's velocity), the
acceleration has no matching impulse, so its double integral keeps the dropped
deflection and velocity. Not the static correction's missing second derivative
(interior sleepers of w0_right: within 3 %). At 8.125 m the reference itself is
0.61-0.62 mm against a displacement of 0.47-0.58 mm: wheelset 1's segments run to the
record's last step (2304 + 6757 = 9061 steps), so the record ends with the sleeper
still loaded, which the chain's zero padding turns into an offset.

Two fixes tried (not kept, valfix 2026-12-21):
* the free decay of a segment's state after its last step, and the switch-rail
  segment's observed motion from rest (its static start's free response taken off),
  the contact forces unchanged: int_a within 3 % of int_d2u at every point, but the
  instantaneous hand-over and exit become load steps on the track, and the
  accelerometers' peak-to-peak acceleration (the placement feature) grows 7 x (median
  over the 90 accelerometers; up to 63 x beside the hand-over; sleeper tops 11.7 ->
  46 m/s^2 at 5.125 m): the ringing of an instantaneous load step;
* one passage per wheel across the hand-over, the load shared between the two rails
  over 0.1 m (with and without raising the switch rail by its extra static deflection,
  0.17 mm at 62 kN: compliance 1.25e-8 against 9.6e-9 m/N): the contact force swings
  by 16-19 kN (45.6-77 kN against the MBS's 62 kN; RMS error to the MBS 2.7 -> 4.0 kN
  on the stock-rail segment).
The hand-over needs a load transfer the FE wheel can follow (as the MBS's two-point
contact on the rising switch rail) before the track's motion can be one motion there.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.config import load_config
from pipeline.fe.passage_stage import fe_stage_result
from pipeline.fe.provider import LOAD_RAMP_M, FEResponseProvider, fe_setup
from pipeline.sensors.bearer import bearer_displacement_ptp
from pipeline.sensors.candidates import measurement_terms

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_population import load_values  # noqa: E402  (the scripts folder's loader)

#: High-pass corner of the bearer chain, Hz (population.bearer_highpass_hz's default).
F_HP_HZ = 0.25


def table(provider, points, directions) -> pd.DataFrame:
    """Peak-to-peak (mm) of displacement, integrated acceleration and integrated second
    difference of the displacement at the points (module docstring)."""
    t, a = provider.response(points, "acceleration", directions)
    _, u = provider.response(points, "displacement", directions)
    dt = float(t[1] - t[0])
    d2u = np.zeros_like(u)
    d2u[:, 1:-1] = (u[:, 2:] - 2.0 * u[:, 1:-1] + u[:, :-2]) / dt ** 2
    return pd.DataFrame({"x": points[:, 0], "y": points[:, 1], "ptp_u": 1e3 * np.ptp(u, axis=1),
                         "int_a": 1e3 * bearer_displacement_ptp(a, 1.0 / dt, F_HP_HZ),
                         "int_d2u": 1e3 * bearer_displacement_ptp(d2u, 1.0 / dt, F_HP_HZ),
                         "ptp_a": np.ptp(a, axis=1)})


def force_errors(provider) -> pd.DataFrame:
    """Per passage: RMS and largest |Q_FE - Q_MBS| over the steps with the whole load on
    the track (kN), and the largest |Q_FE| (kN)."""
    rows = []
    for label, i0, res in provider.passage_results:
        q, q_ref = np.asarray(res.contact_force_N), np.asarray(res.reference_force_N)
        full = np.ones(len(q), dtype=bool)
        if res.loads is not None:                      # steps whose nodal loads carry the whole -Q
            f = -np.asarray(res.loads[2::3].sum(axis=0)).ravel()
            full = np.abs(f - q) <= 1e-6 * np.maximum(np.abs(q), 1.0)
        d = (q - q_ref)[full]
        rows.append({"wheel": label, "first_step": i0, "steps_full_load": int(full.sum()),
                     "rms_dQ_kN": 1e-3 * float(np.sqrt(np.mean(d ** 2))) if d.size else np.nan,
                     "max_dQ_kN": 1e-3 * float(np.abs(d).max()) if d.size else np.nan,
                     "max_Q_kN": 1e-3 * float(q[full].max()) if d.size else np.nan})
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    """Print the tables; 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--load-ramp-m", type=float, default=LOAD_RAMP_M,
                    help="the provider's load_ramp_m (0: the per-segment passages of before session 12)")
    args = ap.parse_args(argv)
    v = load_values(args.run_dir)
    cfg = load_config(None)
    fe = fe_stage_result(v["fe_model"], v["fe_passage"])
    prov = fe_setup(cfg, fe, v["mbs"], v["track"], n_wheelsets=cfg.sensors.fe_wheelsets, method="modal",
                    load_ramp_m=args.load_ramp_m)
    cands = v["sensors"]["candidates"]
    sel = cands[(cands.kind == "accelerometer") & (cands.face == "sleeper_top")]
    terms = measurement_terms(sel)
    p, d = terms.points_m, terms.directions
    fmt = {"float_format": lambda x: f"{x:.3f}"}
    print(f"load_ramp_m = {args.load_ramp_m}")
    print("all wheels (mm; ptp_a m/s^2)")
    print(table(prov, p, d).to_string(**fmt))
    acc = cands[cands.kind == "accelerometer"]
    ta = measurement_terms(acc)
    _, a_all = prov.response(ta.points_m, "acceleration", ta.directions)
    ptp = np.ptp(a_all, axis=1)
    print(f"\nall {len(ptp)} accelerometer measurement points: peak-to-peak acceleration median "
          f"{np.median(ptp):.3f}, max {ptp.max():.3f} m/s^2")
    print("\ncontact force against the MBS (steps with the whole load on the track)")
    print(force_errors(prov).to_string(**fmt))
    for w in prov.wheels:
        alone = FEResponseProvider(prov.model, [w], prov.time_s, method="modal", structure=prov.structure,
                                   load_ramp_m=prov.load_ramp_m)
        print(f"\nwheel {w.label} alone (mm; ptp_a m/s^2)")
        print(table(alone, p, d).to_string(**fmt))
    return 0


if __name__ == "__main__":
    sys.exit(main())
