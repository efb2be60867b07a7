"""The per-process object memo of sweep workers (pipeline.runner.memo).

References: the memo's contract: off by default (every call makes anew), on: one make
per key, least recently used dropped first at capacity; cache-entry pickles keyed by
real path and file stamp (pipeline.runner.cache_auth.load_value), so a symbolic link to
the entry shares the object and a rewritten file is loaded again.
"""

from __future__ import annotations

import os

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


def test_cached_values_share_through_links_and_reload_a_rewritten_file(tmp_path, monkeypatch):
    """pipeline.runner.cache_auth.load_value memoises a checked value by the file's real
    path and stamp: a link to the entry shares the object, a rewritten file (new digest
    in its authenticated entry) is checked and loaded again."""
    from pipeline.runner import cache_auth

    monkeypatch.setenv(cache_auth.KEY_ENV, str(tmp_path / "key" / "cache.key"))
    folder = tmp_path / "entry"
    folder.mkdir()
    entry = cache_auth.write_entry(folder, "s", "h", {"outputs": []}, {"x": [1, 2, 3]})
    os.symlink(folder, tmp_path / "link", target_is_directory=True)
    assert cache_auth.load_value(folder, entry) is not cache_auth.load_value(folder, entry)  # off
    memo.enable(4)
    first = cache_auth.load_value(folder, entry)
    assert first == {"x": [1, 2, 3]}
    assert cache_auth.load_value(tmp_path / "link", entry) is first
    path = folder / "value.pkl"
    st = path.stat()
    new = cache_auth.write_entry(folder, "s", "h", {"outputs": []}, {"x": [4]})
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))  # same mtime: change time and digest differ
    assert cache_auth.load_value(folder, new) == {"x": [4]}
