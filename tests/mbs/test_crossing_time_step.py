"""The crossing's P1 peak resolved at the default steps (issue #22, Done-when "the P1
peak is resolved"; validation: about 2 min on 2 cores).

Reference: the same passage at half of both steps (the config's mbs.time_step_s and
mbs.crossing_time_step_s halved). The through route, facing, from the leading axle 3 m
before the theoretical nose point until the leading bogie's second axle is 1.5 m past it
(scripts/crossing_impact_study.py's passage): the peak Q of the leading crossing-side
wheel over the crossing panel changes by at most 5 % (the issue's tolerance) at 10 and
30 m/s. With one 1 ms step throughout it changed by -4.0 % and -7.4 % against 0.5 ms
(that script's docstring, commit f8d7cb2): the 30 m/s case fails without the crossing
zone's own step.
"""

from __future__ import annotations

import pytest

from tests.scripts import load_script

pytestmark = pytest.mark.validation


@pytest.fixture(scope="module")
def study():
    s = load_script("crossing_impact_study")
    return s, s.crossing_setup("through", "facing", 10.0)


@pytest.mark.parametrize("speed_mps", [10.0, 30.0])
def test_crossing_peak_within_5_percent_of_half_both_steps(study, speed_mps):
    s, (cfg, layout, track, veh, side, rail) = study
    assert cfg.mbs.crossing_time_step_s < cfg.mbs.time_step_s     # the refinement is on
    cfg_v = s.at_speed(cfg, speed_mps)
    s_tnp = track.crossing_tnp_s_m
    c_range = (track.crossing_s_range_m[0] - s_tnp, track.crossing_s_range_m[1] - s_tnp)
    b = veh.geometry.contact_semi_spacing_m
    peaks = []
    for dt in (cfg.mbs.time_step_s, cfg.mbs.time_step_s / 2):
        res, _ = s.run_crossing_passage(cfg_v, layout, track, veh, speed_mps, dt)
        assert res.info["crossing_refined_time_s"] > 0
        peaks.append(s.crossing_peak_q(s.wheel_path(res, s_tnp, side, 0, b), c_range))
    assert peaks[0] == pytest.approx(peaks[1], rel=0.05), peaks
