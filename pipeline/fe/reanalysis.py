"""Re-analysis of the FE track after a local stiffness change, from the healthy model.

A structural fault (built by :mod:`pipeline.faults.structural`) is a local, low-rank
change of the stiffness (and damping) matrices, stored as the dense blocks dK, dC on the
few DOFs it touches (:class:`StiffnessChange`).

Re-analysis reuses the healthy factorisation (:class:`UpdatedStructure`): with
dA = U diag(lam) U^T (eigen-compressed, rank r), the Woodbury identity

    (A + U L U^T)^-1 b = y - Z (L^-1 + U^T Z)^-1 U^T y,   y = A^-1 b,  Z = A^-1 U

costs r healthy solves once and one healthy solve per right-hand side (Hager 1989,
"Updating the inverse of a matrix", SIAM Review 31). It serves the static solver and
the Newmark effective matrix (dA = dK + gamma/(beta dt) dC). The modal method uses
the healthy modes enriched with the fault's static vectors Z (a Rayleigh-Ritz basis;
Craig & Kurdila sec. 11.4 for load-dependent Ritz vectors) and the Woodbury static
correction.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from pipeline.fe.structure import LinearStructure
from pipeline.fe.solve import ModalBasis, modal

__all__ = ["StiffnessChange", "UpdatedStructure", "RitzSolution", "ritz_solution", "ChangeColumns", "damping_products",
           "change_columns", "apply_change", "reanalysis", "full_reanalysis", "WoodburySolver"]


@dataclass(frozen=True)
class StiffnessChange:
    """A localised change dK, dC of a structure (dense blocks on ``dofs``).

    Attributes
    ----------
    kind : str, the fault kind that made it (pipeline.faults.kinds)
    params : dict, the parameters that made it (for labels)
    dofs : ndarray of int (m,), sorted global DOFs
    dK_N_per_m, dC_N_s_per_m : ndarray (m, m)
    element_ids : ndarray of int, elements changed (may be empty)
    recurring_dofs : bool
        The change's DOF set recurs in other changes (a fault snapped to a sleeper and
        rail, at another severity): the healthy solves on those DOFs are cached and shared
        (:func:`change_columns`). False for a change whose region is continuous (a crack).
    """

    kind: str
    params: dict
    dofs: np.ndarray
    dK_N_per_m: np.ndarray
    dC_N_s_per_m: np.ndarray
    element_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    recurring_dofs: bool = True

    def matrices(self, n_dof: int):
        """dK, dC as sparse (n_dof, n_dof)."""
        r = np.repeat(self.dofs, len(self.dofs))
        c = np.tile(self.dofs, len(self.dofs))
        mk = lambda A: sp.csr_matrix((A.ravel(), (r, c)), shape=(n_dof, n_dof))
        return mk(self.dK_N_per_m), mk(self.dC_N_s_per_m)


# --------------------------------------------------------------------------- re-analysis
def apply_change(K, C, change: StiffnessChange):
    """Full faulted matrices K + dK, C + dC (csr), for a from-scratch re-analysis."""
    dK, dC = change.matrices(K.shape[0])
    return (sp.csr_matrix(K) + dK).tocsr(), (sp.csr_matrix(C) + dC).tocsr()


class WoodburySolver:
    """Solve (A + P dA P^T) x = b with a factorisation of A (Woodbury identity).

    Parameters
    ----------
    factor : object with ``solve(b)`` for A (on the same DOF numbering)
    local_dofs : ndarray of int (m,), rows/cols of the change in A's numbering
    dA : ndarray (m, m), symmetric
    rtol : float
        Eigenvalues of dA below rtol * max|eig| are dropped (its null space); a
        diagonal dA (grounded springs) is taken as it is (U = the unit vectors).
    columns : ChangeColumns, optional
        A^-1 E on ``local_dofs`` (E the unit columns there), shared by every change on
        those DOFs (:func:`change_columns`): Z = (A^-1 E) U without new solves.
    """

    #: right-hand sides per healthy solve for a factor without ``solve_columns``
    #: (SuperLU's multi-column solve slows down with very wide blocks)
    CHUNK = 64

    def __init__(self, factor, local_dofs, dA, rtol: float = 1e-10, columns: "ChangeColumns | None" = None):
        self.factor = factor
        dA = 0.5 * (dA + dA.T)
        diagonal = not np.any(dA - np.diag(np.diag(dA)))
        if diagonal:                               # grounded springs: U = the unit vectors
            lam, V = np.diag(dA).copy(), None
        else:
            lam, V = np.linalg.eigh(dA)
        keep = np.abs(lam) > rtol * max(np.abs(lam).max(), 1e-300)
        self.rank = int(keep.sum())
        n = factor.shape[0] if hasattr(factor, "shape") else None
        self._dofs = np.asarray(local_dofs)
        self._U = np.eye(len(lam))[:, keep] if diagonal else V[:, keep]   # (m, r) in the change's local DOFs
        lam = lam[keep]
        self._lam = lam
        self.columns = columns
        if columns is not None:
            # A^-1 E on the change's DOFs, solved once per DOF set: Z = (A^-1 E) U
            # (a column subset is made C-ordered: sparse products with an F-ordered
            # block copy it on every call); all columns kept: the shared block itself,
            # read only (a voided sleeper's is 150 MB, and the copy a tenth of its
            # re-analysis)
            if not diagonal:
                self.Z = columns.Z @ self._U
            elif keep.all() and columns.Z.flags.c_contiguous:
                self.Z = columns.Z
            else:
                self.Z = np.ascontiguousarray(columns.Z[:, keep])
        elif hasattr(factor, "solve_columns") and self.rank > 1:
            # one blocked substitution for all r columns (Factor.solve_columns)
            E = np.zeros((n, self.rank), order="F")
            E[self._dofs] = self._U
            self.Z = factor.solve_columns(E)       # A^-1 U, (n, r)
        else:
            self.Z = np.zeros((n, self.rank))      # A^-1 U, (n, r), in column chunks
            for s0 in range(0, self.rank, self.CHUNK):
                j = slice(s0, min(s0 + self.CHUNK, self.rank))
                E = np.zeros((n, j.stop - j.start), order="F")
                E[self._dofs] = self._U[:, j]
                self.Z[:, j] = factor.solve(E)
        cap = np.diag(1.0 / lam) + self._U.T @ self.Z[self._dofs]
        self._cap = sla.lu_factor(cap) if self.rank else None
        self.shape = (n, n)

    def reduced(self, G: np.ndarray) -> np.ndarray:
        """U^T G U (r, r) for a product G (m, m) of the unit columns A^-1 E (e.g.
        :meth:`ChangeColumns.mass_gram`): the same product of Z = A^-1 U."""
        return self._U.T @ G @ self._U

    def solve(self, b):
        """x for b (n,) or (n, k)."""
        return self.correct(self.factor.solve(b))

    def correct(self, y):
        """(A + dA)^-1 b from y = A^-1 b (the healthy solution): y - Z (L^-1 + U^T Z)^-1 U^T y."""
        if not self.rank:
            return y
        t = sla.lu_solve(self._cap, self._U.T @ y[self._dofs])
        return y - self.Z @ t


class ChangeColumns:
    """K_h^-1 E on the free DOFs ``loc`` of a fault (E the unit columns there), and its
    products with M and C, for the re-analyses of every fault on those DOFs.

    A sweep's faults are snapped to sleepers and rails, so a few dozen DOF sets recur
    over hundreds of scenarios with other severities (another dK on the same DOFs):
    the healthy solves (~3 ms a column), Z^T M Z and the damping products (a voided
    sleeper's 416 columns: ~3 s together) are done once per set
    (:func:`change_columns`), and a fault's Z = (K_h^-1 E) U and its products follow
    by small products with U. Computed the same way whether cached or not, so a
    scenario's numbers do not depend on what ran before it.

    Attributes
    ----------
    loc : ndarray of int (m,)
        The DOFs, numbered on the free DOFs.
    Z : ndarray (n_free, m)
        K_h^-1 E, m/N.
    """

    def __init__(self, healthy: LinearStructure, loc: np.ndarray):
        self.loc = np.asarray(loc, dtype=np.int64)
        factor = healthy.static.factor
        n, m = len(healthy.free), len(self.loc)
        E = np.zeros((n, m), order="F")
        E[self.loc, np.arange(m)] = 1.0
        self.Z = factor.solve_columns(E) if hasattr(factor, "solve_columns") and m > 1 else factor.solve(E)
        self._healthy = healthy
        self._mass = None
        self._damping = None

    @property
    def nbytes(self) -> int:
        return int(self.Z.nbytes)

    def mass_gram(self) -> np.ndarray:
        """(K_h^-1 E)^T M (K_h^-1 E) (m, m), m^2 kg / N^2."""
        if self._mass is None:
            Mf = self._healthy.submatrices()[1]
            self._mass = self.Z.T @ (Mf @ self.Z)
        return self._mass

    def damping_products(self) -> tuple[np.ndarray, np.ndarray]:
        """:func:`damping_products` of Z = K_h^-1 E (cached)."""
        if self._damping is None:
            self._damping = damping_products(self._healthy, self.Z)
        return self._damping


def damping_products(healthy: LinearStructure, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Phi_D^T C_D Z_D (n_modes, r), Z_D^T C_D Z_D (r, r)), 1/s in the modes' units,
    for vectors Z (n_free, r) on the healthy structure's free DOFs, with C_D the healthy
    damping on the DOFs D it touches (:meth:`LinearStructure.damping_support`; C Z is
    zero elsewhere)."""
    D, CD = healthy.damping_support()
    loc = np.full(healthy.n_dof, -1)
    loc[healthy.free] = np.arange(len(healthy.free))
    ld = loc[D]
    ZD = np.zeros((len(D), Z.shape[1]))
    ZD[ld >= 0] = Z[ld[ld >= 0]]
    CZ = CD @ ZD
    return healthy.damping_modes().T @ CZ, ZD.T @ CZ


#: bytes of unit-column solves kept per healthy structure (:func:`change_columns`;
#: a voided sleeper's set is ~150 MB on the default model, a railpad's ~50 MB)
CHANGE_COLUMNS_BUDGET_BYTES = 2 * 1024 ** 3


def change_columns(healthy: LinearStructure, loc: np.ndarray) -> ChangeColumns:
    """The :class:`ChangeColumns` of ``healthy`` on the free DOFs ``loc``, kept on the
    structure (least recently used dropped beyond CHANGE_COLUMNS_BUDGET_BYTES)."""
    cache = healthy.__dict__.setdefault("_change_columns", OrderedDict())
    key = np.ascontiguousarray(loc, dtype=np.int64).tobytes()
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    cc = ChangeColumns(healthy, loc)
    cache[key] = cc
    while len(cache) > 1 and sum(c.nbytes for c in cache.values()) > CHANGE_COLUMNS_BUDGET_BYTES:
        cache.popitem(last=False)
    return cc


class _StaticWoodbury:
    """StaticSolver-like: full-DOF solve with the healthy static factor + Woodbury."""

    def __init__(self, parent: LinearStructure, change: StiffnessChange, loc):
        self.n_dof, self.free, self.fixed = parent.n_dof, parent.free, parent.fixed
        # faults snapped to sleepers recur with other severities: their unit-column
        # solves are shared; a crack's region is continuous, so it never recurs
        columns = change_columns(parent, loc) if change.recurring_dofs else None
        self.solver = WoodburySolver(parent.static.factor, loc, change.dK_N_per_m, columns=columns)

    def solve(self, F):
        F = F.toarray() if sp.issparse(F) else np.asarray(F, dtype=float)
        u = np.zeros(F.shape)
        u[self.free] = self.solver.solve(F[self.free])
        return u


class UpdatedStructure(LinearStructure):
    """A faulted structure whose solvers reuse the healthy structure's factorisations.

    Static and Newmark solves: Woodbury on the healthy factors. Modal basis: Rayleigh-
    Ritz on the healthy modes plus the fault's static vectors (no new eigensolution of
    the full model), kept in reduced form (:meth:`ritz`; the passage reads the modes'
    rows, :attr:`basis` forms them on every DOF on request). Parameters as
    :func:`reanalysis`.
    """

    def __init__(self, healthy: LinearStructure, change: StiffnessChange):
        K, C = apply_change(healthy.K, healthy.C, change)
        super().__init__(K, healthy.M, C, healthy.fixed, f_max_hz=healthy.f_max_hz)
        self.healthy, self.change = healthy, change
        loc = np.full(healthy.n_dof, -1)
        loc[healthy.free] = np.arange(len(healthy.free))
        mask = loc[change.dofs] >= 0           # changes on fixed DOFs do not matter
        self._loc = loc[change.dofs[mask]]
        self._mask = mask
        self._static_wb = None
        self._ritz = None

    def _block(self, A):
        return A[np.ix_(self._mask, self._mask)]

    @property
    def static(self):
        if self._static_wb is None:
            ch = StiffnessChange(self.change.kind, self.change.params, self.change.dofs[self._mask],
                                 self._block(self.change.dK_N_per_m), self._block(self.change.dC_N_s_per_m),
                                 recurring_dofs=self.change.recurring_dofs)
            self._static_wb = _StaticWoodbury(self.healthy, ch, self._loc)
        return self._static_wb

    def static_solve(self, F):
        return self.static.solve(F)

    def _solve_columns(self, d: np.ndarray, chunk: int = 64) -> np.ndarray:
        # the healthy structure's cached columns, Woodbury-corrected: no new solves when
        # the healthy passages of the same wheels ran first
        G = self.healthy.static_columns(d)
        out = np.zeros_like(G)
        out[self.free] = self.static.solver.correct(G[self.free])
        return out

    def newmark_solver(self, dt_s: float, beta: float = 0.25, gamma: float = 0.5):
        key = (float(dt_s), float(beta), float(gamma))
        if key not in self._newmark:
            dA = self._block(self.change.dK_N_per_m) + gamma / (beta * dt_s) * self._block(self.change.dC_N_s_per_m)
            self._newmark[key] = WoodburySolver(self.healthy.newmark_solver(dt_s, beta, gamma), self._loc, dA)
        return self._newmark[key]

    # -- modal: Rayleigh-Ritz, kept in reduced form ---------------------------------
    # The passage needs the Ritz modes only at a few hundred DOFs (contact, observed),
    # their frequencies and damping ratios: all follow from the reduced solution
    # (coefficients Q of V = [Phi_h, Z]) without forming the n_dof x n_modes modes,
    # which took most of a scenario's re-analysis (~4 s on the default model).
    def ritz(self) -> "RitzSolution":
        """The Rayleigh-Ritz solution (:func:`ritz_solution`), computed once."""
        if self._ritz is None:
            self._ritz = ritz_solution(self, self.healthy, self.static.solver)
        return self._ritz

    @property
    def basis(self) -> ModalBasis:
        """The Ritz modes on every DOF as a ModalBasis (formed on first use; the passage
        reads :meth:`modal_rows` instead)."""
        if self._basis is None:
            self._basis = self.ritz().basis()
        return self._basis

    def modal_omega(self) -> np.ndarray:
        return self.ritz().omega_rad_per_s

    def modal_rows(self, dofs) -> np.ndarray:
        return self.ritz().rows(dofs)

    def modal_projection(self, A) -> np.ndarray:
        # (A Phi_h) Q1 + (A Z) Q2: the coefficients after the (few) observation rows,
        # not after the (many) observed DOFs
        R = self.ritz()
        P = self.healthy.modal_projection(A)
        if R.Q1 is None:
            return P
        A = sp.csr_matrix(A)
        Af = A if len(self.free) == self.n_dof else A[:, self.free]
        return P @ R.Q1 + np.asarray(Af @ R.Z) @ R.Q2

    @property
    def zeta(self) -> np.ndarray:
        """Modal damping ratios phi^T C phi / (2 omega) of the Ritz modes, from the
        reduced damping matrix V^T C V (C = C_h + dC; V^T C_h V from the healthy
        structure's Phi^T C_h Phi and the fault vectors' products)."""
        if self._zeta is None:
            self._zeta = self.ritz().damping_ratios(self.healthy, self._loc, self._block(self.change.dC_N_s_per_m))
        return self._zeta

    # -- static: Woodbury on the healthy columns, only the entries asked for ------------
    def _woodbury_t(self, dofs):
        """(L^-1 + U^T Z)^-1 U^T G_h[fault DOFs, dofs] (r, len(dofs)), or None for rank 0:
        G_f = G_h - Z t on the free DOFs (:meth:`WoodburySolver.correct`)."""
        wb = self.static.solver
        if not wb.rank:
            return None
        return sla.lu_solve(wb._cap, wb._U.T @ self.healthy.static_block(dofs, self.free[wb._dofs]))

    def static_block(self, dofs, rows) -> np.ndarray:
        rows = np.asarray(rows, dtype=np.int64)
        G = self.healthy.static_block(dofs, rows)
        t = self._woodbury_t(dofs)
        if t is None:
            return G
        loc = np.full(self.n_dof, -1)
        loc[self.free] = np.arange(len(self.free))
        lr = loc[rows]
        ok = lr >= 0
        out = np.zeros_like(G)
        out[ok] = G[ok] - self.static.solver.Z[lr[ok]] @ t
        return out

    def static_observed(self, dofs, S) -> np.ndarray:
        SG = self.healthy.static_observed(dofs, S)
        t = self._woodbury_t(dofs)
        if t is None:
            return SG
        S = sp.csr_matrix(S)
        Sf = S if len(self.free) == self.n_dof else S[:, self.free]
        return SG - np.asarray(Sf @ self.static.solver.Z) @ t


@dataclass(frozen=True)
class RitzSolution:
    """Rayleigh-Ritz modes phi = Phi_h Q1 + Z Q2 on the free DOFs, in reduced form.

    Attributes
    ----------
    eigenvalues_rad2_per_s2 : ndarray (n,)
    Q1 : ndarray (m, n) or None
        Coefficients of the healthy modes (None: the healthy modes themselves, rank 0).
    Q2 : ndarray (r, n)
        Coefficients of the fault vectors.
    Z : ndarray (n_free, r)
        Fault vectors K_h^-1 U, scaled to unit M-norm.
    healthy_modes : ndarray (n_dof, m)
    free : ndarray of int
    fixed_dofs : ndarray of int
    n_dof : int
    columns : ChangeColumns or None
        The fault DOFs' unit-column solves Z_E, with Z = Z_E W (W (m, r)): the damping
        products are read from their cached ones.
    W : ndarray (m, r) or None
    """

    eigenvalues_rad2_per_s2: np.ndarray
    Q1: np.ndarray | None
    Q2: np.ndarray
    Z: np.ndarray
    healthy_modes: np.ndarray
    free: np.ndarray
    fixed_dofs: np.ndarray
    n_dof: int
    columns: "ChangeColumns | None" = None
    W: np.ndarray | None = None

    @property
    def omega_rad_per_s(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.eigenvalues_rad2_per_s2, 0.0))

    def _free_modes(self):
        # the healthy modes on the free DOFs (no copy when nothing is fixed)
        P = self.healthy_modes
        return P if len(self.free) == self.n_dof else P[self.free]

    def rows(self, dofs) -> np.ndarray:
        """The Ritz modes at the given DOFs (len(dofs), n), m per sqrt(kg); zero at fixed DOFs."""
        d = np.asarray(dofs, dtype=np.int64)
        if self.Q1 is None:
            return self.healthy_modes[d]
        out = self.healthy_modes[d] @ self.Q1
        loc = np.full(self.n_dof, -1)
        loc[self.free] = np.arange(len(self.free))
        ld = loc[d]
        ok = ld >= 0
        out[ok] += self.Z[ld[ok]] @ self.Q2
        return out

    def basis(self) -> ModalBasis:
        """The Ritz modes on every DOF (n_dof x n products)."""
        lam = self.eigenvalues_rad2_per_s2
        freqs = np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * np.pi)
        if self.Q1 is None:
            return ModalBasis(freqs, lam, self.healthy_modes, self.fixed_dofs)
        phi = np.zeros((self.n_dof, len(lam)))
        phi[self.free] = self._free_modes() @ self.Q1 + self.Z @ self.Q2
        return ModalBasis(freqs, lam, phi, self.fixed_dofs)

    def damping_ratios(self, healthy: LinearStructure, change_loc: np.ndarray, dC: np.ndarray) -> np.ndarray:
        """zeta_j = phi_j^T (C_h + dC) phi_j / (2 omega_j) (0 for omega = 0), with
        phi = V q_j: q_j^T V^T C V q_j, V^T C_h V from Phi_h^T C_h Phi_h (the healthy
        structure's, cached), Phi_h^T C_h Z and Z^T C_h Z on the DOFs C_h touches, and
        V^T dC V on the change's free DOFs ``change_loc`` (block ``dC``)."""
        Ch = healthy.modal_damping_matrix()
        if self.Q1 is None:
            Q, B = np.eye(Ch.shape[0]), Ch.copy()
            Vl = self.healthy_modes[self.free[change_loc]]
        else:
            if self.columns is not None:                      # Z = Z_E W, products of Z_E cached
                PCZ_E, ZCZ_E = self.columns.damping_products()
                PCZ, ZCZ = PCZ_E @ self.W, self.W.T @ ZCZ_E @ self.W
            else:
                PCZ, ZCZ = damping_products(healthy, self.Z)
            B = np.block([[Ch, PCZ], [PCZ.T, ZCZ]])
            Q = np.concatenate([self.Q1, self.Q2], axis=0)
            Vl = np.concatenate([self.healthy_modes[self.free[change_loc]], self.Z[change_loc]], axis=1)
        if change_loc.size:
            B = B + Vl.T @ (dC @ Vl)
        c = np.einsum("ij,ij->j", Q, B @ Q)
        w = self.omega_rad_per_s
        return np.where(w > 0, c / (2 * np.where(w > 0, w, 1.0)), 0.0)


