"""Planed switch-rail cross-section: its geometry (outline, head and body pieces) for the
FE mesh (:mod:`pipeline.fe.switch_rail`) and the MBS switch-rail beam
(:mod:`pipeline.track.switch_panel`).

Frame of a switch-rail section (local, like :mod:`pipeline.fe.section_mesh`): ``f``
lateral, positive towards the FIELD side of the rail the switch rail belongs to
(towards the stock rail), origin on the centre line of the unplaned 60E1 head; ``z``
vertical, up, z = 0 at the stock rail's foot bottom (the railpad top).

Head (the contact model's geometry, :func:`pipeline.contact.profiles.switch_rail_profile`
and :func:`~pipeline.contact.profiles.switch_station_parts`): the 60E1 head lying on the
gauge side of the stock rail, its gauge point (14 mm below the crown) at the nominal
gauge point f_g, planed by a vertical face at f_p = f_g + head_width facing the stock
rail, and lowered by ``height_below_stock_m``. With the switch closed the stock rail's
gauge point lies on the planed face: the stock rail centre is at f = head_width. The FE
rails stand upright, so the head is that of the uncanted 60E1 (f_g = -35.98 mm); the
contact tables use the 1:40 canted profile with the same planing rule.

Body below the head (a modelling choice, not an EN section). Real switch rails are
lower asymmetric sections (e.g. 60E1A1 of EN 13674-2, about 134 mm high with a thick
web and a wide foot) standing on slide chairs whose top lies above the stock rail's
foot, so that the switch-rail foot passes over the stock rail's foot flange; towards
the toe the foot and head are machined away on the stock-rail side. Here:

- the 60E1 web (its narrowest thickness, 2·tw ≈ 16.5 mm) under the head centre, the
  head's under-side slopes and fillets replaced by a square shoulder at the under-head
  corner (37 mm below the crown);
- a rectangular foot ``FOOT_THICKNESS_M`` thick, from ``FOOT_GAUGE_M`` on the gauge
  side to ``FOOT_FIELD_M`` on the field side, its bottom at ``FOOT_BOTTOM_Z_M`` =
  38 mm above the stock rail's foot bottom (172 - 38 = 134 mm rail height, the height
  of the real low switch sections), which clears the stock rail's foot flange under it
  (its top is below 23 mm there) — the chair (a steel block per rail seat in
  :mod:`pipeline.fe.track_model`) carries it beside the stock rail's foot.

This is adequate for the FE model's purpose: the head (where the wheel loads it and
where the subsurface stress is evaluated) is exact, and the body gives the switch rail
a bending stiffness of the right order resting on its own seat (at full head width
A = 58 cm², I_yy = 1330 cm⁴, 0.76 and 0.44 of 60E1's; the real thick-web switch
sections are somewhat stiffer, so this switch rail errs on the soft side); it is not
meant for stresses in the web or foot of a real switch rail.

Minimum head width: the web stays under the head centre, so the planed face must lie
on the field side of the web with a head flange of at least ``MIN_FIELD_FLANGE_M``
(6 mm: element aspect ratio <= 33 at the 0.2 m element length): head_width >=
:func:`min_head_width_m` (50.3 mm for 60E1; x >= 3.9 m from the toe with the default
planing). Nearer the toe the real blade's web leaves the head centre and its head is
narrower still; there the FE model (:func:`pipeline.fe.track_model.build_track_fe`)
continues the body with the head clamped to this minimum width (the "stub", to the FE
region's end or the toe), so that the switch rail carries bending across the start of
its running surface as the real blade does; the wheel does not run on the stub. Web and
foot carry most of the bending, so the stub errs slightly stiff: I_yy 911 cm⁴ at the
minimum width against 849 cm⁴ with the head's field flange planed off entirely (+7 %,
head lowered 10.4 mm as 1.3 m from the toe); the real switch sections' thicker web and
foot make the real blade stiffer than this body anyway.
"""

from __future__ import annotations

import numpy as np

from pipeline.track.section import horizontal_cut, outline_subpath, rail_section, vertical_cut

__all__ = ["SwitchGeometry", "switch_geometry", "switch_rail_outline", "min_head_width_m", "check_station",
           "station_points", "FOOT_BOTTOM_Z_M", "FOOT_THICKNESS_M", "FOOT_GAUGE_M", "FOOT_FIELD_M",
           "MIN_FIELD_FLANGE_M", "HEAD_DEPTH_M"]

#: Switch-rail foot bottom above the stock rail's foot bottom (m): 172 - 134 mm.
FOOT_BOTTOM_Z_M = 0.038
#: Switch-rail foot thickness (m).
FOOT_THICKNESS_M = 0.020
#: Foot extent from the head centre line towards the gauge (m, as 60E1's half foot).
FOOT_GAUGE_M = 0.075
#: Foot extent from the head centre line towards the stock rail (m).
FOOT_FIELD_M = 0.025
#: Smallest head flange between web and planed face (m).
MIN_FIELD_FLANGE_M = 0.006
#: Depth of the head block below the crown: the 60E1 under-head corner (m).
HEAD_DEPTH_M = 0.037
_GAUGE_DEPTH_M = 0.014


