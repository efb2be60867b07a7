"""Responses at points (displacement/strain operator, stress, time series) and the
subsurface stress under the wheel."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from pipeline import fe
from pipeline.fe import passage as ps
from pipeline.fe import structure as fs
from pipeline.fe import wheel_input as wi
from pipeline.fe import response as rs
from pipeline.track.dynamics import rail_section_forces
from tests.fe.test_passage import (E_STEEL, SEC, beam_track, foot_points, irregularity, mbs_input,
                                   section_properties, small_case)


def _static_wheel(m, st, x, Q=100e3):
    nodes, w = fs.contact_weights(m, [x])
    F = np.zeros(m.mesh.n_dof)
    F[3 * nodes[0] + 2] = -Q * w[0]
    return st.static_solve(F)


def test_operator_matches_strain_at_and_finite_differences():
    """S u equals pipeline.fe.strain_at (to round-off) and, for the plain trilinear
    element, the central finite difference of the interpolated displacement
    (reference: eps_xx = d u_x / dx, eps_zx = d u_x/dz + d u_z/dx; tolerance 1e-6 rel)."""
    m, st, _ = small_case()
    u = _static_wheel(m, st, m.sleeper_x_m[3] + 0.25)
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(1.0, 3.0, 20), rng.uniform(-0.005, 0.005, 20),
                           rng.uniform(0.01, 0.16, 20)])
    rp = rs.response_points(m.mesh, m.materials, pts)
    _, eps, _ = rs.static_point_response(rp, u)
    ref = fe.strain_at(m.mesh, m.materials, u, rp.element_ids, rp.xi)
    assert np.abs(eps - ref).max() < 1e-12 * np.abs(ref).max()
    rpf = rs.response_points(m.mesh, m.materials, pts, formulation="full")
    _, eps_f, _ = rs.static_point_response(rpf, u)
    h = 1e-6
    up = lambda d: rs.static_point_response(rs.response_points(m.mesh, m.materials, pts + d, formulation="full"), u)[0]
    dudx = (up([h, 0, 0]) - up([-h, 0, 0])) / (2 * h)
    dudz = (up([0, 0, h]) - up([0, 0, -h])) / (2 * h)
    assert np.allclose(eps_f[:, 0], dudx[:, 0], rtol=1e-6, atol=1e-6 * np.abs(eps_f[:, 0]).max())
    assert np.allclose(eps_f[:, 5], dudz[:, 0] + dudx[:, 2], rtol=1e-6, atol=1e-6 * np.abs(eps_f[:, 5]).max())


def test_uniaxial_bar_stress_and_strain_closed_form():
    """Bar 1 x 0.1 x 0.1 m, end face pulled with 1 MPa, other end on rollers:
    sigma_xx = 1 MPa, eps_xx = sigma/E, eps_yy = -nu sigma/E everywhere (tolerance 1e-9)."""
    mat = fe.Material(E_STEEL, 0.3, 7850.0)
    mesh = fe.box_mesh((1.0, 0.1, 0.1), (5, 2, 2))
    K, _, _ = fe.assemble(mesh, [mat])
    x0 = mesh.node_sets["x_min"]
    X = mesh.nodes_m
    corner = x0[np.argmin(X[x0, 1] + X[x0, 2])]
    edge_y = x0[(np.abs(X[x0, 2]) < 1e-12)]
    fixed = np.unique(np.r_[3 * x0, 3 * edge_y + 2, 3 * corner + 1, 3 * corner + 2])
    F = fe.face_load(mesh, mesh.node_sets["x_max"], (1e6, 0, 0), 0)
    u = fe.StaticSolver(K, fixed).solve(F)
    rp = rs.response_points(mesh, [mat], [[0.3, 0.03, 0.07], [0.81, 0.05, 0.01]])
    _, eps, sig = rs.static_point_response(rp, u)
    assert np.allclose(sig[:, 0], 1e6, rtol=1e-9)
    assert np.allclose(eps[:, 0], 1e6 / E_STEEL, rtol=1e-9)
    assert np.allclose(eps[:, 1], -0.3e6 / E_STEEL, rtol=1e-9)
    assert np.abs(sig[:, 1:]).max() < 1e-6 * 1e6


@pytest.mark.parametrize("where", ["sleeper", "midspan"])
def test_foot_strain_under_static_wheel_matches_beam_on_discrete_supports(where):
    """100 kN static wheel load over a sleeper and at mid-span. Reference: the two-layer
    discretely supported Timoshenko track (pipeline.track.dynamics, same A, I, pads,
    sleepers, ballast; 12 elements per bay): bending moment M under the load ->
    eps = M z_c / EI at the foot bottom. Tolerance 5 % (issue 5).
    Measured: 0.2 % over the sleeper, 3.4 % at mid-span (the FE spreads the load over
    one 0.1 m element and bears on 0.15 m long pads, the beam on points)."""
    m, st, _ = small_case()
    x = m.sleeper_x_m[3] + (0.0 if where == "sleeper" else 0.3)
    u = _static_wheel(m, st, x)
    rp = rs.response_points(m.mesh, m.materials, foot_points(m, [x]))
    _, eps, _ = rs.static_point_response(rp, u)
    tr = beam_track(m, 12)
    idx, w = tr.load_vector_indices_weights([x])
    Fb = np.zeros(tr.n_dof)
    np.add.at(Fb, idx[0], -100e3 * w[0])
    M, _ = rail_section_forces(tr, spla.spsolve(tr.K.tocsc(), Fb))
    _, zc, Iy, _ = section_properties()
    k = int(np.argmax(np.abs(M).ravel()))
    M_peak = M.ravel()[k]
    x_end = np.stack([tr.node_x_m[:-1], tr.node_x_m[1:]], axis=1).ravel()[k]
    assert abs(x_end - x) < 1e-9                      # the peak moment is under the load
    assert eps[0, 0] == pytest.approx(M_peak * zc / (E_STEEL * Iy), rel=0.05)


def test_subsurface_shear_peak_and_depth_match_hertz():
    """Static 100 kN wheel at mid-span: the combined (global FE + local Hertz) maximum
    principal shear below the contact and its depth agree with pipeline.contact's
    Hertzian solution (subsurface_stress of hertz_contact) within 10 % (the global
    bending/compression field, tens of MPa, shifts the Hertz peak of ~ 0.3 p0; elliptical
    patch from the radii 0.46 m and 0.3 m). Measured: 411 against 393 MPa (+4.5 %), both
    at 2.95 mm depth; the FE field alone peaks at 35 MPa."""
    from pipeline.contact import subsurface_stress
    m, st, _ = small_case()
    x = m.sleeper_x_m[3] + 0.3
    u = _static_wheel(m, st, x)
    w = wi.WheelParams()
    depth = np.linspace(0.0, 0.02, 401)
    prof = rs.subsurface_under_wheel(m.mesh, m.materials, u, x, 100e3, w, depth, z_top_m=SEC["height_m"])
    c = w.contact(100e3)
    h = subsurface_stress(float(c.a_m), float(c.b_m), float(c.p0_Pa), depth, 0.3)
    i = np.argmax(h.tau_max_Pa)
    tau, z = prof.peak()
    assert tau == pytest.approx(h.tau_max_Pa[i], rel=0.10)
    assert z == pytest.approx(depth[i], rel=0.10)
    assert prof.peak(total=False) == pytest.approx((h.tau_max_Pa[i], depth[i]), rel=1e-9)
    # the FE part alone is the global field: far smaller than the contact stress
    assert rs.principal_shear(prof.fe_stress_Pa).max() < 0.2 * h.tau_max_Pa[i]


def test_time_series_consistent_with_newmark_kinematics():
    """Observed rows of a Newmark passage obey the scheme's own identity
    u_{n+1} - u_n = dt (v_n + v_{n+1}) / 2 (average acceleration; tolerance 1e-8 of the
    displacement range), acceleration in m/s^2; the wide table carries every column."""
    m, st, _ = small_case()
    inp = mbs_input(0.005)
    pts = np.r_[foot_points(m, [m.sleeper_x_m[3]]), [[m.sleeper_x_m[3], 0.0, -0.1]]]
    rp = rs.response_points(m.mesh, m.materials, pts, names=["foot", "sleeper"])
    p = ps.simulate_fe_passage(m, inp, method="newmark", structure=st, observe=rp.operator,
                               irregularity=irregularity)
    r = rs.point_responses(p, rp)
    dt = np.diff(r.time_s)[:, None, None]
    du = np.diff(r.displacement_m, axis=0)
    dv = 0.5 * dt * (r.velocity_mps[1:] + r.velocity_mps[:-1])
    assert np.abs(du - dv).max() < 1e-8 * np.ptp(r.displacement_m)
    da = 0.5 * dt * (r.acceleration_mps2[1:] + r.acceleration_mps2[:-1])
    assert np.abs(np.diff(r.velocity_mps, axis=0) - da).max() < 1e-8 * np.ptp(r.velocity_mps)
    tab = r.table()
    assert len(tab.columns) == 1 + 2 * (9 + 12) and "sleeper_az_mps2" in tab and "foot_eps_xx" in tab


def test_response_points_reject_bad_points():
    """A point outside the mesh raises ValueError naming it."""
    m, _, _ = small_case()
    with pytest.raises(ValueError, match="points_m"):
        rs.response_points(m.mesh, m.materials, [[1.0, 0.5, 0.5]])
