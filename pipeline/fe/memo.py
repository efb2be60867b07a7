"""Results computed from a typed config, memoised by a content hash of its sections.

A config section enters as the typed object; its key is :func:`config_digest`, the
SHA-256 of the canonical JSON (:func:`pipeline.config.loader.canonical_json`, the form
the runner's stage hashes use) of the sections' plain data
(:func:`pipeline.config.fields.to_dict`). Two configs with equal sections share an
entry; nothing is re-parsed or re-validated.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from typing import Any, Callable

from pipeline.config.fields import to_dict
from pipeline.config.loader import canonical_json

__all__ = ["config_digest", "ConfigMemo"]


def config_digest(config, sections) -> str:
    """SHA-256 (hex) of the named sections of a typed config.

    Parameters
    ----------
    config : Config
    sections : iterable of str
        Dotted section names ("track", "turnout.sleepers", "mbs").

    Returns
    -------
    str
        Digest of the canonical JSON of {name: to_dict(section)}; equal for equal
        section contents, whatever else the configs hold.
    """
    data = {}
    for name in sections:
        obj = config
        for part in name.split("."):
            obj = getattr(obj, part)
        data[name] = to_dict(obj)
    return hashlib.sha256(canonical_json(data).encode()).hexdigest()


class ConfigMemo:
    """A bounded least-recently-used memo: ``get(key, compute)`` returns the value stored
    for ``key`` (any hashable, e.g. a :func:`config_digest` with further arguments),
    computing it with ``compute()`` on a miss. The stored object itself is returned:
    callers that hand it on copy it."""

    def __init__(self, maxsize: int = 8):
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize}")
        self.maxsize = int(maxsize)
        self._entries: OrderedDict = OrderedDict()

    def get(self, key, compute: Callable[[], Any]):
        """The value for ``key``, computed by ``compute()`` if it is not stored."""
        if key in self._entries:
            self._entries.move_to_end(key)
            return self._entries[key]
        value = compute()
        self._entries[key] = value
        while len(self._entries) > self.maxsize:
            self._entries.popitem(last=False)
        return value

    def clear(self) -> None:
        """Drop every entry."""
        self._entries.clear()

    def __len__(self) -> int:
        return len(self._entries)
