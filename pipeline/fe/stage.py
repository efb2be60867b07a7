"""The `fe` stage: the calibrated FE track model around the top MBS hotspot.

Runs after the `mbs` stage (DESIGN.md stage 2, issue 5) and hands on
:class:`FEStageResult` to the sensor stage:

1. FE region: centred on ``fe.centre_x_m`` (the layout's x) or, if unset, on the top
   MBS damage hotspot (its route arc length s mapped to the layout's x through the
   route's centre line); the hotspot's rail is meshed finely.
2. Calibration (:func:`pipeline.fe.calibration.calibrated_track_fe`): pads E = k·L/A,
   Rayleigh β = η/ω_i, η chosen by the receptance sensitivity study
   (fe/calibration.json); mode table (fe/modes.parquet); FE against MBS receptance,
   vertical and lateral, over a sleeper and at mid-span, for several η
   (fe/receptance.parquet, figures like Pillai et al. 2022 Fig. 2).
3. Wheel passage (Pillai et al. 2022 Fig. 3): the hotspot-side wheel of the MBS
   leading wheelset over the FE region, (a) on the calibrated substructure, driven by
   the MBS interface force on the wheel and its kinematics (the equivalent rail-surface
   geometry the MBS wheel ran over, :func:`mbs_rail_geometry`) in Hertz contact, (b) on a rigid
   substructure (rail seats fixed) under the constant MBS static wheel load; both
   against the MBS contact force and wheel displacement with RMS errors
   (fe/passage.parquet, headline metric ``headline_rms_ratio``).
4. Subsurface stress in the rail head under the wheel at the hotspot: global FE field
   plus the local Hertz field (fe/subsurface.parquet).
5. The calibrated model as an Abaqus/CalculiX deck, fe/model.inp (written into
   ``inputs.output_dir``).

MBS conventions (pipeline/mbs/passage.py, wheel_rail.py) and their conversion to the
FE passage's (:func:`pipeline.fe.wheel_input.wheel_input_from_mbs`, z up on the wheel):

- ``x_m`` of the MBS tables is the route arc length s; the FE x is the layout's x,
  ``x = x_route(s)`` (equal on the through route and the approach).
- ``side`` is "left"/"right" of the direction of travel; FE rail 0 lies at +y (the
  layout's left): the vehicle's left is rail 0 in a facing move (+s) and rail 1 in a
  trailing move.
- ``primary_force_z_N`` is the wheelset's primary-suspension force, *compression
  positive* (both axleboxes, springs unstressed in the reference configuration, so it
  carries the static preload); the force on the wheel, z up, is minus half of it.
- ``Q_N`` is the vertical contact force on the wheel (up, positive when loaded);
  ``Y_N`` the lateral force on the wheel towards the track centre, so the force on the
  rail towards the vehicle's left is +Y on the left wheel and -Y on the right one.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline import progress
from pipeline.fe.calibration import calibrated_track_fe
from pipeline.fe.export_inp import write_inp
from pipeline.fe.figures import plot_eta_study, plot_passage, plot_subsurface
from pipeline.fe.modes import mode_table
from pipeline.fe.passage import FEPassage, simulate_fe_passage
from pipeline.fe.receptance import ModalReceptanceCache, plot_receptance, receptance_comparison
from pipeline.fe.reference import local_reference_receptance
from pipeline.fe.response import subsurface_under_wheel
from pipeline.fe.solve import ModalBasis
from pipeline.fe.structure import LinearStructure, contact_weights, rail_part, structure_of
from pipeline.fe.wheel_input import GRAVITY_MPS2, WheelInput, WheelParams, unique_times, wheel_input_from_mbs
from pipeline.runner.stage import Stage, StageInputs, StageResult

__all__ = ["FEStageResult", "fe_stage", "FE_STAGE", "fe_region", "mbs_wheel_input",
           "passage_window", "wheel_params", "rms_m", "mbs_rail_geometry", "mbs_rail_dz", "contact_flexibility_m_per_N",
           "leading_wheelset", "fe_rail_part", "RIGID_N_MODES", "SUBSURFACE_DEPTH_M"]

#: Modes of the rigid-substructure model (its passage is quasi-static under a constant
#: load; the static correction carries the truncated modes).
RIGID_N_MODES = 40
#: Depths below the running surface of the subsurface profile, m (rail head ~ 49 mm).
SUBSURFACE_DEPTH_M = np.linspace(0.0, 0.03, 61)
#: η values shown in the receptance table/figure: at most this many of the candidates.
N_FIGURE_ETAS = 5


# --------------------------------------------------------------------------- result
@dataclass
class FEStageResult:
    """What the FE stage hands to the sensor stage (SI units, FE model frame).

    Attributes
    ----------
    model : TrackFEModel
        The calibrated model (chosen η), with its cached modal basis.
    wheel_input : WheelInput
        The MBS leading wheel's excitation over the passage window (FE x).
    passage : FEPassage
        The calibrated passage (MBS-driven wheel), modal method.
    centre_x_m : float
        Centre of the FE region (layout x), m.
    hotspot : dict
        The hotspot the region is centred on (rank, s_m, x_m, side, rail, zone, fe_rail,
        damage_per_vehicle, ...); ``{"source": "config"}`` when ``fe.centre_x_m`` is set.
    calibration : dict
        fe/calibration.json.
    rail : int
        FE rail index the wheel runs on (the hotspot's rail).
    rigid_passage : FEPassage, optional
        The rigid-substructure / static-load passage.
    rail_geometry_m : ndarray, optional
        Equivalent rail-surface geometry along ``wheel_input.x_m`` (:func:`mbs_rail_geometry`),
        the ``irregularity`` of the calibrated passage (:meth:`irregularity`).

    Pickling (the runner caches the value) drops the sparse factorisations, which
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
        return _along(self.wheel_input.x_m, self.rail_geometry_m)

    def structure(self) -> LinearStructure:
        """The calibrated model's solvers (the passage's, else rebuilt from the model)."""
        if self.passage.structure is not None:
            return self.passage.structure
        return structure_of(self.model, "calibrated", self.rail,
                            f_max_hz=self.model.modes_max_frequency_hz)

    def __getstate__(self):
        state = dict(self.__dict__)
        m = self.model
        if hasattr(m, "_cache"):
            keep = {k: v for k, v in m._cache.items() if isinstance(v, ModalBasis)}
            state["model"] = dataclasses.replace(m, _cache=keep)
        for k in ("passage", "rigid_passage"):
            if state[k] is not None:
                state[k] = dataclasses.replace(state[k], structure=None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)


# --------------------------------------------------------------------------- helpers
def move_direction(move: str) -> int:
    """+1 for a facing move (the vehicle runs towards +x, from the switch toe), -1 trailing."""
    if move not in ("facing", "trailing"):
        raise ValueError(f"move must be 'facing' or 'trailing', got {move!r}")
    return 1 if move == "facing" else -1


def _route(layout, route: str) -> pd.DataFrame:
    r = layout.routes[layout.routes.route == route].sort_values("s_m")
    if r.empty:
        raise ValueError(f"route {route!r} not in the layout's routes {sorted(layout.routes.route.unique())}")
    return r


def _side_index(side) -> int:
    """0 for the vehicle's left wheel, 1 for the right one ("left"/"right" or 0/1)."""
    names = {"left": 0, "right": 1, 0: 0, 1: 1}
    key = side.item() if isinstance(side, np.generic) else side
    if key not in names:
        raise ValueError(f"side must be 'left'/'right' or 0/1, got {side!r}")
    return names[key]


def _side_indices(sides) -> np.ndarray:
    """:func:`_side_index` of every entry of a column (checked once per distinct value)."""
    values, inverse = np.unique(np.asarray(sides), return_inverse=True)
    return np.array([_side_index(v) for v in values], dtype=np.int64)[inverse.ravel()]


def fe_region(config, layout, mbs) -> tuple[float, dict, int]:
    """Centre (layout x, m), hotspot record and FE rail of the FE region.

    ``fe.centre_x_m`` if set (rail 0, the vehicle's left in a facing move), else the
    top-ranked MBS hotspot: its arc length s -> layout x along the route; FE rail 0 is
    the layout's left (+y) rail.

    Returns
    -------
    centre_x_m : float
    hotspot : dict
    fe_rail : int
    """
    direction = move_direction(mbs.move)
    if config.fe.centre_x_m is not None:
        return float(config.fe.centre_x_m), {"source": "config", "x_m": float(config.fe.centre_x_m),
                                              "fe_rail": 0}, 0
    hs = mbs.hotspots
    if hs is None or len(hs) == 0:
        raise ValueError("the MBS result has no damage hotspot; set fe.centre_x_m")
    top = hs.sort_values("rank").iloc[0]
    r = _route(layout, mbs.route)
    s = float(top.x_m)
    x = float(np.interp(s, r.s_m.to_numpy(), r.x_m.to_numpy()))
    side = _side_index(top.side)
    fe_rail = side if direction == 1 else 1 - side
    rec = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in top.to_dict().items()}
    rec.update(source="mbs_hotspot", s_m=s, x_m=x, fe_rail=int(fe_rail))
    return x, rec, int(fe_rail)


