"""The package's import structure, read from the sources with ``ast``.

Reference: Python's import semantics. Importing ``pipeline.a.b`` runs
``pipeline/__init__.py``, ``pipeline/a/__init__.py`` and ``pipeline/a/b.py``, so a module's
import-time dependencies are every module named in an import statement executed when
the module is imported (at module level, in class bodies, under module-level ``if`` /
``try``; not under ``if TYPE_CHECKING:``, which never runs), together with the packages
above each of them, except the packages above the importer itself (already being
imported when it runs). A cycle in that graph is a
module that needs itself half-initialised. Tolerance: exact (no cycle, no private name
across packages).

Also checked, over every import statement (function bodies included):

* no private name (``_x``) of one subpackage is imported or read by another
  (``from pipeline.fe.passage import _node_set``, ``fe_stage._direction``);
* imports sit at module top in every module of the package, except the documented ones
  of :data:`DEFERRED_IMPORTS` (module -> imported module -> reason).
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


def _is_type_checking(node) -> bool:
    """``if TYPE_CHECKING:`` (or ``typing.TYPE_CHECKING``): its body never runs."""
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"))


def _module_level_nodes(tree: ast.Module, type_checking: bool = True):
    """Import statements outside function bodies (at module level, in class bodies, under
    module-level ``if`` / ``try`` / ``with``); those under ``if TYPE_CHECKING:`` only with
    ``type_checking`` (they sit at the top but never run)."""
    todo = list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        elif not type_checking and _is_type_checking(node):
            todo.extend(node.orelse)
        else:
            todo.extend(ast.iter_child_nodes(node))


def _import_time_nodes(tree: ast.Module):
    """Import statements executed when the module is imported (not in function bodies,
    not under ``if TYPE_CHECKING:``)."""
    return _module_level_nodes(tree, type_checking=False)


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


#: Imports inside functions that are deliberate: module -> {imported module: why}. Every
#: other import sits at its module's top; an entry no import uses any more fails too.
DEFERRED_IMPORTS = {
    # `snc modes` and `snc export-inp` import the receptance module and draw nothing:
    # matplotlib (~0.5 s) only where a figure is drawn
    "pipeline.fe.receptance": {
        "matplotlib": "snc modes fast: matplotlib only for a figure",
        "matplotlib.figure": "snc modes fast: matplotlib only for a figure",
    },
    "pipeline.fe.figures": {"matplotlib.figure": "snc modes fast: matplotlib only for a figure"},
    "pipeline.fe.passage_stage": {"matplotlib.figure": "snc modes fast: matplotlib only for a figure"},
    # `snc --version` and `snc --help` start in < 0.3 s (tests/docs/test_cli_usability.py,
    # scripts/bench_cli_start.py): the config schema pulls in numpy and pandas (its checks
    # build the turnout), the runner pandas and pyarrow, progress tqdm; each command
    # imports what it runs
    "pipeline.cli": {
        "pipeline.config": "snc --version fast: numpy, pandas",
        "pipeline.preflight": "snc --version fast: pandas",
        "pipeline.progress": "snc --version fast: tqdm",
        "pipeline.runner": "snc --version fast: pandas, pyarrow",
        "pipeline.runner.registry": "snc --version fast: the runner",
        "pipeline.runner.rundir": "snc --version fast: the runner",
        "pipeline.report.html": "snc --version fast: pyarrow",
        "pyarrow": "snc info without placement starts without pyarrow",
        "pyarrow.parquet": "snc info without placement starts without pyarrow",
    },
    # the stage registry imports the stage modules on demand: they import
    # pipeline.runner.stage, whose package imports the registry (a cycle at the top), and
    # importing the runner must not pull in exudyn, the FE package and matplotlib
    "pipeline.runner.registry": {
        "pipeline.fe.model_stage": "stage modules on demand",
        "pipeline.fe.passage_stage": "stage modules on demand",
        "pipeline.mbs.stage": "stage modules on demand",
        "pipeline.placement.stage": "stage modules on demand",
        "pipeline.population.stage": "stage modules on demand",
        "pipeline.sensors.stage": "stage modules on demand",
        "pipeline.track.stage": "stage modules on demand",
    },
    # the crossing's rail profiles: pipeline.contact's package import loads the contact
    # mechanics and their compiled kernels (~4 s), and the config's validation builds the
    # turnout layout, which holds the crossing geometry; its profiles wait for first use
    "pipeline.track.crossing": {
        "pipeline.contact.profiles": "config validation fast: pipeline.contact's kernels",
    },
    # optional heavy dependencies, imported where used
    "pipeline.io.serve": {  # the foxglove-sdk server (0.1 s), only for snc replay --serve
        "foxglove": "foxglove-sdk server, --serve only",
        "foxglove.websocket": "foxglove-sdk server, --serve only",
    },
    "pipeline.io.mcap_format": {  # not a dependency: only to read lz4 chunks of others' logs
        "lz4.frame": "optional lz4 chunk decompression",
    },
    "pipeline.sweep.execute": {  # the dask scheduler client, only when a sweep runs
        "distributed": "dask only when a sweep runs",
    },
    "pipeline.population.stage": {  # the dask cluster, only when a population runs on > 1 worker
        "distributed": "dask only when a population runs on workers",
    },
}


def _function_imports(path: Path, module: str, known: set[str]) -> list[tuple[int, str]]:
    """(line, imported module) of every import statement inside a function body; a
    ``from pkg import name`` names ``pkg.name`` when that is a module, else ``pkg``."""
    tree = ast.parse(path.read_text(), str(path))
    top = {id(n) for n in _module_level_nodes(tree)}
    out = []
    for n in ast.walk(tree):
        if not isinstance(n, (ast.Import, ast.ImportFrom)) or id(n) in top:
            continue
        if isinstance(n, ast.Import):
            out += [(n.lineno, a.name) for a in n.names]
            continue
        base = _resolve(module, path.name == "__init__.py", n)
        for a in n.names:
            out.append((n.lineno, f"{base}.{a.name}" if f"{base}.{a.name}" in known else base))
    return sorted(set(out))


def test_function_import_detector_finds_planted_ones(tmp_path):
    """Imports in functions and methods are found, with their modules; those at the
    top, in class bodies and under ``if TYPE_CHECKING:`` are not."""
    src = tmp_path / "x.py"
    src.write_text("from typing import TYPE_CHECKING\nimport os\nif TYPE_CHECKING:\n"
                   "    from pipeline.config import Config\n"
                   "class A:\n    import json\n    def f(self):\n        import exudyn as exu\n"
                   "def g():\n    from pipeline.track import turnout\n    from pipeline.fe import x\n")
    found = _function_imports(src, "pipeline.mbs.x", set(_modules()))
    assert found == [(8, "exudyn"), (10, "pipeline.track.turnout"), (11, "pipeline.fe")]
    tree = ast.parse(src.read_text())
    assert [n.lineno for n in _import_time_nodes(tree)] and 4 not in [
        n.lineno for n in _import_time_nodes(tree)]  # TYPE_CHECKING imports never run


def test_imports_at_module_top():
    """Every module of the package imports at its top, except :data:`DEFERRED_IMPORTS`
    (each with its reason); no entry is stale."""
    mods = _modules()
    known = set(mods)
    allowed = {m: set(d) for m, d in DEFERRED_IMPORTS.items()}
    bad, used = [], set()
    for name, path in mods.items():
        for line, target in _function_imports(path, name, known):
            if target in allowed.get(name, ()):
                used.add((name, target))
            else:
                bad.append(f"{name}:{line} imports {target}")
    assert not bad, "imports inside functions:\n" + "\n".join(bad)
    stale = sorted(f"{m}: {t}" for m, ts in allowed.items() for t in ts if (m, t) not in used)
    assert not stale, "exceptions no import uses: " + "; ".join(stale)
    assert all(DEFERRED_IMPORTS[m][t] for m in DEFERRED_IMPORTS for t in DEFERRED_IMPORTS[m])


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
