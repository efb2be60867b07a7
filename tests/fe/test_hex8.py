"""Element-level verification of the 8-node hexahedron (pipeline.fe.hex8)."""

import numpy as np
import pytest

from pipeline import fe
from pipeline.fe import hex8

E_PA, NU, RHO = 210e9, 0.3, 7850.0
MAT = [fe.Material(E_PA, NU, RHO)]
FORMS = ("incompatible", "full")


def _distorted_element(seed=1, amp=0.2):
    """Unit cube with every node moved randomly by up to amp (still valid)."""
    rng = np.random.default_rng(seed)
    X = 0.5 * (hex8.NODE_XI + 1.0)
    return (X + rng.uniform(-amp, amp, X.shape))[None]


def _distorted_cube_mesh(n=3, seed=0, amp=0.12):
    """n^3 mesh of the unit cube with interior nodes displaced randomly."""
    m = fe.box_mesh((1, 1, 1), (n, n, n))
    rng = np.random.default_rng(seed)
    X = m.nodes_m.copy()
    interior = np.all((X > 1e-9) & (X < 1 - 1e-9), axis=1)
    X[interior] += rng.uniform(-amp / n, amp * 3 / n, (interior.sum(), 3))  # skewed, non-affine
    return fe.HexMesh(X, m.elements, m.material_ids, m.node_sets), interior


def test_shape_functions_partition_and_kronecker():
    """Reference: definition. sum N = 1 anywhere, N_a(x_b) = delta_ab; tol 1e-14."""
    xi = np.random.default_rng(0).uniform(-1, 1, (50, 3))
    assert np.allclose(hex8.shape_functions(xi).sum(axis=1), 1.0, atol=1e-14)
    assert np.allclose(hex8.shape_functions(hex8.NODE_XI), np.eye(8), atol=1e-14)


def test_shape_derivatives_match_finite_differences():
    """Reference: central finite differences, step 1e-6 (error ~1e-12); tol 1e-9."""
    xi = np.random.default_rng(1).uniform(-1, 1, (20, 3))
    h = 1e-6
    fd = np.stack([(hex8.shape_functions(xi + h * e) - hex8.shape_functions(xi - h * e)) / (2 * h)
                   for e in np.eye(3)], axis=-1)
    assert np.allclose(hex8.shape_derivatives(xi), fd, atol=1e-9)
    dP = hex8.bubble_derivatives(xi)
    P = lambda x: 1 - x ** 2
    fdP = np.stack([(P(xi + h * e) - P(xi - h * e)) / (2 * h) for e in np.eye(3)], axis=-1)
    assert np.allclose(dP, fdP, atol=1e-8)


@pytest.mark.parametrize("form", FORMS)
def test_rigid_body_modes_single_distorted_element(form):
    """Reference: a free solid has exactly 6 rigid-body modes. Eigenvalues 1..6 below
    1e-12 * max, the 7th above 1e-4 * max (no spurious zero-energy mode)."""
    K = hex8.stiffness(_distorted_element(), hex8.isotropic_elasticity(E_PA, NU), form)[0]
    assert np.allclose(K, K.T, rtol=0, atol=1e-12 * np.abs(K).max())
    lam = np.linalg.eigvalsh(K)
    assert np.all(np.abs(lam[:6]) < 1e-12 * lam[-1])
    assert lam[6] > 1e-4 * lam[-1]


@pytest.mark.parametrize("form", FORMS)
def test_rigid_body_modes_free_mesh(form):
    """Reference: exactly 6 zero eigenvalues for a free, connected distorted mesh
    (dense eigvalsh of K); tolerances as for one element."""
    m, _ = _distorted_cube_mesh(2)
    K, _, _ = fe.assemble(m, MAT, form)
    lam = np.linalg.eigvalsh(K.toarray())
    assert np.sum(np.abs(lam) < 1e-10 * lam[-1]) == 6
    assert lam[6] > 1e-5 * lam[-1]


