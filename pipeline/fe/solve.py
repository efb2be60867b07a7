"""Sparse solvers: static, modal, receptance (FRF) and time integration.

- :func:`factorize`: sparse LU reused across right-hand sides. The fill-reducing
  ordering decides the speed (scripts/bench_fe_core.py): ``"mmd"`` (SuperLU's minimum
  degree on A^T + A, SymmetricMode, diagonal pivots; the default, for the symmetric
  positive definite matrices of static, shifted modal and Newmark solves), ``"rcm"``
  (reverse Cuthill-McKee, NATURAL, SymmetricMode: good for slender beams with small
  sections, poor for a rail section mesh) and ``"colamd"`` (SuperLU default, partial
  pivoting; used for the complex, indefinite FRF matrices).
- :class:`StaticSolver`: K u = F with fixed (possibly prescribed) DOFs, one
  factorisation for all load cases.
- :func:`modal`: shift-invert Lanczos (ARPACK ``eigsh``) for a number of modes or all
  modes up to a cut-off frequency.
- :func:`frf_direct` / :func:`frf_modal`: receptance by direct solution of
  (K + i w C - w^2 M) H = I, and by modal superposition with static correction.
- :func:`newmark`: implicit Newmark-beta on a factorised effective matrix.
- :func:`modal_time_history`: modal superposition, each mode integrated exactly for a
  piecewise-linear load (first-order-hold discretisation), with static correction.

DOF arrays are global (all n_dof); constrained DOFs are eliminated internally.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit
from scipy.linalg.lapack import dtrtri
from scipy.sparse.csgraph import reverse_cuthill_mckee

__all__ = [
    "Factor", "ModalBasis", "StaticSolver", "TimeHistory", "factorize", "free_dofs",
    "frf_direct", "frf_modal", "modal", "modal_damping_ratios", "modal_time_history", "newmark",
]

ORDERINGS = ("mmd", "rcm", "colamd")


class Factor:
    """Sparse LU factorisation of a square matrix, reusable for many right-hand sides.

    Parameters
    ----------
    A : sparse matrix (n, n)
        Real or complex; structurally symmetric for ``ordering="rcm"``.
    ordering : {"mmd", "rcm", "colamd"}
        "mmd": SuperLU MMD_AT_PLUS_A column order, SymmetricMode, diagonal pivots
        (diag_pivot_thresh = 0; for symmetric positive definite A). "rcm": reverse
        Cuthill-McKee permutation, NATURAL column order, SymmetricMode. "colamd":
        SuperLU default with partial pivoting (any non-singular A).
    """

    def __init__(self, A, ordering: str = "mmd"):
        if ordering not in ORDERINGS:
            raise ValueError(f"ordering must be one of {ORDERINGS}, got {ordering!r}")
        A = sp.csr_matrix(A)
        if A.shape[0] != A.shape[1]:
            raise ValueError(f"A must be square, got shape {A.shape}")
        self.shape = A.shape
        self.dtype = A.dtype
        if ordering == "mmd":
            self.perm = None
            self._lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                 options={"SymmetricMode": True})
        elif ordering == "rcm":
            self.perm = reverse_cuthill_mckee(A, symmetric_mode=True)
            Ap = A[self.perm][:, self.perm].tocsc()
            self._lu = spla.splu(Ap, permc_spec="NATURAL", options={"SymmetricMode": True})
        else:
            self.perm = None
            self._lu = spla.splu(A.tocsc())

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve A x = b for b of shape (n,) or (n, k)."""
        b = np.asarray(b)
        if b.shape[0] != self.shape[0]:
            raise ValueError(f"b has {b.shape[0]} rows, matrix has {self.shape[0]}")
        if self.perm is None:
            # SuperLU works column by column on Fortran-ordered blocks; passing one
            # avoids its internal transposing copy (1.6x faster for 64 columns)
            return self._lu.solve(np.asfortranarray(b) if b.ndim == 2 else b)
        x = np.empty(b.shape, dtype=np.result_type(b.dtype, self.dtype))
        x[self.perm] = self._lu.solve(np.ascontiguousarray(b[self.perm]))
        return x

    def operator(self) -> spla.LinearOperator:
        """The inverse as a LinearOperator (for eigsh's OPinv)."""
        return spla.LinearOperator(self.shape, matvec=self.solve, matmat=self.solve,
                                   dtype=self.dtype)

    def solve_columns(self, b: np.ndarray) -> np.ndarray:
        """Solve A X = B for many right-hand sides B (n, k) at once; same result as
        :meth:`solve` to round-off (about 1e-14 relative, tests/fe/test_solve.py).

        SuperLU substitutes one right-hand side at a time (about 26 ms per column on
        the default 42 594-DOF track model, whatever the block width); this runs the
        same L and U factors supernode by supernode on the whole block with BLAS-3
        products (:class:`SupernodalSubstitution`; 4-6 ms per column for 80-450
        columns). Complex factors and a single column use :meth:`solve`."""
        b = np.asarray(b)
        if b.ndim != 2 or b.shape[1] < 2 or np.iscomplexobj(b) or self.dtype.kind == "c":
            return self.solve(b)
        if b.shape[0] != self.shape[0]:
            raise ValueError(f"b has {b.shape[0]} rows, matrix has {self.shape[0]}")
        if getattr(self, "_blocked", None) is None:
            self._blocked = SupernodalSubstitution(self._lu)
        if self.perm is None:
            return self._blocked.solve(b)
        x = np.empty(b.shape)
        x[self.perm] = self._blocked.solve(b[self.perm])
        return x


