"""The FE stages (fe_model, fe_passage) on a short, coarse case: a synthetic MBS result (the wheel on the
two-layer Timoshenko track of the same config, pipeline.fe.passage.synthetic_mbs_tables)
written in the MBS stage's conventions, a coarse FE region of 4 bays on the approach.

References: the synthetic run's own static wheel load (the FE passage must start from
it: checks the sign and split of the MBS primary force and Q), column units by name,
the MBS convention table of pipeline/mbs/passage.py, and the pickle round trip of the
runner's cache.
"""

from __future__ import annotations

import dataclasses
import pickle
from functools import lru_cache

import numpy as np
import pandas as pd
import pytest

from pipeline.config import load_config
from pipeline.fe import passage as ps
from pipeline.fe.reference import local_reference_receptance
from pipeline.fe.mbs_input import leading_wheelset, mbs_rail_geometry, mbs_wheel_input, passage_window
from pipeline.fe.model_stage import fe_model_key, fe_model_stage, fe_region
from pipeline.fe.passage_stage import FEStageResult, fe_passage_stage, fe_stage_result
from pipeline.mbs.stage import MBSResult, vehicle_data
from pipeline.runner.stage import StageInputs, StageResult
from pipeline.track import build_turnout
from pipeline.track.model import plain_track_model, reference_receptance, route_reference_omegas

COARSE = {"fe.section_element_size_m": 0.03, "fe.length_element_min_m": 0.1,
          "fe.length_element_max_m": 0.15, "fe.far_rail_section_element_size_m": 0.04,
          "fe.n_bays": 4, "fe.substructure_element_size_m": 0.15, "fe.sleeper_layers": 1,
          "fe.modes_max_frequency_hz": 800.0, "fe.eta_candidates": [0.25, 0.5, 1.0],
          "fe.pad_damping": "eta_study",  # this module runs the study path; the declared one:
          "fe.passage_time_step_s": 2e-4}  # tests/fe/test_calibration.py
HOTSPOT_S_M = -15.0   # approach plain line of the default turnout (s = x there)
STATIC_LOAD_N = 75e3


def irregularity(x_m):
    """0.3 mm rail-surface irregularity of wavelength 0.6 m (the synthetic MBS's track)."""
    return 0.3e-3 * np.sin(2 * np.pi * np.asarray(x_m) / 0.6)


def synthetic_mbs_result(config, layout, *, hotspot_side: str = "left") -> MBSResult:
    """An MBSResult from synthetic_mbs_tables, in the MBS stage's conventions:
    side names, compression-positive primary force (both axleboxes), Y towards the
    track centre, x_m = route arc length."""
    track = plain_track_model(config, n_sleepers=41, n_rails=1)
    xs = layout.sleepers.x_m.to_numpy()
    x_sl = float(xs[np.argmin(np.abs(xs - HOTSPOT_S_M))])   # beam sleeper 0 <-> this sleeper
    v = config.scenario.speed_mps
    wr, ws = ps.synthetic_mbs_tables(track, speed_mps=v, x_start_m=-2.4, duration_s=4.8 / v, dt_s=2e-4,
                                     static_load_N=STATIC_LOAD_N,
                                     irregularity=lambda x: irregularity(np.asarray(x) + x_sl))
    wr = wr.copy()
    wr["side"] = np.where(wr.side.to_numpy() == 0, "left", "right")
    wr["x_m"] = wr.x_m + x_sl
    wr["Y_N"] = 0.0
    ws = ws.copy()
    ws["x_m"] = ws.x_m + x_sl
    ws["primary_force_z_N"] = -ws.primary_force_z_N        # z up on the wheelset -> compression +
    hotspots = pd.DataFrame({"rank": [1], "x_m": [HOTSPOT_S_M], "zone": ["approach"], "side": [hotspot_side],
                             "rail": ["plain"], "damage_per_vehicle": [1e-6], "damage_peak_bin": [1e-6],
                             "dominant_wheelset": [0], "tgamma_max_N": [80.0]})
    rec = reference_receptance(config)
    rec.insert(0, "model", "mbs_plain_line")
    return MBSResult(config.scenario.route, config.scenario.move, v, wr, ws, pd.DataFrame(), hotspots, rec,
                     np.full((1, 2), STATIC_LOAD_N), {}, vehicle=vehicle_data(config),
                     track_omega_ref_rad_per_s=route_reference_omegas(config, layout, config.scenario.route,
                                                                      config.mbs.elements_per_bay))


@lru_cache(maxsize=None)
def case():
    config = load_config(overrides=COARSE)
    layout = build_turnout(config)
    mbs = synthetic_mbs_result(config, layout)
    return config, layout, mbs


