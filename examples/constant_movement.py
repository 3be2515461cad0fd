"""The paper's first movement listing (Sect. 4.3): a constant field moves the whole swarm.

    Vector(2.5, 0, 0) // a constant field which is the same for all the agents

Every device reads the same vector as its velocity: the swarm translates to the right at
2.5 m/s, keeping its shape. Run: ``python examples/constant_movement.py``.
"""

from __future__ import annotations

import numpy as np

from macroswarm.core import vec
from macroswarm.sim import Simulation
from macroswarm.sim.world import deployments


def program():
    """The listing: one constant vector, m/s."""
    return vec(2.5, 0.0, 0.0)


def main(quick: bool = False) -> dict[str, float]:
    """Run 16 drones for 40 s (10 s when ``quick``).

    Returns:
        ``displacement_x`` (mean distance moved along x, m: 2.5 m/s × duration),
        ``shape_change`` (largest change of a pairwise distance, m: 0 for a rigid motion).
    """
    duration = 10.0 if quick else 40.0
    sim = Simulation(
        program, deployments.grid((0, 0), (30, 30), step=10, jitter=2), radius=20.0, max_speed=3.0
    )
    res = sim.run(duration)
    start, p = res.initial_positions[0], res.positions[-1, 0]  # (N, 3)
    dx = float((p[:, 0] - start[:, 0]).mean())
    pair = lambda q: np.linalg.norm(q[:, None] - q[None], axis=-1)  # noqa: E731
    change = float(np.abs(pair(p) - pair(start)).max())
    return {"displacement_x": dx, "shape_change": change}


if __name__ == "__main__":
    print(main())
