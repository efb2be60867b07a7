"""Benchmark the dataset writers against raw pyarrow, raw mcap writers and the disk.

Prints, for the same samples (float32, n_sensors channels at fs):
  1. throughput (million samples/s) of pipeline.io.SignalWriter vs a raw
     pyarrow.parquet.ParquetWriter (same zstd level, same row groups); of
     pipeline.io.ScenarioLog.add_signals in the protobuf encoding (the default) vs a raw
     mcap Writer fed blocks serialised by the protobuf library (same schema, block and
     chunk size) and vs writing the samples' bytes to a file (the disk's speed, the upper
     bound); and of the JSON encoding vs a raw mcap Writer fed json.dumps blocks; each
     MCAP log's size in bytes per sample. Targets: ratios >= 0.5, the protobuf log
     >= 10 M samples/s and <= 4.5 bytes/sample (issue 20);
  2. with --from-log FILE.mcap (a sensors-stage log): the log's content (signal groups,
     wheel-rail forces, events, labels, config) written again by ScenarioLog in each
     encoding, with the CPU time per log, the size, whether the JSON rewrite is
     byte-identical to FILE and whether both rewrites replay to FILE's records;
  3. peak memory while streaming a record of T and 10 T seconds in 1 s pieces, each
     case in a fresh process: tracemalloc peak (Python + numpy) and the Arrow memory
     pool's peak; flat means the 10x record does not need ~10x memory.

Run: OMP_NUM_THREADS=1 python scripts/bench_io.py [--seconds 20] [--sensors 32] [--fs 2000]
     (issue 20's case: --seconds 20 --sensors 100 --fs 10000)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import pyarrow as pa  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
from google.protobuf import descriptor_pool, message_factory  # noqa: E402
from google.protobuf.descriptor_pb2 import FileDescriptorSet  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap.writer import CompressionType, Writer  # noqa: E402

from pipeline.io import ScenarioLog, SignalWriter, replay  # noqa: E402
from pipeline.io.protobuf_codec import sensor_block_schema  # noqa: E402


def _pieces(seconds, fs, n_sensors, seed=0):
    """Yield 1 s pieces of float32 samples (n, n_sensors); the same for every writer."""
    rng = np.random.default_rng(seed)
    piece = rng.standard_normal((int(fs), n_sensors)).astype(np.float32)
    for k in range(int(seconds)):
        yield k, piece + np.float32(k)


def parquet_ours(root, seconds, fs, n_sensors):
    sensors = {f"s{j:03d}": {"unit": "1", "kind": "strain_gauge"} for j in range(n_sensors)}
    with SignalWriter(root, "S1", fs, sensors) as w:
        for _, x in _pieces(seconds, fs, n_sensors):
            w.write(x)
        rg = w.row_group_rows
    return rg


def parquet_raw(root, seconds, fs, n_sensors, row_group_rows):
    names = ["time_s"] + [f"s{j:03d}" for j in range(n_sensors)]
    schema = pa.schema([pa.field("time_s", pa.float64())] + [pa.field(n, pa.float32()) for n in names[1:]])
    Path(root).mkdir(parents=True, exist_ok=True)
    buf = []
    rows = 0
    with pq.ParquetWriter(Path(root) / "raw.parquet", schema, compression="zstd", compression_level=1) as w:
        for k, x in _pieces(seconds, fs, n_sensors):
            t = (k * fs + np.arange(x.shape[0])) / fs
            buf.append(pa.Table.from_arrays([pa.array(t)] + [pa.array(x[:, j]) for j in range(n_sensors)], schema=schema))
            rows += x.shape[0]
            if rows >= row_group_rows:
                w.write_table(pa.concat_tables(buf), row_group_size=row_group_rows)
                buf, rows = [], 0
        if buf:
            w.write_table(pa.concat_tables(buf), row_group_size=row_group_rows)


def mcap_ours(path, seconds, fs, n_sensors, encoding="protobuf"):
    ids = [f"s{j:03d}" for j in range(n_sensors)]
    with ScenarioLog(path, "S1", preview_rate_hz=0.0, encoding=encoding) as log:
        for k, x in _pieces(seconds, fs, n_sensors):
            log.add_signals(float(k), fs, x, ids, "1")


def mcap_raw_protobuf(path, seconds, fs, n_sensors, block_s=0.1):
    """The mcap package's writer fed snc.SensorBlock messages serialised by the protobuf library."""
    name, data = sensor_block_schema(np.float32)
    pool = descriptor_pool.DescriptorPool()
    for fd in FileDescriptorSet.FromString(data).file:
        pool.Add(fd)
    Block = message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
    block = int(round(block_s * fs))
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD, chunk_size=4 * 1024 * 1024)
        w.start()
        sid = w.register_schema(name, "protobuf", data)
        cids = [w.register_channel(f"/sensors/s{j:03d}", "protobuf", sid) for j in range(n_sensors)]
        for k, x in _pieces(seconds, fs, n_sensors):
            cols = np.ascontiguousarray(x.T)
            for a in range(0, x.shape[0], block):
                t_ns = int(round((k + a / fs) * 1e9))
                for j, cid in enumerate(cids):
                    msg = Block(sample_rate_hz=fs, unit="1")
                    msg.timestamp.seconds, msg.timestamp.nanos = divmod(t_ns, 10**9)
                    msg.values.extend(cols[j, a : a + block])
                    w.add_message(cid, log_time=t_ns, data=msg.SerializeToString(), publish_time=t_ns)
        w.finish()


