"""The modal receptance's per-(basis, η) decomposition cache changes no result.

Reference: the uncached modal receptance, as computed before the cache existed
(:func:`_reference_modal`: the first-order eigen-decomposition and the residual
flexibility recomputed on every call, a copy of the former
``pipeline.fe.receptance._modal_receptance``). Cached and uncached receptances must agree
to 1e-10 relative (measured: bit-identical) on the coarse model with modes to 1.2 kHz.
"""

import numpy as np
import pandas as pd
import scipy.linalg as sla

from pipeline.fe.calibration import eta_study
from pipeline.fe.reference import reference_receptance_table
from pipeline.fe.track_model import DampingChange
from pipeline.fe.receptance import ModalReceptanceCache, load_weights, point_receptance, receptance_comparison
from tests.fe.test_track_model import coarse_model

RTOL = 1e-10


def _reference_modal(model, basis, f_hz, x, direction):
    W = load_weights(model, x, direction)
    n = len(basis.freqs_hz)
    Cr = model.modal_damping_matrix(basis)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(basis.eigenvalues_rad2_per_s2), -Cr]])
    lam, V = sla.eig(A)
    Vinv = np.linalg.inv(V)
    Pw = np.asarray((W.T @ basis.modes))
    a = Pw @ V[:n, :]
    b = Vinv[:, n:] @ Pw.T
    w = 2 * np.pi * f_hz
    H = np.einsum("ok,fk,ki->foi", a, 1.0 / (1j * w[:, None] - lam[None, :]), b)
    G = np.asarray(W.T @ model.static_solver().solve(W.toarray()))
    R = G - (Pw / basis.eigenvalues_rad2_per_s2) @ Pw.T
    return np.einsum("fjj->fj", H + R[None])


def _close(a, b):
    np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL * np.max(np.abs(b)))


def test_cached_point_receptance_equals_uncached():
    """Both directions and two η through one cache (each η decomposed once, the second
    direction a hit) against the uncached reference; a third η and a changed C are
    misses, not stale hits."""
    m, _ = coarse_model()
    basis = m.modal_basis(f_max_hz=1200.0)
    f = np.geomspace(10.0, 3000.0, 37)
    x = m.receptance_points_m()
    cache = ModalReceptanceCache()
    for eta in (0.2, 0.6):
        me = m.with_eta(eta)
        for d in ("vertical", "lateral"):
            h = point_receptance(me, f, x, d, basis=basis, cache=cache)
            _close(h, _reference_modal(me, basis, f, x, d))
            _close(point_receptance(me, f, x, d, basis=basis), h)
    assert (cache.misses, cache.hits) == (2, 2)
    m3 = m.with_eta(0.35)
    _close(point_receptance(m3, f, x, "vertical", basis=basis, cache=cache),
           _reference_modal(m3, basis, f, x, "vertical"))
    assert cache.misses == 3
    # a changed damping matrix (as a fault would make it) is a new entry
    mc = m3.with_damping_change(DampingChange((0.5 * m3.C).tocsr(), "test: C scaled by 1.5"))
    _close(point_receptance(mc, f, x, "vertical", basis=basis, cache=cache),
           _reference_modal(mc, basis, f, x, "vertical"))
    assert cache.misses == 4


def test_receptance_table_from_eta_study_cache_equals_uncached():
    """As the FE stage runs it: the η study fills the cache, the receptance table
    (vertical and lateral, η values the study evaluated) decomposes nothing anew and
    equals the table computed without any cache."""
    m, cfg = coarse_model()
    basis = m.modal_basis(f_max_hz=1200.0)
    ref = reference_receptance_table(cfg)
    ref = ref[ref.frequency_hz.isin(np.sort(ref.frequency_hz.unique())[::10])]
    etas = [0.3, 0.5]
    cache = ModalReceptanceCache()
    eta_study(m, reference_receptance_table(cfg, "viscous"), etas, basis=basis, cache=cache)
    assert cache.misses == len(etas)
    cached = receptance_comparison(m, ref, etas=etas, basis=basis, cache=cache)
    assert cache.misses == len(etas) and cache.hits == 2 * len(etas)
    plain = receptance_comparison(m, ref, etas=etas, basis=basis, cache=False)
    pd.testing.assert_frame_equal(cached, plain, check_exact=False, rtol=RTOL, atol=0.0)
    fe = plain[(plain.model == "fe")]
    for (d, eta), g in fe.groupby(["direction", "eta"]):
        h = _reference_modal(m.with_eta(eta), basis, np.sort(g.frequency_hz.unique()), m.receptance_points_m(), d)
        got = np.column_stack([g[g.location == loc].sort_values("frequency_hz").receptance_real_m_per_N.to_numpy()
                               + 1j * g[g.location == loc].sort_values("frequency_hz").receptance_imag_m_per_N.to_numpy()
                               for loc in ("sleeper", "midspan")])
        _close(got, h)
