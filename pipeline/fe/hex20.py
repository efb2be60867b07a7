"""20-node serendipity hexahedron (quadratic, "C3D20"): shape functions, stiffness, mass.

Reference cell [-1, 1]^3, Abaqus/CalculiX C3D20 node order: corners 0..7 as
:data:`pipeline.fe.hex8.NODE_XI`, then the mid-edge nodes of the edges
:data:`EDGES` (8: 0-1, 9: 1-2, 10: 2-3, 11: 3-0, 12: 4-5, 13: 5-6, 14: 6-7, 15: 7-4,
16: 0-4, 17: 1-5, 18: 2-6, 19: 3-7).

Shape functions (Zienkiewicz & Taylor, The Finite Element Method vol. 1, sec. 6.6;
Bathe, Finite Element Procedures, table 5.6): corner a
``N_a = (1 + xi xi_a)(1 + eta eta_a)(1 + zeta zeta_a)(xi xi_a + eta eta_a + zeta zeta_a - 2) / 8``,
mid-edge node with xi_a = 0: ``N_a = (1 - xi^2)(1 + eta eta_a)(1 + zeta zeta_a) / 4``
(likewise for the other axes). The element is conforming (C0, complete quadratic plus
the serendipity cubic terms), so it passes the patch test on any straight-sided mesh
and its energy converges from below in displacement; a linearly varying bending moment
is represented exactly on a rectangular element (no shear locking as in the
trilinear one). Integration 3x3x3 Gauss (full; 2x2x2 would leave zero-energy modes).

All kernels work on every element at once: arrays are shaped ``(n_el, n_gp, ...)``;
the strain-displacement and elasticity conventions are those of :mod:`pipeline.fe.hex8`
(Voigt ``[xx, yy, zz, xy, yz, zx]``, engineering shear).
"""

from __future__ import annotations

import numpy as np

from pipeline.fe.hex8 import NODE_XI as CORNER_XI
from pipeline.fe.hex8 import gauss_points, inverse_jacobian, jacobian, strain_matrix

__all__ = ["NODE_XI", "EDGES", "N_NODES", "shape_functions", "shape_derivatives", "jacobian",
           "element_kinematics", "stiffness", "mass", "GAUSS_PER_AXIS"]

#: Corner pairs of the 12 edges, in the order of the mid-edge nodes 8..19.
EDGES = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4],
                  [0, 4], [1, 5], [2, 6], [3, 7]])
#: Reference coordinates of the 20 nodes, shape (20, 3).
NODE_XI = np.vstack([CORNER_XI, 0.5 * (CORNER_XI[EDGES[:, 0]] + CORNER_XI[EDGES[:, 1]])])
N_NODES = 20
#: Gauss points per axis of the stiffness and mass integration.
GAUSS_PER_AXIS = 3

_CORNER = np.arange(8)
_MID = np.arange(8, 20)
# for each mid-edge node: the axis along its edge (where its xi_a is 0)
_MID_AXIS = np.argmax(NODE_XI[_MID] == 0, axis=1)


def shape_functions(xi: np.ndarray) -> np.ndarray:
    """Serendipity shape functions N_a(xi), a = 0..19.

    Parameters
    ----------
    xi : ndarray, shape (..., 3)
        Reference coordinates.

    Returns
    -------
    ndarray, shape (..., 20)
        They sum to 1 and reproduce any quadratic-serendipity field.
    """
    xi = np.asarray(xi, dtype=float)
    out = np.empty(xi.shape[:-1] + (20,))
    f = 1.0 + xi[..., None, :] * NODE_XI[_CORNER]                # (..., 8, 3)
    s = (xi[..., None, :] * NODE_XI[_CORNER]).sum(-1) - 2.0      # (..., 8)
    out[..., _CORNER] = f.prod(-1) * s / 8.0
    for k in range(3):
        m = _MID[_MID_AXIS == k]
        o = [j for j in range(3) if j != k]
        out[..., m] = ((1.0 - xi[..., None, k] ** 2)
                       * (1.0 + xi[..., None, o[0]] * NODE_XI[m, o[0]])
                       * (1.0 + xi[..., None, o[1]] * NODE_XI[m, o[1]])) / 4.0
    return out


