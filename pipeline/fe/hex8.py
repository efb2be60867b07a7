"""8-node hexahedron: shape functions, incompatible modes, element stiffness and mass.

Reference cell [-1, 1]^3 with the Abaqus/VTK node order::

    0 (-1,-1,-1)  1 (+1,-1,-1)  2 (+1,+1,-1)  3 (-1,+1,-1)
    4 (-1,-1,+1)  5 (+1,-1,+1)  6 (+1,+1,+1)  7 (-1,+1,+1)

Strain and stress use the Voigt order ``[xx, yy, zz, xy, yz, zx]`` with engineering
shear strains (gamma = 2 * epsilon).

Two formulations:

- ``"full"``: plain trilinear element, 2x2x2 Gauss integration (locks in bending).
- ``"incompatible"``: Wilson's 9 incompatible bubble modes ``(1 - xi_k^2)`` per
  displacement component (Wilson, Taylor, Doherty & Ghaboussi 1973), with Taylor's
  correction (Taylor, Beresford & Wilson 1976): the bubble derivatives are mapped with
  the centroid Jacobian and scaled by ``det J0 / det J`` so that their strain integrates
  to zero over any element. The element then passes the patch test on distorted meshes
  and represents pure bending exactly on parallelepipeds (the "C3D8I"-type element).
  The bubble amplitudes are condensed statically: ``K = Kuu - Kua Kaa^-1 Kau``.

All kernels work on every element at once: arrays are shaped ``(n_el, n_gp, ...)``.
"""

from __future__ import annotations

import numpy as np