class SwitchGeometry:
    """The 60E1 pieces a switch-rail section is built from (local frame, see module).

    Attributes
    ----------
    outline_m : (N, 2) array
        60E1 outline, counter-clockwise, f = y of :func:`pipeline.track.section.rail_section`
        (symmetric, so either side may be the field side).
    height_m : float
        Crown height of the unplaned, unlowered head, m (172 mm).
    tw_m : float
        Half the narrowest web thickness, m.
    f_gauge_m : float
        Gauge point (14 mm below the crown) on the gauge side, m (< 0).
    z_hb_m : float
        Head block bottom (under-head corner), m.
    f_hb_m : float
        Gauge-side head edge at z_hb, m (< 0).
    tl_m : (2,) array
        Gauge-side head block corner: the outline point where the gauge side turns into
        the crown (maximum of z - f), m.
    """

    def __init__(self, section):
        P = np.asarray(section.outline_m, float)
        if np.allclose(P[0], P[-1]):
            P = P[:-1]
        self.outline_m = P
        self.height_m = float(section.height_m)
        zs = np.linspace(0.3 * self.height_m, 0.7 * self.height_m, 201)
        self.tw_m = float(min(np.subtract(*horizontal_cut(P, z)[::-1]) for z in zs) / 2)
        zg = self.height_m - _GAUGE_DEPTH_M
        self.f_gauge_m = float(horizontal_cut(P, zg)[0])
        self.z_hb_m = self.height_m - HEAD_DEPTH_M
        self.f_hb_m = float(horizontal_cut(P, self.z_hb_m)[0])
        head = (P[:, 1] > self.z_hb_m) & (P[:, 0] < 0)
        k = np.flatnonzero(head)[np.argmax(P[head, 1] - P[head, 0])]
        self.tl_m = P[k].copy()

    def crown_z(self, f_m: float) -> float:
        """Upper boundary of the unlowered 60E1 head at f (m)."""
        return float(vertical_cut(self.outline_m, f_m)[1])


def switch_geometry(section=None) -> SwitchGeometry:
    """The switch-rail building pieces of a rail section (default 60E1)."""
    if section is None:
        section = rail_section("60E1")
    return SwitchGeometry(section)


def min_head_width_m(geo: SwitchGeometry | None = None) -> float:
    """Smallest head width the FE switch rail is meshed for (m): planed face at
    tw + MIN_FIELD_FLANGE_M, i.e. w_min = tw + MIN_FIELD_FLANGE_M - f_g (50.3 mm for 60E1)."""
    geo = geo or switch_geometry()
    return geo.tw_m + MIN_FIELD_FLANGE_M - geo.f_gauge_m


def check_station(geo: SwitchGeometry, w: float, dz: float) -> None:
    """ValueError unless head width w and height below the stock rail dz (m) are in the
    range the switch-rail section is built for."""
    w_max = -geo.f_hb_m - geo.f_gauge_m  # planed face at the widest head edge: no planing
    if not (min_head_width_m(geo) - 1e-9 <= w <= w_max + 1e-9):
        raise ValueError(f"head_width_m must be in [{min_head_width_m(geo):.4f}, {w_max:.4f}] m "
                         f"for the FE switch rail, got {w}")
    if not (0.0 <= dz < HEAD_DEPTH_M / 2):
        raise ValueError(f"height_below_stock_m must be in [0, {HEAD_DEPTH_M / 2}) m, got {dz}")


def station_points(geo: SwitchGeometry, w: float, dz: float) -> dict:
    """Corner points and boundary polylines (m, local frame) of the section's seven blocks
    at one station of head width w and height below the stock rail dz."""
    P, tw = geo.outline_m, geo.tw_m
    fp = geo.f_gauge_m + w
    zh = geo.z_hb_m
    low = np.array([0.0, -dz])
    tl, tr = np.array([-tw, geo.crown_z(-tw)]), np.array([tw, geo.crown_z(tw)])
    TR = np.array([fp, geo.crown_z(fp)])
    BL = np.array([geo.f_hb_m, zh])
    TL = geo.tl_m
    path = lambda a, b: outline_subpath(P, a, b) + low  # CCW along the outline, lowered
    zf0, zf1 = FOOT_BOTTOM_Z_M, FOOT_BOTTOM_Z_M + FOOT_THICKNESS_M
    return dict(fp=fp, zh=zh - dz, zf0=zf0, zf1=zf1, tw=tw,
                BL=BL + low, TL=TL + low, tl=tl + low, tr=tr + low, TR=TR + low,
                top_l=path(tl, TL)[::-1], top_c=path(tr, tl)[::-1], top_r=path(TR, tr)[::-1],
                gauge=path(TL, BL)[::-1], crown_right=path(TR, BL))


def switch_rail_outline(head_width_m: float, height_below_stock_m: float,
                        geo: SwitchGeometry | None = None) -> np.ndarray:
    """Closed outline of the FE switch-rail section at one station (local frame, m).

    Counter-clockwise polygon (f, z) of the union of foot, web and planed head (module
    docstring); the head part is the 60E1 outline clipped at the planed face
    f_p = f_g + head_width and lowered by ``height_below_stock_m``. For the section
    properties by :func:`pipeline.fe.section_mesh.polygon_second_moments`.
    """
    geo = geo or switch_geometry()
    w, dz = float(head_width_m), float(height_below_stock_m)
    check_station(geo, w, dz)
    p = station_points(geo, w, dz)
    tw, zh, fp = p["tw"], p["zh"], p["fp"]
    pts = [[-FOOT_GAUGE_M, p["zf0"]], [FOOT_FIELD_M, p["zf0"]], [FOOT_FIELD_M, p["zf1"]],
           [tw, p["zf1"]], [tw, zh], [fp, zh]]
    head = p["crown_right"]  # TR ... over the crown ... down the gauge side to BL
    return np.vstack([np.array(pts), head, [[-tw, zh], [-tw, p["zf1"]], [-FOOT_GAUGE_M, p["zf1"]]]])
