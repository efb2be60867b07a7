"""The crossing in the FE track model: the wing rail and the crossing nose on their bearers.

An FE region whose centre lies in the crossing panel (``fe.centre = "crossing"``, the
theoretical nose point, or an x within ``turnout.crossing_panel_length_m / 2`` of it;
``fe.crossing_nose``) meshes, on the crossing side of the route (the closed switch
rail's side, the rule of the MBS contact tables,
:func:`pipeline.track.switch_panel.closed_switch_rail_index`):

- the **wing rail** the route's wheel runs on before the nose: FE rail ``r``, the plain
  60E1, straight, moved towards the field by ``w_max + flangeway`` (w_max = 72.6 mm,
  the full 60E1 head; the "stock rail" of :mod:`pipeline.fe.track_model`'s switch panel,
  on the rail seats of that side);
- the **nose**: the section of :mod:`pipeline.fe.switch_rail` (the 60E1 head with the
  route's gauge face, cut by a vertical face at the nose width w_n(s), lowered by the
  nose drop; web and a raised foot), varying along x with the crossing's own slices
  (:class:`pipeline.track.crossing.CrossingGeometry`, the same schedule the MBS contact
  tables are built from: w_n(s) = s tan(alpha) from the real point, the drop ramped from
  ``nose_drop_at_point_m`` to 0 at ``nose_full_height_width_m``), from the railpad start
  of the last bearer at or before the real point (forward of the point the casting's
  body with the head clamped, the "stub", a free end, not run on: the point is carried
  by that bearer instead of overhanging a bay) to the region's end, on a steel chair
  over its own pad per bearer,
  standing on the wing rail's baseplate (the whole nose foot on it, clear of the wing's
  foot). This is the switch panel's
  machinery (:func:`pipeline.fe.track_model.planed_rail_block`, ``_add_chair``, the
  chair-seat calibration), with the nose in the switch rail's slot (node and element sets
  ``switch_rail_*``, ``TrackFEModel.switch_rail["kind"] == "crossing"``).

Geometry: the nose's own gauge face lies on the route's gauge line (the section origin
on the side's nominal rail centre line, straight, as the real nose's); the wing rail is
straight and parallel to the route, one flangeway from the nose's field face where the
nose has its full head width, so the FE flangeway is ``flangeway + w_max - w(x)``: the
real one (41 mm) at full width, up to 22 mm wider towards the point (the real wing is
bent away at alpha at one flangeway from the nose; the wing carries the wheel only up to
the transfer, and the vertical seat and bending do not depend on that offset). Head
width: the section needs :func:`pipeline.fe.switch_rail.min_head_width_m` (50.3 mm for
60E1); between the real point (12 mm by default) and that width the nose is meshed with
its head clamped to it (wider than the real nose: the wheel runs there from the
transfer, ~0.2 m past the TNP, so its rail is stiffer than the real thin nose; web and
foot carry most of the bending, :mod:`pipeline.fe.track_model`'s stub note: +7 % I_yy at
the clamp). Beyond the crossing slices the nose is the full head (the route's rail after
the crossing).

Cast crossing or built-up: a cast (monobloc) crossing is one block; here the nose and
the wing are separate bodies tied through the bearers (each its own seat, both on the
shared baseplate and baseplate pad), as the switch and stock rails are, because the MBS
track under them is one 60E1 beam per side whose seat the FE seat is calibrated to
(:func:`pipeline.track.switch_panel.seat_flexibility_m_per_N`: the railpad shared by
foot width, over the baseplate pad) and because one body of fixed section topology
would have to contain the flangeway's opening and the nose's appearance. Side by side at
one height the two bodies bend vertically about nearly the same axis, so tying them
would change the vertical bending little; it would spread a load on the nose into the
wing (not modelled). Not modelled either: the other route's wing rail (gauge side of the
nose, unloaded by this route's wheels), the check rail opposite, the wing's end.
"""

from __future__ import annotations

import numpy as np

from pipeline.track import switch_rail_section as srs
from pipeline.track.switch_panel import closed_switch_rail_index

__all__ = ["CROSSING_CENTRE", "crossing_side_rail", "crossing_tnp_x_m", "in_crossing_panel",
           "crossing_local_s_m", "crossing_plan"]

#: ``fe.centre`` value that centres the FE region on the theoretical nose point.
CROSSING_CENTRE = "crossing"


def crossing_side_rail(layout, route: str) -> int:
    """FE rail index (0 left, +y; 1 right) of the crossing side of ``route``: the nose is
    on the closed switch rail's side (:func:`pipeline.mbs.wheel_rail.build_contact_tables`)."""
    return closed_switch_rail_index(layout, route)


def crossing_tnp_x_m(layout) -> float:
    """Layout x of the theoretical nose point, m (``layout.crossing_nose_x_m``)."""
    return float(layout.crossing_nose_x_m)


def in_crossing_panel(layout, x_m: float) -> bool:
    """Whether layout x (m) lies in the crossing panel (within half its length of the TNP)."""
    return abs(float(x_m) - crossing_tnp_x_m(layout)) <= 0.5 * float(layout.crossing_panel_length_m) + 1e-9


def crossing_local_s_m(layout, route: str, x_m) -> np.ndarray:
    """Route arc length from the TNP (m, the crossing geometry's s) at layout x (m)."""
    r = layout.routes[layout.routes.route == route].sort_values("s_m")
    xs, ss = r.x_m.to_numpy(float), r.s_m.to_numpy(float)
    s_tnp = float(np.interp(crossing_tnp_x_m(layout), xs, ss))
    return np.interp(np.asarray(x_m, dtype=float), xs, ss) - s_tnp


