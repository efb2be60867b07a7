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
Why E = kL/A misses the seat (scripts/pad_calibration_study.py, default config)
    One FE rail seat on a rigid sleeper at E = kL/A has k = 219 MN/m on the plain line
    (x = -15 m) and 220 MN/m at the default hotspot, against the MBS seat's 300 MN/m
    (railpad and baseplate pad of 600 MN/m each in series, 3.333 um/kN). Its
    compliance, 4.563 um/kN on the plain line, taken apart by making the steel parts
    rigid (E x 1000) one at a time:

    - the pads in uniaxial compression (rail and baseplate rigid): 3.336 um/kN (73 %),
      the declared 3.333 um/kN: E = kL/A on the as-meshed footprints is exact for the
      blocks themselves. The footprint matters only through A: the railpad is meshed as
      wide as the flat of the rail foot (101.4 mm, the pad's nominal width is 150 mm);
      E from the nominal area would give a seat of 186 MN/m;
    - the rail foot's bending and local deformation over the railpad: 0.062 um/kN (1.4 %);
    - the baseplate's bending over the baseplate pad: 1.166 um/kN (25.6 %): the railpad
      loads the middle 101 x 150 mm of a 380 x 200 mm baseplate, which bends, so the
      baseplate pad is compressed unevenly and is softer than its kL/A block;
    - the mesh: the default seat mesh's compliance is 3.8 % above that of a mesh with
      half the section and substructure element sizes (coarse hexahedra are stiff, so
      the mesh hides part of the softening rather than causing it).

    At the default hotspot (switch panel) the stock rail stands 60 mm off its baseplate's
    centre (the stock rail is moved by the switch rail's head width, the baseplates are
    not): the eccentric load tilts the baseplate, and even with rigid steel the seat
    gives 261 MN/m (its baseplate bending 0.649 um/kN). The seat calibration therefore
    scales both pad moduli (x1.41 at the hotspot, x1.44 on the plain line) to reach
    300 MN/m; the MBS rail-seat spring lumps all of this into one k.

    Check (tests/fe/test_calibration_static.py, :func:`seat_static_test`): the seat cut
    from the assembled model, loaded on the rail head at 20 and 95 kN and measured at the
    rail foot (EN 13146-9 style secant), has 301-305 MN/m, within 3 % of the declared
    300 MN/m (tolerance of the test). The railpad alone on a rigid base (its own static
    test) is 846-860 MN/m against its declared 600 MN/m (x1.41-1.43, the scale factor):
    the correction belongs to the baseplate layer, not the railpad. Scaling only the
    baseplate pad modulus (x2.0 on the plain line, x1.94 at the hotspot) would pass both
    tests; the calibration does not do that yet (pipeline.fe.track_model).
Damping (one declared model, issue 17 point 3)
    Stiffness-proportional damping of the pad materials, C_pad = β K_pad (α = 0), so the
    modal damping ratio of a pad mode is ζ(ω) = β ω / 2. By default (``fe.pad_damping =
    "declared"``) β is the time constant of the declared rail-seat dashpot, β = c/k of
    railpad and baseplate pad in series (:func:`pipeline.fe.track_model.declared_pad_beta_s`;
    default 25 kN s/m / 300 MN/m = 8.333e-5 s, η = β ω_i = 0.254 at the reference's
    rail-on-pad resonance): the FE seat's dashpot is then the declared c for the declared
    k, vertically and laterally, as the MBS track's rail seats have it
    (:mod:`pipeline.track.model`), so the track the vehicle runs on and the FE are the same
    damping model. Its receptance misfit against the MBS track is 2.0732 dB at the
    default hotspot (47 883 DOFs), +0.034 dB against the study's best η of 0.4 (2.0395 dB;
    scripts/bench_calibration.py --eta-study, 2026-12-21), and no η study runs. With ``fe.pad_damping =
    "eta_study"`` β = η/ω_i with η chosen by the study below (a fit, not a declared model);
    ``fe.eta`` sets η directly. The ballast dashpots are c = η_b·k_b/ω_b with ω_b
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
η study (this module, ``fe.pad_damping = "eta_study"``)
    Receptance misfit: RMS over the log-spaced frequencies in [fe.misfit_f_min_hz,
    fe.misfit_f_max_hz] (10–3000 Hz) and over the two vertical point receptances (over a
    sleeper and at mid-span) of 20·log10(|H_fe|/|H_mbs|), in dB. The chosen η minimises it.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from pipeline import progress
from pipeline.fe.assembly import assemble
from pipeline.fe.mesh import HexMesh, dofs
from pipeline.fe.receptance import point_receptance
from pipeline.fe.reference import local_reference_receptance
from pipeline.fe.solve import StaticSolver
from pipeline.fe.track_model import build_track_fe

__all__ = ["receptance_misfit_db", "eta_study", "choose_eta", "calibration_record", "calibrated_track_fe",
           "seat_static_test", "SEAT_TEST_LOADS_N"]