def shape_derivatives(xi: np.ndarray) -> np.ndarray:
    """Derivatives dN_a/dxi_k of the serendipity shape functions.

    Parameters
    ----------
    xi : ndarray, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 20, 3)
    """
    xi = np.asarray(xi, dtype=float)
    d = np.empty(xi.shape[:-1] + (20, 3))
    a = NODE_XI[_CORNER]
    f = 1.0 + xi[..., None, :] * a                               # (..., 8, 3)
    s = (xi[..., None, :] * a).sum(-1) - 2.0                     # (..., 8)
    for k in range(3):
        o = [j for j in range(3) if j != k]
        fo = f[..., o[0]] * f[..., o[1]]
        # d/dxi_k [f_k * fo * s] / 8 = a_k * fo * (s + f_k) / 8
        d[..., _CORNER, k] = a[:, k] * fo * (s + f[..., k]) / 8.0
    for k in range(3):                    # mid-edge nodes whose edge runs along axis k
        m = _MID[_MID_AXIS == k]
        o = [j for j in range(3) if j != k]
        g0 = 1.0 + xi[..., None, o[0]] * NODE_XI[m, o[0]]
        g1 = 1.0 + xi[..., None, o[1]] * NODE_XI[m, o[1]]
        b = 1.0 - xi[..., None, k] ** 2
        d[..., m, k] = -2.0 * xi[..., None, k] * g0 * g1 / 4.0
        d[..., m, o[0]] = b * NODE_XI[m, o[0]] * g1 / 4.0
        d[..., m, o[1]] = b * g0 * NODE_XI[m, o[1]] / 4.0
    return d


def element_kinematics(coords_m: np.ndarray, xi: np.ndarray):
    """Strain-displacement matrices and det J at the reference points ``xi``.

    Parameters
    ----------
    coords_m : ndarray, shape (n_el, 20, 3)
        Nodal coordinates, m.
    xi : ndarray, shape (n_p, 3)

    Returns
    -------
    B : ndarray, shape (n_el, n_p, 6, 60), 1/m
    detJ : ndarray, shape (n_el, n_p), m^3 per unit reference volume
    """
    coords_m = np.asarray(coords_m, dtype=float)
    if coords_m.ndim != 3 or coords_m.shape[1:] != (20, 3):
        raise ValueError(f"coords_m must have shape (n_el, 20, 3), got {coords_m.shape}")
    dN = shape_derivatives(xi)
    Jinv, detJ = inverse_jacobian(coords_m, dN)
    return strain_matrix(dN[None] @ np.swapaxes(Jinv, 2, 3)), detJ


def stiffness(coords_m: np.ndarray, D_Pa: np.ndarray) -> np.ndarray:
    """Element stiffness matrices K = int B^T D B dV (3x3x3 Gauss), all elements at once.

    Parameters
    ----------
    coords_m : ndarray, shape (n_el, 20, 3)
        Nodal coordinates, m.
    D_Pa : ndarray, shape (6, 6) or (n_el, 6, 6)
        Elasticity matrix, Pa (:func:`pipeline.fe.hex8.isotropic_elasticity`).

    Returns
    -------
    ndarray, shape (n_el, 60, 60), N/m; DOFs node-major ``[u_x0, u_y0, u_z0, u_x1, ...]``.
    """
    xi, w = gauss_points(GAUSS_PER_AXIS)
    B, detJ = element_kinematics(coords_m, xi)
    n_el, n_gp = detJ.shape
    D = np.broadcast_to(np.asarray(D_Pa, dtype=float), (n_el, 6, 6))
    Bw = np.swapaxes((B * (w * detJ)[..., None, None]).reshape(n_el, n_gp * 6, 60), 1, 2)
    DB = (D[:, None] @ B).reshape(n_el, n_gp * 6, 60)
    K = Bw @ DB
    return 0.5 * (K + np.swapaxes(K, 1, 2))


def mass(coords_m: np.ndarray, rho_kg_per_m3) -> np.ndarray:
    """Consistent mass matrices M = rho int N^T N dV (3x3x3 Gauss, exact on parallelepipeds).

    Parameters
    ----------
    coords_m : ndarray, shape (n_el, 20, 3)
    rho_kg_per_m3 : float or ndarray, shape (n_el,)

    Returns
    -------
    ndarray, shape (n_el, 60, 60), kg.
    """
    rho = np.asarray(rho_kg_per_m3, dtype=float)
    if np.any(~(rho >= 0)):
        raise ValueError(f"rho_kg_per_m3 must be >= 0, got {rho_kg_per_m3}")
    xi, w = gauss_points(GAUSS_PER_AXIS)
    N = shape_functions(xi)
    detJ = np.linalg.det(jacobian(np.asarray(coords_m, float), shape_derivatives(xi)))
    Ms = np.einsum("eg,ga,gb->eab", detJ * w, N, N) * np.broadcast_to(rho, detJ.shape[:1])[:, None, None]
    M = np.zeros((Ms.shape[0], 20, 3, 20, 3))
    for k in range(3):
        M[:, :, k, :, k] = Ms
    return M.reshape(-1, 60, 60)
