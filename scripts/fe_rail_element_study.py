"""The rail alone: free-free 60E1 rail, 8-node incompatible-mode against 20-node hexahedra.

Isolates the element from the track's supports and calibration (issue 21 point 1): the
free-free rail (length 1.2 m, two sleeper bays) meshed as the track model meshes it
(pipeline.fe.section_mesh.rail_section_quads with the section element size h, extruded
with element length dx), modes 7..(6 + N) (the first N elastic modes: lateral and
vertical bending, torsion, their overtones, up to ~4 kHz), for hex8 (incompatible modes)
and hex20 on a sequence of meshes; errors against the finest hex20 mesh.
Run: PYTHONPATH=. python scripts/fe_rail_element_study.py
"""
import time

import numpy as np

from pipeline import fe
from pipeline.fe.mesh import extrude, quadratic_mesh
from pipeline.fe.section_mesh import rail_section_quads
from pipeline.track.section import rail_section

L_M = 1.2
N_MODES = 12
MAT = [fe.Material(210e9, 0.3, 7850.0)]
CASES = [  # (label, nodes per element, section h, element length)
    ("hex8 25mm/75mm (default)", 8, 0.025, 0.075),
    ("hex8 15mm/40mm (issue's refined)", 8, 0.015, 0.04),
    ("hex8 10mm/25mm", 8, 0.010, 0.025),
    ("hex20 40mm/150mm", 20, 0.04, 0.15),
    ("hex20 25mm/75mm", 20, 0.025, 0.075),
    ("hex20 15mm/40mm (reference)", 20, 0.015, 0.04),
]


def rail_modes_hz(nodes, h, dx):
    """(n_dof, first N_MODES elastic free-free frequencies in Hz)."""
    q = rail_section_quads(rail_section("60E1").outline_m, h)
    m = extrude(q, np.linspace(0.0, L_M, int(round(L_M / dx)) + 1))
    if nodes == 20:
        m = quadratic_mesh(m)
    K, M, _ = fe.assemble(m, MAT)
    return m.n_dof, fe.modal(K, M, n_modes=6 + N_MODES).freqs_hz[6:]


def main():
    res = []
    for label, nodes, h, dx in CASES:
        t = time.perf_counter()
        n, f = rail_modes_hz(nodes, h, dx)
        res.append((label, n, f))
        print(f"{label:34s} {n:6d} DOF {time.perf_counter() - t:5.1f} s: " + " ".join(f"{v:7.1f}" for v in f),
              flush=True)
    ref = res[-1][2]
    print(f"\nerror against {res[-1][0]} (%), modes 7..{6 + N_MODES}:")
    for label, n, f in res:
        e = 100 * (f / ref - 1)
        print(f"{label:34s} " + " ".join(f"{v:+7.2f}" for v in e) + f"   max |e| {np.max(np.abs(e)):.2f}")


if __name__ == "__main__":
    main()
