"""MCAP scenario logs in both encodings: exact round trips (read with the mcap package and,
for protobuf, mcap-protobuf-support's decoder), summary statistics, schemas, metadata,
attachment; the JSON encoding byte-identical to the writer before the protobuf encoding;
the protobuf bytes equal to the protobuf library's canonical serialisation."""

import importlib.util
import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from google.protobuf import timestamp_pb2
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from pipeline.io import ScenarioLog, read_summary
from pipeline.io import protobuf_codec as pb

IDS = ["sg_web_1", "acc_foot_1"]
ENCODINGS = ["protobuf", "json"]
REPO = Path(__file__).resolve().parents[2]
# main before the protobuf encoding: its pipeline/io/mcap_log.py is the JSON reference
BEFORE_PROTOBUF = "243d909"


def _write(path, x, fs=1000.0, t0_s=0.0, **kw):
    log = ScenarioLog(path, "S7", labels=[{"kind": "bias", "sensor_id": "sg_web_1", "onset_s": 0.5}], config={"seed": 3, "sensors": {"fs_hz": fs}}, **kw)
    with log:
        log.add_event(0.0, "scenario start")
        log.add_signals(t0_s, fs, x, IDS, ["1", "m/s^2"])
        log.add_wheel_rail("w1L", t0_s + np.arange(5) * 0.1, Q_N=np.full(5, 1e5), Y_N=np.linspace(0, 4e3, 5))
        log.add_event(0.5, "fault onset: bias on sg_web_1", level="WARNING")
    return log


def _plain(msg):
    """An official-decoder protobuf message as the JSON encoding's dict (Foxglove's JSON time)."""
    if msg.DESCRIPTOR.full_name == "google.protobuf.Timestamp":
        return {"sec": msg.seconds, "nsec": msg.nanos}
    out = {}
    for f in msg.DESCRIPTOR.fields:
        v = getattr(msg, f.name)
        if f.type == f.TYPE_MESSAGE:
            v = _plain(v)
        elif getattr(f, "is_repeated", None) or (not hasattr(f, "is_repeated") and f.label == f.LABEL_REPEATED):
            v = [None if isinstance(x, float) and math.isnan(x) else x for x in v]
        elif isinstance(v, float) and math.isnan(v):
            v = None
        out[f.name] = v
    return out


def _messages(path):
    """(topic, log time, decoded dict, schema) per message, by the mcap package's reader."""
    with open(path, "rb") as fh:
        r = make_reader(fh, decoder_factories=[DecoderFactory()])
        out = []
        for sch, ch, m in r.iter_messages(log_time_order=True):
            if ch.message_encoding == "json":
                d = json.loads(m.data)
            else:
                d = _plain(DecoderFactory().decoder_for(ch.message_encoding, sch)(m.data))
            out.append((ch.topic, m.log_time, d, sch))
        return out