def run_fe_stages(config, layout, mbs, out):
    """fe_model then fe_passage, called as the runner does (the model gets only what its
    key derives from the MBS value); their results merged into one StageResult, whose
    value is the sensors stage's view of both (fe_stage_result)."""
    model = fe_model_stage(StageInputs(config, {"track": layout}, seed=0, output_dir=out,
                                       derived=fe_model_key(config, {"track": layout, "mbs": mbs})))
    passage = fe_passage_stage(StageInputs(config, {"track": layout, "mbs": mbs, "fe_model": model.value},
                                           seed=0, output_dir=out))
    return StageResult(tables={**model.tables, **passage.tables},
                       documents={**model.documents, **passage.documents},
                       figures={**model.figures, **passage.figures},
                       metrics={**model.metrics, **passage.metrics},
                       value=fe_stage_result(model.value, passage.value))


@lru_cache(maxsize=None)
def stage_run(tmp_root: str):
    from pathlib import Path
    config, layout, mbs = case()
    out = Path(tmp_root)
    return run_fe_stages(config, layout, mbs, out), out


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return stage_run(str(tmp_path_factory.mktemp("fe_stage")))


def test_outputs_columns_units_and_headline(run):
    """Every output is there with unit-suffixed columns; the headline ratio is the
    calibrated over the rigid/static contact-force RMS error, both against the MBS force
    recomputed here from fe/passage.parquet (reference: RMS definition; 1e-9 relative)."""
    res, out = run
    assert {"fe/receptance.parquet", "fe/modes.parquet", "fe/passage.parquet",
            "fe/subsurface.parquet"} <= set(res.tables)
    assert "fe/calibration.json" in res.documents
    assert {"figures/fe_receptance.png", "figures/fe_passage.png", "figures/fe_subsurface.png",
            "figures/fe_eta_study.png"} <= set(res.figures)
    deck = (out / "fe" / "model.inp").read_text()
    assert "*NODE" in deck.upper() and "*FREQUENCY" in deck.upper()
    p = res.tables["fe/passage.parquet"]
    assert {"time_s", "x_m", "s_m", "Q_N", "Q_mbs_N", "wheel_dz_m", "wheel_dz_mbs_m", "rail_z_m",
            "variant", "method"} <= set(p.columns)
    assert set(p.variant) == {"calibrated/mbs", "rigid/static", "calibrated/mbs_primary_split"}
    m = res.metrics
    run_in = m["run_in_m"]
    assert run_in == load_config().fe.passage_run_in_m > 0
    whole = {v: float(np.sqrt(np.mean((g.Q_N - g.Q_mbs_N) ** 2))) for v, g in p.groupby("variant")}
    rms = {v: float(np.sqrt(np.mean(((g.Q_N - g.Q_mbs_N)[g.x_m >= g.x_m.iloc[0] + run_in]) ** 2)))
           for v, g in p.groupby("variant")}
    assert m["rms_force_error_calibrated_whole_N"] == pytest.approx(whole["calibrated/mbs"], rel=1e-9)
    assert m["rms_force_error_calibrated_N"] == pytest.approx(rms["calibrated/mbs"], rel=1e-9)
    assert m["rms_force_error_rigid_static_N"] == pytest.approx(rms["rigid/static"], rel=1e-9)
    assert m["headline_rms_ratio"] == pytest.approx(rms["calibrated/mbs"] / rms["rigid/static"], rel=1e-9)
    assert np.isfinite(m["headline_rms_ratio"]) and m["headline_rms_ratio"] > 0
    # the rigid/static FE carries exactly the MBS static wheel load
    rig = p[p.variant == "rigid/static"]
    assert np.allclose(rig.Q_N, STATIC_LOAD_N, rtol=1e-9)
    r = res.tables["fe/receptance.parquet"]
    assert {"frequency_hz", "direction", "location", "model", "eta", "receptance_abs_m_per_N"} <= set(r.columns)
    assert set(r.model) == {"fe", "mbs", "mbs_time_domain"} and set(r.direction) == {"vertical", "lateral"}
    assert {0.25, 0.5, 1.0} <= set(np.round(r[r.model == "fe"].eta.unique(), 9))
    modes = res.tables["fe/modes.parquet"]
    assert {"mode", "frequency_hz", "damping_ratio", "dominant_part"} <= set(modes.columns)
    assert modes.frequency_hz.is_monotonic_increasing and modes.frequency_hz.iloc[-1] <= 800.0
    s = res.tables["fe/subsurface.parquet"]
    assert {"depth_m", "tau_max_Pa", "tau_max_hertz_Pa", "sigma_zz_total_Pa"} <= set(s.columns)
    # the MBS patch (here the FE wheel's crown patch: the synthetic MBS has none) in the FE
    # submodel against the half-space with traction (Hamilton 1983; issue 21: 10 %)
    assert {"tau_max_halfspace_Pa", "tau_max_submodel_Pa", "dang_van_index_submodel"} <= set(s.columns)
    patch = m["subsurface_patch_tau_max_submodel_over_halfspace"]
    assert patch == pytest.approx(1.0, abs=0.10)
    assert m["subsurface_patch_submodel_applied_p0_over_mbs_p0"] == pytest.approx(1.0, abs=0.05)
    cal = res.documents["fe/calibration.json"]
    assert cal["eta_chosen"] in (0.25, 0.5, 1.0) and cal["fe_region"]["fe_rail"] == 0
    assert "passage" in cal and "eta_study" in cal