def _nose_schedule(geometry, s):
    """Nose width at the gauge-point depth and top lowering (m) at local s (m): the
    crossing's slices, 0 before them, the full head (width inf, drop 0) after them."""
    sl = geometry.slices
    sv = sl.s_m.to_numpy(float)
    w = np.interp(s, sv, sl.nose_width_m.to_numpy(float), left=0.0, right=np.inf)
    dz = np.interp(s, sv, sl.nose_drop_m.to_numpy(float), left=0.0, right=0.0)
    return w, dz


def crossing_plan(config, layout, centre_x_m, x_st, h_sec, section, planed_rail_block,
                  chair_clearance_m: float) -> dict | None:
    """The nose block and its data (the switch plan's keys, :func:`pipeline.fe.track_model._switch_plan`,
    plus "kind" = "crossing", "origin_y_m" (the nose section's origin per station, m),
    "face_gap_m" (the flangeway at full head width), "tnp_x_m", "real_point_x_m",
    "slices_end_s_m": the route s where the crossing slices end, beyond which the MBS
    wheel runs on the route's rail after the crossing, the FE nose's continuation),
    or None unless the centre (m) lies in the crossing panel of a layout with parametric
    or measured crossing slices and the region holds at least two nose stations.

    ``planed_rail_block`` and ``chair_clearance_m``: the track model's planed-rail block
    builder and slide-chair clearance (m), :func:`pipeline.fe.track_model.planed_rail_block`
    and ``CHAIR_CLEARANCE_M``, handed in by the track model that calls this (the nose is
    built with the switch rail's machinery, and the track model dispatches to it).

    Raises ValueError for the UK crossing preset (its slices are profiles, not the
    width/drop schedule the FE section is built from)."""
    geometry = getattr(layout, "crossing", None)
    if geometry is None or not in_crossing_panel(layout, centre_x_m):
        return None
    if geometry.slices is None:
        raise ValueError("the FE crossing nose needs turnout.crossing_profile = 'parametric' or "
                         "turnout.crossing.slices_csv (the UK crossing data are profiles); set fe.crossing_nose = false")
    route = config.scenario.route
    r = crossing_side_rail(layout, route)
    geo = srs.switch_geometry(section)
    w_min = srs.min_head_width_m(geo)
    w_max = -geo.f_hb_m - geo.f_gauge_m
    fw = float(geometry.flangeway_m)
    x_st = np.asarray(x_st, dtype=float)
    s = crossing_local_s_m(layout, route, x_st)
    w_real, dz = _nose_schedule(geometry, s)
    w = np.clip(w_real, w_min, w_max)
    # the nose from its real point on; forward of it, from the start of the railpad of
    # the last bearer at or before the point, the casting's body with the head clamped
    # (the "stub", unloaded: the wheel runs on the nose from running_x_min_m), so that
    # the point is carried by that bearer instead of overhanging a bay
    nose = w_real > 0
    if np.count_nonzero(nose) < 2:
        return None
    i_point = int(np.flatnonzero(nose)[0])
    x_point = float(x_st[i_point])
    pad_start = np.sort(layout.sleepers.x_m.to_numpy(float)) - 0.5 * config.track.railpad.length_m
    before = pad_start[pad_start <= x_point + 1e-9]
    x_stub = max(float(before.max()) if before.size else x_st[0], float(x_st[0]))
    keep = x_st >= x_stub - 1e-9
    i0 = int(np.flatnonzero(keep)[0])
    # the stub's top at the point's lowering
    dz = np.where(np.arange(len(x_st)) < i_point, dz[i_point], dz)
    x, w, dz = x_st[keep], w[keep], dz[keep]
    # the nose's own gauge face on the route's gauge line (section origin on the nominal
    # rail centre line: planed_rail_block's w_c = w at every station); the wing straight, one flangeway from
    # the nose's field face where the nose has its full head width
    shift = w_max + fw
    plan = planed_rail_block(r, x, w, dz, w, config.track.gauge_m, h_sec[r], geo, section)
    half_foot = float(np.max(np.abs(section.outline_m[:, 0])))
    r_tab = layout.routes[layout.routes.route == route].sort_values("s_m")
    s_tnp = float(np.interp(crossing_tnp_x_m(layout), r_tab.x_m.to_numpy(float), r_tab.s_m.to_numpy(float)))
    plan.update({"kind": "crossing", "face_gap_m": fw, "slices_end_s_m": s_tnp + float(geometry.slices.s_m.max()),
                 "stock_shift_m": shift,
                 # the side's baseplates centred between the nose foot's gauge edge and the
                 # wing foot's field edge (a 380 mm plate at the nominal centre would end
                 # 1.4 mm beyond the wing's foot: slivers of aspect ratio > 50)
                 "baseplate_shift_m": 0.5 * (shift + half_foot - srs.FOOT_GAUGE_M),
                 "origin_y_m": np.full(len(x), plan["sign"] * (config.track.gauge_m / 2 + section.head_width_m / 2)),
                 "w_min_m": float(w_min),
                 "running_x_min_m": x_point, "tnp_x_m": crossing_tnp_x_m(layout),
                 "real_point_x_m": x_point,
                 # the stub's end inside the region is a free end (not a cut: no dashpot)
                 "toe_in_region": bool(i0 > 0),
                 # the chair gauge-side of the wing rail's foot edge (the wing's centre lies
                 # w_max + flangeway field-side of the nose section's origin)
                 "chair_limit": lambda x0: shift - half_foot - chair_clearance_m,
                 "shelf_f_max_m": geo.tw_m, "chair_width_m": {}})
    return plan
