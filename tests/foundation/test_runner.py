"""Stage runner: cache hits, --force, determinism, SIGKILL during a stage then resume.

Reference: the runner contract of issue 2 — an unchanged rerun recomputes nothing; a run
killed at any moment leaves no partial file and the next run produces files byte-identical
to an uninterrupted run; the same config and seed give the same data.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.cli import main
from pipeline.config import load_config
from pipeline.runner import derive_seed, file_sha256, run_stages

REPO = Path(__file__).resolve().parents[2]


def published_files(run_dir: Path) -> dict[str, str]:
    """sha256 of every published stage output (not the manifest, report, run log, cache or lock:
    those record timings)."""
    return {p.relative_to(run_dir).as_posix(): file_sha256(p)
            for p in sorted(run_dir.rglob("*"))
            if p.is_file() and ".cache" not in p.parts
            and p.name not in ("manifest.json", ".lock", "report.html", "run.log")}


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "run"
    assert main(["run", "--only", "track", "--out", str(out), "--quiet"]) == 0
    return out


def test_track_outputs_present_with_units(reference_run):
    files = published_files(reference_run)
    for rel in ("track/sleepers.parquet", "track/switch_slices.parquet", "track/route.parquet",
                "figures/turnout_layout.png", "figures/switch_slices.png"):
        assert rel in files
    import pyarrow.parquet as pq
    schema = pq.read_schema(reference_run / "track/sleepers.parquet")
    assert schema.field("x_m").metadata[b"unit"] == b"m"
    assert schema.field("mass_kg").metadata[b"unit"] == b"kg"
    manifest = json.loads((reference_run / "manifest.json").read_text())
    assert manifest["stages"]["track"]["status"] == "computed"
    assert manifest["config"]["run"]["seed"] == 1
    assert "numpy" in manifest["versions"]


def test_rerun_is_a_cache_hit_and_force_recomputes(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--only", "track", "--out", str(out)]) == 0
    first = published_files(out)
    capsys.readouterr()
    mtimes = {p: (out / p).stat().st_mtime_ns for p in first}
    assert main(["run", "--only", "track", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "track: cached, nothing recomputed" in err
    assert {p: (out / p).stat().st_mtime_ns for p in first} == mtimes  # not rewritten
    assert main(["run", "--only", "track", "--out", str(out), "--force", "track"]) == 0
    err = capsys.readouterr().err
    assert "track: computing" in err
    assert published_files(out) == first  # recomputed, identical


def test_deleted_output_is_republished_from_cache(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--only", "track", "--out", str(out), "-q"]) == 0
    first = published_files(out)
    capsys.readouterr()
    (out / "track/route.parquet").unlink()
    assert main(["run", "--only", "track", "--out", str(out)]) == 0
    assert "track: cached" in capsys.readouterr().err  # deleted: republished, not recomputed
    assert published_files(out) == first
    # Edited in place: published files are hard links into the cache, so the edit reaches
    # the cache entry; the runner must notice and recompute rather than trust it.
    (out / "figures/turnout_layout.png").write_bytes(b"damaged")
    assert main(["run", "--only", "track", "--out", str(out)]) == 0
    assert "cache entry modified, incomplete or not made" in capsys.readouterr().err
    assert published_files(out) == first


def test_same_seed_same_bytes_different_dirs(tmp_path, reference_run):
    out = tmp_path / "again"
    assert main(["run", "--only", "track", "--out", str(out), "-q", "--seed", "1"]) == 0
    assert published_files(out) == published_files(reference_run)


def test_derived_seeds_deterministic_and_distinct():
    a = derive_seed(1, "scenario-0", "sensors")
    assert a == derive_seed(1, "scenario-0", "sensors")  # reproducible
    others = {derive_seed(1, "scenario-1", "sensors"), derive_seed(1, "scenario-0", "mbs"),
              derive_seed(2, "scenario-0", "sensors")}
    assert a not in others and len(others) == 3
    assert 0 <= a < 2**63


def test_stage_failure_exit_1_names_stage(tmp_path, capsys, monkeypatch):
    from pipeline.runner.stage import Stage

    def boom(inputs):
        raise ValueError("synthetic failure")

    stages = {"boom": Stage("boom", boom, ("run",))}
    monkeypatch.setattr("pipeline.runner.pipeline_stages", lambda: stages)
    rc = main(["run", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert rc == 1 and "stage 'boom' failed: ValueError: synthetic failure" in err


def test_info_lists_stages(reference_run, capsys):
    assert main(["info", str(reference_run)]) == 0
    out = capsys.readouterr().out
    assert "track" in out and "computed" in out and "n_sleepers" in out


def _snc(args, env=None, **kw):
    return subprocess.Popen([sys.executable, "-m", "pipeline", *args], cwd=REPO,
                            env={**os.environ, **(env or {})}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, **kw)


# the kill after the third file repeats the first case with more written: the validation tier
@pytest.mark.parametrize("kill_after_files", [1, pytest.param(3, marks=pytest.mark.validation)])
def test_sigkill_during_stage_then_resume_is_identical(tmp_path, reference_run, kill_after_files):
    """Kill the run with SIGKILL while the track stage is writing its outputs (a test hook
    pauses 0.4 s after each file), check that nothing partial is published, resume, and
    compare every output byte for byte with the uninterrupted run."""
    out = tmp_path / "run"
    proc = _snc(["run", "--only", "track", "--out", str(out)], env={"SNC_TEST_PAUSE_S": "0.4"})
    cache = out / ".cache" / "track"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        tmp_dirs = list(cache.glob(".*.tmp")) if cache.is_dir() else []
        written = [p for d in tmp_dirs for p in d.rglob("*") if p.is_file()
                   and not p.name.endswith(".tmp")]
        if len(written) >= kill_after_files:
            break
        time.sleep(0.02)
    else:
        proc.kill()
        pytest.fail("the run never reached the stage's writes")
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert published_files(out) == {}  # no output published from the unfinished stage
    resumed = _snc(["run", "--only", "track", "--out", str(out)])
    _, err = resumed.communicate(timeout=120)
    assert resumed.returncode == 0, err.decode()
    assert "removed" in err.decode() and "track: computing" in err.decode()
    assert published_files(out) == published_files(reference_run)
    assert not list(out.rglob(".*.tmp"))


def test_concurrent_run_on_same_dir_refused(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    import fcntl
    with open(out / ".lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        rc = main(["run", "--out", str(out)])
    assert rc == 2 and "another snc process" in capsys.readouterr().err


def test_streaming_writer_output_is_published_and_cached(tmp_path, monkeypatch, capsys):
    """A stage that streams files into inputs.output_dir: they are published with the
    stage's other files and a rerun is a cache hit."""
    from pipeline.runner.stage import Stage, StageResult

    calls = []

    def streaming(inputs):
        calls.append(inputs.output_dir)
        folder = inputs.output_dir / "sensors/signals"
        folder.mkdir(parents=True)
        for i in range(3):
            (folder / f"part-{i}.bin").write_bytes(bytes([i]) * 100)
        return StageResult(value=3)

    stages = {"stream": Stage("stream", streaming, ("run",))}
    monkeypatch.setattr("pipeline.runner.pipeline_stages", lambda: stages)
    out = tmp_path / "run"
    assert main(["run", "--out", str(out)]) == 0
    assert sorted(p.name for p in (out / "sensors/signals").iterdir()) == [
        "part-0.bin", "part-1.bin", "part-2.bin"]
    assert main(["run", "--out", str(out)]) == 0
    assert len(calls) == 1 and "stream: cached" in capsys.readouterr().err


