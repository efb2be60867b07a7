"""Detection criterion: Pd formula, Mahalanobis distance, incremental updates, monotonicity."""

import numpy as np
import pytest
from scipy.stats import norm

from pipeline.placement import (DetectionObjective, SensorPlacement, brute_force_maximize,
                                detection_probability, greedy_maximize, healthy_statistics,
                                mahalanobis_distance)


def _random_problem(rng, n=8, n_healthy=40, n_scen=5):
    healthy = rng.normal(size=(n_healthy, 3)) @ rng.normal(size=(3, n))
    _, diag, factor = healthy_statistics(healthy, noise_std=rng.uniform(0.3, 1.0, n))
    sig = rng.normal(size=(n_scen, n)) * rng.uniform(0, 2, (n_scen, n))
    return sig, diag, factor


def test_pd_formula_matches_monte_carlo_threshold_test():
    """Reference: Monte-Carlo of the matched statistic T = Δᵀ Σ⁻¹ (y - μ) on correlated
    Gaussian sensors, threshold at the empirical (1 - Pfa) quantile of healthy T.
    Tolerance 0.02 on Pd (MC standard error ~0.002 with 2e5 samples)."""
    rng = np.random.default_rng(11)
    a = rng.normal(size=(3, 3))
    cov = a @ a.T + 0.5 * np.eye(3)
    chol = np.linalg.cholesky(cov)
    delta = np.array([0.8, -0.5, 1.1])
    delta *= 2.5 / mahalanobis_distance(delta, cov)  # d = 2.5: Pd on the steep part
    w = np.linalg.solve(cov, delta)
    for pfa in (1e-2, 5e-2):
        healthy = rng.normal(size=(400_000, 3)) @ chol.T
        faulty = rng.normal(size=(200_000, 3)) @ chol.T + delta
        threshold = np.quantile(healthy @ w, 1 - pfa)
        pd_mc = np.mean(faulty @ w > threshold)
        pd_formula = detection_probability(mahalanobis_distance(delta, cov), pfa)
        assert abs(pd_mc - pd_formula) < 0.02, (pfa, pd_mc, pd_formula)
        assert 0.2 < pd_formula < 0.95  # the comparison is made on the steep part


def test_estimator_detection_table_matches_monte_carlo_noisy_sensors():
    """Reference: Monte-Carlo of noisy sensors. Features = speed/load factor (common to
    all sensors) + independent sensor noise; the detector uses the estimator's learnt
    mean, covariance and signature on the selected sensors, threshold from simulated
    healthy passages at Pfa. Tolerance 0.02 on every scenario's Pd."""
    rng = np.random.default_rng(5)
    n, pfa = 6, 1e-2
    load = rng.uniform(0.5, 1.5, n)           # sensitivity of each sensor to load variation
    noise = rng.uniform(0.2, 0.5, n)          # sensor noise std, feature units
    sig = {"crack": np.array([0.0, 0.0, 0.9, 0.5, 0.0, 0.0]),
           "pad": np.array([0.3, 0.0, 0.0, 0.0, 0.4, 0.6])}

    def clean(m, shift):
        return rng.normal(size=(m, 1)) * load + shift

    train = np.vstack([clean(20_000, 0.0)] + [clean(2_000, s) for s in sig.values()])
    labels = np.array(["healthy"] * 20_000 + ["crack"] * 2_000 + ["pad"] * 2_000)
    est = SensorPlacement(criterion="detection", n_sensors=3, pfa=pfa).fit(train, labels, noise)
    sel = est.selected_
    mean = train[labels == "healthy"].mean(axis=0)[sel]
    cov = np.cov(train[labels == "healthy"][:, sel].T) + np.diag(noise[sel] ** 2)
    for j, name in enumerate(est.fault_labels_):
        delta = train[labels == name].mean(axis=0)[sel] - mean
        w = np.linalg.solve(cov, delta)
        noisy_h = clean(200_000, 0.0)[:, sel] + rng.normal(size=(200_000, 3)) * noise[sel]
        noisy_f = clean(200_000, sig[name])[:, sel] + rng.normal(size=(200_000, 3)) * noise[sel]
        threshold = np.quantile((noisy_h - mean) @ w, 1 - pfa)
        pd_mc = np.mean((noisy_f - mean) @ w > threshold)
        assert abs(pd_mc - est.detection_table_[-1, j]) < 0.02, (name, pd_mc)


