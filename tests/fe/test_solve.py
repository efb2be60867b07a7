"""Solvers: static (pad calibration), modal, damping, FRF and time integration."""

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from pipeline import fe

E_PA, NU, RHO = 210e9, 0.3, 7850.0
STEEL = fe.Material(E_PA, NU, RHO)


def _sdof(m_kg, k_N_per_m, c_Ns_per_m):
    return tuple(sp.csr_matrix(np.array([[v]])) for v in (k_N_per_m, m_kg, c_Ns_per_m))


def _cantilever(n_el=(4, 1, 1), beta_s=0.0, dims=(0.5, 0.05, 0.08)):
    m = fe.box_mesh(dims, n_el)
    K, M, C = fe.assemble(m, [fe.Material(E_PA, NU, RHO, beta_s)])
    return m, K, M, C, fe.dofs(m.node_sets["x_min"])


# ---------------------------------------------------------------- pad calibration
def _pad_block(nu, k_N_per_m=300e6, L_m=0.01, a_m=0.15, b_m=0.15):
    E = k_N_per_m * L_m / (a_m * b_m)  # pad calibration E = k L / A
    m = fe.box_mesh((a_m, b_m, L_m), (6, 6, 2))
    K, _, _ = fe.assemble(m, [fe.Material(E, nu, 1000.0)])
    return m, K, E


def _plate_stiffness(m, K, lateral, delta_m=1e-4):
    """Compress between rigid plates by delta; return total force / delta (N/m)."""
    bot, top = m.node_sets["z_min"], m.node_sets["z_max"]
    X = m.nodes_m
    if lateral == "free":  # frictionless plates + minimal rigid-body restraints
        c0 = bot[np.argmin(np.linalg.norm(X[bot], axis=1))]
        c1 = bot[np.argmin(np.linalg.norm(X[bot] - [X[:, 0].max(), 0, 0], axis=1))]
        lat = np.concatenate([fe.dofs([c0], (0, 1)), fe.dofs([c1], (1,))])
    elif lateral == "bonded":  # plates bonded to the pad faces
        lat = fe.dofs(np.concatenate([bot, top]), (0, 1))
    else:  # "confined": no lateral displacement anywhere (oedometer)
        lat = fe.dofs(np.arange(m.n_nodes), (0, 1))
    zd = np.concatenate([fe.dofs(bot, (2,)), fe.dofs(top, (2,))])
    fixed, idx = np.unique(np.concatenate([zd, lat]), return_index=True)
    vals = np.concatenate([np.zeros(len(bot)), np.full(len(top), -delta_m), np.zeros(len(lat))])[idx]
    s = fe.StaticSolver(K, fixed)
    u = s.solve(np.zeros(m.n_dof), vals)
    R = np.zeros(m.n_dof)
    R[s.fixed] = s.reactions(u, np.zeros(m.n_dof))
    return -R[fe.dofs(top, (2,))].sum() / delta_m


def test_pad_block_between_frictionless_plates_reproduces_k():
    """E = k L / A (pad calibration, Pillai et al. 2022) holds for uniaxial stress:
    rigid plates without friction (lateral expansion free), pad 150x150x10 mm,
    k = 300 MN/m, nu = 0.45. Reference k; tol 1 % (the state is homogeneous, so the
    FE is exact: measured to ~1e-12)."""
    m, K, _ = _pad_block(0.45)
    assert _plate_stiffness(m, K, "free") == pytest.approx(300e6, rel=0.01)
    assert _plate_stiffness(m, K, "free") == pytest.approx(300e6, rel=1e-9)


def test_pad_block_lateral_confinement_stiffens():
    """With nu = 0.45 a confined pad is much stiffer than k: fully confined
    (oedometric) the ratio is exactly (1 - nu) / ((1 + nu)(1 - 2 nu)) = 3.79 (tol 1e-9);
    with bonded plates (sides free) it lies between 1 and that bound (shape factor
    3.75; measured 2.8). So E = k L / A needs the frictionless-plate assumption."""
    nu = 0.45
    m, K, _ = _pad_block(nu)
    oedo = (1 - nu) / ((1 + nu) * (1 - 2 * nu))
    assert _plate_stiffness(m, K, "confined") / 300e6 == pytest.approx(oedo, rel=1e-9)
    bonded = _plate_stiffness(m, K, "bonded") / 300e6
    assert 1.5 < bonded < oedo


