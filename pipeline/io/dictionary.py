"""The data dictionary: every table a default run writes, column by column, and the
captions of its figures.

One home for what the outputs mean. For each table (:data:`TABLES`) it gives what one
row is and, per column, the unit (the ``unit`` the column's Arrow field metadata carries,
None for a text column), the meaning, and what NaN (a missing value) means where a column
may hold one. Columns named by sensor id (the signal tables, ``sensors/features.parquet``)
are one :class:`SensorColumns` family whose unit follows the candidate's kind (in
``population/features.parquet`` also its face: pipeline.population.units).

* ``scripts/generate_docs.py`` renders ``docs/data_dictionary.md`` from it;
* the report (:mod:`pipeline.report.html`) takes its figure captions from :data:`FIGURES`;
* tests/docs/test_data_dictionary.py checks it against what the stages write: every
  column of every table documented, no documented column missing, every unit the one in
  the Arrow field metadata, NaN only where a meaning for it is given.

Frame (every table): x along the through route from the switch toe, y lateral (positive
to the left looking towards the crossing), z up; SI units; s is the arc length along a
route from the toe (equal to x on the through route and on the approach).
"""

from __future__ import annotations

import fnmatch
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from pipeline.io.arrow_schema import RUN_METADATA_KEY, field_metadata
from pipeline.population.units import BEARER_FACE, BEARER_UNIT, run_feature_units

__all__ = ["Column", "SensorColumns", "Table", "TABLES", "FIGURES", "DOCUMENTS",
           "MEASURAND_UNITS", "RUN_METADATA_KEYS", "SIGNAL_RUN_METADATA_KEYS",
           "SENSOR_FIELD_METADATA_KEYS", "SENSOR_ID_TAGS", "SENSOR_ID_PATTERN", "parse_sensor_id",
           "table_for", "check_run_tables"]

#: NaN meaning of the POD columns of placement/pod.parquet (pipeline.placement.stage).
_POD_NAN = ("the kind's POD curve is not estimable, or its a90 (a90/95) lies beyond the tested severities: "
            "not reached (pod_note says why)")
#: NaN meaning of the a-hat vs a line's columns of placement/pod.parquet.
_POD_NAN_LINE = _POD_NAN + "; or pod_model is 'population', which fits no line"


@dataclass(frozen=True)
class Column:
    """One column: its name, unit (None for text), meaning and the meaning of NaN.

    ``unit`` is the Arrow field metadata's ``unit`` ("1" for a dimensionless number, a
    count or an index); ``nan`` says what a missing value means (None: the column never
    holds one).
    """

    name: str
    unit: str | None
    meaning: str
    nan: str | None = None


#: Unit of a sensor's signal by candidate kind: the measurand's SI unit (strain is
#: dimensionless; the shear bridge indicates a strain too). pipeline.sensors.models'
#: chain specs carry the same units (a test compares them).
MEASURAND_UNITS: Mapping[str, str] = {"strain_gauge": "1", "shear_bridge": "1", "accelerometer": "m/s^2"}


@dataclass(frozen=True)
class SensorColumns:
    """The family of columns named by sensor id (``sensors/candidates.parquet``'s
    ``sensor_id``): their meaning, unit per candidate kind, and the meaning of NaN.

    ``unit_rule``, for a family whose unit depends on more than the candidate's kind:
    ``f(candidates, run_config, features) -> {sensor_id: unit}`` (candidates: the run's
    ``sensors/candidates.parquet``; run_config: ``manifest.json``'s ``config``; features:
    each column's ``feature`` field metadata, None where it has none; KeyError
    naming the config key it needs but the config lacks), with ``unit_note`` saying in
    words where it departs from the kind's unit.
    """

    meaning: str
    kinds: tuple[str, ...]
    nan: str | None = None
    unit_rule: Callable[[pd.DataFrame, Mapping, Mapping], Mapping[str, str]] | None = None
    unit_note: str | None = None

    def unit(self, kind: str) -> str:
        """Unit of a column whose sensor is of candidate ``kind`` (without ``unit_rule``)."""
        return MEASURAND_UNITS[kind]

    def units_text(self) -> str:
        """The family's units in words (Markdown): per kind, then ``unit_note``."""
        text = ", ".join(f"`{MEASURAND_UNITS[k]}` ({k.replace('_', ' ')})" for k in self.kinds)
        return text if self.unit_note is None else f"{text}; {self.unit_note}"


@dataclass(frozen=True)
class Table:
    """One output table: where it is, which stage writes it, what a row is, its columns.

    ``path`` is relative to the run directory; a partitioned table's path names the
    partition (``scenario=<id>``) and part files; ``pattern`` is the fnmatch pattern of
    the files it covers. ``partition_key`` is the hive partition column a dataset reader
    adds (not stored in the files).
    """

    path: str
    pattern: str
    stage: str
    rows: str
    columns: tuple[Column, ...]
    sensor_columns: SensorColumns | None = None
    partition_key: Column | None = None
    notes: tuple[str, ...] = field(default=())

    def column(self, name: str) -> Column | None:
        """The documented column ``name`` (None if it is not one of the fixed columns)."""
        return next((c for c in self.columns if c.name == name), None)

    @property
    def names(self) -> tuple[str, ...]:
        """The fixed columns' names, in table order."""
        return tuple(c.name for c in self.columns)


#: Keys of the run metadata (JSON under the schema metadata key ``snc.run``) of the stage
#: tables the runner writes.
RUN_METADATA_KEYS = ("run", "scenario_id", "seed", "snc_version")
#: Keys of the run metadata of a signal partition (sensors/signals*/scenario=<id>/...).
SIGNAL_RUN_METADATA_KEYS = ("scenario_id", "sample_rate_hz", "t0_s", "response_model", "seed",
                            "record_start_utc", "scenario_labels")
#: Per-column metadata of a signal column besides ``unit`` (the candidate's row, as text).
SENSOR_FIELD_METADATA_KEYS = ("sensor_id", "kind", "x_m", "rail", "face", "y_m", "z_m", "direction",
                              "gauge_length_m")

#: Sensor-id kind tags of the generated candidates (pipeline.sensors.candidates).
SENSOR_ID_TAGS: Mapping[str, str] = {"SG": "strain_gauge", "SB": "shear_bridge", "AC": "accelerometer"}
#: The generated candidates' sensor ids, ``SG0_foot_bottom_x_p04874``: kind tag, rail
#: ("0", "1": the FE rail index; "sw": the switch rail beside that rail; "nose": the crossing
#: nose, in a region at the crossing), face, direction
#: ("+" written "p", "-" written "m"), x in whole millimetres with its sign ("p" >= 0, "m" < 0)
#: and at least five digits. A user candidates CSV may use any id of [A-Za-z0-9_.-]+.
SENSOR_ID_PATTERN = re.compile(
    r"(?P<tag>SG|SB|AC)(?P<rail>\d+|sw|nose)_(?P<face>[a-z]+(?:_[a-z]+)*?)_"
    r"(?P<direction>x|y|z|xzp45|xzm45|pm45)_(?P<sign>[pm])(?P<mm>\d{5,})")


