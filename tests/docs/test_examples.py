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