def fe_rail_part(model, hotspot: dict, rail: int):
    """The FE rail body the hotspot's wheel passage runs on: the planed switch rail if
    the MBS hotspot is on the switch rail and the model has one on that side
    (:attr:`TrackFEModel.switch_rail`), else FE rail ``rail``
    (:func:`pipeline.fe.structure.rail_part`)."""
    sw = getattr(model, "switch_rail", None)
    if hotspot.get("rail") == "switch" and sw is not None and int(sw["rail"]) == int(rail):
        return rail_part(model, "switch")
    return rail_part(model, rail)


def wheel_params(vehicle, rail_material) -> WheelParams:
    """One wheel of ``vehicle`` (pipeline.vehicle.VehicleData, the MBS stage's
    ``MBSResult.vehicle``): half the wheelset mass, one axlebox's primary k_z and c_z,
    the nominal wheel radius; the rail steel ``rail_material`` (``config.track.rail_material``,
    60E1 crown R300)."""
    v, steel = vehicle, rail_material
    return WheelParams(mass_kg=0.5 * v.wheelset.mass_kg,
                       primary_stiffness_N_per_m=v.primary.k_z_N_per_m,
                       primary_damping_N_s_per_m=v.primary.c_z_N_s_per_m,
                       rolling_radius_m=v.geometry.wheel_radius_m,
                       young_Pa=steel.young_Pa, poisson=steel.poisson)


