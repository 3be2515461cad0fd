"""The paper's branching listing (Sect. 4.6): two groups, each aligned with its own leader.

    def alignVelocity(id: Int) =
      alighWithLeader(id == mid(), rep(browian())(x => x))
    branch(mid() < 50) { alignVelocity(0) } { alignVelocity(50) }

"creates two groups, each of which follows a certain velocity dictated by the leaders (0 and
50)". Inside each branch only the devices of that branch are neighbours. Run:
``python examples/two_groups.py``.
"""

from __future__ import annotations

import numpy as np

from macroswarm.core import branch, mid, rep
from macroswarm.sim import Simulation
from macroswarm.sim.world import deployments
from macroswarm.swarm.leader import align_with_leader
from macroswarm.swarm.movement import brownian

N = 100  # a 10 × 10 lattice: ids 0..49 are the lower five rows


def align_velocity(leader_id: int):
    """The listing's ``alignVelocity``."""
    return align_with_leader(leader_id == mid(), rep(brownian(), lambda x: x))


def program():
    """The listing."""
    return branch(mid() < 50, lambda: align_velocity(0), lambda: align_velocity(50))


def main(quick: bool = False) -> dict[str, float]:
    """Run the 100 drones for 100 s (30 s when ``quick``).

    Returns:
        ``velocity_error`` (largest ``|v_i − v_leader|`` of a drone with its group's leader at
        the end, m/s: 0), ``group_distance`` (distance between the groups' centres, m: grows).
    """
    duration = 30.0 if quick else 100.0
    sim = Simulation(program, deployments.grid((0, 0), (90, 90), step=10, jitter=1), radius=25.0)
    res = sim.run(duration, record=("velocity",))
    v = res.outputs["velocity"][-1, 0]  # (N, 3)
    lead = np.where(np.arange(N) < 50, 0, 50)
    err = np.linalg.norm(v - v[lead], axis=-1).max()
    p = res.positions[-1, 0]
    gap = np.linalg.norm(p[:50].mean(0) - p[50:].mean(0))
    return {"velocity_error": float(err), "group_distance": float(gap)}


if __name__ == "__main__":
    print(main())