class SupernodalSubstitution:
    """Forward and back substitution with a SuperLU factorisation Pr A Pc = L U, many
    right-hand sides at once, supernode by supernode.

    A supernode is a run of consecutive columns of L with the same row pattern below
    the diagonal block (found from ``lu.L``'s pattern: column j + 1 has column j's rows
    but j). Per supernode the diagonal blocks of L and U are inverted once (LAPACK
    trtri) and the off-diagonal parts stored dense, so that a substitution is two small
    dense products per supernode on the whole block of right-hand sides instead of
    SuperLU's scalar loop over U's entries for each column. Supernodes that hold only
    zeros in the forward pass (right-hand sides local to a few DOFs, as unit loads and
    Woodbury vectors are) are skipped; that changes nothing (their products are zeros).
    The loop over supernodes is compiled (numba, :func:`_supernodal_solve`; the blocks are
    held in flat arrays): in Python its per-supernode overhead (about 6 600 supernodes on
    the default model) cost as much as the products at 24 right-hand sides.

    Parameters
    ----------
    lu : scipy.sparse.linalg.SuperLU (real)
    """

    def __init__(self, lu):
        L = sp.csc_matrix(lu.L)
        U = sp.csr_matrix(lu.U)
        for A in (L, U):
            if not A.has_sorted_indices:
                A.sort_indices()
        n = L.shape[0]
        ip, ix = L.indptr.astype(np.int64), L.indices.astype(np.int64)
        up, ux = U.indptr.astype(np.int64), U.indices.astype(np.int64)
        cnt, ucnt = np.diff(ip), np.diff(up)
        if np.any(cnt < 1) or not np.array_equal(ix[ip[:-1]], np.arange(n)):
            raise ValueError("L must hold its unit diagonal as each column's first entry")
        lcol = np.repeat(np.arange(n), cnt)
        urow = np.repeat(np.arange(n), ucnt)
        ar = np.arange(max(ix.size, ux.size))
        # supernode link c - 1 -> c: column c's rows are column c - 1's without c - 1,
        # i.e. entry k of column c equals entry k - (cnt[c - 1] - 1) of column c - 1
        shift = np.r_[0, cnt[:-1] - 1]
        differs = np.logical_or.reduceat(ix != ix[ar[:ix.size] - np.repeat(shift, cnt)], ip[:-1])
        link = np.r_[False, (cnt[1:] == cnt[:-1] - 1) & ~differs[1:]]
        starts = np.flatnonzero(~link)
        n_s = starts.size
        ns = np.diff(np.r_[starts, n])
        sid = np.repeat(np.arange(n_s), ns)                  # supernode of each row / column
        f_of = starts[sid]                                   # first column of each one's supernode
        # supernode patterns: L's first column, plus columns of U's rows that L lacks (a
        # handful: converting the two factors drops numerical zeros independently). A U
        # row i of supernode s normally holds the pattern's suffix from i: entry k of it
        # sits at (i - f_s) + (k - up[i]) in the pattern
        fl = cnt[starts]
        pstart = np.r_[0, np.cumsum(fl)]
        prow = ix[np.repeat(ip[starts], fl) + (np.arange(pstart[-1]) - np.repeat(pstart[:-1], fl))]
        ubase = pstart[sid] + (np.arange(n) - f_of) - up[:-1]   # per U row
        at = np.repeat(ubase, ucnt) + ar[:ux.size]
        ok = (at < np.repeat(pstart[sid + 1], ucnt)) & (prow[np.minimum(at, prow.size - 1)] == ux)
        odd = np.flatnonzero(~ok)                             # U entries off the naive place
        redo = np.zeros(n_s, bool)
        if odd.size:
            key = np.repeat(np.arange(n_s, dtype=np.int64), fl) * n + prow
            ukey = sid[urow[odd]].astype(np.int64) * n + ux[odd]
            redo[sid[urow[odd]]] = True
            ukey = np.unique(ukey)
            at = np.searchsorted(key, ukey)
            new = key[np.minimum(at, key.size - 1)] != ukey   # (some are there, off the suffix)
            key = np.insert(key, at[new], ukey[new])
            pstart = np.searchsorted(key, np.arange(n_s + 1, dtype=np.int64) * n)
            prow = key - np.repeat(np.arange(n_s, dtype=np.int64), np.diff(pstart)) * n
        npat = np.diff(pstart)
        # dense blocks, one flat array each: L (npat, ns) and U (ns, npat), row-major
        offb = np.r_[0, np.cumsum(npat * ns)]
        col = np.arange(n) - f_of                             # column within its supernode
        lbase = offb[sid] + col * ns[sid] + col - ip[:-1] * ns[sid]
        lidx = np.repeat(lbase, cnt) + ar[:ix.size] * np.repeat(ns[sid], cnt)
        ubase = offb[sid] + col * npat[sid] + col - up[:-1]
        uidx = np.repeat(ubase, ucnt) + ar[:ux.size]
        if redo.any():
            # supernodes whose pattern grew, and U entries off the suffix: by lookup
            key = np.repeat(np.arange(n_s, dtype=np.int64), npat) * n + prow
            for line, idx, dest, is_l in ((lcol, ix, lidx, True), (urow, ux, uidx, False)):
                e = np.flatnonzero(redo[sid[line]]) if is_l else np.union1d(np.flatnonzero(redo[sid[line]]), odd)
                s_e = sid[line[e]]
                pos = np.searchsorted(key, s_e.astype(np.int64) * n + idx[e]) - pstart[s_e]
                c_e = line[e] - starts[s_e]
                dest[e] = offb[s_e] + (pos * ns[s_e] + c_e if is_l else c_e * npat[s_e] + pos)
        elif odd.size:
            raise ValueError("a U entry outside its supernode's pattern")
        Lf = np.zeros(offb[-1])
        Lf[lidx] = L.data
        Uf = np.zeros(offb[-1])
        Uf[uidx] = U.data
        blocks = []
        for k in range(n_s):
            f, m, q = int(starts[k]), int(ns[k]), int(npat[k])
            Lb = Lf[offb[k]:offb[k + 1]].reshape(q, m)
            Ub = Uf[offb[k]:offb[k + 1]].reshape(m, q)
            below = prow[pstart[k] + m:pstart[k + 1]]
            if m > 1:
                # the other triangle of each diagonal block is zero as filled, so trtri's
                # output (the input outside the referenced triangle) is the inverse
                Li, i1 = dtrtri(Lb[:m], lower=1, unitdiag=1)
                Ui, i2 = dtrtri(Ub[:, :m], lower=0)
                if i1 or i2:
                    raise ValueError("singular diagonal block in the factorisation")
            else:
                Li, Ui = None, float(Ub[0, 0])
            blocks.append((f, f + m, Li, Lb[m:], below, Ui, Ub[:, m:]))
        self.n = n
        self.perm_r, self.perm_c = np.asarray(lu.perm_r), np.asarray(lu.perm_c)

        def flat(arrays):
            off = np.r_[0, np.cumsum([a.size for a in arrays])].astype(np.int64)
            return off, np.concatenate([np.ravel(a) for a in arrays])
        self._starts = np.array([b[0] for b in blocks], dtype=np.int64)
        self._ends = np.array([b[1] for b in blocks], dtype=np.int64)
        # m = 1 supernodes: no L inverse (unit diagonal), the pivot itself (divided by)
        self._li = flat([np.zeros(0) if b[2] is None else np.ascontiguousarray(b[2], dtype=float) for b in blocks])
        self._lb = flat([np.ascontiguousarray(b[3], dtype=float) for b in blocks])
        self._below = flat([np.asarray(b[4], dtype=np.int64) for b in blocks])
        self._ui = flat([np.array([b[5]]) if isinstance(b[5], float) else np.ascontiguousarray(b[5], dtype=float)
                         for b in blocks])
        self._ub = flat([np.ascontiguousarray(b[6], dtype=float) for b in blocks])

    @property
    def n_supernodes(self) -> int:
        """Number of supernodes."""
        return int(self._starts.size)

    def solve(self, b: np.ndarray) -> np.ndarray:
        """X (n, k) with A X = b for b (n, k)."""
        b = np.asarray(b, dtype=float)
        if b.ndim != 2 or b.shape[0] != self.n:
            raise ValueError(f"b must have shape ({self.n}, k), got {b.shape}")
        Y = np.empty(b.shape)
        Y[self.perm_r] = b
        live = np.zeros(self.n + 1, dtype=np.bool_)              # rows that may be nonzero
        live[:-1] = np.any(Y != 0, axis=1)
        _supernodal_solve(Y, self._starts, self._ends, *self._li, *self._lb, *self._below, *self._ui,
                          *self._ub, live)
        return Y[self.perm_c]


