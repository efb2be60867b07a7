"""Running stages with a content-addressed cache, atomic outputs and a manifest.

Layout under a run directory::

    <run>/<stage outputs...>            published files (hard links into the cache)
    <run>/manifest.json                 resolved config, seed, versions, stage hashes
    <cache>/<stage>/<hash>/entry.json   outputs (path, bytes, sha256), metrics, timing
    <cache>/<stage>/<hash>/files/...    the outputs as the stage wrote them
    <cache>/<stage>/<hash>/value.pkl    the in-memory result for downstream stages

A cache entry appears by one directory rename once the stage has finished and all of
its files are written, so a run killed at any moment leaves either a whole entry or
none; the next run resumes from the last whole entry. The cache folder defaults to
``<run>/.cache`` and can be shared between runs (sweeps).
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import json
import os
import pickle
import shutil
import platform
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Callable

from threadpoolctl import threadpool_limits

from pipeline import __version__
from pipeline.config.fields import to_dict
from pipeline.config.schema import Config
from pipeline.io.atomic import atomic_dir, atomic_path
from pipeline.runner import memo
from pipeline.runner.hashing import derive_seed, file_sha256, stage_code_fingerprint, stage_hash
from pipeline.runner.outputs import publish_file, write_document, write_figure, write_table
from pipeline.runner.stage import Stage, StageError, StageInputs, StageResult

__all__ = ["RunBusyError", "RunReport", "StageReport", "run_stages", "resolve_order", "versions"]

#: Test hook: seconds to pause after each output file is written (lets a test kill a run
#: in the middle of a stage's writes). Unset in normal use.
PAUSE_ENV = "SNC_TEST_PAUSE_S"
#: Age (s) after which a temporary in a shared cache counts as abandoned.
SHARED_TMP_AGE_S = 6 * 3600.0


class RunBusyError(RuntimeError):
    """The run directory is locked by another process."""


@dataclass
class StageReport:
    """How one stage went: ``status`` is computed, cached or failed."""

    name: str
    hash: str
    status: str
    seconds: float
    outputs: list[dict] = field(default_factory=list)
    metrics: dict = field(default_factory=dict)
    error: str | None = None


@dataclass
class RunReport:
    """The outcome of a run: one report per stage executed, in order."""

    run_dir: Path
    stages: list[StageReport]
    values: dict = field(default_factory=dict)  # stage name -> in-memory result (StageResult.value)

    @property
    def failed(self) -> StageReport | None:
        return next((s for s in self.stages if s.status == "failed"), None)


@functools.lru_cache(maxsize=1)
def _versions() -> tuple[tuple[str, str], ...]:
    out = {"python": platform.python_version(), "snc-pipeline": __version__}
    for dist in ("numpy", "scipy", "pandas", "pyarrow", "matplotlib", "exudyn", "mcap",
                 "scikit-learn", "dask"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return tuple(out.items())


def versions() -> dict[str, str]:
    """Versions of Python, this package and its main dependencies (read once per process)."""
    return dict(_versions())


def resolve_order(stages: dict[str, Stage], targets: list[str]) -> list[str]:
    """Stage names needed for ``targets`` (with their upstream), in dependency order."""
    order: list[str] = []

    def visit(name: str, trail: tuple[str, ...]) -> None:
        if name in trail:
            raise ValueError(f"stage dependency cycle: {' -> '.join(trail + (name,))}")
        if name in order:
            return
        if name not in stages:
            raise ValueError(f"unknown stage '{name}'; stages: {', '.join(stages)}")
        for up in stages[name].upstream:
            visit(up, trail + (name,))
        order.append(name)

    for t in targets:
        visit(t, ())
    return order


def _write_outputs(result: StageResult, files_dir: Path, run_meta: dict) -> None:
    pause = float(os.environ.get(PAUSE_ENV, "0") or 0)
    items = ([(p, write_table, t) for p, t in sorted(result.tables.items())]
             + [(p, write_document, d) for p, d in sorted(result.documents.items())]
             + [(p, write_figure, f) for p, f in sorted(result.figures.items())])
    for rel, writer, obj in items:
        if writer is write_table:
            writer(obj, files_dir / rel, run_meta)
        else:
            writer(obj, files_dir / rel)
        if pause:
            time.sleep(pause)


def _compute(stage: Stage, inputs: StageInputs, entry_dir: Path, run_meta: dict) -> None:
    with atomic_dir(entry_dir) as tmp:
        files = tmp / "files"
        files.mkdir()
        t0 = time.perf_counter()
        try:
            # one BLAS thread: multithreaded BLAS does not fix its summation order, so an
            # eigensolution or a factorisation would differ in its last bits from run to
            # run (the FE modal basis, a faulted structure's near-degenerate Ritz pair)
            with threadpool_limits(limits=1, user_api="blas"):
                result = stage.func(dataclasses.replace(inputs, output_dir=files))
        except Exception as err:  # the stage's own failure: reported with its name
            raise StageError(stage.name, err) from err
        seconds = time.perf_counter() - t0
        _write_outputs(result, files, run_meta)
        outputs = [{"path": p.relative_to(files).as_posix(), "bytes": p.stat().st_size,
                    "sha256": file_sha256(p), "mtime_ns": p.stat().st_mtime_ns}
                   for p in sorted(files.rglob("*")) if p.is_file()]
        (tmp / "value.pkl").write_bytes(pickle.dumps(result.value, protocol=5))
        entry = {"stage": stage.name, "outputs": outputs, "metrics": result.metrics,
                 "compute_seconds": seconds}
        (tmp / "entry.json").write_text(json.dumps(entry, indent=2, sort_keys=True, default=str))
    for figure in result.figures.values():  # free matplotlib memory early
        clear = getattr(figure, "clear", None)
        if clear:
            clear()


@contextlib.contextmanager
def _run_lock(run_dir: Path):
    """Hold an exclusive lock on the run directory (one writer at a time)."""
    with open(run_dir / ".lock", "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunBusyError(f"{run_dir}: another snc process is writing this run") from None
        yield


def _remove_stale_temporaries(*roots: Path, min_age_s: float = 0.0) -> int:
    """Delete temporaries left by an interrupted run (names ``.<name>.<random>.tmp``)
    that are at least ``min_age_s`` old."""
    removed = 0
    now = time.time()
    for root in roots:
        if not root.is_dir():
            continue
        for path in sorted(root.rglob(".*.tmp"), key=lambda p: -len(p.parts)):
            try:
                if now - path.lstat().st_mtime < min_age_s:
                    continue
            except FileNotFoundError:
                continue
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)
            removed += 1
    return removed


def _entry_intact(entry_dir: Path) -> bool:
    """A whole, unmodified cache entry: every file has its recorded size and mtime.

    Published outputs are hard links to the entry's files, so a file edited in the run
    directory would change the entry too; this cheap check catches that.
    """
    try:
        entry = json.loads((entry_dir / "entry.json").read_text())
    except (OSError, json.JSONDecodeError):
        return False
    for out in entry["outputs"]:
        try:
            st = (entry_dir / "files" / out["path"]).stat()
        except OSError:
            return False
        if st.st_size != out["bytes"] or st.st_mtime_ns != out["mtime_ns"]:
            return False
    return (entry_dir / "value.pkl").is_file()


def _publish(entry_dir: Path, run_dir: Path, outputs: list[dict]) -> None:
    for out in outputs:
        src = entry_dir / "files" / out["path"]
        dst = run_dir / out["path"]
        if dst.is_file() and (os.path.samefile(src, dst) or (
                dst.stat().st_size == out["bytes"] and file_sha256(dst) == out["sha256"])):
            continue
        publish_file(src, dst)


def run_stages(
    config: Config,
    stages: dict[str, Stage],
    run_dir: Path,
    targets: list[str],
    force: tuple[str, ...] = (),
    cache_dir: Path | None = None,
    scenario_id: str = "default",
    config_path: str | None = None,
    report: Callable[[str], None] | None = None,
) -> RunReport:
    """Run ``targets`` and their upstream stages for ``config`` into ``run_dir``.

    A stage whose input hash has a whole cache entry is not recomputed (unless named in
    ``force``); its outputs are (re)published from the cache. Stops at the first failing
    stage and reports it. The manifest is rewritten atomically after every stage.
    """
    say = report or (lambda msg: None)
    run_dir = Path(run_dir)
    cache_dir = Path(cache_dir) if cache_dir else run_dir / ".cache"
    order = resolve_order(stages, targets)
    for name in force:
        if name not in stages:
            raise ValueError(f"--force: unknown stage '{name}'; stages: {', '.join(stages)}")
    seed = config.run.seed
    run_meta = {"run": config.run.name, "scenario_id": scenario_id, "seed": seed,
                "snc_version": __version__}
    run_dir.mkdir(parents=True, exist_ok=True)
    with _run_lock(run_dir):
        # The run directory is locked: its temporaries are ours to remove. A cache shared
        # with other runs (sweeps) may hold their in-progress entries: only old ones go.
        stale = _remove_stale_temporaries(run_dir)  # includes a cache kept inside it
        if not cache_dir.resolve().is_relative_to(run_dir.resolve()):
            stale += _remove_stale_temporaries(*(cache_dir / n for n in order),
                                               min_age_s=SHARED_TMP_AGE_S)
        if stale:
            say(f"removed {stale} temporary file(s) left by an interrupted run; resuming")
        return _run_locked(config, stages, run_dir, order, force, cache_dir, scenario_id,
                           config_path, say, seed, run_meta)


def _run_locked(config, stages, run_dir, order, force, cache_dir, scenario_id, config_path,
                say, seed, run_meta) -> RunReport:
    hashes: dict[str, str] = {}
    values: dict[str, object] = {}
    reports: list[StageReport] = []
    for i, name in enumerate(order, 1):
        stage = stages[name]
        stage_seed = derive_seed(seed, scenario_id, name) if stage.seeded(config) else None
        h = stage_hash(name, config, stage.config_sections,
                       {u: hashes[u] for u in stage.upstream}, stage_seed,
                       code=stage_code_fingerprint(stage))
        hashes[name] = h
        entry_dir = cache_dir / name / h
        t0 = time.perf_counter()
        status = "cached"
        if name in force or not _entry_intact(entry_dir):
            if (entry_dir / "entry.json").is_file() and name not in force:
                say(f"[{i}/{len(order)}] {name}: cache entry modified or incomplete; recomputing")
            status = "computed"
            inputs = StageInputs(config=config, upstream={u: values[u] for u in stage.upstream},
                                 seed=stage_seed if stage_seed is not None else 0,
                                 scenario_id=scenario_id)
            say(f"[{i}/{len(order)}] {name}: computing (hash {h}) ...")
            try:
                _compute(stage, inputs, entry_dir, run_meta)
            except StageError as err:
                reports.append(StageReport(name, h, "failed", time.perf_counter() - t0,
                                           error=str(err)))
                _write_manifest(run_dir, config, config_path, hashes, reports, scenario_id)
                raise
        entry = json.loads((entry_dir / "entry.json").read_text())
        _publish(entry_dir, run_dir, entry["outputs"])
        values[name] = memo.load_pickle(entry_dir / "value.pkl")  # plain load unless a sweep worker
        seconds = time.perf_counter() - t0
        reports.append(StageReport(name, h, status, seconds, entry["outputs"], entry["metrics"]))
        size = sum(o["bytes"] for o in entry["outputs"])
        verb = "computed" if status == "computed" else "cached, nothing recomputed"
        say(f"[{i}/{len(order)}] {name}: {verb} in {seconds:.2f} s "
            f"({len(entry['outputs'])} files, {size / 1024:.0f} KiB, hash {h})")
        _write_manifest(run_dir, config, config_path, hashes, reports, scenario_id)
    return RunReport(run_dir, reports, values)


def _write_manifest(run_dir: Path, config: Config, config_path: str | None,
                    hashes: dict[str, str], reports: list[StageReport], scenario_id: str) -> None:
    previous = {}
    path = run_dir / "manifest.json"
    if path.is_file():
        try:
            previous = json.loads(path.read_text()).get("stages", {})
        except (json.JSONDecodeError, OSError):
            previous = {}
    stages = dict(previous)
    for r in reports:
        stages[r.name] = {"hash": r.hash, "status": r.status, "seconds": round(r.seconds, 4),
                          "outputs": r.outputs, "metrics": r.metrics, "error": r.error}
    manifest = {
        "package": "snc-pipeline",
        "config_file": config_path or "(embedded default)",
        "config": to_dict(config),
        "seed": config.run.seed,
        "scenario_id": scenario_id,
        "versions": versions(),
        "stages": stages,
        "updated_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    with atomic_path(path, fsync=False) as tmp:
        tmp.write_text(json.dumps(manifest, indent=2, sort_keys=True, default=str) + "\n")
