"""Start-up time of `snc --version` (issue 19: it took 1.2-2.3 s because main() imported
the runner and pandas), against a bare interpreter and against importing the runner.

Each command runs ``--repeat`` times in a fresh interpreter; the script prints the median
and the minimum of the wall time and of the CPU time (user + sys, from the children's
rusage: on a loaded machine the wall time is mostly waiting for a core), the load
average, and the modules `--version` imports beyond a bare interpreter's.

    python scripts/bench_cli_start.py [--repeat 15]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def measure(cmd: list[str], repeat: int) -> tuple[list[float], list[float]]:
    """Wall and CPU seconds of ``repeat`` runs of ``cmd`` (each checked to succeed)."""
    walls, cpus = [], []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=REPO, check=True, stdout=subprocess.DEVNULL)
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return walls, cpus


def imported_modules(code: str) -> set[str]:
    """Modules loaded after running ``code`` in a fresh interpreter."""
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys\nprint('\\n'.join(sys.modules))"],
                         cwd=REPO, check=True, capture_output=True, text=True).stdout
    return {line for line in out.splitlines() if line and not line.startswith("snc-pipeline")}


def main() -> None:
    """Print the start-up figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    args = parser.parse_args()
    py = sys.executable
    commands = {"python -c pass": [py, "-c", "pass"],
                "python -m pipeline --version": [py, "-m", "pipeline", "--version"]}
    script = shutil.which("snc", path=str(Path(py).parent))
    if script:
        commands[f"{script} --version"] = [script, "--version"]
    commands["python -c 'import pipeline.runner' (what --version imported before)"] = [
        py, "-c", "import pipeline.runner"]
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; {args.repeat} runs each")
    print(f"{'command':<72}{'wall median':>12}{'wall min':>10}{'CPU median':>12}{'CPU min':>9}")
    for name, cmd in commands.items():
        wall, cpu = measure(cmd, args.repeat)
        print(f"{name:<72}{statistics.median(wall):>11.3f}s{min(wall):>9.3f}s"
              f"{statistics.median(cpu):>11.3f}s{min(cpu):>8.3f}s")
    bare = imported_modules("pass")
    extra = sorted(imported_modules("from pipeline.cli import main\nmain(['--version'])") - bare)
    top = sorted({m.split(".")[0] for m in extra})
    print(f"modules --version imports beyond a bare interpreter: {len(extra)} "
          f"(top-level packages: {', '.join(top)})")


if __name__ == "__main__":
    main()
