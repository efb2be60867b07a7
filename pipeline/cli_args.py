"""Checks of command-line arguments shared by the `snc` subcommands.

Each check raises :class:`ArgumentProblem` (a ValueError) with one line naming the flag
and the value, before anything is computed or written; the subcommands report it with
exit status 2.
"""

from __future__ import annotations

import math
import os
import socket
import tempfile
from pathlib import Path
from urllib.parse import urlsplit

__all__ = ["ArgumentProblem", "writable_dir", "writable_file", "finite_number", "int_in_range",
           "check_scheduler_reachable", "SCHEDULER_TIMEOUT_S"]

#: Seconds to wait for a dask scheduler's TCP port before `snc sweep` gives up (a
#: reachable scheduler answers in milliseconds; dask's own client waits 30 s).
SCHEDULER_TIMEOUT_S = 5.0


class ArgumentProblem(ValueError):
    """A bad command-line argument; ``str()`` is one line starting with the flag."""


def _nearest_existing(path: Path) -> Path:
    probe = path
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    return probe


def _can_create_in(folder: Path) -> str | None:
    """None if a folder can be made in ``folder`` (tried: a probe folder is made and
    removed at once), else the reason. Permission bits are not enough: root passes them
    everywhere, and /proc or a read-only mount refuse what they allow."""
    try:
        probe = tempfile.mkdtemp(prefix=".snc-probe-", dir=folder)
    except OSError as err:
        return err.strerror or str(err)
    os.rmdir(probe)
    return None


def writable_dir(text: str | None, flag: str = "--out") -> Path | None:
    """The directory ``text`` names if it is, or can be created as, a writable directory
    (nothing is left behind by the check); None for None. Raises ArgumentProblem."""
    if text is None:
        return None
    if not str(text).strip():
        raise ArgumentProblem(f"{flag}: must name a directory, got an empty string")
    if "\x00" in str(text):
        raise ArgumentProblem(f"{flag}: contains a NUL character")
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise ArgumentProblem(f"{flag} {text}: exists and is not a directory")
    base = _nearest_existing(path.absolute())
    if not base.is_dir():
        raise ArgumentProblem(f"{flag} {text}: {base} is not a directory")
    reason = _can_create_in(path if path.is_dir() else base)
    if reason:
        raise ArgumentProblem(f"{flag} {text}: cannot write in {path if path.is_dir() else base} "
                              f"({reason})")
    return path


def writable_file(text: str | None, flag: str = "--out") -> Path:
    """The file path ``text`` if its folder exists and is writable and it is not a
    directory. Raises ArgumentProblem."""
    if text is None or not str(text).strip():
        raise ArgumentProblem(f"{flag}: must name a file, got an empty string")
    if "\x00" in str(text):
        raise ArgumentProblem(f"{flag}: contains a NUL character")
    path = Path(text).expanduser()
    if path.is_dir():
        raise ArgumentProblem(f"{flag} {text}: is a directory; give the file's path")
    folder = path.absolute().parent
    if not folder.is_dir():
        raise ArgumentProblem(f"{flag} {text}: folder {folder} does not exist")
    reason = _can_create_in(folder)
    if reason:
        raise ArgumentProblem(f"{flag} {text}: cannot write in {folder} ({reason})")
    return path


def finite_number(value: float | None, flag: str, lo: float | None = None,
                  hi: float | None = None, unit: str = "") -> float | None:
    """``value`` if it is None or a finite number in [lo, hi]. Raises ArgumentProblem."""
    if value is None:
        return None
    if not math.isfinite(value):
        raise ArgumentProblem(f"{flag}: must be a finite number, got {value}")
    if lo is not None and value < lo:
        raise ArgumentProblem(f"{flag}: must be >= {lo:g}{unit}, got {value:g}")
    if hi is not None and value > hi:
        raise ArgumentProblem(f"{flag}: must be <= {hi:g}{unit}, got {value:g}")
    return value


def int_in_range(value: int, flag: str, lo: int, hi: int) -> int:
    """``value`` if lo <= value <= hi. Raises ArgumentProblem."""
    if not lo <= value <= hi:
        raise ArgumentProblem(f"{flag}: must be an integer in [{lo}, {hi}], got {value}")
    return value


def check_scheduler_reachable(address: str, flag: str = "--scheduler",
                              timeout_s: float = SCHEDULER_TIMEOUT_S) -> None:
    """Raise ArgumentProblem unless a TCP connection to the dask scheduler ``address``
    (``tcp://host:port``, ``tls://host:port`` or ``host:port``) opens within
    ``timeout_s``. Other protocols (inproc, ucx) are left to dask."""
    text = address.strip()
    if not text:
        raise ArgumentProblem(f"{flag}: must be a scheduler address, got an empty string")
    parts = urlsplit(text if "://" in text else f"tcp://{text}")
    if parts.scheme not in ("tcp", "tls"):
        return
    try:
        host, port = parts.hostname, parts.port
    except ValueError as err:  # a port that is not a number or out of range
        raise ArgumentProblem(f"{flag} {address}: {err}") from None
    if not host or port is None:
        raise ArgumentProblem(f"{flag} {address}: needs host:port, e.g. tcp://127.0.0.1:8786")
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise ArgumentProblem(f"{flag} {address}: no scheduler reachable ({reason})") from None
