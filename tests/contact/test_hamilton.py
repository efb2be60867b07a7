"""Half-space stresses of a Hertz patch with traction (pipeline.contact.hamilton).

References: Hamilton, Proc. IMechE 197C (1983) 53-59 (circle, closed form); Johnson,
Contact Mechanics (1985) eq. 3.45 (axis), sec. 3.6 (ellipse axis), sec. 7.2 (surface
stresses of the traction q0 sqrt(1 - r^2/a^2): sigma_x = -(4 + nu) pi q0 x / (8 a),
sigma_y = -3 pi nu q0 x / (8 a), trailing-edge tension p0 [(1 - 2 nu)/3 + (4 + nu) pi mu / 8]),
sec. 4.2 (line contact orthogonal shear 0.25 p0 at z = 0.5 b).
"""

import numpy as np
import pytest

from pipeline.contact.hamilton import (dang_van, hamilton_normal_stress, patch_stress, point_load_stress,
                                       principal_shear_Pa, rolling_profile, von_mises_Pa)
from pipeline.contact.subsurface import subsurface_stress

NU = 0.3


def test_hamilton_mu0_axis_equals_johnson_closed_form():
    z = np.linspace(0.0, 3.0, 301)
    h = hamilton_normal_stress(0 * z, 0 * z, z, 1.0, 1.0, NU)
    j = subsurface_stress(1.0, 1.0, 1.0, z, NU)
    np.testing.assert_allclose(h[:, 0], j.sigma_x_Pa, atol=1e-12)
    np.testing.assert_allclose(h[:, 1], j.sigma_y_Pa, atol=1e-12)
    np.testing.assert_allclose(h[:, 2], j.sigma_z_Pa, atol=1e-12)
    tau = principal_shear_Pa(h)
    i = int(np.argmax(tau))
    # published: tau_max = 0.31 p0 at z = 0.48 a (nu = 0.3)
    assert tau[i] == pytest.approx(0.31, abs=0.002)
    assert z[i] == pytest.approx(0.48, abs=0.011)


def test_hamilton_off_axis_equals_boussinesq_quadrature():
    """Two independent routes to the circle's field: Hamilton's explicit equations and
    the quadrature of Boussinesq's point-load solution; agree to 1e-8 p0 below 0.1 a."""
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.uniform(-2, 2, 120), rng.uniform(-2, 2, 120), rng.uniform(0.1, 2, 120)])
    q = patch_stress(P, 1.0, 1.0, 1.0, 0.0, 0.0, NU, n_t=64, n_theta=128)
    h = hamilton_normal_stress(P[:, 0], P[:, 1], P[:, 2], 1.0, 1.0, NU)
    np.testing.assert_allclose(q, h, atol=1e-8)


def test_ellipse_axis_quadrature_equals_johnson_elliptic_closed_form():
    a, b, p0 = 7.0e-3, 1.5e-3, 1.86e9       # the default hotspot's gauge-corner patch
    z = np.linspace(0.02, 5.0, 60) * b
    q = patch_stress(np.column_stack([0 * z, 0 * z, z]), a, b, p0, 0.0, 0.0, NU)
    j = subsurface_stress(a, b, p0, z, NU)
    for k, ref in enumerate((j.sigma_x_Pa, j.sigma_y_Pa, j.sigma_z_Pa)):
        np.testing.assert_allclose(q[:, k], ref, atol=1e-4 * p0)


def test_point_loads_are_in_equilibrium():
    """div sigma = 0 (central differences) for Boussinesq and Cerruti in x and y."""
    rng = np.random.default_rng(5)
    P = np.column_stack([rng.uniform(-1, 1, 30), rng.uniform(-1, 1, 30), rng.uniform(0.3, 1.5, 30)])
    h = 1e-5
    for f in ((0, 0, 1.0), (1.0, 0, 0), (0, 1.0, 0)):
        div = np.zeros((len(P), 3))
        # rows of the tensor: (xx, xy, zx), (xy, yy, yz), (zx, yz, zz)
        rows = ((0, 3, 5), (3, 1, 4), (5, 4, 2))
        for ax in range(3):
            e = np.zeros(3)
            e[ax] = h
            sp_ = point_load_stress(*(P + e).T, *f, NU)
            sm = point_load_stress(*(P - e).T, *f, NU)
            d = (sp_ - sm) / (2 * h)
            for i in range(3):
                div[:, i] += d[:, rows[i][ax]]
        scale = np.abs(point_load_stress(*P.T, *f, NU)).max(axis=1, keepdims=True) / P[:, 2:3]
        assert np.abs(div / scale).max() < 1e-6, f


