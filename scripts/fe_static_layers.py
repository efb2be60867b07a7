"""Where does the FE track's static receptance change with the mesh? (issue 21 point 1)

Plain line at x = -15 m: the section-averaged static vertical receptance over the
centre sleeper with the model as built and with successive layers made rigid (their
nodes fixed): sleeper bottoms (ballast rigid), sleeper tops (sleepers rigid), baseplate
tops (baseplate pads and plates rigid), railpad tops (the rail on rigid seats). The
difference between two rows is the compliance of the layer between them.
Run: PYTHONPATH=.:scripts python scripts/fe_static_layers.py MESH [--bays 6]
(MESH as in scripts/fe_mesh_diagnosis.py).
"""
import argparse

import numpy as np

from fe_mesh_diagnosis import MESHES
from pipeline.config import load_config
from pipeline.fe.receptance import load_weights
from pipeline.fe.solve import StaticSolver
from pipeline.fe.track_model import build_track_fe
from pipeline.track import build_turnout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mesh", choices=tuple(MESHES))
    ap.add_argument("--bays", type=int, default=6)
    ap.add_argument("--order", type=int, default=1)
    a = ap.parse_args()
    cfg = load_config(overrides={**MESHES[a.mesh], "fe.n_bays": a.bays})
    m = build_track_fe(cfg, build_turnout(cfg), -15.0, eta=0.3, element_order=a.order)
    W = load_weights(m, m.receptance_points_m()[:1], "vertical").toarray()[:, 0]
    z = m.mesh.nodes_m[:, 2]
    el = m.mesh.elements
    nodes_of = lambda name: np.unique(el[m.element_sets[name]])
    top_of = lambda ids: ids[np.isclose(z[ids], z[ids].max())]
    layers = [("as built", np.zeros(0, np.int64)),
              ("sleeper bottoms fixed", np.asarray(m.node_sets["sleeper_bottom"])),
              ("sleeper tops fixed", np.asarray(m.node_sets["sleeper_top"])),
              ("baseplate tops fixed", top_of(nodes_of("baseplate"))),
              ("railpad tops fixed", top_of(nodes_of("railpad")))]
    print(f"{a.mesh} ({m.n_dof} DOF, order {a.order}, {a.bays} bays): static vertical receptance, m/N")
    for name, ids in layers:
        fixed = np.sort((3 * np.asarray(ids)[:, None] + np.arange(3)).ravel())
        print(f"  {name:24s} {W @ StaticSolver(m.K, fixed).solve(W):.5e}", flush=True)


if __name__ == "__main__":
    main()
