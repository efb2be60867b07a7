"""Hexahedral meshes: data class, quad-section extrusion, graded spacing, quality, merging.

A :class:`HexMesh` is a plain container of arrays. Cross-sections are :class:`QuadMesh`
objects in the (y, z) plane (y lateral, z vertical); :func:`extrude` sweeps them along
x into 8-node hexahedra with the node order of :mod:`pipeline.fe.hex8`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from pipeline.fe import hex8
from pipeline.fe.hex20 import EDGES

__all__ = [
    "HexMesh", "MeshQuality", "QuadMesh", "box_mesh", "dofs", "extrude", "graded_spacing",
    "mapped_block", "merge_coincident_nodes", "merge_quad_meshes", "mesh_quality",
    "rectangle_quads",
]


@dataclass(frozen=True)
class QuadMesh:
    """Quadrilateral mesh of a cross-section in the (y, z) plane.

    Attributes
    ----------
    nodes_m : ndarray, shape (n, 2)
        (y, z) coordinates in m.
    quads : ndarray of int, shape (n_q, 4)
        Node numbers, counter-clockwise seen from +x.
    material_ids : ndarray of int, shape (n_q,)
    """

    nodes_m: np.ndarray
    quads: np.ndarray
    material_ids: np.ndarray

    def __post_init__(self):
        _check_array("nodes_m", self.nodes_m, 2)
        _check_connectivity("quads", self.quads, 4, len(self.nodes_m))
        if np.shape(self.material_ids) != (len(self.quads),):
            raise ValueError(f"material_ids: need shape ({len(self.quads)},), got {np.shape(self.material_ids)}")


@dataclass(frozen=True)
class HexMesh:
    """Hexahedral mesh of 8-node (trilinear) or 20-node (serendipity) elements.

    Attributes
    ----------
    nodes_m : ndarray, shape (n, 3)
        (x, y, z) in m; x along the track, y lateral, z vertical.
    elements : ndarray of int, shape (n_el, 8) or (n_el, 20)
        Node numbers in the order of :data:`pipeline.fe.hex8.NODE_XI` (8 corners) or of
        :data:`pipeline.fe.hex20.NODE_XI` (the 8 corners first, then the 12 mid-edge
        nodes); :func:`quadratic_mesh` makes the second from the first.
    material_ids : ndarray of int, shape (n_el,)
    node_sets : dict of str -> ndarray of int
        Named node sets.
    """

    nodes_m: np.ndarray
    elements: np.ndarray
    material_ids: np.ndarray
    node_sets: dict = field(default_factory=dict)

    def __post_init__(self):
        _check_array("nodes_m", self.nodes_m, 3)
        _check_connectivity("elements", self.elements, (8, 20), len(self.nodes_m))
        if np.shape(self.material_ids) != (len(self.elements),):
            raise ValueError(f"material_ids: need shape ({len(self.elements)},), got {np.shape(self.material_ids)}")

    @property
    def n_nodes(self) -> int:
        return len(self.nodes_m)

    @property
    def nodes_per_element(self) -> int:
        """8 (trilinear hexahedra) or 20 (serendipity hexahedra)."""
        return int(np.shape(self.elements)[1])

    @property
    def corners(self) -> np.ndarray:
        """Corner node numbers per element, shape (n_el, 8) (the first 8 of either type)."""
        return np.asarray(self.elements)[:, :8]

    @property
    def n_dof(self) -> int:
        """Number of displacement DOFs (3 per node, ordered node-major)."""
        return 3 * len(self.nodes_m)

    def element_coords_m(self) -> np.ndarray:
        """Nodal coordinates per element, shape (n_el, nodes_per_element, 3), m."""
        return self.nodes_m[self.elements]

    def with_node_set(self, name: str, node_ids) -> "HexMesh":
        """Copy of the mesh with one more named node set."""
        ids = np.unique(np.asarray(node_ids, dtype=np.int64))
        if ids.size and (ids[0] < 0 or ids[-1] >= self.n_nodes):
            raise ValueError(f"node_ids for set {name!r} out of range 0..{self.n_nodes - 1}")
        return HexMesh(self.nodes_m, self.elements, self.material_ids, {**self.node_sets, name: ids})

    def nodes_where(self, mask_fn) -> np.ndarray:
        """Node numbers where ``mask_fn(x, y, z)`` (arrays in m) is True."""
        x, y, z = self.nodes_m.T
        return np.flatnonzero(mask_fn(x, y, z))


def dofs(node_ids, components=(0, 1, 2)) -> np.ndarray:
    """Global DOF numbers of nodes (3 per node, node-major: 3*node + component).

    Parameters
    ----------
    node_ids : array of int
    components : sequence of int in {0, 1, 2} (x, y, z)

    Returns
    -------
    ndarray of int, shape (len(node_ids) * len(components),)
    """
    c = np.asarray(components, dtype=np.int64)
    if np.any((c < 0) | (c > 2)):
        raise ValueError(f"components must be in {{0, 1, 2}}, got {components}")
    return (3 * np.asarray(node_ids, dtype=np.int64)[:, None] + c).reshape(-1)


def graded_spacing(x0_m: float, x1_m: float, h_min_m: float, h_max_m: float,
                   x_focus_m: float | None = None, growth: float = 1.2) -> np.ndarray:
    """1-D node coordinates from x0 to x1, size h_min at x_focus growing geometrically.

    Element length h(x) = min(h_max, h_min * growth**(|x - x_focus| / h_min)) is
    approximated by marching out from the focus in both directions, then each side is
    rescaled to end exactly at x0 and x1.

    Parameters
    ----------
    x0_m, x1_m : float
        Ends, x0 < x1.
    h_min_m, h_max_m : float
        Smallest (at the focus) and largest element lengths, 0 < h_min <= h_max.
    x_focus_m : float, optional
        Point of finest spacing, in [x0, x1]; None gives uniform spacing h_max.
    growth : float
        Ratio of neighbouring element lengths, >= 1.

    Returns
    -------
    ndarray, shape (n,)
        Strictly increasing coordinates, m, including x0 and x1 (and x_focus).
    """
    if not x1_m > x0_m:
        raise ValueError(f"x1_m must exceed x0_m, got {x0_m}, {x1_m}")
    if not 0 < h_min_m <= h_max_m:
        raise ValueError(f"need 0 < h_min_m <= h_max_m, got {h_min_m}, {h_max_m}")
    if growth < 1:
        raise ValueError(f"growth must be >= 1, got {growth}")
    if x_focus_m is None:
        n = max(1, int(np.ceil((x1_m - x0_m) / h_max_m)))
        return np.linspace(x0_m, x1_m, n + 1)
    if not x0_m <= x_focus_m <= x1_m:
        raise ValueError(f"x_focus_m must lie in [{x0_m}, {x1_m}], got {x_focus_m}")
    right = _march(x1_m - x_focus_m, h_min_m, h_max_m, growth)
    left = _march(x_focus_m - x0_m, h_min_m, h_max_m, growth)
    return np.concatenate([x_focus_m - left[::-1], x_focus_m + right[1:]])


def _march(length: float, h_min: float, h_max: float, growth: float) -> np.ndarray:
    """Offsets 0..length with element sizes h_min * growth**k capped at h_max."""
    if length <= 0:
        return np.zeros(1)
    n_grow = int(np.ceil(np.log(h_max / h_min) / np.log(growth))) if growth > 1 else 0
    h = np.minimum(h_min * growth ** np.arange(n_grow + 1), h_max)
    s = np.cumsum(h)
    if s[-1] < length:
        extra = int(np.ceil((length - s[-1]) / h_max))
        s = np.concatenate([s, s[-1] + h_max * np.arange(1, extra + 1)])
    n = max(1, int(np.searchsorted(s, length - 0.5 * h[0]) + 1))
    off = np.concatenate([[0.0], s[:n]])
    return off * (length / off[-1])


def extrude(section: QuadMesh, x_m: np.ndarray) -> HexMesh:
    """Sweep a cross-section quad mesh along x into hexahedra.

    Parameters
    ----------
    section : QuadMesh
        (y, z) mesh, quads counter-clockwise seen from +x.
    x_m : ndarray, shape (n_x,)
        Strictly increasing station coordinates, m.

    Returns
    -------
    HexMesh
        Node ``i * n_sec + j`` is section node j at station i. Node sets "x_min" and
        "x_max" hold the end faces.
    """
    x = np.asarray(x_m, dtype=float)
    if x.ndim != 1 or len(x) < 2 or np.any(np.diff(x) <= 0):
        raise ValueError("x_m must be a strictly increasing 1-D array of at least 2 stations")
    ns = len(section.nodes_m)
    yz = np.tile(section.nodes_m, (len(x), 1))
    nodes = np.column_stack([np.repeat(x, ns), yz])
    q = section.quads
    base = (np.arange(len(x) - 1) * ns)[:, None, None]
    el = np.concatenate([q[None] + base, q[None] + base + ns], axis=2).reshape(-1, 8)
    mat = np.tile(section.material_ids, len(x) - 1)
    sets = {"x_min": np.arange(ns), "x_max": np.arange(ns) + (len(x) - 1) * ns}
    return HexMesh(nodes, el, mat, sets)


def box_mesh(lengths_m, n_el, origin_m=(0.0, 0.0, 0.0), material_id: int = 0) -> HexMesh:
    """Structured mesh of a rectangular box [origin, origin + lengths].

    Parameters
    ----------
    lengths_m : 3 floats
        Box size along x, y, z, m.
    n_el : 3 ints
        Elements along x, y, z.
    origin_m : 3 floats
    material_id : int

    Returns
    -------
    HexMesh
        With node sets "x_min", "x_max", "y_min", "y_max", "z_min", "z_max".
    """
    L = np.asarray(lengths_m, dtype=float)
    n = np.asarray(n_el, dtype=int)
    if L.shape != (3,) or np.any(L <= 0):
        raise ValueError(f"lengths_m must be 3 positive lengths, got {lengths_m}")
    if n.shape != (3,) or np.any(n < 1):
        raise ValueError(f"n_el must be 3 positive integers, got {n_el}")
    o = np.asarray(origin_m, dtype=float)
    sec = rectangle_quads(o[1], o[1] + L[1], o[2], o[2] + L[2], n[1], n[2], material_id)
    m = extrude(sec, np.linspace(o[0], o[0] + L[0], n[0] + 1))
    tol = 1e-9 * L.max()
    sets = dict(m.node_sets)
    for k, ax in enumerate("xyz"):
        c = m.nodes_m[:, k]
        sets[f"{ax}_min"] = np.flatnonzero(c < o[k] + tol)
        sets[f"{ax}_max"] = np.flatnonzero(c > o[k] + L[k] - tol)
    return HexMesh(m.nodes_m, m.elements, m.material_ids, sets)


def rectangle_quads(y0_m, y1_m, z0_m, z1_m, n_y: int, n_z: int, material_id: int = 0) -> QuadMesh:
    """Structured quad mesh of the rectangle [y0, y1] x [z0, z1], n_y x n_z cells."""
    corners = np.array([[y0_m, z0_m], [y1_m, z0_m], [y1_m, z1_m], [y0_m, z1_m]], dtype=float)
    return mapped_block(corners, n_y, n_z, material_id)


def mapped_block(corners_m, n_u: int, n_v: int, material_id: int = 0, edges_m=None,
                 u_spacing=None, v_spacing=None) -> QuadMesh:
    """Structured quad mesh of a four-sided region by transfinite (Coons) interpolation.

    Parameters
    ----------
    corners_m : array, shape (4, 2)
        Corners c0..c3 counter-clockwise: edge 0 is c0->c1 (u direction), edge 1 c1->c2,
        edge 2 c3->c2 (u direction), edge 3 c0->c3 (v direction).
    n_u, n_v : int
        Cells along u and v.
    material_id : int
    edges_m : list of 4 arrays or None, optional
        Edge polylines (each (k, 2), running c0->c1, c1->c2, c3->c2, c0->c3); the
        n_u+1 / n_v+1 edge nodes are spaced on them by arc length plus a turning-angle
        term (a 90-degree bend counts as one nominal cell), which puts nodes on rounded
        corners; the nearest node is moved onto each vertex turning by more than 10
        degrees. None (or a None entry) gives a straight edge between the corners.
    u_spacing, v_spacing : array, optional
        Normalised node parameters in [0, 1] (increasing, from 0 to 1) along u / v;
        default uniform.

    Returns
    -------
    QuadMesh
        Reference: Gordon & Hall (1973), transfinite interpolation.
    """
    c = np.asarray(corners_m, dtype=float)
    if c.shape != (4, 2):
        raise ValueError(f"corners_m must have shape (4, 2), got {c.shape}")
    if n_u < 1 or n_v < 1:
        raise ValueError(f"n_u and n_v must be >= 1, got {n_u}, {n_v}")
    s = _params(u_spacing, n_u, "u_spacing")
    t = _params(v_spacing, n_v, "v_spacing")
    edges_m = edges_m if edges_m is not None else [None] * 4
    ends = [(c[0], c[1]), (c[1], c[2]), (c[3], c[2]), (c[0], c[3])]
    pars = [s, t, s, t]
    E = [_edge_points(e, a, b, p) for e, (a, b), p in zip(edges_m, ends, pars)]
    bot, right, top, left = E
    S, T = np.meshgrid(s, t, indexing="xy")  # (n_v+1, n_u+1)
    S, T = S[..., None], T[..., None]
    P = ((1 - T) * bot[None, :, :] + T * top[None, :, :]
         + (1 - S) * left[:, None, :] + S * right[:, None, :]
         - ((1 - S) * (1 - T) * c[0] + S * (1 - T) * c[1] + S * T * c[2] + (1 - S) * T * c[3]))
    nodes = P.reshape(-1, 2)
    i, j = np.meshgrid(np.arange(n_u), np.arange(n_v), indexing="xy")
    n0 = (j * (n_u + 1) + i).reshape(-1)
    quads = np.column_stack([n0, n0 + 1, n0 + n_u + 2, n0 + n_u + 1])
    area = _quad_areas(nodes, quads)
    if np.any(area <= 0):
        raise ValueError("corners_m: block is not counter-clockwise or its edges fold over")
    return QuadMesh(nodes, quads, np.full(len(quads), material_id, dtype=np.int64))


def _params(p, n: int, name: str) -> np.ndarray:
    if p is None:
        return np.linspace(0.0, 1.0, n + 1)
    p = np.asarray(p, dtype=float)
    if p.shape != (n + 1,) or p[0] != 0 or p[-1] != 1 or np.any(np.diff(p) <= 0):
        raise ValueError(f"{name} must be increasing from 0 to 1 with {n + 1} entries")
    return p


def _edge_points(poly, a, b, par) -> np.ndarray:
    """Points at normalised arc-length parameters par on a polyline from a to b."""
    if poly is None:
        return a + par[:, None] * (b - a)
    poly = np.asarray(poly, dtype=float)
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 2:
        raise ValueError("edges_m entries must be polylines of shape (k >= 2, 2)")
    if np.linalg.norm(poly[0] - a) > 1e-9 + 1e-6 * np.linalg.norm(b - a) or \
            np.linalg.norm(poly[-1] - b) > 1e-9 + 1e-6 * np.linalg.norm(b - a):
        raise ValueError("edges_m: an edge polyline does not start/end at its block corners")
    d = np.diff(poly, axis=0)
    seg = np.linalg.norm(d, axis=1)
    keep = seg > 0
    d, seg = d[keep], seg[keep]
    poly = np.vstack([poly[:1], poly[1:][keep]])
    # weight = length + (2/pi) * nominal spacing * turning angle: a 90-degree corner is
    # worth one extra cell, so nodes cluster on rounded corners (smaller chord error)
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs(np.angle(np.exp(1j * np.diff(ang))))
    h_nom = seg.sum() / max(len(par) - 1, 1)
    w = seg + (2 / np.pi) * h_nom * 0.5 * (np.r_[0.0, turn] + np.r_[turn, 0.0])
    s = np.concatenate([[0.0], np.cumsum(w)]) / w.sum()
    par = _snap_to_corners(np.array(par, dtype=float), s[1:-1][turn > np.pi / 18])
    return np.column_stack([np.interp(par, s, poly[:, 0]), np.interp(par, s, poly[:, 1])])


def _snap_to_corners(par: np.ndarray, s_corner: np.ndarray) -> np.ndarray:
    """Move the nearest inner node parameter onto each sharp polyline vertex."""
    for sc in s_corner:
        j = 1 + int(np.argmin(np.abs(par[1:-1] - sc))) if len(par) > 2 else None
        if j is not None and par[j - 1] < sc < par[j + 1]:
            par[j] = sc
    return par


def _quad_areas(nodes: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Signed areas of the two triangles' minimum per quad (positive = CCW, convex)."""
    p = nodes[quads]
    d1 = p[:, 1] - p[:, 0]
    d2 = p[:, 3] - p[:, 0]
    d3 = p[:, 1] - p[:, 2]
    d4 = p[:, 3] - p[:, 2]
    a1 = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    a2 = d4[:, 0] * d3[:, 1] - d4[:, 1] * d3[:, 0]
    return np.minimum(a1, a2)


