"""Replay: order, filters, pacing, truncated/corrupt files, command line."""

import argparse
import io
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import breakup_chunk
from mcap.records import Chunk, Message
from mcap.data_stream import ReadDataStream

from pipeline.io import ScenarioLog, TruncatedLogError, add_replay_parser, paced, replay
from pipeline.io.replay import run_replay

REPO = Path(__file__).resolve().parents[2]
CLI = "import sys; from pipeline.io.replay import main; sys.exit(main())"


def _make_log(path, seconds=4.0, fs=500.0, chunk=4096):
    rng = np.random.default_rng(11)
    x = rng.standard_normal((int(seconds * fs), 3)).astype(np.float32)
    with ScenarioLog(path, "S1", labels=[{"kind": "dropout"}], config="seed = 1\n", config_name="config.toml", chunk_size_bytes=chunk) as log:
        # sensor a written first for the whole record, then b and c: file order != time order
        log.add_signals(0.0, fs, x[:, :1], ["a"], "1")
        log.add_signals(0.0, fs, x[:, 1:], ["b", "c"], ["1", "m/s^2"])
        for k in range(4):
            log.add_event(k * 1.0 + 0.25, f"axle {k} passes")
    return x


def _key(rec):
    return (rec["topic"], rec["log_time_ns"], json.dumps(rec["data"], sort_keys=True))


def test_order_filters_and_exact_values(tmp_path):
    """Reference: the written data. Records come in non-decreasing log time although the
    file was written sensor by sensor; topic and [start, end) filters keep exactly the
    matching messages; the replayed blocks rebuild the samples bit-exactly."""
    p = tmp_path / "S1.mcap"
    x = _make_log(p)
    recs = list(replay(p))
    times = [r["log_time_ns"] for r in recs]
    assert times == sorted(times) and len(recs) == 3 * 40 + 3 * 200 + 4
    b = [r for r in replay(p, topics=["/sensors/b"])]
    assert {r["topic"] for r in b} == {"/sensors/b"} and len(b) == 40
    vals = np.concatenate([np.array(r["data"]["values"], dtype=np.float64) for r in b]).astype(np.float32)
    assert np.array_equal(vals, x[:, 1])
    win = list(replay(p, topics="/events", start=1.0, end=3.25))
    assert [r["data"]["message"] for r in win] == ["axle 1 passes", "axle 2 passes"]
    win2 = list(replay(p, start=1.0, end=2.0))
    assert win2 and all(10**9 <= r["log_time_ns"] < 2 * 10**9 for r in win2)
    assert len(win2) == sum(1 for t in times if 10**9 <= t < 2 * 10**9)
    with pytest.raises(ValueError, match="end"):
        list(replay(p, start=2.0, end=1.0))
    with pytest.raises(FileNotFoundError):
        replay(tmp_path / "missing.mcap")


def test_pacing_exact_with_injected_clock():
    """Reference: record i is released at (t_i - t_0)/speed; with a fake clock the sleeps
    sum to exactly (t_last - t_0)/speed."""
    now = [0.0]
    slept = []

    def sleep(dt):
        slept.append(dt)
        now[0] += dt

    recs = [{"topic": "/x", "log_time_ns": int(t * 1e9), "data": {}} for t in (0.0, 0.5, 0.5, 2.0)]
    out = list(paced(recs, 4.0, clock=lambda: now[0], sleep=sleep))
    assert out == recs and sum(slept) == pytest.approx(0.5, abs=1e-12) and now[0] == pytest.approx(0.5)


def test_pacing_wall_clock_within_5_percent(tmp_path):
    """Real time: a 4 s log replayed at 2x takes 2.0 s +- 5 % (first to last record)."""
    p = tmp_path / "S1.mcap"
    _make_log(p, seconds=4.0)
    t_first = None
    n = 0
    span = None
    for rec in replay(p, topics=["/sensors/a", "/events"], speed=2.0):
        now = time.monotonic()
        if t_first is None:
            t_first, log0 = now, rec["log_time_ns"]
        n += 1
        span = (rec["log_time_ns"] - log0) / 1e9
    wall = time.monotonic() - t_first
    assert span == pytest.approx(3.9, abs=0.11)
    assert wall == pytest.approx(span / 2.0, rel=0.05)


def _chunk_messages(raw):
    """(end offset, message keys) per chunk of an intact file, from its chunk index."""
    with io.BytesIO(raw) as fh:
        summary = make_reader(fh).get_summary()
    topics = {c.id: c.topic for c in summary.channels.values()}
    out = []
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        chunk = Chunk.read(ReadDataStream(io.BytesIO(raw[ci.chunk_start_offset + 9 : ci.chunk_start_offset + ci.chunk_length])))
        keys = [
            (topics[r.channel_id], r.log_time, json.dumps(json.loads(r.data), sort_keys=True))
            for r in breakup_chunk(chunk)
            if isinstance(r, Message)
        ]
        out.append((ci.chunk_start_offset + ci.chunk_length, keys))
    return out


