"""Contact geometry at the crossing: stations with the wing rail (part 0) and the nose
(part 1) on the crossing side, the check rail (part 2) opposite, tabulated like the
switch panel's stations (:func:`pipeline.contact.tables.contact_table`), and the
Kik-Piotrowski strips of each part.

The back of the flange. The S1002 profile file ends 13.5 mm below the tread datum on
the flange back (y = -69.6 mm), so a check rail whose top is level with the running
surface would never be found by the vertical-gap search. :func:`wheel_with_back_face`
continues the profile up the wheel's inner face: the plane 70 mm from the tread
datum (the flange-back distance 1360 mm is measured between these faces, EN 13715),
here a face inclined 1:40 from the vertical (contact angle -88.6 deg), so that y stays
strictly increasing, up to ``BACK_FACE_TOP_M`` above the datum. The check rail's gauge
corner then meets it where the flangeway closes.

Rail parts of a station (the part numbers of the contact tables and of the passage's
``rail_part`` column): crossing side 0 the wing rail, 1 the nose; opposite side 0 the
running rail, 2 the check rail (:data:`pipeline.track.crossing.CHECK`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pipeline.contact.geometry import FIELDS, RailSide, rail_side
from pipeline.contact.kik_piotrowski import rail_strips
from pipeline.contact.profiles import Profile, rail_profile
from pipeline.contact.tables import ContactTable, contact_table
from pipeline.track.crossing import CHECK, NOSE, WING, CrossingGeometry

__all__ = ["wheel_with_back_face", "crossing_stations", "crossing_table", "concat_tables",
           "plain_station", "crossing_kp_strips", "BACK_FACE_TOP_M", "BACK_FACE_SLOPE"]

#: Height of the modelled inner face above the tread datum (m): above a check rail raised
#: up to 25 mm over the running rail.
BACK_FACE_TOP_M = 0.030
#: Lateral over vertical inclination of the modelled inner face (-).
BACK_FACE_SLOPE = 1 / 40
#: Flange-back face of S1002 from the tread datum (m, EN 13715).
FLANGE_BACK_Y_M = -0.070


def wheel_with_back_face(wheel: Profile, top_m: float = BACK_FACE_TOP_M,
                         slope: float = BACK_FACE_SLOPE, n: int = 12) -> Profile:
    """The wheel profile continued up its inner face (module docstring).

    Points from the profile's first point up to ``top_m`` above the tread datum (m) on a
    straight line of lateral/vertical slope ``slope`` ending at the flange-back plane
    y = -70 mm; unchanged if the profile already starts above ``top_m``."""
    y0, z0 = float(wheel.y_m[0]), float(wheel.z_m[0])
    if z0 >= top_m:
        return wheel
    z_new = np.linspace(top_m, z0, n + 1)[:-1]
    y_top = min(FLANGE_BACK_Y_M, y0 - slope * (top_m - z0))
    y_new = y_top + (y0 - y_top) * (top_m - z_new) / (top_m - z0)
    return Profile(np.r_[y_new, wheel.y_m], np.r_[z_new, wheel.z_m], wheel.name + "+back face",
                   "wheel", wheel.frame)


def plain_station(s_m: float, stock: Profile | None = None, gauge_m: float = 1.435) -> tuple:
    """A station with the plain rail on both sides (closure rails), as (s, right, left)."""
    side = rail_side(stock or rail_profile("60E1", 1 / 40), gauge_m=gauge_m)
    return (float(s_m), side, side), ((0,), (0,))


def crossing_stations(geometry: CrossingGeometry, s_tnp_m: float, gauge_m: float = 1.435,
                      stations_s_m=None) -> tuple[list, list]:
    """Crossing stations for :func:`pipeline.contact.tables.contact_table`.

    Parameters
    ----------
    geometry : CrossingGeometry
    s_tnp_m : float
        Route arc length of the theoretical nose point, m (station s = s_tnp + local s).
    gauge_m : float
        Track gauge; every part is placed with the offset of the crossing's plain rail.
    stations_s_m : array_like, optional
        Local stations (m from the TNP); default ``geometry.stations_s_m``.

    Returns
    -------
    stations : list of (s_m, right RailSide, left RailSide)
        Right = the crossing side (table side 0), left = the opposite rail.
    part_ids : list of ((ids right), (ids left))
        Part number of each profile of each side (WING, NOSE; 0 and CHECK).
    """
    plain_side = rail_side(geometry.plain, gauge_m=gauge_m)
    off = plain_side.offset_m
    out, ids = [], []
    local = geometry.stations_s_m if stations_s_m is None else np.asarray(stations_s_m, float)
    for s in local:
        st = geometry.station(s)
        parts, pid = [], []
        for prof, k in ((st.wing, WING), (st.nose, NOSE)):
            if prof is not None:
                parts.append(prof)
                pid.append(k)
        right = RailSide(tuple(parts), off)
        if st.check is not None:
            left, lid = RailSide((geometry.plain, st.check), off), (0, CHECK)
        else:
            left, lid = plain_side, (0,)
        out.append((float(s_tnp_m + s), right, left))
        ids.append((tuple(pid), lid))
    return out, ids


def _remap_parts(part: np.ndarray, ids: list) -> np.ndarray:
    """Table parts (n_s, 2, n_y, K) from each station's profile index to its part id."""
    out = part.copy()
    for j, per_side in enumerate(ids):
        for side, pid in enumerate(per_side):
            p = part[j, side]
            q = out[j, side]
            for local, gid in enumerate(pid):
                q[p == local] = gid
    return out


