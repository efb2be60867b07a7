"""Authenticated cache entries: no code runs from a data file the runner did not write.

A cache entry's in-memory value is a pickle (``value.pkl``), and unpickling runs code
named in the file. So the runner only unpickles a value it wrote itself on this machine
as this user:

* ``entry.json`` of every entry carries the SHA-256 and size of its ``value.pkl``;
* ``entry.hmac`` holds HMAC-SHA256 (RFC 2104) of the stage name, the entry's hash and
  the bytes of ``entry.json``, under a key that lives outside every run directory
  (:func:`key_path`: ``$SNC_CACHE_KEY_FILE``, else ``$XDG_CONFIG_HOME/snc/cache.key``,
  else ``~/.config/snc/cache.key``; 32 random bytes, created mode 0600 on first use).

:func:`read_entry` checks the tag (in constant time) *before* it parses the entry, and
:func:`load_value` checks the value's SHA-256 against the authenticated entry *before*
it unpickles the bytes it has read (the same bytes: no window for a swap). A missing,
wrong or foreign tag makes the entry absent: the runner recomputes it. A run directory
copied from someone else therefore never runs their code; it is recomputed here.
Processes of one user on one machine (a sweep's local workers) read the same key file.
"""

from __future__ import annotations

import functools
import hashlib
import hmac
import json
import os
import pickle
import secrets
import stat
from pathlib import Path
from typing import Any

from pipeline.runner import memo
from pipeline.runner.rundir import RunRefusedError

__all__ = ["KEY_ENV", "CacheKeyError", "TamperedValueError", "key_path", "cache_key",
           "entry_tag", "write_entry", "read_entry", "load_value", "ENTRY_FILE", "TAG_FILE",
           "VALUE_FILE"]

#: Environment variable naming the key file (tests, a cluster's shared key).
KEY_ENV = "SNC_CACHE_KEY_FILE"
ENTRY_FILE, TAG_FILE, VALUE_FILE = "entry.json", "entry.hmac", "value.pkl"
#: Key length in bytes (HMAC-SHA256's block is 64 bytes; 32 random bytes is its strength).
KEY_BYTES = 32
#: Domain separation: a tag of this scheme can never be mistaken for any other HMAC.
_DOMAIN = b"snc-pipeline cache entry v1\0"


class CacheKeyError(RunRefusedError):
    """The cache key file cannot be created or is unsafe to use (exit status 2)."""


class TamperedValueError(ValueError):
    """A cached value's bytes differ from the digest its authenticated entry records."""


def key_path() -> Path:
    """Where this user's cache key lives: ``$SNC_CACHE_KEY_FILE``, else
    ``$XDG_CONFIG_HOME/snc/cache.key`` (when set to an absolute path, per the XDG Base
    Directory specification), else ``~/.config/snc/cache.key``."""
    explicit = os.environ.get(KEY_ENV)
    if explicit:
        return Path(explicit).expanduser()
    xdg = os.environ.get("XDG_CONFIG_HOME")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".config"
    return base / "snc" / "cache.key"


def _create(path: Path) -> None:
    """Write a new random key at ``path`` (0600) unless one appears there first."""
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(8)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(secrets.token_hex(KEY_BYTES) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        try:
            os.link(tmp, path)  # fails if another process created the key meanwhile
        except FileExistsError:
            pass
    finally:
        tmp.unlink(missing_ok=True)


@functools.lru_cache(maxsize=8)
def _read(path: str, stamp: tuple) -> bytes:
    text = Path(path).read_text(encoding="ascii").strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) < KEY_BYTES:
        raise CacheKeyError(f"cache key {path}: not a key ({KEY_BYTES * 2} or more hex "
                            f"digits); delete it to have a new one made")
    return key


