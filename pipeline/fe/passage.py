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

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import scipy.sparse as sp

from pipeline.fe.stepping import hertz_solve as _hertz_solve
from pipeline.fe.stepping import modal_wheel_passage, wheel_constants
from pipeline.fe.structure import (SUBSTRUCTURES, LinearStructure, as_csr, contact_weights, named_nodes,
                                   rail_part, structure_of)
from pipeline.fe.wheel_input import GRAVITY_MPS2, WheelInput, WheelParams
from pipeline.track.dynamics import reference_omegas

__all__ = ["FEPassage", "simulate_fe_passage", "PassageJob", "superposed_modal_passages",
           "synthetic_mbs_tables", "LOADS", "METHODS", "SharedContact", "running_range"]

#: ``load`` of :func:`simulate_fe_passage`: the MBS-driven wheel, or a constant moving load.
LOADS = ("mbs", "static")
#: ``method`` of :func:`simulate_fe_passage`: modal superposition or direct Newmark.
METHODS = ("modal", "newmark")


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


@dataclass(frozen=True)
class SharedContact:
    """A wheel's contact shared between rail parts with prescribed load fractions.

    The wheel keeps one Hertz contact (one force Q per step); the rail-surface
    displacement it sees is ``sum_p share[n, p] w_p(x_n)`` and the force on each part
    ``share[n, p] Q_n`` (the same weights both ways, so the coupling stays
    work-consistent). A row summing to 1 puts the whole wheel load on the track (e.g.
    the stock/switch split of the MBS's two-point contact during the hand-over); a row
    summing to less lets the load enter or leave the track gradually (0: the wheel is off
    the track and the track's state runs on free).

    Attributes
    ----------
    rails : tuple of rail keys (0, 1 or "switch", :func:`pipeline.fe.structure.rail_part`)
    share : ndarray (n_t, len(rails))
        Load fraction on each part per step of the passage (>= 0, rows sum <= 1).
        Where a part's fraction is 0 the contact position is clamped into its running
        range (the part carries nothing there).
    compensate : bool
        Add to the rail-surface geometry ``Q0 (g_c - lam^2 g_ref - (1 - lam^2) g_hold)``
        (Q0 the static wheel load; lam the row sum of ``share``; g_c the static
        compliance of the shared contact, share-weighted w^T K^-1 w; g_ref that of the
        whole load on ``rails[0]`` at the same x; g_hold g_ref at the nearest step with
        the whole load on the track): at the static load the wheel's height is then
        what it would be on ``rails[0]``, and while the load enters or leaves the track
        it stays at that of the nearest full-load step (near the FE region's free rail
        ends the compliance rises 2-3 x: the wheel must not follow it). Moving the load
        between parts of different compliance, or onto / off the track, then neither
        drops nor lifts the wheel (the MBS wheel's motion, which the FE wheel follows
        through the suspension force, already holds the turnout's geometry).
    """

    rails: tuple
    share: np.ndarray
    compensate: bool = True

    def __post_init__(self):
        s = np.asarray(self.share, dtype=float)
        if s.ndim != 2 or s.shape[1] != len(self.rails) or len(self.rails) < 1:
            raise ValueError(f"SharedContact.share must be (n_t, {len(self.rails)}), got {s.shape}")
        if not np.all(np.isfinite(s)) or np.any(s < 0) or np.any(s.sum(axis=1) > 1 + 1e-12):
            raise ValueError("SharedContact.share must be finite, >= 0, with rows summing to <= 1")


def running_range(model, rail) -> tuple[float, float]:
    """The x range (m) a wheel may load on rail part ``rail``: its running-top node line,
    the switch rail's from ``running_x_min_m`` (:func:`pipeline.fe.structure.contact_weights`)."""
    part = rail_part(model, rail)
    xs = model.mesh.nodes_m[named_nodes(model, part.running_top), 0]
    lo = float(xs.min()) if part.running_x_min_m is None else max(float(xs.min()), float(part.running_x_min_m))
    return lo, float(xs.max())


def _contact_of(model, inp: WheelInput, rail, irregularity, lateral: bool, use_lateral_position: bool) -> _Contact:
    """The moving contact of a wheel on one rail part, or shared between parts
    (:class:`SharedContact`; its geometry compensation is added by :func:`_compensated`)."""
    x = np.asarray(inp.x_m)
    y = inp.y_m if use_lateral_position else None
    r = np.zeros_like(x) if irregularity is None else np.asarray(irregularity(x), dtype=float)
    Y = np.asarray(inp.lateral_force_N) if lateral else np.zeros_like(x)
    if not isinstance(rail, SharedContact):
        nodes, weights = contact_weights(model, x, rail, y)
        return _Contact(3 * nodes + 2, weights, 3 * nodes + 1 if np.any(Y != 0) else None, Y, r)
    share = np.asarray(rail.share, dtype=float)
    if share.shape[0] != x.size:
        raise ValueError(f"SharedContact.share has {share.shape[0]} steps, the wheel input {x.size}")
    nodes, weights = [], []
    for p, key in enumerate(rail.rails):
        lo, hi = running_range(model, key)
        xp = np.clip(x, lo, hi)
        if np.any((share[:, p] > 0) & (xp != x)):
            raise ValueError(f"SharedContact: load on rail part {key!r} outside its running range "
                             f"[{lo:.4g}, {hi:.4g}] m")
        n_p, w_p = contact_weights(model, xp, key, y)
        nodes.append(n_p)
        weights.append(w_p * share[:, p:p + 1])
    nodes, weights = np.hstack(nodes), np.hstack(weights)
    return _Contact(3 * nodes + 2, weights, 3 * nodes + 1 if np.any(Y != 0) else None, Y, r)