@njit(cache=True, nogil=True)
def _supernodal_solve(Y, starts, ends, li_off, Li, lb_off, Lb, bl_off, below, ui_off, Ui, ub_off, Ub,
                      live):
    """In place: Y <- U⁻¹ L⁻¹ Y supernode by supernode (:class:`SupernodalSubstitution`):
    forward, per supernode s with live rows, Y[f:l] = L_ss⁻¹ Y[f:l] and Y[below] -= L_bs
    Y[f:l]; backward Y[f:l] -= U_sb Y[below], Y[f:l] = U_ss⁻¹ Y[f:l] (a pivot is divided by)."""
    k = Y.shape[1]
    for s in range(starts.size):
        f, l = starts[s], ends[s]
        m = l - f
        alive = False
        for i in range(f, l):
            if live[i]:
                alive = True
                break
        if not alive:
            continue
        if m > 1:
            Y[f:l] = np.dot(Li[li_off[s]:li_off[s + 1]].reshape(m, m), np.ascontiguousarray(Y[f:l]))
        b0, nb = bl_off[s], bl_off[s + 1] - bl_off[s]
        if nb:
            T = np.dot(Lb[lb_off[s]:lb_off[s + 1]].reshape(nb, m), np.ascontiguousarray(Y[f:l]))
            for a in range(nb):
                r = below[b0 + a]
                live[r] = True
                for c in range(k):
                    Y[r, c] -= T[a, c]
    for s in range(starts.size - 1, -1, -1):
        f, l = starts[s], ends[s]
        m = l - f
        b0, nb = bl_off[s], bl_off[s + 1] - bl_off[s]
        if nb:
            G = np.empty((nb, k))
            for a in range(nb):
                r = below[b0 + a]
                for c in range(k):
                    G[a, c] = Y[r, c]
            Y[f:l] -= np.dot(Ub[ub_off[s]:ub_off[s + 1]].reshape(m, nb), G)
        if m == 1:
            u = Ui[ui_off[s]]
            for c in range(k):
                Y[f, c] /= u
        else:
            Y[f:l] = np.dot(Ui[ui_off[s]:ui_off[s + 1]].reshape(m, m), np.ascontiguousarray(Y[f:l]))


