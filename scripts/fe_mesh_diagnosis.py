"""Why does refining the FE track mesh stiffen it? (issue 21 point 1, first part)

Builds the plain-line model at x = -15 m (eta 0.3) with the default mesh and with mesh
parameters refined (one at a time and together, the issue's refinement), and prints per
mesh: DOFs, the meshed railpad width, E = kL/A, the seat-calibration scale, the
section-averaged receptance over the centre sleeper (direct solve) at 0.1 (static),
10, 50, 100, 300, 500, 1000 Hz, vertical and lateral, and the static vertical
receptance of the rail on rigid seats (every railpad node fixed: the rail's own bending
and the local deformation under the section load), to separate rail from supports.
The last block prints each mesh's receptance relative to the first mesh's.

Run: PYTHONPATH=.:scripts python scripts/fe_mesh_diagnosis.py [--meshes default,both] [--order 2]
"""
import argparse
import time

import numpy as np

import scipy.sparse as sp

from fe_mesh_convergence import direct_receptance
from pipeline.config import load_config
from pipeline.fe.receptance import load_weights
from pipeline.fe.solve import StaticSolver
from pipeline.fe.track_model import build_track_fe
from pipeline.track import build_turnout

MESHES = {
    "default": {},
    "section": {"fe.section_element_size_m": 0.015, "fe.far_rail_section_element_size_m": 0.025},
    "length": {"fe.length_element_min_m": 0.04, "fe.length_element_max_m": 0.1},
    "both": {"fe.section_element_size_m": 0.015, "fe.length_element_min_m": 0.04,
             "fe.length_element_max_m": 0.1, "fe.far_rail_section_element_size_m": 0.025},
    # coarse meshes for 20-node elements
    "q-coarse": {"fe.section_element_size_m": 0.04, "fe.far_rail_section_element_size_m": 0.05,
                 "fe.length_element_min_m": 0.15, "fe.length_element_max_m": 0.3},
    "q-medium": {"fe.section_element_size_m": 0.03, "fe.far_rail_section_element_size_m": 0.04,
                 "fe.length_element_min_m": 0.075, "fe.length_element_max_m": 0.2},
}
FREQ_HZ = np.array([0.1, 10.0, 50.0, 100.0, 300.0, 500.0, 1000.0])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--meshes", default="default,section,length,both")
    ap.add_argument("--order", type=int, default=1)
    ap.add_argument("--bays", type=int, default=None, help="fe.n_bays (default: the config's, 12)")
    a = ap.parse_args()
    bays = {} if a.bays is None else {"fe.n_bays": a.bays}
    head = " ".join(f"{d[0]}{f:g}" .rjust(10) for d in ("vertical", "lateral") for f in FREQ_HZ)
    print(f"element order {a.order}; receptance |H| in m/N over the centre sleeper, x = -15 m, eta 0.3, "
          f"{a.bays or 'config'} bays")
    print(f"{'mesh':9s} {'dof':>6s} {'pad_mm':>6s} {'E_MPa':>7s} {'scale':>6s} {head} {'rigidseat':>10s} {'t_s':>5s}")
    rows = {}
    for name in a.meshes.split(","):
        t0 = time.perf_counter()
        cfg = load_config(overrides={**MESHES[name], **bays})
        m = build_track_fe(cfg, build_turnout(cfg), -15.0, eta=0.3, element_order=a.order)
        x = m.receptance_points_m()[:1]
        Wvl = sp.hstack([load_weights(m, x, d) for d in ("vertical", "lateral")]).tocsc()
        H = direct_receptance(m, FREQ_HZ, Wvl)
        h = np.abs(np.concatenate([H[:, 0, 0], H[:, 1, 1]]))
        rp = np.unique(m.mesh.elements[m.element_sets["railpad"]])
        fixed = np.sort((3 * rp[:, None] + np.arange(3)).ravel())
        W = load_weights(m, x, "vertical").toarray()[:, 0]
        rigid = float(W @ StaticSolver(m.K, fixed).solve(W))
        c = m.calibration
        rows[name] = h
        print(f"{name:9s} {m.n_dof:6d} {1e3 * c.railpad.meshed_width_m[m.hotspot_rail]:6.1f} "
              f"{1e-6 * c.railpad.young_kLA_Pa[m.hotspot_rail]:7.2f} {c.seat_calibration.pad_modulus_scale:6.3f} "
              + " ".join(f"{v:10.4e}" for v in h) + f" {rigid:10.4e} {time.perf_counter() - t0:5.0f}", flush=True)
    first = next(iter(rows))
    print(f"relative to {first} (%):")
    for name, h in rows.items():
        print(f"{name:9s} " + " ".join(f"{100 * (h[i] / rows[first][i] - 1):+10.1f}" for i in range(len(h))))


if __name__ == "__main__":
    main()
