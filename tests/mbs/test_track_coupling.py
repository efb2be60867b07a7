"""Verification of the flexible-track coupling (pipeline.mbs.track_coupling) with the
production wheel-rail law on a straight plain-line two-layer track.

Each test names its independent reference and tolerance.
"""
from dataclasses import dataclass

import numpy as np
import pytest
import scipy.sparse.linalg as spla

exu = pytest.importorskip("exudyn")

from pipeline.config import load_config  # noqa: E402
from pipeline.contact.profiles import s1002  # noqa: E402
from pipeline.mbs.track_coupling import (NoWheelRailForces, attach_flexible_track,  # noqa: E402
                                         solve_static_sparse)
from pipeline.mbs.vehicle_model import build_free_wheelset, build_vehicle_model  # noqa: E402
from pipeline.mbs.wheel_rail import WheelRailContact, build_contact_tables, straight_route  # noqa: E402
from pipeline.track.model import plain_track_model  # noqa: E402
from pipeline.vehicle import manchester_passenger  # noqa: E402

G_MPS2 = 9.81


@pytest.fixture(scope="module")
def tables():
    return build_contact_tables(s1002(), n_y=121)


@pytest.fixture(scope="module")
def track():
    return plain_track_model(load_config(), n_sleepers=81, n_rails=2)


def _object_state(model, tc, config=None):
    sd = model.mbs.systemData
    ltg = np.asarray(sd.GetObjectLTGODE2(tc.object_number))
    cfg = exu.ConfigurationType.Initial if config is None else config
    return sd.GetODE2Coordinates(cfg)[ltg], sd.GetODE2Coordinates_t(cfg)[ltg]


@pytest.fixture(scope="module")
def static_vehicle(tables, track):
    veh = manchester_passenger()
    law = WheelRailContact(tables, straight_route(200.0, 0.0))
    model = build_vehicle_model(veh, NoWheelRailForces(), speed_mps=20.0)
    tc = attach_flexible_track(model, track, law)
    stab = solve_static_sparse(model)
    return veh, law, model, tc, stab


def test_static_equilibrium_on_flexible_track(static_vehicle):
    """Reference: vertical equilibrium of the whole vehicle: sum of the vertical wheel
    loads = (m_c + 2 m_b + 4 m_w) g within 0.1 %; symmetry of a level straight track
    with a centred symmetric vehicle: each wheel W/8 within 1 %. Also Newton's third law
    through the shape functions: the nodal loads on the track sum to -sum Q (1e-9)."""
    veh, law, model, tc, stab = static_vehicle
    q, v = _object_state(model, tc)
    qw, _, rz, ry = tc.contact_state(0.0, q, 0 * v)
    st = tc._states(0.0, qw, 0 * qw)
    Q = law.evaluate(st, rz, ry, details=True)[5]["Q_N"].sum(axis=2)
    W = veh.total_mass_kg * G_MPS2
    assert abs(Q.sum() / W - 1) < 1e-3, Q.sum() / W - 1
    assert np.max(np.abs(Q / (W / 8) - 1)) < 1e-2
    f = tc.force(None, 0.0, 0, q, 0 * v)
    rail_w = tc.track.rail_dofs[:, :, 0].ravel()
    assert abs(f[tc.n_ws:][rail_w].sum() + Q.sum()) < 1e-9 * W
    # the rail under the wheels deflects by the load over the track's static stiffness
    assert np.all(rz < -1e-4) and np.all(rz > -2e-3)
    assert stab < 5.0       # stabilisers (x, y, yaw, spin) carry next to nothing (N)


def test_jacobian_matches_finite_differences(static_vehicle):
    """Reference: central differences of the force user function itself (h = 1e-7 m for
    wheelset, 1e-8 m for track coordinates); the sparse Jacobian agrees to 1e-5 relative in
    each tested column: wheelset lateral/vertical/roll/yaw and rail DOFs under a wheel."""
    veh, law, model, tc, _ = static_vehicle
    q, v = _object_state(model, tc)
    q = q.copy()
    q[1] += 2e-3                                 # wheelset 0 off-centre: flange-side geometry
    J = np.asarray(tc.jacobian(None, 0.0, 0, q, v, 1.0, 0.0).Convert2DenseMatrix())
    st = tc._states(0.0, q[:tc.n_ws].reshape(-1, 6), v[:tc.n_ws].reshape(-1, 6))
    g = tc.gather(law.route.locate(st.position_m)[0])
    cols = [1, 2, 3, 4, tc.n_ws + g.idx[0, 0, 0, 0, 0], tc.n_ws + g.idx[0, 0, 0, 1, 0],
            tc.n_ws + g.idx[0, 1, 0, 0, 2]]
    for j in cols:
        h = 1e-7 if j < tc.n_ws else 1e-8
        e = np.zeros_like(q)
        e[j] = h
        fd = -(tc.force(None, 0, 0, q + e, v) - tc.force(None, 0, 0, q - e, v)) / (2 * h)
        assert np.abs(J[:, j] - fd).max() < 1e-5 * np.abs(fd).max(), j
    # sparse: a few hundred non-zeros, not (24 + n_track)^2
    assert np.count_nonzero(J) < 3000


