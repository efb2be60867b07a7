"""Point and transfer receptance of the finite track model by direct sparse solves.

At each frequency the dynamic stiffness matrix is factorised once with
``scipy.sparse.linalg.splu`` and solved for all load cases at once:

* ``damping="hysteretic"`` (complex stiffness, the default):
  D(w) = K + iH + iwC - w^2 M, where H = sum_g eta_g K_g (frequency-independent loss
  factors of rail, pads and ballast) and C holds the viscous dashpots and the absorbing
  layer;
* ``damping="viscous"``: the time-domain equivalent D(w) = K + iw(C + H/w_ref) - w^2 M,
  equal to the hysteretic one at w_ref only.

Convention: force F exp(i w t), response u exp(i w t); receptance u/F in m/N.
Point loads and responses between nodes use the beam shape functions
(:func:`pipeline.track.dynamics.load_vector_indices_weights`), so the transfer
receptance matrix is reciprocal (symmetric).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import scipy.sparse as sp
from scipy.linalg import solve_banded
from scipy.sparse.linalg import splu

from pipeline.track.dynamics import TrackModel, load_vector_indices_weights

__all__ = ["DynamicStiffness", "receptance", "receptance_table", "peak_frequencies_hz"]


class DynamicStiffness:
    """D(w) on one fixed CSC sparsity pattern, rebuilt per frequency by a vectorised sum.

    Parameters
    ----------
    track : TrackModel
    damping : {'hysteretic', 'viscous'}
    omega_ref_rad_per_s : float or dict, optional
        Reference angular frequency (rad/s) for ``damping='viscous'``; a dict maps the
        groups 'rail', 'pad', 'ballast' to their own value.
    """

    def __init__(self, track: TrackModel, damping: str = "hysteretic", omega_ref_rad_per_s=None):
        if damping not in ("hysteretic", "viscous"):
            raise ValueError(f"damping must be 'hysteretic' or 'viscous', got {damping!r}")
        if damping == "viscous":
            if omega_ref_rad_per_s is None:
                raise ValueError("omega_ref_rad_per_s is required for damping='viscous', got None")
            C, H = track.time_domain_damping(omega_ref_rad_per_s), sp.csr_matrix(track.K.shape)
        else:
            C, H = track.C, track.H
        mats = [m.tocoo() for m in (track.K, H, C, track.M)]
        n = track.n_dof
        rows = np.concatenate([m.row for m in mats]).astype(np.int64)
        cols = np.concatenate([m.col for m in mats]).astype(np.int64)
        keys, inverse = np.unique(cols * n + rows, return_inverse=True)
        seg = np.cumsum([0] + [m.nnz for m in mats])
        self._parts = [np.bincount(inverse[seg[i]:seg[i + 1]], weights=mats[i].data, minlength=len(keys))
                       for i in range(4)]
        self._indices = (keys % n).astype(np.int32)
        self._indptr = np.concatenate([[0], np.cumsum(np.bincount(keys // n, minlength=n))]).astype(np.int32)
        self._cols = (keys // n).astype(np.int64)
        self.bandwidth = int(np.max(np.abs(self._indices - self._cols)))
        self.n = n

    def matrix(self, omega_rad_per_s: float) -> sp.csc_matrix:
        """Complex CSC dynamic stiffness D(w) (N/m) at one angular frequency."""
        return sp.csc_matrix((self._data(omega_rad_per_s), self._indices, self._indptr),
                             shape=(self.n, self.n))

    def _data(self, omega):
        k, h, c, m = self._parts
        return (k - omega**2 * m) + 1j * (h + omega * c)

    def factorize(self, omega_rad_per_s: float, permc_spec: str = "NATURAL"):
        """splu factorisation of D(w).

        The DOFs are numbered node by node along the track (a narrow band), so the
        natural column order needs no fill-reducing permutation.
        """
        return splu(self.matrix(omega_rad_per_s), permc_spec=permc_spec)

    def solve_banded(self, omega_rad_per_s: float, rhs: np.ndarray) -> np.ndarray:
        """Solve D(w) u = rhs with LAPACK's banded LU (zgbsv), no sparse fill-in analysis."""
        b = self.bandwidth
        ab = np.zeros((2 * b + 1, self.n), dtype=complex)
        ab[b + self._indices - self._cols, self._cols] = self._data(omega_rad_per_s)
        return solve_banded((b, b), ab, rhs, overwrite_ab=True, check_finite=False)


def _check_frequencies(frequency_hz):
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    if f.ndim != 1 or f.size == 0 or np.any(~np.isfinite(f)) or np.any(f <= 0):
        raise ValueError(f"frequency_hz must be a non-empty 1-D array of positive values, got {frequency_hz!r}")
    return f


def _weights_matrix(track, x_m, direction, rail, part=0):
    """Dense (n_dof, n_points) matrix of shape-function weights."""
    idx, w = load_vector_indices_weights(track, x_m, direction=direction, rail=rail, part=part)
    W = np.zeros((track.n_dof, idx.shape[0]))
    np.add.at(W, (idx, np.broadcast_to(np.arange(idx.shape[0])[:, None], idx.shape)), w)
    return W


