"""Compiled inner loops of the wheel passage on the modal track (numba).

The modal passage (:func:`pipeline.fe.passage._modal_wheel`) is a scalar feedback loop:
each time step updates every mode's state [q, q'] with its exact first-order-hold
propagator, reads the rail displacement under the wheel (one dot product), solves the
Hertz contact for the contact force and advances the wheel's Newmark step. In numpy a
step is a dozen calls on arrays of a few thousand numbers, so the calls' fixed cost
(about 36 us a step) outweighs the arithmetic (about 8000 flops); compiled, a step is
the arithmetic alone (about 5 us a step on the default model), so the
whole passage of a wheel is one compiled call.

The arithmetic is the same as the numpy loop it replaces (kept as the reference in
tests/fe/test_modal_reference.py), with sums taken in order and no fast-math, so a
result does not depend on the machine's vector width.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: indices of the wheel's constants in the ``wheel`` array of :func:`modal_wheel_passage`
(MASS, DAMPING, C1, C2, C3, D1, D2, D3, K_EFF, GAMMA, DT, C_HERTZ, Q_STATIC, D_STATIC) = range(14)


@njit(cache=True, nogil=True)
def hertz_solve(delta0: float, c: float, C_h: float, Q_guess: float) -> float:
    """The contact force Q >= 0, N, with Q = C_h max(delta0 - c Q, 0)^1.5 (c > 0, m/N):
    safeguarded Newton (bisection whenever a Newton step leaves the bracket), to a
    relative change of 1e-12.

    delta0 is the approach the wheel and rail would have without contact force, m; c the
    compliance of wheel and rail under the contact force, m/N; C_h the Hertz constant,
    N/m^1.5 (Johnson 1985, Contact Mechanics, ch. 4).
    """
    if delta0 <= 0.0:
        return 0.0
    lo, hi = 0.0, delta0 / c
    Q = min(max(Q_guess, lo), hi)
    k = 1.5 * C_h * c
    for _ in range(60):
        d = delta0 - c * Q
        if d > 0.0:
            f = Q - C_h * d ** 1.5
            df = 1.0 + k * math.sqrt(d)
        else:                                   # out of contact at this Q
            f, df = Q, 1.0
        if f > 0.0:
            hi = Q
        else:
            lo = Q
        Qn = Q - f / df
        if not lo <= Qn <= hi:
            Qn = 0.5 * (lo + hi)
        if abs(Qn - Q) <= 1e-12 * max(Qn, 1.0):
            return Qn
        Q = Qn
    return Q


@njit(cache=True, nogil=True)
def _contact_row(out, w, P, idx, n, scale):
    """out = scale sum_k w[n, k] P[idx[n, k]] (the modal participation of a contact
    spread over k nodes with weights w)."""
    n_m = out.shape[0]
    for m in range(n_m):
        out[m] = w[n, 0] * P[idx[n, 0], m]
    for k in range(1, w.shape[1]):
        wk, row = w[n, k], idx[n, k]
        for m in range(n_m):
            out[m] += wk * P[row, m]
    if scale != 1.0:
        for m in range(n_m):
            out[m] *= scale


@njit(cache=True, nogil=True)
def modal_wheel_passage(Pc, w, lz, ly, Y, rzz, rzy, r, f_wheel, Ad, Ao, g0, g1, dv, xf0, wheel,
                        static, Q_out, Z_out, VZ_out, W_out, Xq, Xv, offset, n_keep):
    """Steps 1..n_t-1 of a wheel on the modal track (:func:`pipeline.fe.passage._modal_wheel`
    sets up step 0 and the constants), in place.

    With p_n = -Q_n phz_n + phy_n and the first-order-hold step
    x_n = A x_{n-1} + G0 p_{n-1} + G1 p_n per mode, the state without the new contact
    force, xf_n = x_n + Q_n G1 phz_n, obeys

        xf_n = A xf_{n-1} + (G0 phy_{n-1} + G1 phy_n) - Q_{n-1} (A G1 + G0) phz_{n-1},

    all known before the step; then the rail under the wheel w_free = phz_n . xf_n[0]
    + rzy_n (m), the Hertz solve for Q_n with the wheel's Newmark prediction, the
    wheel's Newmark update, and x_n = xf_n - Q_n G1 phz_n.

    Parameters (float64 unless said)
    ----------
    Pc : (n_c, n_m)
        Mass-normalised mode shapes at the contact DOFs.
    w : (n_t, k); lz, ly : (n_t, k) int
        Contact weights and their rows of Pc, vertical and lateral (ly: no lateral load
        if it has no columns).
    Y, rzz, rzy, r, f_wheel : (n_t,)
        Lateral force N; residual compliance at the contact m/N; residual rail-surface
        displacement under Y m; rail irregularity m; applied wheel force without Q N.
    Ad, Ao, g0, g1, dv : (2, n_m)
        Propagator diagonals [A00, A11] and off-diagonals [A01, A10]; the FOH load
        columns G0, G1; A G1 + G0.
    xf0 : (2, n_m)
        xf of step 0.
    wheel : (14,)
        Wheel constants (indices MASS .. D_STATIC, :func:`wheel_constants`).
    static : bool
        Quasi-static passage (Q held at the static load, wheel on the rail).
    Q_out, Z_out, VZ_out, W_out : (n_t,)
        Step 0 set; out: contact force N, wheel and rail displacement m, wheel
        velocity m/s.
    Xq, Xv : (N, n_m)
        Out: x_n[0] and x_n[1] added to rows offset + n for n < n_keep (no rows: not
        kept); row offset holds step 0 already if wanted.
    """
    n_t = w.shape[0]
    n_m = Pc.shape[1]
    lateral = ly.shape[1] > 0
    keep_q, keep_v = Xq.shape[0] > 0, Xv.shape[0] > 0
    mw, cw = wheel[MASS], wheel[DAMPING]
    c1, c2, c3 = wheel[C1], wheel[C2], wheel[C3]
    d1, d2, d3 = wheel[D1], wheel[D2], wheel[D3]
    k_eff, gam, dtw = wheel[K_EFF], wheel[GAMMA], wheel[DT]
    C_h, Q0, d_static = wheel[C_HERTZ], wheel[Q_STATIC], wheel[D_STATIC]
    h = 1.0 / k_eff
    q = q_old = Q_out[0]
    z, zv, za = Z_out[0], VZ_out[0], 0.0
    xf = xf0.copy()
    ph_prev, ph = np.empty(n_m), np.empty(n_m)
    py_prev, py = np.zeros(n_m), np.zeros(n_m)
    _contact_row(ph_prev, w, Pc, lz, 0, 1.0)
    if lateral:
        _contact_row(py_prev, w, Pc, ly, 0, Y[0])
    for n in range(1, n_t):
        _contact_row(ph, w, Pc, lz, n, 1.0)
        if lateral:
            _contact_row(py, w, Pc, ly, n, Y[n])
        mq = -q
        w_free = 0.0
        g = 0.0
        for m in range(n_m):
            p0, p1 = xf[0, m], xf[1, m]
            f0 = g0[0, m] * py_prev[m] + g1[0, m] * py[m]
            f1 = g0[1, m] * py_prev[m] + g1[1, m] * py[m]
            x0 = Ad[0, m] * p0 + Ao[0, m] * p1 + f0 + mq * (dv[0, m] * ph_prev[m])
            xf[1, m] = Ad[1, m] * p1 + Ao[1, m] * p0 + f1 + mq * (dv[1, m] * ph_prev[m])
            xf[0, m] = x0
            w_free += ph[m] * x0
            g += g1[0, m] * ph[m] * ph[m]
        w_free += rzy[n]
        g += rzz[n]                              # contact compliance: modal G1 part + residual
        if static:
            q = Q0
            z, zv, za = w_free - q * g + r[n] - d_static, 0.0, 0.0
        else:
            z_free = (f_wheel[n] + mw * (c1 * z + c2 * zv + c3 * za) + cw * (d1 * z + d2 * zv + d3 * za)) / k_eff
            # Newton from the linear extrapolation of the last two forces
            q_new = hertz_solve(w_free + r[n] - z_free, g + h, C_h, 2.0 * q - q_old)
            q, q_old = q_new, q
            z_new = z_free + h * q
            a_new = c1 * (z_new - z) - c2 * zv - c3 * za
            zv = zv + dtw * ((1.0 - gam) * za + gam * a_new)
            z, za = z_new, a_new
        Q_out[n], Z_out[n], VZ_out[n], W_out[n] = q, z, zv, w_free - q * g
        if n < n_keep:
            i = offset + n
            if keep_q:
                for m in range(n_m):
                    Xq[i, m] += xf[0, m] - q * (g1[0, m] * ph[m])
            if keep_v:
                for m in range(n_m):
                    Xv[i, m] += xf[1, m] - q * (g1[1, m] * ph[m])
        ph_prev, ph = ph, ph_prev
        py_prev, py = py, py_prev


def wheel_constants(mass_kg, damping_N_s_per_m, c1, c2, c3, d1, d2, d3, k_eff, gamma, dt_s,
                    hertz_constant, static_load_N, static_approach_m) -> np.ndarray:
    """The ``wheel`` array of :func:`modal_wheel_passage` (units there)."""
    return np.array([mass_kg, damping_N_s_per_m, c1, c2, c3, d1, d2, d3, k_eff, gamma, dt_s,
                     hertz_constant, static_load_N, static_approach_m], dtype=float)
