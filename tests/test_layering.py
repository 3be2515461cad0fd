"""The package's layers import one way only (DESIGN.md, "Package layout").

Every ``import`` / ``from ... import`` inside ``macroswarm/<layer>/`` (module level or inside a
function) is read from the source with ``ast`` and checked against what the layer may use.
Docstring examples are not imports and are not checked.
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
    "sim": {"core", "engine"},
    "metrics": {"core", "engine", "sim"},
    "scenarios": {"core", "lib", "swarm", "engine", "sim", "metrics"},
    "viz": {"core", "lib", "engine", "sim", "metrics"},
    "experiments": {"core", "lib", "swarm", "engine", "sim", "metrics", "scenarios", "viz"},
    "runtime": {"core", "lib", "swarm", "engine", "sim", "metrics", "scenarios", "viz"},
}
"""layer → the layers it may import (besides itself and :data:`BASE`). ``cli`` may import all."""


def _layer_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "macroswarm" else None


def _imports(path: Path) -> list[tuple[int, str]]:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    package = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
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
