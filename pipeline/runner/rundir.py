"""The rules of a run directory: what the runner may write there, and what stays.

A run directory holds one run (README, "Runs, caching and resume"):

* **Confined writes.** Every path the runner writes is a plain relative path (no
  absolute path, no ``..``, no empty or ``.`` part) that resolves inside the run
  directory, through real folders only: a symbolic link anywhere in a run directory
  (say a linked ``figures/`` or ``sensors/``) is refused before anything is written,
  so no output can land outside it. Only the cache keeps links (a sweep scenario's
  private cache links the shared entries, whose content is authenticated).
* **Nothing stale.** :func:`prune` removes the files the current run does not account
  for: each is renamed into one temporary folder (``.pruned.<random>.tmp``, removed by
  the next run if this one is killed) and the folder is then deleted, so no file is
  ever half-removed.
* **Only run directories are pruned.** A folder that is neither new, nor holds only the
  runner's bookkeeping, nor has an snc-pipeline ``manifest.json`` is refused
  (:func:`recognise`): ``--out ~/Documents`` must never delete anything.
"""

from __future__ import annotations

import fnmatch
import json
import os
import shutil
import stat
import tempfile
from pathlib import Path, PurePosixPath

__all__ = ["RunRefusedError", "UnsafeRunPathError", "BOOKKEEPING", "RUN_LOG", "relative_output_path",
           "confined_path", "check_run_tree", "recognise", "prune", "published_files"]

#: The run log `snc run` appends its progress lines to (pipeline.progress).
RUN_LOG = "run.log"
#: Files of the runner itself at the top of a run directory (with the cache folder).
BOOKKEEPING = ("manifest.json", ".lock", RUN_LOG)
#: Prefix of the folder :func:`prune` moves removed files into.
_TRASH_PREFIX = ".pruned."


class RunRefusedError(RuntimeError):
    """The runner refuses to use a run directory as asked (bad input: exit status 2)."""


class UnsafeRunPathError(RunRefusedError):
    """A path the runner would write is not confined to the run directory."""


def relative_output_path(rel: object, what: str = "output path") -> PurePosixPath:
    """``rel`` as a plain relative POSIX path, else :class:`UnsafeRunPathError`.

    Refused: a non-string, the empty string, an absolute path, a ``..``, ``.`` or
    empty part (``a//b``), any other part starting with ``.`` (the runner's own names:
    the cache, the lock, temporaries), a backslash (a Windows separator), a NUL
    character, and the manifest's name at the top.
    """
    if not isinstance(rel, str) or not rel:
        raise UnsafeRunPathError(f"{what} {rel!r}: must be a non-empty relative path")
    if "\\" in rel or "\0" in rel:
        raise UnsafeRunPathError(f"{what} {rel!r}: must not contain a backslash or NUL")
    if rel.startswith("/"):
        raise UnsafeRunPathError(f"{what} {rel!r}: must be relative, not absolute")
    parts = rel.split("/")
    if any(p in ("", ".", "..") for p in parts):
        raise UnsafeRunPathError(f"{what} {rel!r}: must not contain '..', '.' or empty parts")
    if any(p.startswith(".") for p in parts):
        raise UnsafeRunPathError(f"{what} {rel!r}: must not contain hidden names (reserved "
                                 f"for the cache, the lock and temporaries)")
    if parts[0] in BOOKKEEPING:
        raise UnsafeRunPathError(f"{what} {rel!r}: is reserved for the runner")
    return PurePosixPath(rel)


def confined_path(root: Path, rel: object, what: str = "output path") -> Path:
    """``root / rel`` after checking that it stays inside ``root`` through real folders.

    ``rel`` must pass :func:`relative_output_path`; every part of it that exists must
    not be a symbolic link (the last part may be a regular file, to be replaced); the
    resolved path must lie inside ``root``'s resolved path. Raises
    :class:`UnsafeRunPathError` naming the path otherwise.
    """
    parts = relative_output_path(rel, what).parts
    root = Path(root)
    path = root
    for i, part in enumerate(parts):
        path = path / part
        try:
            st = os.lstat(path)
        except FileNotFoundError:
            break  # nothing further exists: the runner creates real folders from here
        if stat.S_ISLNK(st.st_mode):
            raise UnsafeRunPathError(f"{path}: is a symbolic link; the runner does not "
                                     f"write through links in a run directory")
        if i < len(parts) - 1 and not stat.S_ISDIR(st.st_mode):
            raise UnsafeRunPathError(f"{path}: is not a folder (needed for {rel})")
    final = root.joinpath(*parts)
    if not final.resolve().is_relative_to(root.resolve()):
        raise UnsafeRunPathError(f"{what} {rel!r}: resolves outside {root}")
    return final


def _cache_depth(rel: tuple[str, ...], caches: tuple[tuple[str, ...], ...]) -> int | None:
    """How deep ``rel`` lies below a cache folder matching one of ``caches`` (0: the cache
    folder itself), None if it is not in one."""
    for pattern in caches:
        k = len(pattern)
        if len(rel) >= k and all(fnmatch.fnmatchcase(a, b) for a, b in zip(rel[:k], pattern)):
            return len(rel) - k
    return None


