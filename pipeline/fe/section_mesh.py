"""Quad meshes of rail-like cross-sections from mapped blocks.

Coordinates (y, z): y lateral, z vertical, origin at the foot-bottom centre.

A rail-like section (every horizontal line cuts it in one interval; foot, web, head) is
split into seven four-sided blocks, each meshed by transfinite interpolation
(:func:`pipeline.fe.mesh.mapped_block`) and merged::

        +----+------+----+
        | HL |  HC  | HR |      head: left flange, column, right flange
        +----+------+----+
             |  W   |           web (sides follow the outline)
        +----+------+----+
        | FL |  FC  | FR |      foot: left flange, column, right flange
        +----+------+----+

The column is straight-sided at the web-attachment widths; flanges follow the outline
on three sides. Blocks sharing an edge get the same node count on it, so the merged
mesh is conforming.
"""

from __future__ import annotations

import numpy as np

from pipeline.fe.mesh import QuadMesh, mapped_block, merge_quad_meshes
from pipeline.track.section import horizontal_cut, outline_subpath, vertical_cut

__all__ = ["i_section_quads", "rail_section_quads"]


def i_section_quads(height_m: float, foot_width_m: float, foot_thickness_m: float,
                    web_thickness_m: float, head_width_m: float, head_thickness_m: float,
                    h_m: float, material_id: int = 0) -> QuadMesh:
    """Quad mesh of a (possibly unequal-flange) I-section from seven mapped blocks.

    Parameters
    ----------
    height_m, foot_width_m, foot_thickness_m, web_thickness_m, head_width_m, head_thickness_m : float
        Dimensions, m; foot at z = 0, head top at z = height_m.
    h_m : float
        Target element size, m (at least one cell per block side; two across the web).
    material_id : int

    Returns
    -------
    QuadMesh
    """
    dims = dict(height_m=height_m, foot_width_m=foot_width_m, foot_thickness_m=foot_thickness_m,
                web_thickness_m=web_thickness_m, head_width_m=head_width_m,
                head_thickness_m=head_thickness_m, h_m=h_m)
    for k, v in dims.items():
        if not v > 0:
            raise ValueError(f"{k} must be > 0, got {v}")
    if foot_thickness_m + head_thickness_m >= height_m:
        raise ValueError(f"foot_thickness_m + head_thickness_m must be < height_m = {height_m}")
    if web_thickness_m >= min(foot_width_m, head_width_m):
        raise ValueError(f"web_thickness_m = {web_thickness_m} must be below both flange widths")
    tw, H = web_thickness_m / 2, height_m
    zf, zh = foot_thickness_m, H - head_thickness_m
    bf, bh = foot_width_m / 2, head_width_m / 2
    n = _counts(h_m, web=2 * tw, foot_z=zf, web_z=zh - zf, head_z=H - zh, foot_y=bf - tw, head_y=bh - tw)
    rect = lambda y0, y1, z0, z1, nu, nv: mapped_block(
        [[y0, z0], [y1, z0], [y1, z1], [y0, z1]], nu, nv, material_id)
    blocks = [rect(-bf, -tw, 0, zf, n["foot_y"], n["foot_z"]), rect(-tw, tw, 0, zf, n["web"], n["foot_z"]),
              rect(tw, bf, 0, zf, n["foot_y"], n["foot_z"]), rect(-tw, tw, zf, zh, n["web"], n["web_z"]),
              rect(-bh, -tw, zh, H, n["head_y"], n["head_z"]), rect(-tw, tw, zh, H, n["web"], n["head_z"]),
              rect(tw, bh, zh, H, n["head_y"], n["head_z"])]
    return merge_quad_meshes(blocks, tol_m=1e-6 * h_m)


def _counts(h, **lengths):
    n = {k: max(1, int(round(v / h))) for k, v in lengths.items()}
    n["web"] = max(2, n["web"])
    return n


