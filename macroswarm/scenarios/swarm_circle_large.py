"""``circle-large``: ``n`` drones (``--set n=10000``) form a ring through the leader.

The large counterpart of ``circle`` (see :mod:`._formation_large`). Arcs between neighbours on
the circle are ``spacing`` metres whatever the size (a fixed radius would pack 10 000 drones
centimetres apart). Scalable ``tree`` allocation by default.

Where the leader is (``anchor``):

* ``"rim"`` (default): the leader is on the ring, at its north point, and the ring lies south
  of it (:class:`~macroswarm.swarm.pattern.Circle` with ``anchor="rim"``): the ``n`` drones
  share the circle evenly, radius ``n × spacing / 2π``. The formed ring is a chain of
  neighbours through the leader, so every follower stays in its reach: nobody is ``lost``, and
  after failures the survivors close the ring with the slots of the shape for their number,
  keeping their order around it (``keep_order``: consecutive ranks are neighbours on the
  formed ring), so each moves a few slots rather than across the ring.
* ``"centre"``: the paper's ``centeredCircle``, the leader at the centre and follower ``i`` of
  ``m`` at angle ``2π·i/m``, radius ``m × spacing / 2π``. Once the radius is more than the
  range (from about 42 followers at the defaults: 42 × 30 m / 2π = 200 m), the formed circle
  is out of the leader's reach: the followers hold their slots by dead reckoning and all count
  as ``lost``, and a membership change (``failure_fraction``) is not heard, so the survivors
  keep the slots of the first allocation and the circle keeps its gaps.
"""

from __future__ import annotations

import math
from typing import Any

from ._formation_large import build_large, large_params, large_scenario
from .registry import Param, register


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    from ..swarm.pattern import Circle

    if p["anchor"] == "rim":
        # consecutive ranks are neighbours on the formed ring: after failures the survivors
        # keep their order (keep_order, TreeRanked(keep_order=True))
        ring = Circle(p["n"] * p["spacing"] / (2 * math.pi), anchor="rim")
        return build_large(p, ring)
    return build_large(p, Circle((p["n"] - 1) * p["spacing"] / (2 * math.pi)))


params = large_params(
    spacing=Param(30.0, "arc distance between neighbours on the circle, m", float, min=0.0),
    anchor=Param(
        "rim",
        "where the leader is: 'rim' (on the ring, in reach of it however wide) or 'centre' "
        "(the paper's centeredCircle; out of reach once wider than the range)",
        str,
        choices=("rim", "centre"),
    ),
)

SCENARIO = register(
    large_scenario(
        "circle-large",
        "n drones (default 1000) form a ring through the leader, O(K) slot allocation "
        "(pattern formation)",
        params,
        build,
    )
)
