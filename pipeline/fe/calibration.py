"""Calibration of the FE track substructure to the MBS track description.

Pads (Pillai et al. 2022, sec. 2.2)
    A pad of thickness L and loaded area A compressed by f shortens by
    δ = f·L/(A·E); with f = k·δ its equivalent Young's modulus is E = k·L/A.
    The MBS rail seat is one spring: railpad and baseplate pad in series,
    k_seat = 1/(1/k_railpad + 1/k_baseplate_pad) (``TrackConfig.rail_seat_stiffness_N_per_m``).
    The FE models the two pads as separate solid blocks with the steel baseplate between
    them; each block gets E = k·L/A from its own stiffness, so the blocks in series
    (the baseplate is about 10⁴ times stiffer) reproduce k_seat. A is the pad footprint
    *as meshed* (the railpad is as wide as the flat part of the rail foot's bottom face),
    so the block stiffness is exact, not just the nominal one
    (:func:`pipeline.fe.track_model.pad_modulus_Pa`). With a pad Poisson's ratio
    of 0 (``fe.pad_poisson``, the default) a block between rigid plates is in uniaxial
    stress and k = E·A/L holds exactly; with ν > 0 the lateral restraint stiffens it.
Damping
    Stiffness-proportional Rayleigh damping of the pad materials, α = 0, β = η/ω_i, so
    the modal damping ratio ζ(ω) = β·ω/2 equals η/2 at ω_i, the rail-on-pad resonance of
    the reference (MBS) receptance. The ballast dashpots are c = η_b·k_b/ω_b with ω_b
    the MBS track's time-domain ballast reference frequency
    (:func:`pipeline.fe.reference.plain_line_omegas_rad_per_s`), the same dashpots as the
    exudyn track's.
Reference
    The MBS track as simulated (viscous, time domain) where the FE region is, and the
    plain-line resonances ω_1, ω_i: :mod:`pipeline.fe.reference`.
Build
    :func:`pipeline.fe.track_model.build_track_fe`: mesh, calibrate (the pads, the seat
    calibration, β, the ballast dashpots) and assemble, recorded in
    :class:`pipeline.fe.track_model.Calibration`.
η study (this module)
    Receptance misfit: RMS over the log-spaced frequencies in [fe.misfit_f_min_hz,
    fe.misfit_f_max_hz] (10–3000 Hz) and over the two vertical point receptances (over a
    sleeper and at mid-span) of 20·log10(|H_fe|/|H_mbs|), in dB. The chosen η minimises it.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from pipeline import progress
from pipeline.fe.receptance import point_receptance
from pipeline.fe.reference import local_reference_receptance
from pipeline.fe.track_model import build_track_fe

__all__ = ["receptance_misfit_db", "eta_study", "choose_eta", "calibration_record", "calibrated_track_fe"]


def receptance_misfit_db(frequency_hz, h_fe, h_ref, f_min_hz: float = 10.0,
                         f_max_hz: float = 3000.0) -> float:
    """RMS of 20·log10(|H_fe|/|H_ref|) over the band [f_min, f_max] (dB).

    Parameters
    ----------
    frequency_hz : array (n_f,)
    h_fe, h_ref : arrays (n_f,) or (n_f, k)
        Complex or magnitude receptances, m/N; several columns are pooled.
    f_min_hz, f_max_hz : float
        Band edges, Hz.

    Returns
    -------
    float
        Misfit in dB (0 for identical magnitudes).
    """
    f = np.asarray(frequency_hz, dtype=float)
    a, b = np.abs(np.asarray(h_fe)), np.abs(np.asarray(h_ref))
    if a.shape != b.shape or a.shape[0] != f.shape[0]:
        raise ValueError(f"h_fe {a.shape}, h_ref {b.shape} and frequency_hz {f.shape} must match")
    if not f_min_hz < f_max_hz:
        raise ValueError(f"f_min_hz must be < f_max_hz, got {f_min_hz}, {f_max_hz}")
    band = (f >= f_min_hz * (1 - 1e-12)) & (f <= f_max_hz * (1 + 1e-12))
    if not band.any():
        raise ValueError(f"no frequencies in the band [{f_min_hz}, {f_max_hz}] Hz")
    d = 20 * np.log10(a[band] / b[band])
    return float(np.sqrt(np.mean(d ** 2)))


def eta_study(model, reference: pd.DataFrame, eta_candidates, rail: int | None = None,
              basis=None, f_min_hz: float = 10.0, f_max_hz: float = 3000.0, cache=None) -> pd.DataFrame:
    """Receptance misfit of the FE model for each candidate pad loss factor η.

    One modal basis serves every η (K and M do not depend on it); for each η the pad
    β = η/ω_i is applied and the vertical receptances over a sleeper and at mid-span
    are compared with the reference by :func:`receptance_misfit_db`.

    ``cache`` (:class:`pipeline.fe.receptance.ModalReceptanceCache`, optional) keeps each
    η's modal eigen-decomposition for later receptances (the stage's receptance table);
    the results do not depend on it.

    Returns
    -------
    DataFrame
        eta, beta_s, misfit_db, misfit_sleeper_db, misfit_midspan_db.
    """
    etas = np.asarray(list(eta_candidates), dtype=float)
    if etas.size == 0 or np.any(~(etas > 0)):
        raise ValueError(f"eta_candidates must be a non-empty list of values > 0, got {eta_candidates}")
    ref = reference[reference.direction == "vertical"]
    f = np.sort(ref.frequency_hz.unique())
    h_ref = np.column_stack([ref[ref.location == loc].sort_values("frequency_hz")
                             .receptance_abs_m_per_N.to_numpy() for loc in ("sleeper", "midspan")])
    x = model.receptance_points_m()
    if basis is None:
        with progress.task("modes (eigen-solve)"):
            basis = model.modal_basis()
    rows = []
    with progress.task("eta study", total=len(etas), unit="eta") as step:
        for eta in etas:
            step.update(step.done, detail=f"eta = {eta:g}")
            m = model.with_eta(float(eta))
            h = point_receptance(m, f, x, "vertical", rail=rail, basis=basis, cache=cache)
            rows.append(dict(eta=float(eta), beta_s=m.calibration.pad_beta_s,
                             misfit_db=receptance_misfit_db(f, h, h_ref, f_min_hz, f_max_hz),
                             misfit_sleeper_db=receptance_misfit_db(f, h[:, 0], h_ref[:, 0], f_min_hz, f_max_hz),
                             misfit_midspan_db=receptance_misfit_db(f, h[:, 1], h_ref[:, 1], f_min_hz, f_max_hz)))
            step.advance()
    return pd.DataFrame(rows)


def choose_eta(study: pd.DataFrame) -> float:
    """The η of the smallest misfit in an :func:`eta_study` table."""
    if study.empty:
        raise ValueError("study: empty table")
    return float(study.eta.to_numpy()[int(np.argmin(study.misfit_db.to_numpy()))])


def calibration_record(model, study: pd.DataFrame | None = None) -> dict:
    """Content of fe/calibration.json: every derived value with its inputs.

    Returns
    -------
    dict
        The model's :class:`~pipeline.fe.track_model.Calibration` as a dict, plus the η study (eta, misfit_db lists) and the
        chosen η when a study is given. JSON-serialisable.
    """
    rec = model.calibration.to_dict()
    if study is not None:
        rec["eta_study"] = {k: study[k].tolist() for k in study.columns}
        rec["eta_chosen"] = choose_eta(study)
        rec["misfit_definition"] = ("RMS over log-spaced frequencies in the band and over the "
                                    "vertical sleeper and mid-span point receptances of "
                                    "20*log10(|H_fe|/|H_mbs|), dB")
    return json.loads(json.dumps(rec, default=_jsonable))


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"not JSON-serialisable: {type(v)}")


def calibrated_track_fe(config, layout, centre_x_m: float, *, hotspot_rail: int = 0,
                        mbs_omega_ref_rad_per_s: dict | None = None, receptance_cache=None):
    """Build the FE track model and calibrate η: (model with the chosen η, record, study).

    If ``config.fe.eta`` is set it is used and no study is run (study is None).
    Otherwise the study's reference is the MBS route track as simulated (viscous) where
    the FE region is (:func:`pipeline.fe.reference.local_reference_receptance`), whose
    dashpots need ``mbs_omega_ref_rad_per_s``: the MBS route track's reference ω per
    damping group, rad/s (``MBSResult.track_omega_ref_rad_per_s``; without an MBS stage
    :func:`pipeline.track.model.route_reference_omegas`). ``receptance_cache``
    (:class:`pipeline.fe.receptance.ModalReceptanceCache`, optional) is handed to
    :func:`eta_study`, so later receptances at the studied η values reuse its
    decompositions.

    Returns
    -------
    model : TrackFEModel
    record : dict
        :func:`calibration_record`.
    study : DataFrame or None
    """
    with progress.task("mesh and matrices"):
        model = build_track_fe(config, layout, centre_x_m, hotspot_rail=hotspot_rail)
    if config.fe.eta is not None:
        return model, calibration_record(model), None
    if mbs_omega_ref_rad_per_s is None:
        raise ValueError("the eta study needs mbs_omega_ref_rad_per_s (the MBS route track's reference "
                         "frequencies), or set fe.eta")
    # like with like: the MBS track as simulated (viscous) where the FE region is
    with progress.task("MBS reference receptance"):
        reference = local_reference_receptance(config, layout, model.receptance_points_m(),
                                               hotspot_rail, "viscous", mbs_omega_ref_rad_per_s)
    study = eta_study(model, reference, config.fe.eta_candidates, rail=hotspot_rail,
                      f_min_hz=config.fe.misfit_f_min_hz, f_max_hz=config.fe.misfit_f_max_hz,
                      cache=receptance_cache)
    chosen = model.with_eta(choose_eta(study))
    return chosen, calibration_record(chosen, study), study
