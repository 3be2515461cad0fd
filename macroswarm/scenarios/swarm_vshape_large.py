"""``v-shape-large``: ``n`` drones (``--set n=10000``) form a V behind the leader.

The large counterpart of ``v-shape`` (see :mod:`._formation_large` for the lattice, its
density and the defaults): a V of ``spacing`` metres per slot, ``opening`` degrees between the
arms, oriented by the leader's heading, with the scalable ``tree`` allocation by default.
After failures the survivors keep their order along the V (``keep_order``: compacted along the
chain from one arm's tip through the leader to the other's; with ``arms=alternating``, whose
consecutive ranks lie on opposite arms, the tree is ranked afresh). ``--set eager=true``
flies the survivors to their new slots as soon as they have counted them, each arm from its
tip (``TreeRanked(eager=True)``): 300 drones re-form after 30 % failures in 1.26–1.27 × the
travel-time bound, against 1.83–2.13 × by default (``bench/results/reform_bound.md``).
"""

from __future__ import annotations

import math
from typing import Any

from ._formation_large import build_large, large_params, large_scenario
from .registry import Param, register


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    from ..swarm.pattern import VShape

    v = VShape(p["spacing"], math.radians(p["opening"]), p["arms"])
    # the survivors keep their order along the V (keep_order) only with arms by halves
    return build_large(p, v, keep_order=v.rank_order == "halves")


params = large_params(
    spacing=Param(30.0, "distance between slots of an arm, m", float, min=0.0),
    opening=Param(90.0, "angle between the arms, degrees", float, min=0.0, max=180.0),
    arms=Param(
        "halves",
        "'halves' (reference) or 'alternating' ranks",
        str,
        choices=("halves", "alternating"),
    ),
)

SCENARIO = register(
    large_scenario(
        "v-shape-large",
        "n drones (default 1000) form a V, O(K) slot allocation (pattern formation)",
        params,
        build,
    )
)
