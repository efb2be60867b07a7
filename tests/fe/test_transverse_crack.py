"""Transverse crack as a cracked-beam section (pipeline.faults.structural.transverse_crack_fault)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.faults import structural as fl
from pipeline.fe import reanalysis as ra
from pipeline.fe.assembly import element_stiffness, material_arrays
from pipeline.fe import hex8
from tests.fe.test_faults import _load
from tests.fe.test_passage import small_case


def _ostachowicz_krawczuk(alpha):
    """Polynomial fit of the single-edge crack's bending compliance function
    (Ostachowicz, W. M. & Krawczuk, M., 1991, J. Sound Vib. 150(2), 191-201, eq. for
    bending; the same f as Dimarogonas' rotational spring, fitted for a/h <= 0.5)."""
    a = np.asarray(alpha, float)
    return (0.6384 * a**2 - 1.035 * a**3 + 3.7201 * a**4 - 5.1773 * a**5 + 7.553 * a**6
            - 7.332 * a**7 + 2.4909 * a**8)


@pytest.mark.parametrize("alpha", [0.05, 0.1, 0.2, 0.3, 0.4, 0.5])
def test_compliance_integral_against_polynomial(alpha):
    """f(a/h) from Tada's stress intensity factor against Ostachowicz & Krawczuk's fit
    (an independent fit of the same compliance); tolerance 3 % to a/h = 0.4, 5 % at 0.5
    (measured -0.8 ... -2.5 %, +4.6 % at 0.5: the fit's end)."""
    tol = 0.03 if alpha <= 0.4 else 0.05
    assert fl.crack_compliance_integral(alpha) == pytest.approx(float(_ostachowicz_krawczuk(alpha)), rel=tol)


def test_slab_factor_limits():
    """phi -> 1 for a shallow crack as 1 - 6 pi (1 - nu^2) (h / L) (1.122^2 / 2) (a/h)^2
    (F(0) = 1.122, the edge crack's free-surface factor; 1 % at a/h = 0.01), falls
    monotonically with depth, and tends to 0 as the section breaks."""
    h, L, nu = 0.172, 0.075, 0.3
    a = 0.01 * h
    small = 1 - 6 * np.pi * (1 - nu**2) * (h / L) * 0.5 * 1.1215**2 * (a / h) ** 2
    assert fl.cracked_slab_factor(a, h, L, nu) == pytest.approx(small, rel=1e-3)
    phis = [fl.cracked_slab_factor(d * h, h, L, nu) for d in (0.05, 0.1, 0.2, 0.4, 0.6, 0.8)]
    assert all(p1 < p0 for p0, p1 in zip(phis, phis[1:]))
    assert fl.cracked_slab_factor(0.95 * h, h, L, nu) < 0.01
    with pytest.raises(ValueError, match="a/h"):
        fl.crack_compliance_integral(1.0)


def test_fe_change_is_one_slab_scaled_by_phi():
    """On the 6-bay FE track: the change touches exactly the rail elements whose x-extent
    contains x, and dK = (phi - 1) K_e on them (phi from the rail's height and the
    slab's length; tolerance 1e-10 relative)."""
    m, _, _ = small_case()
    x = float(m.sleeper_x_m[3] + 0.27)
    ch = fl.transverse_crack_fault(m, x, depth_m=0.03, rail=0)
    X = m.mesh.nodes_m[m.mesh.elements[ch.element_ids]]
    assert np.all(X[:, :, 0].min(axis=1) <= x + 1e-9) and np.all(X[:, :, 0].max(axis=1) > x)
    assert len(np.unique(np.round(X[:, :, 0].min(axis=1), 9))) == 1
    p = ch.params
    E, nu, _, _ = material_arrays(m.mesh, m.materials)
    e = ch.element_ids
    Ke = element_stiffness(X, hex8.isotropic_elasticity(E[e], nu[e]))
    phi = fl.cracked_slab_factor(0.03, p["height_m"], p["slab_length_m"], float(np.median(nu[e])))
    assert p["modulus_factor"] == pytest.approx(phi, rel=1e-12)
    # assembled dK against (phi - 1) sum K_e: compare the traces (the assembly adds blocks)
    assert np.trace(ch.dK_N_per_m) == pytest.approx((phi - 1) * np.einsum("eii->", Ke), rel=1e-10)


def test_deeper_crack_softer_rail_and_bad_depth():
    """Static deflection under a 100 kN wheel at the crack grows with depth (0 < 5 mm <
    20 mm < 60 mm), and a crack deeper than 0.9 of the rail's height is refused."""
    m, st, _ = small_case()
    x = float(m.sleeper_x_m[3] + 0.27)
    F, node, _ = _load(m, x)
    dz = [st.static_solve(F)[3 * node + 2].mean()]
    for d in (0.005, 0.02, 0.06):
        dz.append(ra.reanalysis(st, fl.transverse_crack_fault(m, x, d)).static_solve(F)[3 * node + 2].mean())
    assert all(b < a for a, b in zip(dz, dz[1:]))       # downward displacement grows
    h = fl.transverse_crack_fault(m, x, 0.01).params["height_m"]
    with pytest.raises(ValueError, match="height"):
        fl.transverse_crack_fault(m, x, 0.95 * h)
    with pytest.raises(ValueError, match="outside"):
        fl.transverse_crack_fault(m, 100.0, 0.01)
