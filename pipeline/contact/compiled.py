"""Compiled (numba) kernels of the wheel-rail contact law for the MBS inner loop.

The MBS passage evaluates the contact law of all wheels on every force evaluation of
the time integration (several a step) and on ~33 perturbed states for every Jacobian.
In numpy each evaluation is a few hundred calls on arrays of a few dozen numbers, so
the calls' fixed cost (about 2.4 ms an evaluation) outweighs the arithmetic; compiled,
one wheel is a few microseconds. These kernels work on ONE wheel (one table lookup,
its K contact slots); :mod:`pipeline.mbs.wheel_rail_compiled` loops them over the
wheels inside one compiled call.

Each kernel is the arithmetic of its numpy reference, in the same order, without
fast-math (kept as the references and compared in tests/contact/test_compiled.py and
tests/mbs/test_wheel_rail_compiled.py):

* `lookup_wheel` and `blend_contacts`: :meth:`pipeline.contact.tables.ContactTable.lookup`
  (linear interpolation over lateral shift and station, contacts paired by rail part and
  position, contact jumps faded over one table cell).
* `normal_contact`: the normal problem of one contact slot. ``NORMAL_HERTZ`` is the
  Hertz law of :class:`pipeline.mbs.wheel_rail.WheelRailContact` (N = C_h w delta^1.5
  with the table's Hertz constant and the slot's fade weight w, semi-axes
  a, b = (a_1N, b_1N) N^(1/3); Johnson 1985, ch. 4).
* `creep_forces`: the tangential problem. ``CREEP_SHE`` is Shen-Hedrick-Elkins with
  Kalker's coefficients (:func:`pipeline.contact.creep.shen_hedrick_elkins`).

Another contact method is added behind the same calls: a new method number, its branch
in `normal_contact` (and `creep_forces`) reading its own per-entry table fields (the
``fields`` row of the slot, indices in ``fidx``), returning the normal force, the
patch semi-axes the creep law needs and dN/d(delta); the callers do not change.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["NORMAL_HERTZ", "NORMAL_KP", "CREEP_SHE", "FIELD_C_H", "FIELD_A1", "FIELD_B1", "FIELD_C11",
           "FIELD_C22", "FIELD_C23", "N_FIELD_INDICES", "interp1", "blend_contacts",
           "lookup_wheel", "normal_contact", "creep_forces", "she_forces"]

#: normal-contact methods of `normal_contact`; NORMAL_KP is the Kik-Piotrowski law of
#: :mod:`pipeline.mbs.wheel_rail_compiled` (its own per-wheel kernel, no table slots)
NORMAL_HERTZ = 0
NORMAL_KP = 1
#: tangential-contact methods of `creep_forces`
CREEP_SHE = 0

#: positions in the ``fidx`` array (table field index of each quantity a method reads)
FIELD_C_H, FIELD_A1, FIELD_B1, FIELD_C11, FIELD_C22, FIELD_C23 = range(6)
N_FIELD_INDICES = 6


@njit(cache=True, nogil=True)
def interp1(x: float, xp: np.ndarray, fp: np.ndarray) -> float:
    """np.interp for one point (xp increasing): fp[0] left of xp, fp[-1] right of it;
    inside, slope (fp[j+1] - fp[j]) / (xp[j+1] - xp[j]) times (x - xp[j]) plus fp[j],
    exact at the nodes -- numpy's arithmetic (numpy/core/src/multiarray/compiled_base.c)."""
    n = xp.shape[0]
    if x != x:
        return x
    if x < xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    lo, hi = 0, n - 1                   # xp[lo] <= x < xp[hi]
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    if x == xp[lo]:
        return fp[lo]
    slope = (fp[lo + 1] - fp[lo]) / (xp[lo + 1] - xp[lo])
    r = slope * (x - xp[lo]) + fp[lo]
    if r != r:
        r = slope * (x - xp[lo + 1]) + fp[lo + 1]
        if r != r and fp[lo] == fp[lo + 1]:
            r = fp[lo]
    return r


