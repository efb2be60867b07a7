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
    so the block stiffness is exact, not just the nominal one. With a pad Poisson's ratio
    of 0 (``fe.pad_poisson``, the default) a block between rigid plates is in uniaxial
    stress and k = E·A/L holds exactly; with ν > 0 the lateral restraint stiffens it.
Damping
    Stiffness-proportional Rayleigh damping of the pad materials, α = 0, β = η/ω_i, so
    the modal damping ratio ζ(ω) = β·ω/2 equals η/2 at ω_i, the rail-on-pad resonance of
    the reference (MBS) receptance. The ballast dashpots are c = η_b·k_b/ω_1 with ω_1
    the full-track resonance (the equivalent viscous dashpot of the MBS hysteretic
    ballast at ω_1).
Reference (compare like with like)
    The MBS track is simulated in the time domain (exudyn) with the viscous equivalent
    of its loss factors, c = η·k/ω_ref per group (``TrackModel.time_domain_damping``,
    ω_ref from :func:`pipeline.mbs.track_coupling.reference_omegas`); the FE track is
    viscous too. The frequency-domain (hysteretic) receptance has |1 + iη_b|⁻¹-lower
    magnitude at 10 Hz (η_b = 1: the ballast part drops by 1/√2) and its full-track peak
    at 76 Hz, where the viscous track, over-damped there, peaks near 50 Hz; no viscous
    model can match both. So the calibration reference is the MBS track *as simulated*
    (``damping="viscous"``, the time-domain MBS receptance); the hysteretic receptance is
    reported beside it and gives the natural frequencies ω_1, ω_i.
η study
    Receptance misfit: RMS over the log-spaced frequencies in [fe.misfit_f_min_hz,
    fe.misfit_f_max_hz] (10–3000 Hz) and over the two vertical point receptances (over a
    sleeper and at mid-span) of 20·log10(|H_fe|/|H_mbs|), in dB. The chosen η minimises it.
