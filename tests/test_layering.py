"""The package's layers import one way only (DESIGN.md, "Package layout"), and its modules in
no loop.

Every ``import`` / ``from ... import`` inside ``macroswarm/<layer>/`` (module level or inside a
function) is read from the source with ``ast`` and checked against what the layer may use; the
same imports, module by module, must form no cycle outside ``core/``. Docstring examples are
not imports and are not checked.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import macroswarm

ROOT = Path(macroswarm.__file__).resolve().parent
BASE = {"files"}  # stdlib + numpy helpers every layer may use

ALLOWED: dict[str, set[str]] = {
    "core": set(),
    "lib": {"core"},
    "swarm": {"core", "lib"},
    "engine": {"core"},
    "metrics": {"core"},  # metrics never import sim: Frame is metrics' own type
    "sim": {"core", "engine", "metrics"},  # sim builds the Frame it hands to the metrics
    "scenarios": {"core", "lib", "swarm", "engine", "sim", "metrics"},
    "viz": {"core", "lib", "engine", "sim", "metrics"},
    "experiments": {"core", "lib", "swarm", "engine", "sim", "metrics", "scenarios", "viz"},
    "runtime": {"core", "lib", "swarm", "engine", "metrics", "scenarios", "viz"},
    # learning sits on the simulator and the scenarios; only the CLI imports it
    "learn": {"core", "lib", "swarm", "engine", "sim", "metrics", "scenarios", "experiments"},
}
"""layer → the layers it may import (besides itself and :data:`BASE`). ``cli`` may import all."""


def _layer_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "macroswarm" else None


def _import_nodes(path: Path) -> list[tuple[int, str, list[str]]]:
    """``(line, module, names)`` of every import in ``path`` (relative ones resolved; ``names``:
    what a ``from`` import takes, empty for ``import m``)."""
    rel = path.relative_to(ROOT.parent).with_suffix("")
    package = list(rel.parts[:-1])
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod, [a.name for a in node.names]))
    return out


def _imports(path: Path) -> list[tuple[int, str]]:
    return [(line, mod) for line, mod, _ in _import_nodes(path)]


def _module_of(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    return ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)


def _module_graph() -> dict[str, set[str]]:
    """Every module of the package outside ``core/`` → the modules of the package it imports
    (``from pkg import sub`` imports the submodule ``sub``; a name that is not a module, the
    package ``pkg`` itself)."""
    paths = {_module_of(p): p for p in sorted(ROOT.rglob("*.py"))}
    graph: dict[str, set[str]] = {}
    for name, path in paths.items():
        if _layer_of(name) == "core":
            continue
        deps: set[str] = set()
        for _, mod, names in _import_nodes(path):
            subs = {f"{mod}.{n}" for n in names if f"{mod}.{n}" in paths}
            deps |= subs
            if len(subs) < len(names) or not names:
                deps.add(mod)
        graph[name] = {d for d in deps if d in paths and d != name and _layer_of(d) != "core"}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle ``[a, b, ..., a]`` through each strongly connected group of ``graph``."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[set[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = set()
            while True:
                w = stack.pop()
                group.add(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(group)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    out = []
    for group in groups:  # the shortest way from the group's first module back to it
        start = min(group)
        paths = {start: [start]}
        todo = [start]
        while todo:
            v = todo.pop(0)
            if start in graph[v]:
                out.append(paths[v] + [start])
                break
            for w in sorted(graph[v] & group):
                if w not in paths:
                    paths[w] = paths[v] + [w]
                    todo.append(w)
    return out


def _layers() -> list[str]:
    return sorted(p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists())


def test_every_layer_has_a_rule():
    assert set(_layers()) <= set(ALLOWED), "a new package needs its place in ALLOWED"


@pytest.mark.parametrize("layer", _layers())
def test_imports_go_one_way(layer):
    bad = []
    for path in sorted((ROOT / layer).rglob("*.py")):
        for line, mod in _imports(path):
            used = _layer_of(mod)
            if used is None or used == layer or used in BASE or used in ALLOWED[layer]:
                continue
            bad.append(f"{path.relative_to(ROOT.parent)}:{line} imports {mod}")
    assert not bad, f"{layer} may import only {sorted(ALLOWED[layer])}:\n" + "\n".join(bad)


def test_the_checker_resolves_relative_imports(tmp_path, monkeypatch):
    pkg = tmp_path / "macroswarm" / "sim"
    pkg.mkdir(parents=True)
    (pkg / "x.py").write_text("from ..core import rep\nfrom . import y\nimport macroswarm.cli\n")
    monkeypatch.setattr(f"{__name__}.ROOT", tmp_path / "macroswarm")
    mods = [m for _, m in _imports(pkg / "x.py")]
    assert mods == ["macroswarm.core", "macroswarm.sim", "macroswarm.cli"]


def test_no_import_cycle_outside_core():
    cycles = _cycles(_module_graph())
    assert not cycles, "import cycles (break each by moving what both sides need):\n" + "\n".join(
        " -> ".join(c) for c in cycles
    )


def test_the_cycle_search_names_a_cycle(tmp_path, monkeypatch):
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e2"}, "e2": set()}
    assert _cycles(graph) == [["a", "b", "c", "a"]]
    assert _cycles({"x": {"y"}, "y": set()}) == []
    pkg = tmp_path / "macroswarm" / "sim"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("from .x import f\n")
    (pkg / "x.py").write_text("def f():\n    from . import y\n")  # a lazy import counts
    (pkg / "y.py").write_text("from .x import f\nfrom ..core import rep\n")
    monkeypatch.setattr(f"{__name__}.ROOT", tmp_path / "macroswarm")
    assert _cycles(_module_graph()) == [
        ["macroswarm.sim.x", "macroswarm.sim.y", "macroswarm.sim.x"]
    ]
