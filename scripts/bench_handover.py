"""Time of the sensors stage's FE passages, per-segment against continuous (session 12).

On a run's cached FE model and MBS passage (read only), builds the sensors stage's FE
provider (pipeline.fe.provider.fe_setup, modal) with the per-segment passages
(``load_ramp_m`` 0) and with the continuous ones (the default: load ramps, run-on), and
times one passage run for the acceleration rows of all accelerometers and the
displacement rows of the sleeper tops (the record length, wheels and wall time of
each, best of ``--repeat``).

Usage: ``PYTHONPATH=. python scripts/bench_handover.py RUN_DIR [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from pipeline.config import load_config
from pipeline.fe.passage_stage import fe_stage_result
from pipeline.fe.provider import LOAD_RAMP_M, fe_setup
from pipeline.sensors.candidates import measurement_terms

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_population import load_values  # noqa: E402  (the scripts folder's loader)


def main(argv=None) -> int:
    """Print the timings; 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    v = load_values(args.run_dir)
    cfg = load_config(None)
    fe = fe_stage_result(v["fe_model"], v["fe_passage"])
    cands = v["sensors"]["candidates"]
    acc = measurement_terms(cands[cands.kind == "accelerometer"])
    top = measurement_terms(cands[(cands.kind == "accelerometer") & (cands.face == "sleeper_top")])
    for ramp in (0.0, LOAD_RAMP_M):
        prov = fe_setup(cfg, fe, v["mbs"], v["track"], n_wheelsets=cfg.sensors.fe_wheelsets, method="modal",
                        load_ramp_m=ramp)
        requests = [(acc.points_m, "acceleration", acc.directions), (top.points_m, "displacement", top.directions)]
        prov.prefetch(requests)           # operators, static columns, modal rows: shared after this
        best = np.inf
        for _ in range(args.repeat):
            fresh = prov.modified()       # same structure and operators, no cached responses
            t0 = time.perf_counter()
            fresh.prefetch(requests)
            best = min(best, time.perf_counter() - t0)
        steps = sum(len(r.time_s) for _, _, r in fresh.passage_results)
        print(f"load_ramp_m {ramp}: record {prov.time_s.size} steps, {len(prov.passage_results)} passages, "
              f"{steps} wheel steps, passages {best:.2f} s (best of {args.repeat})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