@njit(cache=True, nogil=True)
def _identity_pairing(pa, va, pb, vb, iy, max_jump_m) -> bool:
    """True if `blend_contacts`' pairing pairs every active slot of a with the same slot
    of b (:func:`pipeline.contact.tables._blend`'s fast-path test)."""
    K = pa.shape[0]
    for k in range(K):
        if pa[k] != pb[k]:
            return False
        if pa[k] < 0:
            continue
        dkk = abs(va[k, iy] - vb[k, iy])
        if not (math.isfinite(dkk) and dkk < max_jump_m):
            return False
        for kb in range(K):
            if kb != k and pb[kb] == pa[k]:
                d = abs(va[k, iy] - vb[kb, iy])
                # argmin takes the first of equal distances
                if math.isfinite(d) and (d < dkk or (d == dkk and kb < k)):
                    return False
    return True


@njit(cache=True, nogil=True)
def blend_contacts(pa, va, wa, pb, vb, wb, w, iy, max_jump_m, p, v, g):
    """Blend the contact slots of neighbouring table entries a and b at weight w, one
    wheel: :func:`pipeline.contact.tables._blend_paired` for one row (the numpy fast
    path gives the same numbers).

    Contacts pair by rail part and nearest position on the rail (field ``iy``) within
    ``max_jump_m``; a paired contact is interpolated (finite values only), one of a
    without a partner fades out with weight (1 - w), one of b without a partner fades in
    with weight w in a free slot.

    Parameters
    ----------
    pa, pb : (K,) int64
        Rail part per slot, -1 for none.
    va, vb : (K, F) float64
        Fields per slot.
    wa, wb : (K,) float64
        Weight per slot.
    w : float
        Blend weight of b, in [0, 1].
    iy : int
        Field index of the contact position on the rail, m.
    max_jump_m : float
    p, v, g : (K,), (K, F), (K,)
        Out: parts, fields and weights of the blend (may not alias the inputs).
    """
    K = pa.shape[0]
    F = va.shape[1]
    if _identity_pairing(pa, va, pb, vb, iy, max_jump_m):
        # every slot holds the same part in a and b, each contact's nearest partner is in
        # its own slot (the common case): the pairing below reduces to this
        for ka in range(K):
            p[ka] = pa[ka]
            if pa[ka] >= 0:
                for f in range(F):
                    a, b = va[ka, f], vb[ka, f]
                    if math.isfinite(a) and math.isfinite(b):
                        v[ka, f] = a + w * (b - a)
                    else:
                        v[ka, f] = a
                g[ka] = wa[ka] + w * (wb[ka] - wa[ka])
            else:
                for f in range(F):
                    v[ka, f] = va[ka, f]
                g[ka] = 0.0
        return
    kb_of = np.empty(K, np.int64)
    dmin = np.empty(K)
    for ka in range(K):
        best = np.inf
        arg = 0
        if pa[ka] >= 0:
            for kb in range(K):
                if pb[kb] == pa[ka]:
                    d = abs(va[ka, iy] - vb[kb, iy])
                    if math.isfinite(d) and d < best:
                        best = d
                        arg = kb
        kb_of[ka] = arg
        dmin[ka] = best
    n_free_b = 0
    free_b = np.empty(K, np.int64)
    claimed = np.zeros(K, np.bool_)
    for ka in range(K):
        # each contact of b pairs with the contact of a nearest to it (first on ties)
        kb = kb_of[ka]
        bmin = np.inf
        barg = 0
        for k2 in range(K):
            if kb_of[k2] == kb and dmin[k2] < bmin:
                bmin = dmin[k2]
                barg = k2
        matched = dmin[ka] < max_jump_m and barg == ka
        p[ka] = pa[ka]
        if matched:
            claimed[kb] = True
            for f in range(F):
                a, b = va[ka, f], vb[kb, f]
                if math.isfinite(a) and math.isfinite(b):
                    v[ka, f] = a + w * (b - a)
                else:
                    v[ka, f] = a
            g[ka] = wa[ka] + w * (wb[kb] - wa[ka])
        else:
            for f in range(F):
                v[ka, f] = va[ka, f]
            g[ka] = wa[ka] * (1.0 - w) if pa[ka] >= 0 else 0.0
    for kb in range(K):
        if pb[kb] >= 0 and not claimed[kb]:
            free_b[n_free_b] = kb
            n_free_b += 1
    # contacts of b no contact of a paired with go into a's free slots, in order
    k = 0
    for ka in range(K):
        if k >= n_free_b:
            break
        if pa[ka] < 0:
            kb = free_b[k]
            p[ka] = pb[kb]
            for f in range(F):
                v[ka, f] = vb[kb, f]
            g[ka] = wb[kb] * w
            k += 1


