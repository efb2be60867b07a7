"""The MBS stage on the default turnout: where the rails are damaged.

References (issue 4, physical expectations of a diverging facing move through a 1:7.4
turnout): the outer wheel of the leading wheelset runs in flange contact on the curved
switch rail in the switch panel; the Tγ there and the RCF damage are clearly above the
through route's; the top hotspot lies in the switch panel where the load transfers from
the stock rail to the switch rail. 'Clearly above' is taken as at least twice. Static
wheel loads sum to the vehicle weight within 0.1 %.

These run whole passages (about 4 min each on 2 cores) and are validation studies; the
diverging one is the session's shared default run (tests/conftest.py).
First passed 2026-12-13 (both passages and the four tests: 459 s).
"""

from __future__ import annotations

import dataclasses

import pytest

from pipeline.config import load_config
from pipeline.runner import pipeline_stages, run_stages

pytestmark = pytest.mark.validation


@pytest.fixture(scope="module")
def passages(default_run, tmp_path_factory):
    """The default (diverging facing) passage from the session's shared run, and the
    through route computed here."""
    base = load_config()
    assert base.scenario.route == "diverging"
    out = {"diverging": default_run[1].values["mbs"]}
    config = dataclasses.replace(base, scenario=dataclasses.replace(base.scenario, route="through"))
    report = run_stages(config, pipeline_stages(), tmp_path_factory.mktemp("through"), ["mbs"])
    out["through"] = report.values["mbs"]
    return out


def test_static_loads_sum_to_weight(passages):
    for result in passages.values():
        assert abs(result.verification["static_wheel_load_sum_error"]) < 1e-3


def test_whole_turnout_passed_and_mean_load_equals_weight(passages):
    """Reference: vertical equilibrium. With no vertical track geometry the dynamic wheel
    loads average out: the time mean of the summed Q equals the vehicle weight within 2 %.
    The last wheelset must have passed the crossing nose (the whole turnout is run)."""
    from pipeline.track.turnout import build_turnout
    from pipeline.vehicle import manchester_passenger
    layout = build_turnout(load_config())
    weight = manchester_passenger().total_mass_kg * 9.81
    for route, result in passages.items():
        q = result.wheel_rail.groupby("time_s").Q_N.sum()
        assert abs(q.mean() / weight - 1) < 0.02, (route, q.mean(), weight)
        wheelsets = result.wheelsets
        last = wheelsets.wheelset.max()
        assert wheelsets[wheelsets.wheelset == last].x_m.max() > layout.crossing_nose_x_m, route


def test_diverging_flange_contact_on_switch_rail_in_switch_panel(passages):
    wr = passages["diverging"].wheel_rail
    on_switch = wr[(wr.rail == "switch") & (wr.Q_N > 1e3)]
    assert len(on_switch) > 0
    assert (on_switch.wheel_part == "flange").any()
    assert on_switch.x_m.min() < 14.0  # within the switch panel (switch rail 14 m long)


def test_diverging_tgamma_and_damage_clearly_above_through(passages):
    d, t = passages["diverging"], passages["through"]
    switch_panel = lambda wr: wr[(wr.x_m > 0.0) & (wr.x_m < 14.0)]
    tg_d = switch_panel(d.wheel_rail).tgamma_N.quantile(0.99)
    tg_t = switch_panel(t.wheel_rail).tgamma_N.quantile(0.99)
    assert tg_d > 2.0 * tg_t, (tg_d, tg_t)
    dmg_d = d.damage[(d.damage.x_m > 0) & (d.damage.x_m < 14)].damage_per_vehicle.sum()
    dmg_t = t.damage[(t.damage.x_m > 0) & (t.damage.x_m < 14)].damage_per_vehicle.sum()
    assert dmg_d > 2.0 * dmg_t, (dmg_d, dmg_t)