def test_passage_takes_the_vehicle_from_the_mbs_value_and_the_model_the_track_omegas(run):
    """What MBS hands to the FE passage travels in the MBS value: the FE wheel is one
    wheel of ``mbs.vehicle`` (half the wheelset mass, one axlebox's primary spring). The
    model's time-domain reference rows of fe/receptance.parquet are the route track's
    receptance with the route track's reference omegas, the same as the MBS stage's
    (``mbs.track_omega_ref_rad_per_s``, route_reference_omegas of the same config: a
    direct call's, to 1e-12; the table forms the magnitude again from the complex value)."""
    res, _ = run
    config, layout, mbs = case()
    w = res.documents["fe/calibration.json"]["wheel"]
    assert w["mass_kg"] == 0.5 * mbs.vehicle.wheelset.mass_kg
    assert w["primary_stiffness_N_per_m"] == mbs.vehicle.primary.k_z_N_per_m
    r = res.tables["fe/receptance.parquet"]
    td = r[r.model == "mbs_time_domain"]
    ref = local_reference_receptance(config, layout, res.value.model.receptance_points_m(), res.value.rail,
                                     "viscous", mbs.track_omega_ref_rad_per_s)
    for (d, loc), g in td.groupby(["direction", "location"]):
        e = ref[(ref.direction == d) & (ref.location == loc)]
        np.testing.assert_allclose(g.sort_values("frequency_hz").receptance_abs_m_per_N.to_numpy(),
                                   e.sort_values("frequency_hz").receptance_abs_m_per_N.to_numpy(), rtol=1e-12)


def test_passage_starts_from_the_mbs_static_wheel_load(run):
    """The synthetic MBS run starts at rest under Q0 = 75 kN, its primary force written
    compression positive over both axleboxes: converted back, the FE wheel's initial
    static load m g - F_s must be Q0 for both suspension models (reference: the
    synthetic run's static load; tolerance 1 %, the 'equilibrium' force carries the
    MBS wheel's finite-difference acceleration at the window start)."""
    res, _ = run
    m = res.metrics
    assert m["static_load_primary_split_N"] == pytest.approx(STATIC_LOAD_N, rel=0.01)
    assert m["static_load_fe_N"] == pytest.approx(STATIC_LOAD_N, rel=0.01)
    # and the MBS reference carried into the passage is the synthetic contact force
    assert res.value.passage.reference_force_N.mean() == pytest.approx(STATIC_LOAD_N, rel=0.05)


def test_equilibrium_force_reproduces_the_synthetic_suspension_force():
    """The 'equilibrium' interface force F = m (z'' + g) - Q of the MBS wheel equals the
    synthetic run's own suspension force F_s0 - k_p z - c_p z' (reference: the wheel's
    equation of motion in synthetic_mbs_tables; tolerance 2 % of the static load, the
    finite-difference acceleration at 0.2 ms)."""
    config, layout, mbs = case()
    inp = mbs_wheel_input(mbs, layout, "left")
    prim = mbs_wheel_input(mbs, layout, "left", suspension="primary")
    err = np.abs(np.asarray(inp.suspension_force_N) - np.asarray(prim.suspension_force_N))
    # interior samples (np.gradient is one-sided at the ends)
    assert np.max(err[2:-2]) < 0.02 * STATIC_LOAD_N
    # frames: s = x on the approach, the wheel moves towards +x in a facing move
    assert np.all(np.diff(inp.x_m) > 0)
    assert leading_wheelset(mbs.wheelsets, 1) == 0


