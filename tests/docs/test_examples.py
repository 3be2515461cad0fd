"""Every example in examples/ runs (quick mode) and reports its metrics."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted(p for p in (ROOT / "examples").glob("*.py") if not p.name.startswith("_"))


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(f"example_{path.stem}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def test_there_are_examples():
    assert EXAMPLES, "examples/ holds no example"


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(path: Path):
    mod = _load(path)
    assert hasattr(mod, "main"), f"{path.name} must define main(quick: bool = False)"
    metrics = mod.main(quick=True)
    assert isinstance(metrics, dict) and metrics, f"{path.name}: main() must return its metrics"
    for k, v in metrics.items():
        if isinstance(v, float):
            assert not math.isnan(v), f"{path.name}: metric {k} is NaN"


PUBLIC = ("core", "lib", "swarm", "sim", "metrics", "scenarios", "experiments", "viz", "learn")


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_uses_only_the_public_api(path: Path):
    """Examples are scripts over the public API: no private module, no scenario module (the
    scenarios are reached through the registry, ``macroswarm.scenarios.find``)."""
    import ast

    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] != "macroswarm":
                continue
            assert len(parts) >= 2 and parts[1] in PUBLIC, f"{path.name}: imports {name}"
            assert not any(p.startswith("_") for p in parts), f"{path.name}: imports {name}"
            assert parts[1] != "scenarios" or len(parts) == 2, f"{path.name}: imports {name}"
