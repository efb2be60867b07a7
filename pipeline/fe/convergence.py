"""Mesh convergence of the FE track model's point receptance (issue 21 point 1).

A mesh family scales the four element sizes of the rail meshes (``fe.section_element_size_m``,
``fe.far_rail_section_element_size_m``, ``fe.length_element_min_m``,
``fe.length_element_max_m``) by 1/r per level (:func:`mesh_overrides`); the substructure
(baseplates, sleepers) keeps its size. Per mesh the section-averaged point receptance
over the sleeper nearest the centre, vertical and lateral, is solved directly
(:func:`direct_point_receptance`). Three levels give the observed order of convergence and
the Richardson extrapolation (:func:`richardson`; Roache, "Quantification of uncertainty in
computational fluid dynamics", Annu. Rev. Fluid Mech. 29, 1997, eqs. 3-4):

    p = ln((H1 - H2) / (H2 - H3)) / ln r,   H_ext = H3 + (H3 - H2) / (r^p - 1),

H1 the coarsest. Where the differences change sign (oscillatory, typically a resonance
moving across the frequency between meshes) or grow with refinement (p <= 0: the meshes
are not in the asymptotic range) there is no order and the finest mesh is the reference. scripts/fe_mesh_convergence.py prints the table;
tests/fe/test_mesh_convergence_hotspot.py (validation tier) asserts what holds.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from pipeline.fe.receptance import load_weights
from pipeline.fe.solve import Factor
from pipeline.fe.track_model import build_track_fe

__all__ = ["MESH_SIZE_KEYS", "MESH_BASES", "mesh_overrides", "richardson", "direct_point_receptance",
           "hotspot_receptance", "convergence_table"]

#: The ``fe`` keys a mesh family scales.
MESH_SIZE_KEYS = ("section_element_size_m", "far_rail_section_element_size_m", "length_element_min_m",
                  "length_element_max_m")
#: Base element sizes (m) of the families, in MESH_SIZE_KEYS order: "default" is the
#: default config's mesh, "q-coarse" the coarser base of the 20-node studies.
MESH_BASES = {
    "default": (0.025, 0.04, 0.075, 0.20),
    "q-coarse": (0.04, 0.05, 0.15, 0.30),
}


def mesh_overrides(base: str, ratio: float, level: int) -> dict:
    """Config overrides of mesh ``level`` of a family: the base sizes (m) divided by
    ``ratio ** level`` (level 0 the base, 1 finer, -1 coarser)."""
    if base not in MESH_BASES:
        raise ValueError(f"base must be one of {tuple(MESH_BASES)}, got {base!r}")
    if not ratio > 1:
        raise ValueError(f"ratio must be > 1, got {ratio}")
    return {f"fe.{k}": v / ratio ** level for k, v in zip(MESH_SIZE_KEYS, MESH_BASES[base])}


def richardson(h, r: float) -> tuple[float, float]:
    """(observed order p, extrapolated value) of three values of a sequence refined by
    the ratio r (``h[0]`` the coarsest); (nan, nan) unless the two differences have one
    sign and shrink (monotone convergence, p > 0)."""
    h = np.asarray(h, dtype=float)
    if h.shape != (3,):
        raise ValueError(f"h must hold three values, got shape {h.shape}")
    d1, d2 = h[0] - h[1], h[1] - h[2]
    if d1 == 0 or d2 == 0 or np.sign(d1) != np.sign(d2) or abs(d2) >= abs(d1):
        # oscillating, or differences that grow with refinement (p <= 0): not in the
        # asymptotic range, no extrapolation
        return np.nan, np.nan
    p = float(np.log(d1 / d2) / np.log(r))
    return p, float(h[2] - d2 / (r ** p - 1))


def direct_point_receptance(model, frequency_hz, W) -> np.ndarray:
    """W^T (K + iωC − ω²M)⁻¹ W per frequency, (n_f, k, k), m/N: a direct sparse solve
    per frequency with the symmetric MMD ordering and diagonal pivots (the dynamic
    stiffness is complex symmetric; several times faster than COLAMD with partial
    pivoting on these meshes). W: (n_dof, k) sparse load weights."""
    Wd = W.toarray().astype(complex)
    out = []
    for w in 2 * np.pi * np.asarray(frequency_hz, dtype=float):
        A = (model.K + 1j * w * model.C - w ** 2 * model.M).tocsc()
        out.append(W.T @ Factor(A, "mmd").solve(Wd))
    return np.array(out)


def hotspot_receptance(config, layout, centre_x_m: float, frequency_hz, *, eta: float | None = None,
                       element_order: int = 1):
    """(model, |H| (n_f, 2)): the vertical and lateral section-averaged point receptance
    magnitude (m/N) over the sleeper nearest ``centre_x_m`` of the model built from
    ``config`` (its pad damping, or ``eta``)."""
    m = build_track_fe(config, layout, centre_x_m, eta=eta, element_order=element_order)
    x = m.receptance_points_m()[:1]
    W = sp.hstack([load_weights(m, x, d) for d in ("vertical", "lateral")]).tocsc()
    H = direct_point_receptance(m, frequency_hz, W)
    return m, np.abs(np.stack([H[:, 0, 0], H[:, 1, 1]], axis=1))


def convergence_table(H, ratio: float) -> list[tuple]:
    """Rows (direction index 0 vertical / 1 lateral, frequency index, order p or nan,
    reference value, error of each mesh against it in %) of H (levels, n_f, 2), the
    coarsest mesh first; the reference is Richardson's H_ext, or the finest mesh's value
    where the sequence is not monotone (or there are not three levels)."""
    H = np.asarray(H, dtype=float)
    rows = []
    for k in range(H.shape[2]):
        for i in range(H.shape[1]):
            h = H[:, i, k]
            p, ext = richardson(h, ratio) if len(h) == 3 else (np.nan, np.nan)
            ref = ext if np.isfinite(ext) else h[-1]
            rows.append((k, i, p, ref, 100 * (h / ref - 1)))
    return rows