def test_cut_at_random_offsets_replays_all_complete_messages(tmp_path):
    """Reference: the intact file's chunk index. For 25 random cut offsets, every message
    of each chunk that ends before the cut is replayed, nothing is invented (all replayed
    messages are in the original), order is by log time, and TruncatedLogError gives an
    offset inside the file at or after the end of the last complete chunk."""
    p = tmp_path / "S1.mcap"
    _make_log(p)
    raw = p.read_bytes()
    chunks = _chunk_messages(raw)
    assert len(chunks) > 20
    every = {_key(r) for r in replay(p)}
    rng = np.random.default_rng(2024)
    cuts = np.concatenate([rng.integers(1, len(raw) - 1, 25), [8, len(raw) - 1]])
    for cut in cuts:
        q = tmp_path / "cut.mcap"
        q.write_bytes(raw[:cut])
        got = []
        with pytest.raises(TruncatedLogError) as info:
            for rec in replay(q):
                got.append(rec)
        keys = [_key(r) for r in got]
        complete = {k for end, ks in chunks if end <= cut for k in ks}
        assert complete <= set(keys), cut
        assert set(keys) <= every
        assert [r["log_time_ns"] for r in got] == sorted(r["log_time_ns"] for r in got)
        last_end = max([end for end, _ in chunks if end <= cut], default=0)
        assert min(last_end, cut) <= info.value.offset <= cut
        assert f"at byte {info.value.offset}" in str(info.value)


def test_corrupt_chunk_and_bad_magic(tmp_path):
    """A flipped byte inside a chunk of an otherwise intact file is reported (CRC or zstd
    error) at that chunk's offset; a non-MCAP file is reported at byte 0."""
    p = tmp_path / "S1.mcap"
    _make_log(p)
    raw = bytearray(p.read_bytes())
    with open(p, "rb") as fh:
        summary = make_reader(fh).get_summary()
    ci = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)[5]
    raw[ci.chunk_start_offset + ci.chunk_length - 50] ^= 0xFF
    q = tmp_path / "corrupt.mcap"
    q.write_bytes(bytes(raw))
    with pytest.raises(TruncatedLogError) as info:
        list(replay(q))
    assert info.value.offset == ci.chunk_start_offset
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"definitely not an mcap file")
    with pytest.raises(TruncatedLogError) as info:
        list(replay(bad))
    assert info.value.offset == 0 and "magic" in info.value.reason


def test_cli_formats_and_exit_3_on_truncated_file(tmp_path):
    """The registered subcommand: ndjson lines are {"topic","log_time_ns","data"}; csv has a
    header and one row per message; a cut file writes every complete message, prints one
    line on stderr and exits 3 (run as a separate process)."""
    p = tmp_path / "S1.mcap"
    _make_log(p, seconds=2.0)
    parser = argparse.ArgumentParser(prog="snc")
    add_replay_parser(parser.add_subparsers(dest="command"))
    out = io.StringIO()
    args = parser.parse_args(["replay", str(p), "--fast", "--topics", "/events"])
    assert run_replay(args, stdout=out) == 0
    lines = [json.loads(s) for s in out.getvalue().splitlines()]
    assert [set(rec) for rec in lines] == [{"topic", "log_time_ns", "data"}] * 4
    out = io.StringIO()
    assert run_replay(parser.parse_args(["replay", str(p), "--fast", "--format", "csv", "--end", "0.5"]), stdout=out) == 0
    rows = out.getvalue().splitlines()
    assert rows[0] == "topic,log_time_ns,data" and len(rows) - 1 == len(list(replay(p, end=0.5)))
    raw = p.read_bytes()
    q = tmp_path / "cut.mcap"
    q.write_bytes(raw[: len(raw) * 2 // 3])
    expected = []
    try:
        for rec in replay(q):
            expected.append(rec)
    except TruncatedLogError:
        pass
    proc = subprocess.run([sys.executable, "-c", CLI, str(q), "--fast"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and "truncated or corrupt MCAP at byte" in err[0]
    assert [json.loads(s) for s in proc.stdout.splitlines()] == expected and len(expected) > 10
    proc = subprocess.run([sys.executable, "-c", CLI, str(tmp_path / "none.mcap")], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "does not exist" in proc.stderr


def test_log_player_play_pause_speed_seek(tmp_path):
    """The --serve playback logic with a fake clock: records are released when the playback
    time reaches them (speed x wall time), none while paused, and a seek restarts at the
    requested absolute time (events at 0.25, 1.25, 2.25, 3.25 s)."""
    from pipeline.io.serve import LogPlayer

    p = tmp_path / "S1.mcap"
    _make_log(p)
    now = [0.0]
    pl = LogPlayer(p, topics=["/events"], speed=2.0, clock=lambda: now[0])
    assert pl.first_ns == 250_000_000 and pl.t_end_ns == 3_250_000_000
    assert [r["log_time_ns"] for r in pl.due()] == [250_000_000]
    now[0] = 0.49  # playback time 0.25 + 0.98 s < 1.25 s
    assert pl.due() == []
    now[0] = 0.5
    assert [r["data"]["message"] for r in pl.due()] == ["axle 1 passes"]
    pl.pause()
    now[0] = 5.0
    assert pl.due() == [] and pl.now_ns() == 1_250_000_000
    pl.seek(3_000_000_000)
    pl.play()
    pl.set_speed(1.0)
    now[0] = 5.2
    assert pl.due() == []
    now[0] = 5.25
    assert [r["data"]["message"] for r in pl.due()] == ["axle 3 passes"] and pl.ended


def test_serve_starts_on_loopback_and_stops(tmp_path):
    """foxglove-sdk server: binds 127.0.0.1 on a free port, runs, stops by itself."""
    pytest.importorskip("foxglove")
    from pipeline.io.serve import serve_log

    p = tmp_path / "S1.mcap"
    _make_log(p, seconds=1.0)
    started = []
    serve_log(p, port=0, speed=10.0, run_for_s=0.5, on_started=lambda server: started.append(server.port))
    assert started and started[0] > 0
