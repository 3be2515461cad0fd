"""Shared fixtures of the experiment tests: small experiments and a throw-away scenario."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from macroswarm.core import ZERO
from macroswarm.scenarios import registry
from macroswarm.scenarios.registry import Param, Scenario

FLAKY = "test-sweep-flaky"


def _flaky_build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """A 4-device swarm that stands still; x = 3 fails when run with several seeds (so only
    inside a batch, not while planning), x = 4 fails always."""
    from macroswarm.sim import Simulation

    if p["x"] == 4.0 or (p["x"] == 3.0 and p["replicas"] > 1):
        raise ValueError(f"x = {p['x']:g} is broken on purpose")
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])

    def program() -> Any:
        return ZERO

    def spread(frame: Any, xp: Any) -> Any:
        return frame.positions[..., 0].std(axis=-1) + p["x"] * 0

    sim = Simulation(
        program,
        pos,
        replicas=p["replicas"],
        seed=p["seed"],
        radius=2.0,
        loss=p["loss"],
        backend=p["backend"],
    )
    return sim, {"metrics": {"spread": spread}}


@pytest.fixture
def flaky_scenario():
    """Register the flaky scenario for one test, then remove it again."""
    sc = Scenario(
        name=FLAKY,
        summary="test only",
        params={"x": Param(0.0, "which cell", float), "loss": Param(0.0, "D", float, 0, 1)},
        build=_flaky_build,
        duration=5.0,
    )
    registry.scenarios()
    registry._REGISTRY[FLAKY] = sc
    yield FLAKY
    registry._REGISTRY.pop(FLAKY, None)
