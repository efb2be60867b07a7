"""Cost of a progress update (pipeline.progress) against the MBS time step it rides on.

The MBS recorder calls ``Task.update(t)`` once per time step (pipeline/mbs/passage.py).
Prints the mean wall time of one update without a session (the null task), with an
active session writing plain lines to /dev/null (helper thread and watchdog running),
and that cost as a share of a 20 ms step (the default passage ran at 20-60 steps/s in
the loaded default run of 2026-12-20, i.e. 17-50 ms per step).

    python scripts/bench_progress.py [--n 200000]
"""

from __future__ import annotations

import argparse
import os
import time

from pipeline import progress


def per_call_s(n: int, task) -> float:
    """Mean wall seconds of ``task.update`` over ``n`` calls."""
    t0 = time.perf_counter()
    for k in range(n):
        task.update(k * 1e-3)
    return (time.perf_counter() - t0) / n


def main() -> None:
    """Measure and print the figures."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200_000)
    n = ap.parse_args().n
    null = per_call_s(n, progress.task("x"))
    with open(os.devnull, "w") as sink, progress.session(sink) as s:
        with s.stage(2, 5, "mbs"):
            with progress.task("time integration", total=n * 1e-3, unit="s simulated",
                               rate_unit="steps/s", rate_per_unit=1e3, digits=3) as t:
                live = per_call_s(n, t)
    step = 20e-3
    print(f"update without a session: {null * 1e9:.0f} ns per call")
    print(f"update in a session:      {live * 1e6:.2f} us per call "
          f"({100 * live / step:.4f} % of a 20 ms MBS step)")


if __name__ == "__main__":
    main()
