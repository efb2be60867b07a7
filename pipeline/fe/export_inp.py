"""Abaqus/CalculiX input deck of the FE track model.

Written: *NODE; *ELEMENT, TYPE=C3D8I (incompatible-mode 8-node brick, matching
:mod:`pipeline.fe.hex8`'s "incompatible" formulation; supported by CalculiX 2.20) or,
for a 20-node mesh, TYPE=C3D20 (serendipity brick with 3x3x3 integration, as
:mod:`pipeline.fe.hex20`; same node order; 15 nodes on the first data line, the rest
on a continuation line, as the 16-entries-per-line rule of the format requires) per
material; *MATERIAL with *ELASTIC, *DENSITY and the Rayleigh β as a comment (CalculiX
has no per-material Rayleigh damping; Abaqus users can turn it into *DAMPING, BETA=);
*SOLID SECTION per material; ballast springs as grounded SPRING1 elements with *SPRING,
the fastening clamps as two-node SPRING2 elements
(one element set per distinct stiffness and DOF); ballast and rail-end dashpots as
DASHPOTA elements to fixed ground nodes with *DASHPOT; *BOUNDARY for the ground nodes
and fixed DOFs; a *FREQUENCY step (dashpots do not enter it). Node and element numbers
are 1-based (FE node n is deck node n + 1).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.sparse as sp

__all__ = ["write_inp", "read_ccx_frequencies_hz"]


def _rows(a: np.ndarray, fmt: str) -> str:
    return "\n".join(fmt % tuple(r) for r in a) + "\n"


def _diag_groups(A: sp.spmatrix):
    """(dof, value) of a diagonal matrix's non-zeros, grouped by rounded value."""
    d = A.diagonal()
    if sp.csr_matrix(A - sp.diags(d)).count_nonzero():
        raise ValueError("spring/dashpot matrix must be diagonal (grounded elements)")
    dof = np.flatnonzero(d)
    val = d[dof]
    keys, inv = np.unique(np.round(val, 9 - int(np.floor(np.log10(np.abs(val).max() + 1e-300)))),
                          return_inverse=True) if len(val) else (np.zeros(0), np.zeros(0, int))
    return [(dof[inv == g], float(val[inv == g].mean())) for g in range(len(keys))]


