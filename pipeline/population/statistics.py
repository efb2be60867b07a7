"""Detection statistics from the population: normalised features, healthy spread, signatures.

The feature of a candidate is the peak-to-peak of its noise-free signal over the passage
(pipeline.population.passage). A monitoring engineer removes what the passage explains
before looking for a fault: here each candidate's feature is regressed on the passage's
axle load and speed over the healthy fit passages (ordinary least squares,
``f = b0 + b1 Q/100 kN + b2 v/(10 m/s)``; axle load from weigh-in-motion or the shear
bridges themselves, speed from the axle-passing times), and the detector works on the
residual ``e = f - f_hat(Q, v)`` (with fewer than 5 fit passages only the mean is removed).

Fault signatures: a condition j re-analysed on fit passage p (same wheel loads) changes
the feature by ``F_j(p) - H(p)``; scaled to the population's mean passage,
``Delta_j = mean_p (F_j(p) - H(p)) mean(H) / H(p)`` (a stiffness change scales a
response with the load that excites it); a feature the passage barely excites
(``H(p) < mean(H) / 4``) keeps its absolute change. The healthy covariance is that of the residuals (plus the
sensor noise, pipeline.placement.detection), shrunk towards its diagonal by
:data:`SHRINKAGE` (the fit passages are far fewer than the candidates, so the sample
covariance alone is singular).

:func:`held_out_pod` checks the claims on passages the fit never saw: the matched
statistic of the selected set, with the fit's regression, mean, covariance and
signatures, on each held-out passage's faulted features (the fit's residuals are scaled
to a new passage's residual variance, ``(n - 1)/(n - p) (1 + p/n)`` for p regression
coefficients on n passages, so that the statistic is N(0, 1) on passages it never saw); a detection is a statistic
above the threshold Q^-1(pfa); a hit/miss POD curve (MIL-HDBK-1823A, pipeline.placement.pod)
over those trials per kind gives the measured POD at the claimed a90.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.special import ndtri

from pipeline.placement.features import FeatureSet
from pipeline.placement.pod import fit_hit_miss

__all__ = ["SHRINKAGE", "UNSTABLE_FACTOR", "covariates", "fit_normalisation", "population_feature_set",
           "unstable_conditions",
           "coefficient_of_variation", "held_out_pod", "META_COLUMNS"]

#: Shrinkage of the healthy residual covariance towards its diagonal (Ledoit & Wolf 2004
#: motivate shrinking a sample covariance of few samples; 0.5 is a fixed, stated choice).
SHRINKAGE = 0.5
#: Columns of population/features.parquet before the candidates' columns.
META_COLUMNS = ("passage", "scenario_id", "fault_kind", "location_m", "severity", "severity_unit", "held_out")
_MIN_REGRESSION_PASSAGES = 5
#: A re-analysed feature above this many times the largest healthy feature is a blown-up
#: re-analysis, not a response (:func:`unstable_conditions`).
UNSTABLE_FACTOR = 100.0


def covariates(passages: pd.DataFrame) -> np.ndarray:
    """Regression design of passages: [1, axle load / 100 kN, speed / (10 m/s)]."""
    return np.column_stack([np.ones(len(passages)), passages["axle_load_N"].to_numpy(float) / 1e5,
                            passages["speed_mps"].to_numpy(float) / 10.0])


def fit_normalisation(H: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """Least-squares coefficients B (n_cov, n_sensors) of H (n, n_sensors) on Z (n, n_cov);
    only the intercept (the mean) with fewer than 5 passages."""
    if len(H) < _MIN_REGRESSION_PASSAGES:
        B = np.zeros((Z.shape[1], H.shape[1]))
        B[0] = H.mean(axis=0)
        return B
    return np.linalg.lstsq(Z, H, rcond=None)[0]


def _split(value) -> dict:
    feats, passages = value["features"], value["passages"].set_index("index")
    ids = [c for c in feats.columns if c not in META_COLUMNS]
    healthy = feats[feats["scenario_id"] == "healthy"].set_index("passage")
    return {"feats": feats, "passages": passages, "ids": ids, "healthy": healthy}


def population_feature_set(value, normalise: bool = True):
    """The placement's FeatureSet from the population stage's value (or its tables read
    back: a mapping with "features", "passages", "conditions", "candidates", "noise_std").

    Healthy samples: the fit passages' residuals (module docstring); fault samples: one
    per condition, its signature. Returns (FeatureSet, info) with info: B (regression),
    ids, fit passages, mean healthy feature, raw and residual CV per candidate.
    """
    s = _split(value)
    feats, passages, ids, healthy = s["feats"], s["passages"], s["ids"], s["healthy"]
    fit_p = [int(p) for p in healthy.index if not bool(passages.loc[p, "held_out"])]
    if len(fit_p) < 2:
        raise ValueError(f"population: {len(fit_p)} fit passage(s); the healthy spread needs >= 2 "
                         "(raise population.n_passages or lower population.held_out_share)")
    H = healthy.loc[fit_p, ids].to_numpy(float)
    Z = covariates(passages.loc[fit_p])
    B = fit_normalisation(H, Z) if normalise else fit_normalisation(H, Z[:, :1])
    Zb = Z if normalise else Z[:, :1]
    # residuals scaled to the variance of a NEW passage's residual: the regression's
    # p coefficients take p - 1 more degrees of freedom than the mean (ddof), and the
    # fitted line's own error adds p/n (the mean leverage) to a prediction's variance
    n, n_cov = H.shape[0], Zb.shape[1] if len(H) >= _MIN_REGRESSION_PASSAGES else 1
    inflation = (n - 1) / max(n - n_cov, 1) * (1.0 + n_cov / n)
    E = (H - Zb @ B) * np.sqrt(inflation)
    h_mean = H.mean(axis=0)
    fault = feats[(feats["scenario_id"] != "healthy") & ~feats["held_out"].astype(bool)]
    excluded = unstable_conditions(value)
    fault = fault[~fault["scenario_id"].isin(excluded)]
    conds = value["conditions"].set_index("scenario_id")
    rows, sig = [], []
    for sid, g in fault.groupby("scenario_id", sort=True):
        base = healthy.loc[g["passage"].to_numpy(int), ids].to_numpy(float)
        F = g[ids].to_numpy(float)
        # the change scaled to the mean passage by h_mean / H(p); a feature its passage
        # barely excites (H(p) < h_mean / 4, e.g. a lateral gauge on an unloaded rail)
        # keeps its absolute change: a ratio of near-zero features is no scale
        scale = np.where((h_mean > 0) & (base > 0.25 * h_mean), h_mean / np.where(base > 0, base, 1.0), 1.0)
        sig.append(((F - base) * scale).mean(axis=0))
        c = conds.loc[sid]
        rows.append({"scenario_id": sid, "label": sid, "fault_kind": c["fault_kind"],
                     "location_m": float(c["location_m"]), "severity": float(c["severity"]),
                     "severity_unit": str(c["severity_unit"]), "passage": int(g["passage"].iloc[0])})
    samples = pd.DataFrame(
        [{"scenario_id": "healthy", "label": "healthy", "fault_kind": "healthy", "location_m": np.nan,
          "severity": 0.0, "severity_unit": "1", "passage": p} for p in fit_p] + rows)
    samples.insert(0, "run", np.zeros(len(samples), dtype=np.int64))
    samples["group"] = [f"0/{sid}/{p}" for sid, p in zip(samples["scenario_id"], samples["passage"])]
    samples["duration_s"] = np.nan
    samples = samples[["run", "scenario_id", "passage", "group", "label", "fault_kind", "location_m",
                       "severity", "severity_unit", "duration_s"]]
    X = np.vstack([E] + ([np.array(sig)] if sig else []))
    cand = value["candidates"].set_index(value["candidates"]["sensor_id"].astype(str)).loc[ids]
    kinds = tuple(cand["kind"].astype(str))
    noise = np.asarray(value["noise_std"], float)
    fs = FeatureSet(X[:, :, None], noise[:, None], ("peak_to_peak_residual" if normalise else "peak_to_peak",),
                    tuple(ids), tuple("m/s^2" if k == "accelerometer" else "1" for k in kinds), kinds, samples)
    mean_abs = np.where(np.abs(h_mean) > 0, np.abs(h_mean), np.nan)
    info = {"B": B, "ids": ids, "fit_passages": fit_p, "healthy_mean": h_mean, "inflation": inflation,
            "excluded": excluded,
            "cv_raw": H.std(axis=0, ddof=1) / mean_abs,
            "cv_residual": (H - Zb @ B).std(axis=0, ddof=n_cov) / mean_abs,
            "normalise": normalise}
    return fs, info


def unstable_conditions(value, factor: float = UNSTABLE_FACTOR) -> list[str]:
    """Fault conditions whose re-analysed features are not finite or exceed ``factor``
    times the largest healthy feature anywhere (a re-analysis that blew up: measured on a
    loose fastening of severity 0.8 at the 5.125 m bearer, features of 1e58-1e60 against
    1.2e3 healthy). They are left out of the signatures and the held-out check, and
    listed (the placement's metrics)."""
    s = _split(value)
    feats, ids = s["feats"], s["ids"]
    H = s["healthy"][ids].to_numpy(float)
    limit = factor * float(np.nanmax(np.abs(H))) if H.size else np.inf
    faulted = feats[feats["scenario_id"] != "healthy"]
    F = faulted[ids].to_numpy(float)
    bad = ~np.isfinite(F).all(axis=1) | (np.abs(np.nan_to_num(F, nan=np.inf)).max(axis=1) > limit)
    return sorted(set(faulted.loc[bad, "scenario_id"].astype(str)))


def coefficient_of_variation(info: dict, candidates: pd.DataFrame, selected_ids) -> pd.DataFrame:
    """The healthy population's coefficient of variation (sd / mean, ddof 1) of the feature,
    raw and after the load-and-speed normalisation, per selected sensor."""
    idx = {sid: i for i, sid in enumerate(info["ids"])}
    kind = dict(zip(candidates["sensor_id"].astype(str), candidates["kind"].astype(str)))
    rows = [{"sensor_id": sid, "kind": kind.get(sid, ""), "cv_raw": float(info["cv_raw"][idx[sid]]),
             "cv_normalised": float(info["cv_residual"][idx[sid]]),
             "healthy_mean": float(info["healthy_mean"][idx[sid]])} for sid in selected_ids]
    return pd.DataFrame(rows)


def held_out_pod(value, info: dict, estimator, selected_ids, pod: pd.DataFrame, pfa: float) -> pd.DataFrame:
    """Measured POD on the held-out passages at each kind's claimed a90 (module docstring).

    Returns one row per fault kind: kind, claimed_a90, n_trials (held-out faulted
    passages), n_detected, measured_pod_at_a90 (hit/miss fit, NaN if not estimable),
    claimed_pod (0.9), false_alarms / n_healthy_held_out, note.
    """
    s = _split(value)
    feats, passages, ids = s["feats"], s["passages"], s["ids"]
    held = feats[feats["held_out"].astype(bool) & ~feats["scenario_id"].isin(info.get("excluded", []))]
    if held.empty:
        return pd.DataFrame(columns=["fault_kind", "claimed_a90", "n_trials", "n_detected", "measured_pod_at_a90",
                                     "claimed_pod", "false_alarms", "n_healthy_held_out", "note"])
    idx = [info["ids"].index(sid) for sid in selected_ids]
    stats = estimator.detection_stats_ if hasattr(estimator, "detection_stats_") else None
    fs, _ = population_feature_set(value, normalise=info["normalise"])
    X = fs.values[:, :, 0]
    lab = fs.labels
    E = X[lab == "healthy"][:, idx]
    mu = E.mean(axis=0)
    noise = fs.noise_std[idx, 0]
    C = np.cov(E, rowvar=False, ddof=1) if len(E) > 1 else np.zeros((len(idx), len(idx)))
    C = np.atleast_2d(C)
    C = (1 - SHRINKAGE) * C + SHRINKAGE * np.diag(np.diag(C)) + np.diag(noise ** 2)
    del stats
    z = float(-ndtri(pfa))
    sig = {lab[i]: X[i, idx] - mu for i in range(len(lab)) if lab[i] != "healthy"}

    def statistic(x, delta):
        w = np.linalg.solve(C, delta)
        d = float(np.sqrt(max(delta @ w, 0.0)))
        return (float(w @ (x - mu)) / d) if d > 0 else -np.inf

    def resid(row):
        p = passages.loc[[int(row["passage"])]]
        Zp = covariates(p) if info["normalise"] else covariates(p)[:, :1]
        return row[ids].to_numpy(float)[[info["ids"].index(i) for i in selected_ids]] - (Zp @ info["B"])[0, idx]

    conds = value["conditions"].set_index("scenario_id")
    trials = []
    for _, row in held[held["scenario_id"] != "healthy"].iterrows():
        sid = row["scenario_id"]
        if sid not in sig:
            continue
        trials.append((conds.loc[sid, "fault_kind"], float(conds.loc[sid, "severity"]),
                       statistic(resid(row), sig[sid]) > z))
    h_rows = held[held["scenario_id"] == "healthy"]
    false_alarms = 0
    for _, row in h_rows.iterrows():
        x = resid(row)
        false_alarms += int(any(statistic(x, d) > z for d in sig.values()))
    out = []
    claimed = pod.drop_duplicates("fault_kind").set_index("fault_kind")
    for kind in sorted({t[0] for t in trials}):
        tk = [(sev, hit) for k, sev, hit in trials if k == kind]
        sev = np.array([t[0] for t in tk])
        hit = np.array([t[1] for t in tk], dtype=float)
        a90 = float(claimed.loc[kind, "a90"]) if kind in claimed.index else np.nan
        measured, note = np.nan, ""
        if np.isfinite(a90):
            try:
                fit = fit_hit_miss(sev, hit, link="probit", log_severity=bool(np.all(sev > 0)))
                measured = float(fit.pod(a90))
            except ValueError as err:
                note = str(err)
                # all hits or all misses above/below: the empirical rate at severities >= a90
                at = hit[sev >= a90]
                if at.size:
                    note += f"; empirical rate at severities >= a90: {at.mean():.3g} of {at.size}"
        else:
            note = "claimed a90 not estimable"
        out.append({"fault_kind": kind, "claimed_a90": a90, "n_trials": int(len(tk)),
                    "n_detected": int(hit.sum()), "measured_pod_at_a90": measured, "claimed_pod": 0.9,
                    "false_alarms": false_alarms, "n_healthy_held_out": int(len(h_rows)), "note": note})
    return pd.DataFrame(out)
