"""Mesh convergence study of the FE track model's point receptance (issue 21 point 1).

Three meshes of one family (every element size of the rail sections and along the rails
scaled by 1, 1/r, 1/r^2 from a base mesh), one element order, the model centred on the
hotspot (default x = 4.874 m, the switch panel: stock rail, planed switch rail, slide
chairs). Per mesh: the section-averaged receptance |H| over the sleeper nearest the
centre, vertical and lateral, at 10, 50, 100, 300, 500, 1000 Hz (direct solve of
(K + i w C - w^2 M) u = W). Per direction and frequency: the observed order
p = ln((H1 - H2) / (H2 - H3)) / ln r (monotone convergence only; "osc" when the
differences change sign, then no extrapolation), the Richardson extrapolation
H_ext = H3 + (H3 - H2) / (r^p - 1), and the error of each mesh against H_ext (against
the finest mesh where there is none). The base mesh is the one a run would use.

Run (heavy: three model builds, one of them the finest):
  PYTHONPATH=. python scripts/fe_mesh_convergence.py --order 2 --base q-coarse --ratio 1.5
Prints the table; writes nothing.
"""
import argparse
import time

import numpy as np
import scipy.sparse as sp

from pipeline.config import load_config
from pipeline.fe.receptance import load_weights
from pipeline.fe.solve import Factor
from pipeline.fe.track_model import build_track_fe
from pipeline.track import build_turnout

FREQ_HZ = np.array([10.0, 50.0, 100.0, 300.0, 500.0, 1000.0])
KEYS = ("section_element_size_m", "far_rail_section_element_size_m", "length_element_min_m", "length_element_max_m")
BASES = {
    "default": (0.025, 0.04, 0.075, 0.20),
    "q-coarse": (0.04, 0.05, 0.15, 0.30),
}


def richardson(h, r):
    """(order p or nan, extrapolated value or nan) from three values of a sequence
    refined by the ratio r (h[0] coarsest)."""
    d1, d2 = h[0] - h[1], h[1] - h[2]
    if d1 == 0 or d2 == 0 or np.sign(d1) != np.sign(d2):
        return np.nan, np.nan
    p = np.log(d1 / d2) / np.log(r)
    return p, h[2] - d2 / (r ** p - 1)


def direct_receptance(model, f_hz, W):
    """W^T (K + i w C - w^2 M)^-1 W per frequency (n_f, k, k), m/N: the direct solve of
    pipeline.fe.receptance with the symmetric MMD ordering and diagonal pivots (the
    dynamic stiffness is complex symmetric; several times faster than COLAMD with
    partial pivoting on 20-node meshes)."""
    Wd = W.toarray().astype(complex)
    out = []
    for w in 2 * np.pi * np.asarray(f_hz, float):
        A = (model.K + 1j * w * model.C - w ** 2 * model.M).tocsc()
        out.append(W.T @ Factor(A, "mmd").solve(Wd))
    return np.array(out)


def receptance_of(cfg, layout, centre_x_m, eta, order):
    """(model, |H| (n_f, 2) vertical and lateral over the sleeper nearest the centre)."""
    m = build_track_fe(cfg, layout, centre_x_m, eta=eta, element_order=order)
    x = m.receptance_points_m()[:1]
    W = sp.hstack([load_weights(m, x, d) for d in ("vertical", "lateral")]).tocsc()
    H = direct_receptance(m, FREQ_HZ, W)
    return m, np.abs(np.stack([H[:, 0, 0], H[:, 1, 1]], axis=1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--centre-x", type=float, default=4.874)
    ap.add_argument("--eta", type=float, default=0.2)
    ap.add_argument("--order", type=int, default=2, choices=(1, 2))
    ap.add_argument("--base", default="q-coarse", choices=tuple(BASES))
    ap.add_argument("--ratio", type=float, default=1.5)
    ap.add_argument("--levels", type=int, default=3)
    a = ap.parse_args()
    r = a.ratio
    H, dof = [], []
    print(f"element order {a.order}, base mesh {a.base} {dict(zip(KEYS, BASES[a.base]))}, ratio {r}, "
          f"centre x = {a.centre_x} m, eta {a.eta}", flush=True)
    for lev in range(a.levels):
        over = {f"fe.{k}": v / r ** lev for k, v in zip(KEYS, BASES[a.base])}
        cfg = load_config(overrides=over)
        t0 = time.perf_counter()
        m, h = receptance_of(cfg, build_turnout(cfg), a.centre_x, a.eta, a.order)
        H.append(h)
        dof.append(m.n_dof)
        print(f"mesh {lev}: h / {r ** lev:.3g}, {m.n_dof} DOF, {time.perf_counter() - t0:.0f} s: "
              + " ".join(f"{v:.4e}" for v in h.T.ravel()), flush=True)
    H = np.array(H)  # (levels, n_f, 2)
    print("\n| direction | f Hz | " + " | ".join(f"mesh {i} ({d} DOF)" for i, d in enumerate(dof))
          + " | order p | H_ext | " + " | ".join(f"err mesh {i}" for i in range(a.levels)) + " |")
    print("|" + "---|" * (5 + 2 * a.levels))
    worst = 0.0
    for k, d in enumerate(("vertical", "lateral")):
        for i, f in enumerate(FREQ_HZ):
            h = H[:, i, k]
            p, ext = richardson(h, r) if a.levels == 3 else (np.nan, np.nan)  # "osc" also marks 2 levels
            ref = ext if np.isfinite(ext) else h[-1]
            err = 100 * (h / ref - 1)
            worst = max(worst, abs(err[0]))
            print(f"| {d} | {f:g} | " + " | ".join(f"{v:.4e}" for v in h)
                  + f" | {'osc' if not np.isfinite(p) else f'{p:.2f}'} | {ref:.4e} | "
                  + " | ".join(f"{e:+.1f} %" for e in err) + " |")
    print(f"\nworst |error| of mesh 0 (the base mesh) over 10-1000 Hz, both directions: {worst:.1f} % "
          f"(against H_ext, or the finest mesh where the sequence oscillates)")


if __name__ == "__main__":
    main()
