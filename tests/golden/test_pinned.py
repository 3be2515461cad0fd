"""Results pinned before the restructure stay the same (numpy exactly, JAX within 1e-9)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import pin  # noqa: E402

PINNED = dict(np.load(pin.PINNED))
SCENARIOS = sorted({k.split("/")[0] for k in PINNED if not k.startswith("lib/")})


def _compare(got: dict[str, np.ndarray], prefix: str, atol: float) -> None:
    want = {k: v for k, v in PINNED.items() if k.startswith(prefix)}
    assert sorted(got) == sorted(want), "recorded columns changed"
    for k in sorted(want):
        np.testing.assert_allclose(got[k], want[k], rtol=0, atol=atol, err_msg=k)


def test_every_builtin_scenario_is_pinned():
    from macroswarm.scenarios import scenarios

    # scenarios registered by users (a docs snippet, a test) are not the package's own; the
    # "large" ones (thousands of drones) are measured by bench/bench_formations.py, not pinned
    builtin = [
        n
        for n, sc in scenarios().items()
        if sc.build.__module__.startswith("macroswarm.") and "large" not in sc.tags
    ]
    assert sorted(builtin) == SCENARIOS


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenario_numpy(name):
    _compare(pin.scenario_arrays(name), f"{name}/", atol=0.0)


def test_lib_numpy():
    _compare(pin.lib_arrays(), "lib/", atol=0.0)


def test_lib_jax():
    pytest.importorskip("jax")
    _compare(pin.lib_arrays("jax"), "lib/", atol=1e-9)


@pytest.mark.parametrize("name", ["v-shape", "flocking-toy", "consensus"])
def test_scenario_jax(name):
    pytest.importorskip("jax")
    if name not in SCENARIOS:
        pytest.skip(f"{name} not registered")
    _compare(pin.scenario_arrays(name, "jax"), f"{name}/", atol=1e-9)
