"""Candidate sensors over the FE region: the generated set and the measurement geometry.

A candidate is one channel: a quarter-bridge strain gauge (point, direction, gauge
length), a wheel-load shear bridge, or an accelerometer (point, axis); the table's
columns, kinds, faces, directions and default costs, and the checks of a table or a
user CSV, are :mod:`pipeline.sensors.candidate_table`.

Frame: x along the track, y lateral (to the left), z up (as pipeline.track.dynamics);
rail inclination (1:40) is neglected in the candidate coordinates.

Shear bridge (the standard track-side wheel-load measurement, e.g. EN 15654-2 and the
strain-gauge "Q-force" bridges of the trade): two shear circuits in one crib at
``x_m -+ s/2``, each of a +45 deg and a -45 deg gauge on both web faces at the
neutral axis; the full bridge (arms 1 = +45 at x1, 2 = -45 at x1, 3 = -45 at x2,
4 = +45 at x2, each arm the two web faces in series) indicates
``gamma_xz(x1) - gamma_xz(x2)`` (face means), proportional to the shear-force
difference, i.e. to the wheel load while the wheel is between the circuits; bending,
axial and temperature strains cancel in each circuit, torsion between the faces.

Switch rail (FE model with ``model.switch_rail``, :func:`switch_rail_candidates`):
``rail_label`` "switch", ``rail`` the index of its side (the stock rail it lies
beside), sensor ids ``SGsw_...``, ``SBsw_...``, ``ACsw_...`` (``SGnose_...`` etc. for the
crossing nose, which a region at the crossing meshes in that slot); positions from the FE
switch rail's own section at each x (its web centre line moves with the planed head
width, its foot bottom is ``pipeline.track.switch_rail_section.FOOT_BOTTOM_Z_M`` above the stock
rail's), so the FE provider reads them in the switch rail. Only the faces one can
reach are generated: foot bottom (between slide chairs), gauge-side foot top, gauge-side
web, gauge-side head; the field side faces the stock rail (planed head against its
gauge face). The web shear bridge uses both web faces (as on the stock rails).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import pandas as pd

from pipeline.fe.structure import rail_part
from pipeline.track.switch_rail_section import FOOT_BOTTOM_Z_M, FOOT_GAUGE_M, FOOT_THICKNESS_M
from pipeline.sensors.candidate_table import (CANDIDATE_COLUMNS, CANDIDATE_KINDS, DEFAULT_COSTS, DIRECTIONS,
                                              validate_candidates)
from pipeline.track.section import RailSection

__all__ = [
    "RailGeometry", "MeasurementTerms", "section_half_width_m", "section_surface_z_m",
    "generate_candidates", "measurement_terms", "spec_kind", "switch_rail_candidates",
]

#: Sleeper top below the rail foot (m): railpad + baseplate + baseplate pad of the
#: default config (10 + 25 + 10 mm).
SLEEPER_TOP_Z_M = -0.045


@dataclass(frozen=True)
class RailGeometry:
    """One instrumented rail: index, label, centre line y (m) and cross-section."""

    index: int
    label: str
    y_m: float
    section: RailSection
    tag: str = ""  # sensor-id rail tag (default the index; "sw" for the switch rail, "nose" for the crossing nose)

    @property
    def gauge_sign(self) -> float:
        """Local y sign of the gauge (track-centre) side: -sign(y) (rail 0 at +y)."""
        return -1.0 if self.y_m >= 0 else 1.0


# -- section geometry -------------------------------------------------------------
def _crossings(outline: np.ndarray, axis: int, value: float) -> np.ndarray:
    """Other coordinate where the closed outline crosses ``coord[axis] == value``."""
    p, q = outline, np.roll(outline, -1, axis=0)
    a, b = p[:, axis] - value, q[:, axis] - value
    hit = (a * b < 0) | ((a == 0) & (b != 0))
    t = a[hit] / (a[hit] - b[hit])
    other = 1 - axis
    return p[hit, other] + t * (q[hit, other] - p[hit, other])


def section_half_width_m(section: RailSection, z_m) -> np.ndarray:
    """Outer half width |y| of the section at heights ``z_m`` (m, foot bottom = 0).

    The largest |y| where the outline crosses the horizontal line: the web face at
    web heights, the head side in the head, the foot edge in the foot.
    """
    z = np.atleast_1d(np.asarray(z_m, dtype=float))
    if np.any((z <= 0) | (z >= section.height_m)):
        raise ValueError(f"z_m must lie inside the section (0, {section.height_m}) m, got {z_m!r}")
    return np.array([np.abs(_crossings(section.outline_m, 1, zi)).max() for zi in z])


def section_surface_z_m(section: RailSection, y_m, below_m: float = 0.05) -> np.ndarray:
    """Height of the foot's top surface above lateral positions ``y_m`` (m).

    The lowest outline crossing above the bottom face (z > 0) and below ``below_m``.
    """
    y = np.atleast_1d(np.asarray(y_m, dtype=float))
    if np.any(np.abs(y) >= section.foot_width_m / 2):
        raise ValueError(f"y_m must lie within the foot (|y| < {section.foot_width_m / 2}), got {y_m!r}")
    out = []
    for yi in y:
        z = _crossings(section.outline_m, 0, yi)
        z = z[(z > 1e-9) & (z < below_m)]
        if z.size == 0:
            raise ValueError(f"no foot top surface above y = {yi} m")
        out.append(z.min())
    return np.array(out)


# -- generation ---------------------------------------------------------------------
def _xcode(x: float) -> str:
    mm = int(round(x * 1000))
    return ("p" if mm >= 0 else "m") + f"{abs(mm):05d}"


def _row(kind, x, rail: RailGeometry, face, y_local, z, direction, gauge_length, cost, spacing=0.0):
    tag = {"strain_gauge": "SG", "shear_bridge": "SB", "accelerometer": "AC"}[kind]
    sid = f"{tag}{rail.tag or rail.index}_{face}_{direction.replace('+', 'p').replace('-', 'm')}_{_xcode(x)}"
    d = DIRECTIONS[direction]
    return dict(sensor_id=sid, kind=kind, x_m=float(x), rail=rail.index, rail_label=rail.label,
                face=face, y_m=float(rail.y_m + y_local), rail_centre_y_m=float(rail.y_m), z_m=float(z),
                direction=direction,
                dir_x=d[0], dir_y=d[1], dir_z=d[2], gauge_length_m=float(gauge_length),
                cost=float(cost), shear_bridge_spacing_m=float(spacing))


def _station_rows(x, rail: RailGeometry, gauge_length_m, costs, over_sleeper: bool):
    sec, g = rail.section, rail.gauge_sign
    z_na = sec.centroid_m[1]
    y_foot = sec.foot_width_m / 2 - 0.015
    z_foot_top = float(section_surface_z_m(sec, y_foot)[0])
    z_head = sec.height_m - 0.022
    y_head = float(section_half_width_m(sec, z_head)[0])
    y_web = float(section_half_width_m(sec, z_na)[0])
    c = costs["strain_gauge"]
    rows = [] if over_sleeper else [_row("strain_gauge", x, rail, "foot_bottom", 0.0, 0.0, "x", gauge_length_m, c)]
    for side, s in (("gauge", g), ("field", -g)):
        rows.append(_row("strain_gauge", x, rail, f"foot_top_{side}", s * y_foot, z_foot_top, "x", gauge_length_m, c))
        rows.append(_row("strain_gauge", x, rail, f"web_{side}", s * y_web, z_na, "z", gauge_length_m, c))
        rows.append(_row("strain_gauge", x, rail, f"head_side_{side}", s * y_head, z_head, "x", gauge_length_m, c))
    if not over_sleeper:
        ca = costs["accelerometer"]
        rows.append(_row("accelerometer", x, rail, "foot_top_field", -g * y_foot, z_foot_top, "z", 0.0, ca))
        rows.append(_row("accelerometer", x, rail, "foot_top_field", -g * y_foot, z_foot_top, "y", 0.0, ca))
    return rows


def generate_candidates(
    rails: Sequence[RailGeometry],
    sleeper_x_m,
    centre_x_m: float,
    half_length_m: float,
    spacing_m: float = 0.3,
    gauge_length_m: float = 0.006,
    shear_bridge_spacing_m: float = 0.2,
    baseplate_length_m: float = 0.2,
    sleeper_offset_m: float = 0.25,
    costs: dict | None = None,
    fe_model=None,
) -> pd.DataFrame:
    """The standard candidate set around ``centre_x_m``.

    Per rail and cross-section station ``centre + k * spacing`` (|offset| <=
    half length): longitudinal gauges on the foot top (gauge and field side, 15 mm in
    from the foot edge), vertical gauges on both web faces at the neutral axis,
    longitudinal gauges on both head sides 22 mm below the top; where the station is
    not over a baseplate also a longitudinal gauge under the foot's centre and a
    vertical and a lateral accelerometer on the field-side foot. Per crib (between
    consecutive sleepers in range) one wheel-load shear bridge at the crib centre.
    Per sleeper in range and rail, a vertical accelerometer on the sleeper top
    ``sleeper_offset_m`` outside the rail centre line (field side).

    Parameters
    ----------
    rails : sequence of RailGeometry
    sleeper_x_m : array_like
        Sleeper (rail seat) positions along the track (m).
    centre_x_m, half_length_m, spacing_m : float
        Region and station spacing (m).
    gauge_length_m : float
        Strain gauge grid length (m), also the shear bridge gauges'.
    shear_bridge_spacing_m : float
        Distance between a bridge's two shear circuits (m); must fit in the crib
        clear of the baseplates.
    baseplate_length_m : float
        No foot-bottom gauge within half this of a sleeper (m).
    sleeper_offset_m : float
        Sleeper accelerometer distance outside the rail centre (m).
    costs : dict, optional
        Cost per kind (default :data:`DEFAULT_COSTS`).
    fe_model : TrackFEModel, optional
        With a switch rail (``fe_model.switch_rail``): also its candidates
        (:func:`switch_rail_candidates`, rail_label "switch").

    Returns
    -------
    DataFrame with :data:`CANDIDATE_COLUMNS`, sorted by rail, kind, x.
    """
    for name, v in (("half_length_m", half_length_m), ("spacing_m", spacing_m),
                    ("gauge_length_m", gauge_length_m), ("shear_bridge_spacing_m", shear_bridge_spacing_m)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be finite and > 0, got {v!r}")
    if not rails:
        raise ValueError("rails must name at least one rail, got an empty sequence")
    costs = dict(DEFAULT_COSTS, **(costs or {}))
    xs = np.sort(np.asarray(sleeper_x_m, dtype=float))
    k = np.arange(-np.floor(half_length_m / spacing_m + 1e-9), np.floor(half_length_m / spacing_m + 1e-9) + 1)
    stations = centre_x_m + k * spacing_m
    in_range = xs[np.abs(xs - centre_x_m) <= half_length_m]
    cribs = 0.5 * (xs[1:] + xs[:-1])
    clear = (np.diff(xs) - baseplate_length_m) / 2 >= shear_bridge_spacing_m / 2 + gauge_length_m
    cribs = cribs[clear & (np.abs(cribs - centre_x_m) <= half_length_m)]
    rows = []
    for rail in rails:
        near = np.abs(stations[:, None] - xs[None, :]).min(axis=1) < baseplate_length_m / 2
        for x, over in zip(stations, near):
            rows += _station_rows(x, rail, gauge_length_m, costs, bool(over))
        z_na = rail.section.centroid_m[1]
        for x in cribs:
            rows.append(_row("shear_bridge", x, rail, "web_both", 0.0, z_na, "pm45", gauge_length_m,
                             costs["shear_bridge"], shear_bridge_spacing_m))
        for x in in_range:
            rows.append(_row("accelerometer", x, rail, "sleeper_top", -rail.gauge_sign * sleeper_offset_m,
                             SLEEPER_TOP_Z_M, "z", 0.0, costs["accelerometer"]))
    if fe_model is not None and getattr(fe_model, "switch_rail", None) is not None:
        rows += switch_rail_candidates(fe_model, centre_x_m, half_length_m, spacing_m, gauge_length_m,
                                       shear_bridge_spacing_m, baseplate_length_m, costs).to_dict("records")
    frame = pd.DataFrame(rows, columns=list(CANDIDATE_COLUMNS))
    frame = frame.sort_values(["rail", "kind", "x_m", "sensor_id"], kind="stable").reset_index(drop=True)
    return validate_candidates(frame)


def switch_rail_candidates(model, centre_x_m: float, half_length_m: float, spacing_m: float = 0.3,
                           gauge_length_m: float = 0.006, shear_bridge_spacing_m: float = 0.2,
                           baseplate_length_m: float = 0.2, costs: dict | None = None) -> pd.DataFrame:
    """Candidates on the FE model's planed switch rail (module docstring), or an empty table.

    Stations ``centre + k * spacing`` (|offset| <= half length) on the switch rail's
    running range, from ``model.switch_rail["running_x_min_m"]`` to its last station (a
    gauge's length inside it; toe-side of it the FE body has a head clamped to the
    minimum meshed width, not the real blade's geometry): longitudinal gauges on the
    gauge-side foot top (15 mm in from the foot edge) and the gauge-side head (at the
    section node ``switch_rail_head_side_gauge``, 14 mm below the crown), a vertical
    gauge on the gauge-side web face at the section's neutral axis (node
    ``switch_rail_web_neutral_axis``); off the slide chairs also a longitudinal gauge
    under the foot at the web centre and a vertical and a lateral accelerometer on the
    gauge-side foot top. Per crib (both shear circuits on the running range) a web shear
    bridge at the neutral axis. Geometry: the FE section at x (stations interpolated
    linearly: the hexahedra's x-edges are straight), SI units, track frame z (0 at the
    stock rail's foot bottom).

    Parameters as :func:`generate_candidates`; ``model`` a TrackFEModel.
    """
    if getattr(model, "switch_rail", None) is None:
        return pd.DataFrame(columns=list(CANDIDATE_COLUMNS))
    costs = dict(DEFAULT_COSTS, **(costs or {}))
    part = rail_part(model, "switch")
    # the body in the switch rail's slot is the crossing nose in a region at the crossing
    # (pipeline.fe.crossing_fe): its sensors say so
    tag = "nose" if model.switch_rail.get("kind") == "crossing" else "sw"
    X = model.mesh.nodes_m
    xs_st, sn = part.station_x_m, part.station_nodes
    sign = 1.0 if part.side == 0 else -1.0          # +local f (field) in track y
    g = -sign                                       # gauge side in track y

    def column(name, pick):
        """Track (y, z) per station of one named section node (pick among the set's columns)."""
        cols = np.flatnonzero(np.isin(sn[0], model.node_sets[f"switch_rail_{name}"]))
        k = cols[pick(X[sn[0, cols], 1])]
        return X[sn[:, k], 1], X[sn[:, k], 2]

    y_web, z_web = column("web_neutral_axis", lambda y: int(np.argmax(g * y)))  # gauge-side face
    y_head, z_head = column("head_side_gauge", lambda y: 0)
    sleepers = np.sort(np.asarray(model.sleeper_x_m, dtype=float))
    k = np.arange(-np.floor(half_length_m / spacing_m + 1e-9), np.floor(half_length_m / spacing_m + 1e-9) + 1)
    stations = centre_x_m + k * spacing_m
    # on the running range only: the section there is the real planed switch rail's
    x_run = max(float(xs_st[0]), float(part.running_x_min_m))
    lo, hi = x_run + gauge_length_m, xs_st[-1] - gauge_length_m
    stations = stations[(stations >= lo) & (stations <= hi)]
    interp = lambda x, v: float(np.interp(x, xs_st, v))
    z_ft = FOOT_BOTTOM_Z_M + FOOT_THICKNESS_M
    rows = []
    for x in stations:
        rail = RailGeometry(part.side, "switch", float(part.y_at(x)), None, tag=tag)
        over = np.abs(sleepers - x).min() < baseplate_length_m / 2   # on a slide chair
        y_foot = g * (FOOT_GAUGE_M - 0.015)
        c = costs["strain_gauge"]
        if not over:
            rows.append(_row("strain_gauge", x, rail, "foot_bottom", 0.0, FOOT_BOTTOM_Z_M, "x", gauge_length_m, c))
        rows.append(_row("strain_gauge", x, rail, "foot_top_gauge", y_foot, z_ft, "x", gauge_length_m, c))
        rows.append(_row("strain_gauge", x, rail, "web_gauge", interp(x, y_web) - rail.y_m, interp(x, z_web), "z",
                         gauge_length_m, c))
        rows.append(_row("strain_gauge", x, rail, "head_side_gauge", interp(x, y_head) - rail.y_m,
                         interp(x, z_head), "x", gauge_length_m, c))
        if not over:
            for axis in ("z", "y"):
                rows.append(_row("accelerometer", x, rail, "foot_top_gauge", y_foot, z_ft, axis, 0.0,
                                 costs["accelerometer"]))
    cribs = 0.5 * (sleepers[1:] + sleepers[:-1])
    clear = (np.diff(sleepers) - baseplate_length_m) / 2 >= shear_bridge_spacing_m / 2 + gauge_length_m
    m = shear_bridge_spacing_m / 2 + gauge_length_m
    cribs = cribs[clear & (np.abs(cribs - centre_x_m) <= half_length_m) & (cribs >= x_run + m)
                  & (cribs <= xs_st[-1] - m)]
    for x in cribs:
        rail = RailGeometry(part.side, "switch", float(part.y_at(x)), None, tag=tag)
        rows.append(_row("shear_bridge", x, rail, "web_both", 0.0, interp(x, z_web), "pm45", gauge_length_m,
                         costs["shear_bridge"], shear_bridge_spacing_m))
    frame = pd.DataFrame(rows, columns=list(CANDIDATE_COLUMNS))
    return frame.sort_values(["rail", "kind", "x_m", "sensor_id"], kind="stable").reset_index(drop=True)


def spec_kind(kind: str, accelerometer_kind: str = "accelerometer_iepe") -> str:
    """Sensor-chain kind (:func:`pipeline.sensors.models.default_spec`) of a candidate kind."""
    if kind in ("strain_gauge", "shear_bridge"):
        return "strain_gauge"
    if kind == "accelerometer":
        return accelerometer_kind
    raise ValueError(f"kind must be one of {CANDIDATE_KINDS}, got {kind!r}")


# -- measurement geometry ---------------------------------------------------------------
@dataclass(frozen=True)
class MeasurementTerms:
    """Each candidate's measurand as weighted sums of point responses.

    ``points_m`` (m, 3), ``directions`` (m, 3): where and along what a response is
    taken; ``quantity`` (m,) "strain" or "acceleration"; ``candidate`` (m,) row of the
    candidate table; ``arm`` (m,) Wheatstone arm 0..3 (strain) or 0; ``weight`` (m,):
    gauge-length quadrature weight (sums to 1 per arm, or 1/2 per gauge for the two
    web faces of a shear-bridge arm in series).
    """

    points_m: np.ndarray
    directions: np.ndarray
    quantity: np.ndarray
    candidate: np.ndarray
    arm: np.ndarray
    weight: np.ndarray


def _gauge_nodes(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Offsets in [-1/2, 1/2] and trapezoid weights (sum 1) along a gauge."""
    s = np.linspace(-0.5, 0.5, n)
    w = np.full(n, 1.0 / (n - 1))
    w[[0, -1]] *= 0.5
    return s, w


def measurement_terms(candidates: pd.DataFrame, n_gauge_points: int = 5,
                      web_half_thickness_m: float = 0.00825) -> MeasurementTerms:
    """Points, directions and weights that make up every candidate's measurand.

    A strain gauge averages the normal strain along its direction over its grid
    length (``n_gauge_points`` points, trapezoid rule: exact for a field linear along
    the gauge, as :func:`pipeline.sensors.models.gauge_average`); its arm is 0 (quarter
    bridge). A shear bridge contributes eight gauges (two circuits at ``x -+ s/2`` x
    two web faces x +-45 deg; see the module docstring), each averaged along its
    45-degree line; the web faces are at ``y_m -+ web_half_thickness_m`` (60E1:
    16.5 mm web, EN 13674-1). An accelerometer is one point and axis.
    """
    if int(n_gauge_points) < 2:
        raise ValueError(f"n_gauge_points must be >= 2, got {n_gauge_points!r}")
    c = candidates
    s, w = _gauge_nodes(int(n_gauge_points))
    pts, dirs, qty, cand, arm, wt = [], [], [], [], [], []

    def add(idx, centre, d, arms, weight_scale):
        L = c["gauge_length_m"].to_numpy()[idx]
        p = centre[:, None, :] + (L[:, None, None] * s[None, :, None]) * d[:, None, :]
        n = len(idx)
        pts.append(p.reshape(-1, 3))
        dirs.append(np.repeat(d, len(s), axis=0))
        qty.append(np.full(n * len(s), "strain"))
        cand.append(np.repeat(idx, len(s)))
        arm.append(np.repeat(arms, len(s)))
        wt.append(np.tile(w, n) * np.repeat(weight_scale, len(s)))

    xyz = c[["x_m", "y_m", "z_m"]].to_numpy(dtype=float)
    dvec = c[["dir_x", "dir_y", "dir_z"]].to_numpy(dtype=float)
    kind = c["kind"].to_numpy()
    sg = np.flatnonzero(kind == "strain_gauge")
    if sg.size:
        add(sg, xyz[sg], dvec[sg], np.zeros(sg.size, dtype=int), np.ones(sg.size))
    sb = np.flatnonzero(kind == "shear_bridge")
    if sb.size:
        half = c["shear_bridge_spacing_m"].to_numpy()[sb] / 2
        web = np.full(sb.size, float(web_half_thickness_m))
        plus, minus = np.array(DIRECTIONS["xz+45"]), np.array(DIRECTIONS["xz-45"])
        # (circuit offset sign, 45-degree direction, arm)
        for off, d, a in ((-1, plus, 0), (-1, minus, 1), (1, minus, 2), (1, plus, 3)):
            for face in (1.0, -1.0):
                centre = xyz[sb] + np.stack([off * half, face * web, np.zeros(sb.size)], axis=1)
                add(sb, centre, np.tile(d, (sb.size, 1)), np.full(sb.size, a), np.full(sb.size, 0.5))
    ac = np.flatnonzero(kind == "accelerometer")
    if ac.size:
        pts.append(xyz[ac])
        dirs.append(dvec[ac])
        qty.append(np.full(ac.size, "acceleration"))
        cand.append(ac)
        arm.append(np.zeros(ac.size, dtype=int))
        wt.append(np.ones(ac.size))
    cat = np.concatenate
    return MeasurementTerms(cat(pts), cat(dirs), cat(qty), cat(cand).astype(int), cat(arm).astype(int), cat(wt))
