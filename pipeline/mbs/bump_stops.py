"""Lateral bump stops between carbody and bogies, compiled (numba).

exudyn has no connector for a tabulated clearance spring on the lateral displacement
of a carbody point relative to the bogie frame, so the bump stops stay in the vehicle's
coupling object (:class:`pipeline.mbs.vehicle_model._Coupling`); this is its
``_bump_terms`` (the numpy reference, compared in tests/mbs/test_wheel_rail_compiled.py)
as one compiled call: for each bogie j the displacement

    d_j = n_j . (x_c + R_c a_c,j - x_b,j - R_b,j a_b,j)        (n_j: bogie lateral axis)

of the carbody seat a_c,j relative to the bogie seat a_b,j, the restoring force
f_j = `BumpStopData.force`(d_j) along n_j, its generalised force f_j r_j with
r_j = dd_j/dq (translations +-n_j, rotations G^T (arm x n_j)), and the Gauss-Newton
stiffness k_j r_j r_j^T (k_j = `BumpStopData.stiffness`).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from pipeline.contact.compiled import interp1

__all__ = ["bump_stop_terms"]


@njit(cache=True, nogil=True)
def _rot_g(a0, a1, a2, R, G):
    """Rxyz rotation matrix R and G (omega = G dangles/dt) of Tait-Bryan angles
    (`pipeline.mbs.vehicle_model.rotxyz_matrix`, `rotxyz_g`)."""
    c0, c1, c2 = math.cos(a0), math.cos(a1), math.cos(a2)
    s0, s1, s2 = math.sin(a0), math.sin(a1), math.sin(a2)
    R[0, 0], R[0, 1], R[0, 2] = c1 * c2, -c1 * s2, s1
    R[1, 0], R[1, 1], R[1, 2] = s0 * s1 * c2 + c0 * s2, -s0 * s1 * s2 + c0 * c2, -s0 * c1
    R[2, 0], R[2, 1], R[2, 2] = -c0 * s1 * c2 + s0 * s2, c0 * s1 * s2 + s0 * c2, c0 * c1
    G[0, 0], G[0, 1], G[0, 2] = 1.0, 0.0, s1
    G[1, 0], G[1, 1], G[1, 2] = 0.0, c0, -s0 * c1
    G[2, 0], G[2, 1], G[2, 2] = 0.0, s0, c0 * c1


@njit(cache=True, nogil=True)
def _force(d, xs, fs, clearance):
    a = abs(d)
    n = xs.shape[0]
    if a <= clearance:
        f = 0.0
    elif a > xs[n - 1]:
        f = fs[n - 1] + (fs[n - 1] - fs[n - 2]) / (xs[n - 1] - xs[n - 2]) * (a - xs[n - 1])
    elif a < xs[0]:
        f = 0.0
    else:
        f = interp1(a, xs, fs)
    return -np.sign(d) * f


@njit(cache=True, nogil=True)
def _stiffness(d, xs, fs, clearance):
    a = abs(d)
    if a <= clearance:
        return 0.0
    n = xs.shape[0]
    i = np.searchsorted(xs, a, side="right") - 1
    i = min(max(i, 0), n - 2)
    return (fs[i + 1] - fs[i]) / (xs[i + 1] - xs[i])


@njit(cache=True, nogil=True)
def bump_stop_terms(qn, ref, carbody, bogies, arm_carbody, arm_bogie, xs, fs, clearance,
                    Q, K, with_stiffness, force_out):
    """Bump-stop generalised forces (and stiffness) of the vehicle coupling object.

    Parameters
    ----------
    qn, ref : (n_nodes, 6)
        Node displacement and reference coordinates (Rxyz), the coupling object's order.
    carbody : int
        Carbody's node slot; bogies (nb,) int64 the bogies' slots.
    arm_carbody, arm_bogie : (nb, 3)
        Seats in the carbody and bogie frames, m.
    xs, fs : (n,)
        `BumpStopData` curve (total displacement m, force N); clearance (m).
    Q : (6 n_nodes,)
        Out: generalised forces, N and N m (overwritten).
    K : (6 n_nodes, 6 n_nodes)
        Out if with_stiffness: k r r^T summed (overwritten).
    force_out : (nb,)
        Out: bump-stop force per bogie, N (on the carbody along the bogie lateral axis).
    """
    n = Q.shape[0]
    Q[:] = 0.0
    if with_stiffness:
        K[:, :] = 0.0
    Rc, Gc = np.empty((3, 3)), np.empty((3, 3))
    Rb, Gb = np.empty((3, 3)), np.empty((3, 3))
    rc, rb, nb, row = np.empty(3), np.empty(3), np.empty(3), np.empty(n)
    ic = carbody
    _rot_g(ref[ic, 3] + qn[ic, 3], ref[ic, 4] + qn[ic, 4], ref[ic, 5] + qn[ic, 5], Rc, Gc)
    for j in range(bogies.shape[0]):
        ib = bogies[j]
        _rot_g(ref[ib, 3] + qn[ib, 3], ref[ib, 4] + qn[ib, 4], ref[ib, 5] + qn[ib, 5], Rb, Gb)
        for a in range(3):
            rc[a] = (arm_carbody[j, 0] * Rc[a, 0] + arm_carbody[j, 1] * Rc[a, 1]) + arm_carbody[j, 2] * Rc[a, 2]
            rb[a] = (Rb[a, 0] * arm_bogie[j, 0] + Rb[a, 1] * arm_bogie[j, 1]) + Rb[a, 2] * arm_bogie[j, 2]
            nb[a] = Rb[a, 1]
        d = 0.0
        for a in range(3):
            gap = (((ref[ic, a] + qn[ic, a]) + rc[a]) - (ref[ib, a] + qn[ib, a])) - rb[a]
            d += nb[a] * gap
        f = _force(d, xs, fs, clearance)
        k = _stiffness(d, xs, fs, clearance)
        force_out[j] = f
        row[:] = 0.0
        cc = np.array([rc[1] * nb[2] - rc[2] * nb[1], rc[2] * nb[0] - rc[0] * nb[2],
                       rc[0] * nb[1] - rc[1] * nb[0]])
        cb = np.array([rb[1] * nb[2] - rb[2] * nb[1], rb[2] * nb[0] - rb[0] * nb[2],
                       rb[0] * nb[1] - rb[1] * nb[0]])
        for a in range(3):
            row[6 * ic + a] = nb[a]
            row[6 * ic + 3 + a] = (Gc[0, a] * cc[0] + Gc[1, a] * cc[1]) + Gc[2, a] * cc[2]
            row[6 * ib + a] = -nb[a]
            row[6 * ib + 3 + a] = -((Gb[0, a] * cb[0] + Gb[1, a] * cb[1]) + Gb[2, a] * cb[2])
        for a in range(n):
            Q[a] += f * row[a]
        if with_stiffness and k > 0:
            for a in range(n):
                if row[a] != 0.0:
                    for b in range(n):
                        K[a, b] += k * (row[a] * row[b])