def parse_sensor_id(sensor_id: str) -> dict | None:
    """The parts of a generated sensor id: kind, rail tag, face, direction (as in
    ``sensors/candidates.parquet``: ``xz+45``) and x_mm (int, signed); None for an id that
    does not follow the scheme (a user candidate)."""
    m = SENSOR_ID_PATTERN.fullmatch(str(sensor_id))
    if m is None:
        return None
    direction = m["direction"].replace("zp", "z+").replace("zm", "z-")
    x_mm = int(m["mm"]) * (1 if m["sign"] == "p" else -1)
    return {"kind": SENSOR_ID_TAGS[m["tag"]], "rail_tag": m["rail"], "face": m["face"],
            "direction": direction, "x_mm": x_mm}


_NO_PLACE = "a fault without a place on the track: healthy, wheel and sensor faults"
_RECEPTANCE = (
    Column("frequency_hz", "Hz", "excitation frequency"),
    Column("direction", None, "'vertical' or 'lateral': direction of the point force and of the displacement"),
    Column("location", None, "'sleeper' (force over a sleeper) or 'midspan' (between two sleepers)"),
)
_RECEPTANCE_VALUES = (
    Column("receptance_real_m_per_N", "m/N", "real part of the point receptance (displacement / force)"),
    Column("receptance_imag_m_per_N", "m/N", "imaginary part of the point receptance"),
    Column("receptance_abs_m_per_N", "m/N", "magnitude of the point receptance"),
)
_DAMAGE = "WLRM/Burstow RCF damage (dimensionless damage index; Burstow 2003, RSSB)"


#: NaN meanings of fe/subsurface.parquet's MBS-patch columns (the same words as the
#: fe_passage stage's declaration, pipeline.fe.passage_stage).
_HALFSPACE_NAN = "above 0.1 min(a, b) of the MBS patch: the half-space quadrature's limit"
_SUBMODEL_NAN = "deeper than 8 min(a, b) of the MBS patch or half its block: outside the submodel's fine region"

