"""``circle-large``: ``n`` drones (``--set n=10000``) form a circle around the leader.

The large counterpart of ``circle`` (see :mod:`._formation_large`): follower ``i`` of ``m``
sits at angle ``2π·i/m``; the circle's radius is ``m × spacing / 2π``, so that neighbours on it
are ``spacing`` metres apart whatever the size (a fixed radius would pack 10 000 drones
centimetres apart). Scalable ``tree`` allocation by default.

The leader sits at the centre. Once the radius is more than the range (from about 42
followers at the defaults: 42 × 30 m / 2π = 200 m), the formed circle is out of the leader's
reach: the followers hold their slots by dead reckoning and all count as ``lost``, and a
membership change (``failure_fraction``) is not heard, so the survivors keep the slots of
the first allocation (``in_slot`` measures against each follower's own slot, so it stays 1
over a circle with gaps).
"""

from __future__ import annotations

import math
from typing import Any

from ._formation_large import LARGE_COLUMNS, LARGE_METRICS, build_large, large_params
from .registry import Param, Scenario, register


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    from ..swarm.pattern import Circle

    return build_large(p, Circle((p["n"] - 1) * p["spacing"] / (2 * math.pi)))


params = large_params(
    spacing=Param(30.0, "arc distance between neighbours on the circle, m", float)
)

SCENARIO = register(
    Scenario(
        name="circle-large",
        summary="n drones (default 1000) form a circle, O(K) slot allocation (pattern formation)",
        params=params,
        build=build,
        metrics=LARGE_METRICS,
        columns=LARGE_COLUMNS,
        duration=600.0,
        tags=("pattern", "large"),
    )
)
