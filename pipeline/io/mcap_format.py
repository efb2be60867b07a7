"""MCAP container primitives: a chunked writer fed batches of messages, and bounded chunk reading.

Record layouts follow the MCAP specification (https://mcap.dev/spec). The writer
produces what ``mcap.writer.Writer`` produces with zstd chunks and every index (chunks
with message indexes, attachment and metadata indexes, statistics, repeated schemas and
channels, summary offsets, footer CRC), with two differences:

* messages are added in batches whose records are assembled by numpy
  (:meth:`ChunkedWriter.add_messages`), about 1 us a message instead of about 7, and a
  closed chunk is compressed on one helper thread while the next one is assembled
  (zstd releases the GIL; the bytes are the same as compressing in line);
* schema and channel records are written in the data section outside the chunks, so a
  damaged chunk never takes a channel definition with it (the specification allows
  both places).

:func:`read_chunk_records` decompresses a chunk in bounded pieces and never beyond its
declared uncompressed size (nor beyond :data:`MAX_CHUNK_BYTES`), so a crafted chunk (a
"zstd bomb") costs at most that much memory.
"""

from __future__ import annotations

import struct
import zlib
from concurrent.futures import ThreadPoolExecutor
from typing import BinaryIO, Mapping, Sequence

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment, AttachmentIndex, Channel, ChunkIndex, DataEnd, Footer, Header, Metadata,
    MetadataIndex, Schema, Statistics, SummaryOffset,
)

from pipeline.io.protobuf_codec import ragged_rows

__all__ = ["MAGIC", "MAX_CHUNK_BYTES", "ChunkedWriter", "ChunkError", "read_chunk_records"]

MAGIC = b"\x89MCAP0\r\n"
#: Largest uncompressed chunk a reader accepts (bytes), and the largest zstd window it
#: allows. The writers here close a chunk after 4 MiB; one message can make it larger (a
#: 10 s block of 100 kHz float64 samples is 8 MB, about 22 MB as JSON), so the bound
#: leaves room for that. Reading a chunk holds at most this much output plus the window.
MAX_CHUNK_BYTES = 32 * 1024 * 1024
_PIECE = 1024 * 1024

# Message record header: opcode, record length, channel id, sequence, log time, publish time.
_MSG_HEADER = np.dtype([("op", "u1"), ("len", "<u8"), ("cid", "<u2"), ("seq", "<u4"),
                        ("log", "<u8"), ("pub", "<u8")])
_INDEX_ENTRY = np.dtype([("log", "<u8"), ("offset", "<u8")])