def cache_key() -> bytes:
    """This user's cache key (:func:`key_path`), created on first use.

    Refused (:class:`CacheKeyError`) when it cannot be created, is not a regular file
    owned by this user, or is readable or writable by others (mode & 0o077).
    """
    path = key_path()
    try:
        if not path.exists():
            _create(path)
        st = os.stat(path)
    except OSError as err:
        raise CacheKeyError(f"cache key {path}: cannot create or read it "
                            f"({err.strerror}); set {KEY_ENV} to a private file") from None
    if not stat.S_ISREG(st.st_mode):
        raise CacheKeyError(f"cache key {path}: not a regular file")
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        raise CacheKeyError(f"cache key {path}: owned by another user (uid {st.st_uid})")
    if st.st_mode & 0o077:
        raise CacheKeyError(f"cache key {path}: other users may read or change it "
                            f"(mode {stat.S_IMODE(st.st_mode):04o}); chmod 600 it")
    try:
        return _read(str(path), (st.st_ino, st.st_size, st.st_mtime_ns))
    except (OSError, UnicodeDecodeError) as err:
        raise CacheKeyError(f"cache key {path}: cannot read it ({err})") from None


def entry_tag(stage: str, entry_hash: str, entry_bytes: bytes, key: bytes | None = None) -> str:
    """HMAC-SHA256 (hex) of a cache entry: the stage name, its hash and ``entry.json``'s
    bytes, under ``key`` (default :func:`cache_key`)."""
    mac = hmac.new(cache_key() if key is None else key, digestmod=hashlib.sha256)
    mac.update(_DOMAIN)
    mac.update(f"{stage}\0{entry_hash}\0".encode())
    mac.update(entry_bytes)
    return mac.hexdigest()


def write_entry(folder: Path, stage: str, entry_hash: str, entry: dict, value: Any) -> dict:
    """Write ``value.pkl``, ``entry.json`` (``entry`` plus the value's SHA-256 and size)
    and ``entry.hmac`` into the (temporary) entry ``folder``; returns the entry."""
    data = pickle.dumps(value, protocol=5)
    (folder / VALUE_FILE).write_bytes(data)
    entry = {**entry, "stage": stage, "hash": entry_hash,
             "value_sha256": hashlib.sha256(data).hexdigest(), "value_bytes": len(data)}
    text = json.dumps(entry, indent=2, sort_keys=True, default=str).encode()
    (folder / ENTRY_FILE).write_bytes(text)
    (folder / TAG_FILE).write_text(entry_tag(stage, entry_hash, text) + "\n", encoding="ascii")
    return entry


def read_entry(folder: Path, stage: str, entry_hash: str) -> dict | None:
    """The entry of ``folder`` if its tag authenticates it as ``stage``/``entry_hash``
    made with this user's key, else None (missing, unreadable, tampered or foreign).

    The tag is checked on the bytes read, before they are parsed."""
    try:
        text = (folder / ENTRY_FILE).read_bytes()
        tag = (folder / TAG_FILE).read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError):
        return None
    if not hmac.compare_digest(tag.encode(), entry_tag(stage, entry_hash, text).encode()):
        return None
    try:
        entry = json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(entry, dict):
        return None
    if (entry.get("stage"), entry.get("hash")) != (stage, entry_hash):
        return None
    return entry


def _unpickle_checked(path: Path, sha256: str) -> Any:
    data = path.read_bytes()
    if not hmac.compare_digest(hashlib.sha256(data).hexdigest(), str(sha256)):
        raise TamperedValueError(f"{path}: content differs from its authenticated entry")
    return pickle.loads(data)  # only bytes whose digest the authenticated entry records


def load_value(folder: Path, entry: dict) -> Any:
    """Unpickle the value of an entry returned by :func:`read_entry`, after checking the
    bytes read against the entry's ``value_sha256`` (:class:`TamperedValueError` if
    they differ).

    Memoised per process when :mod:`pipeline.runner.memo` is on (sweep workers), by the
    file's real path and its stamp (device, inode, size, modification and change
    times): a file changed after it was checked is a new key, checked again.
    """
    path = Path(folder) / VALUE_FILE
    real = os.path.realpath(path)
    st = os.stat(real)
    key = ("value", real, st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns,
           entry.get("value_sha256"))
    return memo.get_or_make(key, lambda: _unpickle_checked(Path(real), entry.get("value_sha256")))
