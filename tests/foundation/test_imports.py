"""The package's import structure, read from the sources with ``ast``.

Reference: Python's import semantics. Importing ``pipeline.a.b`` runs
``pipeline/__init__.py``, ``pipeline/a/__init__.py`` and ``pipeline/a/b.py``, so a module's
import-time dependencies are every module named in an import statement executed when
the module is imported (at module level, in class bodies, under module-level ``if`` /
``try``), together with the packages above each of them, except the packages above the
importer itself (already being imported when it runs). A cycle in that graph is a
module that needs itself half-initialised. Tolerance: exact (no cycle, no private name
across packages).

Also checked, over every import statement (function bodies included):

* no private name (``_x``) of one subpackage is imported or read by another
  (``from pipeline.fe.passage import _node_set``, ``fe_stage._direction``);
* imports sit at module top, except the documented ones of :data:`DEFERRED_IMPORTS`.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "pipeline"


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _import_time_nodes(tree: ast.Module):
    """Import statements executed when the module is imported (not in function bodies)."""
    todo = list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        else:
            todo.extend(ast.iter_child_nodes(node))


def _targets(module: str, is_package: bool, node, known: set[str]) -> set[str]:
    """Modules of ``pipeline`` a statement makes Python import (with their packages)."""
    names = set()
    if isinstance(node, ast.Import):
        names = {a.name for a in node.names}
    else:
        base = _resolve(module, is_package, node)
        subs = {f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in known}
        # ``from pkg import submodule`` needs the submodule, not pkg's __init__ contents
        names = subs | ({base} if len(subs) < len(node.names) else set())
        if base not in names:
            names |= {base} - {".".join(module.split(".")[:k]) for k in range(1, module.count(".") + 1)}
    out = set()
    mine = module.split(".")
    ancestors = {".".join(mine[:k]) for k in range(1, len(mine))}
    for n in names:
        if not (n == "pipeline" or n.startswith("pipeline.")):
            continue
        parts = n.split(".")
        # importing pipeline.a.b runs pipeline.a's __init__ too, except when pipeline.a is
        # already being imported because it is above the importer (Python imports parents
        # first): then only a name taken from pipeline.a itself depends on its __init__
        implied = {".".join(parts[:k]) for k in range(1, len(parts))} - ancestors
        out |= (implied | {n}) & known
    return out


def _graph():
    mods = _modules()
    known = set(mods)
    graph = {}
    for name, path in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        is_pkg = path.name == "__init__.py"
        edges = set()
        for node in _import_time_nodes(tree):
            edges |= _targets(name, is_pkg, node, known)
        graph[name] = edges - {name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_cycle_detector_finds_a_planted_cycle():
    """The detector itself: a -> b -> c -> a is one cycle; d -> a is not part of it."""
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(g) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles_in_the_package():
    graph = _graph()
    assert "pipeline.fe.provider" in graph and graph["pipeline.sensors.stage"]  # the graph is real
    cycles = _cycles(graph)
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def _subpackage(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2])


def _private_uses(name: str, path: Path, known: set[str]) -> list[str]:
    tree = ast.parse(path.read_text(), str(path))
    is_pkg = path.name == "__init__.py"
    mine = _subpackage(name)
    bad, aliases = [], {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = _resolve(name, is_pkg, node)
            if not base.startswith("pipeline") or _subpackage(base) == mine:
                continue
            for a in node.names:
                full = f"{base}.{a.name}"
                if full in known:
                    aliases[a.asname or a.name] = full
                elif a.name.startswith("_") and not a.name.startswith("__"):
                    bad.append(f"{name}:{node.lineno} imports {base}.{a.name}")
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("pipeline.") and _subpackage(a.name) != mine and a.asname:
                    aliases[a.asname] = a.name
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in aliases and node.attr.startswith("_") and not node.attr.startswith("__")):
            bad.append(f"{name}:{node.lineno} reads {aliases[node.value.id]}.{node.attr}")
    return bad


def test_private_name_detector_flags_a_planted_use(tmp_path):
    src = tmp_path / "x.py"
    src.write_text("from pipeline.fe.stage import _direction\nimport pipeline.fe.stage as st\nst._route(1)\n")
    known = set(_modules())
    found = _private_uses("pipeline.sensors.x", src, known)
    assert len(found) == 2 and "_direction" in found[0] and "_route" in found[1]
    assert _private_uses("pipeline.fe.x", src, known) == []       # same subpackage: allowed


def test_no_private_name_crosses_a_subpackage():
    mods = _modules()
    known = set(mods)
    bad = [b for name, path in mods.items() for b in _private_uses(name, path, known)]
    assert not bad, "private names across subpackages:\n" + "\n".join(bad)


#: Imports inside functions that are deliberate, with the reason; every other import
#: sits at its module's top.
DEFERRED_IMPORTS = {
    # the stage registry imports the stage modules on demand: importing the runner must
    # not pull in exudyn, the FE package and matplotlib (snc --version, snc validate)
    "pipeline.runner.registry": "stage modules on demand",
    # the switch-rail candidates read the FE model's geometry; the module is also read
    # by config validation (DEFAULT_COSTS), which must not import the FE package
    "pipeline.sensors.candidates": "FE geometry only for switch-rail candidates",
}


def _function_imports(path: Path) -> list[int]:
    tree = ast.parse(path.read_text(), str(path))
    top = {id(n) for n in _import_time_nodes(tree)}
    return [n.lineno for n in ast.walk(tree)
            if isinstance(n, (ast.Import, ast.ImportFrom)) and id(n) not in top]


@pytest.mark.parametrize("area", ["faults", "fe", "sensors"])
def test_imports_at_module_top(area):
    """The redesigned subpackages import at module top (others follow as they are
    rewritten; the note of the redesign lists what remains)."""
    mods = {n: p for n, p in _modules().items() if n.startswith(f"pipeline.{area}")}
    bad = {n: _function_imports(p) for n, p in mods.items() if n not in DEFERRED_IMPORTS}
    bad = {n: lines for n, lines in bad.items() if lines}
    assert not bad, f"imports inside functions: {bad}"


SUBPACKAGES = sorted(p.parent.name for p in PACKAGE.glob("*/__init__.py") if p.parent.name != "data")


@pytest.mark.parametrize("name", SUBPACKAGES)
def test_every_subpackage_lists_its_public_names(name):
    """Each subpackage's ``__init__`` has a non-empty ``__all__`` whose names all resolve;
    a package exporting lazily (``_EXPORTS``, :mod:`pipeline.lazy`) lists every name of
    its modules' own ``__all__``, each from the module that defines it."""
    import importlib

    pkg = importlib.import_module(f"pipeline.{name}")
    names = getattr(pkg, "__all__", None)
    assert names, f"pipeline.{name} lists no public names"
    for n in names:
        assert getattr(pkg, n) is not None, n
    exports = getattr(pkg, "_EXPORTS", None)
    if exports is not None:
        for mod in sorted(set(exports.values())):
            m = importlib.import_module(f"pipeline.{name}.{mod}")
            missing = [n for n in m.__all__ if exports.get(n) != mod]
            assert not missing, f"pipeline.{name}.{mod}: {missing} not listed in pipeline.{name}"
