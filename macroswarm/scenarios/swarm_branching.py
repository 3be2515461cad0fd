"""``branching``: the swarm splits in two groups, each following its own leader (Sect. 4.6).

The paper's listing::

    def alignVelocity(id: Int) = alignWithLeader(id == mid(), rep(brownian())(x => x))
    branch(mid() < 50) { alignVelocity(0) } { alignVelocity(50) }

Devices with id below half the swarm follow device 0, the others the first device of the
second half; each leader keeps the random heading it drew first. Inside each branch only the
devices of that branch are neighbours, so the two velocities never mix.

Metrics: ``group_distance`` (distance between the centroids of the two groups, m: grows
linearly when the leaders' headings differ), ``velocity_error`` (mean ``|v_i − v_leader|`` of
each device with its own group's leader, m/s: 0 once the groups have formed).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core import branch, mid, rep
from ..swarm.leader import align_with_leader
from ..swarm.movement import brownian
from ._template import LATTICE, build_run, lattice, n_devices, platform
from .registry import Scenario, register


def align_velocity(leader_id: int) -> Any:
    """The paper's ``alignVelocity``: everyone takes the first random velocity of the leader."""
    return align_with_leader(mid() == leader_id, rep(brownian(), lambda x: x))


def program_of(half: int):
    """The aggregate program."""

    def program() -> Any:
        return branch(mid() < half, lambda: align_velocity(0), lambda: align_velocity(half))

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    n = n_devices(p)
    half = n // 2
    first = np.arange(n) < half
    leader_of = np.where(first, 0, half)

    def group_distance(frame: Any, xp: Any) -> Any:
        a = frame.alive & first[None]
        b = frame.alive & ~first[None]
        ca = xp.where(a[..., None], frame.positions, 0.0).sum(1) / xp.maximum(a.sum(1), 1)[:, None]
        cb = xp.where(b[..., None], frame.positions, 0.0).sum(1) / xp.maximum(b.sum(1), 1)[:, None]
        return xp.sqrt(((ca - cb) ** 2).sum(axis=-1))

    def velocity_error(frame: Any, xp: Any) -> Any:
        v = frame.velocity
        e = xp.sqrt(((v - v[:, leader_of]) ** 2).sum(axis=-1))
        return xp.where(frame.alive, e, 0.0).sum(-1) / xp.maximum(frame.alive.sum(-1), 1)

    metrics = {"group_distance": group_distance, "velocity_error": velocity_error}
    return build_run(p, program_of(half), lattice(p), metrics=metrics)


SCENARIO = register(
    Scenario(
        name="branching",
        summary="the swarm splits in two groups, each following its leader (branch)",
        params=platform(*LATTICE, rows=6, cols=6, step=10.0, radius=25.0),
        build=build,
        metrics={
            "group_distance": "distance between the centroids of the two groups, m",
            "velocity_error": "mean |v_i - v_leader| with each device's own group leader, m/s",
        },
        duration=100.0,
        tags=("leader", "team"),
    )
)