@njit(cache=True, nogil=True)
def lookup_wheel(y, s, y_m, s_m, roll_tab, axle_tab, part_t, stack, side, use_station,
                 iy, max_jump_m, p, v, g, scratch_p, scratch_v, scratch_g):
    """Contact geometry of one wheel: :meth:`pipeline.contact.tables.ContactTable.lookup`
    at lateral shift ``y`` (and station ``s``) for table side ``side``.

    Parameters
    ----------
    y, s : float
        Lateral shift and station, m (clamped to the table).
    y_m, s_m : (n_y,), (n_s,)
        Table grid.
    roll_tab, axle_tab : (n_s, n_y)
        Rigid roll, rad, and axle height, m.
    part_t, stack : (n_s, n_y, 2, K), (n_s, n_y, 2, K, F)
        `ContactTable.sorted_entries`.
    side : int
        Table side (0, 1).
    use_station : bool
        Interpolate over stations (a table of more than one station looked up with s).
    iy : int
        Field index of ``y_rail_m``.
    max_jump_m : float
    p, v, g : (K,), (K, F), (K,)
        Out: parts (-1 none), fields, fade weights.
    scratch_p, scratch_v, scratch_g : (2, K), (2, K, F), (4, K)
        Work space.

    Returns
    -------
    roll_rad, axle_z_m : float
    """
    n_y = y_m.shape[0]
    fy = (y - y_m[0]) / (y_m[1] - y_m[0])
    fy = min(max(fy, 0.0), n_y - 1.0)
    i = min(int(fy), n_y - 2)
    t = fy - i
    j = 0
    u = 0.0
    two = use_station and s_m.shape[0] > 1
    if two:
        n_s = s_m.shape[0]
        j = np.searchsorted(s_m, s, side="right") - 1
        j = min(max(j, 0), n_s - 2)
        u = (s - s_m[j]) / (s_m[j + 1] - s_m[j])
        u = min(max(u, 0.0), 1.0)
    roll = (1 - t) * roll_tab[j, i] + t * roll_tab[j, i + 1]
    axle = (1 - t) * axle_tab[j, i] + t * axle_tab[j, i + 1]
    K = p.shape[0]
    wa, wb = scratch_g[2], scratch_g[3]
    pa, pb = part_t[j, i, side], part_t[j, i + 1, side]
    for k in range(K):
        wa[k] = 1.0 if pa[k] >= 0 else 0.0
        wb[k] = 1.0 if pb[k] >= 0 else 0.0
    if not two:
        blend_contacts(pa, stack[j, i, side], wa, pb, stack[j, i + 1, side], wb, t, iy,
                       max_jump_m, p, v, g)
        return roll, axle
    blend_contacts(pa, stack[j, i, side], wa, pb, stack[j, i + 1, side], wb, t, iy,
                   max_jump_m, scratch_p[0], scratch_v[0], scratch_g[0])
    pa, pb = part_t[j + 1, i, side], part_t[j + 1, i + 1, side]
    for k in range(K):
        wa[k] = 1.0 if pa[k] >= 0 else 0.0
        wb[k] = 1.0 if pb[k] >= 0 else 0.0
    blend_contacts(pa, stack[j + 1, i, side], wa, pb, stack[j + 1, i + 1, side], wb, t, iy,
                   max_jump_m, scratch_p[1], scratch_v[1], scratch_g[1])
    blend_contacts(scratch_p[0], scratch_v[0], scratch_g[0], scratch_p[1], scratch_v[1],
                   scratch_g[1], u, iy, max_jump_m, p, v, g)
    r1 = (1 - t) * roll_tab[j + 1, i] + t * roll_tab[j + 1, i + 1]
    a1 = (1 - t) * axle_tab[j + 1, i] + t * axle_tab[j + 1, i + 1]
    return (1 - u) * roll + u * r1, (1 - u) * axle + u * a1