TABLES: tuple[Table, ...] = (
    # ------------------------------------------------------------------ track
    Table("track/sleepers.parquet", "track/sleepers.parquet", "track",
          "one sleeper or bearer of the turnout, in order along x",
          (Column("sleeper_id", "1", "index of the sleeper or bearer, 0 at the start of the approach"),
           Column("x_m", "m", "centre line of the sleeper along the through route, from the switch toe"),
           Column("spacing_m", "m", "local sleeper spacing (central difference of x_m)"),
           Column("zone", None, "'approach', 'switch', 'closure', 'crossing' or 'run_off'"),
           Column("y_min_m", "m", "lateral position of the sleeper's right end"),
           Column("y_max_m", "m", "lateral position of the sleeper's left end"),
           Column("length_m", "m", "length of the sleeper or bearer (y_max_m - y_min_m)"),
           Column("mass_kg", "kg", "mass (the plain-line sleeper's mass per length times the length)"),
           Column("n_rail_seats", "1", "rail seats on it: 2 on the approach, 4 where both routes' rails "
                                       "sit on the bearer, 3 at the crossing nose"),
           Column("ballast_stiffness_N_per_m", "N/m", "vertical ballast stiffness under the whole sleeper "
                                                       "or bearer"))),
    Table("track/switch_slices.parquet", "track/switch_slices.parquet", "track",
          "one station of the planed switch rail along the switch",
          (Column("s_m", "m", "distance from the switch toe along the switch rail"),
           Column("x_m", "m", "the station's x along the through route"),
           Column("head_width_m", "m", "width of the switch rail head at the station (planed near the toe)"),
           Column("height_below_stock_m", "m", "height of the switch rail top below the stock rail top"),
           Column("source", None, "'parametric' (linear ramps of the [turnout.switch] keys) or the path of "
                                  "the measured slices CSV (turnout.switch.slices_csv)"))),
    Table("track/route.parquet", "track/route.parquet", "track",
          "one point of a route's centre line (through and diverging), every 0.1 m of s",
          (Column("route", None, "'through' or 'diverging'"),
           Column("s_m", "m", "arc length along the route from the switch toe (negative on the approach)"),
           Column("x_m", "m", "x of the centre line point"),
           Column("y_m", "m", "y of the centre line point (the diverging route of a right-hand turnout "
                              "goes to y < 0)"),
           Column("heading_rad", "rad", "heading of the centre line from the +x axis (positive to the left)"),
           Column("curvature_1_per_m", "1/m", "curvature of the centre line, 1 / radius, signed like the "
                                              "heading's rate (0 on straight track)"),
           Column("zone", None, "'approach', 'switch', 'closure', 'crossing' or 'run_off' at the point's x"))),
    # ------------------------------------------------------------------ mbs
    Table("mbs/wheel_rail.parquet", "mbs/wheel_rail.parquet", "mbs",
          "one contact point of one wheel at one recorded time step of the MBS passage; every wheel "
          "keeps its first contact slot (contact 0) at every step, in contact or not",
          (Column("time_s", "s", "simulation time"),
           Column("wheelset", "1", "wheelset index, 0 the leading one"),
           Column("side", None, "'left' or 'right' wheel, looking in the direction of travel"),
           Column("contact", "1", "contact point on the wheel: 0 the first, 1 a second point (two-point "
                                  "contact: tread and flange, or stock and switch rail)"),
           Column("x_m", "m", "position of the wheelset along the scenario's route: the route arc length s "
                              "from the toe (equal to x on the through route and the approach; "
                              "track/route.parquet maps s to x)"),
           Column("y_contact_m", "m", "lateral position of the contact point on the rail profile",
                  nan="no contact point on the wheel's first slot (wheel lifted off the rail)"),
           Column("rail", None, "rail under the contact: 'plain', 'stock' or 'switch' in the switch panel, "
                                "'closure' or 'crossing' on the turnout side of those zones"),
           Column("wheel_part", None, "'tread' or 'flange' (contact angle above 0.35 rad, about 20 deg)"),
           Column("Q_N", "N", "vertical contact force on the wheel, up, positive when loaded"),
           Column("Y_N", "N", "lateral contact force on the wheel, towards the track centre"),
           Column("Tx_N", "N", "longitudinal creep force in the contact patch"),
           Column("creep_long", "1", "longitudinal creepage (slip velocity / forward speed)"),
           Column("creep_lat", "1", "lateral creepage"),
           Column("spin_per_m", "1/m", "spin creepage (spin angular velocity / forward speed)"),
           Column("a_m", "m", "semi-axis of the Hertz contact ellipse along the rolling direction (0 without "
                              "contact)"),
           Column("b_m", "m", "semi-axis of the Hertz contact ellipse across it (0 without contact)"),
           Column("p0_Pa", "Pa", "peak Hertz contact pressure, 1.5 N / (pi a b)"),
           Column("tgamma_N", "N", "T-gamma, the energy dissipated in the patch per metre rolled "
                                   "(|Tx creep_long| + |Ty creep_lat|; N = J/m)"),
           Column("contact_angle_rad", "rad", "contact angle of the profiles at the point"),
           Column("rolling_radius_m", "m", "wheel rolling radius at the contact point",
                  nan="no contact point on the wheel's first slot, so no rolling radius"),
           Column("rail_part", "1", "part of the contact table: 0 the stock (or plain) rail, 1 the switch "
                                    "rail; in the crossing zone 0 the wing rail, 1 the nose on the "
                                    "turnout side and 2 the check rail opposite"),
           Column("rail_dz_m", "m", "elastic vertical displacement of the rail under the wheel (flexible "
                                    "track), up"),
           Column("rail_dy_m", "m", "elastic lateral displacement of the rail under the wheel, to the "
                                    "vehicle's left"))),
    Table("mbs/wheelsets.parquet", "mbs/wheelsets.parquet", "mbs",
          "one wheelset at one recorded time step",
          (Column("time_s", "s", "simulation time"),
           Column("wheelset", "1", "wheelset index, 0 the leading one"),
           Column("x_m", "m", "route arc length s of the wheelset centre (as mbs/wheel_rail.parquet's x_m)"),
           Column("y_m", "m", "lateral displacement of the wheelset from the route centre line, to the left "
                              "of the direction of travel"),
           Column("z_m", "m", "height of the wheelset centre"),
           Column("yaw_rad", "rad", "yaw angle relative to the route tangent"),
           Column("roll_rad", "rad", "roll angle"),
           Column("vz_mps", "m/s", "vertical velocity of the wheelset centre"),
           Column("primary_force_z_N", "N", "vertical primary suspension force of the wheelset (both "
                                            "axleboxes), compression positive, static preload included"))),
    Table("mbs/damage.parquet", "mbs/damage.parquet", "mbs",
          "one rail (side and part) in one 0.05 m bin along the route (mbs.damage_bin_m), for one vehicle "
          "passage",
          (Column("x_m", "m", "bin centre, route arc length s"),
           Column("zone", None, "turnout zone at the bin"),
           Column("side", None, "'left' or 'right' rail, looking in the direction of travel"),
           Column("rail", None, "'plain', 'stock', 'switch', 'closure' or 'crossing' (as in "
                                "mbs/wheel_rail.parquet)"),
           Column("damage_per_vehicle", "1", f"{_DAMAGE} of one vehicle passage: the sum over its axles"),
           Column("damage_per_axle_mean", "1", "damage_per_vehicle / number of axles"),
           Column("damage_per_axle_max", "1", "largest damage of one axle in the bin"),
           Column("dominant_wheelset", "1", "wheelset doing the most damage in the bin"),
           Column("wear_per_vehicle_kg_per_m", "kg/m", "worn rail mass per metre of rail of one vehicle "
                                                       "passage (USFD T-gamma wear function)"),
           Column("tgamma_max_N", "N", "largest T-gamma in the bin"),
           Column("q_max_N", "N", "largest vertical wheel load on the rail in the bin"))),
    Table("mbs/hotspots.parquet", "mbs/hotspots.parquet", "mbs",
          "one RCF damage hotspot (a local maximum of the damage smoothed over 0.25 m), best first; "
          "the fe_model stage centres its region on rank 1 unless fe.centre is an x",
          (Column("rank", "1", "1 = most damage per vehicle passage"),
           Column("x_m", "m", "route arc length s of the peak"),
           Column("zone", None, "turnout zone at the peak"),
           Column("side", None, "'left' or 'right' rail"),
           Column("rail", None, "rail part, as in mbs/damage.parquet"),
           Column("damage_per_vehicle", "1", "smoothed damage per vehicle passage at the peak"),
           Column("damage_peak_bin", "1", "largest unsmoothed bin value within 0.25 m of the peak"),
           Column("dominant_wheelset", "1", "wheelset doing the most damage in that bin"),
           Column("tgamma_max_N", "N", "largest T-gamma within 0.25 m of the peak"))),
    Table("mbs/track_receptance.parquet", "mbs/track_receptance.parquet", "mbs",
          "one frequency, direction and load point of the MBS track model's point receptance (the plain "
          "line, one rail on half sleepers: the reference the FE pads are calibrated to)",
          (Column("model", None, "'mbs_plain_line'"),
           *_RECEPTANCE[:1], *_RECEPTANCE[1:],
           Column("x_m", "m", "load point along the reference track: 0 over a sleeper, half a spacing at "
                              "mid-span"),
           *_RECEPTANCE_VALUES)),
    Table("mbs/crossing_transfer.parquet", "mbs/crossing_transfer.parquet", "mbs",
          "one wheelset: its crossing-side wheel's transfer from wing rail to nose (facing; nose to wing "
          "trailing), peak vertical load and dip within -1..2 m of the theoretical nose point "
          "(pipeline.mbs.crossing_transfer); no rows without a crossing",
          (Column("wheelset", "1", "wheelset (0 the leading one in a facing move)"),
           Column("side", None, "'left' or 'right': the crossing-side wheel"),
           Column("transfer_x_m", "m", "route arc length s where the larger share of the wheel's load "
                                       "passes to the other rail part",
                  nan="the wheel does not change part before the last crossing station"),
           Column("transfer_s_from_tnp_m", "m", "the transfer from the theoretical nose point, in travel order",
                  nan="the wheel does not change part before the last crossing station"),
           Column("peak_Q_N", "N", "largest vertical load of the wheel in the window"),
           Column("peak_Q_s_from_tnp_m", "m", "where it occurs, from the TNP in travel order"),
           Column("dip_m", "m", "wheelset centre's lowest height in the window below its mean away from "
                                "the crossing"),
           Column("dip_s_from_tnp_m", "m", "where it occurs, from the TNP in travel order"))),
    # ------------------------------------------------------------------ fe
    Table("fe/modes.parquet", "fe/modes.parquet", "fe_model",
          "one natural mode of the calibrated FE model (up to fe.modes_max_frequency_hz)",
          (Column("mode", "1", "mode number, 1 the lowest"),
           Column("frequency_hz", "Hz", "natural frequency"),
           Column("damping_ratio", "1", "modal damping ratio phi^T C phi / (2 omega) of the Rayleigh damping"),
           Column("energy_share_rail", "1", "share of the mode's kinetic energy in the rails"),
           Column("energy_share_railpad", "1", "share in the railpads"),
           Column("energy_share_baseplate", "1", "share in the baseplates"),
           Column("energy_share_baseplate_pad", "1", "share in the baseplate pads"),
           Column("energy_share_sleeper", "1", "share in the sleepers (the five shares sum to 1)"),
           Column("dominant_part", None, "the part with the largest share"))),
    Table("fe/receptance.parquet", "fe/receptance.parquet", "fe_model",
          "one frequency, direction, load point and model of the FE-against-MBS receptance comparison "
          "(Pillai et al. 2022, Fig. 2)",
          (*_RECEPTANCE,
           Column("x_m", "m", "load point along the track (the FE model's x)"),
           Column("model", None, "'fe' (the calibrated FE model at the row's eta), 'mbs' (the MBS track "
                                 "in the frequency domain) or 'mbs_time_domain' (with the damping of its "
                                 "time integration); the track's declared dashpots make the two MBS rows equal"),
           Column("eta", "1", "pad loss factor of the FE row, eta = beta omega_pad (the model's: by default "
                              "from the declared rail-seat dashpot's beta = c/k; with fe.pad_damping = "
                              "'eta_study' also the study's candidates); fe/calibration.json names the model's",
                  nan="the MBS reference rows (model 'mbs', 'mbs_time_domain') have no FE pad loss factor"),
           *_RECEPTANCE_VALUES)),
    Table("fe/passage.parquet", "fe/passage.parquet", "fe_passage",
          "one time step of a wheel passage over the FE region (Pillai et al. 2022, Fig. 3), per variant",
          (Column("time_s", "s", "simulation time (the MBS passage's clock)"),
           Column("x_m", "m", "wheel position along the track (the FE model's x)"),
           Column("s_m", "m", "the same position as the route arc length s"),
           Column("Q_N", "N", "vertical wheel-rail contact force of the FE passage"),
           Column("wheel_dz_m", "m", "vertical wheel displacement from its value at the first step, up"),
           Column("rail_z_m", "m", "vertical displacement of the rail surface under the wheel, up"),
           Column("Q_mbs_N", "N", "the MBS passage's contact force at the same time (reference)"),
           Column("wheel_dz_mbs_m", "m", "the MBS wheel's vertical displacement from the first step "
                                         "(reference)"),
           Column("variant", None, "'calibrated/mbs' (calibrated substructure, MBS-driven wheel), "
                                   "'rigid/static' (rail seats fixed, constant static load) or "
                                   "'calibrated/mbs_primary_split' (driven by half the wheelset's primary "
                                   "force)"),
           Column("method", None, "time integration: 'modal' or 'newmark'"))),
    Table("fe/subsurface.parquet", "fe/subsurface.parquet", "fe_passage",
          "one depth below the running surface under the wheel at the hotspot (the passage step "
          "nearest it): on the crown line the FE field, the local Hertz field of the FE wheel and their "
          "sum; for the MBS contact patch of the same wheel and instant (gauge corner or flange root, "
          "with its traction; fe/calibration.json subsurface.mbs_patch) the half-space and the FE "
          "submodel, their depth along the patch's normal",
          (Column("depth_m", "m", "depth below the running surface (for the MBS patch: below the contact, "
                                  "along its normal)"),
           *(Column(f"sigma_{c}_{f}_Pa", "Pa", f"stress component {c} of the {what} (x rolling, y lateral, "
                                               f"z vertical; tension positive)")
             for f, what in (("fe", "global FE field"), ("hertz", "Hertz field on the contact axis"),
                             ("total", "sum of the two"))
             for c in ("xx", "yy", "zz", "xy", "yz", "zx")),
           Column("tau_max_Pa", "Pa", "principal (maximum) shear stress of the total field, "
                                      "(sigma_1 - sigma_3) / 2"),
           Column("tau_max_hertz_Pa", "Pa", "principal shear stress of the Hertz field alone"),
           *(Column(f"sigma_{c}_halfspace_Pa", "Pa", f"stress component {c} under the centre of the MBS contact "
                                                   f"patch of the same wheel and instant, half-space with traction "
                                                   f"(x rolling, y across the patch, z along its inward normal)",
                    nan=_HALFSPACE_NAN)
             for c in ("xx", "yy", "zz", "xy", "yz", "zx")),
           *(Column(f"{m}_{f}{'_Pa' if u else ''}", "Pa" if u else "1",
                    f"{what} under the MBS contact patch, {src}, against the depth along its normal",
                    nan=_HALFSPACE_NAN if f == "halfspace" else _SUBMODEL_NAN)
             for f, src in (("halfspace", "half-space with traction (Hamilton 1983; Boussinesq-Cerruti "
                                          "quadrature over the ellipse)"),
                            ("submodel", "fine-meshed rail-head FE submodel (no column with "
                                         "fe.subsurface_submodel = false)"))
             for m, u, what in (("tau_max", True, "principal shear stress at the patch centre"),
                                ("von_mises", True, "von Mises stress at the patch centre"),
                                ("orthogonal_shear_amplitude", True, "(max - min)/2 of tau_zx over the passage"),
                                ("von_mises_max", True, "largest von Mises stress over the passage"),
                                ("dang_van", True, "Dang Van equivalent stress max_t[tau_meso + alpha p_h]"),
                                ("dang_van_index", False, "Dang Van index: Dang Van stress / tau_e (> 1: crack "
                                                          "initiation predicted)"))),
           Column("tau_yz_amplitude_halfspace_Pa", "Pa", "(max - min)/2 of tau_yz over the passage, half-space "
                                                         "(the lateral traction's shear)", nan=_HALFSPACE_NAN),
           Column("principal_shear_max_halfspace_Pa", "Pa", "largest principal shear over the passage, "
                                                            "half-space", nan=_HALFSPACE_NAN))),
    # ------------------------------------------------------------------ sensors
    Table("sensors/candidates.parquet", "sensors/candidates.parquet", "sensors",
          "one candidate sensor channel (docs/sensor_ids.md explains the ids)",
          (Column("sensor_id", None, "unique id, also the column name in the signal tables"),
           Column("kind", None, "'strain_gauge', 'shear_bridge' or 'accelerometer'"),
           Column("x_m", "m", "position along the track (the FE model's x)"),
           Column("rail", "1", "FE rail index: 0 at +y, 1; a switch-rail sensor has the index of the stock "
                               "rail it lies beside"),
           Column("rail_label", None, "'stock' or 'switch' (a user CSV may give others)"),
           Column("face", None, "where on the rail (or sleeper) the sensor sits: foot_bottom, "
                                "foot_top_gauge, foot_top_field, web_gauge, web_field, web_both, "
                                "head_side_gauge, head_side_field, sleeper_top"),
           Column("y_m", "m", "lateral position in the track frame (rail centre line + offset in the section); the "
                              "track frame is the FE region's: lateral from the route's centre line at x, +y left"),
           Column("rail_centre_y_m", "m", "lateral position of the rail part's centre line at x in the same frame "
                                          "(NaN when not known: a user CSV without it); the placement plan draws "
                                          "the sensor at y_m - rail_centre_y_m from that physical rail's centre "
                                          "line", nan="not known (a user candidates CSV without the column)"),
           Column("z_m", "m", "height above the rail foot's bottom face (the sleeper top is below 0)"),
           Column("direction", None, "measuring direction label: x, y, z, xz+45, xz-45 or pm45 (the shear "
                                     "bridge's +-45 deg pair)"),
           Column("dir_x", "1", "x component of the measuring direction's unit vector"),
           Column("dir_y", "1", "y component"),
           Column("dir_z", "1", "z component"),
           Column("gauge_length_m", "m", "active grid length of a strain gauge (0 for accelerometers)"),
           Column("cost", "1", "installed cost in relative units (a quarter-bridge gauge = 1; estimates)"),
           Column("shear_bridge_spacing_m", "m", "distance between a shear bridge's two circuits (0 for "
                                                 "other kinds)"))),
    Table("sensors/labels.parquet", "sensors/labels.parquet", "sensors",
          "one labelled scenario: the healthy passage, and one per fault and severity",
          (Column("scenario_id", None, "scenario id: 'healthy' or '<kind>-<10 hex of SHA-256 of the "
                                       "parameters>'; the signal tables' partition key 'scenario' and the "
                                       "log name logs/<scenario_id>.mcap hold the same value"),
           Column("fault_kind", None, "fault kind (docs/fault_kinds.md) or 'healthy'"),
           Column("category", None, "'healthy', 'structural', 'geometry', 'vehicle' or 'sensor'"),
           Column("location_m", "m", "fault position along the track, absolute (the FE region's centre plus "
                                     "the config's sensors.faults[i].location_m, which is relative to it)",
                  nan=_NO_PLACE),
           Column("severity", "per row: severity_unit", "fault severity in the kind's unit "
                                                        "(docs/fault_kinds.md); 0 for the healthy scenario"),
           Column("severity_unit", None, "unit of the row's severity: the kind's (fault registry), for a "
                                         "sensor fault in the faulted sensor's measurand ('1' for a strain, "
                                         "'m/s^2', '1/s' for a strain drift); '1' for the healthy scenario"),
           Column("onset_s", "s", "fault onset time (structural and vehicle faults: present from the start)"),
           Column("params", None, "the fault's parameters as JSON (rail, sensor_id, wheel, size_m, ...; "
                                  "what the scenario id hashes)")),
          notes=("A sweep's sensors/labels.parquet adds sweep_scenario_id (the sweep scenario a passage "
                 "belongs to).",)),
    Table("sensors/features.parquet", "sensors/features.parquet", "sensors",
          "one scenario: a placement feature per candidate",
          (Column("scenario_id", None, "scenario id (sensors/labels.parquet)"),),
          sensor_columns=SensorColumns(
              "peak-to-peak of the candidate's noise-free signal at its sample rate, in the measurand's "
              "unit", ("strain_gauge", "shear_bridge", "accelerometer"))),
    Table("sensors/signals/scenario=<id>/part-<k>.parquet", "sensors/signals/scenario=*/part-*.parquet",
          "sensors",
          "one sample of every strain gauge and shear bridge of one scenario, at sensors.strain_sample_rate_hz "
          "(1000 Hz by default): the strain-rate table",
          (Column("time_s", "s", "sample time, the MBS passage's clock (the record starts after the run-in; "
                                 "add it to record_start_utc for a date)"),),
          sensor_columns=SensorColumns(
              "the sensor's output after the sensor chain (noise, drift, anti-alias filter, ADC, the "
              "scenario's sensor fault): indicated strain", ("strain_gauge", "shear_bridge"),
              nan="a missing sample (a dropout fault from its onset)"),
          partition_key=Column("scenario", None, "hive partition key: the scenario id "
                                                 "(sensors/labels.parquet's scenario_id)"),
          notes=("Each sensor column's field metadata also holds the candidate's sensor_id, kind, x_m, rail, "
                 "face, y_m, z_m, direction and gauge_length_m (as text).",
                 "The schema metadata snc.run holds scenario_id, sample_rate_hz, t0_s, response_model, seed, "
                 "record_start_utc and scenario_labels (the scenario's label and its sensor-fault labels).")),
    Table("sensors/signals_<fs>hz/scenario=<id>/part-<k>.parquet", "sensors/signals_*hz/scenario=*/part-*.parquet",
          "sensors",
          "one sample of every accelerometer of one scenario, at sensors.accel_sample_rate_hz (the default "
          "run writes sensors/signals_5000hz)",
          (Column("time_s", "s", "sample time, the MBS passage's clock"),),
          sensor_columns=SensorColumns(
              "the accelerometer's output after the sensor chain: acceleration along its direction",
              ("accelerometer",), nan="a missing sample (a dropout fault from its onset)"),
          partition_key=Column("scenario", None, "hive partition key: the scenario id"),
          notes=("Field and schema metadata as in sensors/signals.",)),
    # ------------------------------------------------------------------ placement
    Table("placement/ranking.parquet", "placement/ranking.parquet", "placement",
          "one candidate, in ranked order (best first); the first n_selected rows (the placement stage's "
          "metric, placement.k) are the chosen sensors",
          (Column("rank", "1", "1 = picked first: the greedy picks in order, then the other candidates by "
                               "their marginal gain on top of the selection; equal gains (within 1e-12 + "
                               "1e-9 |gain|) ordered by the gain in summed detection margin, then by "
                               "sensor_id (pipeline/placement/greedy.py), never by row order"),
           Column("sensor_id", None, "candidate id"),
           Column("kind", None, "candidate kind"),
           Column("x_m", "m", "position along the track"),
           Column("rail", "1", "FE rail index"),
           Column("face", None, "face (sensors/candidates.parquet)"),
           Column("score", "1", "the candidate's objective alone: expected detection probability "
                                "(detection) or nats (information, reconstruction)"),
           Column("marginal_gain", "1", "gain of the objective when the candidate is added at its rank",
                  nan="a forbidden candidate (ranked last)"),
           Column("criterion", None, "'detection', 'information' or 'reconstruction'"),
           Column("rail_label", None, "'stock' or 'switch'"),
           Column("y_m", "m", "lateral position in the track frame"),
           Column("rail_centre_y_m", "m", "lateral position of the rail part's centre line "
                                          "(sensors/candidates.parquet)",
                  nan="not known (a user candidates CSV without the column)"),
           Column("cost", "1", "relative cost (sensors/candidates.parquet)"),
           Column("feature", None, "response feature the ranking used for the candidate (e.g. peak_to_peak)"))),
    Table("placement/detection.parquet", "placement/detection.parquet", "placement",
          "one fault condition with the first k ranked sensors, k = 1 .. n_selected",
          (Column("k", "1", "number of sensors: the first k of the ranking"),
           Column("fault_kind", None, "fault kind of the condition"),
           Column("fault_location_m", "m", "fault position along the track (absolute)", nan=_NO_PLACE),
           Column("detection_probability", "1", "probability of detecting the condition with the k sensors "
                                                "at the false-alarm rate of the placement settings"),
           Column("scenario", None, "the fault condition: its scenario id (sensors/labels.parquet's "
                                    "scenario_id; the column is named like the partition key)"))),
    Table("placement/pod.parquet", "placement/pod.parquet", "placement",
          "one fault condition (kind x place x severity) with the selected sensors (the first k of the "
          "ranking): its detection probability, and its kind's POD curve against severity with a90 and "
          "a90/95 (MIL-HDBK-1823A; with a population the mean of the places' detection probabilities, "
          "pipeline/placement/pod_population.py; else a-hat vs a, pipeline/placement/pod.py); with a "
          "population also kind gain, a gain error on each selected sensor (placement.sensor_gain_errors, "
          "pipeline/placement/sensor_faults.py)",
          (Column("k", "1", "number of sensors in the set: the placement stage's n_selected"),
           Column("fault_kind", None, "fault kind of the condition"),
           Column("scenario", None, "the fault condition: its scenario id (sensors/labels.parquet)"),
           Column("fault_location_m", "m", "fault position along the track (absolute)",
                  nan="a fault without a place on the track: wheel faults and the sensors stage's sensor "
                      "faults (the population's gain rows carry their sensor's x)"),
           Column("severity", "per row: severity_unit", "the condition's severity in its kind's unit"),
           Column("severity_unit", None, "unit of the row's severity, a90 and a90_95 (the kind's, "
                                         "pipeline.faults.kinds; a sensor fault's measurand)"),
           Column("n_passages", "1", "faulted passages of the condition"),
           Column("detection_margin", "1", "Mahalanobis size d of the condition's mean shift on the set, in "
                                           "units of the healthy statistic's standard deviation (with a "
                                           "population: its leave-one-out spread)"),
           Column("detection_probability", "1", "Pd = Q(z - d) at the false-alarm rate placement.pfa, "
                                                "z = decision_threshold (with a population: Student t tail, "
                                                "pipeline.population.statistics)"),
           Column("pod_fit", "1", "the kind's fitted POD at the row's severity",
                  nan=_POD_NAN),
           Column("a90", "per row: severity_unit", "severity detected with probability 0.9 (fitted curve)",
                  nan=_POD_NAN),
           Column("a90_95", "per row: severity_unit", "95 % upper confidence bound of a90 (population: "
                                                      "percentile bootstrap over the kind's places, fixed "
                                                      "seed; a-hat vs a: Wald, delta method, Cheng & Iles 1983)",
                  nan=_POD_NAN),
           Column("fit_intercept", "1", "a-hat vs a intercept b0: a-hat = b0 + b1 x (a-hat = d, or ln d where "
                                        "pod_model is log_signal_response; x = ln severity, or severity where "
                                        "severity_scale is linear)",
                  nan=_POD_NAN_LINE),
           Column("fit_slope", "1", "a-hat vs a slope b1, per unit of x",
                  nan=_POD_NAN_LINE),
           Column("fit_sd", "1", "standard deviation of one passage's response about the line: the "
                                 "conditions' scatter and the statistic's own unit sd in quadrature",
                  nan=_POD_NAN_LINE),
           Column("severity_scale", None, "'log' (POD against ln severity) or 'linear' (a kind with a "
                                          "severity <= 0)"),
           Column("pod_model", None, "'population' (the mean over the kind's places of their Pd, ln d "
                                     "interpolated in ln severity per place: the population's), "
                                     "'signal_response' (a-hat = d vs a fitted), 'log_signal_response' "
                                     "(a-hat = ln d, threshold ln z, passage sd 1/z) or 'none'"),
           Column("pod_note", None, "the fit's parameters, or why the kind has no POD curve"),
           Column("decision_threshold", "1", "threshold z = Q^-1(pfa) of the detection statistic (healthy: "
                                             "N(0, 1)); with a population the Student bound t_(n-1)^-1(1 - pfa) "
                                             "of n leave-one-out values"),
           Column("tail_df", "1", "Student t degrees of freedom of detection_probability and of the "
                                  "population POD (n - 1 leave-one-out values)",
                  nan="normal tail (no population)"),
           Column("n_healthy_passages", "1", "healthy passages the healthy statistics rest on"),
           Column("healthy_model", None, "'sample' (healthy variability of >= 2 passages plus sensor noise), "
                                         "'noise-only' (one healthy passage: the sensor noise alone) or "
                                         "'population (...)' (the population stage's healthy fit passages)"))),
    Table("population/passages.parquet", "population/passages.parquet", "population",
          "one passage of the healthy traffic population: its draw, its FE wheels' peak loads, its timings",
          (Column("index", "1", "passage number in the population"),
           Column("vehicle", None, "vehicle preset"),
           Column("axle_load_N", "N", "static axle load"),
           Column("speed_mps", "m/s", "speed"),
           Column("friction", "1", "wheel-rail friction coefficient"),
           Column("hollow_depth_m", "m", "wheel hollow depth (0: S1002 new)"),
           Column("irregularity_seed", "1", "seed of the track irregularity realisation"),
           Column("held_out", "1", "passage held out of the detector's fit (validation)"),
           *(Column(f"wheel{i}_Q_max_N", "N", f"peak vertical load of FE wheel {i} in the FE window")
             for i in range(4)),
           Column("fe_healthy_s", "s", "wall time of the FE provider and the healthy features"),
           Column("fe_faults_s", "s", "wall time of the fault conditions re-analysed on the passage"),
           Column("n_faults", "1", "fault conditions re-analysed on the passage"),
           Column("contact_tables_s", "s", "wall time of the wheel's contact tables (0 when built before)"),
           Column("mbs_s", "s", "wall time of the short MBS passage"),
           Column("t_end_s", "s", "simulated time of the short MBS passage"),
           Column("passage_s", "s", "wall time of the whole passage task")),
          notes=("The wheel columns are those of sensors.fe_wheelsets = 2 (four wheels).",)),
    Table("population/features.parquet", "population/features.parquet", "population",
          "one passage with one condition (healthy or a fault re-analysed on the same wheel loads): a "
          "placement feature per candidate",
          (Column("passage", "1", "passage number (population/passages.parquet index)"),
           Column("scenario_id", None, "'healthy' or the fault condition (population/conditions.parquet)"),
           Column("fault_kind", None, "fault kind ('healthy')"),
           Column("location_m", "m", "fault position along the track (absolute)",
                  nan="the healthy passage, or a fault without a place (wheel flat)"),
           Column("severity", "1", "severity in the kind's unit (severity_unit)"),
           Column("severity_unit", None, "unit of the severity"),
           Column("held_out", "1", "the passage is held out of the detector's fit")),
          sensor_columns=SensorColumns(
              "peak-to-peak of the candidate's noise-free signal at its sample rate, in the measurand's unit; "
              "for a sleeper-top accelerometer (population.bearer_highpass_hz > 0) of the bearer displacement "
              "twice integrated from it, m (pipeline.sensors.bearer); for a sleeper-top accelerometer on a "
              "bearer of the crossing transition (a region at the crossing, "
              "population.crossing_indicator_wavelengths_m set) the crossing condition indicator, the RMS of "
              "the acceleration band-passed by track wavelength, m/s^2 (pipeline.sensors.crossing_indicator). "
              "Each column's field metadata `feature` names its feature (pipeline.population.units)",
              ("strain_gauge", "shear_bridge", "accelerometer"), unit_rule=run_feature_units,
              unit_note=f"`{BEARER_UNIT}` for an accelerometer on the face {BEARER_FACE} when "
                        f"population.bearer_highpass_hz > 0, unless its feature is the crossing indicator "
                        f"(pipeline.population.units)")),
    Table("population/conditions.parquet", "population/conditions.parquet", "population",
          "one fault condition of the fault population (kind x place x severity), as sensors/labels.parquet",
          (Column("scenario_id", None, "condition id: <kind>-<10 hex of the parameters' SHA-256>"),
           Column("fault_kind", None, "fault kind"),
           Column("category", None, "structural, vehicle"),
           Column("location_m", "m", "fault position along the track (absolute)",
                  nan="a fault without a place on the track (wheel flat)"),
           Column("severity", "per row: severity_unit", "severity in the kind's unit"),
           Column("severity_unit", None, "the kind's severity unit (pipeline.faults.kinds)"),
           Column("onset_s", "s", "fault onset"),
           Column("params", None, "the fault's parameters (JSON)"))),
    Table("placement/held_out_pod.parquet", "placement/held_out_pod.parquet", "placement (with a population)",
          "one fault kind: the POD measured on the held-out passages at the kind's claimed a90",
          (Column("fault_kind", None, "fault kind"),
           Column("claimed_a90", "1", "the kind's a90 of placement/pod.parquet (its severity unit)",
                  nan="the kind has no POD curve or its a90 is not reached"),
           Column("n_trials", "1", "held-out faulted passages of the kind"),
           Column("n_detected", "1", "of them, detected (matched statistic above its leave-one-out threshold)"),
           Column("measured_pod_at_a90", "1", "the trials' hit rates at the tested severities, made non-decreasing "
                                              "(isotonic, pool-adjacent-violators); their departure from the "
                                              "claimed POD at the two tested severities around claimed_a90, "
                                              "interpolated in ln severity and added to the claim there (0.9): "
                                              "the claim's curve read with the held-out data "
                                              "(pipeline/placement/pod.py isotonic_pod_at; note)",
                  nan="not estimable (note says why)"),
           Column("measured_pod_se", "1", "standard error of measured_pod_at_a90 (binomial per pooled block, "
                                          "combined with the interpolation weights)",
                  nan="not estimable (note says why)"),
           Column("hit_miss_pod_at_a90", "1", "MIL-HDBK-1823A's probit hit/miss fit (ln severity) of the trials, "
                                              "at claimed_a90: for comparison",
                  nan="no finite hit/miss fit (separated trials) or no claimed a90 (note says why)"),
           Column("claimed_pod", "1", "the claim at a90: 0.9"),
           Column("n_healthy_held_out", "1", "held-out healthy passages"),
           Column("false_alarms", "1", "held-out healthy passages above the threshold of any condition's detector"),
           Column("false_alarm_tests", "1", "held-out healthy passages x conditions tested (gain: x selected "
                                            "sensors, whose gain conditions share one statistic)"),
           Column("false_alarm_exceedances", "1", "of them, above the condition's threshold"),
           Column("false_alarm_rate", "1", "exceedances / tests: to compare with pfa"),
           Column("pfa", "1", "false-alarm probability claimed per passage and condition (placement.pfa)"),
           Column("any_alarm_bound", "1", "min(1, conditions x pfa): union bound of a passage alarming for any "
                                          "condition"),
           Column("healthy_spread_ratio", "1", "RMS over held-out healthy passages and conditions of the "
                                               "statistic / its leave-one-out spread (1: the calibration holds)"),
           Column("note", None, "the tested severities the measured POD is read between; why it or the "
                                "hit/miss fit is not estimable, if so"))),
    Table("placement/healthy_cv.parquet", "placement/healthy_cv.parquet", "placement (with a population)",
          "one selected sensor: the healthy population's coefficient of variation of its feature",
          (Column("sensor_id", None, "sensor id"),
           Column("kind", None, "candidate kind"),
           Column("cv_raw", "1", "sd / mean of the feature over the healthy fit passages"),
           Column("cv_normalised", "1", "sd of the load-and-speed regression residual / mean feature"),
           Column("healthy_mean", "1", "mean feature (the sensor's measurand unit)"),
           Column("gain_a90", "1", "gain error of the sensor found with probability 0.9 by its own detector "
                                   "(placement.sensor_gain_errors; pipeline/placement/sensor_faults.py)",
                  nan="no sensor-fault population (placement.sensor_gain_errors = []) or not reached "
                      "within the tested gain errors (gain_a90_note)"),
           Column("gain_a90_note", None, "why gain_a90 is not estimable or not reached, if so",
                  nan="no sensor-fault population"))),
    Table("placement/a90_map.parquet", "placement/a90_map.parquet", "placement (with a population)",
          "one fault kind at one place: a90 of the selected set over that place's severities",
          (Column("fault_kind", None, "fault kind"),
           Column("fault_location_m", "m", "fault position along the track (absolute)"),
           Column("n_severities", "1", "severities simulated at the place"),
           Column("a90", "1", "severity detected with probability 0.9 at the place (its curve of the "
                              "population POD: its ln d interpolated in ln severity)",
                  nan="not estimable or not reached at the place (note says why)"),
           Column("severity_unit", None, "unit of a90"),
           Column("note", None, "why a90 is not estimable or not reached, if so"))),
)


