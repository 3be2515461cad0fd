"""The paper's composition example (Sect. 4.3): explore while avoiding obstacles.

    (maintainVelocity(browian()) + obstacleAvoidance(sense("obs"))).normalize

"the nodes will explore the environment, while avoiding any obstacles perceived through a
sensor": a random heading kept for a while (``maintain_trajectory`` of ``brownian``) plus the
push away from near obstacles, normalised. The simulator's ``obstacles`` sensor gives the
vector to the nearest edge of each disc. A gentle pull back to the centre keeps the walkers
in the arena. Run: ``python examples/explore_avoiding_obstacles.py``.
"""

from __future__ import annotations

import numpy as np

from macroswarm.core import mux, norm, normalize, sense
from macroswarm.sim import Environment, Obstacles, Simulation
from macroswarm.sim.world import deployments
from macroswarm.swarm.movement import brownian, go_to, maintain_trajectory, obstacle_avoidance

CENTRES = np.array([[60.0, 60.0], [140.0, 60.0], [60.0, 140.0], [140.0, 140.0]])
RADIUS = 15.0
ARENA = np.array([100.0, 100.0, 0.0])


def program():
    """The listing, plus a return to the arena when a walker strays beyond 100 m."""
    wander = maintain_trajectory(brownian, 15.0)
    push = obstacle_avoidance(sense("obstacles"), 20.0, 5.0, sense("obstacles_mask"))
    home = mux(norm(sense("position") - ARENA) > 100.0, go_to(ARENA) * 2.0, 0.0 * wander)
    return normalize(wander + push + home)


def main(quick: bool = False) -> dict[str, float]:
    """Run 16 walkers among 4 discs for 600 s (100 s when ``quick``).

    Returns:
        ``min_clearance`` (closest approach of a walker to an obstacle's edge, m: > 0, nobody
        enters), ``mean_displacement`` (mean distance from the start at the end, m).
    """
    duration = 100.0 if quick else 600.0
    sim = Simulation(
        program,
        deployments.grid((85, 85), (115, 115), step=10, jitter=1),
        replicas=2,
        radius=50.0,
        environment=Environment(obstacles=Obstacles(CENTRES, radii=RADIUS)),
    )
    res = sim.run(duration)
    p = res.positions  # (T, B, N, 3)
    c = np.concatenate([CENTRES, np.zeros((len(CENTRES), 1))], axis=1)
    gap = np.linalg.norm(p[..., None, :] - c, axis=-1) - RADIUS
    disp = np.linalg.norm(p[-1] - res.initial_positions, axis=-1)
    return {"min_clearance": float(gap.min()), "mean_displacement": float(disp.mean())}


if __name__ == "__main__":
    print(main())