def check_run_tree(root: Path, caches: tuple[str, ...] = ()) -> None:
    """Refuse a run directory (or a sweep folder) that holds a symbolic link or a special
    file.

    Walks ``root`` without following links. ``caches``: relative paths of cache folders
    inside it (``.cache``; ``scenarios/*/.cache`` in a sweep, ``*`` matching one part):
    a cache folder and its stage folders must be real folders, but the entries in a
    stage folder may be links (a sweep scenario's cache links the shared entries; the
    runner authenticates an entry before it uses one, and replaces a link rather than
    writing through it) and are not walked. Raises :class:`UnsafeRunPathError` naming
    the first offending path.
    """
    root = Path(root)
    patterns = tuple(tuple(PurePosixPath(c).parts) for c in caches)
    for folder, dirs, files in os.walk(root):
        here = Path(folder)
        depth = _cache_depth(here.relative_to(root).parts, patterns)
        for name in sorted(dirs + files):
            path = here / name
            st = os.lstat(path)
            if stat.S_ISLNK(st.st_mode):
                if depth is not None and depth >= 1:  # <cache>/<stage>/<hash>: an entry link
                    continue
                raise UnsafeRunPathError(f"{path}: is a symbolic link; a run directory must "
                                         f"hold real files and folders (remove the link, or "
                                         f"use another --out)")
            if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
                raise UnsafeRunPathError(f"{path}: is not a regular file or folder")
        if depth is not None and depth >= 1:
            dirs[:] = []  # the entries themselves: authenticated when read


def _is_temporary(name: str) -> bool:
    return name.startswith(".") and name.endswith(".tmp")


def _holds_files(root: Path, ignored: set[str]) -> bool:
    """Whether ``root`` holds anything but folders (links count) outside the top-level
    names ``ignored``; stops at the first one found."""
    for folder, dirs, files in os.walk(root):
        if Path(folder) == root:
            dirs[:] = [d for d in dirs if d not in ignored]
            files = [f for f in files if f not in ignored]
        if files or any(os.path.islink(os.path.join(folder, d)) for d in dirs):
            return True
    return False


def recognise(root: Path, cache_name: str | None = None) -> dict | None:
    """The previous manifest of a run directory, ``{}`` for a new one.

    A folder that does not exist, or holds no file but the runner's lock, its run log,
    the cache folder ``cache_name`` and temporaries (``.*.tmp``; empty folders do not count), is
    new: ``{}``. Otherwise it must have a ``manifest.json`` that is a JSON object with
    ``"package": "snc-pipeline"``, returned; anything else (including another program's
    ``manifest.json``) raises :class:`RunRefusedError`: the folder is not a run
    directory, and a run would remove or replace its files.
    """
    root = Path(root)
    if not root.exists():
        return {}
    if not root.is_dir():
        raise RunRefusedError(f"{root}: exists and is not a folder")
    manifest_path = root / "manifest.json"
    if manifest_path.exists() or manifest_path.is_symlink():
        try:
            manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError, RecursionError):
            manifest = None
        if isinstance(manifest, dict) and manifest.get("package") == "snc-pipeline":
            return manifest
        what = "its manifest.json is not an snc-pipeline manifest"
    else:
        own = {".lock", RUN_LOG} | ({cache_name} if cache_name else set())
        names = {p.name for p in root.iterdir()}
        if not _holds_files(root, {n for n in names if n in own or _is_temporary(n)}):
            return {}
        what = "no manifest.json"
    raise RunRefusedError(f"{root}: not a run directory ({what}); a run would remove or "
                          f"replace its files: use a new or empty --out")


def published_files(root: Path, cache_name: str | None = None) -> list[str]:
    """Relative POSIX paths of every file in ``root`` except the bookkeeping, the cache
    folder and temporaries, sorted (links are not followed)."""
    root = Path(root)
    out = []
    for folder, dirs, files in os.walk(root):
        here = Path(folder)
        rel = here.relative_to(root)
        if rel == Path("."):
            dirs[:] = [d for d in dirs if d != cache_name and not _is_temporary(d)]
            files = [f for f in files if f not in BOOKKEEPING]
        else:
            dirs[:] = [d for d in dirs if not _is_temporary(d)]
        out += [(rel / f).as_posix() for f in files if not _is_temporary(f)]
    return sorted(out)


def prune(root: Path, keep: set[str], cache_name: str | None = None) -> list[str]:
    """Remove every file of :func:`published_files` not in ``keep``; returns them.

    Each file is renamed into one temporary folder in ``root`` and the folder deleted
    afterwards (a rename is atomic, so a file is either in place or gone); folders left
    empty are removed too.
    """
    root = Path(root)
    doomed = [rel for rel in published_files(root, cache_name) if rel not in keep]
    if not doomed:
        return []
    trash = Path(tempfile.mkdtemp(prefix=_TRASH_PREFIX, suffix=".tmp", dir=root))
    try:
        for i, rel in enumerate(doomed):
            os.replace(root / rel, trash / str(i))
    finally:
        shutil.rmtree(trash, ignore_errors=True)
    folders = {(root / rel).parent for rel in doomed}
    for folder in sorted(folders, key=lambda p: -len(p.parts)):
        while folder != root and folder.is_relative_to(root):
            try:
                folder.rmdir()  # only if empty
            except OSError:
                break
            folder = folder.parent
    return doomed