def merge_quad_meshes(meshes, tol_m: float = 1e-9) -> QuadMesh:
    """Concatenate quad meshes and merge nodes closer than tol_m."""
    if not meshes:
        raise ValueError("meshes must not be empty")
    offs = np.cumsum([0] + [len(m.nodes_m) for m in meshes])
    nodes = np.concatenate([m.nodes_m for m in meshes])
    quads = np.concatenate([m.quads + o for m, o in zip(meshes, offs[:-1])])
    mats = np.concatenate([m.material_ids for m in meshes])
    keep, inv = _coincident(nodes, tol_m)
    return QuadMesh(nodes[keep], inv[quads], mats)


def merge_coincident_nodes(mesh: HexMesh, tol_m: float = 1e-9) -> HexMesh:
    """Merge nodes closer than tol_m; renumber elements and node sets.

    Returns
    -------
    HexMesh
        The first node of each cluster is kept; unused numbers are compacted.
    """
    keep, inv = _coincident(mesh.nodes_m, tol_m)
    sets = {k: np.unique(inv[v]) for k, v in mesh.node_sets.items()}
    return HexMesh(mesh.nodes_m[keep], inv[mesh.elements], mesh.material_ids, sets)


def _coincident(nodes: np.ndarray, tol: float):
    """Representative of each cluster of coincident nodes: (kept indices, old -> new map)."""
    if tol <= 0:
        raise ValueError(f"tol_m must be > 0, got {tol}")
    pairs = cKDTree(nodes).query_pairs(tol, output_type="ndarray")
    rep = np.arange(len(nodes))
    if len(pairs):
        # union of pairs by repeated min-propagation (converges in a few sweeps)
        while True:
            a, b = rep[pairs[:, 0]], rep[pairs[:, 1]]
            lo = np.minimum(a, b)
            new = rep.copy()
            np.minimum.at(new, pairs[:, 0], lo)
            np.minimum.at(new, pairs[:, 1], lo)
            new = new[new]
            if np.array_equal(new, rep):
                break
            rep = new
    keep, inv = np.unique(rep, return_inverse=True)
    return keep, inv


