"""The flexible two-layer track in exudyn, coupled to the wheelsets by the contact law.

One ``NodeGenericODE2`` carries every track coordinate (both rails' beam DOFs and the
sleepers, :mod:`pipeline.track.dynamics` layout); ONE ``ObjectGenericODE2`` spans the
wheelset nodes and that node. Its mass, stiffness and damping are the track's sparse
M, K and C + H/omega_ref (exudyn sparse ``MatrixContainer``; zero rows for the
wheelset coordinates, whose inertia belongs to their rigid bodies), so exudyn's C++
handles the whole linear track. Python only adds the wheel-rail forces:

* force user function: ONE call of the contact law for all wheelsets; the rail
  displacement under each wheel is gathered with the beam's shape functions
  (``load_vector_indices_weights``, 4 DOFs per direction, wheel and rail part) and the
  opposite contact forces are scattered with the same weights (work-equivalent nodal
  loads). A wheel has two rail parts: part 0 its rail (the stock rail in a switch
  panel), part 1 the switch rail where the track has it as its own beam
  (`pipeline.track.dynamics.SwitchRailBeam`) and the wheel is on it, else its rail
  again; each contact loads the beam of its part (the law's rail forces per part).
* Jacobian user function: sparse triplets. Each wheelset's forces depend on its own
  6 coordinates and velocities and on 8 rail inputs (vertical and lateral rail
  displacement under its 2 wheels, per part); all these derivatives come from ONE
  batched call of the law on central-difference perturbed states (41 per wheelset; a
  wheel without its own switch-rail beam has its parts perturbed together, as one
  rail). The coupling to the track is the chain rule through the shape-function
  weights h: blocks ws x ws (6 x 6), ws x rail (6 x 32), rail x ws (32 x 6) and rail x
  rail (32 x 32) per wheelset -- independent of the track's size (a dense Jacobian of
  the object would have (24 + n_track)^2 entries).

The damping is the track's declared viscous dashpots (`pipeline.track.model`: no loss
factor, so `TrackModel.time_domain_damping` returns C whatever omega_ref): the track the
vehicle runs on is the model of the reference receptance (tests/track/test_rolland_reference.py).

These numpy user functions are the reference; the passage replaces them on the same
object by the compiled law and coupling
(:class:`pipeline.mbs.wheel_rail_compiled.CompiledTrackCoupling`, same forces and
Jacobian).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import exudyn as exu
import exudyn.utilities as eu
import numpy as np
import scipy.sparse as sp

from pipeline.mbs.vehicle_model import (WHEELSET_REF_ANGLES, VehicleModel, WheelsetState,
                                        rotxyz_g)
from pipeline.track.dynamics import BENDING_DOFS, TrackModel, beam_shape_functions, reference_omegas

__all__ = ["TrackCoupling", "attach_flexible_track", "solve_static_sparse", "NoWheelRailForces"]

#: batch layout per wheelset: base, +-h_q e_k (12), +-h_v e_k (12), +-h_r (16: 8 rail inputs)
_NB = 1 + 12 + 12 + 16


class NoWheelRailForces:
    """A WheelRailForces returning zero (the vehicle's own coupling then only holds the
    bump stops; the wheel-rail forces live in `TrackCoupling`). Flagged ``is_null`` so
    the vehicle's coupling skips it entirely."""

    is_null = True

    def __call__(self, state: WheelsetState):
        z = np.zeros((state.n, 3))
        return z, z.copy()


@dataclass
class _Gather:
    """Shape-function gather/scatter of the current contact positions."""

    idx: np.ndarray     # (n_ws, 2 wheels, 2 parts, 2 dirs, 4) track-local DOF indices
    wts: np.ndarray     # (n_ws, 2, 2, 2, 4) weights, lateral ones times the direction sign
    own: np.ndarray     # (n_ws, 2 wheels) bool: part 1 is the switch rail's own beam