def table_for(path: str) -> Table:
    """The documented table a file of a run belongs to (``path`` relative to the run
    directory, e.g. ``"sensors/signals_5000hz/scenario=healthy/part-0.parquet"``);
    KeyError naming the path if no table covers it."""
    for t in TABLES:
        if fnmatch.fnmatchcase(path, t.pattern):
            return t
    raise KeyError(f"no documented table covers {path!r}")


#: Figure path -> caption (the report shows these under the figures).
FIGURES: Mapping[str, str] = {
    "figures/turnout_layout.png": "Turnout plan: sleepers and bearers, the rails of both routes, switch rails, "
                                  "toe, heel and crossing nose (lateral scale exaggerated), and the switch "
                                  "panel enlarged.",
    "figures/switch_slices.png": "Switch rail planing: cross-sections of the stock and the planed switch rail "
                                 "head at stations along the switch.",
    "figures/mbs_forces.png": "Wheel-rail contact forces along the route in the MBS passage: vertical Q and "
                              "lateral Y of the leading wheelset's wheels (trailing wheelsets thin).",
    "figures/mbs_wheelset_lateral.png": "Lateral displacement of each wheelset from the route centre line in "
                                        "the MBS passage.",
    "figures/mbs_damage.png": "RCF damage (WLRM) per vehicle passage along the turnout, per rail, with the "
                              "ranked hotspots marked.",
    "figures/mbs_receptance.png": "Point receptance of the MBS track model (plain line), vertical and lateral, "
                                  "over a sleeper and at mid-span: magnitude and phase.",
    "figures/mbs_crossing_transfer.png": "The leading wheelset's crossing-side wheel across the crossing: Q on "
                                         "the wing rail and on the nose, the contact's lateral position on each, "
                                         "and the wheelset's height change (the dip), against position from the "
                                         "theoretical nose point; the transfer dashed, the real point dotted.",
    "figures/fe_receptance.png": "FE against MBS point receptance, vertical and lateral, over a sleeper and at "
                                 "mid-span, at the model's pad damping (and after an eta study at several eta; Pillai et al. 2022, Fig. 2).",
    "figures/fe_eta_study.png": "Receptance misfit of the FE model against the MBS track (dB RMS) for each "
                                "pad loss factor eta; the chosen eta marked (only with fe.pad_damping = 'eta_study').",
    "figures/fe_passage.png": "Wheel passage over the FE region: vertical contact force and wheel "
                              "displacement of the MBS, the calibrated FE driven by the MBS wheel, and the "
                              "rigid FE under the static load (Pillai et al. 2022, Fig. 3).",
    "figures/fe_subsurface.png": "Principal shear stress against depth under the wheel at the hotspot: FE "
                                 "plus Hertz, and Hertz alone.",
    "figures/fe_subsurface_patch.png": "Under the MBS contact patch at the hotspot (gauge corner or flange root, "
                                       "with traction): principal shear, orthogonal shear amplitude and von "
                                       "Mises against depth, half-space and FE submodel; Dang Van index.",
    "figures/sensor_candidates.png": "Candidate sensors in plan (x, y) and in the rail cross-section (y, z), "
                                     "by kind.",
    "figures/sensor_signals.png": "Example sensor signals (a strain gauge, a shear bridge, an accelerometer) "
                                  "in the first scenarios.",
    "figures/placement_plan.png": "Sensor placement on the turnout plan: the chosen sensors numbered by rank, "
                                  "the other candidates grey.",
    "figures/detection_vs_k.png": "Detection probability of each fault kind with the first k ranked sensors "
                                  "(one panel per fault kind).",
    "figures/placement_pod.png": "Probability of detection against severity for the chosen sensors, one panel "
                                 "per fault kind: each condition's detection probability, and where the kind "
                                 "has conditions at several severities its POD curve (with a population the "
                                 "mean of its places' detection probabilities, else a-hat vs a) with a90 "
                                 "(solid) and a90/95 (dashed) (MIL-HDBK-1823A).",
    "figures/placement_a90_map.png": "a90 of the chosen sensors along the region, per fault kind (the "
                                     "severity detected with probability 0.9 at each place; open markers: "
                                     "none within the simulated severities).",
    "figures/detection_confusion.png": "Baseline fault detector (snc train): confusion matrices on the "
                                       "held-out scenarios.",
}