"""

from __future__ import annotations

import functools
import json

import numpy as np
import pandas as pd

from pipeline.fe.assembly import rayleigh_beta

__all__ = ["pad_modulus_Pa", "reference_receptance_table", "local_reference_receptance", "track_resonances_hz",
           "receptance_misfit_db", "eta_study", "choose_eta", "calibration_record",
           "calibrated_track_fe", "rayleigh_beta", "mbs_time_domain_omegas", "DAMPING_MODELS"]


def pad_modulus_Pa(stiffness_N_per_m: float, thickness_m: float, area_m2: float) -> float:
    """Equivalent Young's modulus of a pad block, E = k·L/A (Pa).

    Parameters
    ----------
    stiffness_N_per_m : float
        Compressive stiffness k of the pad, N/m.
    thickness_m : float
        Pad thickness L, m.
    area_m2 : float
        Loaded area A, m².

    Returns
    -------
    float
        E in Pa. Reference: f = k·δ and δ = f·L/(A·E) (Pillai et al. 2022).
    """
    for name, v in (("stiffness_N_per_m", stiffness_N_per_m), ("thickness_m", thickness_m),
                    ("area_m2", area_m2)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {v}")
    return float(stiffness_N_per_m * thickness_m / area_m2)


def _track_key(config) -> str:
    from pipeline.config.fields import to_dict
    return json.dumps({"track": to_dict(config.track),
                       "sleepers": to_dict(config.turnout.sleepers)}, sort_keys=True, default=str)


DAMPING_MODELS = ("hysteretic", "viscous")


@functools.lru_cache(maxsize=8)
def _reference_cached(key: str, config_json: str, damping: str = "hysteretic"):
    from pipeline.config.loader import config_from_dict
    from pipeline.track.model import reference_receptance
    config = config_from_dict(json.loads(config_json))
    if damping == "hysteretic":
        return reference_receptance(config)
    from pipeline.track.model import RECEPTANCE_FREQUENCIES_HZ, plain_track_model
    from pipeline.track.receptance import receptance_table
    track = plain_track_model(config, n_rails=1)
    return receptance_table(track, RECEPTANCE_FREQUENCIES_HZ, 0.0, config.turnout.sleepers.plain_spacing_m / 2,
                            damping="viscous", omega_ref_rad_per_s=_mbs_omegas(track))


def _mbs_omegas(track) -> dict:
    from pipeline.mbs.track_coupling import reference_omegas
    return {k: float(v) for k, v in reference_omegas(track).items()}


@functools.lru_cache(maxsize=8)
def _omegas_cached(key: str, config_json: str) -> tuple:
    from pipeline.config.loader import config_from_dict
    from pipeline.track.model import plain_track_model
    return tuple(sorted(_mbs_omegas(plain_track_model(config_from_dict(json.loads(config_json)), n_rails=1)).items()))


def _table_json(config) -> str:
    from pipeline.config.fields import to_dict
    return json.dumps({"track": to_dict(config.track), "turnout": {"sleepers": to_dict(config.turnout.sleepers)}},
                      default=str)


def mbs_time_domain_omegas(config) -> dict:
    """Reference angular frequencies (rad/s) of the MBS track's viscous damping, per group
    ("rail", "pad", "ballast"), as the exudyn track uses them
    (:func:`pipeline.mbs.track_coupling.reference_omegas` of the plain-line one-rail track)."""
    return dict(_omegas_cached(_track_key(config), _table_json(config)))


def reference_receptance_table(config, damping: str = "hysteretic") -> pd.DataFrame:
    """The MBS reference receptance of ``config``'s track (cached by its track settings).

    Parameters
    ----------
    config : Config
    damping : {"hysteretic", "viscous"}
        "hysteretic": loss factors as complex stiffness (frequency domain,
        :func:`pipeline.track.model.reference_receptance`); "viscous": the MBS track as
        simulated in the time domain, dashpots c = η·k/ω_ref (:func:`mbs_time_domain_omegas`).

    Returns
    -------
    DataFrame
        As :func:`pipeline.track.model.reference_receptance`: frequency_hz, direction,
        location, x_m, receptance_{real,imag,abs}_m_per_N.
    """
    if damping not in DAMPING_MODELS:
        raise ValueError(f"damping must be one of {DAMPING_MODELS}, got {damping!r}")
    return _reference_cached(_track_key(config), _table_json(config), damping).copy()


@functools.lru_cache(maxsize=8)
def _local_cached(config_json: str, route: str, s_points: tuple, rail: int, damping: str):
    from pipeline.config.loader import config_from_dict
    from pipeline.mbs.track_coupling import reference_omegas
    from pipeline.track import build_turnout
    from pipeline.track.model import RECEPTANCE_FREQUENCIES_HZ, route_track_model
    from pipeline.track.receptance import receptance_table
    config = config_from_dict(json.loads(config_json))
    layout = build_turnout(config)
    track = route_track_model(config, layout, route, elements_per_bay=max(4, config.mbs.elements_per_bay))
    omegas = None
    if damping == "viscous":
        # the MBS passage's own reference frequencies (its track, its elements per bay)
        omegas = {k: float(v) for k, v in reference_omegas(route_track_model(
            config, layout, route, elements_per_bay=config.mbs.elements_per_bay)).items()}
    return receptance_table(track, RECEPTANCE_FREQUENCIES_HZ, s_points[0], s_points[1], rail=rail,
                            damping=damping, omega_ref_rad_per_s=omegas)


def local_reference_receptance(config, layout, x_points_m, rail: int = 0,
                               damping: str = "hysteretic") -> pd.DataFrame:
    """The MBS track's receptance where the FE region is: the route track of the MBS
    passage (``pipeline.track.model.route_track_model``: both rails on the turnout's
    bearers, each bearer's mass and ballast shared among its rail seats) at the FE's
    receptance points.

    In the switch and crossing panels the bearers differ from plain-line sleepers (the
    route's rail seats get 2/n of a longer bearer's mass and ballast), so the plain-line
    reference (:func:`reference_receptance_table`) is not the track the MBS wheel ran on
    there; this is. Cached by config, route, points, rail and damping.

    Parameters
    ----------
    config : Config
    layout : TurnoutLayout
        Gives the route's x -> s mapping (the route track's x is its arc length s).
    x_points_m : (x_sleeper, x_midspan)
        Layout x of the two receptance points (``TrackFEModel.receptance_points_m``), m.
    rail : {0, 1}
        0 the layout's left (+y) rail, as the FE's rail index.
    damping : {"hysteretic", "viscous"}
        As :func:`reference_receptance_table`; "viscous" uses the MBS passage's own
        reference frequencies (``pipeline.mbs.track_coupling.reference_omegas`` of its
        route track).

    Returns
    -------
    DataFrame
        As :func:`reference_receptance_table`, x_m in the layout's x.
    """
    from pipeline.config.fields import to_dict
    if damping not in DAMPING_MODELS:
        raise ValueError(f"damping must be one of {DAMPING_MODELS}, got {damping!r}")
    if rail not in (0, 1):
        raise ValueError(f"rail must be 0 or 1, got {rail!r}")
    route = config.scenario.route
    r = layout.routes[layout.routes.route == route]
    x = np.asarray(x_points_m, dtype=float)
    s = np.interp(x, r.x_m.to_numpy(), r.s_m.to_numpy())
    cfg_json = json.dumps(to_dict(config), sort_keys=True, default=str)
    table = _local_cached(cfg_json, route, (float(s[0]), float(s[1])), int(rail), damping).copy()
    table["x_m"] = np.where(table.location == "sleeper", x[0], x[1])
    return table


def track_resonances_hz(reference: pd.DataFrame, f_max_hz: float = 1000.0) -> tuple[float, float]:
    """Full-track and rail-on-pad resonance frequencies of a vertical receptance (Hz).

    The two lowest interior peaks (below ``f_max_hz``) of the vertical point receptance
    magnitude over a sleeper, located by
    :func:`pipeline.track.receptance.peak_frequencies_hz`.

    Parameters
    ----------
    reference : DataFrame
        Receptance table (columns frequency_hz, direction, location, receptance_abs_m_per_N).
    f_max_hz : float
        Peaks above it (pinned-pinned) are ignored.

    Returns
    -------
    (f_track_hz, f_pad_hz)
    """
    from pipeline.track.receptance import peak_frequencies_hz
    sel = reference[(reference.direction == "vertical") & (reference.location == "sleeper")]
    if len(sel) < 3:
        raise ValueError("reference: needs a vertical 'sleeper' receptance with >= 3 frequencies")
    sel = sel.sort_values("frequency_hz")
    peaks = peak_frequencies_hz(sel.frequency_hz.to_numpy(), sel.receptance_abs_m_per_N.to_numpy())
    peaks = peaks[peaks < f_max_hz]
    if len(peaks) < 2:
        raise ValueError(f"reference: found {len(peaks)} resonance peaks below {f_max_hz} Hz, need 2")
    return float(peaks[0]), float(peaks[1])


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
    from pipeline.fe.receptance import point_receptance
    etas = np.asarray(list(eta_candidates), dtype=float)
    if etas.size == 0 or np.any(~(etas > 0)):
        raise ValueError(f"eta_candidates must be a non-empty list of values > 0, got {eta_candidates}")
    ref = reference[reference.direction == "vertical"]
    f = np.sort(ref.frequency_hz.unique())
    h_ref = np.column_stack([ref[ref.location == loc].sort_values("frequency_hz")
                             .receptance_abs_m_per_N.to_numpy() for loc in ("sleeper", "midspan")])
    x = model.receptance_points_m()
    basis = basis if basis is not None else model.modal_basis()
    rows = []
    for eta in etas:
        m = model.with_eta(float(eta))
        h = point_receptance(m, f, x, "vertical", rail=rail, basis=basis, cache=cache)
        rows.append(dict(eta=float(eta), beta_s=m.calibration["pad_beta_s"],
                         misfit_db=receptance_misfit_db(f, h, h_ref, f_min_hz, f_max_hz),
                         misfit_sleeper_db=receptance_misfit_db(f, h[:, 0], h_ref[:, 0], f_min_hz, f_max_hz),
                         misfit_midspan_db=receptance_misfit_db(f, h[:, 1], h_ref[:, 1], f_min_hz, f_max_hz)))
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
        The model's calibration dict, plus the η study (eta, misfit_db lists) and the
        chosen η when a study is given. JSON-serialisable.
    """
    rec = dict(model.calibration)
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
                        receptance_cache=None):
    """Build the FE track model and calibrate η: (model with the chosen η, record, study).

    If ``config.fe.eta`` is set it is used and no study is run (study is None).
    ``receptance_cache`` (:class:`pipeline.fe.receptance.ModalReceptanceCache`, optional)
    is handed to :func:`eta_study`, so later receptances at the studied η values reuse
    its decompositions.

    Returns
    -------
    model : TrackFEModel
    record : dict
        :func:`calibration_record`.
    study : DataFrame or None
    """
    from pipeline.fe.track_model import build_track_fe
    model = build_track_fe(config, layout, centre_x_m, hotspot_rail=hotspot_rail)
    if config.fe.eta is not None:
        return model, calibration_record(model), None
    # like with like: the MBS track as simulated (viscous) where the FE region is
    reference = local_reference_receptance(config, layout, model.receptance_points_m(), hotspot_rail,
                                           "viscous")
    study = eta_study(model, reference, config.fe.eta_candidates, rail=hotspot_rail,
                      f_min_hz=config.fe.misfit_f_min_hz, f_max_hz=config.fe.misfit_f_max_hz,
                      cache=receptance_cache)
    chosen = model.with_eta(choose_eta(study))
    return chosen, calibration_record(chosen, study), study
