"""Rail cross-section: the 60E1 (UIC60) outline and its section properties.

The outline is built from the EN 13674-1 drawing geometry of 60E1. The element
sequence and dimensions (head arcs R300 / R80 / R13 with breakpoints at 20.456 mm
and 52.053 mm, 1:20 head sides, R3 head corner, 1:2.75 under-head and foot-top
fishing slopes through the centre line at 51 mm below the top and 31.5 mm above the
foot, R7 fillets, web radii R35 / R120 with a 16.5 mm straight web between 79.75 mm
and 111.75 mm below the top, R40 foot fillet, 1:14 foot slope to an 11.5 mm foot
edge, R4 and R2 foot corners, 150 mm foot, 172 mm height) are taken from the
open-source EN 13674-1:2017 profile library rohrbecka/EN13674
(Sources/EN13674/Profiles/P60E1.swift) and, for the head, from the GENSYS note
"Creation of a rail profile from a drawing" (gensys.se/doc_html/kpf/create_UIC60.html).
Nominal properties for the check: British Steel / EN 13674-1 table as collected in
xcfem/xc (bs_en_13674-1_rail_sections.json) and ../shared/REFERENCE.md.

Frame: y lateral, z vertical (up), origin at the centre of the foot's bottom face,
so the top of the head is at z = 0.172 m. Outline counter-clockwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["HeadArc", "RailSection", "polygon_properties", "rail_section", "horizontal_cut", "vertical_cut",
           "outline_subpath"]

_MM = 1e-3


@dataclass(frozen=True)
class HeadArc:
    """One circular arc of the rail head's top contour (right half, y >= 0).

    Attributes
    ----------
    radius_m : float
        Arc radius (m).
    centre_m : tuple of float
        Arc centre (y, z) in the section frame (m).
    y_start_m, y_end_m : float
        Lateral extent of the arc on the right half (m).
    """

    radius_m: float
    centre_m: tuple[float, float]
    y_start_m: float
    y_end_m: float


@dataclass(frozen=True)
class RailSection:
    """A rail cross-section: closed outline and its section properties.

    All lengths in m. ``iy_m4`` is the second moment about the horizontal
    centroidal axis (vertical bending), ``iz_m4`` about the vertical centroidal
    axis (lateral bending). ``head_arcs`` are the crown arcs of the right half
    (crown to gauge corner) and ``head_side_slope`` the side slope (dy/dz) below
    the last arc, starting at ``head_side_start_m``.
    """

    name: str
    outline_m: np.ndarray = field(repr=False)
    area_m2: float
    iy_m4: float
    iz_m4: float
    centroid_m: tuple[float, float]
    height_m: float
    head_width_m: float
    foot_width_m: float
    web_thickness_m: float
    head_arcs: tuple[HeadArc, ...]
    head_side_slope: float
    head_side_start_m: tuple[float, float]


def polygon_properties(outline_m: np.ndarray) -> dict[str, float]:
    """Area, centroid and centroidal second moments of a simple closed polygon.

    Green's theorem on the polygon edges (shoelace formulas), vectorised over
    the vertices. The polygon may be given with or without the closing vertex;
    counter-clockwise order gives positive area (clockwise input is reoriented).

    Parameters
    ----------
    outline_m : (N, 2) array
        Vertices (y, z) in m.

    Returns
    -------
    dict
        ``area_m2``, ``centroid_y_m``, ``centroid_z_m``, ``iy_m4`` = ∫(z-zc)² dA,
        ``iz_m4`` = ∫(y-yc)² dA, ``iyz_m4`` = ∫(y-yc)(z-zc) dA.

    References
    ----------
    Bourke, "Calculating the area and centroid of a polygon" (1988); the second
    moments follow from the same edge integrals (e.g. Steger, "On the calculation
    of arbitrary moments of polygons", 1996).
    """
    p = np.asarray(outline_m, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3:
        raise ValueError(f"outline_m: expected an (N>=3, 2) array, got shape {p.shape}")
    if np.allclose(p[0], p[-1]):
        p = p[:-1]
    p = p - p.mean(axis=0)  # better conditioning; properties are shift-invariant
    y, z = p[:, 0], p[:, 1]
    y1, z1 = np.roll(y, -1), np.roll(z, -1)
    c = y * z1 - y1 * z
    area = 0.5 * c.sum()
    if area == 0.0:
        raise ValueError("outline_m: polygon has zero area")
    sign = np.sign(area)
    area, c = abs(area), c * sign
    cy = ((y + y1) * c).sum() / (6.0 * area)
    cz = ((z + z1) * c).sum() / (6.0 * area)
    izz0 = ((z * z + z * z1 + z1 * z1) * c).sum() / 12.0
    iyy0 = ((y * y + y * y1 + y1 * y1) * c).sum() / 12.0
    iyz0 = ((y * z1 + 2 * y * z + 2 * y1 * z1 + y1 * z) * c).sum() / 24.0
    mean = np.asarray(outline_m, dtype=float)
    mean = (mean[:-1] if np.allclose(mean[0], mean[-1]) else mean).mean(axis=0)
    return {
        "area_m2": float(area),
        "centroid_y_m": float(cy + mean[0]),
        "centroid_z_m": float(cz + mean[1]),
        "iy_m4": float(izz0 - area * cz * cz),
        "iz_m4": float(iyy0 - area * cy * cy),
        "iyz_m4": float(iyz0 - area * cy * cz),
    }


# --- small plane-geometry helpers (mm, right half of the section) -------------

def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.hypot(v[0], v[1])


def _left_normal(d):
    return np.array([-d[1], d[0]])


def _line_line(p1, d1, p2, d2):
    """Intersection of lines p1 + t d1 and p2 + s d2."""
    a = np.column_stack([d1, -d2])
    t = np.linalg.solve(a, np.asarray(p2) - np.asarray(p1))[0]
    return np.asarray(p1) + t * np.asarray(d1)


def _fillet_line_line(p1, d1, p2, d2, r, side1, side2):
    """Centre of a circle of radius r tangent to two lines.

    side1/side2 = +1 puts the centre on the left of the line direction, -1 right.
    Returns centre and the two tangent points.
    """
    n1, n2 = _left_normal(_unit(d1)), _left_normal(_unit(d2))
    c = _line_line(p1 + side1 * r * n1, d1, p2 + side2 * r * n2, d2)
    t1 = c - side1 * r * n1
    t2 = c - side2 * r * n2
    return c, t1, t2


def _fillet_line_circle(p, d, side, cc, rc, r, dist, pick):
    """Centre of a circle of radius r tangent to a line and to a circle.

    The fillet centre lies on the line offset by r (side +1: left of d) and at
    distance ``dist`` (rc - r for internal, rc + r for external tangency) from
    the circle centre cc. ``pick`` chooses among the two roots: the one with the
    larger (+1) or smaller (-1) coordinate along d.
    """
    d = _unit(d)
    n = _left_normal(d)
    q = np.asarray(p) + side * r * n
    w = q - cc
    b = w @ d
    disc = b * b - (w @ w - dist * dist)
    t = -b + pick * np.sqrt(disc)
    c = q + t * d
    t_line = c - side * r * n
    t_circ = cc + rc * _unit(c - cc)
    return c, t_line, t_circ


def _arc_points(c, r, p_from, p_to, ccw, max_step_mm):
    """Points on the arc from p_from to p_to (inclusive), centre c, radius r."""
    a0 = np.arctan2(p_from[1] - c[1], p_from[0] - c[0])
    a1 = np.arctan2(p_to[1] - c[1], p_to[0] - c[0])
    if ccw:
        while a1 <= a0:
            a1 += 2 * np.pi
    else:
        while a1 >= a0:
            a1 -= 2 * np.pi
    n = max(int(np.ceil(abs(a1 - a0) * r / max_step_mm)), 2)
    a = np.linspace(a0, a1, n + 1)
    return np.column_stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a)])


def _60e1_right_half(max_step_mm: float):
    """Right half (y >= 0) of 60E1 from the foot centre (0, 0) to the crown.

    Returns the point list (mm, counter-clockwise, i.e. bottom -> up the right
    side -> crown) and the head-arc data.
    """
    h = 172.0
    # -- head crown arcs (gensys / EN 13674-1): R300 to y=10.228, R80 to 26.0265,
    #    R13 until the tangent has the 1:20 side slope.
    c300 = np.array([0.0, h - 300.0])
    p1 = np.array([20.456 / 2, c300[1] + np.sqrt(300.0**2 - (20.456 / 2) ** 2)])
    c80 = c300 + 220.0 * _unit(p1 - c300)
    y2 = 52.053 / 2
    p2 = np.array([y2, c80[1] + np.sqrt(80.0**2 - (y2 - c80[0]) ** 2)])
    c13 = c80 + 67.0 * _unit(p2 - c80)
    side_dir_down = _unit([1.0, -20.0])  # head side: 1 outward per 20 down
    n_out = _left_normal(side_dir_down)  # outward normal of the side (left of d)
    p3 = c13 + 13.0 * n_out
    # -- under-head fishing line 1:2.75 through (0, h - 51), rising outward
    uh_p, uh_d = np.array([0.0, h - 51.0]), _unit([2.75, 1.0])
    # R3 head corner: convex, centre inside the material (left of the downward
    # side line travelled outward-down is inside? travel direction down-right:
    # material lies to the right -> side -1); for the under-head line travelled
    # outward (up-right), material is above -> left -> +1.
    c3, t3_side, t3_uh = _fillet_line_line(p3, side_dir_down, uh_p, uh_d, 3.0, -1, +1)
    # -- web: straight 16.5 mm between z = h-111.75 and z = h-79.75
    tw2 = 16.5 / 2
    z_web_top, z_web_bot = h - 79.75, h - 111.75
    c120u = np.array([tw2 + 120.0, z_web_top])
    c120l = np.array([tw2 + 120.0, z_web_bot])
    dx35 = np.sqrt(85.0**2 - 19.5**2)
    c35u = np.array([c120u[0] - dx35, z_web_top + 19.5])
    c35l = np.array([c120l[0] - dx35, z_web_bot - 19.5])
    t35u_120 = c120u + 120.0 * _unit(c35u - c120u)
    t35l_120 = c120l + 120.0 * _unit(c35l - c120l)
    # R7 upper fillet: concave, centre below the under-head line (outside),
    # internally tangent to R35 (centre distance 28).  Under-head line travelled
    # outward: outside (below) is to the right -> side -1.
    c7u, t7u_uh, t7u_35 = _fillet_line_circle(uh_p, uh_d, -1, c35u, 35.0, 7.0, 28.0, -1)
    # -- foot: 1:2.75 line through (0, 31.5) falling outward, 1:14 line to the
    #    11.5 mm edge at y = 75, R40 between them, R4 and R2 corners.
    ft_p, ft_d = np.array([0.0, 31.5]), _unit([2.75, -1.0])
    fe_p, fe_d = np.array([75.0, 11.5]), _unit([14.0, -1.0])
    # both travelled outward; outside (above) is the left -> +1 (concave R40)
    c40, t40_ft, t40_fe = _fillet_line_line(ft_p, ft_d, fe_p, fe_d, 40.0, +1, +1)
    c7l, t7l_ft, t7l_35 = _fillet_line_circle(ft_p, ft_d, +1, c35l, 35.0, 7.0, 28.0, -1)
    # R4: 1:14 line (outward, material below = right, -1) and edge y=75 travelled
    # down (material to the left of downward = -y side... right of d) -> -1
    edge_p, edge_d = np.array([75.0, 0.0]), np.array([0.0, -1.0])
    c4, t4_fe, t4_edge = _fillet_line_line(fe_p, fe_d, edge_p, edge_d, 4.0, -1, -1)
    # R2: edge downward (-1) and bottom travelled inward (-y): material above =
    # right of (-1, 0) -> -1
    bot_p, bot_d = np.array([0.0, 0.0]), np.array([-1.0, 0.0])
    c2, t2_edge, t2_bot = _fillet_line_line(edge_p, edge_d, bot_p, bot_d, 2.0, -1, -1)

    s = max_step_mm
    pts = [np.array([[0.0, 0.0]]), t2_bot[None]]
    pts.append(_arc_points(c2, 2.0, t2_bot, t2_edge, True, s))
    pts.append(_arc_points(c4, 4.0, t4_edge, t4_fe, True, s))
    pts.append(_arc_points(c40, 40.0, t40_fe, t40_ft, False, s))
    pts.append(_arc_points(c7l, 7.0, t7l_ft, t7l_35, False, s))
    pts.append(_arc_points(c35l, 35.0, t7l_35, t35l_120, False, s))
    pts.append(_arc_points(c120l, 120.0, t35l_120, np.array([tw2, z_web_bot]), False, s))
    pts.append(_arc_points(c120u, 120.0, np.array([tw2, z_web_top]), t35u_120, False, s))
    pts.append(_arc_points(c35u, 35.0, t35u_120, t7u_35, False, s))
    pts.append(_arc_points(c7u, 7.0, t7u_35, t7u_uh, False, s))
    pts.append(_arc_points(c3, 3.0, t3_uh, t3_side, True, s))
    pts.append(_arc_points(c13, 13.0, p3, p2, True, s))
    pts.append(_arc_points(c80, 80.0, p2, p1, True, s))
    pts.append(_arc_points(c300, 300.0, p1, np.array([0.0, h]), True, s))
    right = np.vstack(pts)
    keep = np.r_[True, np.hypot(*np.diff(right, axis=0).T) > 1e-9]
    right = right[keep]
    arcs = (
        HeadArc(300.0 * _MM, tuple(c300 * _MM), 0.0, p1[0] * _MM),
        HeadArc(80.0 * _MM, tuple(c80 * _MM), p1[0] * _MM, p2[0] * _MM),
        HeadArc(13.0 * _MM, tuple(c13 * _MM), p2[0] * _MM, p3[0] * _MM),
    )
    return right, arcs, p3


def rail_section(name: str = "60E1", max_step_m: float = 0.2e-3) -> RailSection:
    """Closed outline and section properties of a rail.

    Parameters
    ----------
    name : str
        Rail profile; "60E1" (alias "UIC60") is available.
    max_step_m : float
        Maximum chord length of the arc discretisation (m). The default 0.2 mm
        makes the polygon's area error below 1e-5 relative.

    Returns
    -------
    RailSection
        Outline (counter-clockwise, origin at the centre of the foot's bottom
        face, z up, head top at z = 0.172 m) and its area, centroid, second
        moments, main dimensions and head arcs.

    References
    ----------
    EN 13674-1 60E1 drawing as coded in rohrbecka/EN13674 (P60E1.swift); nominal
    values A = 76.70 cm², I_y = 3038.3 cm⁴, I_z = 512.3 cm⁴.
    """
    if name.upper() not in ("60E1", "UIC60"):
        raise ValueError(f"name: unknown rail section {name!r}; available: '60E1'")
    if not (1e-6 <= max_step_m <= 5e-3):
        raise ValueError(f"max_step_m: must be in [1e-6, 5e-3] m, got {max_step_m}")
    right, arcs, p3 = _60e1_right_half(max_step_m / _MM)
    # left half: mirror, in reverse order, without duplicating the centre points
    left = right[-2:0:-1] * np.array([-1.0, 1.0])
    outline = np.vstack([right, left]) * _MM
    props = polygon_properties(outline)
    return RailSection(
        name="60E1",
        outline_m=outline,
        area_m2=props["area_m2"],
        iy_m4=props["iy_m4"],
        iz_m4=props["iz_m4"],
        centroid_m=(props["centroid_y_m"], props["centroid_z_m"]),
        height_m=172.0 * _MM,
        head_width_m=72.0 * _MM,
        foot_width_m=150.0 * _MM,
        web_thickness_m=16.5 * _MM,
        head_arcs=arcs,
        head_side_slope=1.0 / 20.0,
        head_side_start_m=(float(p3[0] * _MM), float(p3[1] * _MM)),
    )


# ------------------------------------------------------------ polygon cuts

def horizontal_cut(P, z0):
    """Leftmost and rightmost y (m) where the horizontal line z = z0 crosses the polygon
    P (N, 2) of (y, z) points; ValueError if it does not cut it."""
    a, b = P, np.roll(P, -1, axis=0)
    m = (a[:, 1] - z0) * (b[:, 1] - z0) <= 0
    m &= a[:, 1] != b[:, 1]
    t = (z0 - a[m, 1]) / (b[m, 1] - a[m, 1])
    ys = a[m, 0] + t * (b[m, 0] - a[m, 0])
    if len(ys) < 2:
        raise ValueError(f"outline_m: horizontal line z = {z0} does not cut the section")
    return ys.min(), ys.max()


def vertical_cut(P, y0):
    """Lowest and highest z (m) where the vertical line y = y0 crosses the polygon P."""
    lo, hi = horizontal_cut(P[:, ::-1], y0)
    return lo, hi


def _locate_on(P, p):
    """Edge index and parameter of the boundary point nearest to p."""
    a, b = P, np.roll(P, -1, axis=0)
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.einsum("ij,ij->i", d, d), 0, 1)
    dist = np.linalg.norm(a + t[:, None] * d - p, axis=1)
    i = int(np.argmin(dist))
    return i, float(t[i])


def outline_subpath(P, p0, p1):
    """Polyline (k, 2) along the outline P counter-clockwise from the point p0 to p1 (both
    on it), m."""
    i0, t0 = _locate_on(P, p0)
    i1, t1 = _locate_on(P, p1)
    n = len(P)
    if i1 < i0 or (i1 == i0 and t1 < t0):
        i1 += n
    verts = [P[k % n] for k in range(i0 + 1, i1 + 1)]
    return np.array([np.asarray(p0, float)] + verts + [np.asarray(p1, float)])
