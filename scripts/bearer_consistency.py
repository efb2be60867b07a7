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

Measured on /work/runs/s11-final (handover, session 12; same cached FE model and MBS
passage, the provider's passages as given), all wheels (mm)::

                   per-segment (--load-ramp-m 0)      continuous (default)
    x      y       ptp_u  int_a  int_d2u              ptp_u  int_a  int_d2u
    5.125  +1.075  0.567  1.077  0.543                0.540  0.528  0.528
    5.725  +1.075  0.530  0.666  0.506                0.524  0.508  0.508
    6.325  +1.075  0.526  0.503  0.530                0.529  0.513  0.513
    6.925  +1.075  0.545  0.646  0.532                0.552  0.529  0.529
    7.525  +1.075  0.561  0.639  0.560                0.563  0.546  0.546
    8.125  +1.075  0.582  0.950  0.611                0.571  0.554  0.554
    5.125  -1.004  0.447  0.531  0.426                0.426  0.416  0.416
    5.725  -1.004  0.410  0.448  0.405                0.403  0.394  0.394
    6.325  -1.004  0.413  0.428  0.427                0.405  0.396  0.396
    6.925  -1.004  0.416  0.418  0.423                0.410  0.400  0.400
    7.525  -1.004  0.439  0.485  0.471                0.430  0.422  0.422
    8.125  -1.004  0.471  0.727  0.613                0.436  0.431  0.431

Per-segment (the provider before session 12): the double-integrated acceleration is up
to 2 x the reference (5.125 m: 1.077 vs 0.543 mm); per wheel, the stock-rail segments
that end at the hand-over to the switch rail (x = 4.075 m) give 3-7 x their displacement.
Cause: each wheel segment's track state was kept only over its own steps: at the
hand-over the stock-rail segment's state was dropped and the switch-rail segment started
from its own static equilibrium, and at the region's exit the state was dropped; the
displacement record jumps there with no matching acceleration impulse.

Continuous (pipeline.fe.provider, load_ramp_m = 0.3 m, run_on_s = 0.1 s): one passage
per wheel through the hand-over with the MBS's stock/switch split of its load
(pipeline.fe.passage.SharedContact, geometry-compensated), the load entering and leaving
the track over 0.3 m at the region's ends, the state running on to the record's end,
which runs on 0.1 s after the last wheel has left: int_a equals int_d2u to 0.001 mm at
every sleeper top, for all wheels and for each wheel alone, and both are within 4 % of
ptp_u. Accelerometer peak-to-peak over the 90 accelerometer points: median 16.72 ->
16.77 m/s^2, max 158.6 -> 161.0 m/s^2 (no ringing from the hand-over or the exit). FE
against MBS contact force over the full-load steps (kN, RMS / max): w0_left 2.82 / 6.95
(stock segment) and 2.22 / 6.76 (switch segment) -> 2.03 / 9.56 (one passage; 4.0 / 9.6
in x 3.9-4.3 m, the transfer); w1_left 3.11 / 6.05 and 1.76 / 8.60 -> 1.75 / 9.02.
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
