"""The `fe_passage` stage: the MBS wheel's passage over the calibrated FE model.

Runs after the `mbs` and `fe_model` stages (DESIGN.md stage 2; the split of issue 23)
and hands on :class:`FEPassageResult`; the sensors stage combines it with the model
into :class:`FEStageResult` (:func:`fe_stage_result`):

1. Wheel passage (Pillai et al. 2022 Fig. 3): the hotspot-side wheel of the MBS
   leading wheelset over the FE region, (a) on the calibrated substructure, driven by
   the MBS interface force on the wheel and its kinematics (the equivalent rail-surface
   geometry the MBS wheel ran over, :func:`pipeline.fe.mbs_input.mbs_rail_geometry`)
   in Hertz contact, (b) on a rigid substructure (rail seats fixed) under the constant
   MBS static wheel load; both against the MBS contact force and wheel displacement
   with RMS errors (fe/passage.parquet, headline metric ``headline_rms_ratio``).
2. Subsurface stress in the rail head under the wheel at the hotspot
   (fe/subsurface.parquet, :func:`subsurface_table`): (a) on the crown line, the global
   FE field plus the local Hertz field of the FE wheel's crown contact (columns
   ``*_fe_Pa``, ``*_hertz_Pa``, ``*_total_Pa``); (b) for the MBS contact patch of the
   same wheel at the same instant (:func:`mbs_contact_patch`: its place on the profile,
   gauge corner or flange root, a, b, p0 and the tangential traction), the half-space
   solution with traction (:func:`pipeline.contact.hamilton.rolling_profile`, columns
   ``*_halfspace*``) and the fine-meshed rail-head submodel under the same load
   (:func:`pipeline.fe.contact_submodel.contact_submodel`, columns ``*_submodel*``):
   orthogonal shear, von Mises and the Dang Van index against depth along the patch's
   normal.
3. fe/calibration.json: the model's calibration record with the region (the hotspot,
   route, move, speed), the wheel, the passage's errors and the subsurface peak.

The MBS tables' conventions and their conversion to the FE frame:
:mod:`pipeline.fe.mbs_input`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline import progress
from pipeline.contact.hamilton import DANG_VAN_ALPHA, DANG_VAN_TAU_E_PA, rolling_profile
from pipeline.fe.contact_submodel import contact_submodel
from pipeline.fe.figures import plot_passage, plot_subsurface
from pipeline.fe.mbs_input import (along, leading_wheelset, mbs_crossing_nose_share, mbs_rail_dz, mbs_rail_geometry,
                                   mbs_wheel_input, move_direction, passage_window, route_table,
                                   wheel_params)
from pipeline.fe.model_stage import FEModelResult, fe_region, picklable_model
from pipeline.fe.passage import FEPassage, SharedContact, simulate_fe_passage
from pipeline.fe.response import subsurface_under_wheel
from pipeline.fe.structure import SWITCH_RAIL, LinearStructure, rail_part, structure_of
from pipeline.fe.wheel_input import GRAVITY_MPS2, WheelInput, WheelParams
from pipeline.runner.plausibility import declare_not_applicable
from pipeline.runner.stage import Stage, StageInputs, StageResult

__all__ = ["FEPassageResult", "FEStageResult", "fe_stage_result", "fe_passage_stage",
           "FE_PASSAGE_STAGE", "fe_rail_part", "rms_m", "RIGID_N_MODES", "SUBSURFACE_DEPTH_M",
           "mbs_contact_patch", "crown_patch", "patch_subsurface", "plot_patch_subsurface", "PATCH_COLUMNS",
           "peak_depth_m"]

#: Modes of the rigid-substructure model (its passage is quasi-static under a constant
#: load; the static correction carries the truncated modes).
RIGID_N_MODES = 40
#: Depths below the running surface of the subsurface profile, m (rail head ~ 49 mm):
#: 0.1 mm steps from 0.05 mm to 6 mm (an MBS gauge-corner patch is ~1.5 mm wide, its
#: shear peak ~1 mm deep), then 0.5 mm steps to 30 mm. The half-space quadrature needs
#: a depth > 0 (pipeline.contact.hamilton).
SUBSURFACE_DEPTH_M = np.round(np.r_[np.arange(0.05e-3, 6.0e-3, 0.1e-3), np.arange(6.5e-3, 30.01e-3, 0.5e-3)], 9)


# --------------------------------------------------------------------------- results
def _without_structures(state: dict) -> dict:
    """A pickling state whose passages drop their solvers (sparse factorisations cannot
    be pickled; :meth:`FEStageResult.structure` rebuilds them)."""
    for k in ("passage", "rigid_passage"):
        if state.get(k) is not None:
            state[k] = dataclasses.replace(state[k], structure=None)
    return state


@dataclass
class FEPassageResult:
    """What the `fe_passage` stage hands on (SI units, FE model frame): everything of
    :class:`FEStageResult` but the model, which is the `fe_model` stage's (so the cache
    does not hold it twice).

    Attributes
    ----------
    wheel_input : WheelInput
        The MBS leading wheel's excitation over the passage window (FE x).
    passage : FEPassage
        The calibrated passage (MBS-driven wheel), modal method.
    centre_x_m : float
        Centre of the FE region (layout x), m.
    hotspot : dict
        The hotspot the region is centred on (rank, s_m, x_m, side, rail, zone, fe_rail,
        damage_per_vehicle, ...); ``{"source": "config", ...}`` when ``fe.centre`` is an x.
    calibration : dict
        fe/calibration.json.
    rail : int
        FE rail index the wheel runs on (the hotspot's rail).
    rigid_passage : FEPassage, optional
        The rigid-substructure / static-load passage.
    rail_geometry_m : ndarray, optional
        Equivalent rail-surface geometry along ``wheel_input.x_m``
        (:func:`pipeline.fe.mbs_input.mbs_rail_geometry`), the ``irregularity`` of the
        calibrated passage.
    """

    wheel_input: WheelInput
    passage: FEPassage
    centre_x_m: float
    hotspot: dict
    calibration: dict
    rail: int = 0
    rigid_passage: FEPassage | None = None
    rail_geometry_m: np.ndarray | None = None

    def __getstate__(self):
        return _without_structures(dict(self.__dict__))

    def __setstate__(self, state):
        self.__dict__.update(state)


@dataclass
class FEStageResult:
    """The FE model and its passage together, as the sensors stage reads them (SI units,
    FE model frame): :func:`fe_stage_result` of the `fe_model` and `fe_passage` values.

    Attributes
    ----------
    model : TrackFEModel
        The calibrated model (chosen η), with its cached modal basis.
    wheel_input, passage, centre_x_m, hotspot, calibration, rail, rigid_passage, rail_geometry_m
        As :class:`FEPassageResult`.

    Pickling drops the model's sparse factorisations and the passages' solvers, which
    cannot be pickled; they are rebuilt on first use (:meth:`structure`).
    """

    model: object
    wheel_input: WheelInput
    passage: FEPassage
    centre_x_m: float
    hotspot: dict
    calibration: dict
    rail: int = 0
    rigid_passage: FEPassage | None = None
    rail_geometry_m: np.ndarray | None = None

    def irregularity(self):
        """Callable x_m -> the equivalent MBS rail geometry (m) the passage ran over, for
        re-analyses (e.g. faulted structures) of the same passage."""
        if self.rail_geometry_m is None:
            return None
        return along(self.wheel_input.x_m, self.rail_geometry_m)

    def structure(self) -> LinearStructure:
        """The calibrated model's solvers (the passage's, else rebuilt from the model)."""
        if self.passage.structure is not None:
            return self.passage.structure
        return structure_of(self.model, "calibrated", self.rail,
                            f_max_hz=self.model.modes_max_frequency_hz)

    def __getstate__(self):
        state = dict(self.__dict__)
        state["model"] = picklable_model(self.model)
        return _without_structures(state)

    def __setstate__(self, state):
        self.__dict__.update(state)


def fe_stage_result(model: FEModelResult, passage: FEPassageResult) -> FEStageResult:
    """The `fe_model` stage's model with the `fe_passage` stage's passage over it, as one
    :class:`FEStageResult` (the sensors stage's view of the FE stages). ValueError if
    the passage ran on another region (centre or rail) than the model's."""
    if (float(model.centre_x_m), int(model.rail)) != (float(passage.centre_x_m), int(passage.rail)):
        raise ValueError(f"the FE passage's region (x = {passage.centre_x_m} m, rail {passage.rail}) "
                         f"is not the FE model's (x = {model.centre_x_m} m, rail {model.rail})")
    fields = {f.name: getattr(passage, f.name) for f in dataclasses.fields(FEPassageResult)}
    return FEStageResult(model=model.model, **fields)


# --------------------------------------------------------------------------- helpers
def rms_m(a, b) -> float:
    """RMS of a - b (same units as a, b)."""
    d = np.asarray(a, float) - np.asarray(b, float)
    return float(np.sqrt(np.mean(d ** 2)))


def _passage_summary(cal: FEPassage, rig: FEPassage, run_in_m: float = 0.0) -> dict:
    """FE-vs-MBS errors of the two passages over the part after the run-in.

    The FE passage starts from static equilibrium under the static wheel load while the
    MBS wheel may be in motion there; the first ``run_in_m`` of each passage (its start
    transient) is left out of the error metrics, and wheel displacements of FE and MBS
    are both measured from the first compared sample.
    """
    out = {"run_in_m": float(run_in_m)}
    for name, p in (("calibrated", cal), ("rigid_static", rig)):
        k = np.flatnonzero(np.asarray(p.x_m) >= p.x_m[0] + run_in_m)
        if len(k) < 2:
            raise ValueError(f"fe.passage_run_in_m = {run_in_m} leaves no FE passage to compare "
                             f"(passage {np.ptp(p.x_m):.3f} m long)")
        q, q_ref = p.contact_force_N[k], p.reference_force_N[k]
        dz = p.wheel_z_m[k] - p.wheel_z_m[k[0]]
        dz_ref = p.reference_wheel_dz_m[k] - p.reference_wheel_dz_m[k[0]]
        out[f"rms_force_error_{name}_N"] = rms_m(q, q_ref)
        out[f"rms_wheel_dz_error_{name}_m"] = rms_m(dz, dz_ref)
        out[f"peak_force_{name}_N"] = float(np.max(p.contact_force_N))
        out[f"rms_force_error_{name}_whole_N"] = p.rms_force_error_N()
    out["peak_force_mbs_N"] = float(np.max(cal.reference_force_N))
    out["rms_force_mbs_dynamic_N"] = float(np.std(cal.reference_force_N))
    out["headline_rms_ratio"] = out["rms_force_error_calibrated_N"] / max(out["rms_force_error_rigid_static_N"], 1e-30)
    out["headline_rms_ratio_whole"] = (out["rms_force_error_calibrated_whole_N"]
                                       / max(out["rms_force_error_rigid_static_whole_N"], 1e-30))
    out["headline_wheel_dz_ratio"] = (out["rms_wheel_dz_error_calibrated_m"]
                                      / max(out["rms_wheel_dz_error_rigid_static_m"], 1e-30))
    return out


def _passage_table(passages, layout, route) -> pd.DataFrame:
    r = route_table(layout, route)
    # x -> s along the route (monotonic in x over a route)
    order = np.argsort(r.x_m.to_numpy(), kind="stable")
    frames = []
    for p in passages:
        t = p.table()
        t.insert(2, "s_m", np.interp(t.x_m.to_numpy(), r.x_m.to_numpy()[order], r.s_m.to_numpy()[order]))
        frames.append(t)
    return pd.concat(frames, ignore_index=True)


def _subsurface(model, passage: FEPassage, x_hot_m: float, rail, wheel: WheelParams):
    """Subsurface profile at the step the wheel is nearest the hotspot among the steps
    with the wheel in contact (Q above a tenth of its median): FE field of the
    quasi-static solve under that step's contact loads, plus the Hertz field. ``rail``:
    0, 1 or "switch" (:func:`pipeline.fe.structure.rail_part`)."""
    q = np.asarray(passage.contact_force_N, dtype=float)
    loaded = np.flatnonzero(q > 0.1 * np.median(q))
    if len(loaded) == 0:
        raise ValueError("the FE wheel passage has no step with the wheel in contact")
    n = int(loaded[np.argmin(np.abs(passage.x_m[loaded] - x_hot_m))])
    F = np.asarray(passage.loads[:, n].toarray()).ravel()
    u = model.static_solver().solve(F)
    part = rail_part(model, rail)
    top = model.node_sets[part.node_set("running_top")]
    x_n = float(passage.x_m[n])
    # the crown under the wheel: the running-top line (one node per station on the rail's
    # centre, the crown line) interpolated to the wheel's x, on the hexahedra's straight
    # x-edges (on the planed switch rail the head is off its web and is lowered)
    xyz = model.mesh.nodes_m[top]
    xyz = xyz[np.lexsort((-xyz[:, 2], xyz[:, 0]))]            # by x, the highest node first
    xyz = xyz[np.append(True, np.diff(xyz[:, 0]) != 0)]       # one (the highest) per station
    crown = np.array([x_n, np.interp(x_n, xyz[:, 0], xyz[:, 1]), np.interp(x_n, xyz[:, 0], xyz[:, 2])])
    prof = subsurface_under_wheel(model.mesh, model.materials, u, x_n,
                                  float(passage.contact_force_N[n]), wheel, SUBSURFACE_DEPTH_M,
                                  y_m=float(crown[1]), z_top_m=float(crown[2]),
                                  element_ids=model.element_sets[part.name])
    comp = ("xx", "yy", "zz", "xy", "yz", "zx")
    cols = {"depth_m": prof.depth_m}
    for name, s in (("fe", prof.fe_stress_Pa), ("hertz", prof.hertz_stress_Pa), ("total", prof.total_stress_Pa)):
        for j, c in enumerate(comp):
            cols[f"sigma_{c}_{name}_Pa"] = s[:, j]
    cols["tau_max_Pa"] = prof.tau_max_Pa
    cols["tau_max_hertz_Pa"] = prof.tau_max_hertz_Pa
    table = pd.DataFrame(cols)
    tau, depth = prof.peak()
    tau_h, depth_h = prof.peak(total=False)
    info = {"subsurface_time_s": float(passage.time_s[n]), "subsurface_x_m": float(passage.x_m[n]),
            "subsurface_Q_N": float(passage.contact_force_N[n]), "subsurface_a_m": prof.a_m,
            "subsurface_b_m": prof.b_m, "subsurface_p0_Pa": prof.p0_Pa,
            "subsurface_tau_max_Pa": tau, "subsurface_tau_max_depth_m": depth,
            "subsurface_tau_max_hertz_Pa": tau_h, "subsurface_tau_max_hertz_depth_m": depth_h}
    return table, info


#: Measures of the MBS patch's profile (columns <measure>_<halfspace|submodel>[_Pa]).
_PATCH_MEASURES = ("tau_max", "von_mises", "orthogonal_shear_amplitude", "von_mises_max", "dang_van")
declare_not_applicable("fe/subsurface.parquet", {
    **{c: "above 0.1 min(a, b) of the MBS patch: the half-space quadrature's limit"
       for c in [f"sigma_{k}_halfspace_Pa" for k in ("xx", "yy", "zz", "xy", "yz", "zx")]
       + [f"{m}_halfspace_Pa" for m in _PATCH_MEASURES]
       + ["dang_van_index_halfspace", "tau_yz_amplitude_halfspace_Pa", "principal_shear_max_halfspace_Pa"]},
    **{c: "deeper than 8 min(a, b) of the MBS patch or half its block: outside the submodel's fine region"
       for c in [f"{m}_submodel_Pa" for m in _PATCH_MEASURES] + ["dang_van_index_submodel"]}})

#: The MBS wheel_rail columns :func:`mbs_contact_patch` reads.
PATCH_COLUMNS = ("time_s", "wheelset", "side", "contact", "x_m", "y_contact_m", "rail", "wheel_part", "Q_N",
                 "Y_N", "Tx_N", "a_m", "b_m", "p0_Pa", "contact_angle_rad")


def crown_patch(wheel: WheelParams, Q_N: float, time_s: float, x_m: float) -> dict:
    """The FE wheel's Hertz patch on the rail crown under ``Q_N`` (no traction), in the
    form of :func:`mbs_contact_patch` (``source`` "fe_wheel_crown"): the stand-in when
    the MBS table has no patch columns."""
    c = wheel.contact(float(Q_N))
    return {"source": "fe_wheel_crown", "time_s": float(time_s), "x_m": float(x_m), "contact": 0,
            "y_contact_m": 0.0, "wheel_part": "tread", "rail": "", "contact_angle_rad": 0.0,
            "a_m": float(c.a_m), "b_m": float(c.b_m), "p0_Pa": float(c.p0_Pa), "normal_force_N": float(Q_N),
            "normal_force_check_N": float(Q_N), "Q_N": float(Q_N), "Y_N": 0.0, "Tx_N": 0.0, "Fy_contact_N": 0.0,
            "mu_x": 0.0, "mu_y": 0.0}


def mbs_contact_patch(wheel_rail: pd.DataFrame, time_s: float, wheelset: int, side: str) -> dict:
    """The MBS contact patch of one wheel at the MBS step nearest ``time_s``: of that
    wheel's contacts there the one carrying the largest normal force.

    The MBS table (``MBSResult.wheel_rail``, pipeline/mbs/passage.py) records per contact
    its place (``y_contact_m`` on the rail profile, ``wheel_part``, ``contact_angle_rad``
    gamma), the Hertz patch (a along the rolling direction, b across, p0 = 1.5 N /
    (pi a b)), the vertical and lateral forces Q, Y and the longitudinal creep force Tx.
    The normal force is N = pi a b p0 / 1.5; the lateral creep force in the contact
    plane follows from Q = N cos(gamma) - Fy sin(gamma), Y = N sin(gamma) + Fy cos(gamma)
    as Fy = Y cos(gamma) - Q sin(gamma) (checked: Q cos(gamma) + Y sin(gamma) must give N
    back within 2 %, else ValueError). Traction coefficients mu_x = Tx / N, mu_y = |Fy| / N
    (the sign of Fy mirrors the field about y = 0; the profile on y = 0 does not depend on it).

    Returns
    -------
    dict
        source ("mbs"), time_s, x_m (route s), contact, y_contact_m, wheel_part, rail, contact_angle_rad,
        a_m, b_m, p0_Pa, normal_force_N, Q_N, Y_N, Tx_N, Fy_contact_N, mu_x, mu_y,
        normal_force_check_N.
    """
    w = wheel_rail[(wheel_rail.wheelset == wheelset) & (wheel_rail.side == side) & (wheel_rail.a_m > 0)
                   & (wheel_rail.p0_Pa > 0)]
    if w.empty:
        raise ValueError(f"the MBS wheel_rail table has no loaded contact of wheelset {wheelset}, side {side}")
    t = w.time_s.to_numpy()
    w = w[t == t[np.argmin(np.abs(t - time_s))]]
    N = np.pi * w.a_m * w.b_m * w.p0_Pa / 1.5
    r = w.loc[N.idxmax()]
    g = float(r.contact_angle_rad)
    n = float(np.pi * r.a_m * r.b_m * r.p0_Pa / 1.5)
    check = float(r.Q_N * np.cos(g) + r.Y_N * np.sin(g))
    if abs(check / n - 1) > 0.02:
        raise ValueError(f"MBS contact at t = {r.time_s} s: Q cos(gamma) + Y sin(gamma) = {check:.1f} N is "
                         f"not the patch's normal force {n:.1f} N")
    fy = float(r.Y_N * np.cos(g) - r.Q_N * np.sin(g))
    return {"source": "mbs", "time_s": float(r.time_s), "x_m": float(r.x_m), "contact": int(r.contact),
            "y_contact_m": float(r.y_contact_m), "wheel_part": str(r.wheel_part), "rail": str(r.rail),
            "contact_angle_rad": g, "a_m": float(r.a_m), "b_m": float(r.b_m), "p0_Pa": float(r.p0_Pa),
            "normal_force_N": n, "normal_force_check_N": check, "Q_N": float(r.Q_N), "Y_N": float(r.Y_N),
            "Tx_N": float(r.Tx_N), "Fy_contact_N": fy, "mu_x": float(r.Tx_N) / n, "mu_y": abs(fy) / n}


def patch_subsurface(patch: dict, depth_m, poisson: float, young_Pa: float, submodel: bool = True):
    """Half-space and FE-submodel measures against depth for an MBS patch
    (:func:`mbs_contact_patch`): a DataFrame of ``*_halfspace*`` and ``*_submodel*``
    columns on ``depth_m`` (m, > 0) and a dict of the peaks (Pa, m) and the applied load.

    Half-space: :func:`pipeline.contact.hamilton.rolling_profile` (elliptic patch,
    full-sliding traction mu p; Hamilton 1983 for the circle), NaN above 0.1 min(a, b)
    (the quadrature's limit). Submodel: :func:`pipeline.fe.contact_submodel.contact_submodel`,
    same load, down to 8 min(a, b) and half the block's depth (NaN below: its coarse far field)."""
    d = np.asarray(depth_m, dtype=float)
    a, b, p0, mx, my = (patch[k] for k in ("a_m", "b_m", "p0_Pa", "mu_x", "mu_y"))
    # the quadrature's node spacing along the sweep (pi a / (2 n_t) along x, b dtheta
    # across) is kept below half the shallowest depth computed, z_min = 0.1 min(a, b)
    z_min = 0.1 * min(a, b)
    deep = d >= z_min
    n_t = int(max(64, np.ceil(np.pi * a / z_min)))
    n_theta = int(max(128, np.ceil(4 * np.pi * b / z_min)))
    hs = rolling_profile(a, b, p0, d[deep], mx, my, poisson, n_x=41, x_range=2.5, n_t=n_t, n_theta=n_theta)
    part = hs.frame("halfspace").drop(columns="depth_m")
    table = pd.DataFrame({"depth_m": d})
    for col in part.columns:
        v = np.full(len(d), np.nan)
        v[deep] = part[col].to_numpy()
        table[col] = v
    i = int(np.nanargmax(table.tau_max_halfspace_Pa.to_numpy()))
    info_hs = {"halfspace_min_depth_m": float(z_min), "halfspace_quadrature": [n_t, n_theta]}
    info = {"patch": patch, "dang_van_alpha": DANG_VAN_ALPHA, "dang_van_tau_e_Pa": DANG_VAN_TAU_E_PA,
            "tau_max_halfspace_Pa": float(table.tau_max_halfspace_Pa.iloc[i]),
            "tau_max_halfspace_depth_m": float(d[i]),
            "orthogonal_shear_amplitude_halfspace_Pa": float(hs.orthogonal_shear_amplitude_Pa.max()),
            "von_mises_max_halfspace_Pa": float(hs.von_mises_max_Pa.max()),
            "dang_van_index_halfspace": float(hs.dang_van_index.max()), **info_hs}
    if submodel:
        sm = contact_submodel(a, b, p0, mx, my, young_Pa=young_Pa, poisson=poisson)
        # the submodel's fine region (its far field is coarse), and well inside the block
        near = d <= min(8.0 * min(a, b), 0.5 * sm.block_depth_m)
        pr = sm.depth_profile(d[near], n_x=41, x_range=2.5)
        for key, col in (("centre_principal_shear_Pa", "tau_max_submodel_Pa"),
                         ("centre_von_mises_Pa", "von_mises_submodel_Pa"),
                         ("orthogonal_shear_amplitude_Pa", "orthogonal_shear_amplitude_submodel_Pa"),
                         ("von_mises_max_Pa", "von_mises_max_submodel_Pa"),
                         ("dang_van_Pa", "dang_van_submodel_Pa"), ("dang_van_index", "dang_van_index_submodel")):
            v = np.full(len(d), np.nan)
            v[near] = pr[key]
            table[col] = v
        j = int(np.nanargmax(table.tau_max_submodel_Pa.to_numpy()))
        z_hs = peak_depth_m(d, table.tau_max_halfspace_Pa.to_numpy())
        z_sm = peak_depth_m(d, table.tau_max_submodel_Pa.to_numpy())
        info.update(tau_max_submodel_Pa=float(table.tau_max_submodel_Pa.iloc[j]),
                    tau_max_submodel_depth_m=float(d[j]), submodel_n_dof=sm.n_dof,
                    tau_max_halfspace_peak_depth_m=z_hs, tau_max_submodel_peak_depth_m=z_sm,
                    tau_max_peak_depth_submodel_over_halfspace=z_sm / z_hs,
                    submodel_applied_normal_force_N=sm.applied_normal_force_N,
                    submodel_applied_p0_Pa=sm.applied_p0_Pa,
                    submodel_applied_p0_over_mbs_p0=sm.applied_p0_Pa / p0,
                    tau_max_submodel_over_halfspace=float(table.tau_max_submodel_Pa.iloc[j]) / info["tau_max_halfspace_Pa"],
                    tau_max_depth_submodel_over_halfspace=float(d[j]) / info["tau_max_halfspace_depth_m"])
    return table.drop(columns="depth_m"), info


def peak_depth_m(depth_m, tau_Pa, frac: float = 0.95) -> float:
    """Depth (m) of the peak of a stress profile: the vertex of the parabola fitted to
    the points within ``frac`` of the largest value (NaN skipped). The principal shear
    is flat to a few per cent over about a patch semi-axis around its peak, and the FE
    submodel's profile has element-wise steps, so its argmax is not a stable depth."""
    d, t = np.asarray(depth_m, float), np.asarray(tau_Pa, float)
    ok = np.isfinite(t)
    d, t = d[ok], t[ok]
    sel = t >= frac * t.max()
    if sel.sum() < 3:
        return float(d[np.argmax(t)])
    scale = float(d[sel].max())
    c = np.polyfit(d[sel] / scale, t[sel] / t.max(), 2)
    z = -c[1] / (2 * c[0]) * scale if c[0] < 0 else float(d[np.argmax(t)])
    return float(np.clip(z, d[sel].min(), d[sel].max()))


def plot_patch_subsurface(table: pd.DataFrame, info: dict):
    """Figure: principal shear under the patch centre, orthogonal shear amplitude and
    the largest von Mises against depth, half-space and submodel; Dang Van index."""
    from matplotlib.figure import Figure  # `snc modes` imports pipeline.fe, draws nothing
    fig = Figure(figsize=(10, 5))
    ax, ax2 = fig.subplots(1, 2, sharey=True)
    d = table.depth_m.to_numpy() * 1e3
    for col, lab, c in (("tau_max", "max principal shear (centre)", "tab:blue"),
                        ("orthogonal_shear_amplitude", "orthogonal shear amplitude", "tab:green"),
                        ("von_mises_max", "von Mises (max over passage)", "tab:red")):
        ax.plot(table[f"{col}_halfspace_Pa"] / 1e6, d, "-", color=c, label=f"{lab}, half-space")
        if f"{col}_submodel_Pa" in table:
            ax.plot(table[f"{col}_submodel_Pa"] / 1e6, d, "--", color=c, label=f"{lab}, FE submodel")
    ax.plot(table.tau_max_Pa / 1e6, d, ":", color="0.4", label="crown line: FE global + Hertz (FE wheel)")
    ax2.plot(table.dang_van_index_halfspace, d, "-", color="k", label="half-space")
    if "dang_van_index_submodel" in table:
        ax2.plot(table.dang_van_index_submodel, d, "--", color="k", label="FE submodel")
    ax2.axvline(1.0, color="0.6", lw=0.8)
    p = info["patch"]
    ax.set_ylim(min(12.0, d.max()), 0)
    ax.set_xlabel("stress (MPa)")
    ax.set_ylabel("depth below the contact (mm)")
    ax2.set_xlabel(f"Dang Van index (alpha {info['dang_van_alpha']:.2f}, tau_e {info['dang_van_tau_e_Pa'] / 1e6:.0f} MPa)")
    fig.suptitle(f"MBS patch at s = {p['x_m']:.3f} m ({p['wheel_part']}, gamma {np.degrees(p['contact_angle_rad']):.0f} deg): "
                 f"a {p['a_m'] * 1e3:.2f} mm, b {p['b_m'] * 1e3:.2f} mm, p0 {p['p0_Pa'] / 1e9:.2f} GPa, "
                 f"mu_x {p['mu_x']:.2f}, mu_y {p['mu_y']:.2f}", fontsize=9)
    for a_ in (ax, ax2):
        a_.grid(True, alpha=0.3)
        a_.legend(fontsize=7)
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------- stage


def fe_rail_part(model, hotspot: dict, rail: int):
    """The FE rail body the hotspot's wheel passage runs on: the planed switch rail if
    the MBS hotspot is on the switch rail and the model has one on that side
    (:attr:`TrackFEModel.switch_rail`), else FE rail ``rail``
    (:func:`pipeline.fe.structure.rail_part`)."""
    sw = getattr(model, "switch_rail", None)
    if hotspot.get("rail") == "switch" and sw is not None and int(sw["rail"]) == int(rail):
        return rail_part(model, "switch")
    return rail_part(model, rail)




def _json_safe(obj):
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _json_safe(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


# --------------------------------------------------------------------------- stage
def fe_passage_stage(inputs: StageInputs) -> StageResult:
    """Wheel passages over the calibrated FE model (calibrated/MBS against rigid/static,
    both against the MBS), subsurface stress at the hotspot, fe/calibration.json.

    Reads the FE model (``inputs.upstream["fe_model"]``, :class:`FEModelResult`) and from
    the MBS stage's value (``inputs.upstream["mbs"]``, :class:`pipeline.mbs.stage.MBSResult`)
    its passage tables, hotspots, static wheel loads and the vehicle (the FE wheel)."""
    config, fe = inputs.config, inputs.config.fe
    layout, mbs, fem = (inputs.upstream[k] for k in ("track", "mbs", "fe_model"))
    model = fem.model
    timings = {}
    centre_x, hotspot, rail = fe_region(config, layout, mbs)
    if (centre_x, rail) != (fem.centre_x_m, fem.rail):  # the runner keys the model on these
        raise ValueError(f"the FE model is of the region at x = {fem.centre_x_m} m, rail {fem.rail}; "
                         f"this passage's is at x = {centre_x} m, rail {rail}")

    # wheel passage: the hotspot-side wheel of the leading wheelset over the region,
    # one bay inside each end (away from the end boundaries)
    t = time.perf_counter()
    direction = move_direction(mbs.move)
    side = rail if direction == 1 else 1 - rail          # vehicle side of the FE rail
    wheel = wheel_params(mbs.vehicle, config.track.rail_material)
    ws_id = leading_wheelset(mbs.wheelsets, direction)
    part = fe_rail_part(model, hotspot, rail)
    bay = float(np.mean(np.diff(model.sleeper_x_m)))
    xs = model.rail_station_x_m[rail]
    x_lo, x_hi = xs[0] + bay, xs[-1] - bay          # one bay inside the region's ends
    if part.key == "switch":                         # and half a bay inside the switch rail's
        # NB the switch rail's running surface starts where its head is 50.3 mm wide
        # (running_x_min_m, 3.925 m by default); toe-side of it the blade's body is
        # meshed with the head clamped to that width (not loaded), so the FE switch rail
        # is continuous there. With the free cut the stub replaced, the FE rail under the
        # wheel was ~3x softer than the MBS rail in the first metre (default passage at
        # 4.23 m: -3.8 mm under 61 kN, 63 um/kN; the FE wheel ~3 mm off the MBS wheel);
        # with it -1.4 mm, 23 um/kN, against the MBS's -0.42 mm under 23 kN, 18 um/kN
        # (there the MBS wheel still shares its load with the stock rail, the FE wheel
        # runs on the switch rail alone), and the FE wheel follows the MBS wheel within
        # ~1 mm (headline_wheel_dz_ratio 0.71 -> 0.21)
        x_lo = max(x_lo, part.running_x_min_m + 0.5 * bay)
        x_hi = min(x_hi, part.station_x_m[-1] - 0.5 * bay)
    inp, inp_primary = (passage_window(mbs_wheel_input(mbs, layout, side, wheelset=ws_id, wheel=wheel,
                                                       suspension=susp), x_lo, x_hi)
                        for susp in ("equilibrium", "primary"))
    rail_sel = part.key
    dt = fe.passage_time_step_s
    sw = getattr(model, "switch_rail", None)
    crossing = sw is not None and sw.get("kind") == "crossing" and int(sw["rail"]) == int(rail)
    if crossing:
        # the crossing: one contact shared between the wing rail (FE rail `rail`) and the
        # nose by the MBS's own split (rail_part of its contact rows), on the passage's
        # time grid; the rigid/static reference runs on the wing rail alone
        grid = inp.resample(dt)
        share_n = mbs_crossing_nose_share(mbs, side, ws_id, grid.time_s, grid.x_m, sw["running_x_min_m"],
                                          sw["slices_end_s_m"])
        rail_sel = SharedContact((int(rail), SWITCH_RAIL), np.column_stack([1.0 - share_n, share_n]))
    q_static = float(np.asarray(mbs.static_wheel_loads_N).reshape(-1, 2)[ws_id, side])
    static_inp = dataclasses.replace(inp, suspension_force_N=np.full_like(
        inp.suspension_force_N, wheel.mass_kg * GRAVITY_MPS2 - q_static))
    rail_one = int(rail) if crossing else rail_sel     # a single rail part (the wing at the crossing)
    geometry = mbs_rail_geometry(model, inp, rail_one, mbs_rail_dz(mbs, side, ws_id, inp.time_s))
    with progress.task("wheel passages", total=3, unit="passages") as step:
        step.update(0, detail="calibrated, MBS wheel")
        cal = simulate_fe_passage(model, inp, substructure="calibrated", load="mbs", method="modal",
                                  dt_s=dt, rail=rail_sel, irregularity=along(inp.x_m, geometry))
        step.update(1, detail="calibrated, primary-suspension split")
        cal_primary = simulate_fe_passage(model, inp_primary, substructure="calibrated", load="mbs",
                                          method="modal", dt_s=dt, rail=rail_sel,
                                          structure=cal.structure,
                                          irregularity=along(inp.x_m, geometry))
        timings["passage_calibrated_s"] = time.perf_counter() - t
        t = time.perf_counter()
        step.update(2, detail="rigid substructure, static load")
        rig = simulate_fe_passage(model, static_inp, substructure="rigid", load="static",
                                  method="modal", dt_s=dt, rail=rail_one, n_modes=RIGID_N_MODES)
        step.update(3)
        timings["passage_rigid_s"] = time.perf_counter() - t
    summary = _passage_summary(cal, rig, fe.passage_run_in_m)
    summary.update(rms_force_error_calibrated_primary_N=cal_primary.rms_force_error_N(),
                   mbs_geometry_range_m=float(np.ptp(geometry)),
                   static_load_primary_split_N=inp_primary.static_load_N,
                   static_load_fe_N=inp.static_load_N, static_load_mbs_N=q_static,
                   mbs_Q_at_window_start_N=float(inp.contact_force_N[0]),
                   wheelset=ws_id, side=["left", "right"][side], fe_rail=rail,
                   fe_rail_part=("crossing: wing rail and nose, the MBS's split" if crossing else part.name),
                   window_x_m=[float(inp.x_m[0]), float(inp.x_m[-1])],
                   window_time_s=[float(inp.time_s[0]), float(inp.time_s[-1])], time_step_s=dt)
    passage_tab = _passage_table([cal, rig, cal_primary], layout, mbs.route)
    n_cal = len(cal.time_s) + len(rig.time_s)
    passage_tab.loc[n_cal:, "variant"] = "calibrated/mbs_primary_split"

    t = time.perf_counter()
    x_hot = float(hotspot["x_m"])
    x_hot = float(np.clip(x_hot, cal.x_m.min(), cal.x_m.max()))
    rail_hot = rail_sel
    if crossing:   # the part carrying most of the load at the step nearest the hotspot
        n_hot = int(np.argmin(np.abs(np.asarray(cal.x_m) - x_hot)))
        rail_hot = SWITCH_RAIL if rail_sel.share[min(n_hot, len(rail_sel.share) - 1), 1] >= 0.5 else int(rail)
    with progress.task("subsurface stress"):
        subsurface, sub_info = _subsurface(model, cal, x_hot, rail_hot, wheel)
    timings["subsurface_s"] = time.perf_counter() - t
    t = time.perf_counter()
    # the MBS patch of the same wheel at the same instant: half-space and FE submodel
    if set(PATCH_COLUMNS) <= set(mbs.wheel_rail.columns):
        patch = mbs_contact_patch(mbs.wheel_rail, sub_info["subsurface_time_s"], ws_id, ["left", "right"][side])
    else:   # an MBS table without the patch (a synthetic one): the FE wheel's crown contact
        patch = crown_patch(wheel, sub_info["subsurface_Q_N"], sub_info["subsurface_time_s"],
                            sub_info["subsurface_x_m"])
    with progress.task("subsurface stress of the MBS contact patch (half-space, FE submodel)"):
        patch_cols, patch_info = patch_subsurface(patch, subsurface.depth_m.to_numpy(), wheel.poisson,
                                                  config.track.rail_material.young_Pa,
                                                  submodel=config.fe.subsurface_submodel)
    subsurface = pd.concat([subsurface, patch_cols], axis=1)
    sub_info["mbs_patch"] = patch_info
    timings["subsurface_patch_s"] = time.perf_counter() - t

    record = dict(fem.calibration)
    record["fe_region"] = {"centre_x_m": centre_x, "hotspot": hotspot, "fe_rail": rail,
                           "route": mbs.route, "move": mbs.move, "speed_mps": mbs.speed_mps}
    record["wheel"] = dataclasses.asdict(wheel)
    record["passage"] = summary
    record["subsurface"] = sub_info
    record = _json_safe(record)
    metrics = {"centre_x_m": centre_x, "fe_rail": rail,
               **{k: v for k, v in summary.items() if isinstance(v, (int, float)) and k != "time_step_s"},
               **{k: v for k, v in sub_info.items() if k.startswith("subsurface_tau")},
               **{f"subsurface_patch_{k}": v for k, v in patch_info.items() if isinstance(v, (int, float))},
               **{f"time_{k}": v for k, v in timings.items()}}
    value = FEPassageResult(wheel_input=inp, passage=cal, centre_x_m=centre_x, hotspot=hotspot,
                            calibration=record, rail=rail, rigid_passage=rig, rail_geometry_m=geometry)
    return StageResult(
        tables={"fe/passage.parquet": passage_tab, "fe/subsurface.parquet": subsurface},
        documents={"fe/calibration.json": record},
        figures={"figures/fe_passage.png": plot_passage(passage_tab, summary),
                 "figures/fe_subsurface.png": plot_subsurface(subsurface, sub_info),
                 "figures/fe_subsurface_patch.png": plot_patch_subsurface(subsurface, patch_info)},
        value=value, metrics=metrics)


FE_PASSAGE_STAGE = Stage(
    name="fe_passage",
    func=fe_passage_stage,
    config_sections=("track", "turnout", "vehicle", "scenario", "fe"),
    upstream=("track", "mbs", "fe_model"),
    description="the MBS wheel's passage over the FE model (calibrated against rigid/static, "
                "both against the MBS), subsurface stress at the hotspot, fe/calibration.json",
)