class TrackCoupling:
    """Force and sparse-Jacobian user functions of the vehicle-track coupling object.

    Parameters
    ----------
    model : VehicleModel
        Built with a zero wheel-rail law (`NoWheelRailForces`).
    track : TrackModel
    law : WheelRailContact
        The contact law (``evaluate(state, rail_z, rail_y)``).
    fd_step_m, fd_step_mps, fd_step_rail_m : float
        Central-difference steps for coordinates, velocities and rail displacements.
    """

    def __init__(self, model: VehicleModel, track: TrackModel, law, fd_step_m: float = 1e-7,
                 fd_step_mps: float = 1e-5, fd_step_rail_m: float = 1e-8):
        self.model, self.track, self.law = model, track, law
        self.vc = model.coupling
        self.nw = self.vc.nw
        self.n_ws = 6 * self.nw
        self.n_track = track.n_dof
        self.n = self.n_ws + self.n_track
        self.h_q, self.h_v, self.h_r = fd_step_m, fd_step_mps, fd_step_rail_m
        self.rail_of_wheel = law.rail_of_wheel()
        self.direction = law.route.direction
        self.x_range = (track.node_x_m[0], track.node_x_m[-1])
        self.force_calls = self.jacobian_calls = self.law_calls = 0
        self.time_force_s = self.time_jacobian_s = self.time_law_s = self.time_track_s = 0.0
        self.object_number = None
        self.track_node = None
        self._gt = None
        sw = track.switch_rail
        if sw is not None:
            switch_rail = law.tables.switch_side * self.direction
            wheel = 0 if switch_rail == 1 else 1      # the wheel on the law's switch side
            if self.rail_of_wheel[wheel] != sw.rail:
                raise ValueError(f"track: its switch rail beam stands beside rail {sw.rail}, the "
                                 f"law's switch side is rail {self.rail_of_wheel[wheel]}")

    # ---------------------------------------------------------------- kinematics
    def _gather_tables(self):
        """Per rail and direction: element DOF table (2, 2, n_el, 4) and shear parameter
        (2 directions, n_el), the data `load_vector_indices_weights` uses, gathered once."""
        tr = self.track
        nr = tr.rail_dofs.shape[0]
        dofs = np.empty((nr, 2, tr.node_x_m.size - 1, 4), np.int64)
        for r in range(nr):
            d = tr.rail_dofs[r]
            for k, (i0, i1) in enumerate((BENDING_DOFS["vertical"], BENDING_DOFS["lateral"])):
                dofs[r, k] = np.stack([d[:-1, i0], d[:-1, i1], d[1:, i0], d[1:, i1]], axis=1)
        phi = np.stack([np.broadcast_to(tr.shear_parameter[k], (tr.node_x_m.size - 1,))
                        for k in ("vertical", "lateral")])
        return dofs, phi

    def switch_tables(self):
        """The switch rail's own beam as the gather reads it: (rail, node x (n_sw,),
        element DOFs (2 dirs, n_sw - 1, 4), shear parameter (2 dirs, n_sw - 1)), or None
        without one."""
        sw = self.track.switch_rail
        if sw is None:
            return None
        dofs = np.stack([np.stack([sw.dofs[:-1, i0], sw.dofs[:-1, i1], sw.dofs[1:, i0],
                                   sw.dofs[1:, i1]], axis=1)
                         for i0, i1 in (BENDING_DOFS["vertical"], BENDING_DOFS["lateral"])])
        phi = np.stack([np.broadcast_to(sw.shear_parameter[k], (sw.node.size - 1,))
                        for k in ("vertical", "lateral")])
        return int(sw.rail), self.track.node_x_m[sw.node], dofs, phi

    @staticmethod
    def _element_weights(x, xn, phi, direction):
        """Element under x (clipped to the nodes xn) and its weights (n, 2 dirs, 4)."""
        x = np.clip(x, xn[0], xn[-1])
        e = np.clip(np.searchsorted(xn, x, side="right") - 1, 0, xn.size - 2)
        L = xn[e + 1] - xn[e]
        xi = np.clip((x - xn[e]) / L, 0.0, 1.0)[:, None]                  # (n, 1)
        w = beam_shape_functions(xi, L[:, None], phi[:, e].T)            # (n, 2 dirs, 4)
        w[:, 1] *= direction                                              # lateral: vehicle left
        return e, w

    def gather(self, s_m: np.ndarray) -> _Gather:
        """Track DOF indices and weights (n, 2 wheels, 2 parts, 2 directions [z, y], 4) at s.

        The work-equivalent Timoshenko shape functions of the element under each wheel
        (the same as `pipeline.track.dynamics.load_vector_indices_weights`, checked in
        tests), vectorised over all wheels and both directions in one pass: part 0 on the
        wheel's rail, part 1 on the switch rail's own beam where the wheel's rail has one
        and s lies on it, else part 0's.
        """
        if self._gt is None:
            self._gt = (self._gather_tables(), self.switch_tables())
        (dofs, phi), sw = self._gt
        s_m = np.asarray(s_m, float)
        e, w = self._element_weights(s_m, self.track.node_x_m, phi, self.direction)
        idx = dofs[self.rail_of_wheel[None, :], :, e[:, None]]            # (n, 2 wheels, 2, 4)
        wts = np.repeat(w[:, None], 2, axis=1)
        idx = np.repeat(idx[:, :, None], 2, axis=2)                       # (n, 2, 2 parts, 2, 4)
        wts = np.repeat(wts[:, :, None], 2, axis=2)
        own = np.zeros((s_m.size, 2), bool)
        if sw is not None:
            rail, xs, sdofs, sphi = sw
            on = (s_m >= xs[0]) & (s_m <= xs[-1])
            own = on[:, None] & (self.rail_of_wheel[None, :] == rail)
            if own.any():
                es, ws = self._element_weights(s_m, xs, sphi, self.direction)
                i, wh = np.nonzero(own)
                idx[i, wh, 1] = sdofs[:, es[i]].transpose(1, 0, 2)
                wts[i, wh, 1] = ws[i]
        return _Gather(idx, wts, own)

    def rail_inputs(self, g: _Gather, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rail vertical (up) and lateral (vehicle-left) displacement under each wheel and
        rail part (n, 2 wheels, 2 parts), m."""
        r = np.sum(g.wts * u[g.idx], axis=-1)
        return r[..., 0], r[..., 1]

    def _states(self, t, q, v):
        return self.vc.wheelset_state(t, q, v)

    def _law(self, state, rz, ry):
        """The law's forces with rail inputs per part (n, 2, 2); a law that gives its rail
        forces per wheel only (n, 2: it has no rail parts) puts them on part 0."""
        t0 = time.perf_counter()
        f, m, rfz, rfy, s = self.law.evaluate(state, rz, ry)[:5]
        if np.ndim(rfz) == 2:
            rfz = np.stack([rfz, np.zeros_like(rfz)], axis=-1)
            rfy = np.stack([rfy, np.zeros_like(rfy)], axis=-1)
        self.time_law_s += time.perf_counter() - t0
        self.law_calls += 1
        return f, m, rfz, rfy, s

    def _generalized(self, q, force, moment):
        """[F, G^T M] per wheelset (m, 6)."""
        G = rotxyz_g(WHEELSET_REF_ANGLES + q[:, 3:6])
        return np.concatenate([force, np.einsum("nji,nj->ni", G, moment)], axis=1)

    # ---------------------------------------------------------------- user functions
    def force(self, mbs, t, itemNumber, q, q_t):
        """Generalized contact forces on wheelset and track coordinates (RHS)."""
        t0 = time.perf_counter()
        q = np.asarray(q)
        q_t = np.asarray(q_t)
        qw = q[: self.n_ws].reshape(-1, 6)
        vw = q_t[: self.n_ws].reshape(-1, 6)
        u = q[self.n_ws:]
        st = self._states(t, qw, vw)
        s = self.law.route.locate(st.position_m)[0]
        g = self.gather(s)
        rz, ry = self.rail_inputs(g, u)
        f, m, rfz, rfy, _ = self._law(st, rz, ry)
        out = np.zeros(self.n)
        out[: self.n_ws] = self._generalized(qw, f, m).ravel()
        t1 = time.perf_counter()
        rf = np.stack([rfz, rfy], axis=-1)[..., None] * g.wts          # (n, 2, 2, 2, 4)
        out[self.n_ws:] = np.bincount(g.idx.ravel(), rf.ravel(), minlength=self.n_track)
        self.time_track_s += time.perf_counter() - t1
        self.force_calls += 1
        self.time_force_s += time.perf_counter() - t0
        return out

    def jacobian(self, mbs, t, itemNumber, q, q_t, fODE2, fODE2_t):
        """Sparse -(fODE2 df/dq + fODE2_t df/dq_t) of the contact forces (triplets)."""
        t0 = time.perf_counter()
        q = np.asarray(q)
        q_t = np.asarray(q_t)
        nw = self.nw
        qw = q[: self.n_ws].reshape(-1, 6)
        vw = q_t[: self.n_ws].reshape(-1, 6)
        u = q[self.n_ws:]
        st0 = self._states(t, qw, vw)
        g = self.gather(self.law.route.locate(st0.position_m)[0])
        rz0, ry0 = self.rail_inputs(g, u)
        r0 = np.stack([rz0, ry0], axis=-1).reshape(nw, 8)     # [4 wheel + 2 part + k]
        # rail-input perturbations per wheelset (8 x 8): a wheel whose part 1 is its rail
        # moves both parts with part 0's input, and has no part-1 input of its own
        E = np.repeat(np.eye(8)[None], nw, axis=0)
        for wh in range(2):
            one = ~g.own[:, wh]
            for k in range(2):
                i0, i1 = 4 * wh + k, 4 * wh + 2 + k
                E[one, i0, i1] = 1.0
                E[one, i1, i1] = 0.0
        eye6 = np.eye(6)
        qb = np.repeat(qw[None], _NB, axis=0)       # (NB, nw, 6): wheelset index minor
        vb = np.repeat(vw[None], _NB, axis=0)
        rb = np.repeat(r0[None], _NB, axis=0)
        qb[1:7] += self.h_q * eye6[:, None, :]
        qb[7:13] -= self.h_q * eye6[:, None, :]
        vb[13:19] += self.h_v * eye6[:, None, :]
        vb[19:25] -= self.h_v * eye6[:, None, :]
        rb[25:33] += self.h_r * E.transpose(1, 0, 2)
        rb[33:41] -= self.h_r * E.transpose(1, 0, 2)
        qf, vf = qb.reshape(-1, 6), vb.reshape(-1, 6)
        rf_in = rb.reshape(-1, 2, 2, 2)
        st = self._states(t, qf, vf)
        f, m, rfz, rfy, _ = self._law(st, rf_in[..., 0], rf_in[..., 1])
        gen = self._generalized(qf, f, m).reshape(_NB, nw, 6)
        rail = np.stack([rfz, rfy], axis=-1).reshape(_NB, nw, 8)
        out = np.concatenate([gen, rail], axis=2)                           # (NB, nw, 14)
        dq = (out[1:7] - out[7:13]) / (2 * self.h_q)                        # (6 k, nw, 14 i)
        dv = (out[13:19] - out[19:25]) / (2 * self.h_v)
        dr = (out[25:33] - out[33:41]) / (2 * self.h_r)                     # (8 k, nw, 14 i)
        # d output_i / d input_k, scaled: D[w, i, k]
        Dx = -(fODE2 * dq + fODE2_t * dv).transpose(1, 2, 0)               # (nw, 14, 6)
        Dr = -fODE2 * dr.transpose(1, 2, 0)                                # (nw, 14, 8)
        # global index and weights of each of the 14 outputs / 6+8 inputs
        ws_idx = (6 * np.arange(nw))[:, None] + np.arange(6)[None, :]       # (nw, 6)
        hidx = self.n_ws + g.idx.reshape(nw, 8, 4)                          # (nw, 8 rail io, 4)
        hw = g.wts.reshape(nw, 8, 4)
        rows, cols, vals = [], [], []

        def add(r, c, v):
            rows.append(np.broadcast_to(r, v.shape).ravel())
            cols.append(np.broadcast_to(c, v.shape).ravel())
            vals.append(v.ravel())

        add(ws_idx[:, :, None], ws_idx[:, None, :], Dx[:, :6, :])                      # ws-ws
        add(ws_idx[:, :, None, None], hidx[:, None, :, :],
            Dr[:, :6, :, None] * hw[:, None, :, :])                                    # ws-rail
        add(hidx[:, :, :, None], ws_idx[:, None, None, :],
            hw[:, :, :, None] * Dx[:, 6:, None, :])                                    # rail-ws
        add(hidx[:, :, :, None, None], hidx[:, None, None, :, :],
            hw[:, :, :, None, None] * Dr[:, 6:, None, :, None] * hw[:, None, None, :, :])
        r, c, v = (np.concatenate(a) for a in (rows, cols, vals))
        keep = v != 0.0
        trip = np.stack([r[keep], c[keep], v[keep]], axis=1).astype(float)
        mc = exu.MatrixContainer()
        mc.SetWithSparseMatrix(trip, self.n, self.n)
        self.jacobian_calls += 1
        self.time_jacobian_s += time.perf_counter() - t0
        return mc

    # ---------------------------------------------------------------- diagnostics
    def contact_state(self, t, q, q_t):
        """Wheelset coordinates and velocities (nw, 6) and the rail inputs rz, ry (nw, 2
        wheels, 2 parts; m) from the object's coordinates (for output)."""
        q = np.asarray(q)
        q_t = np.asarray(q_t)
        qw = q[: self.n_ws].reshape(-1, 6)
        vw = q_t[: self.n_ws].reshape(-1, 6)
        st = self._states(t, qw, vw)
        g = self.gather(self.law.route.locate(st.position_m)[0])
        rz, ry = self.rail_inputs(g, q[self.n_ws:])
        return qw, vw, rz, ry


def _embed(matrix: sp.spmatrix, n_pre: int) -> sp.csr_matrix:
    """Block diag(0_{n_pre}, matrix) as CSR."""
    return sp.block_diag([sp.csr_matrix((n_pre, n_pre)), matrix], format="csr")


def _container(matrix: sp.csr_matrix):
    mc = exu.MatrixContainer()
    m = matrix.tocoo()
    keep = m.data != 0
    trip = np.stack([m.row[keep], m.col[keep], m.data[keep]], axis=1).astype(float)
    mc.SetWithSparseMatrix(trip, matrix.shape[0], matrix.shape[1])
    return mc


def attach_flexible_track(model: VehicleModel, track: TrackModel, law,
                          omega_ref_rad_per_s=None, **kwargs) -> TrackCoupling:
    """Add the flexible track and the wheel-rail coupling object to a vehicle model.

    Parameters
    ----------
    model : VehicleModel
        Built with `NoWheelRailForces` (assembled); it is re-assembled here.
    track : TrackModel
        E.g. ``pipeline.track.model.route_track_model(...)``; its x is the route's s.
    law : WheelRailContact
    omega_ref_rad_per_s : float or dict, optional
        Reference frequency of the viscous equivalent of H (default
        `pipeline.track.dynamics.reference_omegas`).
    **kwargs
        Finite-difference steps of `TrackCoupling`.

    Returns
    -------
    TrackCoupling
        With ``object_number`` and ``track_node`` set.
    """
    if not isinstance(track, TrackModel):
        raise ValueError(f"track: expected a TrackModel, got {type(track).__name__}")
    coupling = TrackCoupling(model, track, law, **kwargs)
    omega = reference_omegas(track) if omega_ref_rad_per_s is None else omega_ref_rad_per_s
    C = track.time_domain_damping(omega)
    mbs = model.mbs
    nt = track.n_dof
    node = mbs.AddNode(eu.NodeGenericODE2(referenceCoordinates=[0.0] * nt,
                                          initialCoordinates=[0.0] * nt,
                                          initialCoordinates_t=[0.0] * nt,
                                          numberOfODE2Coordinates=nt))
    ws_nodes = [model.nodes[k] for k in model.wheelset_names()]
    n_pre = 6 * len(ws_nodes)
    obj = mbs.AddObject(eu.ObjectGenericODE2(
        nodeNumbers=ws_nodes + [node],
        massMatrix=_container(_embed(track.M, n_pre)),
        stiffnessMatrix=_container(_embed(track.K, n_pre)),
        dampingMatrix=_container(_embed(C, n_pre)),
        forceUserFunction=coupling.force, jacobianUserFunction=coupling.jacobian))
    mbs.Assemble()
    coupling.object_number, coupling.track_node = obj, node
    coupling.track_ode2_index = int(mbs.GetNodeODE2Index(node))
    return coupling


def solve_static_sparse(model: VehicleModel) -> float:
    """`VehicleModel.solve_static` with exudyn's sparse linear solver (for the track).

    Holds the wheelsets' longitudinal, lateral, yaw and spin coordinates with the
    model's stabiliser springs during the solve; returns the largest stabiliser load
    (N or N m), ~0 when the loads have no such components. The equilibrium becomes the
    initial state. Newton goals 1e-10 relative and 1e-4 N absolute, looser than the
    rigid-track vehicle's 1e-12 / 1e-6 N.
    """
    return model.solve_static(sparse=True, relative_tolerance=1e-10, absolute_tolerance=1e-4)