@njit(cache=True, nogil=True)
def normal_contact(method, delta, weight, fields, fidx):
    """Normal problem of one contact slot.

    Parameters
    ----------
    method : int
        ``NORMAL_HERTZ``.
    delta : float
        Normal approach of wheel and rail (rigid interpenetration), m; > 0.
    weight : float
        The slot's fade weight from the table lookup (1 inside a cell holding the
        contact on both sides, -> 0 where it jumps away).
    fields : (F,) float64
        The slot's interpolated table fields.
    fidx : (N_FIELD_INDICES,) int64
        Field indices (``FIELD_*`` positions).

    Returns
    -------
    N_N, a_m, b_m, dN_ddelta_N_per_m : float
        Normal force, semi-axes (rolling direction, lateral) of the patch the creep law
        uses, and the contact stiffness.
    """
    if method == NORMAL_HERTZ:
        ch = fields[fidx[FIELD_C_H]] * weight
        N = ch * delta ** 1.5
        n13 = np.cbrt(N)
        return N, fields[fidx[FIELD_A1]] * n13, fields[fidx[FIELD_B1]] * n13, 1.5 * ch * math.sqrt(delta)
    return np.nan, np.nan, np.nan, np.nan


@njit(cache=True, nogil=True)
def she_forces(N, a, b, xi_x, xi_y, spin, c11, c22, c23, G, mu):
    """Shen-Hedrick-Elkins creep forces on the wheel, N (one contact): the arithmetic of
    :func:`pipeline.contact.creep.shen_hedrick_elkins` (Shen, Hedrick & Elkins 1983;
    Kalker's linear forces scaled to the Johnson-Vermeulen cubic, |F| <= mu N)."""
    gab = G * a * b
    fx = -gab * c11 * xi_x
    fy = -gab * (c22 * xi_y + math.sqrt(a * b) * c23 * spin)
    beta = math.hypot(fx, fy)
    limit = mu * N
    u = beta / limit if limit > 0 else np.inf
    sat = limit * (u - u * u / 3.0 + u ** 3 / 27.0) if u <= 3.0 else limit
    eps = sat / beta if beta > 0 else 1.0
    return fx * eps, fy * eps


@njit(cache=True, nogil=True)
def creep_forces(method, N, a, b, xi_x, xi_y, spin, fields, fidx, G, mu):
    """Tangential problem of one contact slot: creep forces (longitudinal, lateral in
    the contact plane) on the wheel, N, from the creepages (-), the spin (1/m), the
    normal force N and semi-axes a, b (m) of `normal_contact`, shear modulus G (Pa)
    and friction mu. ``CREEP_SHE``: `she_forces` with the table's Kalker coefficients
    (fields ``FIELD_C11`` .. ``FIELD_C23``)."""
    if method == CREEP_SHE:
        return she_forces(N, a, b, xi_x, xi_y, spin, fields[fidx[FIELD_C11]],
                          fields[fidx[FIELD_C22]], fields[fidx[FIELD_C23]], G, mu)
    return np.nan, np.nan
