"""Cost of the runner's authenticated cache values against a plain pickle load.

Writes one cache entry (pipeline.runner.cache_auth.write_entry) holding a value of about
``--mb`` MB (dense arrays and a sparse matrix, the kinds the FE stage's value holds),
then times, best of ``--repeat``: the plain ``pickle.loads`` of the file's bytes (what
the runner did before), the tag check of entry.json (read_entry) and the checked load
(load_value: read, SHA-256, unpickle). Prints the figures; the key file is a temporary.

    python scripts/bench_cache_auth.py [--mb 300] [--repeat 3]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import pickle
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from pipeline.runner import cache_auth


def _value(mb: float) -> dict:
    rng = np.random.default_rng(0)
    n = int(mb * 1e6 / 8 / 2)
    dense = rng.standard_normal(n)
    nnz = n // 2
    m = max(int(np.sqrt(nnz)), 10)
    sparse = sp.random(m * 4, m * 4, density=nnz / (16 * m * m), format="csr", random_state=1)
    return {"modes": dense, "K": sparse, "meta": {"name": "bench"}}


def _best(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    """Print the timings (seconds and GB/s) of plain and checked loads."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mb", type=float, default=300.0, help="approximate value size (MB)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        os.environ[cache_auth.KEY_ENV] = str(Path(tmp) / "cache.key")  # read at each use
        folder = Path(tmp) / "entry"
        folder.mkdir()
        value = _value(args.mb)
        t0 = time.perf_counter()
        entry = cache_auth.write_entry(folder, "fe", "0123456789abcdef", {"outputs": []}, value)
        t_write = time.perf_counter() - t0
        path = folder / cache_auth.VALUE_FILE
        size = path.stat().st_size
        t_plain = _best(lambda: pickle.loads(path.read_bytes()), args.repeat)
        t_tag = _best(lambda: cache_auth.read_entry(folder, "fe", "0123456789abcdef"), args.repeat)
        t_checked = _best(lambda: cache_auth.load_value(folder, entry), args.repeat)
        data = path.read_bytes()
        t_sha = _best(lambda: hashlib.sha256(data).digest(), args.repeat)
    gb = size / 1e9
    print(f"value.pkl: {size / 1e6:.1f} MB; write_entry (pickle, SHA-256, tag) {t_write:.3f} s")
    print(f"plain load (read + pickle.loads):       {t_plain:.3f} s")
    print(f"checked load (read + SHA-256 + loads):  {t_checked:.3f} s  "
          f"(+{t_checked - t_plain:.3f} s, {100 * (t_checked / t_plain - 1):.0f} %)")
    print(f"SHA-256 of the bytes alone:             {t_sha:.3f} s  ({gb / t_sha:.2f} GB/s)")
    print(f"entry.json tag check (read_entry):      {t_tag * 1e3:.3f} ms")


if __name__ == "__main__":
    main()