def ritz_solution(st: LinearStructure, healthy: LinearStructure, wb: WoodburySolver) -> RitzSolution:
    """Rayleigh-Ritz on V = [healthy modes Phi, healthy static responses Z = K^-1 U to
    the fault's DOF patterns U] with the faulted K = K_h + U L U^T and M.

    Z spans the faulted static responses too ((K_h + dK)^-1 U = Z (I + L U^T Z)^-1), so
    no further solve is needed. The reduced matrices use what is known: Phi^T M Phi = I,
    Phi^T K_h Phi = diag(w^2) (mass-normalised modes), K_h Z = U (so Phi^T K_h Z and
    Z^T K_h Z are local products on the fault's DOFs), and, the healthy modes being
    eigenvectors (K_h Phi = M Phi diag(w^2)), Phi^T M Z = diag(w^-2) Phi^T K_h Z =
    diag(w^-2) Phi^T U, a local product too (exact to the eigensolution's residual;
    the full-length product it replaces was most of a re-analysis: 3 GFLOP for a
    rank-48 fault, 26 for a voided sleeper's 416); only Z^T M Z needs full-length
    products. Ritz modes above the healthy basis's highest frequency are
    dropped: like the healthy truncated modes they act quasi-statically, which the
    passage's static correction (with the faulted flexibility) carries.

    Returns the solution in reduced form (:class:`RitzSolution`; its ``basis()`` is the
    full ModalBasis).
    """
    hb = healthy.basis
    free = st.free
    lam_h = np.asarray(hb.eigenvalues_rad2_per_s2, dtype=float)
    m = hb.modes.shape[1]
    if not wb.rank:
        return RitzSolution(lam_h, None, np.zeros((0, m)), np.zeros((len(free), 0)), hb.modes, free,
                            st.fixed, st.n_dof)
    Phi = hb.modes if len(free) == st.n_dof else hb.modes[free]
    Mf = healthy.submatrices()[1]
    Z = wb.Z
    cc = wb.columns
    # Z^T M Z: from the fault DOFs' cached unit-column product when there is one
    ZMZ = wb.reduced(cc.mass_gram()) if cc is not None else Z.T @ (Mf @ Z)
    nz = np.sqrt(np.diag(ZMZ))
    Z, ZMZ = Z / nz, ZMZ / np.outer(nz, nz)                    # unit M-norm columns
    U = wb._U / nz                                             # K_h Z = U on the fault DOFs
    d = wb._dofs
    UPhi, UZ = U.T @ Phi[d], U.T @ Z[d]                        # (r, m), (r, r)
    P = UPhi.T / lam_h[:, None] if np.all(lam_h > 0) else Phi.T @ (Mf @ Z)    # Phi^T M Z
    Kr = np.block([[np.diag(lam_h), UPhi.T], [UPhi, 0.5 * (UZ + UZ.T)]])
    VU = np.concatenate([UPhi.T, UZ.T], axis=0) * nz[None, :]  # V^T (U unscaled) (m+r, r)
    Kr += (VU * wb._lam[None, :]) @ VU.T                       # + V^T dK V, dK = U L U^T
    # M-orthonormal basis of span V: V T = [Phi, (Z - Phi P) S], S from the Schur
    # complement Z^T M Z - P^T P (the part of Z outside span Phi; directions with almost
    # none are dropped), so T^T Mr T = I with an (r, r) eigensolution instead of one of
    # size m + r
    sc, X = np.linalg.eigh(0.5 * (ZMZ + ZMZ.T) - P.T @ P)
    keep = sc > 1e-12 * max(sc.max(), 1.0)
    S = X[:, keep] / np.sqrt(sc[keep])
    # Kt = T^T Kr T with T = [[I, -P S], [0, S]], by blocks (the full product is
    # 2 (m + r)^3 flops: 6 GFLOP for a voided sleeper)
    PS = P @ S
    K11, K12, K21, K22 = Kr[:m, :m], Kr[:m, m:], Kr[m:, :m], Kr[m:, m:]
    A12 = K12 @ S - K11 @ PS
    A22 = S.T @ (K22 @ S - K21 @ PS) - PS.T @ A12
    Kt = np.block([[K11, A12], [A12.T, A22]])
    lam, Y = np.linalg.eigh(0.5 * (Kt + Kt.T))
    cut = lam <= lam_h.max() * (1 + 1e-9)
    Y1, Y2 = Y[:m, cut], Y[m:, cut]
    Q1, Q2 = Y1 - PS @ Y2, S @ Y2                              # Q = T Y
    return RitzSolution(lam[cut], Q1, Q2, Z, hb.modes, free, st.fixed, st.n_dof,
                        columns=cc, W=U if cc is not None else None)


def reanalysis(healthy: LinearStructure, change: StiffnessChange) -> UpdatedStructure:
    """Faulted structure reusing ``healthy``'s factorisations and modal basis (see
    :class:`UpdatedStructure`); pass it as ``structure=`` to
    :func:`pipeline.fe.passage.simulate_fe_passage`."""
    return UpdatedStructure(healthy, change)


def full_reanalysis(healthy: LinearStructure, change: StiffnessChange,
                    n_modes: int | None = None) -> LinearStructure:
    """The faulted structure from scratch (new factorisations, new eigensolution): the
    reference the reuse re-analysis is checked against."""
    K, C = apply_change(healthy.K, healthy.C, change)
    basis = None if n_modes is None else modal(K, healthy.M, n_modes=n_modes, fixed_dofs=healthy.fixed)
    return LinearStructure(K, healthy.M, C, healthy.fixed, f_max_hz=healthy.f_max_hz, basis=basis)