def factorize(A, ordering: str = "mmd") -> Factor:
    """Factorise a sparse matrix once for repeated solves; see :class:`Factor`."""
    return Factor(A, ordering)


def arpack_start(n: int) -> np.ndarray:
    """A fixed start vector (length n) for ARPACK's Lanczos iteration.

    Without one, scipy's ``eigsh`` starts ARPACK from a fresh random vector on every
    call, so the same eigenproblem gave modes differing by ~1e-11 (and modes of flipped
    sign) from one run to the next; a fixed pseudo-random vector (no structure that
    could be orthogonal to a mode) makes the eigensolution the same in every run.
    """
    return np.random.default_rng(20261220).standard_normal(n)


def free_dofs(n_dof: int, fixed_dofs=()) -> np.ndarray:
    """Sorted DOFs not in fixed_dofs."""
    fixed = np.unique(np.asarray(fixed_dofs, dtype=np.int64))
    if fixed.size and (fixed[0] < 0 or fixed[-1] >= n_dof):
        raise ValueError(f"fixed_dofs must lie in 0..{n_dof - 1}")
    mask = np.ones(n_dof, bool)
    mask[fixed] = False
    return np.flatnonzero(mask)


class StaticSolver:
    """Linear static solver K u = F with fixed DOFs; one factorisation, many load cases.

    Parameters
    ----------
    K : sparse (n_dof, n_dof), N/m
    fixed_dofs : array of int
        DOFs with prescribed displacement (0 unless given to :meth:`solve`).
    ordering : {"mmd", "rcm", "colamd"}
    """

    def __init__(self, K, fixed_dofs=(), ordering: str = "mmd"):
        K = sp.csr_matrix(K)
        self.n_dof = K.shape[0]
        self.fixed = np.unique(np.asarray(fixed_dofs, dtype=np.int64))
        self.free = free_dofs(self.n_dof, self.fixed)
        self.K = K
        self._Kff = K[self.free][:, self.free]
        self._Kfc = K[self.free][:, self.fixed]
        self.factor = Factor(self._Kff, ordering)

    def solve(self, F, u_fixed=None) -> np.ndarray:
        """Displacements for load vector(s) F (n_dof,) or (n_dof, k), N.

        Parameters
        ----------
        F : ndarray or sparse, (n_dof,) or (n_dof, k)
        u_fixed : ndarray, (n_fixed,) or (n_fixed, k), optional
            Prescribed displacements of ``fixed_dofs`` (sorted order), m.

        Returns
        -------
        ndarray like F, m.
        """
        F = F.toarray() if sp.issparse(F) else np.asarray(F, dtype=float)
        if F.shape[0] != self.n_dof:
            raise ValueError(f"F has {F.shape[0]} rows, expected n_dof = {self.n_dof}")
        rhs = F[self.free]
        u = np.zeros(F.shape)
        if u_fixed is not None:
            uc = np.asarray(u_fixed, dtype=float)
            if uc.shape[0] != len(self.fixed):
                raise ValueError(f"u_fixed has {uc.shape[0]} rows, expected {len(self.fixed)}")
            uc = np.broadcast_to(uc.reshape(uc.shape + (1,) * (F.ndim - uc.ndim)), (len(self.fixed),) + F.shape[1:])
            rhs = rhs - self._Kfc @ uc
            u[self.fixed] = uc
        u[self.free] = self.factor.solve(rhs)
        return u

    def reactions(self, u, F) -> np.ndarray:
        """Reaction forces at the fixed DOFs, K u - F restricted to them, N."""
        F = F.toarray() if sp.issparse(F) else np.asarray(F, dtype=float)
        return (self.K @ u - F)[self.fixed]