def _surface(mu, points, n=300):
    """Stress of the traction part extrapolated to z = 0 from z = 0.02 a and 0.04 a."""
    out = []
    for z in (0.02, 0.04):
        P = np.column_stack([points, np.full(len(points), z)])
        out.append(patch_stress(P, 1.0, 1.0, 1.0, mu, 0.0, NU, n_t=n, n_theta=2 * n)
                   - patch_stress(P, 1.0, 1.0, 1.0, 0.0, 0.0, NU, n_t=n, n_theta=2 * n))
    return 2 * out[0] - out[1]


def test_surface_stress_with_traction_is_hamiltons():
    mu = 0.3
    pts = np.array([[0.5, 0.0], [-0.5, 0.0], [0.3, 0.2], [-0.8, 0.1]])
    s = _surface(mu, pts)
    x = pts[:, 0]
    np.testing.assert_allclose(s[:, 0], -(4 + NU) * np.pi / 8 * mu * x, atol=2e-3 * mu)
    np.testing.assert_allclose(s[:, 1], -3 * np.pi * NU / 8 * mu * x, atol=2e-3 * mu)
    # the traction itself: sigma_zx at the surface = -q (traction on the body along +x);
    # the extrapolation is least accurate near the edge, where q has its sqrt root
    np.testing.assert_allclose(s[:, 5], -mu * np.sqrt(1 - (pts ** 2).sum(axis=1)), atol=7e-3 * mu)
    # trailing edge (x = -a): the normal part (1 - 2 nu)/3 p0 plus (4 + nu) pi mu / 8 p0
    edge = hamilton_normal_stress(-1.0 - 1e-9, 0.0, 0.0, 1.0, 1.0, NU)[0] + (4 + NU) * np.pi / 8 * mu
    assert edge == pytest.approx((1 - 2 * NU) / 3 + (4 + NU) * np.pi * mu / 8, rel=1e-6)


def test_line_contact_limit_of_the_rolling_orthogonal_shear():
    """A patch 20 times wider than long rolls like a line contact: orthogonal shear
    amplitude 0.25 p0 at z = 0.5 a (Johnson 1985 sec. 4.2), within 2 %."""
    a = 1.0
    z = np.linspace(0.35, 0.65, 7)
    prof = rolling_profile(a, 20.0 * a, 1.0, z, n_x=41, x_range=1.5, n_t=96, n_theta=384)
    i = int(np.argmax(prof.orthogonal_shear_amplitude_Pa))
    assert prof.orthogonal_shear_amplitude_Pa[i] == pytest.approx(0.25, rel=0.02)
    assert z[i] == pytest.approx(0.5, abs=0.05)


def test_dang_van_of_a_pure_alternating_shear():
    t = np.linspace(0, 2 * np.pi, 73)
    hist = np.zeros((len(t), 6))
    hist[:, 5] = 100e6 * np.sin(t)
    dv, tau = dang_van(hist, alpha=0.3)
    assert tau == pytest.approx(100e6, rel=1e-9)
    assert dv == pytest.approx(100e6, rel=1e-9)            # no hydrostatic part
    hist[:, :3] = -50e6                                     # constant compression lowers it
    dv2, _ = dang_van(hist, alpha=0.3)
    assert dv2 == pytest.approx(100e6 - 0.3 * 50e6, rel=1e-9)


def test_von_mises_of_uniaxial_and_shear():
    assert von_mises_Pa([1.0, 0, 0, 0, 0, 0]) == pytest.approx(1.0)
    assert von_mises_Pa([0, 0, 0, 0, 0, 1.0]) == pytest.approx(np.sqrt(3))


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="z > 0"):
        patch_stress([[0, 0, 0.0]], 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="a_m"):
        hamilton_normal_stress(0, 0, 1, -1.0, 1.0, NU)