def crossing_table(wheel: Profile, stations: list, part_ids: list, n_y: int = 201,
                   y_range_m=(-0.012, 0.012), r0_m: float = 0.46, **kwargs) -> ContactTable:
    """Contact table of crossing (or closure) stations with the part numbers of
    ``part_ids`` (see :func:`crossing_stations`); ``wheel`` as given (use
    :func:`wheel_with_back_face` for the check rail). kwargs go to the contact search."""
    tab = contact_table(wheel, stations=stations, n_y=n_y, y_range_m=y_range_m, r0_m=r0_m, **kwargs)
    return replace(tab, part=_remap_parts(tab.part, part_ids), values=_non_conformal(tab))


#: Relative lateral curvature given to a conformal entry (1/m; B of a 1 m relative radius,
#: that of a tread contact on the rail crown): see `_non_conformal`.
CONFORMAL_B_PER_M = 0.5


def _non_conformal(tab: ContactTable) -> dict:
    """The table's fields with every conformal entry made Hertzian: where the wheel's
    concave flange root is tighter than the rail corner under it (the nose's and wing's
    R13 corners against S1002's 12.6 mm root: 1/ry_wheel + 1/ry_rail <= 0, no Hertz
    solution) the rail's lateral radius is set so that the relative curvature B is
    CONFORMAL_B_PER_M; a regularisation of near-conformal candidates (seen only mm away
    from contact in the default tables)."""
    v = dict(tab.values)
    ryw, ryr = v["ry_wheel_m"], v["ry_rail_m"]
    with np.errstate(divide="ignore", invalid="ignore"):
        b = 0.5 * (1 / ryw + 1 / ryr)
        bad = (tab.part >= 0) & ~(b > 0)
        fixed = 1.0 / (2 * CONFORMAL_B_PER_M - 1 / ryw)
    v["ry_rail_m"] = np.where(bad, fixed, ryr)
    return v


def concat_tables(*tables: ContactTable) -> ContactTable:
    """One table of several tables' stations in order (same lateral grid, slots, r0 and
    fields; stations strictly increasing across them)."""
    if not tables:
        raise ValueError("tables: need at least one")
    a = tables[0]
    for t in tables[1:]:
        if t.y_m.shape != a.y_m.shape or not np.allclose(t.y_m, a.y_m):
            raise ValueError("tables: lateral grids differ")
        if t.part.shape[1:] != a.part.shape[1:]:
            raise ValueError(f"tables: entry shapes differ ({t.part.shape[1:]} vs {a.part.shape[1:]})")
        if t.r0_m != a.r0_m or set(t.extra) != set(a.extra):
            raise ValueError("tables: r0 or extra fields differ")
    s = np.concatenate([t.s_m for t in tables])
    if np.any(np.diff(s) <= 0):
        raise ValueError("tables: stations must increase strictly across the tables")
    cat = lambda get: np.concatenate([get(t) for t in tables])  # noqa: E731
    return ContactTable(
        y_m=a.y_m, s_m=s, roll_rad=cat(lambda t: t.roll_rad), axle_z_m=cat(lambda t: t.axle_z_m),
        part=cat(lambda t: t.part), values={f: cat(lambda t, f=f: t.values[f]) for f in FIELDS},
        r0_m=a.r0_m, extra={k: cat(lambda t, k=k: t.extra[k]) for k in a.extra})


def crossing_kp_strips(geometry: CrossingGeometry, s_m: float, ds_m: float = 0.2e-3) -> dict:
    """Kik-Piotrowski strips (y, width, slope, z; :func:`pipeline.contact.kik_piotrowski
    .rail_strips`) of each rail part at local station s (m from the TNP): keys WING, NOSE
    (crossing side) and CHECK (opposite side), present where the part is."""
    st = geometry.station(s_m)
    out = {}
    for k, prof in ((WING, st.wing), (NOSE, st.nose), (CHECK, st.check)):
        if prof is not None:
            out[k] = rail_strips(prof, ds_m)
    return out
