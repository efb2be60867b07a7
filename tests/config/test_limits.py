"""Limits a config must respect before anything is computed (pipeline.config.limits).

References: the uncompensated lateral acceleration a = v^2 / R - g D / e evaluated by hand
against TSI INF's 153 mm cant deficiency (Regulation (EU) No 1299/2014, 4.2.4.3, Table 8:
a = 9.81 * 0.153 / 1.5 = 1.00062 m/s^2); the MBS passage's own extent
(pipeline.mbs.passage.passage_extent) for the passage length; the FE stage's sleeper
selection (pipeline.fe.track_model.select_sleepers) for the FE centre range; the
candidate generator's count on the default layout for the candidate bound.
"""

from __future__ import annotations

import math

import pytest

from pipeline.config import ConfigError, load_config
from pipeline.config.limits import (MAX_MBS_STEPS, MAX_UNCOMPENSATED_ACCELERATION_MPS2,
                                    MIN_SUPPORT_STIFFNESS_N_PER_M, candidate_count_bound,
                                    curving_speed_limit_mps, fe_centre_range_m,
                                    mbs_passage_length_m, uncompensated_acceleration_mps2)
from pipeline.preflight import check_inputs
from pipeline.track import build_turnout


@pytest.fixture(scope="module")
def default():
    cfg = load_config()
    return cfg, build_turnout(cfg)


def _error(overrides: dict) -> ConfigError:
    """The error of a config with ``overrides``: from Config.check or, for the limits
    that depend on the candidates, from pipeline.preflight.check_inputs."""
    with pytest.raises(ConfigError) as err:
        check_inputs(load_config(overrides=overrides))
    return err.value


def test_uncompensated_acceleration_by_hand():
    """11.11^2 / 160 = 0.77145 m/s^2; 20^2 / 500 - 9.81 * 0.1 / 1.5 = 0.146 m/s^2 (cant
    100 mm); straight track 0; the limit 9.81 * 0.153 / 1.5 = 1.00062 m/s^2 (tolerances
    1e-12 relative)."""
    assert uncompensated_acceleration_mps2(11.11, 160.0) == pytest.approx(11.11 ** 2 / 160, rel=1e-12)
    assert uncompensated_acceleration_mps2(20.0, 500.0, cant_m=0.1) == pytest.approx(0.8 - 0.654, rel=1e-12)
    assert uncompensated_acceleration_mps2(30.0, math.inf) == 0.0
    assert MAX_UNCOMPENSATED_ACCELERATION_MPS2 == pytest.approx(1.00062, rel=1e-12)


def test_curving_speed_limit_on_the_default_route(default):
    """sqrt(1.00062 * 160) = 12.653 m/s on the diverging route; inf on the through route.
    The default 11.11 m/s passes; 12.6 passes, 12.7 is refused naming scenario.speed_mps."""
    cfg, _ = default
    assert curving_speed_limit_mps(cfg) == pytest.approx(math.sqrt(1.00062 * 160.0), rel=1e-12)
    load_config(overrides={"scenario.speed_mps": 12.6})
    err = _error({"scenario.speed_mps": 12.7})
    assert err.key_path == "scenario.speed_mps" and "at most 12.65 m/s" in err.message
    load_config(overrides={"scenario.speed_mps": 40.0, "scenario.route": "through"})


@pytest.mark.parametrize("route, move", [("diverging", "facing"), ("diverging", "trailing"),
                                         ("through", "facing"), ("through", "trailing")])
def test_passage_length_is_the_mbs_passage_extent(route, move):
    """Reference: pipeline.mbs.passage.passage_extent with the vehicle's half length
    (bogie semi-spacing + semi-wheelbase); tolerance 1e-9 m."""
    pytest.importorskip("exudyn")
    from pipeline.mbs.passage import passage_extent
    from pipeline.vehicle import manchester_passenger

    cfg = load_config(overrides={"scenario.route": route, "scenario.move": move})
    layout = build_turnout(cfg)
    g = manchester_passenger().geometry
    s0, s1, _ = passage_extent(layout, route, move, g.bogie_semi_spacing_m + g.semi_wheelbase_m)
    assert mbs_passage_length_m(cfg, layout) == pytest.approx(abs(s1 - s0), abs=1e-9)


