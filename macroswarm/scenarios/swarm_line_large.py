"""``line-large``: ``n`` drones (``--set n=10000``) line up through the leader.

The large counterpart of ``line`` (see :mod:`._formation_large`): followers fill the two halves
of a line along x, ``spacing`` metres apart, with the scalable ``tree`` allocation by default.
After failures the survivors keep their order along the line (``keep_order``).
"""

from __future__ import annotations

from typing import Any

from ._formation_large import build_large, large_params, large_scenario
from .registry import Param, register


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    from ..swarm.pattern import Line

    return build_large(p, Line(p["spacing"]))


params = large_params(spacing=Param(20.0, "distance between neighbours on the line, m", float))

SCENARIO = register(
    large_scenario(
        "line-large",
        "n drones (default 1000) line up, O(K) slot allocation (pattern formation)",
        params,
        build,
    )
)