#: Other files of a run: path (pattern) -> what it holds.
DOCUMENTS: Mapping[str, str] = {
    "manifest.json": "resolved config, seed, package versions, and per stage its hash, status, seconds, "
                     "outputs (path, bytes, SHA-256) and metrics",
    "run.log": "the progress lines of every `snc run` into this folder (stage, substage, counts, time "
               "left, third-party warnings), each with its UTC time, appended line by line "
               "(pipeline/progress.py); kept by the one-run cleanup like the manifest, not a stage output",
    "mbs/verification.json": "checks of the MBS passage: static wheel loads against the vehicle weight, "
                             "solver counters, timings",
    "fe/calibration.json": "the FE calibration: the FE region and its hotspot, pad moduli E = kL/A and rail "
                           "seat stiffness, Rayleigh beta and where it came from (pad_damping), the eta study and the chosen "
                           "eta when one ran, the mesh",
    "fe/model.inp": "the calibrated FE model as an Abaqus/CalculiX input deck (*FREQUENCY step)",
    "logs/<scenario_id>.mcap": "the scenario's MCAP log (docs/mcap.md): the same samples as the signal "
                               "tables, wheel-rail forces, events, the labels and the config",
    "figures/*.png": "the stages' figures (captions in the report)",
    "report.html": "the self-contained report of the run (snc report)",
}