# ---------------------------------------------------------------- Rayleigh damping
@pytest.mark.parametrize("eta", [0.1, 0.5, 1.0])
def test_rayleigh_beta_gives_zeta_half_eta_sdof(eta):
    """1-DOF, c = beta k with beta = eta / omega_n: the complex eigenvalue
    lambda = -zeta w +- i w sqrt(1 - zeta^2) has zeta = -Re(lambda)/|lambda| = eta/2
    (Chopra sec. 11.4); tol 1e-12."""
    m, k = 162.0, 300e6
    w = np.sqrt(k / m)
    c = fe.rayleigh_beta(eta, w) * k
    lam = np.roots([m, c, k])
    assert -lam[0].real / abs(lam[0]) == pytest.approx(eta / 2, rel=1e-12)


def test_rayleigh_beta_mesh_mode_complex_eigenvalues():
    """Cantilever mesh, C = beta K with beta = eta / omega_1 (eta = 0.5): the state-space
    (quadratic) eigenvalues give zeta_1 = eta / 2 exactly (tol 1e-8) and, for the
    second mode, zeta_2 = beta omega_2 / 2 (damping rising with frequency)."""
    eta = 0.5
    m, K, M, _, fixed = _cantilever()
    free = fe.free_dofs(m.n_dof, fixed)
    Kd, Md = K.toarray()[np.ix_(free, free)], M.toarray()[np.ix_(free, free)]
    w = np.sqrt(sla.eigh(Kd, Md, eigvals_only=True)[:2])
    beta = fe.rayleigh_beta(eta, w[0])
    _, _, _, C, _ = _cantilever(beta_s=beta)
    Cd = C.toarray()[np.ix_(free, free)]
    n = len(free)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(Md, Kd), -np.linalg.solve(Md, Cd)]])
    lam = np.linalg.eigvals(A)
    for wi, zeta in [(w[0], eta / 2), (w[1], beta * w[1] / 2)]:
        li = lam[np.argmin(np.abs(np.abs(lam) - wi))]
        assert abs(li) == pytest.approx(wi, rel=1e-8)
        assert -li.real / abs(li) == pytest.approx(zeta, rel=1e-8)


def test_half_power_bandwidth_of_direct_frf():
    """Half-power width of the direct FRF: (f2 - f1) / (2 f_n) = zeta = eta / 2 for a
    1-DOF (tol 0.5 %, the estimate is exact to O(zeta^2)) and for the first mode of
    a cantilever mesh (tol 3 %, other modes add background), eta = 0.02."""
    eta = 0.02
    k, m = 300e6, 162.0
    wn = np.sqrt(k / m)
    K, M, C = _sdof(m, k, fe.rayleigh_beta(eta, wn) * k)
    f = np.linspace(0.97, 1.03, 1201) * wn / (2 * np.pi)
    assert _half_power_zeta(f, fe.frf_direct(K, M, C, f, [0], [0])[:, 0, 0]) == pytest.approx(eta / 2, rel=0.005)
    mesh, K, M, _, fixed = _cantilever()
    f1 = fe.modal(K, M, n_modes=1, fixed_dofs=fixed).freqs_hz[0]
    _, K, M, C, _ = _cantilever(beta_s=fe.rayleigh_beta(eta, 2 * np.pi * f1))
    tip = fe.dofs(mesh.node_sets["x_max"][:1], (2,))  # first mode: vertical or lateral
    tip_y = fe.dofs(mesh.node_sets["x_max"][:1], (1,))
    f = np.linspace(0.97, 1.03, 601) * f1
    H = fe.frf_direct(K, M, C, f, np.r_[tip, tip_y], np.r_[tip, tip_y], fixed)
    Hd = H[:, 1, 1] if np.abs(H[:, 1, 1]).max() > np.abs(H[:, 0, 0]).max() else H[:, 0, 0]
    assert _half_power_zeta(f, Hd) == pytest.approx(eta / 2, rel=0.03)


def _half_power_zeta(f, H):
    a = np.abs(H)
    i = int(np.argmax(a))
    lvl = a[i] / np.sqrt(2)
    lo = np.interp(lvl, a[:i + 1], f[:i + 1])
    hi = np.interp(lvl, a[i:][::-1], f[i:][::-1])
    return (hi - lo) / (2 * f[i])