def leading_wheelset(wheelsets: pd.DataFrame, direction: int) -> int:
    """The wheelset furthest ahead in the direction of travel at the first step."""
    t0 = wheelsets.time_s.min()
    first = wheelsets[wheelsets.time_s == t0]
    return int(first.wheelset.to_numpy()[np.argmax(direction * first.x_m.to_numpy())])


SUSPENSION_MODELS = ("equilibrium", "primary")


def mbs_wheel_input(mbs, layout, side, *, wheelset: int | None = None,
                    wheel: WheelParams | None = None, contact_semi_spacing_m: float = 0.75,
                    suspension: str = "equilibrium") -> WheelInput:
    """The excitation of one MBS wheel in the FE frame (conventions: module docstring).

    The force of the rest of the vehicle on the FE wheel (``suspension_force_N``, z up):

    - ``"equilibrium"``: from the MBS wheel's own equation of motion,
      F = m (z'' + g) - Q_mbs, with m the wheel's mass (half the wheelset), z'' the MBS
      wheel's vertical acceleration at the contact (wheelset z plus roll times the
      contact semi-spacing, differentiated in time) and Q_mbs its contact force. It is
      the exact interface force the MBS wheel feels from its primary suspension and the
      axle (including the left/right load transfer through the wheelset's roll); an FE
      wheel on a track identical to the MBS one would reproduce Q_mbs exactly.
    - ``"primary"``: half of the wheelset's primary-suspension force (sign-corrected:
      minus the MBS compression-positive value), i.e. without the load transfer
      between the two wheels.

    Parameters
    ----------
    mbs : MBSResult
    layout : TurnoutLayout
    side : "left"/"right" or 0/1
        Wheel of the vehicle (left/right of the direction of travel).
    wheelset : int, optional
        Default the leading wheelset.
    wheel : WheelParams, optional
    contact_semi_spacing_m : float
        Lateral distance of the contact from the wheelset centre, m.

    Returns
    -------
    WheelInput
        x_m in the layout's x; suspension force on the wheel, z up; lateral force on the
        rail in the layout's +y.
    """
    direction = move_direction(mbs.move)
    si = _side_index(side)
    ws_id = leading_wheelset(mbs.wheelsets, direction) if wheelset is None else int(wheelset)
    wr = mbs.wheel_rail.copy()
    wr["side"] = _side_indices(wr.side.to_numpy())
    side_sign = np.where(wr.side.to_numpy() == 0, 1.0, -1.0)
    # wheel_input_from_mbs returns -Y_N as the force on the rail (+y): give it
    # Y' = -(force on the rail, layout +y) = -direction * side_sign * Y
    wr["Y_N"] = -direction * side_sign * wr.Y_N.to_numpy(float)
    ws = mbs.wheelsets.copy()
    ws["primary_force_z_N"] = -ws.primary_force_z_N.to_numpy(float)  # compression + -> z up
    inp = wheel_input_from_mbs(wr, ws, wheelset=ws_id, side=si, wheel=wheel,
                               contact_semi_spacing_m=contact_semi_spacing_m)
    r = _route(layout, mbs.route)
    x = np.interp(inp.x_m, r.s_m.to_numpy(), r.x_m.to_numpy())
    # the wheel's vertical velocity at the contact: wheelset vz plus the roll rate's share
    t = np.asarray(inp.time_s)
    one = unique_times(ws[ws.wheelset == ws_id])
    roll_rate = np.gradient(one.roll_rad.to_numpy(float), one.time_s.to_numpy(float))
    vz = np.asarray(inp.wheel_vz_mps) + (1.0 if si == 0 else -1.0) * contact_semi_spacing_m * roll_rate
    if suspension == "equilibrium":
        m = inp.wheel.mass_kg
        F = m * (np.gradient(vz, t) + GRAVITY_MPS2) - np.asarray(inp.contact_force_N)
    elif suspension == "primary":
        F = np.asarray(inp.suspension_force_N)
    else:
        raise ValueError(f"suspension must be one of {SUSPENSION_MODELS}, got {suspension!r}")
    return dataclasses.replace(inp, x_m=x, wheel_vz_mps=vz, suspension_force_N=F)


