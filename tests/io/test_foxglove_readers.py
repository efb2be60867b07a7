"""Logs of the sensors stage read by Foxglove's readers, and equal to the Parquet signals.

The logs come from the stage's own body (sensors_from_context) on the beam-track test
fixture: healthy, pad and dropout scenarios, strain and accelerometer groups, wheel-rail
forces and events, written once in the protobuf encoding (the default) and once in JSON.
Readers: Python's ``mcap`` reader with mcap-protobuf-support's decoder, and Foxglove's
TypeScript reader (@mcap/core with @mcap/support's decompression handlers and protobuf
descriptors) run by Node from tests/io/node/decode_mcap.mjs; npm installs the pinned
packages into a cache folder (SNC_NODE_CACHE, default ~/.cache/snc-pipeline), never here.
"""

import dataclasses
import hashlib
import json
import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from pipeline.config.schema import Config
from pipeline.config.sensors_section import FaultScenarioConfig, SensorsConfig
from pipeline.io import read_signals, read_summary, replay
from pipeline.runner.stage import StageInputs
from pipeline.sensors.stage import sensors_from_context
from tests.support.beam_track import beam_context

NODE_DIR = Path(__file__).resolve().parent / "node"


def _section(encoding):
    return SensorsConfig(
        candidate_half_length_m=0.6, candidate_spacing_m=0.6, strain_sample_rate_hz=500.0,
        accel_sample_rate_hz=2000.0, write_figures=False, mcap_encoding=encoding,
        faults=(FaultScenarioConfig(kind="pad_deterioration", severities=(0.6,)),
                FaultScenarioConfig(kind="dropout", onset_s=0.3)))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """{encoding: run dir} of the stage body in both encodings (same seed, same data)."""
    out = {}
    for encoding in ("protobuf", "json"):
        @dataclasses.dataclass(frozen=True)
        class WithSensors(Config):
            sensors: SensorsConfig = dataclasses.field(default_factory=lambda: _section(encoding))

        cfg = WithSensors()
        d = tmp_path_factory.mktemp(encoding)
        sensors_from_context(StageInputs(config=cfg, upstream={}, seed=3, output_dir=d),
                             beam_context(cfg, cfg.sensors, n_axles=1, time_step_s=5e-4, elements_per_bay=4))
        out[encoding] = d
    return out


def _logs(d):
    logs = sorted((d / "logs").glob("*.mcap"))
    assert len(logs) == 3
    return logs


def _plain(msg):
    if msg.DESCRIPTOR.full_name == "google.protobuf.Timestamp":
        return {"sec": msg.seconds, "nsec": msg.nanos}
    out = {}
    for f in msg.DESCRIPTOR.fields:
        v = getattr(msg, f.name)
        if f.type == f.TYPE_MESSAGE:
            v = _plain(v)
        elif isinstance(v, float):
            v = None if math.isnan(v) else v
        elif not isinstance(v, (int, str)):
            v = [None if math.isnan(x) else x for x in v]
        out[f.name] = v
    return out


def _canon(topic, t, data):
    return (topic, int(t), json.dumps(data, sort_keys=True))