def test_damping_assembled_per_material():
    """C = sum_m beta_m K_m: a two-material mesh's C equals beta_0 K(material 0 only)
    + beta_1 K(material 1 only), assembled separately (tol 1e-12 relative)."""
    m = fe.box_mesh((1.0, 0.2, 0.2), (4, 1, 1))
    ids = np.array([0, 0, 1, 1])
    m = fe.HexMesh(m.nodes_m, m.elements, ids, m.node_sets)
    mats = [fe.Material(E_PA, NU, RHO, 1e-5), fe.Material(1e8, 0.45, 1200.0, 3e-4)]
    _, _, C = fe.assemble(m, mats)
    soft0 = [fe.Material(E_PA, NU, RHO), fe.Material(1e8, 0.45, 1200.0)]
    parts = []
    for keep in (0, 1):
        sub = fe.HexMesh(m.nodes_m, m.elements[ids == keep], np.full((ids == keep).sum(), keep), {})
        parts.append(fe.assemble(sub, soft0)[0])
    ref = 1e-5 * parts[0] + 3e-4 * parts[1]
    assert abs(C - ref).max() < 1e-12 * abs(ref).max()


# ---------------------------------------------------------------- static and modal
def test_static_solver_reuses_factorisation_and_balances_reactions():
    """Two load cases in one solve equal separate solves (1e-12), and the reactions
    balance the applied load (equilibrium, 1e-9 relative)."""
    m, K, _, _, fixed = _cantilever((8, 1, 2))
    F = np.zeros((m.n_dof, 2))
    F[fe.dofs(m.node_sets["x_max"], (2,)), 0] = -100.0
    F[fe.dofs(m.node_sets["x_max"], (1,)), 1] = 50.0
    s = fe.StaticSolver(K, fixed)
    U = s.solve(F)
    assert np.allclose(U[:, 1], s.solve(F[:, 1]), rtol=0, atol=1e-12 * np.abs(U).max())
    R = s.reactions(U, F)
    Rfull = np.zeros_like(F)
    Rfull[s.fixed] = R
    tot = (Rfull + F).reshape(-1, 3, 2).sum(axis=0)
    assert np.abs(tot).max() < 1e-9 * np.abs(F).sum()


@pytest.mark.parametrize("ordering", ["mmd", "rcm", "colamd"])
def test_modal_up_to_cutoff_matches_dense_eigensolver(ordering):
    """modal(f_max_hz=...) returns every mode below the cut-off: count and
    frequencies equal those of the dense generalized eigensolver (scipy.linalg.eigh),
    tol 1e-8 relative; modes are mass-normalised (1e-10)."""
    m, K, M, _, fixed = _cantilever((8, 1, 2))
    free = fe.free_dofs(m.n_dof, fixed)
    lam = sla.eigh(K.toarray()[np.ix_(free, free)], M.toarray()[np.ix_(free, free)], eigvals_only=True)
    f_dense = np.sqrt(lam) / (2 * np.pi)
    f_cut = 0.5 * (f_dense[24] + f_dense[25])
    b = fe.modal(K, M, n_modes=6, f_max_hz=f_cut, fixed_dofs=fixed, ordering=ordering)
    assert len(b.freqs_hz) == 25
    assert b.freqs_hz == pytest.approx(f_dense[:25], rel=1e-8)
    assert np.allclose(b.modes.T @ (M @ b.modes), np.eye(25), atol=1e-10)


# ---------------------------------------------------------------- FRF
def test_modal_frf_matches_direct_frf_below_cutoff():
    """Cantilever 20x2x4, C = beta K (eta = 0.1 at the first mode): receptance by modal
    superposition (modes to 3 kHz, static correction with the residual damped by
    beta) against direct solution of (K + i w C - w^2 M); vertical point and transfer
    receptance, 10 Hz to 3 kHz; max relative difference < 1 % (measured 0.5 %)."""
    m, K, M, _, fixed = _cantilever((20, 2, 4), dims=(1.0, 0.05, 0.08))
    w1 = 2 * np.pi * fe.modal(K, M, n_modes=1, fixed_dofs=fixed).freqs_hz[0]
    beta = fe.rayleigh_beta(0.1, w1)
    _, K, M, C, _ = _cantilever((20, 2, 4), beta, dims=(1.0, 0.05, 0.08))
    f_cut = 3000.0
    basis = fe.modal(K, M, f_max_hz=f_cut, fixed_dofs=fixed)
    X = m.nodes_m
    tip = np.flatnonzero((np.abs(X[:, 0] - 1.0) < 1e-9) & (np.abs(X[:, 1] - 0.025) < 1e-9) & (np.abs(X[:, 2] - 0.08) < 1e-9))
    mid = np.flatnonzero((np.abs(X[:, 0] - 0.5) < 1e-9) & (np.abs(X[:, 2]) < 1e-9))[:1]
    inp, out = fe.dofs(tip, (2,)), fe.dofs(np.r_[tip, mid], (2,))
    f = np.linspace(10.0, f_cut, 60)
    Hd = fe.frf_direct(K, M, C, f, inp, out, fixed)
    Hm = fe.frf_modal(basis, f, inp, out, fe.modal_damping_ratios(basis, C), fe.StaticSolver(K, fixed), beta)
    assert np.max(np.abs(Hm - Hd) / np.abs(Hd)) < 0.01