@pytest.mark.parametrize("encoding", ENCODINGS)
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_blocks_round_trip_bit_exact(tmp_path, dtype, encoding):
    """Reference: the written samples. Concatenated /sensors blocks, read with the mcap
    package's own reader (protobuf through mcap-protobuf-support), are bit-identical (NaN
    dropouts as JSON null -> NaN); each block's timestamp and log time equal its first
    sample's time to the nanosecond."""
    fs = 1000.0
    x = np.random.default_rng(0).standard_normal((2345, 2)).astype(dtype) * 1e-4
    x[100:110, 0] = np.nan
    x[200, 1] = -0.0
    path = tmp_path / "S7.mcap"
    _write(path, x, fs, t0_s=2.0, encoding=encoding)
    msgs = _messages(path)
    for j, sid in enumerate(IDS):
        blocks = [(t, d) for topic, t, d, _ in msgs if topic == f"/sensors/{sid}"]
        vals = np.array([np.nan if v is None else v for _, d in blocks for v in d["values"]], dtype=np.float64).astype(dtype)
        assert vals.tobytes() == np.where(np.isnan(x[:, j]), np.nan, x[:, j]).astype(dtype).tobytes()
        n_before = np.cumsum([0] + [len(d["values"]) for _, d in blocks[:-1]])
        expect_ns = np.rint((2.0 + n_before / fs) * 1e9).astype(np.int64)
        assert [t for t, _ in blocks] == expect_ns.tolist()
        assert [d["timestamp"]["sec"] * 10**9 + d["timestamp"]["nsec"] for _, d in blocks] == expect_ns.tolist()
        assert {d["unit"] for _, d in blocks} == {["1", "m/s^2"][j]} and blocks[0][1]["sample_rate_hz"] == fs
        assert len(blocks[0][1]["values"]) == 100  # block_s = 0.1 s


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_summary_statistics_are_right(tmp_path, encoding):
    """Reference: counts computed from what was written. 2345 samples at 1 kHz in 0.1 s
    blocks -> 24 blocks per sensor; previews at 50 Hz -> every 20th sample -> 118 per sensor;
    5 wheel-rail messages; 2 events; start/end log time = first/last message."""
    x = np.zeros((2345, 2))
    path = tmp_path / "S7.mcap"
    _write(path, x, chunk_size_bytes=4096, encoding=encoding)
    s = read_summary(path)
    expect = {"/sensors/sg_web_1": 24, "/sensors/acc_foot_1": 24, "/preview/sg_web_1": 118, "/preview/acc_foot_1": 118, "/wheel_rail/w1L": 5, "/events": 2}
    assert s["channel_message_counts"] == expect
    assert s["message_count"] == sum(expect.values())
    assert s["message_start_time_ns"] == 0
    assert s["message_end_time_ns"] == 2340 * 10**6  # last preview sample, index 2340
    assert s["attachment_count"] == 1 and s["metadata_count"] == 1
    assert s["chunk_count"] > 5  # small chunks were used
    msgs = _messages(path)
    assert len(msgs) == s["message_count"]
    assert max(t for _, t, _, _ in msgs) == s["message_end_time_ns"]


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_schemas_metadata_attachment_and_events(tmp_path, encoding):
    """Channels carry schemas of their encoding: JSON schemas, or protobuf FileDescriptorSets
    whose foxglove.Log is foxglove-sdk's own; the metadata record holds scenario and labels;
    the config is attached; the chunks are zstd-compressed and every index is present; the
    events, forces and previews decode to the written values."""
    path = tmp_path / "S7.mcap"
    _write(path, np.ones((300, 2)), encoding=encoding)
    with open(path, "rb") as fh:
        r = make_reader(fh)
        summary = r.get_summary()
        meta = list(r.iter_metadata())
        att = list(r.iter_attachments())
    assert {c.message_encoding for c in summary.channels.values()} == {encoding}
    schemas = {s.name: s for s in summary.schemas.values()}
    if encoding == "json":
        assert {s.encoding for s in summary.schemas.values()} == {"jsonschema"}
        assert json.loads(schemas["foxglove.Log"].data)["required"] == ["timestamp", "level", "message", "name", "file", "line"]
    else:
        assert {s.encoding for s in summary.schemas.values()} == {"protobuf"}
        assert set(schemas) == {"foxglove.Log", "snc.SensorBlockDouble", "snc.PreviewSample", "snc.WheelRailForces_Q_N_Y_N"}
        assert schemas["foxglove.Log"].data == pb.log_schema()[1]
    assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
    assert all(ci.message_index_offsets for ci in summary.chunk_indexes)
    assert summary.attachment_indexes and summary.metadata_indexes
    assert meta[0].name == "scenario" and meta[0].metadata["scenario_id"] == "S7"
    assert json.loads(meta[0].metadata["labels"])[0]["kind"] == "bias"
    assert att[0].name == "config.json" and json.loads(att[0].data)["seed"] == 3
    msgs = _messages(path)
    events = [d for topic, _, d, _ in msgs if topic == "/events"]
    assert events[1]["level"] == 3 and events[1]["message"].startswith("fault onset")
    assert events[0] == {"timestamp": {"sec": 0, "nsec": 0}, "level": 2, "message": "scenario start", "name": "snc", "file": "", "line": 0}
    wr = [d for topic, _, d, _ in msgs if topic == "/wheel_rail/w1L"]
    assert [d["Y_N"] for d in wr] == [0.0, 1000.0, 2000.0, 3000.0, 4000.0]
    pv = [d for topic, _, d, _ in msgs if topic == "/preview/sg_web_1"]
    assert len(pv) == 15 and pv[1]["value"] == 1.0 and pv[1]["timestamp"] == {"sec": 0, "nsec": 20_000_000}


def _writer_before_protobuf(tmp_path):
    """The mcap_log module of main before the protobuf encoding, loaded from git."""
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    proc = subprocess.run(["git", "show", f"{BEFORE_PROTOBUF}:pipeline/io/mcap_log.py"], cwd=REPO, capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"commit {BEFORE_PROTOBUF} is not in this clone ({proc.stderr.strip()})")
    src = tmp_path / "mcap_log_before.py"
    src.write_text(proc.stdout)
    spec = importlib.util.spec_from_file_location("mcap_log_before", src)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.ScenarioLog