#: Rail-seat loads of the static test (EN 13146-9 style secant between two load levels), N.
SEAT_TEST_LOADS_N = (20e3, 95e3)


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
    """Build the FE track model with its pad damping: (model, record, study).

    The pad damping (see the module docstring, "Damping"): ``config.fe.eta`` if it is set;
    else with ``fe.pad_damping = "declared"`` (the default) β = c/k of the declared
    rail-seat dashpot (:func:`pipeline.fe.track_model.declared_pad_beta_s`), no study;
    else (``"eta_study"``) the η of the smallest receptance misfit against the MBS route
    track as simulated (viscous) where the FE region is
    (:func:`pipeline.fe.reference.local_reference_receptance`), whose dashpots need
    ``mbs_omega_ref_rad_per_s``: the MBS route track's reference ω per damping group,
    rad/s (``MBSResult.track_omega_ref_rad_per_s``; without an MBS stage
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
        None unless the η study ran.
    """
    with progress.task("mesh and matrices"):
        model = build_track_fe(config, layout, centre_x_m, hotspot_rail=hotspot_rail)
    if config.fe.eta is not None or config.fe.pad_damping == "declared":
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


def seat_static_test(model, seat: int | None = None, rail: int | None = None,
                     loads_N=SEAT_TEST_LOADS_N, parts=("railpad", "baseplate", "baseplate_pad")) -> dict:
    """Static test of one rail seat of the assembled model, as a pad is tested (EN 13146-9
    style): a short rail piece (the rail over the railpad's length) on the seat, the
    sleeper face under the baseplate pad held, a vertical load on the rail head's crown
    line, the deflection the mean vertical displacement of the rail foot's bottom nodes;
    the static stiffness the secant between the two load levels.

    The seat is cut from the assembled model with its calibrated materials (not rebuilt
    as the calibration's seat sub-model is), loaded on the head (not over the section)
    and measured at the foot (not as the section-mean displacement), so it checks the
    calibration rather than repeating it. ``parts`` chooses the layers under the rail:
    ("railpad",) alone with the railpad's bottom held is the railpad's own test.

    Parameters
    ----------
    model : TrackFEModel
    seat, rail : int, optional
        Sleeper index (default: the one nearest the centre) and FE rail (default the
        hotspot rail).
    loads_N : (F1, F2)
        Load levels, N.
    parts : tuple of {"railpad", "baseplate", "baseplate_pad"}
        Layers under the rail, top down.

    Returns
    -------
    dict
        deflection_m (at F1, F2), stiffness_N_per_m (secant), deflection_per_kN_m,
        declared_N_per_m (the MBS rail-seat stiffness, or k_railpad for the railpad alone),
        ratio (FE / declared), n_dof.
    """
    r = model.hotspot_rail if rail is None else int(rail)
    j = int(np.argmin(np.abs(model.sleeper_x_m - model.centre_x_m))) if seat is None else int(seat)
    names = {"railpad": f"railpad{r}_s{j}", "baseplate": f"baseplate{r}_s{j}", "baseplate_pad": f"baseplate_pad{r}_s{j}"}
    if not parts or list(parts) != list(names)[:len(parts)]:
        raise ValueError(f"parts must be the top layers of {tuple(names)} in that order, got {parts}")
    if f"railpad{r}_s{j}" not in model.element_sets:
        raise ValueError(f"the model has no seat {j} on rail {r}")
    mesh = model.mesh
    pad = model.element_sets[names["railpad"]]
    xp = mesh.nodes_m[mesh.elements[pad], 0]
    x0, x1 = xp.min(), xp.max()
    rail_el = model.element_sets[f"rail{r}"]
    X = mesh.nodes_m[mesh.elements[rail_el], 0]
    rail_el = rail_el[np.all((X >= x0 - 1e-9) & (X <= x1 + 1e-9), axis=1)]
    el = np.concatenate([rail_el] + [model.element_sets[names[p]] for p in parts])
    nodes = np.unique(mesh.elements[el])
    new = np.full(mesh.n_nodes, -1)
    new[nodes] = np.arange(len(nodes))
    sub = HexMesh(mesh.nodes_m[nodes], new[mesh.elements[el]], mesh.material_ids[el])
    K, _, _ = assemble(sub, model.materials)
    last = model.element_sets[names[parts[-1]]]
    z_fix = mesh.nodes_m[mesh.elements[last], 2].min()
    fixed = dofs(np.flatnonzero(np.abs(sub.nodes_m[:, 2] - z_fix) < 1e-9))
    def in_piece(ids):
        ids = np.asarray(ids)
        ids = ids[(new[ids] >= 0)]
        x = mesh.nodes_m[ids, 0]
        return new[ids[(x >= x0 - 1e-9) & (x <= x1 + 1e-9)]]
    top = in_piece(model.node_sets[f"rail{r}_running_top"])
    foot = in_piece(model.node_sets[f"rail{r}_foot_bottom"])
    F = np.zeros((sub.n_dof, 2))
    for k, f in enumerate(loads_N):
        F[3 * top + 2, k] = -float(f) / len(top)
    u = StaticSolver(K, fixed).solve(F)
    defl = -u[3 * foot + 2].mean(axis=0)
    k_fe = (loads_N[1] - loads_N[0]) / (defl[1] - defl[0])
    declared = (model.calibration.railpad.stiffness_N_per_m if tuple(parts) == ("railpad",)
                else model.calibration.rail_seat_stiffness_N_per_m)
    return {"seat": j, "rail": r, "parts": list(parts), "loads_N": [float(f) for f in loads_N],
            "deflection_m": defl.tolist(), "stiffness_N_per_m": float(k_fe),
            "deflection_per_kN_m": float(1e3 / k_fe), "declared_N_per_m": float(declared),
            "ratio": float(k_fe / declared), "n_dof": int(sub.n_dof)}