def disk_raw(path, seconds, fs, n_sensors):
    """The samples' bytes written to a file and fsynced (what the disk takes)."""
    with open(path, "wb") as fh:
        for _, x in _pieces(seconds, fs, n_sensors):
            fh.write(x.tobytes())
        fh.flush()
        os.fsync(fh.fileno())


def mcap_raw(path, seconds, fs, n_sensors, block_s=0.1):
    schema = json.dumps({"type": "object"}).encode()
    block = int(round(block_s * fs))
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD, chunk_size=4 * 1024 * 1024)
        w.start()
        sid = w.register_schema("snc.SensorBlock", "jsonschema", schema)
        cids = [w.register_channel(f"/sensors/s{j:03d}", "json", sid) for j in range(n_sensors)]
        for k, x in _pieces(seconds, fs, n_sensors):
            for a in range(0, x.shape[0], block):
                t_ns = int(round((k + a / fs) * 1e9))
                stamp = {"sec": t_ns // 10**9, "nsec": t_ns % 10**9}
                for j, cid in enumerate(cids):
                    msg = {"timestamp": stamp, "sample_rate_hz": fs, "unit": "1", "values": x[a : a + block, j].tolist()}
                    w.add_message(cid, log_time=t_ns, data=json.dumps(msg).encode(), publish_time=t_ns)
        w.finish()


def _log_content(path):
    """What the sensors stage gave ScenarioLog for this log, recovered from its messages."""
    with open(path, "rb") as fh:
        r = make_reader(fh)
        meta = next(m for m in r.iter_metadata() if m.name == "scenario")
        att = next(iter(r.iter_attachments()))
    groups, wheels, events = {}, {}, []
    for rec in replay(path):
        topic, d, t_ns = rec["topic"], rec["data"], rec["log_time_ns"]
        if topic.startswith("/sensors/"):
            key = d["sample_rate_hz"]
            g = groups.setdefault(key, {"t0_ns": t_ns, "ids": [], "units": [], "values": {}})
            sid = topic[len("/sensors/"):]
            if sid not in g["values"]:
                g["ids"].append(sid)
                g["units"].append(d["unit"])
                g["values"][sid] = []
            g["values"][sid].extend(np.nan if v is None else v for v in d["values"])
        elif topic.startswith("/wheel_rail/"):
            w = wheels.setdefault(topic[len("/wheel_rail/"):], {"t": [], "Q_N": [], "Y_N": []})
            w["t"].append(t_ns)
            w["Q_N"].append(np.nan if d["Q_N"] is None else d["Q_N"])
            w["Y_N"].append(np.nan if d["Y_N"] is None else d["Y_N"])
        elif topic == "/events":
            events.append((t_ns, d["message"], {2: "INFO", 3: "WARNING"}.get(d["level"], "INFO")))
    # groups in the order of their first block in the log (the order the stage wrote them)
    return {"scenario_id": meta.metadata["scenario_id"], "labels": json.loads(meta.metadata["labels"]),
            "config": json.loads(att.data), "groups": [(k, groups[k]) for k in list(groups)],
            "wheels": wheels, "events": events}


def _write_content(path, c, encoding):
    with ScenarioLog(path, c["scenario_id"], labels=c["labels"], config=c["config"], encoding=encoding) as log:
        for fs, g in c["groups"]:
            x = np.stack([np.asarray(g["values"][s], dtype=np.float32) for s in g["ids"]], axis=1)
            log.add_signals(g["t0_ns"] / 1e9, fs, x, g["ids"], g["units"])
        for name, w in c["wheels"].items():
            log.add_wheel_rail(name, np.asarray(w["t"]) / 1e9, Q_N=np.asarray(w["Q_N"]), Y_N=np.asarray(w["Y_N"]))
        for t_ns, msg, level in c["events"]:
            log.add_event(t_ns / 1e9, msg, level=level)


def from_log(path):
    """Rewrite a sensors-stage log in both encodings: CPU time, size, identity, replay equality."""
    path = Path(path)
    c = _log_content(path)
    n = sum(len(v) for _, g in c["groups"] for v in g["values"].values())
    want = [json.dumps(r, sort_keys=True) for r in replay(path)]
    print(f"{path.name}: {n / 1e6:.3f} M samples in {len(c['groups'])} groups, {len(want)} messages, "
          f"{path.stat().st_size / 1e6:.2f} MB")
    with tempfile.TemporaryDirectory() as d:
        for encoding in ("json", "protobuf"):
            out = Path(d) / f"{encoding}.mcap"
            cpu = []
            for _ in range(3):
                t = time.process_time()
                _write_content(out, c, encoding)
                cpu.append(time.process_time() - t)
            same = [json.dumps(r, sort_keys=True) for r in replay(out)] == want
            ident = out.read_bytes() == path.read_bytes()
            print(f"  {encoding:8s} CPU {min(cpu) * 1e3:7.1f} ms (best of 3)  {out.stat().st_size / 1e6:6.2f} MB  "
                  f"{out.stat().st_size / n:5.2f} bytes/sample  replays to the same records: {same}  "
                  f"byte-identical to the input: {ident}")


def _timed(fn, *args):
    t = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t, out


def throughput(seconds, fs, n_sensors):
    n = seconds * fs * n_sensors
    with tempfile.TemporaryDirectory() as d:
        t_ours, rg = _timed(parquet_ours, Path(d) / "ours", seconds, fs, n_sensors)
        t_raw, _ = _timed(parquet_raw, Path(d) / "raw", seconds, fs, n_sensors, rg)
        print(f"Parquet  {n / 1e6:.1f} M samples, row group {rg} rows:")
        print(f"  SignalWriter      {n / t_ours / 1e6:8.2f} M samples/s")
        print(f"  raw pyarrow       {n / t_raw / 1e6:8.2f} M samples/s   ratio {t_raw / t_ours:.2f} (need >= 0.5)")
        m = seconds * fs * n_sensors
        cpu = time.process_time()
        t_ours, _ = _timed(mcap_ours, Path(d) / "ours.mcap", seconds, fs, n_sensors)
        cpu = time.process_time() - cpu  # both threads (the chunks are compressed on a helper)
        size = (Path(d) / "ours.mcap").stat().st_size
        t_raw, _ = _timed(mcap_raw_protobuf, Path(d) / "raw_pb.mcap", seconds, fs, n_sensors)
        raw_size = (Path(d) / "raw_pb.mcap").stat().st_size
        t_disk, _ = _timed(disk_raw, Path(d) / "raw.f32", seconds, fs, n_sensors)
        ok = "ok" if m / t_ours >= 10e6 and size / m <= 4.5 else "MISSED"
        print(f"MCAP     {m / 1e6:.1f} M samples as protobuf blocks:")
        print(f"  ScenarioLog       {m / t_ours / 1e6:8.2f} M samples/s   {size / m:5.2f} bytes/sample "
              f"(need >= 10 M samples/s, <= 4.5 bytes/sample: {ok}); {m / cpu / 1e6:.1f} M samples per CPU second")
        print(f"  raw mcap+protobuf {m / t_raw / 1e6:8.2f} M samples/s   {raw_size / m:5.2f} bytes/sample   ratio {t_raw / t_ours:.2f} (need >= 0.5)")
        print(f"  raw file (disk)   {m / t_disk / 1e6:8.2f} M samples/s   4.00 bytes/sample   ScenarioLog at {t_disk / t_ours:.2f} of it")
        m_seconds = max(1, seconds // 4)
        m = m_seconds * fs * n_sensors
        t_ours, _ = _timed(mcap_ours, Path(d) / "ours.json.mcap", m_seconds, fs, n_sensors, "json")
        t_raw, _ = _timed(mcap_raw, Path(d) / "raw.mcap", m_seconds, fs, n_sensors)
        size = (Path(d) / "ours.json.mcap").stat().st_size
        print(f"MCAP     {m / 1e6:.1f} M samples as JSON blocks ({size / m:.1f} bytes/sample after zstd):")
        print(f"  ScenarioLog json  {m / t_ours / 1e6:8.2f} M samples/s")
        print(f"  raw mcap+json     {m / t_raw / 1e6:8.2f} M samples/s   ratio {t_raw / t_ours:.2f} (need >= 0.5)")


def _memory_case(kind, seconds, fs, n_sensors):
    tracemalloc.start()
    with tempfile.TemporaryDirectory() as d:
        if kind == "parquet":
            parquet_ours(Path(d), seconds, fs, n_sensors)
        else:
            mcap_ours(Path(d) / "x.mcap", seconds, fs, n_sensors)
    _, peak = tracemalloc.get_traced_memory()
    print(json.dumps({"tracemalloc_peak": peak, "arrow_pool_peak": pa.default_memory_pool().max_memory()}))


def memory(seconds, fs, n_sensors):
    print(f"Peak memory streaming 1 s pieces ({n_sensors} sensors at {fs:g} Hz), fresh process per case:")
    # the shorter Parquet record already spans several row groups (the writer's buffer)
    for kind, base in (("parquet", 10 * seconds), ("mcap", max(1, seconds))):
        for length in (base, 10 * base):
            out = subprocess.run(
                [sys.executable, __file__, "--memory-case", kind, "--seconds", str(length), "--fs", str(fs), "--sensors", str(n_sensors)],
                capture_output=True, text=True, check=True,
            )
            r = json.loads(out.stdout.strip().splitlines()[-1])
            data_mb = length * fs * n_sensors * 4 / 2**20
            print(f"  {kind:8s} {length:5d} s ({data_mb:7.1f} MiB of samples): tracemalloc peak {r['tracemalloc_peak'] / 2**20:7.1f} MiB, arrow pool peak {r['arrow_pool_peak'] / 2**20:7.1f} MiB")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=int, default=20)
    ap.add_argument("--sensors", type=int, default=32)
    ap.add_argument("--fs", type=float, default=2000.0)
    ap.add_argument("--from-log", nargs="+", default=None, metavar="FILE.mcap",
                    help="rewrite sensors-stage logs in both encodings (CPU time, identity) and stop")
    ap.add_argument("--skip-memory", action="store_true", help="throughput only (the memory cases stream 10x longer records)")
    ap.add_argument("--memory-case", choices=("parquet", "mcap"), default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.memory_case:
        _memory_case(a.memory_case, a.seconds, a.fs, a.sensors)
        return
    if a.from_log:
        for f in a.from_log:
            from_log(f)
        return
    throughput(a.seconds, a.fs, a.sensors)
    if not a.skip_memory:
        memory(a.seconds, a.fs, a.sensors)


if __name__ == "__main__":
    main()