def rail_section_quads(outline_m, h_m: float = 0.006, z_foot_m: float | None = None,
                       z_head_m: float | None = None, material_id: int = 0) -> QuadMesh:
    """Quad mesh of a rail cross-section given by its outline polygon.

    Parameters
    ----------
    outline_m : array (N, 2)
        Closed polygon (y, z), counter-clockwise, m (last point may repeat the first),
        e.g. ``pipeline.track.section.rail_section("60E1").outline_m``. Each horizontal
        line must cut it in a single interval.
    h_m : float
        Target element size, m.
    z_foot_m, z_head_m : float, optional
        Heights where the web column meets the foot and the head. Default: where the
        section width first exceeds 1.6 times its narrowest (web) width below and
        above the narrowest level.
    material_id : int

    Returns
    -------
    QuadMesh
        Seven mapped blocks (see module docstring); boundary nodes lie on the outline, with
        nodes at both ends of the flat foot bottom (the railpad footprint is the full flat
        width at any h_m).
    """
    P = _clean_outline(outline_m)
    if not h_m > 0:
        raise ValueError(f"h_m must be > 0, got {h_m}")
    zf, zh = _web_levels(P, z_foot_m, z_head_m)
    ylf, yrf = horizontal_cut(P, zf)
    ylh, yrh = horizontal_cut(P, zh)
    foot = P[:, 1] < zf
    head = P[:, 1] > zh
    score = lambda s, mask: np.flatnonzero(mask)[np.argmax(s[mask])]
    y, z = P[:, 0], P[:, 1]
    TR, TL = P[score(y + z, foot)], P[score(-y + z, foot)]
    # the foot flanges' bottom corners at the ends of the flat foot bottom (not at the
    # rounded foot edge): a node sits there at every element size, so the railpad
    # footprint (the foot-bottom nodes at the lowest z) is the whole flat width whatever
    # h_m (at the rounded corner it lost about one cell per side: 101 mm of 146 mm at
    # h = 25 mm, 129 mm at 15 mm, a mesh-dependent seat)
    flat = np.flatnonzero(np.abs(z - z.min()) <= 1e-9 * max(1.0, abs(z.min())) + 1e-12)
    BR, BL = P[flat[np.argmax(y[flat])]], P[flat[np.argmin(y[flat])]]
    HBR, HTR = P[score(y - z, head)], P[score(y + z, head)]
    HBL, HTL = P[score(-y - z, head)], P[score(-y + z, head)]
    a_lf, a_rf = np.array([ylf, zf]), np.array([yrf, zf])
    a_lh, a_rh = np.array([ylh, zh]), np.array([yrh, zh])
    b_l, b_r = np.array([ylf, vertical_cut(P, ylf)[0]]), np.array([yrf, vertical_cut(P, yrf)[0]])
    t_l, t_r = np.array([ylh, vertical_cut(P, ylh)[1]]), np.array([yrh, vertical_cut(P, yrh)[1]])
    path = lambda a, b: outline_subpath(P, a, b)
    rev = lambda a, b: outline_subpath(P, a, b)[::-1]
    L = lambda pl: float(np.sum(np.linalg.norm(np.diff(pl, axis=0), axis=1)))
    n = lambda length: max(1, int(round(length / h_m)))
    n_col = max(2, n(min(yrf - ylf, yrh - ylh)))
    n_fz = n(zf - b_r[1])
    n_wz = n(L(path(a_rf, a_rh)))
    n_hz = n(t_r[1] - zh)
    n_fr = n(L(path(b_r, BR)))
    n_fl = n(L(path(BL, b_l)))
    n_hr = n(L(path(a_rh, HBR)))
    n_hl = n(L(path(HBL, a_lh)))
    m = material_id
    blocks = [
        mapped_block([b_l, b_r, a_rf, a_lf], n_col, n_fz, m, [path(b_l, b_r), None, None, None]),
        mapped_block([b_r, BR, TR, a_rf], n_fr, n_fz, m, [path(b_r, BR), path(BR, TR), rev(TR, a_rf), None]),
        mapped_block([BL, b_l, a_lf, TL], n_fl, n_fz, m, [path(BL, b_l), None, rev(a_lf, TL), rev(TL, BL)]),
        mapped_block([a_lf, a_rf, a_rh, a_lh], n_col, n_wz, m, [None, path(a_rf, a_rh), None, rev(a_lh, a_lf)]),
        mapped_block([a_lh, a_rh, t_r, t_l], n_col, n_hz, m, [None, None, rev(t_r, t_l), None]),
        mapped_block([a_rh, HBR, HTR, t_r], n_hr, n_hz, m, [path(a_rh, HBR), path(HBR, HTR), rev(HTR, t_r), None]),
        mapped_block([HBL, a_lh, t_l, HTL], n_hl, n_hz, m, [path(HBL, a_lh), None, rev(t_l, HTL), rev(HTL, HBL)]),
    ]
    return merge_quad_meshes(blocks, tol_m=1e-6 * h_m)