class ChunkedWriter:
    """Write an MCAP file with zstd chunks and full indexes, messages in numpy batches.

    Parameters
    ----------
    stream : binary file object
        Output, positioned at its start (nothing is closed by the writer).
    chunk_size : int
        Uncompressed bytes after which a chunk is closed (default 4 MiB).
    zstd_level : int
        zstd compression level of the chunks (default 1: float samples compress to
        within 0.1 % of level 3 at twice the speed; scripts/bench_io.py).
    """

    def __init__(self, stream: BinaryIO, *, chunk_size: int = 4 * 1024 * 1024, zstd_level: int = 1):
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be > 0, got {chunk_size!r}")
        self._out = stream
        self._pos = 0
        self._chunk_size = int(chunk_size)
        self._zstd = zstandard.ZstdCompressor(level=int(zstd_level))
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts = np.zeros(1, dtype=np.int64)
        self._pool: ThreadPoolExecutor | None = None
        self._pending = None  # the closed chunk being compressed: (future, index arrays)
        self._n_messages = 0
        self._t_min: int | None = None
        self._t_max = 0
        self._reset_chunk()

    # -- low level -------------------------------------------------------------
    def _write(self, data) -> None:
        self._out.write(data)
        self._pos += len(data)

    def _write_record(self, record) -> tuple[int, int]:
        b = RecordBuilder()
        record.write(b)
        data = b.end()
        start = self._pos
        self._write(data)
        return start, len(data)

    def _reset_chunk(self) -> None:
        self._parts: list = []
        self._chunk_len = 0
        self._idx_cid: list[np.ndarray] = []
        self._idx_log: list[np.ndarray] = []
        self._idx_off: list[np.ndarray] = []

    # -- set-up records ----------------------------------------------------------
    def start(self, profile: str = "", library: str = "") -> None:
        """Write the magic and the Header record."""
        self._write(MAGIC)
        self._write_record(Header(profile=profile, library=library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Write a Schema record; returns its id (1, 2, ...)."""
        s = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=bytes(data))
        self._schemas.append(s)
        self._write_record(s)
        return s.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: Mapping[str, str] | None = None) -> int:
        """Write a Channel record; returns its id (1, 2, ...)."""
        c = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                    schema_id=schema_id, metadata=dict(metadata or {}))
        if c.id > 0xFFFF:
            raise ValueError("an MCAP file holds at most 65535 channels")
        self._channels.append(c)
        self._write_record(c)
        if c.id >= self._counts.size:
            self._counts = np.concatenate([self._counts, np.zeros(max(64, c.id + 1 - self._counts.size), np.int64)])
        return c.id

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str, data: bytes) -> None:
        """Write an Attachment record (indexed in the summary)."""
        rec = Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type, data=bytes(data))
        start, length = self._write_record(rec)
        self._attachment_indexes.append(AttachmentIndex(
            offset=start, length=length, log_time=log_time, create_time=create_time,
            data_size=len(rec.data), name=name, media_type=media_type))

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a Metadata record (indexed in the summary)."""
        start, length = self._write_record(Metadata(name=name, metadata=dict(data)))
        self._metadata_indexes.append(MetadataIndex(offset=start, length=length, name=name))

    # -- messages --------------------------------------------------------------
    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        """Add one message to the current chunk (publish time must equal log time here)."""
        if publish_time != log_time:
            raise ValueError("publish_time must equal log_time in this writer")
        raw = np.frombuffer(bytes(data), np.uint8)
        self.add_messages(np.array([channel_id]), np.array([log_time]), np.array([sequence]),
                          [(raw.reshape(1, -1), None)])

    def add_messages(self, channel_ids, log_times, sequences, parts: Sequence) -> None:
        """Add M messages, in this order, to the current chunk.

        Parameters
        ----------
        channel_ids, log_times, sequences : array-like (M,)
            Channel id, log time (ns; also the publish time) and sequence per message.
        parts : sequence of (uint8 matrix (M, w), lengths (M,) or None)
            The payloads as row parts (see :func:`pipeline.io.protobuf_codec.ragged_rows`).
        """
        cids = np.asarray(channel_ids, dtype=np.int64).reshape(-1)
        logs = np.asarray(log_times, dtype=np.int64).reshape(-1)
        m = cids.size
        if m == 0:
            return
        if logs.size != m or logs.min() < 0:
            raise ValueError("log_times must be one non-negative time per message")
        if cids.min() < 1 or cids.max() > len(self._channels):
            raise ValueError("channel_ids must name registered channels")
        plen = np.zeros(m, dtype=np.int64)
        for mat, lengths in parts:
            plen += mat.shape[1] if lengths is None else np.asarray(lengths, dtype=np.int64)
        hdr = np.empty(m, _MSG_HEADER)
        hdr["op"] = Opcode.MESSAGE
        hdr["len"] = 22 + plen
        hdr["cid"] = cids
        hdr["seq"] = np.asarray(sequences, dtype=np.int64)
        hdr["log"] = logs
        hdr["pub"] = logs
        flat, rows = ragged_rows([(hdr.view(np.uint8).reshape(m, _MSG_HEADER.itemsize), None), *parts])
        starts = np.empty(m, dtype=np.int64)
        starts[0] = 0
        np.cumsum(rows[:-1], out=starts[1:])
        self._idx_cid.append(cids)
        self._idx_log.append(logs)
        self._idx_off.append(starts + self._chunk_len)
        self._parts.append(flat)
        self._chunk_len += flat.size
        self._counts += np.bincount(cids, minlength=self._counts.size)
        self._n_messages += m
        lo, hi = int(logs.min()), int(logs.max())
        self._t_min = lo if self._t_min is None else min(self._t_min, lo)
        self._t_max = max(self._t_max, hi)
        if self._chunk_len >= self._chunk_size:
            self._finish_chunk()

    def _compress(self, data: bytes) -> tuple[bytes, int]:
        return self._zstd.compress(data), zlib.crc32(data)

    def _finish_chunk(self) -> None:
        """Close the current chunk: hand it to the compression thread, write the one before."""
        if not self._parts:
            return
        data = b"".join(memoryview(p) for p in self._parts)
        index = (np.concatenate(self._idx_cid), np.concatenate(self._idx_log), np.concatenate(self._idx_off))
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mcap-zstd")
        future = self._pool.submit(self._compress, data)
        self._write_pending()
        self._pending = (future, len(data), index)
        self._reset_chunk()

    def _write_pending(self) -> None:
        """Write the compressed chunk waiting in the thread, its message indexes and chunk index."""
        if self._pending is None:
            return
        future, usize, (cids, logs, offs) = self._pending
        self._pending = None
        comp, crc = future.result()
        t0, t1 = int(logs.min()), int(logs.max())
        head = struct.pack("<QQQI", t0, t1, usize, crc) + struct.pack("<I", 4) + b"zstd"
        head += struct.pack("<Q", len(comp))
        chunk_start = self._pos
        self._write(struct.pack("<BQ", Opcode.CHUNK, len(head) + len(comp)) + head)
        self._write(comp)
        chunk_length = self._pos - chunk_start
        order = np.lexsort((logs, cids))
        cids, logs, offs = cids[order], logs[order], offs[order]
        bounds = np.flatnonzero(np.diff(cids)) + 1
        index_offsets: dict[int, int] = {}
        index_start = self._pos
        pieces = []
        pos = index_start
        for a, b in zip(np.concatenate([[0], bounds]), np.concatenate([bounds, [cids.size]])):
            entries = np.empty(b - a, _INDEX_ENTRY)
            entries["log"] = logs[a:b]
            entries["offset"] = offs[a:b]
            body = entries.tobytes()
            rec = struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + len(body), int(cids[a]), len(body)) + body
            index_offsets[int(cids[a])] = pos
            pieces.append(rec)
            pos += len(rec)
        self._write(b"".join(pieces))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=t0, message_end_time=t1, chunk_start_offset=chunk_start,
            chunk_length=chunk_length, message_index_offsets=index_offsets,
            message_index_length=self._pos - index_start, compression="zstd",
            compressed_size=len(comp), uncompressed_size=usize))

    def abandon(self) -> None:
        """Stop the compression thread without writing anything more (an aborted file)."""
        self._pending = None
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    # -- closing ---------------------------------------------------------------
    def finish(self) -> None:
        """Close the last chunk; write DataEnd, the summary, the footer and the magic."""
        self._finish_chunk()
        self._write_pending()
        self.abandon()
        # no data section CRC (0, as mcap's writer by default): the chunks carry their own
        self._write_record(DataEnd(data_section_crc=0))
        summary_start = self._pos
        b = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode, records):
            start = b.count
            for r in records:
                r.write(b)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=b.count - start))

        counts = {c.id: int(self._counts[c.id]) for c in self._channels if self._counts[c.id]}
        stats = Statistics(
            message_count=self._n_messages, schema_count=len(self._schemas), channel_count=len(self._channels),
            attachment_count=len(self._attachment_indexes), metadata_count=len(self._metadata_indexes),
            chunk_count=len(self._chunk_indexes), message_start_time=self._t_min or 0,
            message_end_time=self._t_max, channel_message_counts=counts)
        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        group(Opcode.STATISTICS, [stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + b.count
        for o in offsets:
            o.write(b)
        summary = b.end()
        footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._write(summary)
        fb = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(fb)
        self._write(fb.end())
        self._write(MAGIC)


# -- reading ---------------------------------------------------------------------
class ChunkError(Exception):
    """A chunk's records cannot be recovered (reason in the message)."""


class _Range:
    """File-like view of ``length`` bytes of ``fh`` from ``offset`` (reads in place)."""

    def __init__(self, fh: BinaryIO, offset: int, length: int):
        self._fh, self._pos, self._end = fh, offset, offset + length

    def read(self, n: int = -1) -> bytes:
        n = self._end - self._pos if n is None or n < 0 else min(n, self._end - self._pos)
        if n <= 0:
            return b""
        self._fh.seek(self._pos)
        data = self._fh.read(n)
        self._pos += len(data)
        return data


def read_chunk_records(fh: BinaryIO, data_offset: int, data_length: int, compression: str,
                       uncompressed_size: int, uncompressed_crc: int | None, *, cut: bool = False) -> bytearray:
    """The uncompressed records of a chunk, read from ``fh`` in bounded pieces.

    Parameters
    ----------
    fh : binary file
    data_offset, data_length : int
        Where the chunk's (compressed) records are in the file.
    compression : str
        "zstd", "lz4" or "" (none).
    uncompressed_size : int
        Declared size; more output than this is an error, and so is a declaration above
        :data:`MAX_CHUNK_BYTES`.
    uncompressed_crc : int or None
        Declared CRC-32 (0 or None: not checked).
    cut : bool
        The chunk runs past the end of the file: return the prefix that decodes (its
        last record may be incomplete) instead of raising at the end of the data.

    Raises
    ------
    ChunkError
        Oversized declaration, unknown compression, data that does not decompress, output
        beyond the declared size, a size or CRC mismatch (complete chunks only).
    """
    if uncompressed_size > MAX_CHUNK_BYTES:
        raise ChunkError(f"chunk declares {uncompressed_size} uncompressed bytes, more than the "
                         f"{MAX_CHUNK_BYTES} accepted")
    src = _Range(fh, data_offset, data_length)
    out = bytearray()
    limit = uncompressed_size
    try:
        if compression == "":
            if data_length > limit:
                raise ChunkError(f"chunk holds {data_length} bytes, more than its declared {limit}")
            out += src.read(data_length)
        elif compression == "zstd":
            dctx = zstandard.ZstdDecompressor(max_window_size=MAX_CHUNK_BYTES)
            with dctx.stream_reader(src, read_size=_PIECE, read_across_frames=True) as r:
                while True:
                    piece = r.read(min(_PIECE, limit + 1 - len(out)))
                    if not piece:
                        break
                    out += piece
                    if len(out) > limit:
                        raise ChunkError(f"chunk decompresses past its declared {limit} bytes")
        elif compression == "lz4":
            import lz4.frame  # optional, as in the mcap package

            d = lz4.frame.LZ4FrameDecompressor()
            while not d.eof:
                data = src.read(_PIECE) if d.needs_input else b""
                if d.needs_input and not data:
                    break
                out += d.decompress(data, max_length=limit + 1 - len(out))
                if len(out) > limit:
                    raise ChunkError(f"chunk decompresses past its declared {limit} bytes")
        else:
            raise ChunkError(f"chunk has unknown compression {compression[:32]!r}")
    except ChunkError:
        raise
    except Exception as exc:  # zstd/lz4 errors: corrupt or cut data
        if not cut:
            raise ChunkError(f"chunk does not decompress ({type(exc).__name__}: {exc})") from None
        return out
    if cut:
        return out
    if len(out) != uncompressed_size:
        raise ChunkError(f"chunk decompresses to {len(out)} bytes, not its declared {uncompressed_size}")
    if uncompressed_crc and zlib.crc32(out) != uncompressed_crc:
        raise ChunkError("chunk CRC mismatch")
    return out
