"""Half-space stresses of a Hertzian contact patch with tangential traction: Hamilton's
closed form for the circle, Boussinesq-Cerruti quadrature for the ellipse, and the
rolling-contact fatigue measures against depth (orthogonal shear, von Mises, Dang Van).

Frame of the patch: x along the rolling direction, y across it in the contact plane,
z the depth along the inward contact normal (z >= 0 in the body); compressive stresses
are negative; Voigt order (xx, yy, zz, xy, yz, zx), Pa.

Circle, normal load (:func:`hamilton_normal_stress`)
    G.M. Hamilton, "Explicit equations for the stresses beneath a sliding spherical
    contact", Proc. IMechE 197C (1983) 53-59, the normal-pressure part: with lengths in
    units of the contact radius a, A = r^2 + z^2 - 1, S = sqrt(A^2 + 4 z^2),
    M = sqrt((S + A)/2), N = sqrt((S - A)/2), phi = atan(1/M), G = M^2 - N^2 + z M - N,
    H = 2 M N + M + z N, the stresses are p0 times explicit functions of x, y, z
    (implemented term by term below); on the axis they reduce to Johnson (1985)
    eq. 3.45 (tau_max = 0.31 p0 at z = 0.48 a for nu = 0.3).
Ellipse, normal pressure and traction (:func:`patch_stress`)
    The MBS patch is an ellipse (semi-axes a along x, b along y), so its field is the
    superposition over the patch of the point-load solutions: Boussinesq's for the
    normal pressure p = p0 sqrt(1 - x^2/a^2 - y^2/b^2) and Cerruti's for the traction
    q = (mu_x, mu_y) p (full sliding: traction proportional to pressure, Hamilton's
    assumption); Boussinesq's and Cerruti's point-force solutions (Johnson 1985 ch. 3)
    in Cartesian form, implemented in :func:`point_load_stress`. Hamilton's explicit
    equations for the traction part are not implemented: for the circle the traction
    part is this quadrature, checked against Hamilton's published surface stresses. The quadrature is a
    Gauss-Legendre rule in t (rho = sin t on the mapped unit disc, which makes the
    sqrt edge of the pressure smooth) times the periodic trapezoid rule in theta. It is
    accurate where the depth is larger than the quadrature spacing: tests state the
    error against Hamilton's closed form (circle) and Johnson's elliptic axis solution
    (:func:`pipeline.contact.subsurface.subsurface_stress`) at z >= 0.02 min(a, b).
    For the circle with traction the surface values are Hamilton's (Johnson 1985
    sec. 7.2): sigma_x = -(4 + nu) pi mu p0 x / (8 a) inside the patch, so the trailing
    edge x = -a has sigma_x = p0 [(1 - 2 nu)/3 + (4 + nu) pi mu / 8] (for a line
    contact the traction's peak is 2 mu p0; the circle's factor is (4 + nu) pi / 8).
Rolling (:func:`rolling_profile`)
    A material point at depth z sees the field of the patch passing over it: the stress
    history is the field along x in [-x_range, x_range] at that depth (y = 0). Per depth:
    orthogonal shear amplitude (max - min)/2 of tau_zx (Johnson 1985 sec. 4.2; line
    contact 0.25 p0 at z = 0.5 b), the largest von Mises and principal shear, and a
    Dang Van index: the deviatoric history's mesoscopic part about the midpoint of each
    component's range (the centre of the smallest enclosing box, a common approximation
    of the smallest enclosing hypersphere), tau(t) its Tresca shear, p_h(t) the
    hydrostatic stress, tau_DV = max_t [tau(t) + alpha p_h(t)], index tau_DV / tau_e
    (Dang Van 1989; Ekberg, Kabo & Andersson 2002 for the rolling-contact use, alpha
    about 1/3). alpha and tau_e are arguments; the defaults (:data:`DANG_VAN_ALPHA`,
    :data:`DANG_VAN_TAU_E_PA`) are typical values for pearlitic rail steel, not a
    calibration: index > 1 means crack initiation is predicted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numba import njit

__all__ = ["hamilton_normal_stress", "point_load_stress", "patch_stress", "rolling_profile",
           "von_mises_Pa", "principal_shear_Pa", "dang_van", "RollingProfile", "DANG_VAN_ALPHA",
           "DANG_VAN_TAU_E_PA", "VOIGT"]

#: Voigt order of the stress arrays.
VOIGT = ("xx", "yy", "zz", "xy", "yz", "zx")
#: Dang Van hydrostatic-stress sensitivity (Ekberg, Kabo & Andersson 2002: about 1/3).
DANG_VAN_ALPHA = 1.0 / 3.0
#: Dang Van shear fatigue limit, Pa (typical pearlitic rail steel; an assumption).
DANG_VAN_TAU_E_PA = 300e6


def _check(name, v, lo=0.0, strict=True):
    v = float(v)
    if not np.isfinite(v) or (v <= lo if strict else v < lo):
        raise ValueError(f"{name} must be a finite number {'>' if strict else '>='} {lo}, got {v}")
    return v


def _check_nu(nu):
    nu = float(nu)
    if not (0.0 <= nu < 0.5):
        raise ValueError(f"poisson must be in [0, 0.5), got {nu}")
    return nu


def hamilton_normal_stress(x_m, y_m, z_m, a_m: float, p0_Pa: float, poisson: float) -> np.ndarray:
    """Stresses under a circular Hertz pressure p0 sqrt(1 - r^2/a^2), Hamilton (1983)
    closed form (normal part; module docstring), Pa, shape (..., 6) in :data:`VOIGT` order.

    Parameters
    ----------
    x_m, y_m, z_m : array_like (broadcast)
        Field points, m; z >= 0 the depth.
    a_m : float
        Contact radius, m.
    p0_Pa : float
        Peak pressure, Pa.
    poisson : float
    """
    a = _check("a_m", a_m)
    p0 = _check("p0_Pa", p0_Pa, strict=False)
    nu = _check_nu(poisson)
    x, y, z = np.broadcast_arrays(*(np.asarray(v, dtype=float) / a for v in (x_m, y_m, z_m)))
    if np.any(z < 0) or not np.all(np.isfinite(z)):
        raise ValueError("z_m must be finite and >= 0")
    r2 = x * x + y * y
    A = r2 + z * z - 1.0
    S = np.sqrt(A * A + 4.0 * z * z)
    M = np.sqrt(np.maximum((S + A) / 2.0, 0.0))
    N = np.sqrt(np.maximum((S - A) / 2.0, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.arctan2(1.0, M)
        G = M * M - N * N + z * M - N
        H = 2.0 * M * N + M + z * N
        axis = r2 < 1e-24
        r2s = np.where(axis, 1.0, r2)
        Ss = np.where(S > 0, S, 1.0)
        common = (1 - nu) * N * z * z - (1 - 2 * nu) / 3.0 * (N * S + 2 * A * N + 1.0) - nu * M * z
        sx = (1 + nu) * z * phi + ((y * y - x * x) / r2s * common - N * (x * x + 2 * nu * y * y)
                                   - M * x * x * z / Ss) / r2s
        sy = (1 + nu) * z * phi + ((x * x - y * y) / r2s * common - N * (y * y + 2 * nu * x * x)
                                   - M * y * y * z / Ss) / r2s
        sz = -N + z * M / Ss
        # axisymmetric field: tau_xy = (sigma_r - sigma_theta) x y / r^2, and sigma_r - sigma_theta
        # follows from the sigma_x, sigma_y terms above
        txy = x * y / r2s * (-2.0 * common / r2s - (1 - 2 * nu) * N - M * z / Ss)
        gh = G * G + H * H
        ghs = np.where(gh > 0, gh, 1.0)
        tzx = -z * (x * N / Ss - x * z * H / ghs)
        tyz = -z * (y * N / Ss - y * z * H / ghs)
        # on the axis (r = 0) the limits (Johnson 1985 eq. 3.45)
        zs = np.where(z > 0, z, 1.0)
        s_axis = np.where(z > 0, (1 + nu) * (z * np.arctan(1.0 / zs) - 1.0), -(1 + nu)) + 0.5 / (1.0 + z * z)
        sx = np.where(axis, s_axis, sx)
        sy = np.where(axis, s_axis, sy)
        sz = np.where(axis, -1.0 / (1.0 + z * z), sz)
        txy = np.where(axis, 0.0, txy)
        tzx = np.where(axis, 0.0, tzx)
        tyz = np.where(axis, 0.0, tyz)
    return p0 * np.stack([sx, sy, sz, txy, tyz, tzx], axis=-1)


def point_load_stress(x_m, y_m, z_m, fx_N, fy_N, fz_N, poisson: float) -> np.ndarray:
    """Stresses (Pa, (..., 6), :data:`VOIGT`) at (x, y, z) of point forces on the surface
    of a half-space at the origin: fz normal (positive pressing into the body,
    Boussinesq), fx, fy tangential (Cerruti; fy by rotating the fx solution).

    Johnson (1985) ch. 3 (Boussinesq, Cerruti), Cartesian form (tau_xy of Boussinesq's
    as (1 - 2 nu) x y (2 rho + z) / (rho^3 (rho + z)^2) - 3 x y z / rho^5, which is
    free of 1/r^2), with 1 - z/rho written r^2/(rho (rho + z)) to avoid cancellation
    near the axis; z > 0. Checked: div sigma = 0, and the surface traction of a patch (tests).
    """
    nu = _check_nu(poisson)
    x, y, z, fx, fy, fz = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in
                                                (x_m, y_m, z_m, fx_N, fy_N, fz_N)))
    out = _boussinesq(x, y, z, fz, nu)
    out = out + _cerruti_x(x, y, z, fx, nu)
    # fy: the fx solution in the frame rotated by +90 deg about z (x' = y, y' = -x)
    s = _cerruti_x(y, -x, z, fy, nu)
    # back-rotation of the tensor: xx <- y'y', yy <- x'x', xy <- -x'y', yz <- x'z, zx <- -y'z
    out = out + np.stack([s[..., 1], s[..., 0], s[..., 2], -s[..., 3], s[..., 5], -s[..., 4]], axis=-1)
    return out


def _boussinesq(x, y, z, P, nu):
    r2 = x * x + y * y
    rho2 = r2 + z * z
    rho = np.sqrt(rho2)
    rho3, rho5 = rho2 * rho, rho2 * rho2 * rho
    rz = rho * (rho + z)
    c = P / (2 * np.pi)
    k = 1 - 2 * nu
    # (1/r^2)[(1 - z/rho)(x^2 - y^2)/r^2 + z y^2/rho^3]; 1 - z/rho = r^2/(rho(rho + z))
    r2s = np.where(r2 > 0, r2, 1.0)
    sx = c * (k * ((x * x - y * y) / (r2s * rz) + z * y * y / (rho3 * r2s)) - 3 * z * x * x / rho5)
    sy = c * (k * ((y * y - x * x) / (r2s * rz) + z * x * x / (rho3 * r2s)) - 3 * z * y * y / rho5)
    txy = c * (k * x * y * (2 * rho + z) / (rho3 * (rho + z) ** 2) - 3 * x * y * z / rho5)
    axis = r2 <= 0
    sx = np.where(axis, c * k / (2 * z * z), sx)
    sy = np.where(axis, c * k / (2 * z * z), sy)
    txy = np.where(axis, 0.0, txy)
    sz = -3 * c * z ** 3 / rho5
    tzx = -3 * c * x * z * z / rho5
    tyz = -3 * c * y * z * z / rho5
    return np.stack([sx, sy, sz, txy, tyz, tzx], axis=-1)


def _cerruti_x(x, y, z, Q, nu):
    rho2 = x * x + y * y + z * z
    rho = np.sqrt(rho2)
    rho3, rho5 = rho2 * rho, rho2 * rho2 * rho
    rpz = rho + z
    c = Q / (2 * np.pi)
    k = 1 - 2 * nu
    sx = c * (-3 * x ** 3 / rho5 + k * (x / rho3 - 3 * x / (rho * rpz ** 2) + x ** 3 / (rho3 * rpz ** 2)
                                         + 2 * x ** 3 / (rho2 * rpz ** 3)))
    sy = c * (-3 * x * y * y / rho5 + k * (x / rho3 - x / (rho * rpz ** 2) + x * y * y / (rho3 * rpz ** 2)
                                            + 2 * x * y * y / (rho2 * rpz ** 3)))
    txy = c * (-3 * x * x * y / rho5 + k * (-y / (rho * rpz ** 2) + x * x * y / (rho3 * rpz ** 2)
                                             + 2 * x * x * y / (rho2 * rpz ** 3)))
    sz = -3 * c * x * z * z / rho5
    tzx = -3 * c * x * x * z / rho5
    tyz = -3 * c * x * y * z / rho5
    return np.stack([sx, sy, sz, txy, tyz, tzx], axis=-1)


def _patch_nodes(a, b, n_t, n_theta):
    t, wt = np.polynomial.legendre.leggauss(n_t)
    t = (t + 1) * np.pi / 4                         # [0, pi/2]
    wt = wt * np.pi / 4
    th = (np.arange(n_theta) + 0.5) * 2 * np.pi / n_theta
    rho, c = np.sin(t), np.cos(t)
    # p dA / p0 = sqrt(1 - rho^2) a b rho d rho d theta, rho = sin t: a b sin t cos^2 t dt dtheta
    w = (a * b * rho * c * c * wt)[:, None] * np.full(n_theta, 2 * np.pi / n_theta)[None, :]
    X = a * rho[:, None] * np.cos(th)[None, :]
    Y = b * rho[:, None] * np.sin(th)[None, :]
    return X.ravel(), Y.ravel(), w.ravel()   # weights of p / p0 (sum = 2 pi a b / 3)


def patch_stress(points_m, a_m: float, b_m: float, p0_Pa: float, mu_x: float = 0.0, mu_y: float = 0.0,
                 poisson: float = 0.3, n_t: int = 96, n_theta: int = 192,
                 chunk: int = 400_000, compiled: bool = True) -> np.ndarray:
    """Stresses (Pa, (n, 6), :data:`VOIGT`) at ``points_m`` (n, 3) under an elliptic Hertz
    patch (semi-axes a along x, b along y; pressure p0 sqrt(1 - x^2/a^2 - y^2/b^2)) with
    the full-sliding traction (mu_x, mu_y) times the pressure, by quadrature of
    :func:`point_load_stress` (module docstring). Points need z > 0; the quadrature
    error grows below a depth of about the node spacing, about pi a / (2 n_t) along x.
    ``compiled`` (default) sums in a numba loop, else in numpy (the reference, same terms)."""
    a, b = _check("a_m", a_m), _check("b_m", b_m)
    p0 = _check("p0_Pa", p0_Pa, strict=False)
    for name, v in (("mu_x", mu_x), ("mu_y", mu_y)):
        if not np.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v}")
    P = np.atleast_2d(np.asarray(points_m, dtype=float))
    if P.shape[1] != 3 or np.any(~(P[:, 2] > 0)) or not np.all(np.isfinite(P)):
        raise ValueError("points_m must be (n, 3), finite, with z > 0")
    X, Y, w = _patch_nodes(a, b, int(n_t), int(n_theta))
    nu = _check_nu(poisson)
    if not compiled:
        fz = p0 * w
        out = np.zeros((len(P), 6))
        step = max(1, int(chunk) // len(w))
        for i in range(0, len(P), step):
            p = P[i:i + step]
            dx = p[:, 0, None] - X[None, :]
            dy = p[:, 1, None] - Y[None, :]
            dz = np.broadcast_to(p[:, 2, None], dx.shape)
            s = point_load_stress(dx, dy, dz, mu_x * fz, mu_y * fz, fz, nu)
            out[i:i + step] = s.sum(axis=1)
        return out
    return _patch_sum(np.ascontiguousarray(P), X, Y, p0 * w, float(mu_x), float(mu_y), nu)


@njit(cache=True, nogil=True)
def _patch_sum(P, X, Y, fz, mu_x, mu_y, nu):
    """Compiled sum of :func:`point_load_stress` over the patch nodes (same terms)."""
    n, m = P.shape[0], X.shape[0]
    out = np.zeros((n, 6))
    k = 1.0 - 2.0 * nu
    c0 = 1.0 / (2.0 * np.pi)
    for i in range(n):
        acc = np.zeros(6)
        for j in range(m):
            x = P[i, 0] - X[j]
            y = P[i, 1] - Y[j]
            z = P[i, 2]
            r2 = x * x + y * y
            rho2 = r2 + z * z
            rho = np.sqrt(rho2)
            rho3 = rho2 * rho
            rho5 = rho3 * rho2
            rpz = rho + z
            c = c0 * fz[j]
            # Boussinesq
            if r2 > 0.0:
                rz = rho * rpz
                acc[0] += c * (k * ((x * x - y * y) / (r2 * rz) + z * y * y / (rho3 * r2)) - 3 * z * x * x / rho5)
                acc[1] += c * (k * ((y * y - x * x) / (r2 * rz) + z * x * x / (rho3 * r2)) - 3 * z * y * y / rho5)
            else:
                acc[0] += c * k / (2 * z * z)
                acc[1] += c * k / (2 * z * z)
            acc[3] += c * (k * x * y * (2 * rho + z) / (rho3 * rpz * rpz) - 3 * x * y * z / rho5)
            acc[2] += -3 * c * z * z * z / rho5
            acc[5] += -3 * c * x * z * z / rho5
            acc[4] += -3 * c * y * z * z / rho5
            # Cerruti along x (q = mu_x p) and along y (the x solution rotated by 90 deg)
            for d in range(2):
                q = c * (mu_x if d == 0 else mu_y)
                if q == 0.0:
                    continue
                u, v = (x, y) if d == 0 else (y, -x)
                sxx = q * (-3 * u ** 3 / rho5 + k * (u / rho3 - 3 * u / (rho * rpz ** 2) + u ** 3 / (rho3 * rpz ** 2)
                                                     + 2 * u ** 3 / (rho2 * rpz ** 3)))
                syy = q * (-3 * u * v * v / rho5 + k * (u / rho3 - u / (rho * rpz ** 2) + u * v * v / (rho3 * rpz ** 2)
                                                        + 2 * u * v * v / (rho2 * rpz ** 3)))
                sxy = q * (-3 * u * u * v / rho5 + k * (-v / (rho * rpz ** 2) + u * u * v / (rho3 * rpz ** 2)
                                                         + 2 * u * u * v / (rho2 * rpz ** 3)))
                szz = -3 * q * u * z * z / rho5
                szx = -3 * q * u * u * z / rho5
                syz = -3 * q * u * v * z / rho5
                if d == 0:
                    acc[0] += sxx
                    acc[1] += syy
                    acc[2] += szz
                    acc[3] += sxy
                    acc[4] += syz
                    acc[5] += szx
                else:
                    acc[0] += syy
                    acc[1] += sxx
                    acc[2] += szz
                    acc[3] -= sxy
                    acc[4] += szx
                    acc[5] -= syz
        for c_ in range(6):
            out[i, c_] = acc[c_]
    return out


def von_mises_Pa(s) -> np.ndarray:
    """Von Mises equivalent stress of Voigt stresses (..., 6) (:data:`VOIGT`), Pa."""
    s = np.asarray(s, dtype=float)
    xx, yy, zz, xy, yz, zx = np.moveaxis(s, -1, 0)
    return np.sqrt(0.5 * ((xx - yy) ** 2 + (yy - zz) ** 2 + (zz - xx) ** 2) + 3 * (xy ** 2 + yz ** 2 + zx ** 2))


def _tensor(s):
    xx, yy, zz, xy, yz, zx = np.moveaxis(np.asarray(s, dtype=float), -1, 0)
    return np.stack([np.stack([xx, xy, zx], -1), np.stack([xy, yy, yz], -1), np.stack([zx, yz, zz], -1)], -2)


def principal_shear_Pa(s) -> np.ndarray:
    """Maximum principal shear (s_1 - s_3)/2 of Voigt stresses (..., 6), Pa."""
    ev = np.linalg.eigvalsh(_tensor(s))
    return 0.5 * (ev[..., -1] - ev[..., 0])


def dang_van(history, alpha: float = DANG_VAN_ALPHA) -> tuple[np.ndarray, np.ndarray]:
    """Dang Van equivalent stress of stress histories (module docstring), Pa.

    Parameters
    ----------
    history : array (..., n_t, 6)
        Stress histories (Voigt, Pa), time along axis -2.
    alpha : float
        Hydrostatic sensitivity.

    Returns
    -------
    tau_dv : array (...)
        max_t [tau_meso(t) + alpha p_h(t)], Pa.
    tau_meso_max : array (...)
        max_t tau_meso(t) (the mesoscopic shear amplitude), Pa.
    """
    h = np.asarray(history, dtype=float)
    p = h[..., :3].mean(axis=-1)                          # hydrostatic (tension positive)
    dev = h.copy()
    dev[..., :3] -= p[..., None]
    centre = 0.5 * (dev.max(axis=-2) + dev.min(axis=-2))  # midpoint of each component's range
    tau = principal_shear_Pa(dev - centre[..., None, :])
    return (tau + float(alpha) * p).max(axis=-1), tau.max(axis=-1)


@dataclass(frozen=True)
class RollingProfile:
    """Half-space measures against depth under a rolling patch (Pa unless stated).

    ``centre_stress_Pa`` (n_d, 6) is the field under the patch centre; the others are
    over the passage (x history at y = 0): ``orthogonal_shear_amplitude_Pa`` (max - min)/2
    of tau_zx, ``tau_yz_amplitude_Pa`` the same of tau_yz, ``von_mises_max_Pa``,
    ``principal_shear_max_Pa``, ``dang_van_Pa`` and ``dang_van_index`` (/ tau_e, -)."""

    depth_m: np.ndarray
    centre_stress_Pa: np.ndarray
    centre_principal_shear_Pa: np.ndarray
    centre_von_mises_Pa: np.ndarray
    orthogonal_shear_amplitude_Pa: np.ndarray
    tau_yz_amplitude_Pa: np.ndarray
    von_mises_max_Pa: np.ndarray
    principal_shear_max_Pa: np.ndarray
    dang_van_Pa: np.ndarray
    dang_van_index: np.ndarray
    tau_e_Pa: float
    alpha: float

    def frame(self, suffix: str = "halfspace") -> pd.DataFrame:
        """Columns <measure>_<suffix>_<unit> against depth_m."""
        cols = {"depth_m": self.depth_m}
        for j, c in enumerate(VOIGT):
            cols[f"sigma_{c}_{suffix}_Pa"] = self.centre_stress_Pa[:, j]
        cols[f"tau_max_{suffix}_Pa"] = self.centre_principal_shear_Pa
        cols[f"von_mises_{suffix}_Pa"] = self.centre_von_mises_Pa
        cols[f"orthogonal_shear_amplitude_{suffix}_Pa"] = self.orthogonal_shear_amplitude_Pa
        cols[f"tau_yz_amplitude_{suffix}_Pa"] = self.tau_yz_amplitude_Pa
        cols[f"von_mises_max_{suffix}_Pa"] = self.von_mises_max_Pa
        cols[f"principal_shear_max_{suffix}_Pa"] = self.principal_shear_max_Pa
        cols[f"dang_van_{suffix}_Pa"] = self.dang_van_Pa
        cols[f"dang_van_index_{suffix}"] = self.dang_van_index
        return pd.DataFrame(cols)


def rolling_profile(a_m: float, b_m: float, p0_Pa: float, depth_m, mu_x: float = 0.0, mu_y: float = 0.0,
                    poisson: float = 0.3, n_x: int = 81, x_range: float = 3.0,
                    alpha: float = DANG_VAN_ALPHA, tau_e_Pa: float = DANG_VAN_TAU_E_PA,
                    n_t: int = 96, n_theta: int = 192) -> RollingProfile:
    """Orthogonal shear, von Mises and Dang Van against depth under the elliptic patch
    rolling along x (module docstring): the field at (x, 0, z) for x in
    [-x_range a, x_range a] (``n_x`` points) at each depth (m, > 0)."""
    z = np.atleast_1d(np.asarray(depth_m, dtype=float))
    if np.any(~(z > 0)):
        raise ValueError("depth_m must be > 0 (the quadrature needs z > 0)")
    _check("tau_e_Pa", tau_e_Pa)
    xs = np.linspace(-x_range * a_m, x_range * a_m, int(n_x))
    xs = np.union1d(xs, [0.0])
    P = np.column_stack([np.repeat(xs[None, :], len(z), 0).ravel(), np.zeros(len(z) * len(xs)),
                         np.repeat(z, len(xs))])
    S = patch_stress(P, a_m, b_m, p0_Pa, mu_x, mu_y, poisson, n_t=n_t, n_theta=n_theta).reshape(len(z), len(xs), 6)
    c = S[:, int(np.flatnonzero(xs == 0.0)[0])]
    dv, _ = dang_van(S, alpha)
    return RollingProfile(
        depth_m=z, centre_stress_Pa=c, centre_principal_shear_Pa=principal_shear_Pa(c),
        centre_von_mises_Pa=von_mises_Pa(c),
        orthogonal_shear_amplitude_Pa=0.5 * (S[..., 5].max(axis=1) - S[..., 5].min(axis=1)),
        tau_yz_amplitude_Pa=0.5 * (S[..., 4].max(axis=1) - S[..., 4].min(axis=1)),
        von_mises_max_Pa=von_mises_Pa(S).max(axis=1), principal_shear_max_Pa=principal_shear_Pa(S).max(axis=1),
        dang_van_Pa=dv, dang_van_index=dv / tau_e_Pa, tau_e_Pa=float(tau_e_Pa), alpha=float(alpha))
