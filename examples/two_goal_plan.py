"""The paper's first planning listing (Sect. 4.8): go to one goal, then to the other.

    execute.once {
      plan(goTo(goalOne).endWhen(isClose(goalOne)),
      plan(goTo(goalTwo).endWhen(isClose(goalTwo)),
    }.run()

Every device runs the mission on its own (no coordination, as the paper notes): it heads to
goal one, and once within 10 m of it, to goal two, where it stops. Run:
``python examples/two_goal_plan.py``.
"""

from __future__ import annotations

import numpy as np

from macroswarm.sim import Simulation
from macroswarm.sim.world import deployments
from macroswarm.swarm.movement import go_to, is_close
from macroswarm.swarm.planning import execute, plan

GOAL_ONE, GOAL_TWO = (100.0, 0.0), (100.0, 100.0)


def program():
    """The listing; also outputs the plan index."""
    index, velocity = execute.once(
        plan(go_to(GOAL_ONE)).end_when(is_close(GOAL_ONE)),
        plan(go_to(GOAL_TWO)).end_when(is_close(GOAL_TWO)),
    ).run_with_index()
    return {"velocity": velocity, "plan": index}


def main(quick: bool = False) -> dict[str, float]:
    """Run 9 drones for 250 s (the same when ``quick``: the mission needs it).

    Returns:
        ``reached_one_first`` (fraction of drones that came within 10 m of goal one before
        goal two: 1), ``final_plan`` (mean plan index at the end: 2 = done),
        ``final_distance_two`` (largest distance from goal two at the end, m: within 10).
    """
    sim = Simulation(program, deployments.grid((0, 0), (20, 20), step=10, jitter=1), radius=30.0)
    res = sim.run(250.0 if not quick else 220.0, record=("plan",))
    p = res.positions[:, 0]  # (T, N, 3)
    near1 = np.linalg.norm(p - [*GOAL_ONE, 0.0], axis=-1) <= 10.0
    near2 = np.linalg.norm(p - [*GOAL_TWO, 0.0], axis=-1) <= 10.0
    first = near1.any(0) & (near1.argmax(0) < np.where(near2.any(0), near2.argmax(0), 10**9))
    return {
        "reached_one_first": float(first.mean()),
        "final_plan": float(res.outputs["plan"][-1, 0].mean()),
        "final_distance_two": float(np.linalg.norm(p[-1] - [*GOAL_TWO, 0.0], axis=-1).max()),
    }


if __name__ == "__main__":
    print(main())