def passage_window(inp: WheelInput, x_min_m: float, x_max_m: float) -> WheelInput:
    """The part of ``inp`` with the wheel in [x_min_m, x_max_m] (one contiguous pass)."""
    x = np.asarray(inp.x_m)
    inside = np.flatnonzero((x >= x_min_m) & (x <= x_max_m))
    if len(inside) < 2:
        raise ValueError(f"the MBS wheel does not pass the FE region [{x_min_m:.3f}, {x_max_m:.3f}] m "
                         f"(wheel x in [{x.min():.3f}, {x.max():.3f}] m)")
    breaks = np.flatnonzero(np.diff(inside) != 1)
    last = inside[breaks[0]] if len(breaks) else inside[-1]    # first contiguous pass
    sl = slice(inside[0], last + 1)
    cols = {f.name: (np.asarray(getattr(inp, f.name))[sl] if f.name != "wheel" else inp.wheel)
            for f in dataclasses.fields(inp)}
    cols["wheel_dz_m"] = cols["wheel_dz_m"] - cols["wheel_dz_m"][0]
    return WheelInput(**cols)


def contact_flexibility_m_per_N(model, x_m, rail: int = 0, chunk: int = 64) -> np.ndarray:
    """Static vertical flexibility of the rail surface under a point load at x_m (m/N).

    w = g(x) Q for a load Q at the contact point: the diagonal K^-1 at the running-top
    nodes traversed (chunked static solves of the model's factorised K), linearly
    interpolated along x between them.
    """
    x = np.asarray(x_m, dtype=float)
    nodes, _ = contact_weights(model, x, rail)
    u = np.unique(nodes)
    g = np.empty(len(u))
    solver = model.static_solver()
    for s0 in range(0, len(u), chunk):
        d = 3 * u[s0:s0 + chunk] + 2
        E = np.zeros((model.n_dof, len(d)))
        E[d, np.arange(len(d))] = 1.0
        g[s0:s0 + chunk] = solver.solve(E)[d, np.arange(len(d))]
    xn = model.mesh.nodes_m[u, 0]
    o = np.argsort(xn)
    return np.interp(x, xn[o], g[o])


