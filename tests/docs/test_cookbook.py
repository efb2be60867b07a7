"""Every snippet of docs/cookbook.md runs: the fenced ``python`` blocks are taken from
the page and executed, each in a fresh namespace, against the small run
(tests/docs/conftest.py), with ``Path("datasets/default")`` pointed at it."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

COOKBOOK = Path(__file__).resolve().parents[2] / "docs" / "cookbook.md"
RUN_PLACEHOLDER = 'Path("datasets/default")'
BLOCKS = re.findall(r"^```python\n(.*?)^```$", COOKBOOK.read_text(encoding="utf-8"), flags=re.S | re.M)


def test_the_cookbook_has_its_snippets():
    """pandas, polars, DuckDB and MCAP snippets, each on the run placeholder."""
    assert len(BLOCKS) >= 9
    text = "\n".join(BLOCKS)
    for lib in ("import pandas", "import polars", "import duckdb", "from mcap.reader", "from pipeline.io import replay"):
        assert lib in text, lib
    assert all(RUN_PLACEHOLDER in b for b in BLOCKS)


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_snippet_runs(index, small_run, tmp_path, monkeypatch):
    code = BLOCKS[index].replace(RUN_PLACEHOLDER, f"Path({str(small_run)!r})")
    monkeypatch.chdir(tmp_path)            # a snippet writes nothing; if it did, not into the repo
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, f"cookbook snippet {index + 1}", "exec"), {"__name__": "__cookbook__"})
    assert out.getvalue().strip(), "a snippet shows its result"
    assert not any(tmp_path.iterdir())
