"""The paper's consensus block (Sect. 4.9) choosing a common heading.

    def consensus(preferences: List[Double], neighbourhoodWeight: ID => Double): Int

As in the paper's experiment: 49 drones on a 7 × 7 lattice (150 m, range 350 m) start from
random preferences over 10 directions; the centre drone prefers direction 3 and weighs 1, the
others 0.01. Each drone flies the direction it currently prefers. Run:
``python examples/consensus_heading.py``.
"""

from __future__ import annotations

import math

import numpy as np

from macroswarm.core import from_angle, mid, mux, random_uniform, rep
from macroswarm.sim import Simulation
from macroswarm.sim.world import deployments
from macroswarm.swarm.consensus import consensus

LEADER, CHOICES, FAVOURITE = 24, 10, 3


def program():
    """The block with a weighted leader, its choice turned into a heading."""
    random = rep(random_uniform(shape=(CHOICES,)), lambda r: r)
    prefs = mux(mid() == LEADER, np.eye(CHOICES)[FAVOURITE], random)
    choice = consensus(prefs, lambda i: mux(i == LEADER, 1.0, 0.01))
    return {"velocity": from_angle(choice * (2 * math.pi / CHOICES)), "choice": choice}


def main(quick: bool = False) -> dict[str, float]:
    """Run 4 replicas for 200 s (100 s when ``quick``).

    Returns:
        ``options_start`` / ``options_end`` (distinct choices in the swarm, mean over replicas),
        ``on_leader_choice`` (fraction of drones on the leader's option at the end: 1).
    """
    duration = 100.0 if quick else 200.0
    sim = Simulation(
        program,
        deployments.grid((0, 0), (900, 900), step=150, jitter=12.5),
        replicas=4,
        radius=350.0,
    )
    c = sim.run(duration, record=("choice",)).outputs["choice"]  # (T, B, N)
    distinct = lambda a: np.mean([len(np.unique(x)) for x in a])  # noqa: E731
    return {
        "options_start": float(distinct(c[0])),
        "options_end": float(distinct(c[-1])),
        "on_leader_choice": float((c[-1] == FAVOURITE).mean()),
    }


if __name__ == "__main__":
    print(main())