def mbs_rail_geometry(model, inp: WheelInput, rail: int = 0, rail_dz_m=None) -> np.ndarray:
    """Equivalent rail-surface geometry (m, up positive, 0 at the start) seen by the MBS
    wheel, inferred from its trajectory.

    The MBS wheel at the contact sits at z_w = w_rail + r - δ(Q) (Hertz approach
    δ = (Q/C_h)^(2/3)), so r(t) - r(0) = Δz_w + Δδ(Q) - Δw_rail. With ``rail_dz_m``
    (the MBS track's own rail displacement under the wheel, up, at ``inp.time_s``:
    the ``rail_dz_m`` column of the MBS wheel_rail table) this is exact; without it the
    rail deflection is taken quasi-static, w_rail = -g(x) Q with the FE model's contact
    flexibility g (a fallback for MBS tables without that column; wrong above the
    track's resonances). r carries what the FE rail does not model: the turnout's
    vertical contact geometry (switch-rail planing, the transfer between stock and
    switch rail, wheel-profile radius changes) and any irregularity, so the FE wheel
    driven by the MBS forces follows the MBS kinematics.
    """
    Q = np.maximum(np.asarray(inp.contact_force_N, dtype=float), 0.0)
    C_h = inp.wheel.hertz_constant_N_per_m1p5()
    delta = (Q / C_h) ** (2.0 / 3.0)
    if rail_dz_m is None:
        w_rail = -contact_flexibility_m_per_N(model, inp.x_m, rail) * Q
    else:
        w_rail = np.asarray(rail_dz_m, dtype=float)
        if w_rail.shape != Q.shape:
            raise ValueError(f"rail_dz_m has shape {w_rail.shape}, the wheel input {Q.shape}")
    r = np.asarray(inp.wheel_dz_m) + delta - w_rail
    return r - r[0]


def mbs_rail_dz(mbs, side, wheelset: int, time_s) -> np.ndarray | None:
    """The MBS rail's elastic vertical displacement under one wheel (m, up; mean over
    the wheel's contact points) at ``time_s``, or None if the MBS table lacks it."""
    wr = mbs.wheel_rail
    if "rail_dz_m" not in wr.columns:
        return None
    si = _side_index(side)
    sides = _side_indices(wr.side.to_numpy())
    one = wr[(wr.wheelset.to_numpy() == wheelset) & (sides == si)]
    g = one.groupby("time_s").rail_dz_m.mean()
    return np.interp(np.asarray(time_s, dtype=float), g.index.to_numpy(float), g.to_numpy(float))


def _along(x_m, values):
    """Callable x -> values interpolated along the (monotonic) samples x_m."""
    x = np.asarray(x_m, dtype=float)
    o = np.argsort(x, kind="stable")
    xs, vs = x[o], np.asarray(values, dtype=float)[o]
    return lambda q: np.interp(np.asarray(q, dtype=float), xs, vs)


def rms_m(a, b) -> float:
    """RMS of a - b (same units as a, b)."""
    d = np.asarray(a, float) - np.asarray(b, float)
    return float(np.sqrt(np.mean(d ** 2)))