@dataclass
class _MovingLoad:
    """Constant vertical force P on the rails under a wheelset (both wheels P/2), no
    force on the wheelset: a moving constant load for the track (test double of the
    law's `evaluate` interface)."""

    route: object
    P_N: float

    def rail_of_wheel(self):
        return np.array([0, 1])

    def evaluate(self, state, rail_z_m=None, rail_y_m=None, details=False):
        n = state.n
        s = self.route.locate(state.position_m)[0]
        z = np.zeros((n, 3))
        return z, z.copy(), np.full((n, 2), -self.P_N / 2), np.zeros((n, 2)), s


def test_moving_load_quasi_static(track):
    """Reference: the track model's own static solve K u = f (scipy spsolve, load vector
    from the same shape functions) for the load at its current position. A 100 kN load
    moving at 2 m/s (0.5 % of the track's critical speed, so (v/c)^2 ~ 3e-5) deflects the
    rail under it as the static solution within 2 % (after 2 m of travel, mid-bay)."""
    P = 1e5
    route = straight_route(200.0, -1.0)
    law = _MovingLoad(route, P)
    wheelset = manchester_passenger().wheelset
    model = build_free_wheelset(wheelset, 0.46, NoWheelRailForces(), speed_mps=2.0, gravity_mps2=0.0)
    tc = attach_flexible_track(model, track, law)
    # start from the static deflection so no transient is excited
    f0 = tc.force(None, 0.0, 0, np.zeros(tc.n), np.zeros(tc.n))[tc.n_ws:]
    u0 = spla.spsolve(track.K.tocsc(), f0)
    sd = model.mbs.systemData
    ltg = np.asarray(sd.GetObjectLTGODE2(tc.object_number))
    q = sd.GetODE2Coordinates(exu.ConfigurationType.Initial)
    q[ltg[tc.n_ws:]] = u0
    sd.SetODE2Coordinates(q, exu.ConfigurationType.Initial)
    ss = model.simulation_settings(1.0, 5e-3)
    ss.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    model.mbs.SolveDynamic(ss, solverType=exu.DynamicSolverType.GeneralizedAlpha)
    qe = sd.GetODE2Coordinates(exu.ConfigurationType.Current)[ltg]
    x = float(law.route.locate(tc._states(1.0, qe[:6].reshape(1, 6),
                                          np.zeros((1, 6))).position_m)[0][0])
    assert x == pytest.approx(1.0, abs=1e-3)     # 2 m/s for 1 s from s = -1 m
    i, w = track.load_vector_indices_weights([x], "vertical", 0)
    f = np.zeros(track.n_dof)
    for r in (0, 1):
        ii, ww = track.load_vector_indices_weights([x], "vertical", r)
        np.add.at(f, ii[0], -P / 2 * ww[0])
    u_static = spla.spsolve(track.K.tocsc(), f)
    w_dyn = float(w[0] @ qe[tc.n_ws:][i[0]])
    w_static = float(w[0] @ u_static[i[0]])
    assert w_static < -1e-4
    assert abs(w_dyn / w_static - 1) < 0.02, (w_dyn, w_static)


def test_gather_matches_track_load_vector(static_vehicle, track):
    """Reference: pipeline.track.dynamics.load_vector_indices_weights (the track model's own
    work-equivalent Timoshenko shape functions) at the same positions, per wheel's rail and
    direction (lateral weights signed by the direction of travel); exact (1e-12)."""
    from pipeline.track.dynamics import load_vector_indices_weights
    _, _, _, tc, _ = static_vehicle
    s = np.array([-3.71, 0.0, 0.3, 12.345])
    g = tc.gather(s)
    for k, direction in enumerate(("vertical", "lateral")):
        for wheel in (0, 1):
            i, w = load_vector_indices_weights(track, s, direction, int(tc.rail_of_wheel[wheel]))
            sign = 1.0 if k == 0 else tc.direction
            for part in (0, 1):          # plain track: part 1 is the wheel's rail too
                assert np.array_equal(g.idx[:, wheel, part, k], i)
                assert np.allclose(g.wts[:, wheel, part, k], sign * w, rtol=0, atol=1e-12)
    assert not g.own.any()
