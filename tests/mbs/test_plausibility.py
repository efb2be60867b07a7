"""Physical plausibility of the MBS passage (pipeline.mbs.plausibility).

References: the derailment bound from the wheel and rail profiles placed by hand
(EN 13715 S1002 tread datum 70 mm from the flange back, the 60E1 1:40 head's gauge point
14 mm below its top at half the gauge); synthetic passage tables with one value moved past
each bound; and the issue-18 case, 100 m/s on the default R 160 m diverging route (which
`snc validate` refuses: the curving limit), run with that check bypassed.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pandas as pd
import pytest

from pipeline.config import load_config
from pipeline.contact.profiles import rail_profile, s1002
from pipeline.mbs.plausibility import (ENERGY_MARGIN, FORCE_FACTOR, ImplausiblePassage,
                                       check_passage, derailment_shift_m)

STATIC_N = 54.5e3


def _passage(n_t: int = 50):
    """A plausible coasting passage of 2 wheelsets: tables and energy series."""
    t = np.arange(n_t) * 1e-3
    ws = pd.DataFrame({"time_s": np.repeat(t, 2), "wheelset": np.tile([0, 1], n_t),
                       "x_m": np.repeat(11.11 * t, 2), "y_m": 0.004 * np.sin(np.repeat(t, 2) * 40)})
    wr = ws[["time_s", "wheelset", "x_m"]].copy()
    wr["Q_N"] = STATIC_N * (1 + 0.5 * np.cos(wr.time_s * 90))
    wr["Y_N"] = 0.3 * wr.Q_N
    e0 = 0.5 * 44.5e3 * 11.11 ** 2
    energy = {"time_s": t, "vehicle_translational_kinetic_J": e0 * (1 - 1e-4 * t),
              "gravity_work_J": np.full(n_t, 2.0), "track_energy_J": np.full(n_t, 60.0)}
    return ws, wr, np.full((2, 2), STATIC_N), energy


def _check(ws, wr, static, energy):
    check_passage(ws, wr, static, energy, shift_limit_m=derailment_shift_m())


def test_derailment_bound_from_the_profiles():
    """Hand reference: the S1002 flange tip lies 54.9 mm inboard of the tread datum, the
    datum 680 + 70 = 750 mm from the track centre, so the tip at 695.1 mm; the 60E1 1:40
    crown lies 42.98 mm outboard of the gauge point at 717.5 mm (gauge 1435 / 2), so at
    760.5 mm: the bound is 65.4 mm (tolerance 0.1 mm). A wider gauge moves the rail out
    by half the change, a larger flange-back distance the wheel (both exactly, 1e-12 m)."""
    tip = float(s1002().y_m[np.argmin(s1002().z_m)])
    assert tip == pytest.approx(-0.0549, abs=1e-4)
    head = rail_profile("60E1", 1 / 40)
    assert float(head.y_m[np.argmax(head.z_m)]) == pytest.approx(0.00745, abs=1e-4)
    d = derailment_shift_m()
    assert d == pytest.approx(0.0654, abs=1e-4)
    assert derailment_shift_m(gauge_m=1.455) - d == pytest.approx(0.010, abs=1e-12)
    assert derailment_shift_m(flange_back_m=1.380) - d == pytest.approx(-0.010, abs=1e-12)


def test_a_plausible_passage_passes():
    _check(*_passage())


@pytest.mark.parametrize("where, value, words", [
    ("y", 0.0660, ["wheelset 1 left the rail", "|y| = 0.066 m > 0.065 m"]),
    ("y", -0.41, ["wheelset 1 left the rail", "|y| = 0.41 m"]),
    ("y", np.nan, ["wheelset 1 left the rail"]),
    ("Q", FORCE_FACTOR * STATIC_N * 1.01, ["vertical wheel-rail force Q", "exceeds 10 static"]),
    ("Y", -FORCE_FACTOR * STATIC_N * 1.01, ["lateral wheel-rail force Y", "exceeds 10 static"]),
    ("Q", np.inf, ["vertical wheel-rail force Q"]),
    ("kinetic", 1 + ENERGY_MARGIN + 0.01, ["energy blow-up: vehicle kinetic energy"]),
    ("track", 1 + ENERGY_MARGIN + 0.01, ["energy blow-up: track energy"]),
    ("track", np.nan, ["energy blow-up: track energy"]),
])
def test_each_bound_fails_the_passage(where, value, words):
    """One value moved just past a bound (or non-finite) raises ImplausiblePassage with
    the reason, the wheelset and the place; the value just inside passes."""
    ws, wr, static, energy = _passage()
    row = 31                                 # wheelset 1 at step 15
    e0 = energy["vehicle_translational_kinetic_J"][0]
    if where == "y":
        ws.loc[row, "y_m"] = value
    elif where in "QY":
        wr.loc[row, f"{where}_N"] = value
    else:
        key = "vehicle_translational_kinetic_J" if where == "kinetic" else "track_energy_J"
        energy[key] = energy[key].copy()
        energy[key][15] = value * e0 + (energy["gravity_work_J"][15] if where == "track" else 0.0)
    with pytest.raises(ImplausiblePassage) as err:
        _check(ws, wr, static, energy)
    for w in words:
        assert w in str(err.value), str(err.value)
    assert "\n" not in str(err.value)


def test_just_inside_the_bounds_passes():
    ws, wr, static, energy = _passage()
    ws.loc[31, "y_m"] = 0.99 * derailment_shift_m()
    wr.loc[31, "Q_N"] = 0.99 * FORCE_FACTOR * STATIC_N
    _check(ws, wr, static, energy)


def _bypassed_config(speed_mps: float = 100.0):
    """The default config at ``speed_mps`` built without Config.check (the curving limit
    refuses it): dataclasses.replace does not validate."""
    cfg = load_config()
    return dataclasses.replace(cfg, scenario=dataclasses.replace(cfg.scenario, speed_mps=speed_mps))


def test_validate_refuses_100_mps_on_the_diverging_route(tmp_path, capsys):
    """The curving limit (pipeline.config.limits): `snc validate` exits 2 naming the key."""
    from pipeline.cli import main

    path = tmp_path / "fast.toml"
    path.write_text("[scenario]\nspeed_mps = 100.0\n")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "scenario.speed_mps" in err and "uncompensated lateral acceleration" in err
    assert len(err.splitlines()) == 1


def test_mbs_stage_fails_when_the_wheelset_leaves_the_rail(monkeypatch):
    """The forced bypass, short: the MBS stage function called directly at 100 m/s on
    the default route, its passage cut to 16 ms from 7 m behind the toe (the leading
    wheelset reaches the R 160 m curve at once) on the plain-rail contact tables (the
    switch stations cost ~20 s to tabulate). Reference: the issue-18 run at this speed
    left the track (|y| = 3.98 m); here wheelset 0 passes the 65 mm bound within 12 ms."""
    pytest.importorskip("exudyn")
    import pipeline.mbs.passage as passage
    import pipeline.mbs.stage as stage
    from pipeline.mbs.stage import mbs_stage
    from pipeline.mbs.wheel_rail import build_contact_tables
    from pipeline.runner.stage import StageInputs
    from pipeline.track import build_turnout

    short = functools.partial(passage.simulate_passage, t_end_s=0.016, s_start_m=-7.0,
                              contact_tables=build_contact_tables(s1002(), n_y=121))
    monkeypatch.setattr(stage, "simulate_passage", short)  # the name the stage calls
    cfg = _bypassed_config()
    with pytest.raises(ImplausiblePassage, match=r"wheelset 0 left the rail at x = \d"):
        mbs_stage(StageInputs(config=cfg, upstream={"track": build_turnout(cfg)}, seed=0))


@pytest.mark.validation
def test_mbs_stage_fails_on_the_whole_passage_and_publishes_nothing(tmp_path):
    """The forced bypass, whole: the runner on the bypassed config (the whole passage,
    the switch stations' contact tables; about 60 s) fails stage 'mbs' with 'wheelset ...
    left the rail' and publishes none of its outputs."""
    pytest.importorskip("exudyn")
    from pipeline.runner import StageError, pipeline_stages, run_stages

    # the multi-Hertz law integrates until the wheelset is off the rail; with the
    # Kik-Piotrowski law exudyn's Newton fails first (SolverError), which fails the stage too
    cfg = _bypassed_config()
    cfg = dataclasses.replace(cfg, mbs=dataclasses.replace(cfg.mbs, contact_law="multi_hertz",
                                                           switch_rail_beam=False))
    with pytest.raises(StageError) as err:
        run_stages(cfg, pipeline_stages(), tmp_path / "run", ["mbs"])
    text = str(err.value)
    assert text.startswith("stage 'mbs' failed: ImplausiblePassage: wheelset")
    assert "left the rail" in text
    assert not (tmp_path / "run" / "mbs").exists()