def _missing_count(column: pa.ChunkedArray) -> int:
    """Nulls plus NaNs of a column."""
    n = column.null_count
    if pa.types.is_floating(column.type):
        n += pc.sum(pc.is_nan(column).cast(pa.int64())).as_py() or 0
    return int(n)


def _candidates(run: Path) -> pd.DataFrame:
    """The run's candidates (sensor_id, kind, and face where the table has it); empty
    without sensors/candidates.parquet."""
    path = run / "sensors" / "candidates.parquet"
    if not path.is_file():
        return pd.DataFrame({"sensor_id": [], "kind": []})
    names = set(pq.read_schema(path).names)
    return pq.read_table(path, columns=[c for c in ("sensor_id", "kind", "face") if c in names]).to_pandas()


def _run_config(run: Path) -> dict:
    """The run's config as its manifest.json records it ({} without one)."""
    path = run / "manifest.json"
    if not path.is_file():
        return {}
    return json.loads(path.read_text()).get("config") or {}


def _family_units(run: Path, rel: str, fam: SensorColumns, candidates: pd.DataFrame,
                  kinds: Mapping[str, str], features: Mapping[str, str]) -> tuple[dict[str, str], list[str]]:
    """Expected unit per sensor id of a family's columns: its unit rule on the run's
    candidates and config, else the kind's unit; and the problem if the rule cannot say."""
    if fam.unit_rule is None:
        return {sid: fam.unit(k) for sid, k in kinds.items() if k in fam.kinds}, []
    try:
        return dict(fam.unit_rule(candidates, _run_config(run), features)), []
    except KeyError as exc:
        key = exc.args[0] if exc.args else "?"
        return {}, [f"{rel}: the run's manifest.json config gives no {key}, on which the unit of its "
                    f"sensor columns depends"]


