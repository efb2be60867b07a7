"""Benchmark: sweep throughput with 1 and 2 workers, and where a scenario's time goes.

    python scripts/bench_sweep.py [--scenarios N] [--sweep SWEEP.toml [--cache DIR] [--limit N]]

Default: the synthetic test stages (tests/sweep: real track stage, a shared model stage,
seeded synthetic signals) over an N-scenario Latin hypercube. With --sweep, a real sweep
file through the registered pipeline stages, e.g. configs/sweep_faults.toml with
``--cache datasets/default/.cache`` (the default run's cache: its MBS and FE entries are
the sweep's shared ones, so nothing upstream of the sensors stage is recomputed) and
``--limit 12`` (the first 12 scenarios by id). The shared stages are computed once in a
warm-up run into the shared cache, so the timed runs measure the per-scenario cost with
the shared stages cached (the sweep's steady state). Both timed runs must produce the
same dataset (SHA-256 printed). Per scenario: wall and CPU seconds on its worker (one
thread), and the share of each stage (the cached ones: loading their values).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _design_and_stages(args):
    if args.sweep:
        from pipeline.runner import pipeline_stages
        from pipeline.sweep import load_sweep

        return load_sweep(args.sweep), pipeline_stages()
    from tests.sweep import synth_stages, synthetic_design

    return synthetic_design(args.scenarios), synth_stages()


def _stage_shares(out: Path) -> tuple[dict[str, float], float, int, float, list]:
    """Per-stage seconds summed over scenarios (+ runner/sweep overhead), the total wall
    and CPU seconds, and each scenario's (CPU seconds, factors)."""
    sums: dict[str, float] = {}
    total, n, cpu = 0.0, 0, 0.0
    each = []
    for record_path in (out / "scenarios").glob("*/scenario.json"):
        record = json.loads(record_path.read_text())
        staged = 0.0
        for name, info in record["stages"].items():
            sums[name] = sums.get(name, 0.0) + info["seconds"]
            staged += info["seconds"]
        sums["(bookkeeping)"] = sums.get("(bookkeeping)", 0.0) + record["seconds"] - staged
        total += record["seconds"]
        cpu += record.get("cpu_seconds", float("nan"))
        each.append((record.get("cpu_seconds", float("nan")), record.get("factors", {})))
        n += 1
    return sums, total, n, cpu, each


def _cpu_figures(each: list) -> list[str]:
    """Median and mean CPU seconds per scenario, and the median per value of each
    categorical factor (e.g. fault_kind): the mean carries each worker's first scenario
    (it loads the shared values and sets up the response provider), the median not."""
    import statistics

    cpu = [c for c, _ in each]
    lines = [f"  CPU per scenario: median {statistics.median(cpu):.2f} s, mean {statistics.fmean(cpu):.2f} s, "
             f"max {max(cpu):.2f} s"]
    names = sorted({k for _, f in each for k, v in f.items() if isinstance(v, str)})
    for name in names:
        groups: dict[str, list] = {}
        for c, f in each:
            groups.setdefault(str(f.get(name)), []).append(c)
        parts = ", ".join(f"{v} {statistics.median(cs):.2f} s ({len(cs)})" for v, cs in sorted(groups.items()))
        lines.append(f"  median CPU by {name}: {parts}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", type=int, default=60, help="synthetic scenarios (default 60)")
    parser.add_argument("--sweep", help="a SWEEP.toml run through the registered stages instead")
    parser.add_argument("--cache", help="shared stage cache (default: a temporary one)")
    parser.add_argument("--limit", type=int, help="run only the first N scenarios (by id)")
    args = parser.parse_args()
    from pipeline.sweep import run_sweep

    design, stages = _design_and_stages(args)
    work = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    try:
        cache = Path(args.cache) if args.cache else work / "cache"
        from pipeline.sweep import expand

        ids = [s.scenario_id for s in expand(design)]
        ids = ids[: args.limit] if args.limit else ids
        first = ids[:1]
        t0 = time.perf_counter()
        run_sweep(design, work / "warm", workers=1, stages=stages, cache_dir=cache,
                  progress=False, scenario_ids=first)
        print(f"warm-up (shared stages computed once + 1 scenario): "
              f"{time.perf_counter() - t0:.1f} s")
        results = {}
        for workers in (1, 2):
            out = work / f"w{workers}"
            report = run_sweep(design, out, workers=workers, stages=stages, cache_dir=cache,
                               progress=False, scenario_ids=ids)
            n_run = report.done
            rate = n_run / report.seconds * 60
            sums, total, n, cpu, each = _stage_shares(out)
            results[workers] = report.dataset_sha256
            print(f"\n{workers} worker(s): {n_run} scenarios in {report.seconds:.1f} s wall "
                  f"(incl. cluster start) -> {rate:.1f} scenarios/min; "
                  f"{len(report.failed)} failed")
            print(f"  per scenario on a worker (1 thread): {total / max(n, 1):.3f} s wall, "
                  f"{cpu / max(n, 1):.3f} s CPU")
            if each:
                print("\n".join(_cpu_figures(each)))
            for name, sec in sorted(sums.items(), key=lambda kv: -kv[1]):
                print(f"  {name:<16} {100 * sec / total:5.1f} %   {sec / max(n, 1):.4f} s/scenario")
        same = results[1] == results[2]
        print(f"\ndataset SHA-256, 1 worker:  {results[1]}\ndataset SHA-256, 2 workers: "
              f"{results[2]}\nidentical: {same}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
