"""The population and placement stages on a finished run's cached FE model, into a new folder.

Loads track, FE model and passage, and sensors values of RUN_DIR from its runner cache
(scripts/bench_population.py's loader), runs :func:`pipeline.population.stage.population_stage`
with the default config (``--passages``, ``--half-length`` and ``--held-out`` override the
[population] keys of the same names; the stage seed is the runner's, derived from run.seed
and the scenario "default", so the draws are those of a default ``snc run``) and then
the placement stage on it, and writes their tables and figures with the runner's writers
under OUT (``population/``, ``placement/``, ``figures/``, and ``sensors/candidates.parquet``
copied), so that ``snc rank OUT`` and ``snc train OUT`` run on it. Prints the timings and
the placement's key figures.

    PYTHONPATH=. python scripts/population_on_run.py RUN_DIR OUT [--passages 12] [--half-length 1.2] [--workers 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
import time
from pathlib import Path

from pipeline.config import load_config
from pipeline.config.loader import config_to_toml
from pipeline.placement.stage import PLACEMENT_POPULATION_STAGE
from pipeline.population.stage import POPULATION_STAGE
from pipeline.runner.hashing import derive_seed
from pipeline.runner.outputs import write_figure, write_table
from pipeline.runner.stage import StageInputs

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_population import load_values  # noqa: E402  (the scripts folder's loader)


def main(argv=None) -> int:
    """Run the two stages; print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--passages", type=int)
    ap.add_argument("--half-length", type=float)
    ap.add_argument("--held-out", type=float)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    cfg = load_config(None)
    over = {"workers": args.workers}
    if args.passages is not None:
        over["n_passages"] = args.passages
    if args.half_length is not None:
        over["fault_half_length_m"] = args.half_length
    if args.held_out is not None:
        over["held_out_share"] = args.held_out
    cfg = dataclasses.replace(cfg, population=dataclasses.replace(cfg.population, **over))
    v = load_values(args.run_dir)
    up = {k: v[k] for k in ("track", "fe_model", "fe_passage", "sensors")}
    meta = {"run": cfg.run.name, "scenario_id": "default", "seed": cfg.run.seed, "snc_version": "population_on_run"}
    t0 = time.perf_counter()
    pop = POPULATION_STAGE.func(StageInputs(cfg, up, seed=derive_seed(cfg.run.seed, "default", "population")))
    t1 = time.perf_counter()
    pl = PLACEMENT_POPULATION_STAGE.func(StageInputs(cfg, {"track": v["track"], "sensors": v["sensors"],
                                                           "population": pop.value}, seed=0))
    t2 = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sensors").mkdir(exist_ok=True)
    shutil.copyfile(args.run_dir / "sensors" / "candidates.parquet", args.out / "sensors" / "candidates.parquet")
    for res in (pop, pl):
        for name, frame in res.tables.items():
            write_table(frame, args.out / name, meta)
        for name, fig in res.figures.items():
            write_figure(fig, args.out / name)
    (args.out / "config.toml").write_text(config_to_toml(cfg), encoding="utf-8")
    (args.out / "metrics.json").write_text(json.dumps({"population": pop.metrics, "placement": pl.metrics,
                                                       "population_s": t1 - t0, "placement_s": t2 - t1},
                                                      indent=1, default=str), encoding="utf-8")
    print(f"population {t1 - t0:.1f} s, placement {t2 - t1:.1f} s; overrides {over}")
    print(json.dumps(pop.metrics, indent=1, default=str))
    print(json.dumps(pl.metrics, indent=1, default=str))
    rank = pl.tables["placement/ranking.parquet"]
    print(rank.iloc[:10][["rank", "sensor_id", "x_m", "marginal_gain"]].to_string())
    for name in ("placement/held_out_pod.parquet", "placement/healthy_cv.parquet", "placement/a90_map.parquet"):
        print(name)
        print(pl.tables[name].to_string())
    pod = pl.tables["placement/pod.parquet"].drop_duplicates("fault_kind")
    print(pod[["fault_kind", "a90", "a90_95", "severity_unit", "pod_note"]].to_string())
    return 0


if __name__ == "__main__":
    sys.exit(main())