#: Reference coordinates of the 8 nodes, shape (8, 3).
NODE_XI = np.array(
    [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
     [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], dtype=float)

FORMULATIONS = ("incompatible", "full")


def gauss_points(n_per_axis: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Tensor-product Gauss-Legendre rule on [-1, 1]^3.

    Parameters
    ----------
    n_per_axis : int
        Points per axis (2 integrates tri-cubic polynomials exactly).

    Returns
    -------
    xi : ndarray, shape (n_per_axis**3, 3)
        Reference coordinates of the points.
    w : ndarray, shape (n_per_axis**3,)
        Weights (they sum to 8, the reference volume).
    """
    if n_per_axis < 1:
        raise ValueError(f"n_per_axis must be >= 1, got {n_per_axis}")
    g, wg = np.polynomial.legendre.leggauss(n_per_axis)
    xi = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    w = np.einsum("i,j,k->ijk", wg, wg, wg).reshape(-1)
    return xi, w


def shape_functions(xi: np.ndarray) -> np.ndarray:
    """Trilinear shape functions N_a(xi) = (1 + xi xi_a)(1 + eta eta_a)(1 + zeta zeta_a) / 8.

    Parameters
    ----------
    xi : ndarray, shape (..., 3)
        Reference coordinates.

    Returns
    -------
    ndarray, shape (..., 8)
    """
    xi = np.asarray(xi, dtype=float)
    f = 1.0 + xi[..., None, :] * NODE_XI
    return f.prod(axis=-1) / 8.0


def shape_derivatives(xi: np.ndarray) -> np.ndarray:
    """Derivatives dN_a/dxi_k of the trilinear shape functions.

    Parameters
    ----------
    xi : ndarray, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 8, 3)
    """
    xi = np.asarray(xi, dtype=float)
    f = 1.0 + xi[..., None, :] * NODE_XI  # (..., 8, 3)
    d = np.empty(f.shape)
    d[..., 0] = NODE_XI[:, 0] * f[..., 1] * f[..., 2]
    d[..., 1] = NODE_XI[:, 1] * f[..., 0] * f[..., 2]
    d[..., 2] = NODE_XI[:, 2] * f[..., 0] * f[..., 1]
    return d / 8.0


def bubble_derivatives(xi: np.ndarray) -> np.ndarray:
    """Derivatives dP_m/dxi_k of the 3 incompatible modes P_m = 1 - xi_m^2.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Diagonal in (m, k): dP_m/dxi_m = -2 xi_m.
    """
    xi = np.asarray(xi, dtype=float)
    out = np.zeros(xi.shape[:-1] + (3, 3))
    idx = np.arange(3)
    out[..., idx, idx] = -2.0 * xi
    return out


def jacobian(coords_m: np.ndarray, dN_dxi: np.ndarray) -> np.ndarray:
    """Jacobian J_kj = d x_j / d xi_k for each element and point, for any node count
    (the 20-node element's too, :mod:`pipeline.fe.hex20`).

    Parameters
    ----------
    coords_m : ndarray, shape (n_el, n_nodes, 3)
        Nodal coordinates in m.
    dN_dxi : ndarray, shape (n_gp, n_nodes, 3)

    Returns
    -------
    ndarray, shape (n_el, n_gp, 3, 3)
    """
    # one matrix product over all elements and points (BLAS)
    n_el, (n_gp, n_nodes) = coords_m.shape[0], dN_dxi.shape[:2]
    J = np.swapaxes(dN_dxi, 1, 2).reshape(n_gp * 3, n_nodes) @ np.swapaxes(coords_m, 0, 1).reshape(n_nodes, n_el * 3)
    return J.reshape(n_gp, 3, n_el, 3).transpose(2, 0, 1, 3)


def inverse_jacobian(coords_m: np.ndarray, dN_dxi: np.ndarray, element_offset: int = 0):
    """(J^-1, det J) of every element at every point (:func:`jacobian`, :func:`inverse_3x3`):
    (n_el, n_gp, 3, 3) with J^-1[j, k] = d xi_j / d x_k, and (n_el, n_gp), m^3 per unit
    reference volume. ValueError naming the first inverted or degenerate element (det J
    <= 0), numbered from ``element_offset`` (the caller's numbering of a block)."""
    Jinv, detJ = inverse_3x3(jacobian(np.asarray(coords_m, dtype=float), dN_dxi))
    if not np.all(detJ > 0):
        bad = int(np.argmin(np.nan_to_num(detJ, nan=-1.0).min(axis=1)))
        raise ValueError(f"coords_m: element {element_offset + bad} has det J <= 0 (inverted or degenerate)")
    return Jinv, detJ


def inverse_3x3(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse and determinant of a stack of 3x3 matrices, (..., 3, 3) and (...,), by the
    adjugate (Cramer's rule): exact to round-off for the well-conditioned Jacobians of a
    valid mesh, and an order of magnitude faster than LAPACK per 3x3 matrix."""
    a = J
    c00 = a[..., 1, 1] * a[..., 2, 2] - a[..., 1, 2] * a[..., 2, 1]
    c01 = a[..., 1, 2] * a[..., 2, 0] - a[..., 1, 0] * a[..., 2, 2]
    c02 = a[..., 1, 0] * a[..., 2, 1] - a[..., 1, 1] * a[..., 2, 0]
    det = a[..., 0, 0] * c00 + a[..., 0, 1] * c01 + a[..., 0, 2] * c02
    adj = np.empty_like(a)
    adj[..., 0, 0], adj[..., 1, 0], adj[..., 2, 0] = c00, c01, c02
    adj[..., 0, 1] = a[..., 0, 2] * a[..., 2, 1] - a[..., 0, 1] * a[..., 2, 2]
    adj[..., 1, 1] = a[..., 0, 0] * a[..., 2, 2] - a[..., 0, 2] * a[..., 2, 0]
    adj[..., 2, 1] = a[..., 0, 1] * a[..., 2, 0] - a[..., 0, 0] * a[..., 2, 1]
    adj[..., 0, 2] = a[..., 0, 1] * a[..., 1, 2] - a[..., 0, 2] * a[..., 1, 1]
    adj[..., 1, 2] = a[..., 0, 2] * a[..., 1, 0] - a[..., 0, 0] * a[..., 1, 2]
    adj[..., 2, 2] = a[..., 0, 0] * a[..., 1, 1] - a[..., 0, 1] * a[..., 1, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        return adj / det[..., None, None], det


def isotropic_elasticity(E_Pa, nu) -> np.ndarray:
    """Isotropic elasticity matrix in Voigt order [xx, yy, zz, xy, yz, zx].

    Parameters
    ----------
    E_Pa : float or array, shape (n,)
        Young's modulus in Pa (> 0).
    nu : float or array, shape (n,)
        Poisson's ratio, -1 < nu < 0.5.

    Returns
    -------
    ndarray, shape (6, 6) or (n, 6, 6)
        Stress per engineering strain, Pa.
    """
    E = np.asarray(E_Pa, dtype=float)
    nu = np.asarray(nu, dtype=float)
    if np.any(~(E > 0)):
        raise ValueError(f"E_Pa must be > 0, got {E_Pa}")
    if np.any(~((nu > -1.0) & (nu < 0.5))):
        raise ValueError(f"nu must be in (-1, 0.5), got {nu}")
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    mu = E / (2 * (1 + nu))
    D = np.zeros(E.shape + (6, 6))
    D[..., :3, :3] = lam[..., None, None]
    idx = np.arange(3)
    D[..., idx, idx] += 2 * mu[..., None]
    D[..., idx + 3, idx + 3] = mu[..., None]
    return D


def strain_matrix(dN_dx: np.ndarray) -> np.ndarray:
    """Strain-displacement matrix B from spatial derivatives of any set of functions.

    Parameters
    ----------
    dN_dx : ndarray, shape (..., n_fun, 3)
        dN_a/dx_j for each function a. Displacement DOFs are ordered
        ``[u_x0, u_y0, u_z0, u_x1, ...]``.

    Returns
    -------
    ndarray, shape (..., 6, 3 * n_fun)
        Engineering strain [xx, yy, zz, xy, yz, zx] per DOF.
    """
    shp = dN_dx.shape[:-2]
    n = dN_dx.shape[-2]
    B = np.zeros(shp + (6, n, 3))
    dx, dy, dz = dN_dx[..., 0], dN_dx[..., 1], dN_dx[..., 2]
    B[..., 0, :, 0] = dx
    B[..., 1, :, 1] = dy
    B[..., 2, :, 2] = dz
    B[..., 3, :, 0] = dy
    B[..., 3, :, 1] = dx
    B[..., 4, :, 1] = dz
    B[..., 4, :, 2] = dy
    B[..., 5, :, 0] = dz
    B[..., 5, :, 2] = dx
    return B.reshape(shp + (6, 3 * n))


def element_kinematics(coords_m: np.ndarray, xi: np.ndarray, formulation: str = "incompatible",
                       element_offset: int = 0):
    """Compatible and incompatible B matrices and det J at given reference points.

    Parameters
    ----------
    coords_m : ndarray, shape (n_el, 8, 3)
        Nodal coordinates, m.
    xi : ndarray, shape (n_p, 3)
        Reference points (the same in every element).
    formulation : {"incompatible", "full"}
    element_offset : int
        Number of the first element in the error message of an inverted element (the
        caller's numbering when it passes a block of its elements).

    Returns
    -------
    B : ndarray, shape (n_el, n_p, 6, 24)
        Compatible strain per nodal displacement, 1/m.
    Ba : ndarray, shape (n_el, n_p, 6, 9) or None
        Taylor-corrected incompatible strain per bubble amplitude (None for "full").
    detJ : ndarray, shape (n_el, n_p)
        Jacobian determinant (volume scale, m^3 per unit reference volume).
    """
    _check_formulation(formulation)
    coords_m = np.asarray(coords_m, dtype=float)
    Jinv, detJ = inverse_jacobian(coords_m, shape_derivatives(xi), element_offset)
    dN_dx = shape_derivatives(xi)[None] @ np.swapaxes(Jinv, 2, 3)
    B = strain_matrix(dN_dx)
    if formulation == "full":
        return B, None, detJ
    J0inv, det0 = inverse_3x3(jacobian(coords_m, shape_derivatives(np.zeros((1, 3))))[:, 0])
    dP = bubble_derivatives(xi)  # (n_p, 3, 3)
    dP_dx = np.einsum("gmk,ejk->egmj", dP, J0inv) * (det0[:, None] / detJ)[..., None, None]
    return B, strain_matrix(dP_dx), detJ


#: Elements per block of :func:`stiffness`.
STIFFNESS_BLOCK = 1024


def stiffness(coords_m: np.ndarray, D_Pa: np.ndarray, formulation: str = "incompatible",
              return_recovery: bool = False):
    """Element stiffness matrices for all elements at once.

    Parameters
    ----------
    coords_m : ndarray, shape (n_el, 8, 3)
        Nodal coordinates, m.
    D_Pa : ndarray, shape (6, 6) or (n_el, 6, 6)
        Elasticity matrix per element, Pa.
    formulation : {"incompatible", "full"}
    return_recovery : bool
        Also return R (n_el, 9, 24) with bubble amplitudes ``a = R @ u_e``.

    Returns
    -------
    K : ndarray, shape (n_el, 24, 24)
        Element stiffness, N/m; 2x2x2 Gauss integration.
    R : ndarray, shape (n_el, 9, 24), only if ``return_recovery``
        (None for "full").
    """
    coords_m = np.asarray(coords_m, dtype=float)
    n_el = coords_m.shape[0]
    D = np.broadcast_to(np.asarray(D_Pa, dtype=float), (n_el, 6, 6))
    # in blocks of elements: the kinematics' temporaries (~7 kB an element) then stay in
    # cache and are not freshly mapped memory for every call (page faults cost more CPU
    # than the products on a large mesh)
    parts = [_stiffness_block(coords_m[i:i + STIFFNESS_BLOCK], D[i:i + STIFFNESS_BLOCK], formulation, i)
             for i in range(0, max(n_el, 1), STIFFNESS_BLOCK)]
    K = np.concatenate([p[0] for p in parts])
    if not return_recovery:
        return K
    return K, (None if formulation == "full" else np.concatenate([p[1] for p in parts]))


def _stiffness_block(coords_m, D, formulation, first):
    xi, w = gauss_points(2)
    B, Ba, detJ = element_kinematics(coords_m, xi, formulation, first)
    n_el, n_gp = detJ.shape
    wd = (w * detJ)[..., None, None]
    Bu = np.swapaxes((B * wd).reshape(n_el, n_gp * 6, 24), 1, 2)  # (n_el, 24, n_gp*6)
    DB = (D[:, None] @ B).reshape(n_el, n_gp * 6, 24)
    K = Bu @ DB
    R = None
    if formulation == "incompatible":
        DBa = (D[:, None] @ Ba).reshape(n_el, n_gp * 6, 9)
        Kua = Bu @ DBa
        Baw = np.swapaxes((Ba * wd).reshape(n_el, n_gp * 6, 9), 1, 2)
        Kaa = Baw @ DBa
        R = -np.linalg.solve(Kaa, np.swapaxes(Kua, 1, 2))
        K = K + Kua @ R
        K = 0.5 * (K + np.swapaxes(K, 1, 2))
    return K, R


def mass(coords_m: np.ndarray, rho_kg_per_m3) -> np.ndarray:
    """Consistent mass matrices M = rho * int N^T N dV for all elements.

    2x2x2 Gauss integration, exact for parallelepipeds (N^T N det J is at most
    tri-quadratic times a constant there).

    Parameters
    ----------
    coords_m : ndarray, shape (n_el, 8, 3)
    rho_kg_per_m3 : float or ndarray, shape (n_el,)

    Returns
    -------
    ndarray, shape (n_el, 24, 24), kg.
    """
    rho = np.asarray(rho_kg_per_m3, dtype=float)
    if np.any(~(rho >= 0)):
        raise ValueError(f"rho_kg_per_m3 must be >= 0, got {rho_kg_per_m3}")
    xi, w = gauss_points(2)
    N = shape_functions(xi)  # (n_gp, 8)
    detJ = inverse_3x3(jacobian(np.asarray(coords_m, float), shape_derivatives(xi)))[1]
    Ms = np.einsum("eg,ga,gb->eab", detJ * w, N, N) * np.broadcast_to(rho, detJ.shape[:1])[:, None, None]
    M = np.zeros((Ms.shape[0], 8, 3, 8, 3))
    for k in range(3):
        M[:, :, k, :, k] = Ms
    return M.reshape(-1, 24, 24)


def _check_formulation(formulation: str) -> None:
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation must be one of {FORMULATIONS}, got {formulation!r}")