def test_top_hotspot_in_switch_panel_at_load_transfer(passages):
    """The top hotspot is where a turnout's rails are damaged: in the switch panel or at
    the crossing. The top hotspot on the switch rail lies where the switch rail carries the
    wheel: from the first contact above 30 kN on it to 6 m past that (the load transfer
    from the stock rail; with the Kik-Piotrowski law and the two-beam panel the nose's
    impact, not the switch panel, has the passage's largest Q)."""
    d = passages["diverging"]
    top = d.hotspots.iloc[0]
    assert top.zone in ("switch", "crossing"), top
    wr = d.wheel_rail
    first = wr[(wr.rail == "switch") & (wr.Q_N > 30e3)].x_m.min()
    on_switch = d.hotspots[d.hotspots.rail == "switch"]
    assert len(on_switch), d.hotspots
    assert first <= on_switch.x_m.iloc[0] <= first + 6.0, (on_switch.x_m.iloc[0], first)


#: Peak and RMS of each wheel's Q (N, summed over its contacts) over the default passage
#: computed with the numpy wheel-rail law (simulate_passage(compiled=False), through the mbs
#: stage, the run of the fixture below with the numpy law) on the track with the declared
#: dashpots, the baseplates' mass on the rail seats, the crossing (wing rails, nose, check
#: rails) and the switch panel's stock rail at the layout's offset (2026-12-21, commit
#: 72d3fcd's model, 4064 recorded steps). Before the baseplate mass and the stock-rail
#: offset (commit f136aeb): (0, left) (210799.7, 64164.1). (wheelset, side) -> (peak, rms).
#: A regression reference of that MBS model: a change of the model (contact method, track,
#: damping, crossing) changes these on purpose and replaces them.
NUMPY_LAW_Q_N = {
    (0, "left"): (220385.6, 64385.7),
    (0, "right"): (223203.1, 47321.4),
    (1, "left"): (123629.2, 56128.0),
    (1, "right"): (81021.4, 53304.4),
    (2, "left"): (219266.6, 62034.5),
    (2, "right"): (219475.0, 49308.2),
    (3, "left"): (121988.3, 57721.8),
    (3, "right"): (71296.0, 51621.1),
}


@pytest.fixture(scope="module")
def multi_hertz_passage(tmp_path_factory):
    """The default passage with the multi-Hertz law on the one-beam switch panel, the
    setting NUMPY_LAW_Q_N was recorded in."""
    # one 1 ms step throughout, as when NUMPY_LAW_Q_N was recorded (no crossing-zone step)
    cfg = load_config(overrides={"mbs.contact_law": "multi_hertz", "mbs.switch_rail_beam": False,
                                 "mbs.crossing_time_step_s": 1e-3})
    report = run_stages(cfg, pipeline_stages(), tmp_path_factory.mktemp("multi_hertz"), ["mbs"])
    return report.values["mbs"]


def test_compiled_law_keeps_the_numpy_laws_wheel_loads(multi_hertz_passage):
    """Reference: NUMPY_LAW_Q_N, the same default passage with the numpy law (multi-Hertz,
    one beam). The compiled
    law repeats its arithmetic (1e-9 in tests/mbs/test_wheel_rail_compiled.py) with the
    same Newton settings, so each wheel's peak and RMS Q agree within 0.05 % (the Newton
    goal of 10 N is 4e-5 of the peak); measured 2026-12-20 (snc run --only mbs against the
    243d909 run, loss-factor track): within 8e-12 relative, Q on every recorded step within
    3.4e-5 N; on the declared-dashpot track peak and RMS equal to the 0.1 N printed."""
    import numpy as np
    wr = multi_hertz_passage.wheel_rail
    q = wr.groupby(["time_s", "wheelset", "side"]).Q_N.sum().reset_index()
    for (ws, side), (peak, rms) in NUMPY_LAW_Q_N.items():
        one = q[(q.wheelset == ws) & (q.side == side)].Q_N.to_numpy()
        assert abs(one.max() / peak - 1) < 5e-4, (ws, side, one.max(), peak)
        assert abs(np.sqrt(np.mean(one ** 2)) / rms - 1) < 5e-4, (ws, side, rms)
