"""The per-process object memo of sweep workers (pipeline.runner.memo).

References: the memo's contract: off by default (every call makes anew), on: one make
per key, least recently used dropped first at capacity; cache-entry pickles keyed by
real path and file stamp, so a symbolic link to the entry shares the object and a
rewritten file is loaded again.
"""

from __future__ import annotations

import os
import pickle

import pytest

from pipeline.runner import memo


@pytest.fixture(autouse=True)
def _memo_off_after():
    yield
    memo.disable()


def test_off_by_default_makes_every_time():
    calls = []
    assert memo.capacity() == 0
    for _ in range(3):
        memo.get_or_make("k", lambda: calls.append(1) or len(calls))
    assert len(calls) == 3


def test_on_makes_once_per_key_and_drops_least_recently_used():
    calls = []

    def make(tag):
        return lambda: calls.append(tag) or object()

    memo.enable(2)
    a = memo.get_or_make("a", make("a"))
    b = memo.get_or_make("b", make("b"))
    assert memo.get_or_make("a", make("a")) is a          # hit; "a" now most recent
    memo.get_or_make("c", make("c"))                       # drops "b", the least recent
    assert memo.get_or_make("a", make("a")) is a
    assert memo.get_or_make("b", make("b")) is not b       # made again
    assert calls == ["a", "b", "c", "b"]
    with pytest.raises(ValueError, match="capacity"):
        memo.enable(-1)


def test_load_pickle_shares_through_links_and_reloads_a_rewritten_file(tmp_path):
    path = tmp_path / "entry" / "value.pkl"
    path.parent.mkdir()
    path.write_bytes(pickle.dumps({"x": [1, 2, 3]}))
    os.symlink(path.parent, tmp_path / "link", target_is_directory=True)
    assert memo.load_pickle(path) is not memo.load_pickle(path)   # off: plain loads
    memo.enable(4)
    first = memo.load_pickle(path)
    assert memo.load_pickle(tmp_path / "link" / "value.pkl") is first
    st = path.stat()
    path.write_bytes(pickle.dumps({"x": [4]}))
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    assert memo.load_pickle(path) == {"x": [4]}