def receptance(track: TrackModel, frequency_hz, x_load_m, x_response_m=None, *,
               direction: str = "vertical", response_direction: str | None = None,
               rail: int = 0, response_rail: int | None = None,
               part: int = 0, response_part: int | None = None,
               damping: str = "hysteretic", omega_ref_rad_per_s=None,
               method: str = "splu", permc_spec: str = "NATURAL") -> np.ndarray:
    """Point or transfer receptance of the finite track (m/N, complex).

    Parameters
    ----------
    track : TrackModel
    frequency_hz : array_like (n_f,)
    x_load_m : array_like (n_load,)
        Load positions on rail ``rail`` (m); force along ``direction``.
    x_response_m : array_like (n_resp,), optional
        Response positions on ``response_rail`` (m).  If omitted, the point receptance
        at each load position is returned, shape (n_f, n_load).
    direction, response_direction : {'vertical', 'lateral'}
        Load and response directions (response defaults to the load's).
    part, response_part : {0, 1}
        The rail itself (0) or the switch rail beside it (1, a track with a switch-rail
        beam, :func:`pipeline.track.dynamics.load_vector_indices_weights`); the response
        part defaults to the load's.
    damping, omega_ref_rad_per_s : see :class:`DynamicStiffness`.
    method : {'splu', 'banded'}
        Sparse LU per frequency (scipy.sparse.linalg.splu, column order ``permc_spec``)
        or LAPACK banded LU (faster for long tracks, same result to round-off).
    permc_spec : str
        Column ordering for ``splu``.

    Returns
    -------
    ndarray (n_f, n_load) point receptance, or (n_f, n_resp, n_load) transfer receptance.
    """
    f = _check_frequencies(frequency_hz)
    if method not in ("splu", "banded"):
        raise ValueError(f"method must be 'splu' or 'banded', got {method!r}")
    F = _weights_matrix(track, x_load_m, direction, rail, part)
    point = x_response_m is None
    r_part = part if response_part is None else response_part
    R = F if point else _weights_matrix(track, x_response_m, response_direction or direction,
                                        rail if response_rail is None else response_rail, r_part)
    if point and response_direction not in (None, direction):
        R = _weights_matrix(track, x_load_m, response_direction, rail, part)
    op = DynamicStiffness(track, damping, omega_ref_rad_per_s)
    out = np.empty((len(f), R.shape[1], F.shape[1]), dtype=complex)
    Fc = F.astype(complex)
    for i, omega in enumerate(2 * np.pi * f):
        if method == "splu":
            u = op.factorize(omega, permc_spec).solve(Fc)
        else:
            u = op.solve_banded(omega, Fc)
        out[i] = R.T @ u
    if point:
        return np.einsum("fjj->fj", out)
    return out


def receptance_table(track: TrackModel, frequency_hz, x_sleeper_m: float, x_midspan_m: float,
                     *, rail: int = 0, damping: str = "hysteretic",
                     omega_ref_rad_per_s=None) -> pd.DataFrame:
    """Vertical and lateral point receptance over a sleeper and at mid-span, as a table.

    Columns: frequency_hz, direction, location ('sleeper'/'midspan'), x_m,
    receptance_real_m_per_N, receptance_imag_m_per_N, receptance_abs_m_per_N.
    """
    f = _check_frequencies(frequency_hz)
    x = np.array([x_sleeper_m, x_midspan_m], dtype=float)
    directions = ("vertical", "lateral")
    # one factorisation of D(w) per frequency for both directions' load cases (the LU is
    # the cost; :func:`receptance` per direction would factorise it twice)
    F = np.hstack([_weights_matrix(track, x, d, rail) for d in directions])
    op = DynamicStiffness(track, damping, omega_ref_rad_per_s)
    Fc = F.astype(complex)
    point = np.empty((len(f), F.shape[1]), dtype=complex)
    for i, omega in enumerate(2 * np.pi * f):
        point[i] = np.einsum("dj,dj->j", F, op.factorize(omega).solve(Fc))
    frames = []
    for k, direction in enumerate(directions):
        a = point[:, 2 * k:2 * k + 2]
        for j, location in enumerate(("sleeper", "midspan")):
            frames.append(pd.DataFrame({
                "frequency_hz": f, "direction": direction, "location": location, "x_m": x[j],
                "receptance_real_m_per_N": a[:, j].real, "receptance_imag_m_per_N": a[:, j].imag,
                "receptance_abs_m_per_N": np.abs(a[:, j])}))
    return pd.concat(frames, ignore_index=True)


def peak_frequencies_hz(frequency_hz, magnitude) -> np.ndarray:
    """Frequencies (Hz) of the interior local maxima of ``magnitude``, parabola-refined.

    A parabola through log(magnitude) at the three samples around each maximum (in the
    sample index, mapped linearly to frequency) locates the peak well below the grid step.
    """
    f = np.asarray(frequency_hz, dtype=float)
    y = np.log(np.asarray(magnitude, dtype=float))
    if f.shape != y.shape or f.ndim != 1 or f.size < 3:
        raise ValueError(f"frequency_hz and magnitude must be equal 1-D arrays of >= 3 samples, got {f.shape} {y.shape}")
    i = np.nonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]))[0] + 1
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    denom = y0 - 2 * y1 + y2
    shift = np.where(denom != 0, 0.5 * (y0 - y2) / np.where(denom != 0, denom, 1), 0.0)
    return np.interp(i + shift, np.arange(f.size), f)
