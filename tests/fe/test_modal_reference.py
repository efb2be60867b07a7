"""The modal passage's fast path against the explicit per-step reference it replaced.

The reference (:func:`reference_modal`, below) is the modal integrator as it was before
the sensors-stage speed-up (2026-12): the full modal basis of the structure (for a fault
re-analysis the Ritz modes formed on every DOF, :func:`ritz_basis_reference`), zeta from
phi^T C phi on every DOF,
static columns by one SuperLU solve per contact DOF, and the per-step update
x_n = A x_{n-1} + G0 p_{n-1} + G1 p_n with one Hertz Newton solve per step. The fast path
(pipeline.fe.passage._modal_states and the structure's row / product accessors) regroups
the same equations, so the two agree to round-off.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pipeline.faults import structural as fl
from pipeline.fe import reanalysis as ra
from pipeline.fe import passage as ps
from pipeline.fe import structure as fs
from pipeline.fe import wheel_input as wi
from pipeline.fe import response as rs
from pipeline.fe.solve import ModalBasis, modal_damping_ratios, sdof_foh_coefficients
from tests.fe.test_passage import foot_points, irregularity, mbs_input, small_case


def _hertz_reference(delta0, c, C_h, Q_guess):
    if delta0 <= 0:
        return 0.0
    lo, hi = 0.0, delta0 / c
    Q = min(max(Q_guess, lo), hi)
    for _ in range(60):
        d = delta0 - c * Q
        f = Q - C_h * max(d, 0.0) ** 1.5
        if f > 0:
            hi = Q
        else:
            lo = Q
        df = 1 + 1.5 * C_h * c * np.sqrt(max(d, 0.0))
        Qn = Q - f / df
        if not lo <= Qn <= hi:
            Qn = 0.5 * (lo + hi)
        if abs(Qn - Q) <= 1e-12 * max(Qn, 1.0):
            return Qn
        Q = Qn
    return Q


def ritz_basis_reference(st):
    """The pre-2026-12 Ritz basis of a fault re-analysis (pipeline.fe.reanalysis._ritz_basis
    then): the reduced eigenproblem on [Phi_h, Z] and the modes formed on every DOF."""
    healthy, wb = st.healthy.basis, st.static.solver
    free = st.free
    Phi = healthy.modes[free]
    lam_h = np.asarray(healthy.eigenvalues_rad2_per_s2, dtype=float)
    m = Phi.shape[1]
    if not wb.rank:
        return healthy
    Mf = st.submatrices()[1]
    Z = wb.Z
    MZ = Mf @ Z
    nz = np.sqrt(np.einsum("ij,ij->j", Z, MZ))
    Z, MZ = Z / nz, MZ / nz
    U = wb._U / nz
    d = wb._dofs
    P = Phi.T @ MZ
    Mr = np.block([[np.eye(m), P], [P.T, Z.T @ MZ]])
    UPhi, UZ = U.T @ Phi[d], U.T @ Z[d]
    Kr = np.block([[np.diag(lam_h), UPhi.T], [UPhi, 0.5 * (UZ + UZ.T)]])
    VU = np.concatenate([UPhi.T, UZ.T], axis=0) * nz[None, :]
    Kr += (VU * wb._lam[None, :]) @ VU.T
    lam_g, W = np.linalg.eigh(0.5 * (Mr + Mr.T))
    keep = lam_g > 1e-12 * lam_g.max()
    T = W[:, keep] / np.sqrt(lam_g[keep])
    lam, Y = np.linalg.eigh(0.5 * (T.T @ Kr @ T + (T.T @ Kr @ T).T))
    cut = lam <= lam_h.max() * (1 + 1e-9)
    Q = T @ Y[:, cut]
    phi = np.zeros((st.n_dof, int(cut.sum())))
    phi[free] = Phi @ Q[:m] + Z @ Q[m:]
    lam = lam[cut]
    return ModalBasis(np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * np.pi), lam, phi, st.fixed)


def reference_modal(st, c, inp, dt, S, static=False):
    """The pre-2026-12 modal passage (pipeline.fe.passage._run_modal then), explicit."""
    S = ps._observers(S)
    basis = ritz_basis_reference(st) if isinstance(st, ra.UpdatedStructure) else st.basis
    wn = basis.omega_rad_per_s
    zeta = modal_damping_ratios(basis, st.C)
    Phi = basis.modes
    cd = c.dofs()
    E = np.zeros((st.n_dof, len(cd)))
    E[cd, np.arange(len(cd))] = 1.0
    G = st.static_solve(E)
    Gcc, SG = G[cd], (np.asarray(S["u"] @ G) if "u" in S else None)
    Pc = Phi[cd]
    R = Gcc - (Pc / wn ** 2) @ Pc.T
    lz = np.searchsorted(cd, c.zdofs)
    phz = np.einsum("tk,tkm->tm", c.w, Phi[c.zdofs])
    rzz = np.einsum("ti,tij,tj->t", c.w, R[lz[:, :, None], lz[:, None, :]], c.w)
    if c.ydofs is not None:
        ly = np.searchsorted(cd, c.ydofs)
        phy = np.einsum("tk,tkm->tm", c.w, Phi[c.ydofs]) * c.Y[:, None]
        rzy = np.einsum("ti,tij,tj->t", c.w, R[lz[:, :, None], ly[:, None, :]], c.w) * c.Y
    else:
        phy = np.zeros_like(phz)
        rzy = np.zeros(len(c.r))
    A, G0, G1 = sdof_foh_coefficients(wn, zeta, dt)
    Q0 = inp.static_load_N
    wp = inp.wheel
    C_h = wp.hertz_constant_N_per_m1p5()
    d_static = (Q0 / C_h) ** (2 / 3)
    wheel = ps._Wheel(wp.mass_kg, wp.primary_stiffness_N_per_m, wp.primary_damping_N_s_per_m, dt)
    n_t, n_m = phz.shape
    X = np.zeros((n_t, n_m, 2))
    p = -Q0 * phz[0] + phy[0]
    X[0, :, 0] = p / wn ** 2
    Q, Z, W = (np.empty(n_t) for _ in range(3))
    W[0] = phz[0] @ X[0, :, 0] - Q0 * rzz[0] + rzy[0]
    z, zv, za = W[0] + c.r[0] - d_static, 0.0, 0.0
    f_w = ps._wheel_force(inp) + wp.primary_stiffness_N_per_m * z
    Q[0], Z[0] = Q0, z
    g1q = G1[:, 0]
    for n in range(1, n_t):
        Xf = np.einsum("mij,mj->mi", A, X[n - 1]) + G0 * p[:, None] + G1 * phy[n][:, None]
        w_free = phz[n] @ Xf[:, 0] + rzy[n]
        g = phz[n] @ (g1q * phz[n]) + rzz[n]
        if static:
            q = Q0
            z_new = w_free - q * g + c.r[n] - d_static
        else:
            z_free, h = wheel.predict(z, zv, za, f_w[n])
            q = _hertz_reference(w_free + c.r[n] - z_free, g + h, C_h, Q[n - 1])
            z_new = z_free + h * q
        X[n] = Xf - q * G1 * phz[n][:, None]
        p = -q * phz[n] + phy[n]
        z, zv, za = wheel.update(z, zv, za, z_new) if not static else (z_new, 0.0, 0.0)
        Q[n], Z[n], W[n] = q, z, w_free - q * g
    q_, qd = X[..., 0], X[..., 1]
    obs = {}
    if "u" in S:
        SPu = np.asarray(S["u"] @ Phi)
        obs["u"] = q_ @ SPu.T + c.forces(Q, cd) @ (SG - (SPu / wn ** 2) @ Pc.T).T
    if "v" in S:
        obs["v"] = qd @ np.asarray(S["v"] @ Phi).T
    if "a" in S:
        P = -Q[:, None] * phz + phy
        obs["a"] = (P - 2 * zeta * wn * qd - wn ** 2 * q_) @ np.asarray(S["a"] @ Phi).T
    return {"Q": Q, "z": Z, "w": W, "observed": obs}


def _contact(m, inp, irregular=True):
    x = np.asarray(inp.x_m)
    nodes, w = fs.contact_weights(m, x)
    r = irregularity(x) if irregular else np.zeros_like(x)
    return ps._Contact(3 * nodes + 2, w, 3 * nodes + 1, np.asarray(inp.lateral_force_N), r)


def _rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


def _case():
    m, st, _ = small_case()
    base = mbs_input(0.01, start_offset_m=0.45)
    # a lateral force on the rail too (the stage's wheels carry one): exercises phy, rzy
    inp = replace(base, lateral_force_N=20e3 + 5e3 * np.sin(2 * np.pi * 150 * base.time_s))
    xs = m.sleeper_x_m[3]
    pts = np.r_[foot_points(m, [xs, xs + 0.3]), [[xs, 0.0, -0.1]]]
    rp = rs.response_points(m.mesh, m.materials, pts)
    S = {"u": rp.operator, "v": rp.operator[:9], "a": rp.operator[9:]}
    return m, st, inp, S


@pytest.mark.parametrize("fault", [None, "voided", "pad"])
def test_fast_modal_passage_equals_reference(fault):
    """Contact force, rail deflection and the observed u, v, a rows of one passage (100
    steps, 0.3 mm irregularity, 20 kN +- 5 kN lateral force) by the fast path
    (simulate_fe_passage's modal integrator, the compiled step of
    pipeline.fe.stepping) against :func:`reference_modal`, healthy and re-analysed (voided sleeper:
    rank-63 Ritz enrichment; pad at 50 %). Tolerance relative to each quantity's peak:
    healthy 1e-9 (measured ~1e-13 to 1e-12); re-analysed 1e-7 (measured ~1e-8: the Ritz
    solution takes Phi^T M Z from the eigen-identity, exact to the eigensolution's
    residual, see test_ritz_mass_coupling_identity)."""
    m, st, inp, S = _case()
    if fault is not None:
        ch = fl.voided_sleeper_fault(m, 3, 1.0) if fault == "voided" else fl.pad_fault(m, 3, 0.5)
        st = ra.reanalysis(st, ch)
    dt = 1e-4
    inp = inp.resample(dt)
    ref = reference_modal(st, _contact(m, inp), inp, dt, S)
    got = ps.simulate_fe_passage(m, inp, method="modal", dt_s=dt, structure=st, observe=S,
                                 irregularity=irregularity)
    errs = {"Q": _rel(got.contact_force_N, ref["Q"]), "w": _rel(got.rail_z_m, ref["w"]),
            "z": _rel(got.wheel_z_m, ref["z"])}
    for k in "uva":
        errs[k] = _rel(getattr(got, f"observed_{k}"), ref["observed"][k])
    print(fault, {k: f"{v:.1e}" for k, v in errs.items()})
    assert max(errs.values()) < (1e-9 if fault is None else 1e-7)


def _crop(inp, i0, i1):
    cols = {k: np.asarray(getattr(inp, k))[i0:i1] for k in
            ("time_s", "x_m", "y_m", "suspension_force_N", "wheel_dz_m", "wheel_vz_mps",
             "contact_force_N", "lateral_force_N")}
    return wi.WheelInput(wheel=inp.wheel, **cols)


@pytest.mark.parametrize("fault", [None, "crack"])
def test_superposed_passages_equal_sum_of_reference_passages(fault):
    """Three wheels of different windows and start steps on one grid (the last one cut
    by the grid's end; one over the irregularity) by superposed_modal_passages (all
    wheels in lockstep, observations of the summed modal states) against the sum of the
    three passages of :func:`reference_modal`, healthy and with a crack re-analysis.
    Tolerance relative to each quantity's peak 1e-9 healthy (measured ~1e-13), 1e-7 with
    the crack (measured ~3e-9; the eigen-identity of the Ritz solution)."""
    m, st, inp, S = _case()
    if fault is not None:
        st = ra.reanalysis(st, fl.crack_fault(m, m.sleeper_x_m[3] + 0.3, depth_m=0.03, length_m=0.2, severity=0.9))
    dt, n_t = 1e-4, 100
    tol = 1e-9 if fault is None else 1e-7
    inp = inp.resample(dt)
    windows = [(0, 100, 0, irregularity), (10, 80, 15, None), (30, 100, 40, None)]
    jobs = [ps.PassageJob(off, _crop(inp, i0, i1), 0, irr) for i0, i1, off, irr in windows]
    passages, obs = ps.superposed_modal_passages(m, jobs, n_t, dt_s=dt, observe=S, structure=st)
    ref = {k: np.zeros((A.shape[0], n_t)) for k, A in S.items()}
    for (i0, i1, off, irr), job, got in zip(windows, jobs, passages):
        sub = job.wheel_input.resample(dt)
        c = _contact(m, sub, irregular=irr is not None)
        r = reference_modal(st, c, sub, dt, S)
        assert _rel(got.contact_force_N, r["Q"]) < tol
        assert _rel(got.rail_z_m, r["w"]) < tol
        k = min(len(r["Q"]), n_t - off)
        for f in ref:
            ref[f][:, off:off + k] += r["observed"][f][:k].T
    errs = {f: _rel(obs[f], ref[f]) for f in ref}
    print(fault, {k: f"{v:.1e}" for k, v in errs.items()})
    assert max(errs.values()) < tol


def _clusters(lam, rel_gap=1e-2):
    """Index groups of consecutive eigenvalues closer than ``rel_gap`` (relative): the
    modes of a group (e.g. the two rails' in- and anti-phase pair, 0.1 % apart) are
    defined only up to a rotation within the group."""
    groups, start = [], 0
    for j in range(1, len(lam) + 1):
        if j == len(lam) or lam[j] - lam[j - 1] > rel_gap * abs(lam[j]):
            groups.append(np.arange(start, j))
            start = j
    return groups


@pytest.mark.parametrize("fault", ["voided", "pad"])
def test_ritz_solution_equals_reference_basis(fault):
    """The reduced Ritz solution of a re-analysis (UpdatedStructure.ritz: frequencies,
    rows, damping ratios, the basis formed on request) against the pre-2026-12 Ritz
    basis formed on every DOF (:func:`ritz_basis_reference`) and its damping ratios by
    phi^T C phi on every DOF (modal_damping_ratios).

    Modes are compared as the projector Phi_g Phi_g^T of each group of eigenvalues
    closer than 1 % (sign- and rotation-free: a pair 0.1 % apart rotates by ~1e-7 with
    the BLAS's thread count), damping as each group's sum of 2 w zeta (its trace of
    Phi^T C Phi). Tolerance 1e-8 relative for eigenvalues (measured 3e-9), 1e-7 for
    modes and damping (measured <= 4e-8 and 5e-9): Phi^T M Z by the eigen-identity
    (test_ritz_mass_coupling_identity), the M-orthonormalisation by the Schur
    complement; before them, measured ~2e-16 eigenvalues and modes."""
    m, st, _, _ = _case()
    ch = fl.voided_sleeper_fault(m, 3, 1.0) if fault == "voided" else fl.pad_fault(m, 3, 0.5)
    up = ra.reanalysis(st, ch)
    ref = ritz_basis_reference(up)
    lam_ref = ref.eigenvalues_rad2_per_s2
    np.testing.assert_allclose(up.modal_omega() ** 2, lam_ref, rtol=1e-8)
    rows = np.arange(0, up.n_dof, 7)
    got = up.modal_rows(rows)
    want = ref.modes[rows]
    z_ref = modal_damping_ratios(ref, up.C)
    w_ref = np.sqrt(lam_ref)
    scale = np.abs(want).max() ** 2
    for g in _clusters(lam_ref):
        P_got, P_want = got[:, g] @ got[:, g].T, want[:, g] @ want[:, g].T
        assert np.abs(P_got - P_want).max() < 1e-7 * scale, g
        c_got, c_ref = np.sum(2 * up.modal_omega()[g] * up.zeta[g]), np.sum(2 * w_ref[g] * z_ref[g])
        assert abs(c_got - c_ref) <= 1e-7 * abs(c_ref) + 1e-12 * np.max(2 * w_ref * z_ref), g
    full = up.basis.modes
    assert np.abs(full[rows] - got).max() < 1e-12 * np.abs(want).max()


@pytest.mark.parametrize("fault", ["voided", "pad"])
def test_ritz_mass_coupling_identity(fault):
    """Reference: the explicit product Phi^T M Z over every free DOF. The Ritz solution
    takes it as diag(w^-2) Phi^T K_h Z = diag(w^-2) Phi[d]^T U (K_h Z = U; K_h Phi =
    M Phi diag(w^2) for the mass-normalised healthy modes), a product on the fault's
    DOFs only. Tolerance 1e-8 of the product's peak (measured ~4e-10: the eigensolution's
    residual; the Ritz eigenproblem amplifies it to ~1e-8 in the mode shapes)."""
    m, st, _, _ = _case()
    ch = fl.voided_sleeper_fault(m, 3, 1.0) if fault == "voided" else fl.pad_fault(m, 3, 0.5)
    up = ra.reanalysis(st, ch)
    wb = up.static.solver
    hb = st.basis
    Phi = hb.modes[st.free]
    lam = np.asarray(hb.eigenvalues_rad2_per_s2, dtype=float)
    explicit = Phi.T @ (st.submatrices()[1] @ wb.Z)
    identity = (wb._U.T @ Phi[wb._dofs]).T / lam[:, None]
    err = np.abs(explicit - identity).max() / np.abs(explicit).max()
    print(fault, f"{err:.1e}")
    assert err < 1e-8


@pytest.mark.parametrize("delta0, c", [(1e-4, 1e-9), (5e-5, 3e-9), (2e-6, 1e-8), (-1e-6, 1e-9)])
def test_compiled_hertz_solve_matches_reference_newton(delta0, c):
    """The compiled Hertz solve (pipeline.fe.stepping.hertz_solve) against the plain
    Newton-with-bisection reference above and the equation it solves,
    Q = C_h max(delta0 - c Q, 0)^1.5 (C_h 1.0e11 N/m^1.5, a 460 mm wheel on a 60E1
    rail head): residual below 1e-9 of Q, and the two within 1e-12 relative."""
    from pipeline.fe.stepping import hertz_solve

    C_h = 1.0e11
    for guess in (0.0, 5e4, 1e6):
        Q = hertz_solve(delta0, c, C_h, guess)
        Q_ref = _hertz_reference(delta0, c, C_h, guess)
        assert abs(Q - Q_ref) <= 1e-12 * max(Q_ref, 1.0)
        assert abs(Q - C_h * max(delta0 - c * Q, 0.0) ** 1.5) <= 1e-9 * max(Q, 1.0)
    if delta0 <= 0:
        assert hertz_solve(delta0, c, C_h, 1e4) == 0.0
