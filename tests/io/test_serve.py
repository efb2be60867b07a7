"""`snc replay LOG --serve` with a Foxglove-protocol client.

Reference: the Foxglove WebSocket protocol (text ``serverInfo`` and ``advertise``
messages, a ``subscribe`` request, binary message data frames: opcode 0x01, uint32
subscription id, uint64 log time in ns, payload, all little-endian) and the log itself,
read with :func:`pipeline.io.replay.read_messages`. The client offers both subprotocol
names: ``foxglove.websocket.v1`` (the protocol's original name) and ``foxglove.sdk.v1``
(what foxglove-sdk 0.30 servers require: they refuse a client offering only the first).
Issue 19: a client connected 5 s after the server starts receives every message.
"""

from __future__ import annotations

import json
import re
import signal
import struct
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

from websockets.sync.client import connect

from pipeline.io.replay import read_messages
from tests.io.test_replay import _make_log

REPO = Path(__file__).resolve().parents[2]
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def _start(path, *extra):
    proc = subprocess.Popen([sys.executable, "-m", "pipeline", "replay", str(path), "--serve", "--port", "0",
                             *extra], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = []
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        lines.append(line.rstrip("\n"))
        m = re.search(r"> (ws://\S+)$", lines[-1])
        if m:
            return proc, m.group(1), lines
    proc.kill()
    raise AssertionError(f"no ws:// address printed: {lines}")


def _receive_all(url: str, n_expected: int, timeout_s: float = 60.0):
    """Connect, subscribe to every advertised channel in one request, collect message data."""
    got = []
    with connect(url, subprotocols=SUBPROTOCOLS, max_size=None, compression=None) as ws:
        assert ws.subprotocol in SUBPROTOCOLS
        channels = {}
        info = None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and len(got) < n_expected:
            frame = ws.recv(timeout=max(deadline - time.monotonic(), 0.1))
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "serverInfo":
                    info = msg
                elif msg["op"] == "advertise":
                    new = {c["id"]: c["topic"] for c in msg["channels"]}
                    channels.update(new)
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": cid, "channelId": cid} for cid in new]}))
                continue
            if frame[0] == 0x01:
                sub, log_time = struct.unpack_from("<IQ", frame, 1)
                got.append((channels[sub], log_time, bytes(frame[13:])))
    return got, info, channels


def test_client_connected_after_5_s_receives_every_message(tmp_path):
    p = tmp_path / "S1.mcap"
    _make_log(p, seconds=1.0)
    expected = Counter((m.topic, m.log_time_ns, m.data) for m in read_messages(p))
    t0 = time.monotonic()
    proc, url, lines = _start(p, "--speed", "4")
    try:
        assert url.startswith("ws://127.0.0.1:")  # loopback only
        assert any("waiting for the first client" in s for s in lines), lines
        time.sleep(max(0.0, 5.0 - (time.monotonic() - t0)))
        got, info, channels = _receive_all(url, sum(expected.values()))
        assert info is not None and "playbackControl" in info["capabilities"]
        assert sorted(channels.values()) == sorted({t for t, _, _ in expected})
        assert Counter(got) == expected  # every message, payload and log time as stored
        assert [t for _, t, _ in got] == sorted(t for _, t, _ in got)  # in log-time order
    finally:
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=30)
    err = lines + proc.stderr.read().splitlines()
    assert rc == 0, err
    assert not any("Traceback" in s or "AttributeError" in s for s in err), err
    assert any("a client subscribed: playing at 4 x real time" in s for s in err), err


def test_start_now_plays_without_a_client_and_loop_restarts(tmp_path):
    """--start-now: the log plays at once (a client arriving after its end gets nothing
    until --loop restarts it); with --loop a late client still receives every message."""
    p = tmp_path / "S1.mcap"
    _make_log(p, seconds=1.0)
    expected = Counter((m.topic, m.log_time_ns, m.data) for m in read_messages(p))
    proc, url, lines = _start(p, "--start-now", "--loop", "--speed", "20")
    try:
        assert any("playing at once" in s for s in lines), lines
        time.sleep(1.0)  # the 3.9 s log takes 0.2 s at 20 x: it has looped several times
        got, _, _ = _receive_all(url, 3 * sum(expected.values()), timeout_s=30)
        seen = Counter(got)
        assert set(seen) == set(expected) and min(seen.values()) >= 1
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0


def test_port_in_use_or_out_of_range_is_one_line_exit_2(tmp_path):
    p = tmp_path / "S1.mcap"
    _make_log(p, seconds=1.0)
    proc, url, _ = _start(p)
    try:
        port = url.rsplit(":", 1)[1]
        for bad in (port, "70000"):
            second = subprocess.run([sys.executable, "-m", "pipeline", "replay", str(p), "--serve", "--port", bad],
                                    cwd=REPO, capture_output=True, text=True, timeout=60)
            lines = second.stderr.splitlines()
            assert second.returncode == 2 and len(lines) == 1 and second.stdout == "", second
            assert lines[0].startswith("snc replay: error: ") and ("in use" in lines[0] or "0..65535" in lines[0])
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