def test_incremental_distances_match_direct_solve():
    """Reference: d² = Δ_Sᵀ Σ_SS⁻¹ Δ_S by a dense Cholesky solve of the explicit Σ_SS.
    Tolerance 1e-9 relative."""
    rng = np.random.default_rng(3)
    sig, diag, factor = _random_problem(rng, n=10)
    obj = DetectionObjective.for_detection(sig, np.full(5, 0.2), diag, factor)
    chosen = [7, 2, 9, 0]
    for s in chosen:
        obj.add(s)
    cov = (factor @ factor.T + np.diag(diag))[np.ix_(chosen, chosen)]
    direct = mahalanobis_distance(sig[:, chosen], cov)
    np.testing.assert_allclose(obj.distances(), direct, rtol=1e-9)
    pd = detection_probability(direct, 1e-3)
    assert obj.value == pytest.approx(pd.mean(), rel=1e-12)


def test_cached_gains_match_fresh_evaluation():
    """Reference: gain of i = f(S ∪ {i}) - f(S) from a fresh objective. Tolerance 1e-12."""
    rng = np.random.default_rng(4)
    for covariance in ("sample", "diagonal"):
        healthy = rng.normal(size=(30, 3)) @ rng.normal(size=(3, 9))
        _, diag, factor = healthy_statistics(healthy, 0.5, covariance)
        sig = np.zeros((4, 9))
        sig[np.arange(4), [1, 3, 5, 7]] = 1.5  # local faults: sparse signatures
        obj = DetectionObjective.for_detection(sig, np.full(4, 0.25), diag, factor)
        obj.add(3)
        obj.add(1)
        for i in (0, 2, 4, 5, 6, 7, 8):
            fresh = DetectionObjective.for_detection(sig, np.full(4, 0.25), diag, factor)
            for s in (3, 1, i):
                fresh.add(s)
            assert obj.gains([i])[0] == pytest.approx(fresh.value - obj.value, abs=1e-12)


def test_objective_is_monotone_on_random_problems():
    """Reference: the Schur complement d²(S ∪ i) = d²(S) + r²/v >= d²(S) and Pd rises with d,
    so every marginal gain is >= 0 (checked exhaustively over chains of 50 problems)."""
    rng = np.random.default_rng(8)
    for _ in range(50):
        sig, diag, factor = _random_problem(rng)
        obj = DetectionObjective.for_detection(sig, rng.dirichlet(np.ones(5)), diag, factor)
        for s in rng.permutation(8)[:5]:
            before = obj.value
            assert np.all(obj.gains(np.arange(8)) >= 0)
            obj.add(int(s))
            assert obj.value >= before - 1e-15


def test_reference_gauge_makes_detection_supermodular():
    """Counter-example to submodularity stated in the docs (reference: hand analysis).
    Gauge A sees the fault (Δ = 1) plus common-mode load variation (std 3); gauge B sees
    the same load variation only; gauge C sees Δ = 1 with independent variation std 1.
    Alone: d_A = 1/sqrt(9 + 0.01), d_B = 0, d_C = 1/sqrt(1 + 0.01). Together A - B cancels
    the load: d_AB² = [Σ_AB⁻¹]_11 = 9.01/(9.01² - 81) ≈ 50.0. Greedy (k = 2) takes C first
    and misses {A, B}: its Pd is below (1 - 1/e) of the optimum."""
    load = np.array([3.0, 3.0, 0.0])
    factor = np.column_stack([load, [0.0, 0.0, 1.0]])
    diag = np.full(3, 0.1 ** 2)
    obj = DetectionObjective.for_detection(np.array([[1.0, 0.0, 1.0]]), [1.0], diag, factor)
    greedy = greedy_maximize(obj, 2, lazy=False)
    best, best_set = brute_force_maximize(obj, 2)
    assert greedy.selected[0] == 2
    assert sorted(best_set.tolist()) == [0, 1]
    assert best == pytest.approx(detection_probability(np.sqrt(9.01 / (9.01**2 - 81)), 1e-3),
                                 rel=1e-9)
    assert greedy.value < (1 - 1 / np.e) * best


