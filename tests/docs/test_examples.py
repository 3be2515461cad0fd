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


RUN_ELSEWHERE = {
    "learn_flocking.py": "tests/learn/test_learned.py runs its main(quick=True) and asserts the "
    "targets it reports (order, spacing, no collision on unseen seeds and a 4x swarm)",
}
"""Examples whose ``main(quick=True)`` another test runs (and checks more closely): the file
name → which test, so that the suite does not train the same policy twice."""


def test_examples_run_elsewhere_are_run_there():
    for name, why in RUN_ELSEWHERE.items():
        test = ROOT / why.split()[0]
        assert (ROOT / "examples" / name).exists() and test.exists(), name
        assert f"examples/{name}" in test.read_text() or name[:-3] in test.read_text(), (name, why)


@pytest.mark.parametrize(
    "path",
    [p for p in EXAMPLES if p.name not in RUN_ELSEWHERE],
    ids=[p.stem for p in EXAMPLES if p.name not in RUN_ELSEWHERE],
)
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