@dataclass(frozen=True)
class MeshQuality:
    """Quality figures per element.

    Attributes
    ----------
    min_detJ_gauss : ndarray (n_el,)
        Smallest Jacobian determinant over the 2x2x2 Gauss points (m^3 per reference
        volume); must be > 0.
    scaled_jacobian : ndarray (n_el,)
        Smallest over the 8 corners of det[e1, e2, e3] / (|e1||e2||e3|) with the
        corner's three edge vectors (1 for a rectangular box, <= 0 if inverted).
    aspect_ratio : ndarray (n_el,)
        Longest over shortest of the 12 edges.
    """

    min_detJ_gauss: np.ndarray
    scaled_jacobian: np.ndarray
    aspect_ratio: np.ndarray

    @property
    def ok(self) -> bool:
        """True when every element has det J > 0 at all Gauss points."""
        return bool(np.all(self.min_detJ_gauss > 0))

    def summary(self) -> dict:
        """Worst values over the mesh."""
        return {"n_elements": int(len(self.aspect_ratio)),
                "min_detJ_gauss": float(self.min_detJ_gauss.min()),
                "min_scaled_jacobian": float(self.scaled_jacobian.min()),
                "max_aspect_ratio": float(self.aspect_ratio.max()),
                "ok": self.ok}