# ---------------------------------------------------------------- time integration
def _sdof_step_exact(t, F0, k, wn, zeta):
    wd = wn * np.sqrt(1 - zeta ** 2)
    return F0 / k * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta ** 2) * np.sin(wd * t)))


def test_newmark_sdof_step_response_closed_form():
    """Damped 1-DOF under a step load (zeta = 0.05, 10 Hz, 3 periods): Newmark average
    acceleration with dt = T/100 within 0.5 % of the closed form (Chopra eq. 4.3.x)
    relative to the peak; error ratio on halving dt in [3.5, 4.5] (second order)."""
    m, fn, zeta, F0 = 2.0, 10.0, 0.05, 100.0
    wn = 2 * np.pi * fn
    k = m * wn ** 2
    K, M, C = _sdof(m, k, 2 * zeta * wn * m)
    errs = []
    for n_per_T in (100, 200):
        dt = 1 / fn / n_per_T
        n_t = 3 * n_per_T + 1
        th = fe.newmark(K, M, C, np.full((1, n_t), F0), dt, [0])
        exact = _sdof_step_exact(th.t_s, F0, k, wn, zeta)
        errs.append(np.abs(th.u_m[:, 0] - exact).max() / np.abs(exact).max())
    assert errs[0] < 0.005
    assert 3.5 < errs[0] / errs[1] < 4.5


def test_exact_modal_integrator_sdof():
    """First-order-hold modal integration is exact for piecewise-linear loads: a 1-DOF
    under a step (closed form) and under a ramp (closed form u = F'/k (t - sin(wn t)/wn),
    undamped), both to 1e-9 relative, with a large step dt = T/7."""
    m, fn, zeta = 1.5, 20.0, 0.05
    wn = 2 * np.pi * fn
    k = m * wn ** 2
    basis = fe.ModalBasis(np.array([fn]), np.array([wn ** 2]), np.array([[1 / np.sqrt(m)]]), np.zeros(0, int))
    dt = 1 / fn / 7
    t = np.arange(40) * dt
    th = fe.modal_time_history(basis, np.full((1, len(t)), 50.0), dt, [0], [zeta])
    ex = _sdof_step_exact(t, 50.0, k, wn, zeta)
    assert np.abs(th.u_m[:, 0] - ex).max() < 1e-9 * np.abs(ex).max()
    th = fe.modal_time_history(basis, (1e3 * t)[None], dt, [0], [0.0])
    ex = 1e3 / k * (t - np.sin(wn * t) / wn)
    assert np.abs(th.u_m[:, 0] - ex).max() < 1e-9 * np.abs(ex).max()