def _numbers(x):
    if isinstance(x, dict):
        return {k: _numbers(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_numbers(v) for v in x]
    if isinstance(x, (int, float)) and not isinstance(x, bool):
        return float(x) + 0.0  # -0.0 + 0.0 == +0.0
    return x


def _number_canon(topic, t, data):
    return _canon(topic, t, _numbers(data))


def test_python_protobuf_reader_decodes_every_message(run):
    """Reference: the JSON log of the same run. Python's mcap reader with mcap-protobuf-support
    decodes every message of each protobuf log (count = the summary's message count), and
    the decoded messages equal the JSON log's, message for message; the channels are
    protobuf with embedded schemas."""
    for pb_log, js_log in zip(_logs(run["protobuf"]), _logs(run["json"])):
        assert pb_log.name == js_log.name
        with open(pb_log, "rb") as fh:
            r = make_reader(fh, decoder_factories=[DecoderFactory()])
            summary = r.get_summary()
            assert {c.message_encoding for c in summary.channels.values()} == {"protobuf"}
            assert {s.encoding for s in summary.schemas.values()} == {"protobuf"}
            got = [_canon(ch.topic, m.log_time, _plain(dec)) for _, ch, m, dec in r.iter_decoded_messages()]
        assert len(got) == read_summary(pb_log)["message_count"] > 100
        with open(js_log, "rb") as fh:
            want = [_canon(ch.topic, m.log_time, json.loads(m.data)) for _, ch, m in make_reader(fh).iter_messages()]
        assert sorted(got) == sorted(want)
        assert {t.split("/")[1] for t, _, _ in got} == {"sensors", "preview", "wheel_rail", "events"}


def _node_reader():
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("node and npm are needed for Foxglove's TypeScript reader (not installed)")
    spec = (NODE_DIR / "package.json").read_bytes()
    cache = Path(os.environ.get("SNC_NODE_CACHE", Path.home() / ".cache" / "snc-pipeline"))
    home = cache / f"mcap-reader-{hashlib.sha256(spec).hexdigest()[:12]}"
    home.mkdir(parents=True, exist_ok=True)
    shutil.copy(NODE_DIR / "decode_mcap.mjs", home / "decode_mcap.mjs")
    if not (home / "node_modules" / "@mcap" / "support").is_dir():
        (home / "package.json").write_bytes(spec)
        proc = subprocess.run([npm, "install", "--no-audit", "--no-fund", "--ignore-scripts", "--no-package-lock"],
                              cwd=home, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, f"npm install of @mcap/core and @mcap/support failed: {proc.stderr[-2000:]}"
    return node, home


def test_typescript_reader_decodes_every_message(run):
    """Reference: pipeline.io.replay of the same file (and the JSON log's replay). Foxglove's
    TypeScript reader decodes every message of each protobuf log (its count = the summary's
    message count), and its records equal replay's, message for message (values compared as
    numbers, NaN as null on both sides)."""
    node, home = _node_reader()
    for pb_log, js_log in zip(_logs(run["protobuf"]), _logs(run["json"])):
        proc = subprocess.run([node, "decode_mcap.mjs", str(pb_log)], cwd=home, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        lines = [json.loads(s) for s in proc.stdout.splitlines()]
        summary = lines.pop()["summary"]
        n = read_summary(pb_log)["message_count"]
        assert summary["messages"] == summary["message_count"] == n == len(lines) > 100
        # numbers compared as numbers: JavaScript writes 0 for 0.0 and for -0.0
        ts = sorted(_number_canon(d["topic"], d["log_time_ns"], d["data"]) for d in lines)
        py = sorted(_number_canon(r["topic"], r["log_time_ns"], r["data"]) for r in replay(pb_log))
        js = sorted(_number_canon(r["topic"], r["log_time_ns"], r["data"]) for r in replay(js_log))
        assert ts == py == js


def test_mcap_sample_counts_equal_the_parquet_partition(run):
    """Per scenario and sensor, the samples of the /sensors blocks in the MCAP log equal, in
    number and bit for bit (NaN where dropped out), the column of the scenario's Parquet
    partition."""
    d = run["protobuf"]
    for log in _logs(d):
        sid = log.stem
        blocks: dict[str, list] = {}
        for rec in replay(log, start=None):
            if rec["topic"].startswith("/sensors/"):
                blocks.setdefault(rec["topic"][len("/sensors/"):], []).extend(rec["data"]["values"])
        counts = {}
        for root in sorted((d / "sensors").glob("signals*")):
            tab = read_signals(root, sid).to_pandas()
            for col in tab.columns:
                if col in ("time_s", "scenario"):  # the time and the partition key
                    continue
                mc = np.array([np.nan if v is None else v for v in blocks[col]], dtype=np.float64)
                assert mc.size == len(tab), (sid, col)
                assert mc.astype(np.float32).tobytes() == tab[col].to_numpy().astype(np.float32).tobytes(), (sid, col)
                counts[col] = mc.size
        assert set(counts) == set(blocks) and len(counts) > 4