def _check_file(run: Path, rel: str, doc: Table, candidates: pd.DataFrame) -> list[str]:
    """Problems of one Parquet file against its documented table."""
    problems = []
    table = pq.read_table(run / rel)
    schema = table.schema
    kinds = dict(zip(candidates["sensor_id"], candidates["kind"]))
    fam = doc.sensor_columns
    units = {}
    if fam is not None:
        features = {f.name: field_metadata(f).get("feature") for f in schema}
        units, problems = _family_units(run, rel, fam, candidates, kinds, features)
    for f in schema:
        col = doc.column(f.name)
        if col is not None:
            unit, nan = col.unit, col.nan
        elif fam is not None and kinds.get(f.name) in fam.kinds:
            if f.name not in units:     # the unit rule could not say (reported once above)
                continue
            unit, nan = units[f.name], fam.nan
        else:
            problems.append(f"{rel}: column {f.name!r} is not in the data dictionary ({doc.path})")
            continue
        got = field_metadata(f).get("unit")
        if got != unit:
            problems.append(f"{rel}: column {f.name!r} has unit {got!r}, the dictionary says {unit!r}")
        if nan is None and _missing_count(table.column(f.name)):
            problems.append(f"{rel}: column {f.name!r} holds NaN or missing values, which the dictionary "
                            f"does not give a meaning")
        if col is None and doc.partition_key is not None:
            extra = sorted(set(field_metadata(f)) - {"unit"})
            if extra != sorted(SENSOR_FIELD_METADATA_KEYS):
                problems.append(f"{rel}: column {f.name!r} has field metadata {extra}, the dictionary says "
                                f"{sorted(SENSOR_FIELD_METADATA_KEYS)}")
    for name in doc.names:
        if name not in schema.names:
            problems.append(f"{rel}: documented column {name!r} is missing")
    raw = (schema.metadata or {}).get(RUN_METADATA_KEY.encode())
    run_keys = sorted(json.loads(raw)) if raw else []
    want = SIGNAL_RUN_METADATA_KEYS if doc.partition_key is not None else RUN_METADATA_KEYS
    if doc.partition_key is not None and run_keys != sorted(want):
        problems.append(f"{rel}: run metadata keys {run_keys}, the dictionary says {sorted(want)}")
    elif doc.partition_key is None and not set(want) <= set(run_keys):
        problems.append(f"{rel}: run metadata keys {run_keys} lack {sorted(set(want) - set(run_keys))}")
    return problems


