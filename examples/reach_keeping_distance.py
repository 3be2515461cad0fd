"""The paper's flocking example (Sect. 4.4): reach a point keeping a distance from each other.

    rep(Point2D.Zero) {
      v => (goTo(Point2D(x, y)) +
           separation(v, OneHopNeighbourhoodWithinRange(k))).normalize
    }

"the nodes try to reach the position (x, y) while maintaining a distance of k meters from one
another". ``separation(..., weighting="inverse_distance")`` pushes hardest from the nearest
neighbour (Reynolds' rule); ``weighting="reference"`` is the reference's plain mean. Run:
``python examples/reach_keeping_distance.py``.
"""

from __future__ import annotations

import numpy as np

from macroswarm.core import ZERO, normalize, rep
from macroswarm.sim import Simulation
from macroswarm.sim.world import deployments
from macroswarm.swarm.flocking import OneHopNeighbourhoodWithinRange, separation
from macroswarm.swarm.movement import go_to

X, Y, K = 80.0, 60.0, 10.0


def program():
    """The listing."""
    near = OneHopNeighbourhoodWithinRange(K)
    return rep(
        ZERO,
        lambda v: normalize(go_to((X, Y)) + separation(v, near, weighting="inverse_distance")),
    )


def main(quick: bool = False) -> dict[str, float]:
    """Run 25 drones for 300 s (150 s when ``quick``).

    Returns:
        ``centroid_to_goal`` (largest distance of a replica's centre from (x, y), m: 13 at
        300 s, still closing in — the crowd packs against the pull), ``min_distance`` (closest
        pair at the end, m), ``mean_nearest`` (mean nearest-neighbour distance, m: a little
        under ``k``, where separation balances the pull toward the goal).
    """
    duration = 150.0 if quick else 300.0
    sim = Simulation(
        program, deployments.grid((0, 0), (40, 40), step=10, jitter=2), replicas=2, radius=40.0
    )
    p = sim.run(duration).positions[-1]  # (B, N, 3)
    d = np.linalg.norm(p[:, :, None] - p[:, None], axis=-1) + np.eye(p.shape[1]) * 1e9
    centre = np.linalg.norm(p.mean(axis=1) - [X, Y, 0.0], axis=-1)
    return {
        "centroid_to_goal": float(centre.max()),
        "min_distance": float(d.min()),
        "mean_nearest": float(d.min(axis=-1).mean()),
    }


if __name__ == "__main__":
    print(main())