def test_moving_load_newmark_vs_modal_vs_fryba():
    """10 kN moving at 50 m/s over a simply supported 2 m steel beam (40x2x2 hexahedra,
    supports on the bottom edges): peak mid-span deflection by Newmark (full system,
    dt = T1/200) and by modal superposition (modes to 4 kHz, static correction)
    agree within 2 % (measured 0.04 %); both within 3 % of Fryba's series solution
    for an Euler-Bernoulli beam (Fryba 1972, ch. 1; measured 1.3 %, shear and support
    offset soften the solid beam)."""
    L, b, h, v, P = 2.0, 0.05, 0.1, 50.0, 1e4
    m = fe.box_mesh((L, b, h), (40, 2, 2))
    X = m.nodes_m
    K, M, C = fe.assemble(m, [STEEL])
    bot = lambda x0: np.flatnonzero((np.abs(X[:, 0] - x0) < 1e-9) & (X[:, 2] < 1e-9))
    fixed = np.concatenate([fe.dofs(bot(0), (0, 2)), fe.dofs(bot(L), (2,)),
                            fe.dofs(bot(0)[:1], (1,)), fe.dofs(bot(L)[:1], (1,))])
    basis = fe.modal(K, M, f_max_hz=4000, fixed_dofs=fixed)
    top = np.flatnonzero((np.abs(X[:, 1] - b / 2) < 1e-9) & (np.abs(X[:, 2] - h) < 1e-9))
    top = top[np.argsort(X[top, 0])]
    xs = X[top, 0]
    dt = 1 / basis.freqs_hz[0] / 200
    t = np.arange(0, L / v + 0.02, dt)
    xp = v * t
    on = xp <= L
    i = np.clip(np.searchsorted(xs, xp) - 1, 0, len(xs) - 2)
    s = (xp - xs[i]) / (xs[i + 1] - xs[i])
    F = sp.csc_matrix((np.r_[-P * (1 - s) * on, -P * s * on],
                       (np.r_[3 * top[i] + 2, 3 * top[i + 1] + 2], np.r_[np.arange(len(t)), np.arange(len(t))])),
                      shape=(m.n_dof, len(t)))
    mid = np.flatnonzero((np.abs(X[:, 0] - L / 2) < 1e-9) & (np.abs(X[:, 1] - b / 2) < 1e-9) & (np.abs(X[:, 2] - h / 2) < 1e-9))
    out = fe.dofs(mid, (2,))
    peak_nm = fe.newmark(K, M, C, F, dt, out, fixed).u_m.min()
    peak_md = fe.modal_time_history(basis, F, dt, out, None, fe.StaticSolver(K, fixed)).u_m.min()
    assert peak_md == pytest.approx(peak_nm, rel=0.02)
    EI = E_PA * b * h ** 3 / 12
    w1 = np.pi ** 2 / L ** 2 * np.sqrt(EI / (RHO * b * h))
    Om = np.pi * v / L
    al = Om / w1
    tt = t[on]
    j = np.arange(1, 80)[:, None]
    w = (2 * P * L ** 3 / (np.pi ** 4 * EI)) * np.sum(
        (np.sin(j * Om * tt) - al / j * np.sin(j ** 2 * w1 * tt)) * np.sin(j * np.pi / 2) / (j ** 2 * (j ** 2 - al ** 2)), axis=0)
    assert -peak_nm == pytest.approx(w.max(), rel=0.03)


def _foh_by_expm(w, z, h):
    """Reference: the augmented-system matrix exponential [q, q', p, p'] (Franklin,
    Powell & Workman sec. 6.3), one mode at a time."""
    out = []
    for wi, zi in zip(w, z):
        A = np.zeros((4, 4))
        A[0, 1], A[1, 0], A[1, 1], A[1, 2], A[2, 3] = 1.0, -wi ** 2, -2 * zi * wi, 1.0, 1.0
        E = sla.expm(A * h)
        out.append((E[:2, :2], E[:2, 2] - E[:2, 3] / h, E[:2, 3] / h))
    return [np.array(v) for v in zip(*out)]


def test_foh_closed_form_matches_matrix_exponential():
    """The closed-form underdamped FOH propagators (sdof_foh_coefficients) equal the
    augmented matrix exponential to 1e-10 relative entry by entry, over 0.5 Hz..20 kHz
    (80 Hz, w h = 0.05 at 1e-4 s, is the branch edge), zeta 0..0.99,
    rigid-body (w = 0), critically and over-damped modes (those take the expm branch),
    at the FE passage step 1e-4 s and a coarse 1e-2 s."""
    from pipeline.fe.solve import sdof_foh_coefficients
    # undamped 1.07 kHz: not a whole or half number of cycles in 1e-2 s, where sin(w h)
    # entries are round-off zeros that no relative tolerance can compare
    f = np.array([0.0, 0.5, 10.0, 1e2, 1.07e3, 3e3, 2e4, 1e3, 1e3, 50.0, 80.0, 81.0])
    z = np.array([0.0, 0.02, 0.3, 0.05, 0.0, 0.99, 0.2, 1.0, 2.5, 0.999, 0.3, 0.3])
    for h in (1e-4, 1e-2):
        got = sdof_foh_coefficients(2 * np.pi * f, z, h)
        ref = _foh_by_expm(2 * np.pi * f, z, h)
        for g, r in zip(got, ref):
            # entry by entry (the q row of Gd/h is ~h/3 of the q' row); round-off zeros
            # (sin of whole cycles) are compared against 1e-14 of the mode's largest entry
            scale = np.max(np.abs(r), axis=tuple(range(1, r.ndim)), keepdims=True)
            np.testing.assert_array_less(np.abs(g - r), 1e-10 * np.abs(r) + 1e-14 * scale)