@dataclass(frozen=True)
class ModalBasis:
    """Undamped normal modes, mass-normalised (phi^T M phi = I).

    Attributes
    ----------
    freqs_hz : ndarray (n_modes,)
        Natural frequencies, Hz (0 for rigid-body modes; negative eigenvalues from
        round-off are reported as -sqrt(|lambda|)/2pi).
    eigenvalues_rad2_per_s2 : ndarray (n_modes,)
        omega^2.
    modes : ndarray (n_dof, n_modes)
        Mode shapes over all DOFs (zero on fixed DOFs), m per sqrt(kg).
    fixed_dofs : ndarray of int
    """

    freqs_hz: np.ndarray
    eigenvalues_rad2_per_s2: np.ndarray
    modes: np.ndarray
    fixed_dofs: np.ndarray

    @property
    def omega_rad_per_s(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.eigenvalues_rad2_per_s2, 0.0))


def modal(K, M, n_modes: int | None = None, f_max_hz: float | None = None, fixed_dofs=(),
          shift_hz: float = -1.0, ordering: str = "mmd", tol: float = 0.0) -> ModalBasis:
    """Lowest normal modes of K phi = w^2 M phi by shift-invert Lanczos.

    Parameters
    ----------
    K, M : sparse (n_dof, n_dof)
        Stiffness N/m and mass kg.
    n_modes : int, optional
        Number of modes; with ``f_max_hz`` it is the initial batch size.
    f_max_hz : float, optional
        Return all modes with frequency <= f_max_hz (batches grow until passed).
    fixed_dofs : array of int
    shift_hz : float
        Shift sigma = sign * (2 pi shift_hz)^2; negative (default -1 Hz) keeps
        K - sigma M non-singular for free structures and targets the lowest modes.
    ordering : {"mmd", "rcm", "colamd"}
        Fill-reducing ordering of the shifted factorisation, see :class:`Factor`.
    tol : float
        ARPACK relative tolerance (0: machine precision).

    Returns
    -------
    ModalBasis
        Sorted by frequency. Reference: ARPACK shift-invert mode 3 (Lehoucq,
        Sorensen & Yang 1998), scipy.sparse.linalg.eigsh.
    """
    if n_modes is None and f_max_hz is None:
        raise ValueError("give n_modes or f_max_hz")
    if n_modes is not None and n_modes < 1:
        raise ValueError(f"n_modes must be >= 1, got {n_modes}")
    if f_max_hz is not None and not f_max_hz > 0:
        raise ValueError(f"f_max_hz must be > 0, got {f_max_hz}")
    K = sp.csr_matrix(K)
    M = sp.csr_matrix(M)
    n_dof = K.shape[0]
    free = free_dofs(n_dof, fixed_dofs)
    Kf, Mf = K[free][:, free], M[free][:, free]
    sigma = np.sign(shift_hz) * (2 * np.pi * shift_hz) ** 2
    fac = Factor((Kf - sigma * Mf).tocsr(), ordering)
    k = n_modes if n_modes is not None else 20
    while True:
        k = min(k, len(free) - 2)
        lam, vec = spla.eigsh(Kf, k=k, M=Mf, sigma=sigma, which="LM", OPinv=fac.operator(), tol=tol,
                              v0=arpack_start(Kf.shape[0]))
        order = np.argsort(lam)
        lam, vec = lam[order], vec[:, order]
        if f_max_hz is None or _freq(lam[-1]) > f_max_hz or k >= len(free) - 2:
            break
        k *= 2
    if f_max_hz is not None:
        keep = _freq(lam) <= f_max_hz
        lam, vec = lam[keep], vec[:, keep]
    vec = vec / np.sqrt(np.einsum("ij,ij->j", vec, Mf @ vec))
    phi = np.zeros((n_dof, len(lam)))
    phi[free] = vec
    return ModalBasis(_freq(lam), lam, phi, np.unique(np.asarray(fixed_dofs, dtype=np.int64)))


def _freq(lam):
    return np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * np.pi)


def modal_damping_ratios(basis: ModalBasis, C) -> np.ndarray:
    """Modal damping ratios zeta_n = phi_n^T C phi_n / (2 omega_n).

    Exact for proportional damping (C = beta K gives zeta_n = beta omega_n / 2); the
    diagonal approximation otherwise. Rigid-body modes get zeta = 0.

    Returns
    -------
    ndarray (n_modes,)
    """
    c = np.einsum("ij,ij->j", basis.modes, sp.csr_matrix(C) @ basis.modes)
    w = basis.omega_rad_per_s
    return np.where(w > 0, c / (2 * np.where(w > 0, w, 1.0)), 0.0)


