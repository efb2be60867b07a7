"""A documented recording start for the MCAP log times (issue 19: log time was the epoch
plus time_s, so Foxglove showed 1970-01-01): ``sensors.record_start_utc``, fixed by
default, validated, and used for every message's log time and timestamp."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from mcap.reader import make_reader

from pipeline.config import ConfigError, load_config
from pipeline.config.sensors_section import DEFAULT_RECORD_START_UTC, SensorsConfig, utc_text_ns
from pipeline.io import replay
from pipeline.io.arrow_schema import run_metadata

REPO = Path(__file__).resolve().parents[2]


def test_utc_text_to_ns_against_the_calendar():
    """Reference: Python's own calendar arithmetic (datetime.timestamp), exact to 1 us."""
    assert utc_text_ns("1970-01-01T00:00:00Z") == 0
    assert utc_text_ns(DEFAULT_RECORD_START_UTC) == 1_735_689_600 * 10**9
    t = "2031-07-15T12:34:56.789012+00:00"
    assert utc_text_ns(t) == round(datetime(2031, 7, 15, 12, 34, 56, 789012, tzinfo=timezone.utc).timestamp()
                                   * 1e6) * 1000


@pytest.mark.parametrize("value, words", [
    ("2025-01-01T00:00:00", "must be in UTC"),
    ("2025-01-01T01:00:00+01:00", "must be in UTC"),
    ("1969-12-31T23:59:59Z", "before 1970"),
    ("yesterday", "ISO 8601"),
])
def test_bad_record_start_is_refused_naming_the_key(value, words):
    with pytest.raises(ConfigError, match=r"sensors\.record_start_utc: .*" + words):
        load_config(None, {"sensors.record_start_utc": value})


def test_snc_validate_exits_2_with_one_line(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('[sensors]\nrecord_start_utc = "2025-01-01 00:00"\n')
    res = subprocess.run([sys.executable, "-m", "pipeline", "validate", str(cfg)], cwd=REPO,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "sensors.record_start_utc" in res.stderr and "Traceback" not in res.stderr


def test_default_is_fixed_and_documented():
    assert SensorsConfig().record_start_utc == DEFAULT_RECORD_START_UTC == "2025-01-01T00:00:00Z"
    assert SensorsConfig().record_start_ns == 1_735_689_600 * 10**9
    assert 'record_start_utc = "2025-01-01T00:00:00Z"' in (REPO / "configs" / "default.toml").read_text()


def test_log_times_are_the_recording_start_plus_time_s(small_run):
    """Every log of the small run: the first /sensors block's log time and timestamp are
    record_start + time_s of the partition's first sample (to the nanosecond's rounding);
    the summary's start time is 2025-01-01; the partition's run metadata names the start."""
    start_ns = utc_text_ns(DEFAULT_RECORD_START_UTC)
    logs = sorted((small_run / "logs").glob("*.mcap"))
    assert len(logs) == 6
    for log in logs:
        sid = log.stem
        part = small_run / "sensors" / "signals" / f"scenario={sid}" / "part-0.parquet"
        t0 = pq.read_table(part, columns=["time_s"]).column("time_s")[0].as_py()
        assert run_metadata(pq.read_schema(part))["record_start_utc"] == DEFAULT_RECORD_START_UTC
        rec = next(r for r in replay(log) if r["topic"].startswith("/sensors/"))
        assert rec["log_time_ns"] == start_ns + round(t0 * 1e9)
        stamp = rec["data"]["timestamp"]
        assert stamp["sec"] * 10**9 + stamp["nsec"] == rec["log_time_ns"]
        with open(log, "rb") as fh:
            first = make_reader(fh).get_summary().statistics.message_start_time
        assert datetime.fromtimestamp(first / 1e9, tz=timezone.utc).date().isoformat() == "2025-01-01"


def test_another_recording_start_moves_every_log_time(tmp_path):
    """Reference: a start one day later gives log times exactly 86 400 s later, message
    for message (the same bytes otherwise: a config gives its own fixed times)."""
    from pipeline.runner import run_stages
    from tests.docs.conftest import small_section, small_stages

    base = load_config()
    logs = {}
    for name, start in (("a", "2025-01-01T00:00:00Z"), ("b", "2025-01-02T00:00:00Z")):
        section = dataclasses.replace(small_section(), record_start_utc=start, faults=())
        cfg = dataclasses.replace(base, sensors=section)
        run_stages(cfg, small_stages(), tmp_path / name, ["sensors"])
        logs[name] = [(r["topic"], r["log_time_ns"]) for r in replay(tmp_path / name / "logs" / "healthy.mcap")]
    assert len(logs["a"]) == len(logs["b"]) > 100
    assert all(ta == tb and nb - na == 86_400 * 10**9 for (ta, na), (tb, nb) in zip(logs["a"], logs["b"]))