# ---------------------------------------------------------------- blocked substitution
def _two_material_block():
    """A 3-D solid of steel on a soft layer (a rail-on-pad-like stiffness contrast),
    clamped at its base: an SPD K whose LU has supernodes of many sizes."""
    m = fe.box_mesh((0.4, 0.1, 0.1), (8, 3, 4))
    c = m.nodes_m[m.elements].mean(axis=1)
    m = fe.HexMesh(m.nodes_m, m.elements, (c[:, 2] < 0.03).astype(np.int64), m.node_sets)
    K, _, _ = fe.assemble(m, [STEEL, fe.Material(2e8, 0.3, 1000.0)])
    return K, fe.dofs(m.node_sets["z_min"])


@pytest.mark.parametrize("ordering", ["mmd", "rcm"])
def test_solve_columns_equals_superlu_solve(ordering):
    """Factor.solve_columns (blocked supernodal substitution on SuperLU's L and U)
    against Factor.solve (SuperLU's own substitution) on the same factorisation, for a
    dense random block and for unit vectors (static columns, Woodbury vectors).
    Reference: Factor.solve; tolerance 1e-12 relative to each column's largest entry
    (measured ~1e-15 here, ~1e-14 on the 42 594-DOF default model)."""
    K, fixed = _two_material_block()
    free = fe.free_dofs(K.shape[0], fixed)
    Kf = K.tocsr()[free][:, free]
    f = fe.factorize(Kf, ordering)
    rng = np.random.default_rng(3)
    n = Kf.shape[0]
    E = np.zeros((n, 40))
    E[rng.choice(n, 40, replace=False), np.arange(40)] = 1.0
    for B in (rng.standard_normal((n, 13)), E):
        X, X0 = f.solve_columns(B), f.solve(B)
        err = np.abs(X - X0).max(axis=0) / np.abs(X0).max(axis=0)
        assert err.max() < 1e-12
    assert np.abs(Kf @ X - E).max() < 1e-9        # and it solves K X = E
    # a single column and complex factors take solve() unchanged
    np.testing.assert_array_equal(f.solve_columns(E[:, :1]), f.solve(E[:, :1]))


def test_supernodal_substitution_with_uneven_factor_patterns():
    """The conversion of SuperLU's factors drops numerical zeros of L and U
    independently, so U^T's pattern can differ from L's by a few entries (7 of 7.1
    million on the default model). Here: the factors of a real matrix with entries
    deleted from L (so U has entries outside L's pattern) and from U (so U rows lack
    entries of the pattern). Reference: dense triangular solves with the same
    modified L and U (scipy.linalg.solve_triangular); tolerance 1e-12 relative."""
    from types import SimpleNamespace
    from pipeline.fe.solve import SupernodalSubstitution

    K, fixed = _two_material_block()
    free = fe.free_dofs(K.shape[0], fixed)
    lu = fe.factorize(K.tocsr()[free][:, free])._lu
    L, U = sp.csc_matrix(lu.L).tolil(), sp.csc_matrix(lu.U).tolil()
    rng = np.random.default_rng(5)
    n = L.shape[0]
    Lc, Uc = sp.coo_matrix(L), sp.coo_matrix(U)
    offl = np.flatnonzero(Lc.row > Lc.col)
    offu = np.flatnonzero(Uc.row < Uc.col)
    for k in rng.choice(offl, 25, replace=False):
        L[Lc.row[k], Lc.col[k]] = 0.0
    for k in rng.choice(offu, 25, replace=False):
        U[Uc.row[k], Uc.col[k]] = 0.0
    L, U = sp.csc_matrix(L), sp.csc_matrix(U)
    L.eliminate_zeros()
    U.eliminate_zeros()
    fake = SimpleNamespace(L=L, U=U, perm_r=lu.perm_r, perm_c=lu.perm_c)
    B = rng.standard_normal((n, 7))
    X = SupernodalSubstitution(fake).solve(B)
    Y = np.empty_like(B)
    Y[lu.perm_r] = B
    Y = sla.solve_triangular(L.toarray(), Y, lower=True, unit_diagonal=True)
    Y = sla.solve_triangular(U.toarray(), Y, lower=False)
    ref = Y[lu.perm_c]
    assert np.abs(X - ref).max() < 1e-12 * np.abs(ref).max()