def frf_direct(K, M, C, freqs_hz, in_dofs, out_dofs, fixed_dofs=()) -> np.ndarray:
    """Receptance by direct solution of (K + i w C - w^2 M) H = unit loads.

    Parameters
    ----------
    K, M, C : sparse (n_dof, n_dof)
    freqs_hz : array (n_f,)
    in_dofs, out_dofs : arrays of int
        Excited and observed DOFs (global numbers).
    fixed_dofs : array of int

    Returns
    -------
    ndarray complex (n_f, n_out, n_in), m/N.
    """
    f = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
    n_dof = K.shape[0]
    free = free_dofs(n_dof, fixed_dofs)
    loc = np.full(n_dof, -1)
    loc[free] = np.arange(len(free))
    i_in, i_out = loc[np.asarray(in_dofs)], loc[np.asarray(out_dofs)]
    if np.any(i_in < 0) or np.any(i_out < 0):
        raise ValueError("in_dofs and out_dofs must not be fixed DOFs")
    Kf, Mf, Cf = (sp.csr_matrix(A)[free][:, free] for A in (K, M, C))
    B = np.zeros((len(free), len(i_in)), dtype=complex)
    B[i_in, np.arange(len(i_in))] = 1.0
    H = np.empty((len(f), len(i_out), len(i_in)), dtype=complex)
    for j, w in enumerate(2 * np.pi * f):
        A = (Kf + 1j * w * Cf - w ** 2 * Mf).tocsr()
        H[j] = Factor(A, "colamd").solve(B)[i_out]
    return H


def frf_modal(basis: ModalBasis, freqs_hz, in_dofs, out_dofs, zeta=None, static=None,
              residual_beta_s: float = 0.0) -> np.ndarray:
    """Receptance by modal superposition, optionally with static correction.

    H_jk(w) = sum_n phi_jn phi_kn / (w_n^2 - w^2 + 2 i zeta_n w_n w)
              + [K^-1 - sum_n phi_jn phi_kn / w_n^2]_jk / (1 + i w beta_res)

    Parameters
    ----------
    basis : ModalBasis
    freqs_hz : array (n_f,)
    in_dofs, out_dofs : arrays of int
    zeta : array (n_modes,), optional
        Modal damping ratios (default 0), e.g. from :func:`modal_damping_ratios`.
    static : StaticSolver, optional
        Same K and fixed DOFs as the basis; adds the residual (static) flexibility of
        the truncated modes (Craig & Kurdila, Fundamentals of Structural Dynamics,
        sec. 11.4). Needs no rigid-body modes.
    residual_beta_s : float
        Stiffness-proportional damping applied to the residual term (its modes lie
        above the cut-off, where zeta_n ~ beta w_n / 2).

    Returns
    -------
    ndarray complex (n_f, n_out, n_in), m/N.
    """
    w = 2 * np.pi * np.atleast_1d(np.asarray(freqs_hz, dtype=float))
    wn = basis.omega_rad_per_s
    z = np.zeros_like(wn) if zeta is None else np.broadcast_to(np.asarray(zeta, float), wn.shape)
    po = basis.modes[np.asarray(out_dofs)]
    pi = basis.modes[np.asarray(in_dofs)]
    den = wn ** 2 - w[:, None] ** 2 + 2j * z * wn * w[:, None]  # (n_f, n_m)
    H = np.einsum("om,fm,im->foi", po, 1.0 / den, pi)
    if static is not None:
        if np.any(wn <= 0):
            raise ValueError("static correction needs a basis without rigid-body modes")
        R = _residual_flexibility(basis, static, in_dofs, out_dofs)
        H = H + R[None] / (1 + 1j * w * residual_beta_s)[:, None, None]
    return H


def _residual_flexibility(basis, static, in_dofs, out_dofs):
    """[K^-1 - Phi W^-2 Phi^T] at (out, in), m/N."""
    E = np.zeros((static.n_dof, len(in_dofs)))
    E[np.asarray(in_dofs), np.arange(len(in_dofs))] = 1.0
    G = static.solve(E)[np.asarray(out_dofs)]
    po = basis.modes[np.asarray(out_dofs)]
    pi = basis.modes[np.asarray(in_dofs)]
    return G - (po / basis.eigenvalues_rad2_per_s2) @ pi.T


@dataclass(frozen=True)
class TimeHistory:
    """Response at observed DOFs.

    Attributes
    ----------
    t_s : ndarray (n_t,)
    u_m, v_m_per_s, a_m_per_s2 : ndarray (n_t, n_out)
    """

    t_s: np.ndarray
    u_m: np.ndarray
    v_m_per_s: np.ndarray
    a_m_per_s2: np.ndarray


