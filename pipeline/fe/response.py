"""Responses of the FE track at requested points, and subsurface stress under the wheel.

:func:`response_points` locates the points once (element and reference coordinates) and
builds one sparse operator S that maps the nodal displacement vector to, per point,
the displacement (3, trilinear interpolation) and the engineering strain (6, Voigt
[xx, yy, zz, xy, yz, zx]; B(xi) plus the recovered incompatible modes, the same
kinematics as :func:`pipeline.fe.strain.strain_at`). Passing ``S`` to
:func:`pipeline.fe.passage.simulate_fe_passage` as ``observe`` records S u, S v, S a
every step, so :func:`point_responses` returns displacement, velocity, acceleration
(m/s^2), strain and stress (sigma = D eps with the element's material) as time series
for the sensor stage.

:func:`subsurface_under_wheel` adds the local Hertzian half-space field
(:func:`pipeline.contact.subsurface_stress`, Johnson 1985 sec. 3.6) to the global FE
stress along the depth below the contact point: an FE mesh of a few mm cannot resolve a
contact patch of a few mm, the half-space solution cannot carry the rail's bending.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.sparse as sp

from pipeline.contact.subsurface import subsurface_stress
from pipeline.fe import hex8
from pipeline.fe.assembly import element_dofs, material_arrays
from pipeline.fe.mesh import HexMesh
from pipeline.fe.strain import locate, point_operators
from pipeline.fe.structure import rail_part

__all__ = ["ResponsePoints", "PointResponse", "SubsurfaceProfile", "response_points", "rail_response_points",
           "point_responses", "static_point_response", "subsurface_under_wheel",
           "principal_shear"]

ROWS_PER_POINT = 9  # ux, uy, uz, exx, eyy, ezz, gxy, gyz, gzx
STRAIN_NAMES = ("xx", "yy", "zz", "xy", "yz", "zx")


@dataclass(frozen=True)
class ResponsePoints:
    """Points located in the mesh with their linear response operator.

    Attributes
    ----------
    names : tuple of str
    points_m : ndarray (n_p, 3)
    element_ids : ndarray (n_p,)
    xi : ndarray (n_p, 3)
    operator : csr_matrix (9 n_p, n_dof)
        Rows 9p..9p+2 displacement (m per m), 9p+3..9p+8 strain (per m) of point p.
    elasticity_Pa : ndarray (n_p, 6, 6)
        D of the element containing each point.
    """

    names: tuple
    points_m: np.ndarray
    element_ids: np.ndarray
    xi: np.ndarray
    operator: sp.csr_matrix
    elasticity_Pa: np.ndarray

    @property
    def n_points(self) -> int:
        return len(self.names)


def response_points(mesh, materials, points_m, names=None,
                    formulation: str = "incompatible", element_ids=None) -> ResponsePoints:
    """Locate points once and build the displacement/strain operator (vectorised).

    Parameters
    ----------
    mesh : HexMesh
    materials : sequence of Material
    points_m : array (n_p, 3), m
    names : sequence of str, optional
        Default "p0", "p1", ...
    formulation : {"incompatible", "full"}
        The element formulation of the model.
    element_ids : array of int, optional
        Locate the points in these elements only (e.g. ``model.element_sets["switch_rail"]``:
        where two bodies touch, as the switch rail's planed face and the stock rail's
        gauge face, a point on the interface is read in the body it belongs to). The
        returned element ids are the mesh's.

    Returns
    -------
    ResponsePoints
        Reference: isoparametric interpolation u(xi) = N(xi) u_e and eps = (B + B_a R) u_e
        (Wilson et al. 1973 with Taylor's correction), as :func:`strain_at`.
    """
    p = np.atleast_2d(np.asarray(points_m, dtype=float))
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points_m must have shape (n, 3), got {np.shape(points_m)}")
    names = tuple(f"p{i}" for i in range(len(p))) if names is None else tuple(names)
    if len(names) != len(p):
        raise ValueError(f"names has {len(names)} entries for {len(p)} points")
    if element_ids is None:
        eid, xi = locate(mesh, p)
    else:
        sub = np.asarray(element_ids, dtype=np.int64)
        eid, xi = locate(HexMesh(mesh.nodes_m, mesh.elements[sub], mesh.material_ids[sub]), p)
        eid = sub[eid]
    X = mesh.nodes_m[mesh.elements[eid]]
    E, nu, _, _ = material_arrays(mesh, materials)
    D = hex8.isotropic_elasticity(E[eid], nu[eid])
    N, T = point_operators(X, xi, D, formulation)      # (n_p, n), (n_p, 6, 3 n)
    n = N.shape[1]
    Nu = np.zeros((len(p), 3, n, 3))
    for c in range(3):
        Nu[:, c, :, c] = N
    blk = np.concatenate([Nu.reshape(len(p), 3, 3 * n), T], axis=1)  # (n_p, 9, 3 n)
    cols = np.broadcast_to(element_dofs(mesh.elements[eid])[:, None, :], blk.shape)
    rows = np.broadcast_to((ROWS_PER_POINT * np.arange(len(p)))[:, None, None]
                           + np.arange(ROWS_PER_POINT)[None, :, None], blk.shape)
    S = sp.csr_matrix((blk.ravel(), (rows.ravel(), cols.ravel())),
                      shape=(ROWS_PER_POINT * len(p), mesh.n_dof))
    return ResponsePoints(names, p, eid, xi, S, D)


def rail_response_points(model, points_m, rail=0, names=None,
                         formulation: str = "incompatible") -> ResponsePoints:
    """:func:`response_points` of points on one rail body of a TrackFEModel.

    ``rail`` 0, 1 or "switch" (:func:`pipeline.fe.structure.rail_part`): the points are
    located in that body's elements only (element set "rail0", "rail1" or
    "switch_rail"), so a point on the switch rail's foot or web is read in the switch
    rail even where its section touches or overlaps the stock rail's bounding box.
    Raises ValueError if a point is outside that body's elements.
    """
    part = rail_part(model, rail)
    el = model.element_sets[part.element_set]
    return response_points(model.mesh, model.materials, points_m, names, formulation, element_ids=el)


@dataclass(frozen=True)
class PointResponse:
    """Time series at response points (SI; strain dimensionless, engineering shear).

    Attributes
    ----------
    time_s : (n_t,)
    names : tuple of str
    displacement_m, velocity_mps, acceleration_mps2 : (n_t, n_p, 3)
    strain : (n_t, n_p, 6)
    stress_Pa : (n_t, n_p, 6)
    """

    time_s: np.ndarray
    names: tuple
    displacement_m: np.ndarray
    velocity_mps: np.ndarray
    acceleration_mps2: np.ndarray
    strain: np.ndarray
    stress_Pa: np.ndarray

    def table(self) -> pd.DataFrame:
        """Wide table: time_s and one column per point and quantity (unit suffix)."""
        cols = {"time_s": self.time_s}
        for i, n in enumerate(self.names):
            for c, ax in enumerate("xyz"):
                cols[f"{n}_u{ax}_m"] = self.displacement_m[:, i, c]
                cols[f"{n}_v{ax}_mps"] = self.velocity_mps[:, i, c]
                cols[f"{n}_a{ax}_mps2"] = self.acceleration_mps2[:, i, c]
            for c, s in enumerate(STRAIN_NAMES):
                cols[f"{n}_eps_{s}"] = self.strain[:, i, c]
                cols[f"{n}_sigma_{s}_Pa"] = self.stress_Pa[:, i, c]
        return pd.DataFrame(cols)


def _split(points: ResponsePoints, Y):
    """(n_t, 9 n_p) -> displacement (n_t, n_p, 3), strain (n_t, n_p, 6)."""
    Y = np.asarray(Y).reshape(len(Y), points.n_points, ROWS_PER_POINT)
    return Y[..., :3], Y[..., 3:]


def point_responses(passage, points: ResponsePoints) -> PointResponse:
    """Displacement, velocity, acceleration, strain and stress at the points over a passage.

    ``passage`` must have been run with ``observe=points.operator``. With the modal
    method the displacement (and strain) include the static correction, velocity and
    acceleration are modal (mode-acceleration method).
    """
    if any(getattr(passage, f"observed_{k}") is None or getattr(passage, f"observed_{k}").shape[1]
           != points.operator.shape[0] for k in "uva"):
        raise ValueError("passage was not run with observe=points.operator (all of u, v, a)")
    u, eps = _split(points, passage.observed_u)
    v, _ = _split(points, passage.observed_v)
    a, _ = _split(points, passage.observed_a)
    sig = np.einsum("pij,tpj->tpi", points.elasticity_Pa, eps)
    return PointResponse(passage.time_s, points.names, u, v, a, eps, sig)


def static_point_response(points: ResponsePoints, u_m):
    """Displacement (n_p, 3), strain (n_p, 6) and stress (n_p, 6) for one static state u."""
    y = points.operator @ np.asarray(u_m, dtype=float)
    d, eps = _split(points, y[None])
    return d[0], eps[0], np.einsum("pij,pj->pi", points.elasticity_Pa, eps[0])


def principal_shear(stress_voigt_Pa) -> np.ndarray:
    """Maximum principal shear (s1 - s3)/2 of Voigt stresses (..., 6), Pa."""
    s = np.asarray(stress_voigt_Pa, dtype=float)
    T = np.empty(s.shape[:-1] + (3, 3))
    T[..., 0, 0], T[..., 1, 1], T[..., 2, 2] = s[..., 0], s[..., 1], s[..., 2]
    T[..., 0, 1] = T[..., 1, 0] = s[..., 3]
    T[..., 1, 2] = T[..., 2, 1] = s[..., 4]
    T[..., 0, 2] = T[..., 2, 0] = s[..., 5]
    ev = np.linalg.eigvalsh(T)
    return 0.5 * (ev[..., -1] - ev[..., 0])


@dataclass(frozen=True)
class SubsurfaceProfile:
    """Stress along the depth below the contact point (Voigt, Pa; compression < 0).

    Attributes
    ----------
    depth_m : (n_d,)
    fe_stress_Pa, hertz_stress_Pa, total_stress_Pa : (n_d, 6)
    tau_max_Pa : (n_d,) principal shear of the total field
    tau_max_hertz_Pa : (n_d,) principal shear of the Hertz field alone
    a_m, b_m, p0_Pa : float, the contact patch
    """

    depth_m: np.ndarray
    fe_stress_Pa: np.ndarray
    hertz_stress_Pa: np.ndarray
    total_stress_Pa: np.ndarray
    tau_max_Pa: np.ndarray
    tau_max_hertz_Pa: np.ndarray
    a_m: float
    b_m: float
    p0_Pa: float

    def peak(self, total: bool = True) -> tuple[float, float]:
        """(max principal shear Pa, its depth m) of the total (or Hertz) field."""
        tau = self.tau_max_Pa if total else self.tau_max_hertz_Pa
        i = int(np.argmax(tau))
        return float(tau[i]), float(self.depth_m[i])


def subsurface_under_wheel(mesh, materials, u_m, x_m: float, Q_N: float, wheel, depth_m,
                           y_m: float = 0.0, z_top_m: float | None = None,
                           formulation: str = "incompatible", element_ids=None) -> SubsurfaceProfile:
    """Global FE stress plus local Hertz stress along the depth below the contact point.

    Parameters
    ----------
    mesh, materials : the FE model's
    u_m : (n_dof,) nodal displacements at the instant, m
    x_m, y_m : contact point (y: lateral position of the running-surface line), m
    Q_N : contact force, N
    wheel : pipeline.fe.wheel_input.WheelParams
        Radii and material for the Hertz patch.
    depth_m : (n_d,) depths below the running surface, m (inside the rail head)
    z_top_m : running-surface height, m (default: highest node; on the switch rail pass
        its running-top height at x, the head is lowered near the toe)
    formulation : element formulation
    element_ids : optional, locate the depth points in these elements only (e.g. the
        switch rail's, ``model.element_sets["switch_rail"]``)

    Returns
    -------
    SubsurfaceProfile
        Hertz field on the contact axis (sigma_x, sigma_y, sigma_z principal there),
        superposed on the FE tensor; x rolling, y lateral, z vertical.
    """
    d = np.atleast_1d(np.asarray(depth_m, dtype=float))
    if np.any(d < 0):
        raise ValueError(f"depth_m must be >= 0, got min {d.min()}")
    if not Q_N > 0:
        raise ValueError(f"Q_N must be > 0, got {Q_N}")
    z_top = mesh.nodes_m[:, 2].max() if z_top_m is None else float(z_top_m)
    pts = np.column_stack([np.full_like(d, x_m), np.full_like(d, y_m), z_top - np.maximum(d, 1e-6)])
    rp = response_points(mesh, materials, pts, formulation=formulation, element_ids=element_ids)
    _, _, s_fe = static_point_response(rp, u_m)
    c = wheel.contact(Q_N)
    h = subsurface_stress(float(c.a_m), float(c.b_m), float(c.p0_Pa), d, wheel.poisson)
    s_h = np.zeros((len(d), 6))
    s_h[:, 0], s_h[:, 1], s_h[:, 2] = h.sigma_x_Pa, h.sigma_y_Pa, h.sigma_z_Pa
    tot = s_fe + s_h
    return SubsurfaceProfile(d, s_fe, s_h, tot, principal_shear(tot), principal_shear(s_h),
                             float(c.a_m), float(c.b_m), float(c.p0_Pa))