def test_separability_rows_use_half_distance():
    """Reference: two Gaussian classes at Mahalanobis distance d are told apart by the
    midpoint linear discriminant with probability Φ(d/2). One sensor, Δ1 = 1, Δ2 = 3,
    σ = 1: d = 2, Φ(1) = 0.8413."""
    x = np.array([[0.0], [0.0], [1.0], [3.0]])
    est = SensorPlacement(criterion="detection", n_sensors=1, separability_weight=1.0,
                          covariance="diagonal")
    rng = np.random.default_rng(0)
    healthy = rng.normal(size=(200_000, 1))
    healthy = (healthy - healthy.mean()) / healthy.std(ddof=1)
    x = np.vstack([healthy, [[1.0]], [[3.0]]])
    labels = np.array(["healthy"] * healthy.shape[0] + ["f1", "f2"])
    est.fit(x, labels)
    assert est.objective_values_[-1] == pytest.approx(norm.cdf(1.0), abs=1e-6)


@pytest.mark.parametrize("bad", [
    dict(pfa=0.0), dict(pfa=1.5), dict(criterion="entropy"), dict(n_sensors=0),
    dict(separability_weight=2.0), dict(covariance="full")])
def test_bad_parameters_raise(bad):
    x = np.random.default_rng(0).normal(size=(10, 4))
    labels = np.array(["healthy"] * 8 + ["f"] * 2)
    with pytest.raises(ValueError):
        SensorPlacement(**bad).fit(x, labels, noise=0.1)


def test_detection_needs_healthy_and_fault_labels():
    x = np.random.default_rng(0).normal(size=(10, 4))
    with pytest.raises(ValueError, match="needs labels"):
        SensorPlacement(n_sensors=2).fit(x)
    with pytest.raises(ValueError, match="no fault scenario"):
        SensorPlacement(n_sensors=2).fit(x, np.array(["healthy"] * 10))
    with pytest.raises(ValueError, match="healthy_label"):
        SensorPlacement(n_sensors=2).fit(x, np.array(["a"] * 10))


def test_detection_margins_do_not_depend_on_the_units_of_other_candidates():
    """Reference: the Mahalanobis size d = sqrt(delta' Sigma^-1 delta) of a sensor set is
    invariant to rescaling each feature (Sigma and delta scale together), so giving one
    kind of candidate features 1e6 times larger (m/s^2 beside strain) must leave every
    d of the other candidates unchanged (rel 1e-6). A ridge on the mean variance of all
    candidates broke this: on the default run's population it swamped the strain
    gauges' variance (1e-12) with the accelerometers' (1e2) and no gauge was ranked."""
    rng = np.random.default_rng(4)
    n_h, n_c = 12, 6
    healthy = 1e-5 * (1 + 0.02 * rng.standard_normal((n_h, n_c)))
    faults = healthy.mean(axis=0) + 1e-7 * np.eye(n_c)[:3]
    x = np.vstack([healthy, faults])
    y = np.array(["healthy"] * n_h + ["f0", "f1", "f2"])
    noise = np.full(n_c, 1e-9)
    scale = np.array([1.0, 1.0, 1.0, 1e6, 1e6, 1e6])
    d = []
    for s in (np.ones(n_c), scale):
        est = SensorPlacement(criterion="detection", n_sensors=1, fixed=[0]).fit(x * s, y, noise * s)
        d.append(np.asarray(est.detection_margins_)[-1])
    np.testing.assert_allclose(d[1], d[0], rtol=1e-6)
