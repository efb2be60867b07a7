"""Why does refining the FE track mesh stiffen it? (issue 21 point 1, first part)

Builds the plain-line model at x = -15 m (eta 0.3) with the default mesh and with one
mesh parameter refined at a time, and prints per mesh: DOFs, the meshed railpad width,
E = kL/A, the seat-calibration scale, the calibrated sub-model seat stiffness, and the
section-averaged vertical receptance over the centre sleeper (direct solve) at 0.1, 10,
100, 1000 Hz; and the static receptance with the rail on rigid seats (the pads' top
fixed: rail bending alone) to separate rail bending from the seats.

Run: PYTHONPATH=. python scripts/fe_mesh_diagnosis.py [--order 1|2]
"""
import argparse
import time

import numpy as np

from pipeline.config import load_config
from pipeline.fe.receptance import point_receptance, load_weights
from pipeline.fe.solve import StaticSolver
from pipeline.fe.track_model import build_track_fe
from pipeline.track import build_turnout

MESHES = {
    "default": {},
    "section": {"fe.section_element_size_m": 0.015, "fe.far_rail_section_element_size_m": 0.025},
    "length": {"fe.length_element_min_m": 0.04, "fe.length_element_max_m": 0.1},
    "both": {"fe.section_element_size_m": 0.015, "fe.length_element_min_m": 0.04,
             "fe.length_element_max_m": 0.1, "fe.far_rail_section_element_size_m": 0.025},
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--meshes", default=",".join(MESHES))
    ap.add_argument("--extra", default="", help="extra overrides k=v,k=v for every mesh")
    a = ap.parse_args()
    extra = dict(kv.split("=") for kv in a.extra.split(",") if kv)
    extra = {k: (float(v) if v.replace(".", "").replace("e-", "").isdigit() else v) for k, v in extra.items()}
    f = np.array([0.1, 10.0, 100.0, 1000.0])
    print(f"{'mesh':8s} {'dof':>6s} {'pad_w_mm':>8s} {'E_kLA_MPa':>9s} {'scale':>6s} "
          + " ".join(f"{'|H| ' + str(x) + 'Hz':>12s}" for x in f) + f" {'rigid-seat':>11s} {'t_s':>5s}")
    for name in a.meshes.split(","):
        t0 = time.perf_counter()
        cfg = load_config(overrides={**MESHES[name], **extra})
        m = build_track_fe(cfg, build_turnout(cfg), -15.0, eta=0.3)
        x = m.receptance_points_m()[:1]
        h = np.abs(point_receptance(m, f, x, "vertical", method="direct")[:, 0])
        # rail alone on rigid seats: every railpad node fixed (top of the railpad = rail foot)
        rp = np.unique(m.mesh.elements[m.element_sets["railpad"]])
        fixed = (3 * rp[:, None] + np.arange(3)).ravel()
        W = load_weights(m, x, "vertical").toarray()[:, 0]
        u = StaticSolver(m.K, np.sort(fixed)).solve(W)
        c = m.calibration
        print(f"{name:8s} {m.n_dof:6d} {1e3 * c.railpad.meshed_width_m[m.hotspot_rail]:8.2f} "
              f"{1e-6 * c.railpad.young_kLA_Pa[m.hotspot_rail]:9.3f} {c.seat_calibration.pad_modulus_scale:6.3f} "
              + " ".join(f"{v:12.4e}" for v in h) + f" {W @ u:11.4e} {time.perf_counter() - t0:5.0f}", flush=True)


if __name__ == "__main__":
    main()
