"""Fault detectability of sensor sets: Mahalanobis distance and detection probability.

Features (one per candidate sensor, e.g. peak strain or band RMS of a passage) vary
over healthy passages (speed, load, temperature) with mean μ and covariance Σ_h, and
each sensor adds independent noise of variance σ_i². A fault scenario j shifts the
mean by its signature Δ_j. For a sensor set S the optimal (matched, Fisher
discriminant) statistic T = Δ_Sᵀ Σ_S⁻¹ (y_S - μ_S) / d_j is N(0, 1) healthy and N(d_j, 1)
faulty, with

    d_j(S)² = Δ_j,Sᵀ Σ_S⁻¹ Δ_j,S,   Σ = Σ_h + diag(σ²),

so a threshold at false-alarm rate Pfa detects with Pd = Q(Q⁻¹(Pfa) - d_j).

Set objective: f(S) = Σ_j p_j Pd(d_j(S)), the detection probability expected over
fault scenarios with probabilities p_j.

* Monotone: adding sensor i changes d² by r_ji² / v_i >= 0 (Schur complement; r_ji the
  part of Δ_ji not predicted from S, v_i the residual variance), and Pd rises with d.
* Submodular only approximately. (a) For diagonal Σ, d² is additive over sensors, but
  Pd as a function of d² is concave only for Pfa >= Q(2) ≈ 0.023; for smaller Pfa it is
  convex for d between (z - sqrt(z² - 4))/2 and (z + sqrt(z² - 4))/2, z = Q⁻¹(Pfa)
  (0.37 to 2.72 at Pfa = 1e-3), so a second sensor can be worth more than the first.
  (b) With correlated Σ, d² itself is not submodular: a sensor that sees only the
  common-mode healthy variation (a reference gauge) adds nothing alone but cancels
  noise for another sensor. Greedy therefore carries no (1 - 1/e) guarantee here
  (tests measure it on random problems) and lazy greedy may deviate from plain greedy.
* Class separability (optional): for two fault scenarios j, l the signature difference
  Δ_j - Δ_l gives d_jl, and Φ(d_jl / 2) is the probability of telling them apart
  (equal priors, linear discriminant at the midpoint); it enters as extra rows.

References
----------
Kay, S. M. (1998). Fundamentals of Statistical Signal Processing, Vol. II: Detection
Theory, ch. 4 (Pd = Q(Q⁻¹(Pfa) - d) for a known signal in Gaussian noise).
Fukunaga, K. (1990). Introduction to Statistical Pattern Recognition, ch. 3.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from scipy.linalg.blas import dger as blas_dger
from scipy.special import ndtr, ndtri

from pipeline.placement.information import IncrementalSchur

__all__ = [
    "detection_probability",
    "mahalanobis_distance",
    "healthy_statistics",
    "fault_signatures",
    "DetectionObjective",
]


def _z_threshold(pfa: float) -> float:
    if not 0.0 < pfa < 1.0:
        raise ValueError(f"pfa must lie in (0, 1), got {pfa!r}")
    return float(-ndtri(pfa))


def detection_probability(d, pfa: float = 1e-3):
    """Detection probability Pd = Q(Q⁻¹(Pfa) - d) of a Gaussian mean shift.

    Parameters
    ----------
    d : array_like
        Mahalanobis size of the shift (dimensionless, >= 0).
    pfa : float
        False-alarm probability of the one-sided threshold test, in (0, 1).

    Returns
    -------
    ndarray
        Pd in [pfa, 1) for d >= 0 (Kay 1998, ch. 4).
    """
    return ndtr(np.asarray(d, float) - _z_threshold(pfa))


def mahalanobis_distance(signature, covariance) -> np.ndarray:
    """Mahalanobis size d = sqrt(Δᵀ Σ⁻¹ Δ) of one or many mean shifts.

    Parameters
    ----------
    signature : array_like, shape (n_features,) or (n_scenarios, n_features)
    covariance : array_like, shape (n_features, n_features), symmetric positive definite

    Returns
    -------
    float or ndarray, shape (n_scenarios,)
    """
    delta = np.atleast_2d(np.asarray(signature, float))
    cov = np.asarray(covariance, float)
    if cov.shape != (delta.shape[1], delta.shape[1]):
        raise ValueError(f"covariance must be {delta.shape[1]}x{delta.shape[1]}, got {cov.shape}")
    chol = np.linalg.cholesky(cov)
    white = np.linalg.solve(chol, delta.T)
    d = np.sqrt(np.einsum("ij,ij->j", white, white))
    return d if np.ndim(signature) > 1 else float(d[0])


def healthy_statistics(healthy, noise_std=None, covariance: str = "sample",
                       shrinkage: float = 0.0, ridge_rel: float = 1e-9):
    """Healthy mean and the diagonal-plus-low-rank feature covariance.

    Σ = diag(σ² + λ·s² + ridge) + (1 - λ) U Uᵀ with U = (Y_h - μ)/sqrt(n_h - 1), i.e. the
    sample covariance of the healthy features shrunk by λ towards its diagonal (s² the
    sample variances) plus the sensor noise. With covariance="diagonal" the
    off-diagonal terms are dropped (U empty): cost O(n) per greedy step but sensor
    correlations are ignored.

    Parameters
    ----------
    healthy : array_like, shape (n_healthy, n_candidates)
        Noise-free (or already noisy, then noise_std=None) healthy features.
    noise_std : float or array_like, shape (n_candidates,), optional
        Sensor noise standard deviation per candidate, in the feature's unit.
    covariance : {"sample", "diagonal"}
    shrinkage : float in [0, 1]
    ridge_rel : float
        Ridge added to the diagonal, relative to each candidate's total variance (the
        mean total variance for a candidate with none), keeps Σ positive definite when
        there is no noise and n_healthy <= n_candidates.

    Returns
    -------
    mean : ndarray (n_candidates,)
    diag : ndarray (n_candidates,)
    factor : ndarray (n_candidates, r)
    """
    y = np.asarray(healthy, float)
    if y.ndim != 2 or y.shape[0] < 2:
        raise ValueError(f"healthy must be 2-D with >= 2 samples, got shape {y.shape}")
    if covariance not in ("sample", "diagonal"):
        raise ValueError(f"covariance must be 'sample' or 'diagonal', got {covariance!r}")
    if not 0.0 <= shrinkage <= 1.0:
        raise ValueError(f"shrinkage must lie in [0, 1], got {shrinkage!r}")
    mean = y.mean(axis=0)
    u = (y - mean) / np.sqrt(y.shape[0] - 1)
    var = np.einsum("ij,ij->j", u, u)
    noise_var = np.zeros(y.shape[1]) if noise_std is None else np.broadcast_to(
        np.asarray(noise_std, float), (y.shape[1],)) ** 2
    if np.any(~np.isfinite(noise_var)) or np.any(noise_var < 0):
        raise ValueError("noise_std must be finite and >= 0")
    if covariance == "diagonal":
        diag, factor = var + noise_var, np.zeros((y.shape[1], 0))
    else:
        diag, factor = noise_var + shrinkage * var, np.sqrt(1.0 - shrinkage) * u.T
    total = var + noise_var
    scale = float(np.mean(total))
    if not scale > 0.0:
        raise ValueError("healthy features have zero variance and noise_std is zero or None")
    # the ridge relative to each candidate's own variance: candidates of different kinds
    # have features in different units (strain ~1e-5, acceleration ~10 m/s^2), and a
    # ridge on the mean variance would swamp the strain gauges' variance by 1e3
    # (measured on the default run's population: every strain gauge's Pd fell to pfa)
    ridge = ridge_rel * np.where(total > 0.0, total, scale)
    return mean, diag + ridge, np.ascontiguousarray(factor)


def fault_signatures(responses, labels, healthy_label, healthy_mean):
    """Mean shift Δ_j of every fault scenario against the healthy mean.

    Parameters
    ----------
    responses : ndarray, shape (n_samples, n_candidates)
    labels : array_like, shape (n_samples,)
    healthy_label : scalar
    healthy_mean : ndarray, shape (n_candidates,)

    Returns
    -------
    scenarios : ndarray (n_scenarios,), the fault labels in sorted order
    signatures : ndarray (n_scenarios, n_candidates)
    """
    labels = np.asarray(labels)
    faulty = labels != healthy_label
    scenarios, inverse = np.unique(labels[faulty], return_inverse=True)
    counts = np.bincount(inverse, minlength=scenarios.size).astype(float)
    sums = np.zeros((scenarios.size, responses.shape[1]))
    np.add.at(sums, inverse, responses[faulty])
    return scenarios, sums / counts[:, None] - healthy_mean


class DetectionObjective:
    """f(S) = Σ_rows w_row Φ(a_row · d_row(S) - b_row), with incremental Schur updates.

    Detection rows have a = 1, b = Q⁻¹(Pfa) (Pd); separability rows a = 1/2, b = 0.
    The residual signatures R = Δ - E Cᵀ (rows, n) of all candidates and each row's
    contribution to each candidate's gain are kept up to date, so ``gains`` is a
    look-up and the greedy is always the exact (plain) greedy. Adding sensor s with
    Cholesky column c and whitened signature coordinate e updates the rows with
    e_j != 0 and the candidates with c_i != 0 only: with a diagonal Σ (c = e_s) and
    faults seen by few sensors this is O(rows_seen · n); with a low-rank Σ every
    candidate's residual variance changes and the step costs O(rows · n) normal-cdf
    evaluations. Not submodular in general (module notes).

    Parameters
    ----------
    signatures : ndarray, shape (n_rows, n_candidates)
    weights : ndarray, shape (n_rows,), >= 0
    diag, factor : covariance Σ = diag(diag) + factor factorᵀ
    slope, offset : ndarray, shape (n_rows,)
    chunk : int
        Rows per block when contributions are recomputed (sized to stay in cache).
    n_jobs : int
        Threads for the full recomputation (numpy/scipy ufuncs release the GIL).
    """

    submodular = False

    def __init__(self, signatures, weights, diag, factor, slope, offset, chunk: int = 64,
                 n_jobs: int = 1):
        self.n_jobs = max(1, int(n_jobs))
        self.delta = np.ascontiguousarray(signatures, dtype=float)
        if self.delta.ndim != 2:
            raise ValueError(f"signatures must be 2-D (n_rows, n_candidates), got {self.delta.shape}")
        n_rows = self.delta.shape[0]
        self.weights = _row_vector("weights", weights, n_rows)
        if np.any(self.weights < 0):
            raise ValueError("weights must be >= 0")
        self.slope = _row_vector("slope", slope, n_rows)
        self.offset = _row_vector("offset", offset, n_rows)
        self.n_candidates = self.delta.shape[1]
        self.schur = IncrementalSchur(diag, factor)
        if np.any(self.schur.var0 <= 0):
            raise ValueError("covariance diagonal must be > 0 at every candidate")
        self.chunk = max(1, int(chunk))
        self.reset()

    @classmethod
    def for_detection(cls, signatures, weights, diag, factor, pfa: float = 1e-3, **kwargs):
        """Detection rows only: f(S) = Σ_j p_j Pd(d_j(S))."""
        n_rows = np.shape(signatures)[0]
        return cls(signatures, weights, diag, factor, np.ones(n_rows),
                   np.full(n_rows, _z_threshold(pfa)), **kwargs)

    def reset(self) -> None:
        """Return to the empty selection."""
        self.schur.reset()
        self.R = self.delta.copy()
        self.d2 = np.zeros(self.delta.shape[0])
        self.value = float(self.weights @ self._score(self.d2, slice(None)))
        self.P = np.empty_like(self.delta)
        self._recompute_rows(np.arange(self.delta.shape[0]))
        self._gains = self.P.sum(axis=0)

    def _score(self, d2, rows):
        a, b = self.slope[rows], self.offset[rows]
        if np.ndim(d2) == 2:
            a, b = a[:, None], b[:, None]
        return ndtr(a * np.sqrt(d2) - b)

    def _contrib(self, rows, cols):
        v = self.schur.v[cols]
        active = v > 1e-12 * self.schur.var0[cols]
        d2_new = self.d2[rows, None] + self.R[np.ix_(rows, cols)] ** 2 / np.where(active, v, 1.0)
        base = self._score(self.d2[rows], rows)[:, None]
        out = self.weights[rows, None] * (self._score(d2_new, rows) - base)
        return np.where(active, np.maximum(out, 0.0), 0.0)

    def _recompute_rows(self, rows):
        if rows.size == self.delta.shape[0]:
            self._recompute_all()
            return
        cols = np.arange(self.n_candidates)
        for start in range(0, rows.size, self.chunk):
            block = rows[start:start + self.chunk]
            self.P[block] = self._contrib(block, cols)

    def _recompute_all(self):
        """All contributions, in place on contiguous row blocks (the hot loop)."""
        v = self.schur.v
        inv_v = np.where(v > 1e-12 * self.schur.var0, 1.0 / np.where(v > 0, v, 1.0), 0.0)
        base = self._score(self.d2, slice(None))
        blocks = [slice(a, a + self.chunk) for a in range(0, self.delta.shape[0], self.chunk)]

        def work(sl):
            buf = self.P[sl]
            np.square(self.R[sl], out=buf)
            buf *= inv_v
            buf += self.d2[sl, None]
            np.sqrt(buf, out=buf)
            buf *= self.slope[sl, None]
            buf -= self.offset[sl, None]
            ndtr(buf, out=buf)
            buf -= base[sl, None]
            np.maximum(buf, 0.0, out=buf)
            buf *= self.weights[sl, None]

        if self.n_jobs > 1 and len(blocks) > 1:
            with ThreadPoolExecutor(self.n_jobs) as pool:
                list(pool.map(work, blocks))
        else:
            for sl in blocks:
                work(sl)

    def gains(self, idx) -> np.ndarray:
        """Marginal gains of candidates idx given the current selection."""
        return self._gains[np.asarray(idx, int)].copy()

    def tie_scores(self, idx) -> np.ndarray:
        """Secondary (tie-break) score of candidates idx: the gain in summed detection
        margin, sum_rows w a (d_row(S + i) - d_row(S)) (a the row's slope), which keeps
        rising where Pd has saturated at 1 and the primary gains are all 0."""
        cols = np.asarray(idx, int)
        v = self.schur.v[cols]
        active = v > 1e-12 * self.schur.var0[cols]
        d2_new = self.d2[:, None] + self.R[:, cols] ** 2 / np.where(active, v, 1.0)[None, :]
        rise = (np.sqrt(d2_new) - np.sqrt(self.d2)[:, None]) * (self.weights * self.slope)[:, None]
        return np.where(active, rise.sum(axis=0), 0.0)

    def add(self, s: int) -> float:
        """Add candidate s; return its gain."""
        s = int(s)
        r_s = self.R[:, s].copy()
        c, pivot = self.schur.add(s)
        e = r_s / pivot
        rows, cols = np.flatnonzero(e), np.flatnonzero(c)
        if cols.size > self.n_candidates // 4:
            # rank-1 update R -= e cᵀ in place (BLAS dger on the Fortran view Rᵀ)
            self.R = blas_dger(-1.0, c, e, a=self.R.T, overwrite_a=True).T
        else:
            self.R[np.ix_(rows, cols)] -= np.outer(e[rows], c[cols])
        self.d2 = self.d2 + e ** 2
        old, self.value = self.value, float(self.weights @ self._score(self.d2, slice(None)))
        if cols.size > self.n_candidates // 4:
            self._recompute_rows(np.arange(self.delta.shape[0]))
            self._gains = self.P.sum(axis=0)
        else:
            old_rows = self.P[rows].sum(axis=0)
            self._recompute_rows(rows)
            self._gains += self.P[rows].sum(axis=0) - old_rows
            all_rows = np.arange(self.delta.shape[0])
            self.P[:, cols] = self._contrib(all_rows, cols)
            self._gains[cols] = self.P[:, cols].sum(axis=0)
        return self.value - old

    def evaluate(self, sets) -> np.ndarray:
        """f of many sets directly by batched Cholesky solves, sets shape (n_sets, k)."""
        sets = np.atleast_2d(np.asarray(sets, int))
        diag_idx = np.arange(sets.shape[1])
        f = self.schur.factor[sets]
        cov = np.einsum("skr,slr->skl", f, f)
        cov[:, diag_idx, diag_idx] += self.schur.diag[sets]
        delta = np.moveaxis(self.delta[:, sets], 0, -1)          # (n_sets, k, rows)
        white = np.linalg.solve(np.linalg.cholesky(cov), delta)
        d2 = np.einsum("skj,skj->sj", white, white)              # (n_sets, rows)
        return self._score(d2.T, slice(None)).T @ self.weights

    def distances(self) -> np.ndarray:
        """Current Mahalanobis size d of every row, shape (n_rows,)."""
        return np.sqrt(self.d2)


def _row_vector(name, value, n_rows):
    arr = np.broadcast_to(np.asarray(value, float), (n_rows,)).copy()
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr
