"""MCAP scenario log writer (one ``logs/<scenario>.mcap`` per scenario).

Two message encodings, both decoded by the Foxglove app without plug-ins:

``encoding="protobuf"`` (default)
    protobuf messages with their schemas embedded as FileDescriptorSets
    (:mod:`pipeline.io.protobuf_codec`: ``snc.SensorBlock`` with the samples as a packed
    float array, ``snc.PreviewSample``, ``snc.WheelRailForces_<names>``, and foxglove-sdk's
    official ``foxglove.Log``); timestamps are ``google.protobuf.Timestamp``. Written by
    :class:`pipeline.io.mcap_format.ChunkedWriter`, which assembles the records of many
    messages at once (scripts/bench_io.py: above 10 M samples/s, under 4.5 bytes a sample).
``encoding="json"``
    JSON messages on channels with a JSON schema (for reading logs with jq), written by
    the ``mcap`` package's writer exactly as before the protobuf encoding existed.

The topics, field names and values are the same in both; a replay
(:func:`pipeline.io.replay.replay`) of either gives the same records. Topics:

``/sensors/<sensor_id>``
    blocks ``{"timestamp": {"sec", "nsec"}, "sample_rate_hz", "unit", "values": [...]}``;
    ``timestamp`` and the message log time are the time of the block's first
    sample; a missing sample (NaN, dropout) is JSON ``null`` (a NaN float in protobuf).
``/preview/<sensor_id>``
    one decimated sample per message ``{"timestamp", "value"}`` (every k-th
    sample, k = round(fs / preview_rate_hz); a picture for Foxglove's Plot panel,
    not an anti-aliased signal: use the blocks for analysis).
``/wheel_rail/<wheel>``
    one message per time step ``{"timestamp", <force>_N: ...}``.
``/events``
    ``foxglove.Log`` messages (axle passing, fault onset, ...).

Plus a metadata record ``scenario`` (scenario id, labels as JSON) and the
resolved config as an attachment, both written first so that a truncated file
keeps them. Chunks are zstd-compressed; message, chunk, attachment and metadata
indexes, statistics and summary offsets are written on close. The file is
written under a temporary name and renamed into place on close
(:mod:`pipeline.io.atomic`).

Log time: ``log_time_ns = start_time_ns + round(t_s * 1e9)`` for simulation time
``t_s``, and the messages' ``timestamp`` is the same instant. ``start_time_ns`` (ns since
the Unix epoch) defaults to 0 here; the sensors stage passes the config's recording start
``sensors.record_start_utc`` (fixed by default, 2025-01-01T00:00:00Z, so a config gives
the same bytes), so Foxglove shows a real date and ``time_s`` of the Parquet tables is
``(log_time_ns - start_time_ns) / 1e9``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, BinaryIO, Mapping, Sequence

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from pipeline.io import protobuf_codec as pb
from pipeline.io.atomic import atomic_path
from pipeline.io.mcap_format import ChunkedWriter

__all__ = [
    "ScenarioLog",
    "read_summary",
    "LOG_LEVELS",
    "SENSOR_BLOCK_SCHEMA",
    "PREVIEW_SCHEMA",
    "FOXGLOVE_LOG_SCHEMA",
    "MCAP_ENCODINGS",
]

#: Message encodings of :class:`ScenarioLog`: the fast binary one first (the default).
MCAP_ENCODINGS = ("protobuf", "json")
# Bytes of samples assembled per batch of /sensors messages (bounds the batch's memory).
_SLAB_BYTES = 1 << 20

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}
SENSOR_BLOCK_SCHEMA = {
    "title": "snc.SensorBlock",
    "description": "Consecutive samples of one sensor; timestamp of the first sample",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "sample_rate_hz": {"type": "number"},
        "unit": {"type": "string"},
        "values": {"type": "array", "items": {"type": ["number", "null"]}},
    },
    "required": ["timestamp", "sample_rate_hz", "unit", "values"],
}
PREVIEW_SCHEMA = {
    "title": "snc.PreviewSample",
    "description": "One decimated sample of a sensor, for plotting",
    "type": "object",
    "properties": {"timestamp": _TIME, "value": {"type": ["number", "null"]}},
    "required": ["timestamp", "value"],
}
# foxglove.Log, as published in foxglove-sdk schemas/jsonschema/Log.json (core fields).
FOXGLOVE_LOG_SCHEMA = {
    "title": "foxglove.Log",
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": dict(_TIME, description="Timestamp of log message"),
        "level": {
            "title": "foxglove.LogLevel",
            "description": "Log level",
            "oneOf": [
                {"title": t, "const": i}
                for i, t in enumerate(["UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"])
            ],
        },
        "message": {"type": "string", "description": "Log message"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string", "description": "Filename"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
    },
    "required": ["timestamp", "level", "message", "name", "file", "line"],
}
LOG_LEVELS = {"UNKNOWN": 0, "DEBUG": 1, "INFO": 2, "WARNING": 3, "ERROR": 4, "FATAL": 5}
_NAME_RE = re.compile(r"^[A-Za-z0-9_.\-]+$")


def _check_name(arg: str, value: Any) -> str:
    if not isinstance(value, str) or not _NAME_RE.match(value):
        raise ValueError(f"{arg} must match [A-Za-z0-9_.-]+, got {value!r}")
    return value


def _times_ns(start_time_ns: int, t_s: np.ndarray) -> np.ndarray:
    t_ns = start_time_ns + np.rint(np.asarray(t_s, dtype=np.float64) * 1e9).astype(np.int64)
    if t_ns.size and t_ns.min() < 0:
        raise ValueError(f"times must give log times >= 0 ns, got min {int(t_ns.min())}")
    return t_ns


def _stamp(t_ns: int) -> str:
    return '{"sec":%d,"nsec":%d}' % divmod(int(t_ns), 1_000_000_000)


def _json_values(values: np.ndarray) -> str:
    """JSON array of floats, exact (repr) for float32 and float64; NaN -> null."""
    text = json.dumps(values.tolist())
    return text.replace("NaN", "null") if np.isnan(values).any() else text


class ScenarioLog:
    """Write one scenario's MCAP log.

    Parameters
    ----------
    path : str or Path
        Destination ``.mcap`` file (written atomically on :meth:`close`).
    scenario_id : str
        Scenario id, stored in the ``scenario`` metadata record.
    labels : sequence of mapping, optional
        Fault labels (JSON-serialisable), stored in the metadata record.
    config : mapping or str or bytes, optional
        Resolved config, attached as ``config_name`` (mappings as JSON).
    config_name : str
        Attachment name; its media type follows the suffix (.json, .toml).
    start_time_ns : int
        Log time of simulation time 0, ns since the Unix epoch (the recording start).
    chunk_size_bytes : int
        Uncompressed chunk size before zstd compression (default 4 MiB).
    block_s : float
        Duration of one ``/sensors`` block message (default 0.1 s).
    preview_rate_hz : float
        Rate of the ``/preview`` samples (default 50 Hz); 0 disables previews.
    encoding : {"protobuf", "json"}
        Message encoding (default "protobuf", see the module docstring).
    """

    def __init__(
        self,
        path: str | Path,
        scenario_id: str,
        *,
        labels: Sequence[Mapping[str, Any]] = (),
        config: Mapping[str, Any] | str | bytes | None = None,
        config_name: str = "config.json",
        start_time_ns: int = 0,
        chunk_size_bytes: int = 4 * 1024 * 1024,
        block_s: float = 0.1,
        preview_rate_hz: float = 50.0,
        encoding: str = "protobuf",
    ):
        if encoding not in MCAP_ENCODINGS:
            raise ValueError(f"encoding must be one of {MCAP_ENCODINGS}, got {encoding!r}")
        self.encoding = encoding
        self.scenario_id = _check_name("scenario_id", scenario_id)
        if not (block_s > 0 and np.isfinite(block_s)):
            raise ValueError(f"block_s must be finite and > 0, got {block_s!r}")
        if not (preview_rate_hz >= 0 and np.isfinite(preview_rate_hz)):
            raise ValueError(f"preview_rate_hz must be finite and >= 0, got {preview_rate_hz!r}")
        if int(start_time_ns) < 0:
            raise ValueError(f"start_time_ns must be >= 0, got {start_time_ns!r}")
        self.path = Path(path)
        self._chunk_size = int(chunk_size_bytes)
        self.start_time_ns = int(start_time_ns)
        self.block_s = float(block_s)
        self.preview_rate_hz = float(preview_rate_hz)
        self._atomic = atomic_path(self.path)
        tmp = self._atomic.__enter__()
        self._fh: BinaryIO = open(tmp, "wb", buffering=1024 * 1024)
        if encoding == "json":
            self._w = Writer(
                self._fh,
                chunk_size=int(chunk_size_bytes),
                compression=CompressionType.ZSTD,
                index_types=IndexType.ALL,
            )
        else:
            self._w = ChunkedWriter(self._fh, chunk_size=int(chunk_size_bytes))
        self._w.start(profile="", library="snc-pipeline")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self._closed = False
        self.add_metadata(
            "scenario",
            {"scenario_id": scenario_id, "labels": json.dumps(list(labels), sort_keys=True)},
        )
        if config is not None:
            self._attach_config(config, config_name)

    # -- set-up --------------------------------------------------------------
    def _attach_config(self, config, name: str) -> None:
        if isinstance(config, Mapping):
            data = json.dumps(dict(config), sort_keys=True, indent=1).encode()
        elif isinstance(config, str):
            data = config.encode()
        elif isinstance(config, (bytes, bytearray)):
            data = bytes(config)
        else:
            raise ValueError(f"config must be a mapping, str or bytes, got {type(config).__name__}")
        media = {".json": "application/json", ".toml": "application/toml"}.get(
            Path(name).suffix, "text/plain"
        )
        self._w.add_attachment(create_time=0, log_time=self.start_time_ns, name=name, media_type=media, data=data)

    def _channel(self, topic: str, schema_name: str, schema: Mapping[str, Any]) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(schema_name)
            if sid is None:
                sid = self._w.register_schema(schema_name, "jsonschema", json.dumps(schema).encode())
                self._schemas[schema_name] = sid
            cid = self._w.register_channel(topic, "json", sid)
            self._channels[topic] = cid
            self._seq[cid] = 0
        return cid

    def _pb_channel(self, topic: str, schema: tuple[str, bytes]) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            name, data = schema
            sid = self._schemas.get(name)
            if sid is None:
                sid = self._w.register_schema(name, "protobuf", data)
                self._schemas[name] = sid
            cid = self._w.register_channel(topic, "protobuf", sid)
            self._channels[topic] = cid
            self._seq[cid] = 0
        return cid

    def _sequences(self, cids: np.ndarray, repeats: int) -> np.ndarray:
        """Sequence numbers of ``repeats`` rounds of messages on ``cids`` (round-major)."""
        base = np.array([self._seq[c] for c in cids.tolist()], dtype=np.int64)
        for c in cids.tolist():
            self._seq[c] += repeats
        return (base[None, :] + np.arange(repeats, dtype=np.int64)[:, None]).reshape(-1)

    def _add(self, cid: int, t_ns: int, payload: str) -> None:
        seq = self._seq[cid]
        self._seq[cid] = seq + 1
        self._w.add_message(cid, log_time=int(t_ns), data=payload.encode(), publish_time=int(t_ns), sequence=seq)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Add a metadata record (string keys and values)."""
        self._check_open()
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
            raise ValueError("metadata data must map str to str")
        self._w.add_metadata(name, dict(data))

    # -- messages ------------------------------------------------------------
    def add_signals(
        self,
        t0_s: float,
        sample_rate_hz: float,
        values: np.ndarray,
        sensor_ids: Sequence[str],
        units: Sequence[str] | str,
        *,
        preview: bool = True,
    ) -> None:
        """Write consecutive samples of several sensors as blocks, in time order.

        Parameters
        ----------
        t0_s : float
            Simulation time of row 0.
        sample_rate_hz : float
            Sample rate (> 0).
        values : ndarray (n_samples, n_sensors), float32 or float64
            Samples; NaN marks a missing sample. Call again with the next rows
            (and the next ``t0_s``) to stream a long record.
        sensor_ids : sequence of str
            One id per column; topics ``/sensors/<id>`` and ``/preview/<id>``.
        units : str or sequence of str
            Unit per sensor ("1" for strain).
        preview : bool
            Also write the decimated ``/preview`` samples.
        """
        self._check_open()
        values = np.asarray(values)
        if values.ndim != 2 or values.shape[1] != len(sensor_ids):
            raise ValueError(f"values must have shape (n, {len(sensor_ids)}), got {values.shape}")
        if values.dtype not in (np.float32, np.float64):
            raise ValueError(f"values must be float32 or float64, got {values.dtype}")
        if np.isinf(values).any():
            raise ValueError("values must be finite or NaN (JSON has no infinity)")
        if not (sample_rate_hz > 0 and np.isfinite(sample_rate_hz)):
            raise ValueError(f"sample_rate_hz must be finite and > 0, got {sample_rate_hz!r}")
        units = [units] * len(sensor_ids) if isinstance(units, str) else list(units)
        if len(units) != len(sensor_ids):
            raise ValueError(f"units must have {len(sensor_ids)} entries, got {len(units)}")
        fs = float(sample_rate_hz)
        n = values.shape[0]
        cols = np.ascontiguousarray(values.T)
        t_ns = _times_ns(self.start_time_ns, t0_s + np.arange(n) / fs)
        block = max(1, int(round(self.block_s * fs)))
        starts = np.arange(0, n, block)
        if self.encoding == "protobuf":
            self._pb_signals(t0_s, fs, cols, t_ns, block, sensor_ids, units, preview)
            return
        cids = [self._channel(f"/sensors/{_check_name('sensor id', s)}", "snc.SensorBlock", SENSOR_BLOCK_SCHEMA) for s in sensor_ids]
        heads = [',"sample_rate_hz":%r,"unit":%s,"values":' % (fs, json.dumps(u)) for u in units]
        if preview and self.preview_rate_hz > 0:
            k = max(1, int(round(fs / self.preview_rate_hz)))
            i0 = int(round(t0_s * fs))
            pick = np.nonzero((i0 + np.arange(n)) % k == 0)[0]
            pids = [self._channel(f"/preview/{s}", "snc.PreviewSample", PREVIEW_SCHEMA) for s in sensor_ids]
        else:
            pick = np.empty(0, dtype=np.int64)
        for a in starts:
            b = min(a + block, n)
            stamp = _stamp(t_ns[a])
            for j, cid in enumerate(cids):
                self._add(cid, t_ns[a], '{"timestamp":' + stamp + heads[j] + _json_values(cols[j, a:b]) + "}")
            for i in pick[(pick >= a) & (pick < b)]:
                stamp_i = _stamp(t_ns[i])
                for j, pid in enumerate(pids):
                    v = cols[j, i]
                    self._add(pid, t_ns[i], '{"timestamp":%s,"value":%s}' % (stamp_i, "null" if v != v else repr(float(v))))

    def _pb_signals(self, t0_s, fs, cols, t_ns, block, sensor_ids, units, preview) -> None:
        """The protobuf /sensors and /preview messages of :meth:`add_signals`, in batches.

        A batch is K whole blocks of every sensor followed by the previews in their time
        span, so messages of equal log time come in the order of the JSON writer (blocks,
        then previews, each in sensor order).
        """
        n_ch, n = cols.shape
        cids = np.array([self._pb_channel(f"/sensors/{_check_name('sensor id', s)}", pb.sensor_block_schema(cols.dtype))
                         for s in sensor_ids], dtype=np.int64)
        unit_parts = pb.bytes_rows(3, [u.encode() for u in units])
        fs_parts = pb.double_rows(2, np.array([fs]))
        pick = None
        if preview and self.preview_rate_hz > 0:
            k = max(1, int(round(fs / self.preview_rate_hz)))
            i0 = int(round(t0_s * fs))
            pick = np.nonzero((i0 + np.arange(n)) % k == 0)[0]
            pids = np.array([self._pb_channel(f"/preview/{s}", pb.preview_schema()) for s in sensor_ids], dtype=np.int64)
        itemsize = cols.dtype.itemsize
        per_slab = max(1, min(_SLAB_BYTES, self._chunk_size) // max(1, n_ch * block * itemsize))
        a = 0
        while a < n:
            nb = min(block, n - a)
            n_blocks = 1 if nb < block else min(per_slab, (n - a) // block)
            b = a + n_blocks * nb
            heads = t_ns[a:b:nb]
            rows = n_blocks * n_ch
            raw = cols[:, a:b].reshape(n_ch, n_blocks, nb).transpose(1, 0, 2).reshape(rows, nb)
            raw = np.ascontiguousarray(raw, dtype=cols.dtype.newbyteorder("<")).view(np.uint8)
            parts = [(np.repeat(m, n_ch, axis=0), None if ln is None else np.repeat(ln, n_ch))
                     for m, ln in pb.timestamp_rows(1, heads)]
            parts += [(np.broadcast_to(m[:1], (rows, m.shape[1])), None if ln is None else np.broadcast_to(ln[:1], (rows,)))
                      for m, ln in fs_parts]
            parts += [(np.tile(m, (n_blocks, 1)), None if ln is None else np.tile(ln, n_blocks)) for m, ln in unit_parts]
            parts += pb.packed_rows(4, raw)
            self._w.add_messages(np.tile(cids, n_blocks), np.repeat(heads, n_ch), self._sequences(cids, n_blocks), parts)
            if pick is not None:
                p = pick[(pick >= a) & (pick < b)]
                if p.size:
                    parts = [(np.repeat(m, n_ch, axis=0), None if ln is None else np.repeat(ln, n_ch))
                             for m, ln in pb.timestamp_rows(1, t_ns[p])]
                    parts += pb.double_rows(2, cols[:, p].T.astype(np.float64))
                    self._w.add_messages(np.tile(pids, p.size), np.repeat(t_ns[p], n_ch), self._sequences(pids, p.size), parts)
            a = b

    def add_wheel_rail(self, wheel: str, time_s: np.ndarray, **forces_N: np.ndarray) -> None:
        """Write wheel-rail contact forces, one message per time step.

        Parameters
        ----------
        wheel : str
            Wheel id (topic ``/wheel_rail/<wheel>``).
        time_s : ndarray (n,)
            Simulation times.
        **forces_N : ndarray (n,)
            Named force histories, names ending in ``_N`` (e.g. ``Q_N``, ``Y_N``).
        """
        self._check_open()
        time_s = np.asarray(time_s, dtype=np.float64)
        if time_s.ndim != 1:
            raise ValueError(f"time_s must be 1-D, got shape {time_s.shape}")
        if not forces_N:
            raise ValueError("forces_N must name at least one force history")
        names = sorted(forces_N)
        for name in names:
            if not name.endswith("_N"):
                raise ValueError(f"force names must end in '_N', got {name!r}")
        data = np.stack([np.asarray(forces_N[k], dtype=np.float64) for k in names], axis=1)
        if data.shape[0] != time_s.size:
            raise ValueError(f"force histories must have {time_s.size} samples, got {data.shape[0]}")
        if self.encoding == "protobuf":
            cid = self._pb_channel(f"/wheel_rail/{_check_name('wheel', wheel)}", pb.wheel_rail_schema(tuple(names)))
            t_ns = _times_ns(self.start_time_ns, time_s)
            step = 65536
            for a in range(0, t_ns.size, step):
                b = min(a + step, t_ns.size)
                parts = pb.timestamp_rows(1, t_ns[a:b])
                for k in range(len(names)):
                    parts += pb.double_rows(k + 2, data[a:b, k])
                self._w.add_messages(np.full(b - a, cid), t_ns[a:b], self._sequences(np.array([cid]), b - a), parts)
            return
        schema = {
            "title": "snc.WheelRailForces",
            "type": "object",
            "properties": dict({"timestamp": _TIME}, **{k: {"type": ["number", "null"]} for k in names}),
        }
        cid = self._channel(f"/wheel_rail/{_check_name('wheel', wheel)}", f"snc.WheelRailForces.{'.'.join(names)}", schema)
        t_ns = _times_ns(self.start_time_ns, time_s)
        keys = [json.dumps(k) for k in names]
        for i, row in enumerate(data.tolist()):
            body = ",".join("%s:%s" % (k, "null" if v != v else repr(v)) for k, v in zip(keys, row))
            self._add(cid, t_ns[i], '{"timestamp":%s,%s}' % (_stamp(t_ns[i]), body))

    def add_event(self, time_s: float, message: str, *, level: str = "INFO", name: str = "snc", file: str = "", line: int = 0) -> None:
        """Write a ``foxglove.Log`` message on ``/events`` (level: DEBUG..FATAL)."""
        self._check_open()
        if level not in LOG_LEVELS:
            raise ValueError(f"level must be one of {sorted(LOG_LEVELS)}, got {level!r}")
        t_ns = int(_times_ns(self.start_time_ns, np.array([time_s]))[0])
        if self.encoding == "protobuf":
            cid = self._pb_channel("/events", pb.log_schema())
            seq = self._seq[cid]
            self._seq[cid] = seq + 1
            data = pb.encode_log(t_ns, LOG_LEVELS[level], str(message), name, file, int(line))
            self._w.add_message(cid, log_time=t_ns, data=data, publish_time=t_ns, sequence=seq)
            return
        cid = self._channel("/events", "foxglove.Log", FOXGLOVE_LOG_SCHEMA)
        msg = {"level": LOG_LEVELS[level], "message": str(message), "name": name, "file": file, "line": int(line)}
        self._add(cid, t_ns, '{"timestamp":%s,%s' % (_stamp(t_ns), json.dumps(msg)[1:]))

    # -- closing -------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"ScenarioLog {str(self.path)!r} is closed")

    def close(self) -> Path:
        """Write indexes and summary, close, and rename the file into place."""
        if not self._closed:
            self._closed = True
            self._w.finish()
            self._fh.close()
            self._atomic.__exit__(None, None, None)
        return self.path

    def abort(self) -> None:
        """Discard the log being written (the final path is not touched)."""
        if not self._closed:
            self._closed = True
            if isinstance(self._w, ChunkedWriter):
                self._w.abandon()
            self._fh.close()
            try:
                self._atomic.__exit__(RuntimeError, RuntimeError("aborted"), None)
            except RuntimeError:
                pass

    def __enter__(self) -> "ScenarioLog":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def read_summary(path: str | Path) -> dict[str, Any]:
    """Summary statistics of an MCAP file from its summary section.

    Returns
    -------
    dict
        ``message_count``, ``message_start_time_ns``, ``message_end_time_ns``,
        ``chunk_count``, ``attachment_count``, ``metadata_count`` and
        ``channel_message_counts`` (topic -> count).
    """
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    if summary is None or summary.statistics is None:
        raise ValueError(f"path has no summary statistics: {str(path)!r}")
    st = summary.statistics
    return {
        "message_count": st.message_count,
        "message_start_time_ns": st.message_start_time,
        "message_end_time_ns": st.message_end_time,
        "chunk_count": st.chunk_count,
        "attachment_count": st.attachment_count,
        "metadata_count": st.metadata_count,
        "channel_message_counts": {summary.channels[c].topic: n for c, n in st.channel_message_counts.items()},
    }