def _figure_etas(candidates, chosen: float, n: int = N_FIGURE_ETAS) -> list[float]:
    c = np.unique(np.asarray(list(candidates) + [chosen], dtype=float))
    if len(c) <= n:
        return c.tolist()
    pick = set(np.round(np.linspace(0, len(c) - 1, n - 1)).astype(int).tolist())
    return sorted(set(c[sorted(pick)].tolist()) | {float(chosen)})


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
    r = _route(layout, route)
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


# --------------------------------------------------------------------------- stage
def fe_stage(inputs: StageInputs) -> StageResult:
    """Calibrated FE model at the top MBS hotspot, receptance check, wheel passages
    (calibrated/MBS vs rigid/static against MBS), subsurface stress, deck export.

    Reads from the MBS stage's value (``inputs.upstream["mbs"]``, :class:`pipeline.mbs.stage.MBSResult`)
    its passage tables, hotspots, static wheel loads, the vehicle (the FE wheel) and the
    route track's reference ω (the time-domain reference receptance)."""
    config, fe = inputs.config, inputs.config.fe
    layout, mbs = inputs.upstream["track"], inputs.upstream["mbs"]
    timings = {}
    t0 = time.perf_counter()
    centre_x, hotspot, rail = fe_region(config, layout, mbs)
    # the η study's modal decompositions serve the receptance table (same η, both directions)
    receptance_cache = ModalReceptanceCache()
    omegas = mbs.track_omega_ref_rad_per_s
    with progress.task("calibration"):
        model, record, study = calibrated_track_fe(config, layout, centre_x, hotspot_rail=rail,
                                                   mbs_omega_ref_rad_per_s=omegas,
                                                   receptance_cache=receptance_cache)
        with progress.task("modes (eigen-solve)"):
            basis = model.modal_basis()
    timings["calibration_s"] = time.perf_counter() - t0

    t = time.perf_counter()
    modes = mode_table(model, basis)
    etas = _figure_etas(fe.eta_candidates if study is not None else [], model.eta)
    points = model.receptance_points_m()
    with progress.task(f"receptance, FE against MBS at {len(etas)} eta values"):
        receptance = receptance_comparison(
            model, local_reference_receptance(config, layout, points, rail, "hysteretic"), etas=etas,
            basis=basis, time_domain_reference=local_reference_receptance(config, layout, points, rail,
                                                                          "viscous", omegas),
            cache=receptance_cache)
    del receptance_cache  # ~34 MB per η
    timings["receptance_s"] = time.perf_counter() - t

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
    q_static = float(np.asarray(mbs.static_wheel_loads_N).reshape(-1, 2)[ws_id, side])
    static_inp = dataclasses.replace(inp, suspension_force_N=np.full_like(
        inp.suspension_force_N, wheel.mass_kg * GRAVITY_MPS2 - q_static))
    dt = fe.passage_time_step_s
    geometry = mbs_rail_geometry(model, inp, rail_sel, mbs_rail_dz(mbs, side, ws_id, inp.time_s))
    with progress.task("wheel passages", total=3, unit="passages") as step:
        step.update(0, detail="calibrated, MBS wheel")
        cal = simulate_fe_passage(model, inp, substructure="calibrated", load="mbs", method="modal",
                                  dt_s=dt, rail=rail_sel, irregularity=_along(inp.x_m, geometry))
        step.update(1, detail="calibrated, primary-suspension split")
        cal_primary = simulate_fe_passage(model, inp_primary, substructure="calibrated", load="mbs",
                                          method="modal", dt_s=dt, rail=rail_sel,
                                          structure=cal.structure,
                                          irregularity=_along(inp.x_m, geometry))
        timings["passage_calibrated_s"] = time.perf_counter() - t
        t = time.perf_counter()
        step.update(2, detail="rigid substructure, static load")
        rig = simulate_fe_passage(model, static_inp, substructure="rigid", load="static",
                                  method="modal", dt_s=dt, rail=rail_sel, n_modes=RIGID_N_MODES)
        step.update(3)
        timings["passage_rigid_s"] = time.perf_counter() - t
    summary = _passage_summary(cal, rig, fe.passage_run_in_m)
    summary.update(rms_force_error_calibrated_primary_N=cal_primary.rms_force_error_N(),
                   mbs_geometry_range_m=float(np.ptp(geometry)),
                   static_load_primary_split_N=inp_primary.static_load_N,
                   static_load_fe_N=inp.static_load_N, static_load_mbs_N=q_static,
                   mbs_Q_at_window_start_N=float(inp.contact_force_N[0]),
                   wheelset=ws_id, side=["left", "right"][side], fe_rail=rail,
                   fe_rail_part=part.name,
                   window_x_m=[float(inp.x_m[0]), float(inp.x_m[-1])],
                   window_time_s=[float(inp.time_s[0]), float(inp.time_s[-1])], time_step_s=dt)
    passage_tab = _passage_table([cal, rig, cal_primary], layout, mbs.route)
    n_cal = len(cal.time_s) + len(rig.time_s)
    passage_tab.loc[n_cal:, "variant"] = "calibrated/mbs_primary_split"

    t = time.perf_counter()
    x_hot = float(hotspot["x_m"])
    x_hot = float(np.clip(x_hot, cal.x_m.min(), cal.x_m.max()))
    with progress.task("subsurface stress"):
        subsurface, sub_info = _subsurface(model, cal, x_hot, rail_sel, wheel)
    timings["subsurface_s"] = time.perf_counter() - t

    t = time.perf_counter()
    if inputs.output_dir is not None:
        path = inputs.output_dir / "fe" / "model.inp"
        path.parent.mkdir(parents=True, exist_ok=True)
        with progress.task("CalculiX deck"):
            write_inp(model, path, n_modes=20,
                      title=f"snc-pipeline calibrated FE track at x = {centre_x:.3f} m")
    timings["export_inp_s"] = time.perf_counter() - t

    record = dict(record)
    record["fe_region"] = {"centre_x_m": centre_x, "hotspot": hotspot, "fe_rail": rail,
                           "route": mbs.route, "move": mbs.move, "speed_mps": mbs.speed_mps}
    record["wheel"] = dataclasses.asdict(wheel)
    record["passage"] = summary
    record["subsurface"] = sub_info
    record = _json_safe(record)
    b = basis
    metrics = {"n_dof": int(model.n_dof), "n_modes": int(len(b.freqs_hz)),
               "modes_max_hz": float(b.freqs_hz[-1]), "eta_chosen": float(model.eta),
               "centre_x_m": centre_x, "fe_rail": rail,
               **{k: v for k, v in summary.items() if isinstance(v, (int, float)) and k != "time_step_s"},
               **{k: v for k, v in sub_info.items() if k.startswith("subsurface_tau")},
               **{f"time_{k}": v for k, v in timings.items()}}
    if study is not None:
        metrics["eta_misfit_db"] = float(study.misfit_db.min())
    value = FEStageResult(model=model, wheel_input=inp, passage=cal, centre_x_m=centre_x,
                          hotspot=hotspot, calibration=record, rail=rail, rigid_passage=rig,
                          rail_geometry_m=geometry)
    figures = {"figures/fe_receptance.png": plot_receptance(receptance, chosen_eta=model.eta),
               "figures/fe_passage.png": plot_passage(passage_tab, summary),
               "figures/fe_subsurface.png": plot_subsurface(subsurface, sub_info)}
    if study is not None:
        figures["figures/fe_eta_study.png"] = plot_eta_study(study, model.eta)
    return StageResult(
        tables={"fe/receptance.parquet": receptance, "fe/modes.parquet": modes,
                "fe/passage.parquet": passage_tab, "fe/subsurface.parquet": subsurface},
        documents={"fe/calibration.json": record},
        figures=figures, value=value, metrics=metrics)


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


FE_STAGE = Stage(
    name="fe",
    func=fe_stage,
    config_sections=("track", "turnout", "vehicle", "scenario", "fe"),
    upstream=("track", "mbs"),
    description="calibrated 3-D FE track at the top hotspot: receptance, MBS-driven passage, "
                "subsurface stress, CalculiX deck",
)