def newmark(K, M, C, loads, dt_s: float, out_dofs, fixed_dofs=(), u0=None, v0=None,
            beta: float = 0.25, gamma: float = 0.5, ordering: str = "mmd") -> TimeHistory:
    """Implicit Newmark-beta integration of M a + C v + K u = F(t).

    The effective matrix K + gamma/(beta dt) C + 1/(beta dt^2) M is factorised once;
    each step costs two sparse products and one forward/back substitution (Chopra,
    Dynamics of Structures, Table 5.4.2; Newmark 1959). beta = 1/4, gamma = 1/2
    (average acceleration) is unconditionally stable and second-order accurate.

    Parameters
    ----------
    K, M, C : sparse (n_dof, n_dof)
    loads : ndarray or sparse, (n_dof, n_t)
        Load vector at t_n = n dt, N (a sparse column per step suits moving loads).
    dt_s : float
    out_dofs : array of int
        DOFs whose u, v, a are recorded.
    fixed_dofs : array of int
        DOFs held at zero.
    u0, v0 : ndarray (n_dof,), optional
        Initial displacement and velocity (default 0).
    beta, gamma : float
    ordering : {"mmd", "rcm", "colamd"}

    Returns
    -------
    TimeHistory
    """
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    if not (gamma >= 0.5 and beta >= 0.25 * (gamma + 0.5) ** 2 - 1e-15):
        raise ValueError(f"beta={beta}, gamma={gamma} is not unconditionally stable")
    n_dof = K.shape[0]
    F = sp.csc_matrix(loads) if sp.issparse(loads) else np.asarray(loads, dtype=float)
    if F.shape[0] != n_dof:
        raise ValueError(f"loads must have n_dof = {n_dof} rows, got {F.shape[0]}")
    free = free_dofs(n_dof, fixed_dofs)
    Kf, Mf, Cf = (sp.csr_matrix(A)[free][:, free] for A in (K, M, C))
    Ff = F[free]
    out = _local(out_dofs, n_dof, free)
    n_t = F.shape[1]
    u = np.zeros(len(free)) if u0 is None else np.asarray(u0, float)[free].copy()
    v = np.zeros(len(free)) if v0 is None else np.asarray(v0, float)[free].copy()
    f0 = _col(Ff, 0)
    r0 = f0 - Cf @ v - Kf @ u
    a = Factor(Mf, ordering).solve(r0) if np.any(r0) else np.zeros(len(free))
    c1, c2, c3 = 1 / (beta * dt_s ** 2), 1 / (beta * dt_s), 1 / (2 * beta) - 1
    d1, d2, d3 = gamma / (beta * dt_s), gamma / beta - 1, dt_s * (gamma / (2 * beta) - 1)
    fac = Factor((Kf + d1 * Cf + c1 * Mf).tocsr(), ordering)
    U, V, A = (np.empty((n_t, len(out))) for _ in range(3))
    U[0], V[0], A[0] = u[out], v[out], a[out]
    for n in range(1, n_t):
        rhs = _col(Ff, n) + Mf @ (c1 * u + c2 * v + c3 * a) + Cf @ (d1 * u + d2 * v + d3 * a)
        un = fac.solve(rhs)
        an = c1 * (un - u) - c2 * v - c3 * a
        v = v + dt_s * ((1 - gamma) * a + gamma * an)
        u, a = un, an
        U[n], V[n], A[n] = u[out], v[out], a[out]
    return TimeHistory(np.arange(n_t) * dt_s, U, V, A)


def _col(F, n):
    return F[:, n].toarray().ravel() if sp.issparse(F) else F[:, n]


def _local(dofs, n_dof, free):
    loc = np.full(n_dof, -1)
    loc[free] = np.arange(len(free))
    out = loc[np.asarray(dofs, dtype=np.int64)]
    if np.any(out < 0):
        raise ValueError("out_dofs must not be fixed DOFs")
    return out


