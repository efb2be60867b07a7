"""Vectorised assembly of sparse stiffness, mass and Rayleigh damping matrices.

Element matrices for all elements are built at once (in chunks to bound memory) by
:mod:`pipeline.fe.hex8` (8-node meshes) or :mod:`pipeline.fe.hex20` (20-node meshes),
scattered as COO triplets and summed into CSR. DOF ``3*n + c`` is component c (x, y, z)
of node n. :func:`element_stiffness` / :func:`element_mass` are the one dispatch on the
element type (by the node count of the coordinates passed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from pipeline.fe import hex8, hex20
from pipeline.fe.mesh import HexMesh

__all__ = [
    "Material", "assemble", "element_dofs", "element_matrices", "face_load", "rayleigh_beta",
    "spring_matrix",
]


@dataclass(frozen=True)
class Material:
    """Isotropic linear-elastic material with stiffness-proportional Rayleigh damping.

    Attributes
    ----------
    E_Pa : float
        Young's modulus, Pa.
    nu : float
        Poisson's ratio.
    rho_kg_per_m3 : float
        Density, kg/m^3.
    beta_s : float
        Stiffness-proportional Rayleigh coefficient, s (C = beta K); see
        :func:`rayleigh_beta`.
    """

    E_Pa: float
    nu: float
    rho_kg_per_m3: float
    beta_s: float = 0.0

    def __post_init__(self):
        hex8.isotropic_elasticity(self.E_Pa, self.nu)  # validates E and nu
        if not self.rho_kg_per_m3 >= 0:
            raise ValueError(f"rho_kg_per_m3 must be >= 0, got {self.rho_kg_per_m3}")
        if not self.beta_s >= 0:
            raise ValueError(f"beta_s must be >= 0, got {self.beta_s}")


def rayleigh_beta(eta: float, omega_rad_per_s: float) -> float:
    """Stiffness-proportional Rayleigh coefficient giving modal damping eta/2 at omega.

    With C = beta K (alpha = 0), zeta(omega) = beta omega / 2; zeta(omega_i) = eta / 2
    requires beta = eta / omega_i (Pillai et al. 2022; Chopra, Dynamics of
    Structures, sec. 11.4).

    Parameters
    ----------
    eta : float
        Loss factor, >= 0.
    omega_rad_per_s : float
        Angular frequency where zeta = eta/2, rad/s, > 0.

    Returns
    -------
    float
        beta in s.
    """
    if not eta >= 0:
        raise ValueError(f"eta must be >= 0, got {eta}")
    if not omega_rad_per_s > 0:
        raise ValueError(f"omega_rad_per_s must be > 0, got {omega_rad_per_s}")
    return eta / omega_rad_per_s


def element_dofs(elements: np.ndarray) -> np.ndarray:
    """Global DOF numbers per element, shape (n_el, 3 * nodes per element), node-major."""
    el = np.asarray(elements)
    return (3 * el[:, :, None] + np.arange(3)).reshape(len(el), 3 * el.shape[1])


def element_stiffness(coords_m: np.ndarray, D_Pa: np.ndarray, formulation: str = "incompatible") -> np.ndarray:
    """Element stiffness matrices (n_el, 3n, 3n), N/m, of 8-node (``formulation`` of
    :func:`pipeline.fe.hex8.stiffness`) or 20-node (:func:`pipeline.fe.hex20.stiffness`,
    ``formulation`` ignored: the serendipity element needs no incompatible modes)
    hexahedra, chosen by the node count of ``coords_m`` (n_el, n, 3)."""
    n = np.shape(coords_m)[1]
    if n == 8:
        return hex8.stiffness(coords_m, D_Pa, formulation)
    if n == 20:
        return hex20.stiffness(coords_m, D_Pa)
    raise ValueError(f"coords_m: elements must have 8 or 20 nodes, got {n}")


def element_mass(coords_m: np.ndarray, rho_kg_per_m3) -> np.ndarray:
    """Consistent element mass matrices (n_el, 3n, 3n), kg, of 8- or 20-node hexahedra."""
    n = np.shape(coords_m)[1]
    if n == 8:
        return hex8.mass(coords_m, rho_kg_per_m3)
    if n == 20:
        return hex20.mass(coords_m, rho_kg_per_m3)
    raise ValueError(f"coords_m: elements must have 8 or 20 nodes, got {n}")


def element_matrices(mesh: HexMesh, materials, formulation: str = "incompatible",
                     element_ids=None):
    """Element stiffness and mass matrices of (a subset of) the mesh.

    Parameters
    ----------
    mesh : HexMesh
    materials : sequence of Material
        Indexed by ``mesh.material_ids``.
    formulation : {"incompatible", "full"}
    element_ids : array of int, optional
        Subset of elements (default all).

    Returns
    -------
    Ke : ndarray (n, 3k, 3k), N/m (k = 8 or 20 nodes per element)
    Me : ndarray (n, 3k, 3k), kg
    """
    ids = np.arange(len(mesh.elements)) if element_ids is None else np.asarray(element_ids)
    E, nu, rho, _ = material_arrays(mesh, materials)
    X = mesh.nodes_m[mesh.elements[ids]]
    D = hex8.isotropic_elasticity(E[ids], nu[ids])
    return element_stiffness(X, D, formulation), element_mass(X, rho[ids])


def assemble(mesh: HexMesh, materials, formulation: str = "incompatible",
             chunk: int = 4096):
    """Global stiffness, mass and damping matrices.

    Parameters
    ----------
    mesh : HexMesh
    materials : sequence of Material
        One per material id; ``mesh.material_ids`` index this sequence.
    formulation : {"incompatible", "full"}
        Element formulation, see :mod:`pipeline.fe.hex8`.
    chunk : int
        Elements per vectorised batch (bounds memory; ~30 kB per 8-node element, ~10x
        that per 20-node element, whose batches are cut to chunk / 8).

    Returns
    -------
    K : csr_matrix (n_dof, n_dof), N/m
    M : csr_matrix (n_dof, n_dof), kg (consistent)
    C : csr_matrix (n_dof, n_dof), N s/m; sum over materials of beta_m K_m.
    """
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    E, nu, rho, beta = material_arrays(mesh, materials)
    n_el = len(mesh.elements)
    edofs = element_dofs(mesh.elements)
    nd = edofs.shape[1]
    nn = nd * nd
    if nd > 24:
        chunk = max(1, chunk // 8)
    rows = np.repeat(edofs, nd, axis=1).reshape(-1)
    cols = np.tile(edofs, (1, nd)).reshape(-1)
    kv = np.empty(n_el * nn)
    mv = np.empty(n_el * nn)
    for s in range(0, n_el, chunk):
        ids = np.arange(s, min(s + chunk, n_el))
        X = mesh.nodes_m[mesh.elements[ids]]
        Ke = element_stiffness(X, hex8.isotropic_elasticity(E[ids], nu[ids]), formulation)
        kv[s * nn:(ids[-1] + 1) * nn] = Ke.reshape(-1)
        mv[s * nn:(ids[-1] + 1) * nn] = element_mass(X, rho[ids]).reshape(-1)
    n = mesh.n_dof
    K = _to_csr(kv, rows, cols, n)
    M = _to_csr(mv, rows, cols, n)
    C = _to_csr(kv * np.repeat(beta, nn), rows, cols, n)
    return K, M, C


def _to_csr(vals, rows, cols, n):
    A = sp.coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr()
    A.sum_duplicates()
    A.eliminate_zeros()
    return A


def material_arrays(mesh: HexMesh, materials):
    """Per element: Young's modulus (Pa), Poisson's ratio, density (kg/m^3) and the
    Rayleigh stiffness coefficient beta (s) of its material, as four (n_elements,) arrays."""
    mats = list(materials)
    if not mats or not all(isinstance(m, Material) for m in mats):
        raise ValueError("materials must be a non-empty sequence of Material")
    mid = np.asarray(mesh.material_ids)
    if mid.size and (mid.min() < 0 or mid.max() >= len(mats)):
        raise ValueError(f"mesh.material_ids reach {mid.max()} but only {len(mats)} materials given")
    tab = np.array([[m.E_Pa, m.nu, m.rho_kg_per_m3, m.beta_s] for m in mats])[mid]
    return tab[:, 0], tab[:, 1], tab[:, 2], tab[:, 3]


def spring_matrix(n_dof: int, dofs, k_N_per_m) -> sp.csr_matrix:
    """Diagonal matrix of grounded springs (or dashpots) on the given DOFs.

    Parameters
    ----------
    n_dof : int
    dofs : array of int
        DOF numbers; repeated DOFs add up.
    k_N_per_m : float or array like dofs
        Spring stiffness N/m (or dashpot N s/m), >= 0.

    Returns
    -------
    csr_matrix (n_dof, n_dof)
    """
    d = np.asarray(dofs, dtype=np.int64).reshape(-1)
    k = np.broadcast_to(np.asarray(k_N_per_m, dtype=float), d.shape)
    if np.any(k < 0):
        raise ValueError("k_N_per_m must be >= 0")
    if d.size and (d.min() < 0 or d.max() >= n_dof):
        raise ValueError(f"dofs must lie in 0..{n_dof - 1}")
    return sp.coo_matrix((k, (d, d)), shape=(n_dof, n_dof)).tocsr()


def face_load(mesh: HexMesh, node_ids, traction_Pa, normal_axis: int, lumped: bool = False) -> np.ndarray:
    """Nodal forces of a uniform traction on a planar face of the mesh.

    The face is made of element faces whose nodes (4 corners; on a 20-node mesh also the
    4 mid-edge nodes) are all in ``node_ids``. Each face is integrated exactly: bilinear
    quads by 2x2 Gauss, 8-node serendipity quads by 3x3 Gauss.

    Parameters
    ----------
    mesh : HexMesh
    node_ids : array of int
        Nodes of the loaded face (e.g. a node set).
    traction_Pa : 3 floats
        Traction vector, Pa.
    normal_axis : int
        Axis (0, 1, 2) normal to the face; its area is measured in the other two.
    lumped : bool
        Row-sum-free HRZ lumping (Hinton, Rock & Zienkiewicz 1976): each face's area is
        shared in proportion to int N_a^2, so every node gets a positive share (the
        consistent 8-node face load is negative at the corners; dashpots need >= 0). On
        bilinear faces it is the consistent load (equal quarters on a parallelogram).

    Returns
    -------
    ndarray (n_dof,)
        Nodal force vector, N (the total is traction times area in both cases).
    """
    if normal_axis not in (0, 1, 2):
        raise ValueError(f"normal_axis must be 0, 1 or 2, got {normal_axis}")
    t = np.asarray(traction_Pa, dtype=float)
    if t.shape != (3,):
        raise ValueError(f"traction_Pa must be 3 values, got {traction_Pa}")
    quadratic = mesh.nodes_per_element == 20
    faces = _element_faces(mesh.elements)
    on = np.zeros(mesh.n_nodes, bool)
    on[np.asarray(node_ids)] = True
    f = faces[on[faces].all(axis=1)]
    f = f[np.unique(np.sort(f, axis=1), axis=0, return_index=True)[1]]
    ax = [a for a in range(3) if a != normal_axis]
    p = mesh.nodes_m[f][:, :, ax]  # (n_f, 4 or 8, 2)
    N, dNs, dNr, wg = _face_shape(quadratic)
    J = np.stack([np.einsum("ga,fai->fgi", dNs, p), np.einsum("ga,fai->fgi", dNr, p)], axis=-2)
    detJ = np.abs(np.linalg.det(J)) * wg  # (n_f, n_gp)
    if lumped and quadratic:
        d = np.einsum("fg,ga->fa", detJ, N ** 2)
        w = d / d.sum(axis=1, keepdims=True) * detJ.sum(axis=1, keepdims=True)
    else:
        w = np.einsum("fg,ga->fa", detJ, N)  # tributary areas, m^2
    F = np.zeros((mesh.n_nodes, 3))
    np.add.at(F, f.reshape(-1), (w.reshape(-1, 1) * t))
    return F.reshape(-1)


_FACES = np.array([[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])
# mid-edge nodes (C3D20 numbering) of each face's edges, in the order of its corners
_FACE_MID = np.array([[8, 9, 10, 11], [12, 13, 14, 15], [8, 17, 12, 16], [9, 18, 13, 17],
                      [10, 19, 14, 18], [11, 16, 15, 19]])
_QUAD_SGN = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)


def _face_shape(quadratic: bool):
    """Shape functions of a face quad at its Gauss points: (N, dN/ds, dN/dr, weights)."""
    g, wg = np.polynomial.legendre.leggauss(3 if quadratic else 2)
    s, r = (a.ravel() for a in np.meshgrid(g, g))
    w = np.outer(wg, wg).ravel()
    c = _QUAD_SGN
    if not quadratic:
        N = (1 + s[:, None] * c[:, 0]) * (1 + r[:, None] * c[:, 1]) / 4
        dNs = c[:, 0] * (1 + r[:, None] * c[:, 1]) / 4
        dNr = c[:, 1] * (1 + s[:, None] * c[:, 0]) / 4
        return N, dNs, dNr, w
    m = 0.5 * (c + np.roll(c, -1, axis=0))        # mid-edge points of the edges c_i -> c_i+1
    S, R = s[:, None], r[:, None]
    Nc = (1 + S * c[:, 0]) * (1 + R * c[:, 1]) * (S * c[:, 0] + R * c[:, 1] - 1) / 4
    dNcs = c[:, 0] * (1 + R * c[:, 1]) * (2 * S * c[:, 0] + R * c[:, 1]) / 4
    dNcr = c[:, 1] * (1 + S * c[:, 0]) * (S * c[:, 0] + 2 * R * c[:, 1]) / 4
    along_s = m[:, 0] == 0
    Nm = np.where(along_s, (1 - S ** 2) * (1 + R * m[:, 1]) / 2, (1 + S * m[:, 0]) * (1 - R ** 2) / 2)
    dNms = np.where(along_s, -S * (1 + R * m[:, 1]), m[:, 0] * (1 - R ** 2) / 2)
    dNmr = np.where(along_s, (1 - S ** 2) * m[:, 1] / 2, -R * (1 + S * m[:, 0]))
    return np.hstack([Nc, Nm]), np.hstack([dNcs, dNms]), np.hstack([dNcr, dNmr]), w


def _element_faces(elements):
    el = np.asarray(elements)
    if el.shape[1] == 20:
        return np.concatenate([el[:, _FACES], el[:, _FACE_MID]], axis=2).reshape(-1, 8)
    return el[:, _FACES].reshape(-1, 4)