_EDGES = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4],
                   [0, 4], [1, 5], [2, 6], [3, 7]])
# for each corner: its neighbours along xi, eta, zeta (right-handed order)
_CORNER_NB = np.array([[1, 3, 4], [2, 0, 5], [3, 1, 6], [0, 2, 7],
                       [7, 5, 0], [4, 6, 1], [5, 7, 2], [6, 4, 3]])


def mesh_quality(mesh: HexMesh) -> MeshQuality:
    """Jacobian at Gauss points, scaled Jacobian at corners and edge aspect ratio.

    Parameters
    ----------
    mesh : HexMesh

    Returns
    -------
    MeshQuality
        Scaled Jacobian as defined in the Verdict library (Stimpson et al. 2007).
    """
    X = mesh.nodes_m[mesh.corners]
    xi, _ = hex8.gauss_points(2)
    detJ = np.linalg.det(hex8.jacobian(X, hex8.shape_derivatives(xi)))
    e = X[:, _CORNER_NB] - X[:, :, None, :]  # (n_el, 8, 3, 3)
    lens = np.linalg.norm(e, axis=-1)
    sj = np.linalg.det(e) / np.maximum(lens.prod(axis=-1), 1e-300)
    el = np.linalg.norm(X[:, _EDGES[:, 1]] - X[:, _EDGES[:, 0]], axis=-1)
    return MeshQuality(detJ.min(axis=1), sj.min(axis=1), el.max(axis=1) / el.min(axis=1))


