"""The MBS crossing-zone time step (config ``mbs.crossing_time_step_s``).

Reference: the key's contract (pipeline.config.schema.MBSConfig): a step in (1e-6, 0.01] s
and at most ``mbs.time_step_s``; a bad value is refused with one line naming the key, and
the command line exits with 2 (bad input) without writing a run folder.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from pipeline.config import ConfigError, load_config


def test_default_refines_the_crossing_to_half_the_step():
    cfg = load_config()
    assert cfg.mbs.crossing_time_step_s == pytest.approx(cfg.mbs.time_step_s / 2)


@pytest.mark.parametrize("value, words", [(0.002, "at most mbs.time_step_s"), (0.0, "must be >"),
                                          (-1e-3, "must be >"), ("fast", "number")])
def test_bad_crossing_step_names_the_key(value, words):
    with pytest.raises(ConfigError) as err:
        load_config(overrides={"mbs.crossing_time_step_s": value})
    text = str(err.value)
    assert "mbs.crossing_time_step_s" in text and words in text and "\n" not in text


def test_equal_steps_are_accepted():
    cfg = load_config(overrides={"mbs.crossing_time_step_s": 1e-3, "mbs.time_step_s": 1e-3})
    assert cfg.mbs.crossing_time_step_s == cfg.mbs.time_step_s


def test_cli_refuses_a_crossing_step_above_the_step(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[mbs]\ntime_step_s = 0.0005\ncrossing_time_step_s = 0.001\n")
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "pipeline", "run", str(bad), "--out", str(out), "-q"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "mbs.crossing_time_step_s" in lines[0] and "Traceback" not in p.stderr
    assert not out.exists()
