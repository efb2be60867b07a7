"""Strain and stress at arbitrary points inside hexahedral elements.

Points are located (element and reference coordinates) by a vectorised Newton inverse
map of the elements' corners (exact for 20-node elements too: their mid-edge nodes sit
at the edge midpoints, so their geometry map is the trilinear one); the strain there is
B(xi) u_e plus, for the incompatible-mode element, the contribution of the condensed
bubble modes recovered from u_e (so a bending element reports its exact linear strain,
not the parasitic compatible part alone). 20-node serendipity elements
(:mod:`pipeline.fe.hex20`) use their own B(xi); :func:`point_operators` is the one
dispatch on the element type for interpolation and strain.
Voigt order [xx, yy, zz, xy, yz, zx], engineering shear strain.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from pipeline.fe import hex8, hex20
from pipeline.fe.assembly import material_arrays, element_dofs
from pipeline.fe.mesh import HexMesh

__all__ = ["locate", "strain_at", "stress_at", "voigt_to_tensor"]


_MAX_CANDIDATES = 4096  # elements tried for a point before it is declared outside the mesh


def locate(mesh: HexMesh, points_m, n_candidates: int = 8, tol: float = 1e-8):
    """Element and reference coordinates containing each point.

    Parameters
    ----------
    mesh : HexMesh
    points_m : array (n_p, 3), m
    n_candidates : int
        Elements (nearest centroids) tried per point first; a point not found among
        them is tried with 8 times more, up to 4096.
    tol : float
        Tolerance on |xi| <= 1 + tol.

    Returns
    -------
    element_ids : ndarray of int (n_p,)
    xi : ndarray (n_p, 3)
        Reference coordinates in [-1, 1]^3.
    """
    p = np.atleast_2d(np.asarray(points_m, dtype=float))
    if p.shape[1] != 3:
        raise ValueError(f"points_m must have shape (n, 3), got {p.shape}")
    X = mesh.nodes_m[mesh.corners]
    tree = cKDTree(X.mean(axis=1))
    element_ids = np.full(len(p), -1)
    xi_found = np.zeros((len(p), 3))
    todo = np.arange(len(p))
    k = min(n_candidates, len(X))
    # The nearest centroids need not include the element that holds a point: beside a long
    # rail element, the centroids of small pad or baseplate elements are nearer to a point
    # on their common face. Points not found are tried again with 8 times more candidates.
    while todo.size:
        _, cand = tree.query(p[todo], k=k)
        cand = cand.reshape(len(todo), k)
        xi = _inverse_map(X[cand.reshape(-1)], np.repeat(p[todo], k, axis=0)).reshape(len(todo), k, 3)
        inside = np.all(np.abs(xi) <= 1 + tol, axis=-1)
        found = inside.any(axis=1)
        j = np.argmax(inside, axis=1)
        r = np.flatnonzero(found)
        element_ids[todo[r]] = cand[r, j[r]]
        xi_found[todo[r]] = xi[r, j[r]]
        todo = todo[~found]
        if todo.size and k >= min(len(X), _MAX_CANDIDATES):
            raise ValueError(f"points_m[{int(todo[0])}] = {p[todo[0]].tolist()} is not inside the mesh")
        k = min(8 * k, len(X), _MAX_CANDIDATES)
    return element_ids, np.clip(xi_found, -1.0, 1.0)


def _inverse_map(X, p, n_iter: int = 30):
    """Newton solve of x(xi) = p for each (element, point) pair."""
    xi = np.zeros((len(p), 3))
    for _ in range(n_iter):
        N = hex8.shape_functions(xi)
        r = np.einsum("na,naj->nj", N, X) - p
        J = np.einsum("nak,naj->nkj", hex8.shape_derivatives(xi), X)  # dx_j/dxi_k
        dxi = np.linalg.solve(np.swapaxes(J, 1, 2), r[..., None])[..., 0]
        xi = np.clip(xi - dxi, -3.0, 3.0)
        if np.max(np.abs(dxi)) < 1e-13:
            break
    return xi


def shape_functions_at(n_nodes: int, xi) -> np.ndarray:
    """Shape functions (n_p, n_nodes) at reference points of 8- or 20-node hexahedra."""
    if n_nodes == 8:
        return hex8.shape_functions(xi)
    if n_nodes == 20:
        return hex20.shape_functions(xi)
    raise ValueError(f"elements must have 8 or 20 nodes, got {n_nodes}")


def point_operators(X, xi, D_Pa, formulation: str = "incompatible"):
    """Interpolation and strain operators at one reference point per element.

    Parameters
    ----------
    X : ndarray (n_p, n, 3)
        Nodal coordinates of the element holding point p (n = 8 or 20), m.
    xi : ndarray (n_p, 3)
    D_Pa : ndarray (n_p, 6, 6)
        Elasticity of each element (needed to recover the incompatible modes), Pa.
    formulation : {"incompatible", "full"}
        Of 8-node elements (ignored for 20-node ones).

    Returns
    -------
    N : ndarray (n_p, n)
        Shape functions: u(xi) = N u_e per component.
    T : ndarray (n_p, 6, 3 n)
        Engineering strain per element DOF, 1/m: B + B_a R for the incompatible-mode
        hex8 (Wilson et al. 1973, Taylor's correction), B for the others.
    """
    X = np.asarray(X, dtype=float)
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    n = X.shape[1]
    if n == 20:
        J = np.einsum("nak,naj->nkj", hex20.shape_derivatives(xi), X)
        if np.any(np.linalg.det(J) <= 0):
            raise ValueError("element with det J <= 0 at a requested point")
        dN_dx = np.einsum("nak,njk->naj", hex20.shape_derivatives(xi), np.linalg.inv(J))
        return hex20.shape_functions(xi), hex8.strain_matrix(dN_dx)
    B, Ba, _ = _kinematics_at(X, xi, formulation)
    if formulation == "incompatible":
        _, R = hex8.stiffness(X, D_Pa, formulation, return_recovery=True)
        B = B + Ba @ R
    return hex8.shape_functions(xi), B


def strain_at(mesh: HexMesh, materials, u_m, element_ids, xi,
              formulation: str = "incompatible") -> np.ndarray:
    """Engineering strain (Voigt) at reference points of given elements.

    Parameters
    ----------
    mesh : HexMesh
        8- or 20-node elements.
    materials : sequence of Material
        Needed to recover the incompatible modes (their condensation depends on D).
    u_m : ndarray (n_dof,) or (n_dof, n_cases)
        Nodal displacements, m.
    element_ids : array of int (n_p,)
    xi : array (n_p, 3)
    formulation : {"incompatible", "full"}
        Must match the one used to compute u (8-node elements only).

    Returns
    -------
    ndarray (n_p, 6) or (n_p, 6, n_cases), dimensionless.
    """
    eid = np.asarray(element_ids, dtype=np.int64)
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    if xi.shape != (len(eid), 3):
        raise ValueError(f"xi must have shape ({len(eid)}, 3), got {xi.shape}")
    u = np.asarray(u_m, dtype=float)
    if u.shape[0] != mesh.n_dof:
        raise ValueError(f"u_m must have n_dof = {mesh.n_dof} rows, got {u.shape[0]}")
    uel = u[element_dofs(mesh.elements[eid])]  # (n_p, 3 n[, n_c])
    if uel.ndim == 2:
        uel = uel[..., None]
    X = mesh.nodes_m[mesh.elements[eid]]
    E, nu, _, _ = material_arrays(mesh, materials)
    _, T = point_operators(X, xi, hex8.isotropic_elasticity(E[eid], nu[eid]), formulation)
    eps = T @ uel
    return eps[..., 0] if np.ndim(u_m) == 1 else eps


def _kinematics_at(X, xi, formulation):
    """B and Ba for one reference point per 8-node element (point p in element p)."""
    J = np.einsum("nak,naj->nkj", hex8.shape_derivatives(xi), X)
    detJ = np.linalg.det(J)
    if np.any(detJ <= 0):
        raise ValueError("element with det J <= 0 at a requested point")
    dN_dx = np.einsum("nak,njk->naj", hex8.shape_derivatives(xi), np.linalg.inv(J))
    B = hex8.strain_matrix(dN_dx)
    Ba = None
    if formulation == "incompatible":
        J0 = np.einsum("ak,naj->nkj", hex8.shape_derivatives(np.zeros(3)), X)
        dP = np.einsum("nmk,njk->nmj", hex8.bubble_derivatives(xi), np.linalg.inv(J0))
        Ba = hex8.strain_matrix(dP * (np.linalg.det(J0) / detJ)[:, None, None])
    return B, Ba, detJ


def stress_at(mesh: HexMesh, materials, u_m, element_ids, xi,
              formulation: str = "incompatible") -> np.ndarray:
    """Cauchy stress (Voigt [xx, yy, zz, xy, yz, zx]) at points, Pa.

    sigma = D(E, nu) eps with the element's material; see :func:`strain_at`.
    """
    eps = strain_at(mesh, materials, u_m, element_ids, xi, formulation)
    E, nu, _, _ = material_arrays(mesh, materials)
    eid = np.asarray(element_ids, dtype=np.int64)
    D = hex8.isotropic_elasticity(E[eid], nu[eid])
    return np.einsum("pij,pj...->pi...", D, eps)


def voigt_to_tensor(v, engineering: bool = True) -> np.ndarray:
    """(..., 6) Voigt [xx, yy, zz, xy, yz, zx] to symmetric (..., 3, 3) tensors.

    Parameters
    ----------
    v : array (..., 6)
    engineering : bool
        True for strains with engineering shear (tensor shear = gamma / 2), False for
        stresses.
    """
    v = np.asarray(v, dtype=float)
    if v.shape[-1] != 6:
        raise ValueError(f"v must have last dimension 6, got {v.shape}")
    s = 0.5 if engineering else 1.0
    T = np.empty(v.shape[:-1] + (3, 3))
    T[..., 0, 0], T[..., 1, 1], T[..., 2, 2] = v[..., 0], v[..., 1], v[..., 2]
    T[..., 0, 1] = T[..., 1, 0] = s * v[..., 3]
    T[..., 1, 2] = T[..., 2, 1] = s * v[..., 4]
    T[..., 0, 2] = T[..., 2, 0] = s * v[..., 5]
    return T