def test_step_count_bound(default):
    """steps = (L / dt + Z (1 / dt_c - 1 / dt)) / v, Z = 4 wheelsets x the crossing zone's
    length run at the crossing step dt_c: just above the lowest speed passes, just below
    is refused (scenario.speed_mps); a short time step at the default speed names
    mbs.time_step_s."""
    from pipeline.config.limits import CROSSING_ZONE_LENGTH_M
    cfg, layout = default
    dt, dt_c = cfg.mbs.time_step_s, cfg.mbs.crossing_time_step_s
    z = 4 * CROSSING_ZONE_LENGTH_M
    v_min = (mbs_passage_length_m(cfg, layout) / dt + z * (1 / dt_c - 1 / dt)) / MAX_MBS_STEPS
    assert 0.45 < v_min < 0.55
    load_config(overrides={"scenario.speed_mps": 1.001 * v_min})
    assert _error({"scenario.speed_mps": 0.999 * v_min}).key_path == "scenario.speed_mps"
    assert _error({"mbs.time_step_s": 2e-6}).key_path == "mbs.time_step_s"


def test_fe_centre_range_matches_the_sleeper_selection(default):
    """At both ends of the range the FE stage's selection keeps the nearest sleeper in the
    middle of its n_bays + 1 (not shifted by the clip at the layout's end); just outside
    the range the config is refused naming fe.centre."""
    from pipeline.fe.track_model import select_sleepers

    cfg, layout = default
    lo, hi = fe_centre_range_m(cfg, layout)
    x = layout.sleepers.x_m.to_numpy()
    n = cfg.fe.n_bays
    for c in (lo, hi):
        sel = select_sleepers(x, c, n)
        assert x[sel[n // 2]] == pytest.approx(c)
        load_config(overrides={"fe.centre": c})
    for c in (lo - 0.7, hi + 0.7, 900.0):
        assert _error({"fe.centre": c}).key_path == "fe.centre"


def test_candidate_bound_covers_the_generated_set(default):
    """Reference: the generator on the default layout's two nominal rails at a switch-panel
    station gives 240 candidates, the default run 272 with the switch rail's (README);
    the bound is at least that, and placement.k above it is refused."""
    from pipeline.sensors.candidates import RailGeometry, generate_candidates
    from pipeline.track import rail_section

    cfg, layout = default
    s = cfg.sensors
    sec = rail_section("60E1")
    half = cfg.track.gauge_m / 2 + sec.head_width_m / 2
    rails = [RailGeometry(0, "stock", half, sec), RailGeometry(1, "stock", -half, sec)]
    cands = generate_candidates(rails, layout.sleepers.x_m.to_numpy(), 4.87, s.candidate_half_length_m,
                                s.candidate_spacing_m)
    bound = candidate_count_bound(cfg, layout)
    assert len(cands) <= bound and 272 <= bound
    check_inputs(load_config(overrides={"placement.k": bound}))
    err = _error({"placement.k": bound + 1})
    assert err.key_path == "placement.k" and f"must be <= {bound}" in err.message


def test_budget_must_buy_k_of_the_cheapest(default):
    """Generated candidates: the cheapest (a strain gauge) costs 1, so k = 8 needs >= 8."""
    check_inputs(load_config(overrides={"placement.budget": 8.0}))
    err = _error({"placement.budget": 7.99})
    assert err.key_path == "placement.budget" and "need >= 8" in err.message


@pytest.mark.parametrize("key", ["track.railpad.stiffness_N_per_m",
                                 "track.baseplate_pad.lateral_stiffness_N_per_m",
                                 "track.ballast.stiffness_N_per_m"])
def test_support_stiffness_floor(key):
    load_config(overrides={key: MIN_SUPPORT_STIFFNESS_N_PER_M})
    err = _error({key: 0.99 * MIN_SUPPORT_STIFFNESS_N_PER_M})
    assert err.key_path == key and "must be >= 1e+06 N/m" in err.message
