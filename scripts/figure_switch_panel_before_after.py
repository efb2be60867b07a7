"""Before/after figure of the leading wheelset's Q, Y and T-gamma along the switch panel.

Reads two MBS per-contact tables (``wheel_rail.parquet`` of a run, or of
scripts' passages) -- "before" (default: the session-7 default run, multi-Hertz table
law) and "after" (the Kik-Piotrowski law) -- sums each wheel's contacts per recorded
time and plots, for the leading wheelset's two wheels, Q (vertical), Y (lateral, towards
the track centre) and T-gamma against the position past the toe, over the switch panel.
Prints peak Q, its ratio to the static wheel load given, and the time Y/Q spends above
the Nadal limit in one stretch (longest run), per wheel and table.

    python scripts/figure_switch_panel_before_after.py [--before P] [--after P]
        [--out DIR] [--x0 0] [--x1 14] [--static-N 54500] [--wheelset 0]

Writes DIR/switch_panel_before_after.png (default DIR /work/runs/s8-kp-mbs-fig).
"""
from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

#: Nadal's limit for a 69 deg flange angle and mu 0.3 (tan(d) - mu) / (1 + mu tan(d))
NADAL_FLANGE_RAD = math.radians(69.0)
NADAL_MU = 0.3


def nadal_limit(delta_rad: float = NADAL_FLANGE_RAD, mu: float = NADAL_MU) -> float:
    """Nadal's derailment limit Y/Q (-) of flange angle delta (rad) and friction mu."""
    t = math.tan(delta_rad)
    return (t - mu) / (1.0 + mu * t)


def per_wheel(wr: pd.DataFrame, wheelset: int) -> dict:
    """{side: DataFrame(time_s, x_m, Q_N, Y_N, tgamma_N)} of one wheelset, contacts summed."""
    g = wr[wr.wheelset == wheelset]
    out = {}
    for side, d in g.groupby("side"):
        s = d.groupby("time_s").agg(x_m=("x_m", "first"), Q_N=("Q_N", "sum"), Y_N=("Y_N", "sum"),
                                    tgamma_N=("tgamma_N", "sum")).reset_index()
        out[side] = s
    return out


def longest_above(t: np.ndarray, ratio: np.ndarray, limit: float) -> float:
    """Longest stretch of time (s) with ratio > limit (consecutive recorded samples)."""
    above = ratio > limit
    best, start = 0.0, None
    for i, a in enumerate(above):
        if a and start is None:
            start = i
        if (not a or i == len(above) - 1) and start is not None:
            end = i if a else i - 1
            best = max(best, t[end] - t[start] + (t[1] - t[0] if len(t) > 1 else 0.0))
            start = None
    return best


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--before", default="/work/runs/s7-default/mbs/wheel_rail.parquet")
    p.add_argument("--after", default="/work/runs/s8-kp-mbs-default/mbs/wheel_rail.parquet")
    p.add_argument("--out", default="/work/runs/s8-kp-mbs-fig")
    p.add_argument("--x0", type=float, default=0.0)
    p.add_argument("--x1", type=float, default=14.0)
    p.add_argument("--static-N", type=float, default=54.5e3)
    p.add_argument("--wheelset", type=int, default=0)
    a = p.parse_args()
    tables = {"before (multi-Hertz tables)": pd.read_parquet(a.before),
              "after (Kik-Piotrowski)": pd.read_parquet(a.after)}
    lim = nadal_limit()
    fig, ax = plt.subplots(3, 2, figsize=(12, 9), sharex=True)
    for j, side in enumerate(("left", "right")):
        for label, wr in tables.items():
            w = per_wheel(wr, a.wheelset).get(side)
            if w is None:
                continue
            w = w[(w.x_m >= a.x0) & (w.x_m <= a.x1)]
            ax[0, j].plot(w.x_m, w.Q_N / 1e3, lw=0.8, label=label)
            ax[1, j].plot(w.x_m, w.Y_N / 1e3, lw=0.8, label=label)
            ax[2, j].plot(w.x_m, w.tgamma_N, lw=0.8, label=label)
            x_hi = min(a.x1, a.x0 + 6.0, float(w.x_m.max()))
            six = w[w.x_m <= x_hi]
            q = six.Q_N.to_numpy()
            ratio = np.where(six.Q_N > 1.0, six.Y_N / np.maximum(six.Q_N, 1.0), 0.0)
            print(f"{label:30s} {side:5s}: {a.x0:g}-{x_hi:.2f} m peak Q {q.max() / 1e3:7.1f} kN "
                  f"({q.max() / a.static_N:4.2f} x static), RMS {np.sqrt(np.mean(q ** 2)) / 1e3:6.1f} kN, "
                  f"max Y/Q {ratio.max():5.2f}, longest above Nadal {lim:.2f}: "
                  f"{1e3 * longest_above(six.time_s.to_numpy(), ratio, lim):5.1f} ms")
        ax[0, j].set_title(f"wheelset {a.wheelset}, {side} wheel")
    ax[0, 0].set_ylabel("Q (kN)")
    ax[1, 0].set_ylabel("Y (kN)")
    ax[2, 0].set_ylabel("T-gamma (N)")
    for k in range(2):
        ax[2, k].set_xlabel("position past the toe (m)")
        ax[0, k].axhline(2 * a.static_N / 1e3, color="k", ls=":", lw=0.8)
    ax[0, 0].legend(fontsize=8)
    fig.tight_layout()
    os.makedirs(a.out, exist_ok=True)
    path = Path(a.out) / "switch_panel_before_after.png"
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=120)
    os.replace(tmp, path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