@pytest.mark.parametrize("form", FORMS)
def test_patch_test_distorted_mesh(form):
    """Patch test (Irons; Taylor et al. 1976): a linear displacement field prescribed on
    the boundary of a distorted (non-affine) mesh is reproduced at the interior nodes,
    and the strain at random points in every element is the field's constant strain.
    Tolerance 1e-10 relative."""
    m, interior = _distorted_cube_mesh(3)
    rng = np.random.default_rng(3)
    A = rng.normal(size=(3, 3)) * 1e-3
    b = rng.normal(size=3) * 1e-3
    u_exact = (m.nodes_m @ A.T + b).reshape(-1)
    fixed = fe.dofs(np.flatnonzero(~interior))
    K, _, _ = fe.assemble(m, MAT, form)
    u = fe.StaticSolver(K, fixed).solve(np.zeros(m.n_dof), u_exact[fixed])
    assert np.abs(u - u_exact).max() < 1e-10 * np.abs(u_exact).max()
    eid = np.arange(len(m.elements))
    eps = fe.strain_at(m, MAT, u, eid, rng.uniform(-1, 1, (len(eid), 3)), form)
    S = 0.5 * (A + A.T)
    voigt = np.array([S[0, 0], S[1, 1], S[2, 2], 2 * S[0, 1], 2 * S[1, 2], 2 * S[0, 2]])
    assert np.abs(eps - voigt).max() < 1e-10 * np.abs(voigt).max()


def test_patch_test_force_driven():
    """Patch test, force form: uniform traction sigma_xx on the x faces of a distorted
    mesh, minimal supports, gives the uniform uniaxial strain sigma/E (and -nu sigma/E
    laterally) everywhere. Reference: Hooke's law; tol 1e-9 relative."""
    m, _ = _distorted_cube_mesh(3, seed=5)
    sigma = 1e6
    F = fe.face_load(m, m.node_sets["x_max"], (sigma, 0, 0), 0) - fe.face_load(m, m.node_sets["x_min"], (sigma, 0, 0), 0)
    X = m.nodes_m
    n0 = int(np.argmin(np.linalg.norm(X, axis=1)))
    n1 = int(np.argmin(np.linalg.norm(X - [0, 1, 0], axis=1)))
    n2 = int(np.argmin(np.linalg.norm(X - [0, 0, 1], axis=1)))
    fixed = np.concatenate([fe.dofs([n0]), fe.dofs([n1], (0, 2)), fe.dofs([n2], (0,))])
    K, _, _ = fe.assemble(m, MAT, "incompatible")
    u = fe.StaticSolver(K, fixed).solve(F)
    eid = np.arange(len(m.elements))
    eps = fe.strain_at(m, MAT, u, eid, np.zeros((len(eid), 3)))
    expect = np.array([1, -NU, -NU, 0, 0, 0]) * sigma / E_PA
    assert np.abs(eps - expect).max() < 1e-9 * sigma / E_PA


@pytest.mark.parametrize("form", FORMS)
def test_pure_bending_exact_for_incompatible_only(form):
    """Reference: 3-D elasticity solution of pure bending (Timoshenko & Goodier sec. 102):
    u_x = -k x z, u_y = nu k y z, u_z = k (x^2 + nu (z^2 - y^2)) / 2, prescribed on
    both end faces of a 4x1x1 element bar (lateral faces free); end moment E I k.
    The incompatible-mode element reproduces field and moment to 1e-10; the plain
    element locks (end moment > 1.5 E I k, parasitic shear)."""
    b, h = 0.1, 0.2
    m = fe.box_mesh((1.0, b, h), (4, 1, 1), origin_m=(0.0, -b / 2, -h / 2))
    k = 1e-3
    x, y, z = m.nodes_m.T
    u_exact = np.column_stack([-k * x * z, NU * k * y * z, 0.5 * k * (x ** 2 + NU * (z ** 2 - y ** 2))]).reshape(-1)
    ends = np.concatenate([m.node_sets["x_min"], m.node_sets["x_max"]])
    fixed = fe.dofs(ends)
    K, _, _ = fe.assemble(m, MAT, form)
    solver = fe.StaticSolver(K, fixed)
    u = solver.solve(np.zeros(m.n_dof), u_exact[fixed])
    R = np.zeros(m.n_dof)
    R[solver.fixed] = solver.reactions(u, np.zeros(m.n_dof))
    tip = m.node_sets["x_max"]
    moment = -np.sum(R.reshape(-1, 3)[tip, 0] * z[tip])
    moment_exact = E_PA * b * h ** 3 / 12 * k
    err = np.abs(u - u_exact).max() / np.abs(u_exact).max()
    if form == "incompatible":
        assert err < 1e-10
        assert moment == pytest.approx(moment_exact, rel=1e-10)
    else:
        assert moment > 1.5 * moment_exact


