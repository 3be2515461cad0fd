"""Draw the pictures of ``docs/blocks.md`` (matplotlib, Agg): ``python docs/make_figures.py``.

- ``docs/img/composition.png``: the two behaviours the guide builds by composition — explore
  while avoiding obstacles, and reach (x, y) keeping a distance k — simulated with
  :class:`macroswarm.sim.Simulation` and drawn as trajectories.
- ``docs/img/formations.png``: line, circle and V formed by 49 drones in the paper's setup
  (7×7 lattice, 150 m step, 200 m range, 5.5 m/s), from the start lattice to the shape.

The programs are the ones written out in ``docs/blocks.md``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from macroswarm.core import ZERO, mid, normalize, rep, sense  # noqa: E402
from macroswarm.sim import Environment, Obstacles, Simulation
from macroswarm.sim.world import deployments
from macroswarm.swarm.flocking import OneHopNeighbourhoodWithinRange, separation  # noqa: E402
from macroswarm.swarm.movement import (  # noqa: E402
    brownian,
    go_to,
    maintain_trajectory,
    obstacle_avoidance,
)
from macroswarm.swarm.pattern import centered_circle, line, v_shape  # noqa: E402

OUT = Path(__file__).resolve().parent / "img"
DISCS, DISC_R = np.array([[60.0, 60.0], [140.0, 60.0], [60.0, 140.0], [140.0, 140.0]]), 15.0
GOAL, K = (80.0, 60.0), 10.0


def explore_avoiding_obstacles():
    """``(maintainTrajectory(brownian) + obstacleAvoidance(sense("obs"))).normalize``."""
    wander = maintain_trajectory(brownian, 20.0)
    push = obstacle_avoidance(sense("obstacles"), 25.0, 5.0, sense("obstacles_mask"))
    return normalize(wander + push)


def reach_keeping_distance():
    """``rep(0)(v => (goTo(x, y) + separation(v, WithinRange(k))).normalize)``."""
    near = OneHopNeighbourhoodWithinRange(K)
    return rep(ZERO, lambda v: normalize(go_to(GOAL) + separation(v, near)))


def composition(path: Path) -> None:
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 5.2))
    sim = Simulation(
        explore_avoiding_obstacles,
        deployments.grid((90, 90), (110, 110), step=10, jitter=1),
        radius=50.0,
        environment=Environment(obstacles=Obstacles(DISCS, radii=DISC_R)),
    )
    p = sim.run(200.0).positions[:, 0]
    for c in DISCS:
        a.add_patch(plt.Circle(c, DISC_R, color="0.6"))
    for i in range(p.shape[1]):
        a.plot(p[:, i, 0], p[:, i, 1], lw=0.8)
    a.plot(p[0, :, 0], p[0, :, 1], "k.", ms=4)
    a.set_title("explore while avoiding obstacles (200 s)")

    sim = Simulation(
        reach_keeping_distance, deployments.grid((0, 0), (40, 40), step=10, jitter=2), radius=40.0
    )
    q = sim.run(150.0).positions[:, 0]
    for i in range(q.shape[1]):
        b.plot(q[:, i, 0], q[:, i, 1], lw=0.6, color="tab:blue", alpha=0.6)
        b.add_patch(plt.Circle(q[-1, i, :2], K / 2, fill=False, color="tab:red", lw=0.6))
    b.plot(q[0, :, 0], q[0, :, 1], "k.", ms=4)
    b.plot(*GOAL, "rx", ms=10, mew=2)
    b.set_title(f"reach (x, y) keeping distance k = {K:g} m (150 s)")
    for ax in (a, b):
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def formations(path: Path, duration: float = 400.0) -> None:
    lead = lambda: mid() == 24  # noqa: E731
    programs = {
        "line(leader, 20 m)": lambda: line(lead(), 20.0, 1.0, max_speed=5.5),
        "centered_circle(leader, 60 m)": lambda: centered_circle(lead(), 60.0, 1.0, max_speed=5.5),
        "v_shape(leader, 30 m, π/2)": lambda: v_shape(
            lead(), 30.0, math.pi / 2, 1.0, max_speed=5.5
        ),
    }
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2))
    for ax, (title, program) in zip(axes, programs.items(), strict=True):
        sim = Simulation(
            program,
            deployments.grid((0, 0), (900, 900), step=150, jitter=12.5),
            radius=200.0,
            max_speed=5.5,
        )
        p = sim.run(duration).positions[:, 0]
        for i in range(p.shape[1]):
            ax.plot(p[:, i, 0], p[:, i, 1], lw=0.4, color="0.7")
        ax.plot(p[0, :, 0], p[0, :, 1], "k.", ms=3)
        ax.plot(p[-1, :, 0], p[-1, :, 1], "o", ms=4, color="tab:blue")
        ax.plot(p[-1, 24, 0], p[-1, 24, 1], "*", ms=12, color="tab:red")
        ax.set_title(f"{title}, {duration:g} s at 5.5 m/s")
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str]) -> None:
    OUT.mkdir(exist_ok=True)
    composition(OUT / "composition.png")
    if "--composition-only" not in argv:
        formations(OUT / "formations.png")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main(sys.argv[1:])