def quadratic_mesh(mesh: HexMesh, element_mask=None) -> HexMesh:
    """The mesh with 20-node serendipity hexahedra: a node at the midpoint of every edge.

    Every edge shared by several elements gets one mid-edge node, so the quadratic mesh
    is conforming. The mid-edge nodes lie on the straight edges (the geometry is the
    trilinear mesh's; boundary curvature is not refined).

    Parameters
    ----------
    mesh : HexMesh
        8-node mesh.
    element_mask : bool array (n_el,), optional
        Not supported for mixed meshes (all elements become quadratic); must be None.

    Returns
    -------
    HexMesh
        Nodes 0..n-1 are the input's (same numbers); mid-edge nodes follow, numbered by
        their sorted edge (deterministic). Elements (n_el, 20) in C3D20 order
        (:data:`pipeline.fe.hex20.EDGES`). A node set gains the mid-edge nodes of the
        edges whose two end nodes are both in it (faces and lines stay whole).
    """
    if element_mask is not None:
        raise ValueError("element_mask: mixed linear/quadratic meshes are not supported")
    if mesh.nodes_per_element != 8:
        raise ValueError(f"mesh must have 8-node elements, got {mesh.nodes_per_element}")
    el = np.asarray(mesh.elements, dtype=np.int64)
    e = np.sort(el[:, EDGES].reshape(-1, 2), axis=1)          # (n_el * 12, 2)
    uniq, inv = np.unique(e, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    n0 = mesh.n_nodes
    mid = 0.5 * (mesh.nodes_m[uniq[:, 0]] + mesh.nodes_m[uniq[:, 1]])
    nodes = np.vstack([mesh.nodes_m, mid])
    el20 = np.hstack([el, n0 + inv.reshape(len(el), 12)])
    sets = {}
    for k, v in mesh.node_sets.items():
        on = np.zeros(n0, bool)
        on[np.asarray(v, dtype=np.int64)] = True
        add = n0 + np.flatnonzero(on[uniq[:, 0]] & on[uniq[:, 1]])
        sets[k] = np.concatenate([np.asarray(v, dtype=np.int64), add])
    return HexMesh(nodes, el20, mesh.material_ids, sets)


def _check_array(name, a, ncol):
    a = np.asarray(a)
    if a.ndim != 2 or a.shape[1] != ncol or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite (n, {ncol}) array, got shape {a.shape}")


def _check_connectivity(name, c, ncol, n_nodes):
    c = np.asarray(c)
    ok = (ncol,) if np.isscalar(ncol) else tuple(ncol)
    if c.ndim != 2 or c.shape[1] not in ok or not np.issubdtype(c.dtype, np.integer):
        want = " or ".join(f"(n, {k})" for k in ok)
        raise ValueError(f"{name} must be an integer {want} array, got {c.dtype} {c.shape}")
    if c.size and (c.min() < 0 or c.max() >= n_nodes):
        raise ValueError(f"{name} refers to nodes outside 0..{n_nodes - 1}")