def test_json_encoding_byte_identical_to_the_writer_before_protobuf(tmp_path):
    """Reference: ScenarioLog at main 243d909 (before this encoding existed), same inputs:
    float32 and float64 groups with NaN, previews, wheel-rail forces with NaN, events, labels
    and config; encoding="json" writes the same bytes (SHA-256 equal)."""
    Before = _writer_before_protobuf(tmp_path)
    rng = np.random.default_rng(5)
    x32 = rng.standard_normal((1500, 3)).astype(np.float32)
    x32[10:20, 1] = np.nan
    x64 = rng.standard_normal((7400, 2))
    q = np.full(300, 7e4)
    q[5] = np.nan

    def fill(log):
        log.add_signals(0.0, 1000.0, x32, ["a", "b", "c"], "1")
        log.add_signals(0.0, 5000.0, x64, ["d", "e"], ["m/s^2", "m/s^2"])
        log.add_wheel_rail("w1L", np.arange(300) * 1e-3, Q_N=q, Y_N=np.linspace(-1e3, 1e3, 300))
        log.add_event(0.25, "axle passing", level="INFO")
        log.add_event(0.5, "fault onset: x", level="WARNING")

    kw = dict(labels=[{"kind": "pad", "severity": 0.5}], config={"seed": 1, "sensors": {"x": [1, 2]}}, chunk_size_bytes=65536)
    with Before(tmp_path / "before.mcap", "S1", **kw) as log:
        fill(log)
    with ScenarioLog(tmp_path / "now.mcap", "S1", encoding="json", **kw) as log:
        fill(log)
    assert (tmp_path / "now.mcap").read_bytes() == (tmp_path / "before.mcap").read_bytes()


def test_protobuf_bytes_are_the_canonical_serialisation(tmp_path):
    """Reference: the protobuf library (upb). Every message of a protobuf log, parsed with the
    class built from its embedded schema and serialised again, gives the written bytes; the
    edge values are in the data (t = 0 s, whole seconds, -0.0, +0.0, NaN, large seconds)."""
    x = np.array([[0.0], [-0.0], [np.nan], [1.5], [-2.25]] * 40, dtype=np.float32)
    path = tmp_path / "S.mcap"
    with ScenarioLog(path, "S", start_time_ns=3_000_000_000, block_s=0.01) as log:
        log.add_signals(0.0, 1000.0, x, ["a"], "")
        log.add_signals(1e4, 100.0, x[:7].astype(np.float64), ["b"], "m")
        log.add_wheel_rail("w", np.array([0.0, 1.0, 2.5]), Q_N=np.array([0.0, -0.0, np.nan]), Y_N=np.array([1.0, 0.0, 2.0]))
        log.add_event(0.0, "", level="DEBUG")
    n = 0
    with open(path, "rb") as fh:
        r = make_reader(fh, decoder_factories=[DecoderFactory()])
        for sch, ch, m, dec in r.iter_decoded_messages():
            assert dec.SerializeToString(deterministic=True) == m.data, (ch.topic, m.log_time)
            n += 1
    assert n == 20 + 10 + 7 + 4 + 3 + 1  # blocks and previews of a and b, forces, event


def test_varints_equal_the_protobuf_library():
    """Reference: protobuf's int64 varint encoding (Timestamp.seconds, field 1) for values at
    every 7-bit boundary up to 2^62."""
    vals = sorted({0, 1, 127, 128, 300, 2**14 - 1, 2**14, 2**21, 2**28 - 1, 2**35, 2**49 + 3, 2**56, 2**62})
    rows, lens = pb.varint_rows(np.array(vals, dtype=np.uint64))
    for v, row, n in zip(vals, rows, lens):
        ref = timestamp_pb2.Timestamp(seconds=v).SerializeToString()
        assert (b"\x08" + row[:n].tobytes() if v else b"") == ref, v


def test_atomic_and_bad_input(tmp_path):
    """An exception inside the with-block leaves no file; invalid inputs raise ValueError."""
    path = tmp_path / "bad.mcap"
    for encoding in ENCODINGS:
        with pytest.raises(RuntimeError):
            with ScenarioLog(path, "S1", encoding=encoding) as log:
                log.add_signals(0.0, 100.0, np.zeros((10, 1)), ["a"], "1")
                raise RuntimeError("boom")
        assert not path.exists() and list(tmp_path.iterdir()) == []
    log = ScenarioLog(path, "S1")
    with pytest.raises(ValueError, match="shape"):
        log.add_signals(0.0, 100.0, np.zeros((10, 2)), ["a"], "1")
    with pytest.raises(ValueError, match="finite"):
        log.add_signals(0.0, 100.0, np.full((10, 1), np.inf), ["a"], "1")
    with pytest.raises(ValueError, match="level"):
        log.add_event(0.0, "x", level="LOUD")
    with pytest.raises(ValueError, match="_N"):
        log.add_wheel_rail("w1", np.arange(3.0), Q=np.zeros(3))
    with pytest.raises(ValueError, match="identifiers"):
        log.add_wheel_rail("w1", np.arange(3.0), **{"Q-x_N": np.zeros(3)})
    log.close()
    with pytest.raises(ValueError, match="closed"):
        log.add_event(0.0, "late")
    with pytest.raises(ValueError, match="scenario_id"):
        ScenarioLog(tmp_path / "x.mcap", "no/slash")
    with pytest.raises(ValueError, match="encoding"):
        ScenarioLog(tmp_path / "x.mcap", "S1", encoding="cbor")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.mcap"]
