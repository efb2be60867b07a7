"""Lazy package exports: a package lists its public names without importing them all.

A subpackage whose modules pull in heavy or far-reaching dependencies (the sensors
stage imports the FE package and the runner; the MBS imports exudyn) still lists every
public name in its ``__init__``; :func:`lazy_exports` returns the module-level
``__getattr__`` and ``__dir__`` (PEP 562) that import a name's module on first use.
"""

from __future__ import annotations

import importlib
from typing import Callable, Mapping

__all__ = ["lazy_exports"]


def lazy_exports(package: str, names: Mapping[str, str]) -> tuple[Callable, Callable]:
    """``(__getattr__, __dir__)`` for ``package`` serving each public name from its module.

    ``names`` maps a public name to the submodule (relative to ``package``) defining it.
    """
    def __getattr__(name: str):
        try:
            module = names[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        return getattr(importlib.import_module(f"{package}.{module}"), name)

    def __dir__():
        return sorted(names)
    return __getattr__, __dir__