def test_consistent_mass_total_and_definiteness():
    """Reference: sum of a consistent mass matrix per direction = rho V (V from the
    divergence theorem on the hexahedron = sum of det J w); M positive definite."""
    X = _distorted_element()
    M = hex8.mass(X, RHO)[0]
    xi, w = hex8.gauss_points(2)
    V = np.sum(np.linalg.det(hex8.jacobian(X, hex8.shape_derivatives(xi)))[0] * w)
    ux = np.zeros(24)
    ux[0::3] = 1.0
    assert ux @ M @ ux == pytest.approx(RHO * V, rel=1e-13)
    assert np.linalg.eigvalsh(M)[0] > 0


def test_unit_cube_volume_exact():
    """Reference: Gauss det J quadrature of a parallelepiped equals its volume (1e-14)."""
    X = 0.5 * (hex8.NODE_XI + 1.0) @ np.array([[2.0, 0, 0], [0.3, 1.0, 0], [0, 0.2, 0.5]])
    xi, w = hex8.gauss_points(2)
    V = np.sum(np.linalg.det(hex8.jacobian(X[None], hex8.shape_derivatives(xi)))[0] * w)
    assert V == pytest.approx(2.0 * 1.0 * 0.5, rel=1e-14)


def test_bad_input_raises():
    """Inverted elements, bad materials and unknown formulations raise ValueError."""
    X = 0.5 * (hex8.NODE_XI + 1.0)
    inverted = X[[4, 5, 6, 7, 0, 1, 2, 3]][None]
    D = hex8.isotropic_elasticity(E_PA, NU)
    with pytest.raises(ValueError, match="det J"):
        hex8.stiffness(inverted, D)
    with pytest.raises(ValueError, match="nu"):
        hex8.isotropic_elasticity(E_PA, 0.5)
    with pytest.raises(ValueError, match="formulation"):
        hex8.stiffness(X[None], D, "reduced")


@pytest.mark.parametrize("form", FORMS)
def test_blocked_stiffness_equals_element_by_element(form):
    """Reference: the element stiffness and bubble recovery of each element computed alone
    (a block of one) and as part of 2.5 blocks of hex8.STIFFNESS_BLOCK elements (a second
    evaluation in the code); 1e-13 of the largest entry. The 3x3 inverse by the adjugate
    against LAPACK's inv and det, 1e-13. An inverted element in a later block is named by
    its number in the whole array."""
    rng = np.random.default_rng(5)
    n = int(2.5 * hex8.STIFFNESS_BLOCK)
    X = 0.5 * (hex8.NODE_XI + 1.0)
    X = X[None] * [0.2, 0.01, 0.03] + rng.uniform(-0.1, 0.1, (n, 8, 3)) * [0.2, 0.01, 0.03]
    D = hex8.isotropic_elasticity(rng.uniform(1e8, 2e11, n), rng.uniform(0.0, 0.45, n))
    K, R = hex8.stiffness(X, D, form, return_recovery=True)
    pick = [0, hex8.STIFFNESS_BLOCK - 1, hex8.STIFFNESS_BLOCK, n - 1]
    for e in pick:
        Ke, Re = hex8.stiffness(X[e:e + 1], D[e], form, return_recovery=True)
        assert np.abs(K[e] - Ke[0]).max() <= 1e-13 * np.abs(Ke).max()
        if form == "incompatible":
            assert np.abs(R[e] - Re[0]).max() <= 1e-13 * np.abs(Re).max()
        else:
            assert R is None and Re is None
    J = hex8.jacobian(X, hex8.shape_derivatives(hex8.gauss_points(2)[0]))
    Jinv, det = hex8.inverse_3x3(J)
    assert np.abs(Jinv - np.linalg.inv(J)).max() <= 1e-13 * np.abs(Jinv).max()
    assert np.abs(det / np.linalg.det(J) - 1).max() <= 1e-13
    bad = X.copy()
    bad[n - 3] = bad[n - 3][[4, 5, 6, 7, 0, 1, 2, 3]]
    with pytest.raises(ValueError, match=f"element {n - 3} has det J"):
        hex8.stiffness(bad, D, form)