def sdof_foh_coefficients(omega_rad_per_s, zeta, dt_s):
    """Exact one-step propagators of q'' + 2 zeta w q' + w^2 q = p(t), p linear in a step.

    First-order-hold discretisation (Franklin, Powell & Workman, Digital Control,
    sec. 6.3): with x = [q, q'], x' = A x + b p, b = [0, 1],

        Phi = e^(A h),  Ga = int_0^h e^(A s) b ds,  Gd = int_0^h (h - s) e^(A s) b ds,
        x_{k+1} = Phi x_k + (Ga - Gd/h) p_k + (Gd/h) p_{k+1}.

    Underdamped modes (0 <= zeta < 1, w h not tiny) in closed form: e^(A s) b is the
    impulse response e^(-a s) [sin(wd s)/wd, cos(wd s) - a sin(wd s)/wd] (a = zeta w,
    wd = w sqrt(1 - zeta^2)), the imaginary / real parts of e^(lam s), lam = -a + i wd,
    whose integrals are I0 = (e^(lam h) - 1)/lam and I1 = (I0 - h)/lam. All other modes
    (rigid-body w = 0, critically or over-damped, w h < 0.05 where I1 cancels) by
    the matrix exponential of the augmented system [q, q', p, p'] (scipy.linalg.expm).
    The two agree to 1e-10 (tests/fe/test_solve.py).

    Returns
    -------
    Phi : ndarray (n, 2, 2)
    G0, G1 : ndarray (n, 2)
        x_{k+1} = Phi x_k + G0 p_k + G1 p_{k+1}, x = [q, q'].
    """
    w = np.atleast_1d(np.asarray(omega_rad_per_s, dtype=float))
    z = np.broadcast_to(np.asarray(zeta, dtype=float), w.shape)
    h = float(dt_s)
    n = len(w)
    Phi, Ga, Gd = np.empty((n, 2, 2)), np.empty((n, 2)), np.empty((n, 2))
    # below w h = 0.05 the (I0 - h) / lam of the closed form loses digits to cancellation
    # (8e-9 relative at w h = 1e-3); those few low modes take the matrix exponential
    closed = (z >= 0) & (z < 0.999) & (w * h >= 0.05)
    c = np.flatnonzero(closed)
    if c.size:
        a, wd = z[c] * w[c], w[c] * np.sqrt(1.0 - z[c] ** 2)
        lam = -a + 1j * wd
        e = np.exp(lam * h)
        I0 = np.expm1(lam * h) / lam
        I1 = (I0 - h) / lam
        s_, c_ = e.imag, e.real
        Phi[c, 0, 0] = c_ + a / wd * s_
        Phi[c, 0, 1] = s_ / wd
        Phi[c, 1, 0] = -w[c] ** 2 * s_ / wd
        Phi[c, 1, 1] = c_ - a / wd * s_
        for G, I in ((Ga, I0), (Gd, I1)):
            G[c, 0] = I.imag / wd
            G[c, 1] = I.real - a / wd * I.imag
    o = np.flatnonzero(~closed)
    if o.size:
        A = np.zeros((o.size, 4, 4))
        A[:, 0, 1] = 1.0
        A[:, 1, 0] = -w[o] ** 2
        A[:, 1, 1] = -2 * z[o] * w[o]
        A[:, 1, 2] = 1.0
        A[:, 2, 3] = 1.0
        E = sla.expm(A * h)
        Phi[o], Ga[o], Gd[o] = E[:, :2, :2], E[:, :2, 2], E[:, :2, 3]
    return Phi, Ga - Gd / h, Gd / h


def modal_time_history(basis: ModalBasis, loads, dt_s: float, out_dofs, zeta=None,
                       static: StaticSolver | None = None) -> TimeHistory:
    """Response by modal superposition with optional static correction.

    Modal loads p = Phi^T F are integrated exactly for loads varying linearly within
    each step (:func:`sdof_foh_coefficients`), vectorised over modes. With ``static``
    the quasi-static response of the truncated modes is added to the displacement:
    u = Phi q + (K^-1 F - Phi W^-2 Phi^T F) (mode-acceleration method, Craig &
    Kurdila sec. 11.4). Velocity and acceleration are modal only.

    Parameters
    ----------
    basis : ModalBasis
    loads : ndarray or sparse (n_dof, n_t), N at t_n = n dt
    dt_s : float
    out_dofs : array of int
    zeta : array (n_modes,), optional
        Modal damping ratios (default 0).
    static : StaticSolver, optional

    Returns
    -------
    TimeHistory (zero initial conditions)
    """
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    wn = basis.omega_rad_per_s
    z = np.zeros_like(wn) if zeta is None else np.broadcast_to(np.asarray(zeta, float), wn.shape)
    F = sp.csr_matrix(loads) if sp.issparse(loads) else np.asarray(loads, dtype=float)
    P = np.asarray(F.T @ basis.modes).T  # (n_m, n_t)
    Phi, G0, G1 = sdof_foh_coefficients(wn, z, dt_s)
    n_t = P.shape[1]
    X = np.zeros((n_t, len(wn), 2))
    for k in range(n_t - 1):
        X[k + 1] = np.einsum("mij,mj->mi", Phi, X[k]) + G0 * P[:, k, None] + G1 * P[:, k + 1, None]
    out = np.asarray(out_dofs)
    po = basis.modes[out]
    q, qd = X[..., 0], X[..., 1]
    qdd = P.T - 2 * z * wn * qd - wn ** 2 * q
    U = q @ po.T
    if static is not None:
        if np.any(wn <= 0):
            raise ValueError("static correction needs a basis without rigid-body modes")
        E = np.zeros((static.n_dof, len(out)))
        E[out, np.arange(len(out))] = 1.0
        G = static.solve(E)  # columns of K^-1 at the outputs (K symmetric)
        U = U + np.asarray(F.T @ G) - (P.T / wn ** 2) @ po.T
    return TimeHistory(np.arange(n_t) * dt_s, U, qd @ po.T, qdd @ po.T)