def write_inp(model, path, n_modes: int = 20, title: str = "snc-pipeline FE track model") -> Path:
    """Write the model as an Abaqus/CalculiX input deck with a *FREQUENCY step.

    Parameters
    ----------
    model : TrackFEModel
    path : str or Path
    n_modes : int
        Eigenfrequencies requested in the *FREQUENCY step.
    title : str

    Returns
    -------
    Path
        The written file. Units: m, N, kg, s (consistent SI).
    """
    if n_modes < 1:
        raise ValueError(f"n_modes must be >= 1, got {n_modes}")
    path = Path(path)
    mesh = model.mesh
    etype = {8: "C3D8I", 20: "C3D20"}[mesh.nodes_per_element]
    kind = "incompatible-mode" if etype == "C3D8I" else "20-node serendipity"
    out = [f"*HEADING\n{title}; SI units (m, N, kg, s); {etype} {kind} bricks\n"]
    ids = np.arange(1, mesh.n_nodes + 1)
    out.append("*NODE, NSET=NALL\n" + _rows(np.column_stack([ids, mesh.nodes_m]), "%d, %.12e, %.12e, %.12e"))
    eid = 1
    for m_id, mat in enumerate(model.materials):
        el = np.flatnonzero(mesh.material_ids == m_id)
        if not len(el):
            continue
        conn = np.column_stack([np.arange(eid, eid + len(el)), mesh.elements[el] + 1])
        fmt = "%d" + ", %d" * 8 if etype == "C3D8I" else "%d" + ", %d" * 15 + ",\n" + ", ".join(["%d"] * 5)
        out.append(f"*ELEMENT, TYPE={etype}, ELSET=M{m_id}\n" + _rows(conn, fmt))
        eid += len(el)
    for m_id, mat in enumerate(model.materials):
        if not np.any(mesh.material_ids == m_id):
            continue
        out.append(f"*MATERIAL, NAME=MAT{m_id}\n*ELASTIC\n{mat.E_Pa:.12e}, {mat.nu:.6f}\n"
                   f"*DENSITY\n{mat.rho_kg_per_m3:.12e}\n** Rayleigh alpha = 0, beta = {mat.beta_s:.12e} s\n"
                   f"*SOLID SECTION, ELSET=M{m_id}, MATERIAL=MAT{m_id}\n\n")
    # grounded springs: SPRING1 per DOF component and value
    Kb = model.parts.K_ballast
    for g, (dof, k) in enumerate(_diag_groups(Kb)):
        for comp in range(3):
            sel = dof[dof % 3 == comp]
            if not len(sel):
                continue
            conn = np.column_stack([np.arange(eid, eid + len(sel)), sel // 3 + 1])
            out.append(f"*ELEMENT, TYPE=SPRING1, ELSET=KB{g}_{comp + 1}\n" + _rows(conn, "%d, %d"))
            out.append(f"*SPRING, ELSET=KB{g}_{comp + 1}\n{comp + 1}\n{k:.12e}\n")
            eid += len(sel)
    # two-node springs (the fastening clamps, pipeline.fe.track_model.fastening_clips):
    # SPRING2 between the DOFs of one component, grouped by component and stiffness
    clips = getattr(model, "clips", None)
    if clips is not None and len(clips):
        comp_r, comp_s = clips.dof_rail.to_numpy() % 3, clips.dof_seat.to_numpy() % 3
        if np.any(comp_r != comp_s):
            raise ValueError("two-node springs must join the same DOF component of both nodes")
        keys = np.column_stack([comp_r, clips.k_N_per_m.to_numpy()])
        for g, (comp, k) in enumerate(np.unique(keys, axis=0)):
            sel = (comp_r == comp) & (clips.k_N_per_m.to_numpy() == k)
            conn = np.column_stack([np.arange(eid, eid + sel.sum()), clips.dof_rail.to_numpy()[sel] // 3 + 1,
                                    clips.dof_seat.to_numpy()[sel] // 3 + 1])
            c = int(comp) + 1
            out.append(f"*ELEMENT, TYPE=SPRING2, ELSET=KC{g}\n" + _rows(conn, "%d, %d, %d"))
            out.append(f"*SPRING, ELSET=KC{g}\n{c}, {c}\n{k:.12e}\n")
            eid += int(sel.sum())
    # dashpots to fixed ground nodes (one ground node per damped node)
    Cd = (model.parts.C_ballast + model.parts.C_ends).tocsr()
    groups = _diag_groups(Cd)
    damped = np.unique(np.concatenate([d // 3 for d, _ in groups])) if groups else np.zeros(0, int)
    ground = {n: mesh.n_nodes + 1 + i for i, n in enumerate(damped)}
    if len(damped):
        gid = np.array([ground[n] for n in damped])
        out.append("*NODE, NSET=NGROUND\n" + _rows(np.column_stack([gid, mesh.nodes_m[damped]]),
                                                    "%d, %.12e, %.12e, %.12e"))
    for g, (dof, c) in enumerate(groups):
        for comp in range(3):
            sel = dof[dof % 3 == comp]
            if not len(sel):
                continue
            gn = np.array([ground[n] for n in sel // 3])
            conn = np.column_stack([np.arange(eid, eid + len(sel)), sel // 3 + 1, gn])
            out.append(f"*ELEMENT, TYPE=DASHPOTA, ELSET=CD{g}_{comp + 1}\n" + _rows(conn, "%d, %d, %d"))
            out.append(f"*DASHPOT, ELSET=CD{g}_{comp + 1}\n{comp + 1}, {comp + 1}\n\n{c:.12e}\n")
            eid += len(sel)
    out.append("*BOUNDARY\n")
    if len(damped):
        out.append("NGROUND, 1, 3\n")
    fixed = np.asarray(model.fixed_dofs, dtype=int)
    if len(fixed):
        out.append(_rows(np.column_stack([fixed // 3 + 1, fixed % 3 + 1, fixed % 3 + 1]), "%d, %d, %d"))
    out.append(f"*STEP\n*FREQUENCY, SOLVER=SPOOLES\n{int(n_modes)}\n*END STEP\n")
    path.write_text("".join(out))
    return path


def read_ccx_frequencies_hz(dat_path) -> np.ndarray:
    """Natural frequencies (Hz) from a CalculiX .dat file's eigenvalue output table."""
    text = Path(dat_path).read_text()
    i = text.find("E I G E N V A L U E   O U T P U T")
    if i < 0:
        raise ValueError(f"dat_path: no eigenvalue output in {dat_path}")
    freqs = []
    for line in text[i:].splitlines()[1:]:
        parts = line.split()
        if len(parts) == 5 and parts[0].isdigit():
            freqs.append(float(parts[3]))  # mode, eigenvalue, rad/time, cycles/time, imag
        elif freqs and not parts:
            break
        elif freqs and parts and not parts[0].isdigit():
            break
    return np.array(freqs)
