"""The MBS reference the FE track is calibrated to: receptances, resonances, damping ω.

Reference (compare like with like)
    The MBS track declares its damping as viscous dashpots per rail seat
    (``track.*.damping_N_s_per_m``, :mod:`pipeline.track.model`) and has no loss factor,
    so its time-domain damping (``TrackModel.time_domain_damping``, whatever ω_ref) and
    its frequency-domain receptance are one model: ``damping="hysteretic"`` and
    ``damping="viscous"`` give the same table (both names are kept for the callers; the
    table is computed once for both when the track has no loss factor).
    The FE track is viscous too; the reference's peaks give the natural frequencies
    ω_1, ω_i (:func:`track_resonances_hz`).
Plain line and route
    :func:`reference_receptance_table` is the plain-line one-rail track of
    :func:`pipeline.track.model.plain_track_model` (REFERENCE.md's receptance figures);
    :func:`local_reference_receptance` the MBS passage's route track where the FE
    region is, with the route track's ω_ref handed over by the MBS stage
    (``MBSResult.track_omega_ref_rad_per_s``) or, without an MBS stage,
    :func:`pipeline.track.model.route_reference_omegas` of the same arguments.

Results are memoised per content hash of the config sections they read
(:mod:`pipeline.fe.memo`); callers get copies.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.fe.memo import ConfigMemo, config_digest
from pipeline.track.dynamics import reference_omegas
from pipeline.track.model import (RECEPTANCE_FREQUENCIES_HZ, plain_track_model, reference_receptance,
                                  route_track_model)
from pipeline.track.receptance import peak_frequencies_hz, receptance_table

__all__ = ["DAMPING_MODELS", "PLAIN_LINE_SECTIONS", "plain_line_omegas_rad_per_s", "reference_receptance_table",
           "local_reference_receptance", "track_resonances_hz"]

#: Damping of a reference receptance: loss factors as complex stiffness, or the MBS
#: track's time-domain (viscous) dashpots.
DAMPING_MODELS = ("hysteretic", "viscous")
#: The config sections the plain-line reference track is built from.
PLAIN_LINE_SECTIONS = ("track", "turnout.sleepers")

_PLAIN_OMEGAS = ConfigMemo(maxsize=8)
_PLAIN_TABLES = ConfigMemo(maxsize=8)
_LOCAL_TABLES = ConfigMemo(maxsize=8)


def _plain_line_omegas(track) -> dict:
    return {k: float(v) for k, v in reference_omegas(track).items()}


def plain_line_omegas_rad_per_s(config) -> dict:
    """Reference angular frequencies (rad/s) of the viscous damping of the plain-line
    one-rail reference track, per group ("ballast", "pad", "rail"), as the exudyn track
    uses them (:func:`pipeline.track.dynamics.reference_omegas` of
    :func:`pipeline.track.model.plain_track_model`); memoised by the config's track and
    sleeper sections."""
    key = config_digest(config, PLAIN_LINE_SECTIONS)
    items = _PLAIN_OMEGAS.get(key, lambda: tuple(sorted(_plain_line_omegas(
        plain_track_model(config, n_rails=1)).items())))
    return dict(items)


def _no_loss_factor(track) -> bool:
    """True when the track has no loss-factor stiffness (H has no entry): its time-domain
    damping C + H/ω_ref is then C itself whatever ω_ref, D(ω) is the same matrix for
    "viscous" and "hysteretic", and so is the table (computed once)."""
    return track.H.nnz == 0


def _plain_table(config, damping: str) -> pd.DataFrame:
    if damping == "hysteretic":
        return reference_receptance(config)
    track = plain_track_model(config, n_rails=1)
    if _no_loss_factor(track):
        return reference_receptance_table(config, "hysteretic")
    return receptance_table(track, RECEPTANCE_FREQUENCIES_HZ, 0.0, config.turnout.sleepers.plain_spacing_m / 2,
                            damping="viscous", omega_ref_rad_per_s=_plain_line_omegas(track))


def reference_receptance_table(config, damping: str = "hysteretic") -> pd.DataFrame:
    """The MBS reference receptance of ``config``'s plain-line track (memoised by its
    track and sleeper sections).

    Parameters
    ----------
    config : Config
    damping : {"hysteretic", "viscous"}
        "hysteretic": the frequency-domain receptance
        (:func:`pipeline.track.model.reference_receptance`); "viscous": the MBS track's
        time-domain damping (:func:`plain_line_omegas_rad_per_s`). With the declared
        dashpots and no loss factor both are the same numbers.

    Returns
    -------
    DataFrame
        As :func:`pipeline.track.model.reference_receptance`: frequency_hz, direction,
        location, x_m, receptance_{real,imag,abs}_m_per_N.
    """
    if damping not in DAMPING_MODELS:
        raise ValueError(f"damping must be one of {DAMPING_MODELS}, got {damping!r}")
    key = (config_digest(config, PLAIN_LINE_SECTIONS), damping)
    return _PLAIN_TABLES.get(key, lambda: _plain_table(config, damping)).copy()


def local_reference_receptance(config, layout, x_points_m, rail: int = 0, damping: str = "hysteretic",
                               omega_ref_rad_per_s: dict | None = None) -> pd.DataFrame:
    """The MBS track's receptance where the FE region is: the route track of the MBS
    passage (``pipeline.track.model.route_track_model``: both rails on the turnout's
    bearers, each bearer's mass and ballast shared among its rail seats; with
    ``mbs.switch_rail_beam`` the switch panel's switch rail as its own beam, the
    receptance then that of rail ``rail`` itself, the stock rail there) at the FE's
    receptance points.

    In the switch and crossing panels the bearers differ from plain-line sleepers (the
    route's rail seats get 2/n of a longer bearer's mass and ballast), so the plain-line
    reference (:func:`reference_receptance_table`) is not the track the MBS wheel ran on
    there; this is. Memoised by the config's track and turnout sections, route, points,
    rail, damping, elements per bay and ω_ref.

    Parameters
    ----------
    config : Config
    layout : TurnoutLayout
        ``build_turnout(config)`` (the track stage's value): the route's x -> s mapping
        and the route track's bearers.
    x_points_m : (x_sleeper, x_midspan)
        Layout x of the two receptance points (``TrackFEModel.receptance_points_m``), m.
    rail : {0, 1}
        0 the layout's left (+y) rail, as the FE's rail index.
    damping : {"hysteretic", "viscous"}
        As :func:`reference_receptance_table`.
    omega_ref_rad_per_s : dict, optional
        For "viscous" (required there): the MBS route track's reference ω per damping
        group, rad/s (``MBSResult.track_omega_ref_rad_per_s``, or
        :func:`pipeline.track.model.route_reference_omegas`).

    Returns
    -------
    DataFrame
        As :func:`reference_receptance_table`, x_m in the layout's x.
    """
    if damping not in DAMPING_MODELS:
        raise ValueError(f"damping must be one of {DAMPING_MODELS}, got {damping!r}")
    if rail not in (0, 1):
        raise ValueError(f"rail must be 0 or 1, got {rail!r}")
    omegas = None
    if damping == "viscous":
        if omega_ref_rad_per_s is None:
            raise ValueError("damping='viscous' needs omega_ref_rad_per_s, the MBS route track's reference "
                             "frequencies (MBSResult.track_omega_ref_rad_per_s or "
                             "pipeline.track.model.route_reference_omegas)")
        omegas = {k: float(v) for k, v in omega_ref_rad_per_s.items()}
    route = config.scenario.route
    r = layout.routes[layout.routes.route == route]
    x = np.asarray(x_points_m, dtype=float)
    s = np.interp(x, r.x_m.to_numpy(), r.s_m.to_numpy())
    s_points = (float(s[0]), float(s[1]))
    elements_per_bay = max(4, config.mbs.elements_per_bay)
    key = (config_digest(config, ("track", "turnout")), route, s_points, int(rail), damping, elements_per_bay,
           None if omegas is None else tuple(sorted(omegas.items())), bool(config.mbs.switch_rail_beam))

    def compute():
        track = route_track_model(config, layout, route, elements_per_bay=elements_per_bay)
        if damping == "viscous" and _no_loss_factor(track):
            hysteretic = key[:4] + ("hysteretic", elements_per_bay, None) + key[7:]
            return _LOCAL_TABLES.get(hysteretic, lambda: receptance_table(
                track, RECEPTANCE_FREQUENCIES_HZ, s_points[0], s_points[1], rail=int(rail), damping="hysteretic"))
        return receptance_table(track, RECEPTANCE_FREQUENCIES_HZ, s_points[0], s_points[1], rail=int(rail),
                                damping=damping, omega_ref_rad_per_s=omegas)
    table = _LOCAL_TABLES.get(key, compute).copy()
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
    sel = reference[(reference.direction == "vertical") & (reference.location == "sleeper")]
    if len(sel) < 3:
        raise ValueError("reference: needs a vertical 'sleeper' receptance with >= 3 frequencies")
    sel = sel.sort_values("frequency_hz")
    peaks = peak_frequencies_hz(sel.frequency_hz.to_numpy(), sel.receptance_abs_m_per_N.to_numpy())
    peaks = peaks[peaks < f_max_hz]
    if len(peaks) < 2:
        raise ValueError(f"reference: found {len(peaks)} resonance peaks below {f_max_hz} Hz, need 2")
    return float(peaks[0]), float(peaks[1])