def test_inferred_rail_geometry_recovers_the_synthetic_irregularity(run):
    """The equivalent rail geometry inferred from the MBS wheel trajectory and the MBS
    rail's own displacement under the wheel (rail_dz_m) is the synthetic track's 0.3 mm
    irregularity (reference: irregularity(x) - irregularity(x0)); tolerance 2 % of its
    0.6 mm peak-to-peak (the same wheel and Hertz constant; interpolation to the FE
    window's samples). The quasi-static fallback (no rail_dz_m: the FE's nodal contact
    flexibility for the beam's, which varies 9.7e-9 .. 11.3e-9 m/N along this coarse
    mesh) is within 25 % (measured 18 %).
    Also the calibrated FE wheel then follows the MBS wheel: its displacement RMS error
    is below half the rigid/static one (measured 0.34 on this coarse 4-bay mesh; the
    quasi-static fallback, which folds the FE/beam track difference into the geometry,
    gave < 0.2 by construction)."""
    res, _ = run
    v = res.value
    x = np.asarray(v.wheel_input.x_m)
    truth = irregularity(x) - irregularity(x[0])
    err = np.abs(v.rail_geometry_m - truth)
    assert err.max() < 0.02 * np.ptp(truth), (err.max(), np.ptp(truth))
    fallback = mbs_rail_geometry(v.model, v.wheel_input, v.rail)
    assert np.abs(fallback - truth).max() < 0.25 * np.ptp(truth)
    assert res.metrics["headline_wheel_dz_ratio"] < 0.5


def test_region_rail_and_window():
    """Hotspot s -> layout x; the vehicle's left is FE rail 0 facing and rail 1 trailing;
    the passage window lies inside the given range (one contiguous pass)."""
    config, layout, mbs = case()
    x, hs, rail = fe_region(config, layout, mbs)
    assert x == pytest.approx(HOTSPOT_S_M) and rail == 0 and hs["side"] == "left"
    right = dataclasses.replace(mbs, hotspots=mbs.hotspots.assign(side="right"))
    assert fe_region(config, layout, right)[2] == 1
    trailing = dataclasses.replace(mbs, move="trailing")
    assert fe_region(config, layout, trailing)[2] == 1
    inp = mbs_wheel_input(mbs, layout, 0)
    w = passage_window(inp, -15.5, -14.5)
    assert w.x_m.min() >= -15.5 and w.x_m.max() <= -14.5 and w.wheel_dz_m[0] == 0.0
    with pytest.raises(ValueError, match="does not pass"):
        passage_window(inp, 10.0, 11.0)
    with pytest.raises(ValueError, match="suspension"):
        mbs_wheel_input(mbs, layout, 0, suspension="bogie")
    with pytest.raises(ValueError, match="side"):
        mbs_wheel_input(mbs, layout, "middle")


def test_value_pickles_for_the_runner_cache(run):
    """The runner pickles the value: the factorisations are dropped, the modal basis
    kept, and the unpickled structure gives the same static solve (reference: the
    original factorisation; 1e-9 relative)."""
    res, _ = run
    v = res.value
    assert isinstance(v, FEStageResult)
    w = pickle.loads(pickle.dumps(v, protocol=5))
    assert w.passage.structure is None and w.model.n_dof == v.model.n_dof
    F = np.asarray(v.passage.loads[:, 0].toarray()).ravel()
    u0 = v.structure().static_solve(F)
    u1 = w.structure().static_solve(F)
    assert np.allclose(u1, u0, rtol=1e-9, atol=1e-9 * np.abs(u0).max())
    assert len(w.structure().basis.freqs_hz) == len(v.model.modal_basis().freqs_hz)


def test_figures_render(run):
    """Every figure has axes with data (drawn; PNGs checked by eye in the stage run)."""
    res, _ = run
    for name, fig in res.figures.items():
        assert fig.axes and any(ax.lines for ax in fig.axes), name


@pytest.mark.parametrize("value, message", [
    ('"hotspt"', "fe.centre: must be one of hotspot, crossing, got 'hotspt' (did you mean 'hotspot'?)"),
    ('"crosing"', "fe.centre: must be one of hotspot, crossing, got 'crosing' (did you mean 'crossing'?)"),
    ("5000.0", "fe.centre: must be <= 1000, got 5000"),
    ("900.0", "fe.centre: must be 'hotspot', 'crossing' or lie in ["),
    ("nan", "fe.centre: must be a finite number, got nan"),
    ("true", "fe.centre: must be a number, got True"),
])
def test_fe_centre_is_validated_by_snc_validate(tmp_path, capsys, value, message):
    """fe.centre is "hotspot", "crossing" or an x where the FE region fits on the turnout's sleepers:
    anything else exits 2 with one line naming the key (a misspelt choice is told the
    choice, not that it is not a number), and nothing is written."""
    from pipeline.cli import main
    cfg = tmp_path / "bad.toml"
    cfg.write_text(f"[fe]\ncentre = {value}\n")
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err


def test_fe_centre_accepts_hotspot_and_an_x():
    """The default is "hotspot"; an integer x is taken as metres; the FE region of a
    pinned x is that x on rail 0 (fe_region), without reading the MBS result."""
    assert load_config().fe.centre == "hotspot"
    cfg = load_config(overrides={"fe.centre": -15})
    assert cfg.fe.centre == -15.0 and isinstance(cfg.fe.centre, float)
    x, hotspot, rail = fe_region(cfg, None)
    assert (x, rail, hotspot["source"]) == (-15.0, 0, "config")