def _clean_outline(outline_m) -> np.ndarray:
    P = np.asarray(outline_m, dtype=float)
    if P.ndim != 2 or P.shape[1] != 2 or len(P) < 4 or not np.all(np.isfinite(P)):
        raise ValueError(f"outline_m must be a finite (N >= 4, 2) polygon, got shape {P.shape}")
    if np.allclose(P[0], P[-1]):
        P = P[:-1]
    if polygon_area(P) <= 0:
        raise ValueError("outline_m must be counter-clockwise (positive area)")
    return P


def polygon_area(P) -> float:
    """Signed area of a polygon (shoelace formula), m^2; positive if counter-clockwise."""
    P = np.asarray(P, dtype=float)
    y, z = P[:, 0], P[:, 1]
    return 0.5 * float(np.sum(y * np.roll(z, -1) - np.roll(y, -1) * z))


def polygon_second_moments(P) -> tuple[float, float, float, float, float]:
    """Area, centroid and second moments of a polygon by Green's theorem.

    Returns
    -------
    A_m2, yc_m, zc_m, Iyy_m4, Izz_m4
        Iyy = int (z - zc)^2 dA (vertical bending), Izz = int (y - yc)^2 dA.
    """
    P = np.asarray(P, dtype=float)
    y, z = P[:, 0], P[:, 1]
    y1, z1 = np.roll(y, -1), np.roll(z, -1)
    c = y * z1 - y1 * z
    A = 0.5 * c.sum()
    yc = ((y + y1) * c).sum() / (6 * A)
    zc = ((z + z1) * c).sum() / (6 * A)
    Iyy = (z ** 2 + z * z1 + z1 ** 2) @ c / 12 - A * zc ** 2
    Izz = (y ** 2 + y * y1 + y1 ** 2) @ c / 12 - A * yc ** 2
    return float(A), float(yc), float(zc), float(Iyy), float(Izz)


def _web_levels(P, z_foot, z_head):
    zs = np.linspace(P[:, 1].min(), P[:, 1].max(), 401)[1:-1]
    w = np.array([np.subtract(*horizontal_cut(P, z)[::-1]) for z in zs])
    i_min = int(np.argmin(w))
    wide = w > 1.6 * w[i_min]
    if z_foot is None:
        below = np.flatnonzero(wide[:i_min])
        if not below.size:
            raise ValueError("outline_m: cannot find the foot (no wide part below the web)")
        z_foot = zs[below[-1] + 1]
    if z_head is None:
        above = np.flatnonzero(wide[i_min:])
        if not above.size:
            raise ValueError("outline_m: cannot find the head (no wide part above the web)")
        z_head = zs[i_min + above[0] - 1]
    if not z_foot < z_head:
        raise ValueError(f"z_foot_m = {z_foot} must be below z_head_m = {z_head}")
    return float(z_foot), float(z_head)