def _reference(model, inp: WheelInput, rail):
    """(vertical DOFs, weights) of the whole load on ``rail.rails[0]`` at the wheel's x
    (the reference of the compensation), or None without compensation."""
    if not isinstance(rail, SharedContact) or not rail.compensate:
        return None
    x = np.clip(np.asarray(inp.x_m), *running_range(model, rail.rails[0]))
    n_ref, w_ref = contact_weights(model, x, rail.rails[0])
    return 3 * n_ref + 2, w_ref


def _compensated(model, st: LinearStructure, c: _Contact, inp: WheelInput, rail, ref=None) -> _Contact:
    """``c`` with the geometry compensation of a :class:`SharedContact` (its docstring);
    ``ref``: :func:`_reference`'s result if already computed."""
    ref = _reference(model, inp, rail) if ref is None else ref
    if ref is None:
        return c
    z_ref, w_ref = ref
    cd = np.unique(np.concatenate([c.zdofs.reshape(-1), z_ref.reshape(-1)]))
    _local(st, cd)
    G = st.static_block(cd, cd)
    lz, lr = np.searchsorted(cd, c.zdofs), np.searchsorted(cd, z_ref)
    g_c = np.einsum("ti,tij,tj->t", c.w, G[lz[:, :, None], lz[:, None, :]], c.w)
    g_ref = np.einsum("ti,tij,tj->t", w_ref, G[lr[:, :, None], lr[:, None, :]], w_ref)
    lam = np.asarray(rail.share, dtype=float).sum(axis=1)
    full = np.flatnonzero(lam >= 1.0 - 1e-9)
    if full.size == 0:
        full = np.array([int(np.argmax(lam))])
    g_hold = np.interp(np.arange(lam.size), full, g_ref[full])
    comp = g_c - lam ** 2 * g_ref - (1.0 - lam ** 2) * g_hold
    return dataclasses.replace(c, r=c.r + _static_load(inp) * comp)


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
    rail : 0, 1, "switch" or SharedContact
        Rail body under the wheel (:func:`pipeline.fe.structure.rail_part`): rail 0 (+y), rail 1 (-y), or the
        planed switch rail of the switch panel (``model.switch_rail``; its running
        surface ``switch_rail_running_top`` from ``running_x_min_m``, where its head is
        >= 50.3 mm wide; ``x_m`` of the input must lie in that range, else ValueError). With
        ``substructure="rigid"`` only this rail's seats are fixed (the slide chairs for
        the switch rail). A :class:`SharedContact` spreads the contact over several parts
        with prescribed load fractions per step (its ``rails[0]`` is the rail of
        ``substructure="rigid"``).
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
    c = _contact_of(model, inp, rail, irregularity, lateral, use_lateral_position)
    rail_key = rail.rails[0] if isinstance(rail, SharedContact) else rail
    st = structure if structure is not None else structure_of(model, substructure, rail_key, f_max_hz, n_modes)
    c = _compensated(model, st, c, inp, rail)
    S = _observers(observe)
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
        return {k: as_csr(A) for k, A in observe.items() if A is not None}
    A = as_csr(observe)
    return {"u": A, "v": A, "a": A}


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
        c = _contact_of(model, inp, job.rail, job.irregularity, lateral, use_lateral_position)
        prepared.append((job, inp, c))
    if not prepared:
        return [], {k: np.zeros((A.shape[0], n_t)) for k, A in S.items()}
    refs = [_reference(model, inp, job.rail) for job, inp, _ in prepared]
    cu = np.unique(np.concatenate([c.dofs() for _, _, c in prepared]
                                  + [r[0].reshape(-1) for r in refs if r is not None]))
    _local(st, cu)
    # the union's static columns first (one blocked solve): every wheel's set (and the
    # compensation's reference set) is cut from it
    st.static_block(cu, cu[:1])
    prepared = [(job, inp, _compensated(model, st, c, inp, job.rail, ref))
                for (job, inp, c), ref in zip(prepared, refs)]
    cu = np.unique(np.concatenate([c.dofs() for _, _, c in prepared]))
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
def synthetic_mbs_tables(track, *, speed_mps: float, x_start_m: float, duration_s: float,
                         dt_s: float = 1e-4, static_load_N: float = 75e3,
                         wheel: WheelParams | None = None, irregularity=None, rail: int = 0,
                         lateral_force_N: float = 0.0):
    """MBS-like ``wheel_rail`` and ``wheelsets`` tables of one wheel on the two-layer track.

    The same wheel model as the FE passage (mass under the primary suspension to a bogie
    held at constant height, Hertz contact, Newmark average acceleration, one implicit
    Hertz solve per step) on the discretely supported Timoshenko track of
    :mod:`pipeline.track.dynamics` (the MBS stage's flexible track), with its hysteretic
    damping replaced by the viscous equivalent at the rail-on-pad / track resonances
    (:func:`pipeline.track.dynamics.reference_omegas`, as the exudyn track).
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
    st = LinearStructure(track.K, track.M, track.time_domain_damping(reference_omegas(track)))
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
