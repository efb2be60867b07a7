"""Reconstruction baseline: SVD (POD) basis of the response snapshots + QR pivoting.

A field x (n_candidates,) that lies in the span of the r leading right-singular
vectors Ψ_r of the snapshot matrix is recovered from r point measurements x_S by
x̂ = Ψ_r (Ψ_r,S)⁻¹ x_S. QR factorisation with column pivoting of Ψ_rᵀ picks S so that
Ψ_r,S is well conditioned (it greedily maximises |det Ψ_r,S|).

Greedy on f(S) = ½ log det(δ I + Ψ_r,S Ψ_r,Sᵀ) - ½|S| log δ picks, for |S| <= r and small δ,
the candidate with the largest residual row norm after projecting out the picked
ones: the pivot rule of QR. So it reproduces QR pivoting for r sensors (tested) and
extends it with constraints and to more than r sensors (D-optimal beyond r).

References
----------
Manohar, K., Brunton, B. W., Kutz, J. N., Brunton, S. L. (2018). Data-driven sparse
sensor placement for reconstruction. IEEE Control Systems 38(3), 63-86.
Businger, P., Golub, G. H. (1965). Linear least squares solutions by Householder
transformations. Numer. Math. 7, 269-276 (column pivoting).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from sklearn.utils.extmath import randomized_svd

from pipeline.placement.information import LogDetObjective

__all__ = ["svd_basis", "qr_pivots", "reconstruct_field", "reconstruction_objective"]


def svd_basis(snapshots, n_modes: int | None = None, noise_std=None, center: bool = False,
              rtol: float = 1e-10, random_state=None):
    """Leading right-singular vectors of the (whitened) snapshot matrix.

    Parameters
    ----------
    snapshots : array_like, shape (n_samples, n_candidates)
        Responses, column i in the unit of candidate i.
    n_modes : int, optional
        Number of modes r (default: numerical rank, singular values > rtol·s_max).
    noise_std : float or array_like (n_candidates,), optional
        Columns are divided by it first so mixed sensor kinds are comparable.
    center : bool
        Subtract the mean snapshot first.
    random_state : int or numpy Generator, optional
        When n_modes is small against a large matrix (n_modes < min(shape)/4 and
        min(shape) > 1000) a randomized SVD (Halko et al. 2011) seeded by it is used.

    Returns
    -------
    basis : ndarray, shape (n_candidates, r), orthonormal columns (in whitened units)
    singular_values : ndarray, shape (r,)
    """
    x = np.asarray(snapshots, float)
    if x.ndim != 2:
        raise ValueError(f"snapshots must be 2-D (n_samples, n_candidates), got shape {x.shape}")
    sigma = 1.0 if noise_std is None else np.broadcast_to(np.asarray(noise_std, float), (x.shape[1],))
    x = x / sigma
    if center:
        x = x - x.mean(axis=0)
    if n_modes is not None and 4 * int(n_modes) < min(x.shape) and min(x.shape) > 1000:
        seed = random_state if not isinstance(random_state, np.random.Generator) else \
            int(random_state.integers(2**31))
        _, s, vt = randomized_svd(x, int(n_modes), random_state=seed)
        rank = int(np.sum(s > rtol * s[0]))
        if rank < int(n_modes):
            raise ValueError(f"n_modes must lie in [1, rank={rank}], got {n_modes!r}")
        return vt.T.copy(), s
    _, s, vt = np.linalg.svd(x, full_matrices=False)
    rank = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0
    r = rank if n_modes is None else int(n_modes)
    if not 1 <= r <= rank:
        raise ValueError(f"n_modes must lie in [1, rank={rank}], got {n_modes!r}")
    return vt[:r].T.copy(), s[:r]


def qr_pivots(basis, n_sensors: int | None = None) -> np.ndarray:
    """Sensor indices by QR column pivoting of Ψ_rᵀ (Manohar et al. 2018).

    Parameters
    ----------
    basis : array_like, shape (n_candidates, r)
    n_sensors : int, optional, <= r (default r)

    Returns
    -------
    ndarray of int, shape (n_sensors,), in pivot order
    """
    psi = np.asarray(basis, float)
    r = psi.shape[1]
    k = r if n_sensors is None else int(n_sensors)
    if not 1 <= k <= min(r, psi.shape[0]):
        raise ValueError(f"n_sensors must lie in [1, r={r}] for QR pivoting, got {n_sensors!r}")
    _, _, piv = scipy.linalg.qr(psi.T, mode="economic", pivoting=True)
    return piv[:k]


def reconstruct_field(measurements, basis, sensors) -> np.ndarray:
    """Least-squares field reconstruction x̂ = Ψ (Ψ_S)⁺ x_S.

    Parameters
    ----------
    measurements : array_like, shape (n_samples, n_sensors)
        Field values at the sensors (same whitened units as the basis).
    basis : array_like, shape (n_candidates, r)
    sensors : array_like of int, shape (n_sensors,)

    Returns
    -------
    ndarray, shape (n_samples, n_candidates)
    """
    psi = np.asarray(basis, float)
    y = np.atleast_2d(np.asarray(measurements, float))
    sensors = np.asarray(sensors, int)
    if y.shape[1] != sensors.size:
        raise ValueError(f"measurements have {y.shape[1]} columns but {sensors.size} sensors")
    coef, *_ = np.linalg.lstsq(psi[sensors], y.T, rcond=None)
    return (psi @ coef).T


def reconstruction_objective(basis, regularization: float = 1e-10) -> LogDetObjective:
    """Set objective whose greedy maximisation is QR pivoting (module docstring).

    Parameters
    ----------
    basis : array_like, shape (n_candidates, r), orthonormal columns
    regularization : float
        δ > 0, relative to the unit row scale of an orthonormal basis.
    """
    if not regularization > 0:
        raise ValueError(f"regularization must be > 0, got {regularization!r}")
    return LogDetObjective(basis, noise_var=regularization)