def check_run_tables(run_dir, expected: Sequence[str] | None = None) -> list[str]:
    """What in a run directory's Parquet tables disagrees with the data dictionary.

    Every Parquet file (outside ``.cache``) must belong to a documented table; every
    column must be documented (a column named by sensor id: a candidate of
    ``sensors/candidates.parquet`` of one of the family's kinds), carry the documented
    unit in its field metadata (none for a text column; for a family with a unit rule,
    the rule's on the run's candidates and manifest.json config) and hold NaN or missing values
    only where the dictionary says what they mean; every documented column must be
    there; the run metadata must have the documented keys. ``expected`` (table paths as
    in :data:`TABLES`; default every table) must each have a file. Returns one line per
    problem, naming the file and the column (empty: the run agrees).
    """
    run = Path(run_dir)
    problems = []
    candidates = _candidates(run)
    seen: set[str] = set()
    for path in sorted(run.rglob("*.parquet")):
        rel = path.relative_to(run).as_posix()
        if rel.startswith(".cache/"):
            continue
        try:
            doc = table_for(rel)
        except KeyError:
            problems.append(f"{rel}: not a table of the data dictionary")
            continue
        seen.add(doc.path)
        problems += _check_file(run, rel, doc, candidates)
    for name in (expected if expected is not None else [t.path for t in TABLES]):
        if name not in seen:
            problems.append(f"{name}: documented table not written")
    return problems
