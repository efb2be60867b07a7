"""FE wheel passage: the leading wheel in Hertzian contact with the FE rail.

The wheel is a vertical mass (unsprung mass of one wheel) under its primary suspension,
moving along the rail with the MBS wheelset's longitudinal (and lateral) motion. Its
vertical DOF is coupled to the linear FE track by the Hertz spring of
:mod:`pipeline.contact` on the relative displacement wheel - rail at the moving contact
point (rail displacement interpolated between the running-surface nodes; the contact
force goes back onto the same nodes with the same weights, so the coupling is
work-consistent). z is up everywhere.

Forces on the wheel (z up)::

    m z'' = F_s(t) - k_p (dz - dz_mbs) - c_p (z' - z'_mbs) - m g + Q
    Q     = C_h max(w_rail(x(t)) + r(x(t)) - z, 0)^{3/2}

F_s is the MBS primary-suspension force on the wheel and the k_p, c_p terms the primary
spring-damper acting on the deviation of the FE wheel from the MBS wheel: had the FE
wheel followed the MBS wheel exactly, it would feel exactly the MBS suspension force
(the bogie motion implied by the MBS is kept). r(x) is an optional rail-surface
geometry (irregularity, m, up positive).

Time integration (one scalar Newton solve of the Hertz law per step, fully implicit):

- ``method="newmark"``: average-acceleration Newmark on the FE system with the effective
  matrix factorised once (Chopra, Dynamics of Structures, Table 5.4.2); per step one
  two-column solve (load without contact, unit contact load).
- ``method="modal"``: modal superposition on the model's modal basis, each mode
  integrated exactly for piecewise-linear loads (first-order hold), plus the static
  correction of the truncated modes at the contact DOFs (mode-acceleration method,
  Craig & Kurdila, Fundamentals of Structural Dynamics, sec. 11.4).

The wheel uses the same Newmark rule in both methods. ``load="static"`` replaces the
wheel by a constant moving load equal to the static wheel load; ``substructure="rigid"``
fixes the rail-seat nodes of the rail foot (no pad, sleeper or ballast flexibility).
:func:`synthetic_mbs_tables` produces an MBS-like input (same columns as the MBS stage's
``wheel_rail`` and ``wheelsets`` tables) from the same wheel on the two-layer beam track
of :mod:`pipeline.track.dynamics`, for use until / besides the exudyn passage.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import scipy.sparse as sp

from pipeline.contact.hertz import hertz_contact, hertz_stiffness
from pipeline.fe.solve import Factor, ModalBasis, StaticSolver, free_dofs, modal, sdof_foh_coefficients
from pipeline.fe.stepping import hertz_solve as _hertz_solve
from pipeline.fe.stepping import modal_wheel_passage, wheel_constants

__all__ = ["WheelParams", "WheelInput", "FEPassage", "LinearStructure", "simulate_fe_passage",
           "PassageJob", "superposed_modal_passages",
           "wheel_input_from_mbs", "unique_times", "synthetic_mbs_tables", "contact_weights",
           "rail_seat_nodes", "GRAVITY_MPS2", "RailPart", "rail_part", "rail_parts", "SWITCH_RAIL"]

GRAVITY_MPS2 = 9.81
SUBSTRUCTURES = ("calibrated", "rigid")
LOADS = ("mbs", "static")
METHODS = ("modal", "newmark")


# --------------------------------------------------------------------------- inputs
@dataclass(frozen=True)
class WheelParams:
    """One wheel of the leading wheelset, its primary suspension and contact geometry.

    Defaults: Manchester Benchmarks passenger vehicle (Iwnicki 1998; REFERENCE.md):
    half of the 1813 kg wheelset, primary k_z 1.22 MN/m and c_z 4 kN s/m per axlebox,
    rolling radius 0.46 m; rail crown radius 0.3 m (60E1 R300), wheel tread transverse
    radius infinite (conical tread); steel E 210 GPa, nu 0.3.
    """

    mass_kg: float = 906.5
    primary_stiffness_N_per_m: float = 1.22e6
    primary_damping_N_s_per_m: float = 4.0e3
    rolling_radius_m: float = 0.46
    wheel_transverse_radius_m: float = np.inf
    rail_crown_radius_m: float = 0.3
    young_Pa: float = 210e9
    poisson: float = 0.3

    def __post_init__(self):
        for name in ("mass_kg", "rolling_radius_m", "rail_crown_radius_m", "young_Pa"):
            if not getattr(self, name) > 0:
                raise ValueError(f"WheelParams.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("primary_stiffness_N_per_m", "primary_damping_N_s_per_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"WheelParams.{name} must be >= 0, got {getattr(self, name)!r}")

    def hertz_constant_N_per_m1p5(self) -> float:
        """C_h of Q = C_h delta^1.5 (Johnson 1985 sec. 4.2 via :func:`hertz_stiffness`)."""
        return float(hertz_stiffness(self.rolling_radius_m, self.wheel_transverse_radius_m,
                                     np.inf, self.rail_crown_radius_m, self.young_Pa, self.poisson))

    def contact(self, Q_N):
        """Hertz contact (semi-axes, p0) at normal force(s) Q_N."""
        return hertz_contact(Q_N, self.rolling_radius_m, self.wheel_transverse_radius_m,
                             np.inf, self.rail_crown_radius_m, self.young_Pa, self.poisson)


@dataclass(frozen=True)
class WheelInput:
    """Excitation of the leading wheel, sampled at ``time_s``.

    Attributes
    ----------
    time_s : (n_t,) s, uniformly spaced
    x_m : (n_t,) contact position along the FE rail (model x), m
    y_m : (n_t,) lateral offset of the contact point from the running-surface centre
        line, m (0: on the centre line)
    suspension_force_N : (n_t,) primary-suspension force on the wheel, N, z up
        (negative when it carries load)
    wheel_dz_m : (n_t,) MBS wheel vertical displacement from its start, m
    wheel_vz_mps : (n_t,) MBS wheel vertical velocity, m/s
    contact_force_N : (n_t,) MBS vertical contact force Q (reference), N
    lateral_force_N : (n_t,) MBS lateral force on the rail, N, +y
    wheel : WheelParams
    """

    time_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    suspension_force_N: np.ndarray
    wheel_dz_m: np.ndarray
    wheel_vz_mps: np.ndarray
    contact_force_N: np.ndarray
    lateral_force_N: np.ndarray
    wheel: WheelParams = field(default_factory=WheelParams)

    def __post_init__(self):
        t = np.asarray(self.time_s, dtype=float)
        if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
            raise ValueError("WheelInput.time_s must be strictly increasing with >= 2 samples")
        for name in ("x_m", "y_m", "suspension_force_N", "wheel_dz_m", "wheel_vz_mps",
                     "contact_force_N", "lateral_force_N"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != t.shape or not np.all(np.isfinite(a)):
                raise ValueError(f"WheelInput.{name} must be finite with shape {t.shape}, got {a.shape}")

    @property
    def static_load_N(self) -> float:
        """Static wheel load m g - F_s at the start (the load the wheel puts on the rail), N."""
        return float(self.wheel.mass_kg * GRAVITY_MPS2 - self.suspension_force_N[0])

    def resample(self, dt_s: float) -> "WheelInput":
        """Linear interpolation onto t0, t0 + dt, ... <= t_end."""
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        t = np.asarray(self.time_s, dtype=float)
        tn = t[0] + dt_s * np.arange(int(np.floor((t[-1] - t[0]) / dt_s * (1 + 1e-12))) + 1)
        cols = {k: np.interp(tn, t, np.asarray(getattr(self, k), dtype=float))
                for k in ("x_m", "y_m", "suspension_force_N", "wheel_dz_m", "wheel_vz_mps",
                          "contact_force_N", "lateral_force_N")}
        return WheelInput(tn, wheel=self.wheel, **cols)


def unique_times(df: pd.DataFrame, eps_s: float = 1e-9) -> pd.DataFrame:
    """Rows of one body's time history sorted by time_s, keeping the last of any rows
    closer than ``eps_s`` in time (an MBS log that recorded a retried step twice): a
    repeated instant would make time derivatives of the history infinite."""
    df = df.sort_values("time_s", kind="stable")
    t = df.time_s.to_numpy(float)
    keep = np.append(np.diff(t) > eps_s, True)
    return df[keep]


def wheel_input_from_mbs(wheel_rail: pd.DataFrame, wheelsets: pd.DataFrame, *, wheelset: int = 0,
                         side: int = 0, x_offset_m: float = 0.0, wheel: WheelParams | None = None,
                         contact_semi_spacing_m: float = 0.75,
                         suspension_share: float = 0.5) -> WheelInput:
    """The leading wheel's excitation from the MBS stage's output tables.

    Parameters
    ----------
    wheel_rail : DataFrame
        Columns time_s, wheelset, side, contact, x_m, Q_N, Y_N (one row per contact
        point and step); Q and Y of a wheel's contact points are summed.
    wheelsets : DataFrame
        Columns time_s, wheelset, x_m, y_m, z_m, roll_rad, vz_mps, primary_force_z_N
        (force of the primary suspension on the wheelset, N, z up).
    wheelset, side : int
        Which wheel (side 0 = left, +y; side 1 = right).
    x_offset_m : float
        Added to the MBS position to give the FE model's x (FE region origin), m.
    wheel : WheelParams, optional
    contact_semi_spacing_m : float
        Lateral distance of the wheel's contact from the wheelset centre, m; the wheel's
        vertical motion is z + (+-b) roll.
    suspension_share : float
        Share of the wheelset's primary force carried by this wheel (0.5: symmetric).

    Returns
    -------
    WheelInput
    """
    need_wr = ("time_s", "wheelset", "side", "x_m", "Q_N", "Y_N")
    need_ws = ("time_s", "wheelset", "x_m", "y_m", "z_m", "roll_rad", "vz_mps", "primary_force_z_N")
    for name, df, need in (("wheel_rail", wheel_rail, need_wr), ("wheelsets", wheelsets, need_ws)):
        missing = [c for c in need if c not in df.columns]
        if missing:
            raise ValueError(f"{name} lacks columns {missing}")
    if side not in (0, 1):
        raise ValueError(f"side must be 0 or 1, got {side!r}")
    ws = unique_times(wheelsets[wheelsets.wheelset == wheelset])
    wr = wheel_rail[(wheel_rail.wheelset == wheelset) & (wheel_rail.side == side)]
    wr = wr[wr.time_s.isin(ws.time_s)]
    if wr.empty or ws.empty:
        raise ValueError(f"no MBS rows for wheelset={wheelset}, side={side}")
    g = wr.groupby("time_s").agg(Q_N=("Q_N", "sum"), Y_N=("Y_N", "sum"), x_m=("x_m", "mean"))
    t = ws.time_s.to_numpy(float)
    sgn = 1.0 if side == 0 else -1.0
    z = ws.z_m.to_numpy(float) + sgn * contact_semi_spacing_m * ws.roll_rad.to_numpy(float)
    vz = ws.vz_mps.to_numpy(float)  # roll rate is not in the table; its share is neglected
    tq = g.index.to_numpy(float)
    return WheelInput(time_s=t, x_m=np.interp(t, tq, g.x_m.to_numpy()) + x_offset_m,
                      y_m=np.zeros_like(t),
                      suspension_force_N=suspension_share * ws.primary_force_z_N.to_numpy(float),
                      wheel_dz_m=z - z[0], wheel_vz_mps=vz,
                      contact_force_N=np.interp(t, tq, g.Q_N.to_numpy()),
                      lateral_force_N=-np.interp(t, tq, g.Y_N.to_numpy()),
                      wheel=wheel or WheelParams())


# --------------------------------------------------------------------------- structure
class LinearStructure:
    """K, M, C and fixed DOFs of a linear FE model with lazily built, reusable solvers.

    Parameters
    ----------
    K, M, C : sparse (n_dof, n_dof)
    fixed_dofs : array of int
    basis : ModalBasis, optional
        Precomputed modal basis (e.g. the model's cached one), same K, M, fixed DOFs.
    f_max_hz : float
        Modal cut-off when the basis is computed here.
    n_modes : int, optional
        Compute this many modes instead (one Lanczos run; cheaper than the cut-off search).
    static : StaticSolver, optional
        Precomputed static factorisation.
    """

    def __init__(self, K, M, C, fixed_dofs=(), *, basis: ModalBasis | None = None,
                 f_max_hz: float = 3000.0, static: StaticSolver | None = None,
                 n_modes: int | None = None):
        self.K, self.M, self.C = (sp.csr_matrix(A) for A in (K, M, C))
        self.n_dof = self.K.shape[0]
        self.fixed = np.unique(np.asarray(fixed_dofs, dtype=np.int64))
        self.free = free_dofs(self.n_dof, self.fixed)
        self.f_max_hz = float(f_max_hz)
        self.n_modes = n_modes
        self._basis, self._static = basis, static
        self._zeta = None
        self._damping = None
        self._newmark = {}
        self._sub = None
        self._columns: dict = {}
        self._foh: dict = {}

    def submatrices(self):
        """(K_ff, M_ff, C_ff) on the free DOFs."""
        if self._sub is None:
            f = self.free
            if len(f) == self.n_dof:        # nothing fixed: no copies (~0.3 s on 42 594 DOFs)
                self._sub = (self.K, self.M, self.C)
            else:
                self._sub = tuple(A[f][:, f].tocsr() for A in (self.K, self.M, self.C))
        return self._sub

    @property
    def static(self) -> StaticSolver:
        """Static solver K u = F (one factorisation)."""
        if self._static is None:
            self._static = StaticSolver(self.K, self.fixed)
        return self._static

    def static_solve(self, F) -> np.ndarray:
        """u = K^-1 F on all DOFs for F (n_dof,) or (n_dof, k)."""
        return self.static.solve(F)

    @property
    def basis(self) -> ModalBasis:
        """Mass-normalised modes up to ``f_max_hz``."""
        if self._basis is None:
            if self.n_modes is not None:
                self._basis = modal(self.K, self.M, n_modes=self.n_modes, fixed_dofs=self.fixed)
            else:
                self._basis = modal(self.K, self.M, f_max_hz=self.f_max_hz, fixed_dofs=self.fixed)
        return self._basis

    @property
    def zeta(self) -> np.ndarray:
        """Modal damping ratios phi^T C phi / (2 omega) (diagonal approximation;
        :func:`pipeline.fe.solve.modal_damping_ratios` on the DOFs C touches)."""
        if self._zeta is None:
            D, CD = self.damping_support()
            PD = self.damping_modes()
            c = np.einsum("ij,ij->j", PD, CD @ PD)
            w = self.modal_omega()
            self._zeta = np.where(w > 0, c / (2 * np.where(w > 0, w, 1.0)), 0.0)
        return self._zeta

    def damping_support(self):
        """(D, C[D][:, D]): the DOFs C has entries on (pads, ballast, ends: under half of
        the default model's) and C restricted to them (csr); C phi is zero elsewhere."""
        if self._damping is None:
            C = self.C
            D = np.union1d(np.flatnonzero(np.diff(C.indptr)), C.indices).astype(np.int64)
            self._damping = (D, C[D][:, D].tocsr(), None, None)
        return self._damping[:2]

    def damping_modes(self) -> np.ndarray:
        """The modes on :meth:`damping_support`'s DOFs, (len(D), n_modes) (cached)."""
        D, CD = self.damping_support()
        if self._damping[2] is None:
            self._damping = (D, CD, self.modal_rows(D), None)
        return self._damping[2]

    def modal_damping_matrix(self) -> np.ndarray:
        """Phi^T C Phi (n_modes, n_modes), 1/s, from the modes on the DOFs C touches
        (cached; a fault re-analysis needs it for its Ritz modes' damping)."""
        self.damping_modes()
        if self._damping[3] is None:
            D, CD, PD, _ = self._damping
            self._damping = (D, CD, PD, PD.T @ (CD @ PD))
        return self._damping[3]

    def modal_omega(self) -> np.ndarray:
        """Natural circular frequencies of the modal basis, rad/s (n_modes,)."""
        return self.basis.omega_rad_per_s

    def modal_rows(self, dofs) -> np.ndarray:
        """Mode shapes at the given DOFs, (len(dofs), n_modes), m per sqrt(kg): all a
        modal passage needs of the modes (contact DOFs, the observed DOFs)."""
        return self.basis.modes[np.asarray(dofs, dtype=np.int64)]

    def modal_projection(self, A) -> np.ndarray:
        """A Phi (n_obs, n_modes) for a sparse observation matrix A (n_obs, n_dof), from
        the modes at the DOFs A reads only."""
        A = _csr(A)
        cols = np.unique(A.indices)
        return np.asarray(A[:, cols] @ self.modal_rows(cols))

    def static_columns(self, dofs) -> np.ndarray:
        """K^-1 E_dofs (n_dof, len(dofs)): the static response to a unit force at each
        of the sorted DOFs ``dofs``, m/N; cached per DOF set (a sensors-stage scenario
        runs the same wheel paths, so the same contact DOFs, on every structure). A set
        inside a cached one is cut from it (no solve)."""
        d = np.ascontiguousarray(dofs, dtype=np.int64)
        key = d.tobytes()
        if key not in self._columns:
            hit = self._cached_superset(d)
            G = self._solve_columns(d) if hit is None else hit[0][:, hit[1]]
            G.flags.writeable = False          # shared by every passage on these DOFs
            self._columns[key] = G
        return self._columns[key]

    def _cached_superset(self, d: np.ndarray):
        """(G, column indices of d in G) of a cached column set holding all of d, or None."""
        for k, G in self._columns.items():
            have = np.frombuffer(k, dtype=np.int64)
            j = np.searchsorted(have, d)
            if np.all(j < len(have)) and np.array_equal(have[np.minimum(j, len(have) - 1)], d):
                return G, j
        return None

    def static_block(self, dofs, rows) -> np.ndarray:
        """K^-1 at (rows, dofs), (len(rows), len(dofs)), m/N: rows of
        :meth:`static_columns` without copying the whole columns."""
        d = np.ascontiguousarray(dofs, dtype=np.int64)
        hit = self._cached_superset(d)
        if hit is None:
            return self.static_columns(d)[np.asarray(rows, dtype=np.int64)]
        G, j = hit
        return G[np.ix_(np.asarray(rows, dtype=np.int64), j)]

    def static_observed(self, dofs, S) -> np.ndarray:
        """S K^-1 E_dofs (n_obs, len(dofs)) for an observation matrix S (n_obs, n_dof)."""
        d = np.ascontiguousarray(dofs, dtype=np.int64)
        hit = self._cached_superset(d)
        if hit is None:
            return np.asarray(S @ self.static_columns(d))
        G, j = hit
        return np.asarray(S @ G)[:, j]

    def _solve_columns(self, d: np.ndarray, chunk: int = 64) -> np.ndarray:
        static = self.static
        if isinstance(static, StaticSolver) and len(d) > 1:
            # all columns in one blocked substitution (Factor.solve_columns: BLAS-3 per
            # supernode, ~5x SuperLU's column-by-column solve for ~100+ columns)
            loc = np.full(self.n_dof, -1)
            loc[static.free] = np.arange(len(static.free))
            j = np.flatnonzero(loc[d] >= 0)         # a unit force on a fixed DOF moves nothing
            E = np.zeros((len(static.free), len(d)), order="F")
            E[loc[d[j]], j] = 1.0
            G = np.zeros((self.n_dof, len(d)))
            G[static.free] = static.factor.solve_columns(E)
            return G
        G = np.empty((self.n_dof, len(d)))
        for s0 in range(0, len(d), chunk):
            j = np.arange(s0, min(s0 + chunk, len(d)))
            E = sp.csc_matrix((np.ones(len(j)), (d[j], np.arange(len(j)))), shape=(self.n_dof, len(j)))
            G[:, j] = self.static_solve(E)
        return G

    def foh_coefficients(self, dt_s: float):
        """The modal basis's one-step propagators (:func:`pipeline.fe.solve.sdof_foh_coefficients`
        with :attr:`zeta`) at step ``dt_s`` s, cached."""
        key = float(dt_s)
        if key not in self._foh:
            self._foh[key] = sdof_foh_coefficients(self.modal_omega(), self.zeta, key)
        return self._foh[key]

    def newmark_solver(self, dt_s: float, beta: float = 0.25, gamma: float = 0.5):
        """Factorised K + gamma/(beta dt) C + 1/(beta dt^2) M on the free DOFs (cached)."""
        key = (float(dt_s), float(beta), float(gamma))
        if key not in self._newmark:
            Kf, Mf, Cf = self.submatrices()
            A = (Kf + gamma / (beta * dt_s) * Cf + Mf / (beta * dt_s ** 2)).tocsr()
            self._newmark[key] = Factor(A)
        return self._newmark[key]


def _node_set(model, name: str) -> np.ndarray:
    sets = getattr(model, "node_sets", None) or model.mesh.node_sets
    if name not in sets:
        raise ValueError(f"model has no node set {name!r}; available: {sorted(sets)}")
    return np.asarray(sets[name], dtype=np.int64)


#: The ``rail`` selector of the planed switch rail (``TrackFEModel.switch_rail``).
SWITCH_RAIL = "switch"


@dataclass(frozen=True)
class RailPart:
    """One rail body of the FE model that a wheel can run on and sensors sit on.

    Attributes
    ----------
    key : 0, 1 or "switch"
        The ``rail`` selector (0: rail at +y, 1: at -y, "switch": the planed switch rail).
    name : str
        Prefix of its node sets (``{name}_running_top``, ``{name}_foot_bottom``, ...) and
        name of its element set: "rail0", "rail1" or "switch_rail".
    side : int
        FE rail index of its side (the switch rail lies beside that stock rail).
    label : str
        For messages: "rail 0", "rail 1", "the switch rail".
    station_x_m : ndarray (n_st,) or None
        x of its cross-section stations, m (None on a model without station data).
    station_nodes : ndarray (n_st, n_section_nodes) or None
    section_weights : ndarray (n_section_nodes,) or None
        Area shares of the section nodes (sum 1).
    y_m : ndarray (n_st,) or None
        Lateral position of the section's local origin per station, m: the rail centre
        line of a stock rail (constant), the web centre line of the switch rail (it
        moves with the head width, its gauge face follows the route's gauge line).
    running_x_min_m : float or None
        Smallest x a wheel may load, m: the first station of a plain rail; on the switch
        rail ``model.switch_rail["running_x_min_m"]``, where its head reaches the
        minimum meshed head width (toe-side of it the blade's body is meshed, with a
        clamped head, but not run on). None without station data.
    """

    key: object
    name: str
    side: int
    label: str
    station_x_m: np.ndarray | None = None
    station_nodes: np.ndarray | None = None
    section_weights: np.ndarray | None = None
    y_m: np.ndarray | None = None
    running_x_min_m: float | None = None

    @property
    def running_top(self) -> str:
        """Node set of the running-surface line (sorted by x)."""
        return f"{self.name}_running_top"

    def node_set(self, what: str) -> str:
        """Node set name ``{name}_{what}`` (e.g. "foot_bottom", "web_neutral_axis")."""
        return f"{self.name}_{what}"

    @property
    def element_set(self) -> str:
        return self.name

    @property
    def is_switch(self) -> bool:
        return self.key == SWITCH_RAIL

    def y_at(self, x_m) -> np.ndarray:
        """Lateral position of the section origin at x (linear between stations, the
        exact trace of the hexahedra's straight x-edges), m."""
        x = np.asarray(x_m, dtype=float)
        if self.y_m is None:
            raise ValueError(f"{self.label}: the model has no station data")
        return np.interp(x, self.station_x_m, self.y_m)


def _part_key(rail):
    """0, 1 or "switch" from a rail selector (int-like, "switch", "switch_rail", "rail0")."""
    if isinstance(rail, str):
        if rail in (SWITCH_RAIL, "switch_rail"):
            return SWITCH_RAIL
        if rail in ("rail0", "rail1"):
            return int(rail[-1])
    elif isinstance(rail, (int, np.integer)) and not isinstance(rail, bool) and int(rail) in (0, 1):
        return int(rail)
    raise ValueError(f"rail must be 0, 1 or {SWITCH_RAIL!r}, got {rail!r}")


def rail_part(model, rail=0) -> RailPart:
    """The :class:`RailPart` of rail 0, 1 or "switch" of a (TrackFEModel-like) model.

    One place for what the passage, responses, faults and sensors need of a rail body:
    node/element set names, stations, station nodes, section weights and lateral
    position (``model.rail_station_x_m[r]`` etc. for r = 0, 1; ``model.switch_rail``
    for the switch rail). Raises ValueError for another selector, or for "switch" on a
    model without a switch rail.
    """
    key = _part_key(rail)
    if key == SWITCH_RAIL:
        sw = getattr(model, "switch_rail", None)
        if sw is None:
            raise ValueError("rail='switch': the model has no switch rail (FE region outside the switch panel, "
                             "or fe.switch_rail = false)")
        r = int(sw["rail"])
        sign = 1.0 if r == 0 else -1.0  # towards the field of side r
        # section origin (web centre) = stock rail centre moved gauge-wards by the head
        # width (pipeline.fe.track_model._switch_plan: y = y_nom + sign (w_c - w + f))
        y0 = float(np.asarray(model.rail_y_m)[r]) - sign * np.asarray(sw["head_width_m"], dtype=float)
        xs_sw = np.asarray(sw["station_x_m"], dtype=float)
        # a model built before the stub (no "running_x_min_m") runs from its first station
        x_run = float(sw.get("running_x_min_m", xs_sw[0]))
        return RailPart(key, "switch_rail", r, "the switch rail", xs_sw,
                        np.asarray(sw["station_nodes"]), np.asarray(sw["section_weights"]), y0, x_run)
    xs = getattr(model, "rail_station_x_m", None)
    sn = getattr(model, "rail_station_nodes", None)
    sw_ = getattr(model, "rail_section_weights", None)
    ry = getattr(model, "rail_y_m", None)
    x = None if xs is None else np.asarray(xs[key], dtype=float)
    y = None if (ry is None or x is None) else np.full(len(x), float(np.atleast_1d(ry)[key]))
    return RailPart(key, f"rail{key}", key, f"rail {key}", x, None if sn is None else np.asarray(sn[key]),
                    None if sw_ is None else np.asarray(sw_[key]), y, None if x is None else float(x[0]))


def rail_parts(model) -> list:
    """All rail bodies of the model: rails 0 and 1, and the switch rail if it has one."""
    parts = [rail_part(model, r) for r in range(len(np.atleast_1d(model.rail_y_m)))]
    if getattr(model, "switch_rail", None) is not None:
        parts.append(rail_part(model, SWITCH_RAIL))
    return parts


def rail_seat_nodes(model, rail=0) -> np.ndarray:
    """Rail-foot bottom nodes that touch an element below the rail (the rail seats).

    An element lies below the rail when its centroid is below the foot-bottom level;
    the foot-bottom nodes it shares are those resting on a pad (for ``rail="switch"``:
    on the slide chairs).
    """
    foot = _node_set(model, rail_part(model, rail).node_set("foot_bottom"))
    mesh = model.mesh
    z_foot = mesh.nodes_m[foot, 2].min()
    cz = mesh.nodes_m[mesh.elements, 2].mean(axis=1)
    below = mesh.elements[cz < z_foot - 1e-9].reshape(-1)
    return np.intersect1d(foot, below)


def structure_of(model, substructure: str = "calibrated", rail=None,
                 f_max_hz: float = 3000.0, n_modes: int | None = None) -> LinearStructure:
    """The model's :class:`LinearStructure`; "rigid" also fixes all rail-seat nodes
    (of ``rail`` only if given: 0, 1 or "switch", the slide-chair seats).

    Reuses the model's cached modal basis / static factorisation when it exposes them
    (attributes ``basis`` or ``modal_basis``, ``static_solver``) for the calibrated case.
    """
    if substructure not in SUBSTRUCTURES:
        raise ValueError(f"substructure must be one of {SUBSTRUCTURES}, got {substructure!r}")
    fixed = np.asarray(model.fixed_dofs, dtype=np.int64)
    if substructure == "rigid":
        rails = range(len(np.atleast_1d(model.rail_y_m))) if rail is None else [rail]
        seats = np.concatenate([rail_seat_nodes(model, r) for r in rails])
        fixed = np.union1d(fixed, (3 * seats[:, None] + np.arange(3)).reshape(-1))
        return LinearStructure(model.K, model.M, model.C, fixed, f_max_hz=f_max_hz, n_modes=n_modes)
    basis = None if n_modes is not None else _cached(model, ("basis", "modal_basis"))
    static = _cached(model, ("static_solver", "static"))
    return LinearStructure(model.K, model.M, model.C, fixed, f_max_hz=f_max_hz, n_modes=n_modes,
                           basis=basis if isinstance(basis, ModalBasis) else None,
                           static=static if isinstance(static, StaticSolver) else None)


def _cached(model, names):
    for n in names:
        v = getattr(model, n, None)
        if callable(v) and not isinstance(v, (ModalBasis, StaticSolver)):
            try:
                v = v()
            except TypeError:
                continue
        if v is not None:
            return v
    return None


# --------------------------------------------------------------------------- contact
def contact_weights(model, x_m, rail=0, y_m=None):
    """Nodes and weights interpolating the rail surface at the contact points.

    Without ``y_m`` (or all zero): linear interpolation along x between the two
    neighbouring nodes of the part's running-top line (``rail{r}_running_top``, or
    ``switch_rail_running_top`` for ``rail="switch"``; the exact trace of the trilinear
    field on that line). With a lateral offset: the trilinear shape functions of the
    head element containing (x, y_top(x) + y, z_top(x) - 2 mm).

    Parameters
    ----------
    model : TrackFEModel-like
    x_m : array (n,), m
        Contact positions; must lie on the part's running surface (the switch rail's is
        from ``running_x_min_m``, where its head is at least 50.3 mm wide, to its last
        station; toe-side of that its meshed body has a clamped head and is not run on).
    rail : 0, 1 or "switch"
    y_m : array (n,), optional, m

    Returns
    -------
    nodes : ndarray of int (n, k)
    weights : ndarray (n, k), rows sum to 1
    """
    from pipeline.fe import hex8
    from pipeline.fe.strain import locate

    part = rail_part(model, rail)
    x = np.atleast_1d(np.asarray(x_m, dtype=float))
    top = _node_set(model, part.running_top)
    X = model.mesh.nodes_m
    top = top[np.argsort(X[top, 0], kind="stable")]
    xs = X[top, 0]
    # the switch rail's stub (toe-side of running_x_min_m) is meshed with the head clamped
    # to the minimum width: its crown is not the real blade's, a wheel must not load it
    x_lo = xs[0] if part.running_x_min_m is None else max(xs[0], part.running_x_min_m)
    if np.any(x < x_lo - 1e-9) or np.any(x > xs[-1] + 1e-9):
        where = "the switch rail's running range" if part.is_switch else "the rail's running surface"
        raise ValueError(f"x_m must lie on {where} [{x_lo:.4g}, {xs[-1]:.4g}] m ({part.label}), "
                         f"got [{x.min():.4g}, {x.max():.4g}]")
    if y_m is None or not np.any(np.asarray(y_m) != 0):
        i = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, len(xs) - 2)
        s = np.clip((x - xs[i]) / (xs[i + 1] - xs[i]), 0.0, 1.0)
        return np.stack([top[i], top[i + 1]], axis=1), np.stack([1 - s, s], axis=1)
    y = np.broadcast_to(np.asarray(y_m, dtype=float), x.shape)
    p = np.column_stack([x, np.interp(x, xs, X[top, 1]) + y, np.interp(x, xs, X[top, 2]) - 2e-3])
    mesh = model.mesh
    if part.is_switch:
        # locate in the switch rail's own elements: its planed face touches the stock
        # rail's gauge face, a point near it must not fall into the stock rail
        from pipeline.fe.mesh import HexMesh
        el = np.asarray(model.element_sets[part.element_set], dtype=np.int64)
        eid, xi = locate(HexMesh(mesh.nodes_m, mesh.elements[el], mesh.material_ids[el]), p)
        return mesh.elements[el[eid]], hex8.shape_functions(xi)
    eid, xi = locate(mesh, p)
    return mesh.elements[eid], hex8.shape_functions(xi)


# --------------------------------------------------------------------------- result
@dataclass(frozen=True)
class FEPassage:
    """Time series of an FE wheel passage (z up; forces on the rail downwards positive).

    Attributes
    ----------
    time_s, x_m : (n_t,)
    contact_force_N : (n_t,) Hertz contact force Q, N
    wheel_z_m : (n_t,) wheel vertical displacement from the unloaded contact height, m
    rail_z_m : (n_t,) rail (surface) vertical displacement under the wheel, m
    reference_force_N, reference_wheel_dz_m : (n_t,) the MBS input resampled
    observed_u, observed_v, observed_a : (n_t, n_obs) or None
        ``observe @ u`` (and of v, a) each step, for the rows of ``observe``.
    method, substructure, load : str
    loads : sparse (n_dof, n_t); nodal loads of the contact and lateral forces, N
    structure : LinearStructure; the solvers used (reuse them for further runs)
    """

    time_s: np.ndarray
    x_m: np.ndarray
    contact_force_N: np.ndarray
    wheel_z_m: np.ndarray
    rail_z_m: np.ndarray
    reference_force_N: np.ndarray
    reference_wheel_dz_m: np.ndarray
    method: str
    substructure: str
    load: str
    observed_u: np.ndarray | None = None
    observed_v: np.ndarray | None = None
    observed_a: np.ndarray | None = None
    loads: sp.csc_matrix | None = None
    structure: LinearStructure | None = field(default=None, repr=False)

    def rms_force_error_N(self) -> float:
        """RMS of Q - Q_reference, N."""
        return float(np.sqrt(np.mean((self.contact_force_N - self.reference_force_N) ** 2)))

    def table(self) -> pd.DataFrame:
        """fe/passage.parquet rows for this variant."""
        w = self.wheel_z_m - self.wheel_z_m[0]
        return pd.DataFrame({"time_s": self.time_s, "x_m": self.x_m, "Q_N": self.contact_force_N,
                             "wheel_dz_m": w, "rail_z_m": self.rail_z_m,
                             "Q_mbs_N": self.reference_force_N,
                             "wheel_dz_mbs_m": self.reference_wheel_dz_m,
                             "variant": f"{self.substructure}/{self.load}", "method": self.method})


# --------------------------------------------------------------------------- integrators
@dataclass
class _Wheel:
    """Newmark (average acceleration) SDOF wheel: m z'' + c z' + k z = f."""

    m: float
    k: float
    c: float
    dt: float
    beta: float = 0.25
    gamma: float = 0.5

    def __post_init__(self):
        b, g, dt = self.beta, self.gamma, self.dt
        self.c1, self.c2, self.c3 = 1 / (b * dt ** 2), 1 / (b * dt), 1 / (2 * b) - 1
        self.d1, self.d2, self.d3 = g / (b * dt), g / b - 1, dt * (g / (2 * b) - 1)
        self.k_eff = self.k + self.d1 * self.c + self.c1 * self.m

    def predict(self, z, v, a, f_next):
        """z_{n+1} = z_free + h Q_{n+1}: returns (z_free, h)."""
        rhs = f_next + self.m * (self.c1 * z + self.c2 * v + self.c3 * a) \
            + self.c * (self.d1 * z + self.d2 * v + self.d3 * a)
        return rhs / self.k_eff, 1.0 / self.k_eff

    def update(self, z, v, a, z_new):
        a_new = self.c1 * (z_new - z) - self.c2 * v - self.c3 * a
        v_new = v + self.dt * ((1 - self.gamma) * a + self.gamma * a_new)
        return z_new, v_new, a_new


def _wheel_force(inp: WheelInput) -> np.ndarray:
    """Applied wheel force without Q and without the k_p z, c_p z' terms (those are in the
    wheel's Newmark matrix): F_s + k_p dz_mbs + c_p vz_mbs - m g (+ k_p z_ref)."""
    w = inp.wheel
    return (np.asarray(inp.suspension_force_N) + w.primary_stiffness_N_per_m * np.asarray(inp.wheel_dz_m)
            + w.primary_damping_N_s_per_m * np.asarray(inp.wheel_vz_mps) - w.mass_kg * GRAVITY_MPS2)


def simulate_fe_passage(model, wheel_input: WheelInput, *, substructure: str = "calibrated",
                        load: str = "mbs", method: str = "modal", dt_s: float = 1e-4,
                        rail=0, observe=None, structure: LinearStructure | None = None,
                        irregularity=None, lateral: bool = True, use_lateral_position: bool = False,
                        f_max_hz: float = 3000.0, n_modes: int | None = None) -> FEPassage:
    """Wheel passage over the FE track: contact force, wheel and rail displacement.

    Parameters
    ----------
    model : TrackFEModel-like
        Attributes mesh (HexMesh with node sets ``rail{r}_running_top``,
        ``rail{r}_foot_bottom``), K, M, C (csr), fixed_dofs, rail_y_m; optionally a cached
        modal basis / static solver.
    wheel_input : WheelInput
        MBS (or synthetic) excitation; resampled to ``dt_s``.
    substructure : {"calibrated", "rigid"}
        "rigid" fixes the rail-seat nodes of the rail foot.
    load : {"mbs", "static"}
        "mbs": the wheel driven by the MBS suspension force in Hertz contact; "static": a
        constant moving load equal to the static wheel load (no wheel dynamics).
    method : {"modal", "newmark"}
    dt_s : float
        Time step, s.
    rail : 0, 1 or "switch"
        Rail body under the wheel (:func:`rail_part`): rail 0 (+y), rail 1 (-y), or the
        planed switch rail of the switch panel (``model.switch_rail``; its running
        surface ``switch_rail_running_top`` from ``running_x_min_m``, where its head is
        >= 50.3 mm wide; ``x_m`` of the input must lie in that range, else ValueError). With
        ``substructure="rigid"`` only this rail's seats are fixed (the slide chairs for
        the switch rail).
    observe : sparse or ndarray (n_obs, n_dof), or dict, optional
        Rows recorded each step as ``observe @ u`` (and v, a), e.g.
        :attr:`pipeline.fe.response.ResponsePoints.operator`. A dict {"u": S_u, "v": S_v,
        "a": S_a} records only those fields, each for its own rows (the others are
        None): the modal method's output products cost in proportion to the rows.
    structure : LinearStructure, optional
        Solvers to reuse (e.g. from a previous passage, or a fault re-analysis from
        :mod:`pipeline.fe.faults`); default built from the model.
    irregularity : callable x_m -> m, optional
        Vertical rail-surface geometry at the contact (up positive).
    lateral : bool
        Apply the MBS lateral force to the rail at the contact point.
    use_lateral_position : bool
        Place the contact point at the MBS lateral offset ``y_m`` (else on the centre line).
    f_max_hz, n_modes : float, int
        Modal cut-off (or number of modes) if a basis has to be computed.

    Returns
    -------
    FEPassage
    """
    for name, val, ok in (("substructure", substructure, SUBSTRUCTURES), ("load", load, LOADS),
                          ("method", method, METHODS)):
        if val not in ok:
            raise ValueError(f"{name} must be one of {ok}, got {val!r}")
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    inp = wheel_input.resample(dt_s)
    x = np.asarray(inp.x_m)
    # contact first: an x outside the rail's (switch rail's meshed) range fails before
    # any factorisation
    nodes, weights = contact_weights(model, x, rail, inp.y_m if use_lateral_position else None)
    st = structure if structure is not None else structure_of(model, substructure, rail, f_max_hz, n_modes)
    r = np.zeros_like(x) if irregularity is None else np.asarray(irregularity(x), dtype=float)
    Y = np.asarray(inp.lateral_force_N) if lateral else np.zeros_like(x)
    S = _observers(observe)
    c = _Contact(3 * nodes + 2, weights, 3 * nodes + 1 if np.any(Y != 0) else None, Y, r)
    res = (_run_modal if method == "modal" else _run_newmark)(st, c, inp, dt_s, S, load == "static")
    loads = c.load_matrix(st.n_dof, res["Q"])
    obs = tuple(res.get("observed", {}).get(k) for k in ("u", "v", "a"))
    return FEPassage(time_s=inp.time_s, x_m=x, contact_force_N=res["Q"], wheel_z_m=res["z"],
                     rail_z_m=res["w"],
                     reference_force_N=np.asarray(inp.contact_force_N),
                     reference_wheel_dz_m=np.asarray(inp.wheel_dz_m), method=method,
                     substructure=substructure, load=load,
                     observed_u=obs[0], observed_v=obs[1], observed_a=obs[2], loads=loads,
                     structure=st)


@dataclass(frozen=True)
class _Contact:
    """Moving contact on a linear structure: DOFs and weights per step (vertical, lateral)."""

    zdofs: np.ndarray           # (n_t, k) vertical DOFs (z up)
    w: np.ndarray               # (n_t, k) weights (rail surface w = sum w u[zdofs])
    ydofs: np.ndarray | None    # (n_t, k) lateral DOFs of the lateral force, or None
    Y: np.ndarray               # (n_t,) lateral force on the rail, N
    r: np.ndarray               # (n_t,) rail surface geometry, m

    def dofs(self) -> np.ndarray:
        d = [self.zdofs.reshape(-1)] + ([] if self.ydofs is None else [self.ydofs.reshape(-1)])
        return np.unique(np.concatenate(d))

    def forces(self, Q, dofs) -> np.ndarray:
        """Nodal forces (n_t, len(dofs)) on the given sorted DOF list."""
        n_t = len(Q)
        F = np.zeros((n_t, len(dofs)))
        rows = np.repeat(np.arange(n_t), self.w.shape[1])
        np.add.at(F, (rows, np.searchsorted(dofs, self.zdofs).reshape(-1)), (-self.w * Q[:, None]).reshape(-1))
        if self.ydofs is not None:
            np.add.at(F, (rows, np.searchsorted(dofs, self.ydofs).reshape(-1)),
                      (self.w * self.Y[:, None]).reshape(-1))
        return F

    def load_matrix(self, n_dof, Q) -> sp.csc_matrix:
        """Nodal loads (n_dof, n_t) of -Q (down) and Y at the contact point, N."""
        d = self.dofs()
        F = self.forces(np.asarray(Q, float), d)
        t, j = np.nonzero(F)
        return sp.csc_matrix((F[t, j], (d[j], t)), shape=(n_dof, len(Q)))


def _local(st: LinearStructure, dofs) -> np.ndarray:
    loc = np.full(st.n_dof, -1)
    loc[st.free] = np.arange(len(st.free))
    out = loc[np.asarray(dofs)]
    if np.any(out < 0):
        raise ValueError("contact DOFs must not be fixed (is the running surface constrained?)")
    return out


def _initial(st: LinearStructure, c: _Contact, inp: WheelInput):
    """Static state under the static wheel load at the start position."""
    Q0 = inp.static_load_N
    if not Q0 > 0:
        raise ValueError(f"static wheel load must be > 0 (m g - F_s), got {Q0:.6g} N")
    F0 = np.zeros(st.n_dof)
    np.add.at(F0, c.zdofs[0], -c.w[0] * Q0)
    if c.ydofs is not None:
        np.add.at(F0, c.ydofs[0], c.w[0] * c.Y[0])
    return Q0, st.static_solve(F0)


def _run_newmark(st: LinearStructure, c: _Contact, inp: WheelInput, dt: float, S, static: bool,
                 beta: float = 0.25, gamma: float = 0.5) -> dict:
    S = _observers(S)
    Kf, Mf, Cf = st.submatrices()
    fac = st.newmark_solver(dt, beta, gamma)
    zl = _local(st, c.zdofs)
    yl = None if c.ydofs is None else _local(st, c.ydofs)
    Q0, u0 = _initial(st, c, inp)
    wp = inp.wheel
    C_h = wp.hertz_constant_N_per_m1p5()
    d_static = (Q0 / C_h) ** (2 / 3)
    wheel = _Wheel(wp.mass_kg, wp.primary_stiffness_N_per_m, wp.primary_damping_N_s_per_m, dt, beta, gamma)
    u = u0[st.free]
    v = np.zeros_like(u)
    a = np.zeros_like(u)
    n_t = len(c.r)
    Q, Z, Zv, W = (np.empty(n_t) for _ in range(4))
    W[0] = c.w[0] @ u[zl[0]]
    z, zv, za = W[0] + c.r[0] - d_static, 0.0, 0.0
    f_w = _wheel_force(inp) + wp.primary_stiffness_N_per_m * z
    Q[0], Z[0], Zv[0] = Q0, z, 0.0
    Sf = _per_matrix(S, lambda A: A[:, st.free].tocsr())
    obs = {k: np.empty((n_t, A.shape[0])) for k, A in Sf.items()}
    for k, A in Sf.items():
        obs[k][0] = A @ u if k == "u" else 0.0
    c1, c2, c3 = 1 / (beta * dt ** 2), 1 / (beta * dt), 1 / (2 * beta) - 1
    d1, d2, d3 = gamma / (beta * dt), gamma / beta - 1, dt * (gamma / (2 * beta) - 1)
    B = np.zeros((len(u), 2))
    for n in range(1, n_t):
        B[:, 0] = Mf @ (c1 * u + c2 * v + c3 * a) + Cf @ (d1 * u + d2 * v + d3 * a)
        if yl is not None:
            np.add.at(B[:, 0], yl[n], c.w[n] * c.Y[n])
        B[:, 1] = 0.0
        np.add.at(B[:, 1], zl[n], c.w[n])
        sol = fac.solve(B)
        w_free = c.w[n] @ sol[zl[n], 0]
        g = c.w[n] @ sol[zl[n], 1]
        if static:
            q = Q0
            z_new = w_free - q * g + c.r[n] - d_static
        else:
            z_free, h = wheel.predict(z, zv, za, f_w[n])
            q = _hertz_solve(w_free + c.r[n] - z_free, g + h, C_h, Q[n - 1])
            z_new = z_free + h * q
        un = sol[:, 0] - q * sol[:, 1]
        an = c1 * (un - u) - c2 * v - c3 * a
        v = v + dt * ((1 - gamma) * a + gamma * an)
        u, a = un, an
        z, zv, za = wheel.update(z, zv, za, z_new) if not static else (z_new, 0.0, 0.0)
        Q[n], Z[n], Zv[n], W[n] = q, z, zv, w_free - q * g
        for k, A in Sf.items():
            obs[k][n] = A @ (u if k == "u" else v if k == "v" else a)
    out = {"Q": Q, "z": Z, "vz": Zv, "w": W}
    if obs:
        out["observed"] = obs
    return out


def _observers(observe) -> dict:
    """``observe`` of :func:`simulate_fe_passage` as {field: csr} ({} for None)."""
    if observe is None:
        return {}
    if isinstance(observe, dict):
        bad = set(observe) - {"u", "v", "a"}
        if bad:
            raise ValueError(f"observe fields must be 'u', 'v' or 'a', got {sorted(bad)}")
        return {k: _csr(A) for k, A in observe.items() if A is not None}
    A = _csr(observe)
    return {"u": A, "v": A, "a": A}


def _csr(A):
    # a csr matrix is kept as the same object (normalising twice keeps a plain
    # observe's one matrix for u, v and a, which _per_matrix relies on)
    return A if sp.issparse(A) and A.format == "csr" else sp.csr_matrix(A)


def _per_matrix(S: dict, f) -> dict:
    """{field: f(matrix)} with f evaluated once per distinct matrix (a plain ``observe``
    is the same matrix for u, v and a)."""
    done: dict = {}
    return {k: done[id(A)] if id(A) in done else done.setdefault(id(A), f(A)) for k, A in S.items()}


def _static_load(inp: WheelInput) -> float:
    """The static wheel load Q0 = m g - F_s at the start, N (> 0)."""
    Q0 = inp.static_load_N
    if not Q0 > 0:
        raise ValueError(f"static wheel load must be > 0 (m g - F_s), got {Q0:.6g} N")
    return Q0


@dataclass(frozen=True)
class _ModalPath:
    """A contact path on a modal basis: its DOFs and their mode shapes, the per-step
    residual flexibilities, and the per-step modal loads on demand (the compiled passage
    forms them step by step, :func:`pipeline.fe.stepping.modal_wheel_passage`; a
    wheel's full (n_t, n_m) loads would be ~45 MB each on the default model)."""

    cd: np.ndarray              # (n_c,) sorted contact DOFs
    Pc: np.ndarray              # (n_c, n_m) modes at cd
    w: np.ndarray               # (n_t, k) contact weights
    lz: np.ndarray              # (n_t, k) rows of cd of the vertical contact DOFs
    ly: np.ndarray | None       # (n_t, k) rows of cd of the lateral DOFs (or None)
    Y: np.ndarray               # (n_t,) lateral force, N
    rzz: np.ndarray             # (n_t,) residual flexibility at the contact, m/N
    rzy: np.ndarray             # (n_t,) residual rail-surface displacement under Y, m

    def __len__(self) -> int:
        return len(self.w)

    def phz(self, lo: int = 0, hi: int | None = None) -> np.ndarray:
        """Modal participation of the vertical contact at steps lo..hi-1, (n, n_m)."""
        return _weighted_rows(self.w[lo:hi], self.Pc, self.lz[lo:hi])

    def phy(self, lo: int = 0, hi: int | None = None) -> np.ndarray:
        """Modal load of the lateral force at steps lo..hi-1, (n, n_m), N per sqrt(kg)."""
        if self.ly is None:
            return np.zeros((len(self.w[lo:hi]), self.Pc.shape[1]))
        out = _weighted_rows(self.w[lo:hi], self.Pc, self.ly[lo:hi])
        out *= self.Y[lo:hi, None]
        return out


def _modal_path(st: LinearStructure, c: _Contact) -> _ModalPath:
    wn = st.modal_omega()
    if np.any(wn <= 0):
        raise ValueError("modal passage needs a basis without rigid-body modes (constrain the model)")
    cd = c.dofs()
    _local(st, cd)
    Pc = st.modal_rows(cd)
    R = st.static_block(cd, cd) - (Pc / wn ** 2) @ Pc.T      # residual flexibility at contact DOFs
    lz = np.searchsorted(cd, c.zdofs)
    rzz = np.einsum("ti,tij,tj->t", c.w, R[lz[:, :, None], lz[:, None, :]], c.w)
    if c.ydofs is not None:
        ly = np.searchsorted(cd, c.ydofs)
        rzy = np.einsum("ti,tij,tj->t", c.w, R[lz[:, :, None], ly[:, None, :]], c.w) * c.Y
    else:
        ly, rzy = None, np.zeros(len(c.r))
    return _ModalPath(cd, Pc, np.asarray(c.w, dtype=float), lz, ly, np.asarray(c.Y, dtype=float), rzz, rzy)


def _weighted_rows(w: np.ndarray, P: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """sum_k w[t, k] P[idx[t, k]] (n_t, n_m), one node column at a time (no (n_t, k,
    n_m) gather)."""
    out = w[:, :1] * P[idx[:, 0]]
    for k in range(1, w.shape[1]):
        out += w[:, k:k + 1] * P[idx[:, k]]
    return out


def _modal_wheel(st: LinearStructure, path: _ModalPath, c: _Contact, inp: WheelInput, dt: float,
                 static: bool, Xq: np.ndarray, Xv: np.ndarray, offset: int = 0, n_keep: int | None = None) -> dict:
    """The wheel on the modal track, one step at a time: Q, z, vz, w per step (dict of
    arrays). The modal states x = [q, q'] per mode (each mode exact for loads linear in
    a step, :func:`pipeline.fe.solve.sdof_foh_coefficients`) of steps n < ``n_keep``
    are added to rows ``offset + n`` of ``Xq`` (q) and ``Xv`` (q'), (N, n_m) arrays
    (an array with no rows: not kept).

    With p_k = -Q_k phz_k + phy_k and the FOH step x_{k+1} = A x_k + G0 p_k + G1 p_{k+1},
    the state without the new contact force, xf_k = x_k + Q_k G1 phz_k, obeys

        xf_{k+1} = A xf_k + (G0 phy_k + G1 phy_{k+1}) - Q_k (A G1 + G0) phz_k,

    whose load terms are known before the step, so a step is a multiply-add per mode,
    one dot product and the scalar Hertz solve, compiled
    (:func:`pipeline.fe.stepping.modal_wheel_passage`; in numpy the calls' fixed cost
    was ~36 us a step): the same equations as the per-step update it replaces
    (tests/fe/test_modal_reference.py), regrouped."""
    wn = st.modal_omega()
    A, G0, G1 = st.foh_coefficients(dt)
    n_t = len(path)
    n_keep = n_t if n_keep is None else int(n_keep)
    aq, av = np.ascontiguousarray(A[:, :, 0].T), np.ascontiguousarray(A[:, :, 1].T)   # (2, n_m)
    g0, g1 = np.ascontiguousarray(G0.T), np.ascontiguousarray(G1.T)
    dv = np.ascontiguousarray(np.einsum("mij,mj->im", A, G1) + g0)   # A G1 + G0 per mode, (2, n_m)
    # the 2x2 step as two same-shape products: [q'; v'] = Ad [q; v] + Ao [v; q]
    Ad, Ao = np.stack([aq[0], av[1]]), np.stack([av[0], aq[1]])
    Q0 = _static_load(inp)
    wp = inp.wheel
    C_h = wp.hertz_constant_N_per_m1p5()
    d_static = (Q0 / C_h) ** (2 / 3)
    wheel = _Wheel(wp.mass_kg, wp.primary_stiffness_N_per_m, wp.primary_damping_N_s_per_m, dt)
    ph0, py0 = path.phz(0, 1)[0], path.phy(0, 1)[0]
    x0 = (-Q0 * ph0 + py0) / wn ** 2                           # static start, q' = 0
    W0 = ph0 @ x0 - Q0 * path.rzz[0] + path.rzy[0]
    z = W0 + c.r[0] - d_static
    f_w = _wheel_force(inp) + wp.primary_stiffness_N_per_m * z
    Q, Z, Zv, W = (np.empty(n_t) for _ in range(4))
    Q[0], Z[0], Zv[0], W[0] = Q0, z, 0.0, W0
    xf0 = np.stack([x0 + Q0 * g1[0] * ph0, Q0 * g1[1] * ph0])
    if n_keep > 0 and len(Xq):
        Xq[offset] += x0
    consts = wheel_constants(wheel.m, wheel.c, wheel.c1, wheel.c2, wheel.c3, wheel.d1, wheel.d2, wheel.d3,
                             wheel.k_eff, wheel.gamma, wheel.dt, C_h, Q0, d_static)
    f64 = lambda v: np.ascontiguousarray(v, dtype=float)            # noqa: E731
    ly = path.ly if path.ly is not None else np.zeros((n_t, 0), dtype=np.intp)
    modal_wheel_passage(f64(path.Pc), f64(path.w), np.ascontiguousarray(path.lz, dtype=np.intp),
                        np.ascontiguousarray(ly, dtype=np.intp), f64(path.Y), f64(path.rzz), f64(path.rzy),
                        f64(c.r), f64(f_w), Ad, Ao, g0, g1, dv, xf0, consts, bool(static), Q, Z, Zv, W,
                        Xq, Xv, int(offset), n_keep)
    return {"Q": Q, "z": Z, "vz": Zv, "w": W}


def _modal_states(st: LinearStructure, path: _ModalPath, c: _Contact, inp: WheelInput, dt: float,
                  static: bool) -> dict:
    """:func:`_modal_wheel` keeping all states: Q, z, vz, w and the modal coordinates q,
    q' (n_t, n_m)."""
    n_m = len(st.modal_omega())
    Xq, Xv = np.zeros((len(path), n_m)), np.zeros((len(path), n_m))
    out = _modal_wheel(st, path, c, inp, dt, static, Xq, Xv)
    out["q"], out["qd"] = Xq, Xv
    return out


def _run_modal(st: LinearStructure, c: _Contact, inp: WheelInput, dt: float, S, static: bool) -> dict:
    S = _observers(S)
    path = _modal_path(st, c)
    out = _modal_states(st, path, c, inp, dt, static)
    qd = out.pop("qd")
    if S:
        wn, zeta = st.modal_omega(), st.zeta
        q = out["q"]
        obs = {}
        SP = _per_matrix(S, st.modal_projection)
        if "u" in S:                                 # with the static correction
            SG = st.static_observed(path.cd, S["u"])
            obs["u"] = q @ SP["u"].T + c.forces(out["Q"], path.cd) @ (SG - (SP["u"] / wn ** 2) @ path.Pc.T).T
        if "v" in S:
            obs["v"] = qd @ SP["v"].T
        if "a" in S:
            P = -out["Q"][:, None] * path.phz() + path.phy()
            qdd = P - 2 * zeta * wn * qd - wn ** 2 * q
            obs["a"] = qdd @ SP["a"].T
        out["observed"] = obs
    return out


@dataclass(frozen=True)
class PassageJob:
    """One wheel of :func:`superposed_modal_passages`: its input (already on the step),
    rail body, optional rail-surface geometry, and the index of its first step on the
    common time grid."""

    offset: int
    wheel_input: WheelInput
    rail: object = 0
    irregularity: object = None


def superposed_modal_passages(model, jobs, n_t: int, *, dt_s: float, observe, structure: LinearStructure,
                              lateral: bool = True, use_lateral_position: bool = False):
    """Several wheels' modal passages on one linear structure, their observations
    superposed on a common time grid of ``n_t`` steps of ``dt_s`` s.

    Each wheel runs its own passage (the same integrator as
    :func:`simulate_fe_passage` with ``method="modal"``); the track is linear, so the
    observed rows of all wheels are the observation of the summed modal states, contact
    forces and modal loads: one product with the observation rows for the whole record
    instead of one per wheel (what the sensors stage's provider needs; the wheels
    interact only through the rail under the other wheel, which this neglects as the
    provider does).

    Parameters
    ----------
    model : TrackFEModel-like
    jobs : sequence of PassageJob
    n_t : int
        Steps of the common grid; a wheel's steps beyond it are dropped.
    dt_s : float
        Time step, s.
    observe : dict {"u"|"v"|"a": sparse (n_obs, n_dof)} or matrix
        As :func:`simulate_fe_passage`.
    structure : LinearStructure
    lateral, use_lateral_position : bool
        As :func:`simulate_fe_passage`.

    Returns
    -------
    passages : list of FEPassage (``observed_*`` None), one per job
    observed : dict {field: ndarray (n_obs, n_t)}
        The superposed rows (displacement m / strain, velocity m/s, acceleration
        m/s^2 per the rows' own units); zero where no wheel is on the track.
    """
    S = _observers(observe)
    st = structure
    prepared = []
    for job in jobs:
        inp = job.wheel_input.resample(dt_s)
        x = np.asarray(inp.x_m)
        nodes, weights = contact_weights(model, x, job.rail, inp.y_m if use_lateral_position else None)
        r = np.zeros_like(x) if job.irregularity is None else np.asarray(job.irregularity(x), dtype=float)
        Y = np.asarray(inp.lateral_force_N) if lateral else np.zeros_like(x)
        c = _Contact(3 * nodes + 2, weights, 3 * nodes + 1 if np.any(Y != 0) else None, Y, r)
        prepared.append((job, inp, c))
    if not prepared:
        return [], {k: np.zeros((A.shape[0], n_t)) for k, A in S.items()}
    cu = np.unique(np.concatenate([c.dofs() for _, _, c in prepared]))
    _local(st, cu)
    # the union's static columns first (one blocked solve): every wheel's set is cut from it
    st.static_block(cu, cu[:1])
    wn, zeta = st.modal_omega(), st.zeta
    n_m = len(wn)
    need_q, need_v = "u" in S or "a" in S, "v" in S or "a" in S
    acc_q = np.zeros((n_t, n_m)) if need_q else None
    acc_v = np.zeros((n_t, n_m)) if need_v else None
    # nodal contact forces on the union's DOFs: the static correction of u, and (the
    # modal loads being Phi^T f) the load term of the modal accelerations
    acc_f = np.zeros((n_t, len(cu))) if ("u" in S or "a" in S) else None
    paths = [_modal_path(st, c) for _, _, c in prepared]
    offs = [int(job.offset) for job, _, _ in prepared]
    # steps of each wheel that fall on the grid
    used = [max(0, min(len(p), n_t - i0)) for p, i0 in zip(paths, offs)]

    none = np.zeros((0, n_m))
    results = [_modal_wheel(st, p, c, inp, dt_s, False, acc_q if need_q else none, acc_v if need_v else none,
                            offset=i0, n_keep=m)
               for p, (_, inp, c), i0, m in zip(paths, prepared, offs, used)]
    passages = []
    for (job, inp, c), path, res, i0, m in zip(prepared, paths, results, offs, used):
        sl = slice(i0, i0 + m)
        if acc_f is not None:
            acc_f[sl, np.searchsorted(cu, path.cd)] += c.forces(res["Q"], path.cd)[:m]
        passages.append(FEPassage(time_s=inp.time_s, x_m=np.asarray(inp.x_m), contact_force_N=res["Q"],
                                  wheel_z_m=res["z"], rail_z_m=res["w"],
                                  reference_force_N=np.asarray(inp.contact_force_N),
                                  reference_wheel_dz_m=np.asarray(inp.wheel_dz_m), method="modal",
                                  substructure="calibrated", load="mbs",
                                  loads=c.load_matrix(st.n_dof, res["Q"]), structure=st))
    SP = _per_matrix(S, st.modal_projection)
    Pcu = st.modal_rows(cu)
    obs = {}
    if "u" in S:                                     # with the static correction
        SG = st.static_observed(cu, S["u"])
        H = SG - (SP["u"] / wn ** 2) @ Pcu.T
        obs["u"] = SP["u"] @ acc_q.T + H @ acc_f.T
    if "v" in S:
        obs["v"] = SP["v"] @ acc_v.T
    if "a" in S:
        # q'' = Phi^T f - 2 zeta w q' - w^2 q, observed: the load term through the
        # contact DOFs' mode shapes (no (n_t, n_modes) modal-load sum)
        acc_v *= -2 * zeta * wn
        acc_v -= wn ** 2 * acc_q
        obs["a"] = SP["a"] @ acc_v.T + (SP["a"] @ Pcu.T) @ acc_f.T
    return passages, obs


# --------------------------------------------------------------------------- synthetic MBS
def _beam_reference_omegas(track) -> dict:
    """Viscous-equivalent reference frequencies (rad/s) of the two-layer beam track:
    rail on pads sqrt(k_p / (m' d)), track on ballast sqrt(k_b k_p / (k_b + k_p) / (m' d + m_s))."""
    K, M = track.K.tocsr(), track.M.tocsr()
    w = track.rail_dofs[0, track.sleeper_node, 0]
    zs = track.sleeper_dofs[:, 0]
    kp = float(np.median(-np.asarray(K[w, zs]).ravel()))
    kb = float(np.median(np.asarray(K[zs, zs]).ravel())) - kp * track.rail_dofs.shape[0]
    d = float(np.mean(np.diff(track.sleeper_x_m)))
    mr = track.rail.mass_per_m_kg * d
    ms = float(np.median(M.diagonal()[zs])) / track.rail_dofs.shape[0]
    w_pad = np.sqrt(kp / mr)
    return {"rail": w_pad, "pad": w_pad, "ballast": np.sqrt(kb * kp / (kb + kp) / (mr + ms))}


def synthetic_mbs_tables(track, *, speed_mps: float, x_start_m: float, duration_s: float,
                         dt_s: float = 1e-4, static_load_N: float = 75e3,
                         wheel: WheelParams | None = None, irregularity=None, rail: int = 0,
                         lateral_force_N: float = 0.0):
    """MBS-like ``wheel_rail`` and ``wheelsets`` tables of one wheel on the two-layer track.

    The same wheel model as the FE passage (mass under the primary suspension to a bogie
    held at constant height, Hertz contact, Newmark average acceleration, one implicit
    Hertz solve per step) on the discretely supported Timoshenko track of
    :mod:`pipeline.track.dynamics` (the MBS stage's flexible track), with its hysteretic
    damping replaced by the viscous equivalent at the rail-on-pad / track resonances.
    Both wheels of the wheelset see the same rail (symmetric).

    Parameters
    ----------
    track : pipeline.track.dynamics.TrackModel
    speed_mps, x_start_m, duration_s, dt_s : float
    static_load_N : float
        Static wheel load Q0, N.
    wheel : WheelParams, optional
    irregularity : callable x_m -> m, optional
    rail : int
    lateral_force_N : float
        Constant lateral force on the rail, only reported (Y_N = -lateral_force_N, the force
        on the wheel); the beam's lateral bending does not couple to Q.

    Returns
    -------
    wheel_rail, wheelsets : DataFrame
        Columns as the MBS stage (time_s, wheelset, side, contact, x_m, Q_N, Y_N,
        rail_dz_m: the rail's displacement under the wheel, up) and
        (time_s, wheelset, x_m, y_m, z_m, yaw_rad, roll_rad, vz_mps, primary_force_z_N).
    """
    for name, v in (("speed_mps", speed_mps), ("duration_s", duration_s), ("dt_s", dt_s),
                    ("static_load_N", static_load_N)):
        if not v > 0:
            raise ValueError(f"{name} must be > 0, got {v!r}")
    wp = wheel or WheelParams()
    t = dt_s * np.arange(int(round(duration_s / dt_s)) + 1)
    x = x_start_m + speed_mps * t
    idx, wts = track.load_vector_indices_weights(x, "vertical", rail)
    Fs0 = wp.mass_kg * GRAVITY_MPS2 - static_load_N
    z0 = np.zeros_like(t)
    inp = WheelInput(t, x, z0, np.full_like(t, Fs0), z0, z0, z0, np.full_like(t, lateral_force_N), wp)
    r = np.zeros_like(x) if irregularity is None else np.asarray(irregularity(x), dtype=float)
    st = LinearStructure(track.K, track.M, track.time_domain_damping(_beam_reference_omegas(track)))
    c = _Contact(idx, wts, None, inp.lateral_force_N, r)  # lateral bending is uncoupled from Q
    res = _run_newmark(st, c, inp, dt_s, None, False)
    z = res["z"] - res["z"][0]
    Fs = Fs0 - wp.primary_stiffness_N_per_m * z - wp.primary_damping_N_s_per_m * res["vz"]
    n = len(t)
    wheel_rail = pd.DataFrame({"time_s": np.tile(t, 2), "wheelset": 0, "side": np.repeat([0, 1], n),
                               "contact": 0, "x_m": np.tile(x, 2), "Q_N": np.tile(res["Q"], 2),
                               "Y_N": -lateral_force_N, "rail_dz_m": np.tile(res["w"], 2)})
    wheelsets = pd.DataFrame({"time_s": t, "wheelset": 0, "x_m": x, "y_m": 0.0, "z_m": res["z"],
                              "yaw_rad": 0.0, "roll_rad": 0.0, "vz_mps": res["vz"],
                              "primary_force_z_N": 2 * Fs})
    return wheel_rail, wheelsets