def test_seed_enters_the_hash_only_when_the_stage_draws_from_it(tmp_path):
    """A stage whose random draws are pinned by config (``uses_seed`` a predicate that is
    false) gets the same cache entry for every scenario id; seeded, each id its own.

    Reference: the runner contract (same inputs -> same entry) and the predicates of the
    MBS stage (irregularity "none" or a pinned irregularity_seed draws nothing) and the
    sensors stage (a pinned ``sensors.noise_seed``); a predicate that always returned
    False or True would fail one half.
    """
    import dataclasses

    from pipeline.mbs.stage import MBS_STAGE
    from pipeline.runner.stage import Stage, StageResult
    from pipeline.sensors.stage import SENSORS_STAGE

    seeds = []

    def draw(inputs):
        seeds.append(inputs.seed)
        return StageResult(value=inputs.seed)

    pinned = {"value": True}
    stages = {"draw": Stage("draw", draw, ("run",), uses_seed=lambda cfg: not pinned["value"])}
    cfg = load_config()
    cache = tmp_path / "cache"
    hashes = {}
    for pin in (True, False):
        pinned["value"] = pin
        for sid in ("a", "b"):
            rep = run_stages(cfg, stages, tmp_path / f"{pin}-{sid}", ["draw"], cache_dir=cache,
                             scenario_id=sid)
            hashes[pin, sid] = rep.stages[0].hash
    assert hashes[True, "a"] == hashes[True, "b"]
    assert len({hashes[True, "a"], hashes[False, "a"], hashes[False, "b"]}) == 3
    assert seeds[0] == 0 and len(seeds) == 3  # pinned: computed once, seed unused (0)

    sc = cfg.scenario
    assert not MBS_STAGE.seeded(cfg) and sc.irregularity == "none"
    rough = dataclasses.replace(cfg, scenario=dataclasses.replace(sc, irregularity="german_low"))
    assert MBS_STAGE.seeded(rough)
    assert not MBS_STAGE.seeded(dataclasses.replace(
        rough, scenario=dataclasses.replace(rough.scenario, irregularity_seed=3)))
    assert SENSORS_STAGE.seeded(cfg) and cfg.sensors.noise_seed is None
    assert not SENSORS_STAGE.seeded(dataclasses.replace(
        cfg, sensors=dataclasses.replace(cfg.sensors, noise_seed=5)))


def test_every_stage_runs_on_one_blas_thread(tmp_path):
    """The runner computes each stage with every BLAS pool limited to one thread
    (threadpoolctl), so an eigensolution's or a faulted structure's near-degenerate Ritz
    pair's round-off is the same in every run; the limits are restored afterwards.

    Reference: threadpoolctl's own report of the pools' thread counts inside the stage
    and after the run (a runner without the limit would report the machine's default
    inside, which is > 1 on this 2-core machine's OpenBLAS).
    """
    from threadpoolctl import threadpool_info

    from pipeline.runner.stage import Stage, StageResult

    def blas_threads():
        return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]

    before = blas_threads()
    seen = {}

    def body(inputs):
        seen["threads"] = blas_threads()
        return StageResult(value=1)

    run_stages(load_config(), {"s": Stage("s", body, ("run",))}, tmp_path / "run", ["s"],
               cache_dir=tmp_path / "cache")
    assert seen["threads"] and all(n == 1 for n in seen["threads"])
    assert blas_threads() == before
