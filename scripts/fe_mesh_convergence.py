"""Mesh convergence study of the FE track model's point receptance (issue 21 point 1).

Three meshes of one family (every element size of the rail sections and along the rails
scaled by r^-(s), r^-(s+1), r^-(s+2) from a base mesh, s = --start: 0 the base and two
refinements, -1 one coarsening, the base and one refinement), one element order, the
model centred on the hotspot (default x = 4.874 m, the switch panel: stock rail, planed
switch rail, slide chairs) with its default pad damping (the declared dashpot, or --eta).
Per mesh: the section-averaged receptance |H| over the sleeper nearest the centre,
vertical and lateral, at --freqs (default 10, 20, 50, 100, 200, 300, 500, 700, 1000 Hz;
direct solve of (K + i w C - w^2 M) u = W). Per direction and frequency: the observed order
p = ln((H1 - H2) / (H2 - H3)) / ln r (monotone convergence only; "osc" when the
differences change sign, then no extrapolation), the Richardson extrapolation
H_ext = H3 + (H3 - H2) / (r^p - 1), and the error of each mesh against H_ext (against
the finest mesh where there is none). The base mesh is the one a run would use.

Run (heavy: three model builds, one of them the finest):
  PYTHONPATH=. python scripts/fe_mesh_convergence.py --order 1 --base default --ratio 1.25 --start -1
  PYTHONPATH=. python scripts/fe_mesh_convergence.py --order 2 --base q-coarse --ratio 1.5
Prints the table (and with --json FILE the numbers); writes nothing else. Validation test:
tests/fe/test_mesh_convergence_hotspot.py.
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

from pipeline.config import load_config
from pipeline.fe.convergence import MESH_BASES, MESH_SIZE_KEYS, convergence_table, hotspot_receptance, mesh_overrides
from pipeline.track import build_turnout

FREQ_HZ = np.array([10.0, 20.0, 50.0, 100.0, 200.0, 300.0, 500.0, 700.0, 1000.0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--centre-x", type=float, default=4.874)
    ap.add_argument("--eta", type=float, default=None, help="pad loss factor (default: the model's pad damping)")
    ap.add_argument("--start", type=int, default=0, help="level of the first mesh (-1: one coarsening)")
    ap.add_argument("--freqs", type=float, nargs="+", default=list(FREQ_HZ))
    ap.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    ap.add_argument("--from-json", default=None, help="print the table of a --json file (no solving)")
    ap.add_argument("--order", type=int, default=2, choices=(1, 2))
    ap.add_argument("--base", default="q-coarse", choices=tuple(MESH_BASES))
    ap.add_argument("--ratio", type=float, default=1.5)
    ap.add_argument("--levels", type=int, default=3)
    a = ap.parse_args()
    r = a.ratio
    freqs = np.asarray(a.freqs, dtype=float)
    H, dof = [], []
    levels = list(range(a.start, a.start + a.levels))
    if a.from_json:
        d = json.loads(Path(a.from_json).read_text())
        levels, r, dof, freqs = d["levels"], d["ratio"], d["dof"], np.asarray(d["frequency_hz"])
        H = d["abs_receptance_m_per_N"]
        a.levels = len(levels)
        print(f"from {a.from_json}: element order {d['order']}, base {d['base']}, ratio {r}, centre x = "
              f"{d['centre_x_m']} m")
    else:
        print(f"element order {a.order}, base mesh {a.base} {dict(zip(MESH_SIZE_KEYS, MESH_BASES[a.base]))}, "
              f"ratio {r}, centre x = {a.centre_x} m, eta {a.eta}", flush=True)
    for lev in ([] if a.from_json else levels):
        cfg = load_config(overrides=mesh_overrides(a.base, r, lev))
        t0 = time.perf_counter()
        m, h = hotspot_receptance(cfg, build_turnout(cfg), a.centre_x, freqs, eta=a.eta, element_order=a.order)
        H.append(h)
        dof.append(m.n_dof)
        print(f"mesh {lev}: h / {r ** lev:.3g}, {m.n_dof} DOF, eta {m.eta:.4f}, {time.perf_counter() - t0:.0f} s: "
              + " ".join(f"{v:.4e}" for v in h.T.ravel()), flush=True)
    H = np.array(H)  # (levels, n_f, 2)
    print("\n| direction | f Hz | " + " | ".join(f"mesh {lev} ({d} DOF)" for lev, d in zip(levels, dof))
          + " | order p | H_ext | " + " | ".join(f"err mesh {lev}" for lev in levels) + " |")
    print("|" + "---|" * (5 + 2 * a.levels))
    base_i = levels.index(0) if 0 in levels else 0
    worst = {}
    rows = convergence_table(H, r)
    for k, i, p, ref, err in rows:
        d = ("vertical", "lateral")[k]
        worst[d] = max(worst.get(d, 0.0), abs(err[base_i]))
        print(f"| {d} | {freqs[i]:g} | " + " | ".join(f"{v:.4e}" for v in H[:, i, k])
              + f" | {'none' if not np.isfinite(p) else f'{p:.2f}'} | {ref:.4e} | "
              + " | ".join(f"{e:+.1f} %" for e in err) + " |")
    ps = {d: [p for k, _, p, _, _ in rows if ("vertical", "lateral")[k] == d and np.isfinite(p)]
          for d in ("vertical", "lateral")}
    fin = 100 * (H[base_i] / H[-1] - 1)  # (n_f, 2)
    for k, d in enumerate(("vertical", "lateral")):
        print(f"{d}: base mesh against the finest: " + ", ".join(f"{f:g} Hz {e:+.1f} %" for f, e in zip(freqs, fin[:, k])))
    for d in ("vertical", "lateral"):
        print(f"{d}: worst |error| of the base mesh (level 0) over {freqs[0]:g}-{freqs[-1]:g} Hz "
              f"{worst[d]:.1f} % (against H_ext, or the finest mesh where the sequence is not monotone); "
              f"observed order p median {np.median(ps[d]) if ps[d] else np.nan:.2f} over {len(ps[d])} of "
              f"{len(freqs)} frequencies (monotone ones)")
    if a.json and not a.from_json:
        Path(a.json).write_text(json.dumps({"levels": levels, "ratio": r, "dof": dof, "frequency_hz": freqs.tolist(),
                                            "abs_receptance_m_per_N": H.tolist(), "order": a.order,
                                            "base": a.base, "centre_x_m": a.centre_x}, indent=1))


if __name__ == "__main__":
    main()
