"""The MBS crossing-zone time step (config ``mbs.crossing_time_step_s``).

Reference: the key's contract (pipeline.config.schema.MBSConfig): a step in (1e-6, 0.01] s,
the MBS stage using the smaller of it and ``mbs.time_step_s``; a bad value is refused with
one line naming the key, and the command line exits with 2 (bad input) without writing a
run folder.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from pipeline.config import ConfigError, load_config


def test_default_refines_the_crossing_to_half_the_step():
    cfg = load_config()
    assert cfg.mbs.crossing_time_step_s == pytest.approx(cfg.mbs.time_step_s / 2)


@pytest.mark.parametrize("value, words", [(0.02, "must be <="), (0.0, "must be >"),
                                          (-1e-3, "must be >"), ("fast", "number")])
def test_bad_crossing_step_names_the_key(value, words):
    with pytest.raises(ConfigError) as err:
        load_config(overrides={"mbs.crossing_time_step_s": value})
    text = str(err.value)
    assert "mbs.crossing_time_step_s" in text and words in text and "\n" not in text


def test_a_crossing_step_at_or_above_the_step_is_accepted():
    """No refinement then: a shorter mbs.time_step_s alone needs no second key."""
    for dt_c in (1e-3, 2e-3):
        cfg = load_config(overrides={"mbs.crossing_time_step_s": dt_c, "mbs.time_step_s": 1e-3})
        assert cfg.mbs.crossing_time_step_s == dt_c
    assert load_config(overrides={"mbs.time_step_s": 2.5e-4}).mbs.time_step_s == 2.5e-4


def test_cli_refuses_a_bad_crossing_step(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[mbs]\ncrossing_time_step_s = 0.5\n")
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "pipeline", "run", str(bad), "--out", str(out), "-q"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "mbs.crossing_time_step_s" in lines[0] and "Traceback" not in p.stderr
    assert not out.exists()


def test_zone_length_matches_the_mbs_zone():
    """The step limit's zone length is the MBS passage's crossing zone."""
    from pipeline.config.limits import CROSSING_ZONE_LENGTH_M
    from pipeline.mbs.passage import CROSSING_ZONE_M
    assert CROSSING_ZONE_LENGTH_M == pytest.approx(CROSSING_ZONE_M[1] - CROSSING_ZONE_M[0])


def test_too_small_crossing_step_is_refused_before_any_stage():
    """Reference: pipeline.config.limits.MAX_MBS_STEPS. At 11.11 m/s four wheelsets spend
    4 x 1.5 / 11.11 = 0.54 s in the crossing zone: 2e-6 s steps there are 270 000 steps,
    beyond the limit; the error names the crossing key and a step that fits."""
    from pipeline.preflight import check_inputs
    with pytest.raises(ConfigError) as err:
        check_inputs(load_config(overrides={"mbs.crossing_time_step_s": 2e-6}))
    assert "mbs.crossing_time_step_s" in str(err.value) and "use a crossing step >=" in str(err.value)
    check_inputs(load_config())     # the default passes
