"""Helpers of the runtime tests: a manual clock, loopback swarms, Dijkstra.

(A module of its own, not conftest.py: another test folder has a conftest too, and
``from conftest import ...`` would find whichever was imported first.)
"""

from __future__ import annotations

import numpy as np

from macroswarm.runtime import Device, LoopbackHub, SimulatedBody, SwarmKey


class Clock:
    """A virtual wall clock (seconds) for stepping devices deterministically."""

    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def loopback_swarm(program, positions, *, radius=1.5, clock=None, hub=None, key=None, **kw):
    """Devices 0..N-1 with still simulated bodies at ``positions`` on one loopback hub."""
    clock = clock or Clock()
    hub = hub or LoopbackHub()
    key = key or SwarmKey(b"k" * 32)
    devs = [
        Device(
            i,
            SimulatedBody(p, max_speed=0.0, clock=clock),
            program,
            hub.transport(),
            key,
            radius=radius,
            clock=clock,
            origin=clock.t,
            **kw,
        )
        for i, p in enumerate(np.asarray(positions, float))
    ]
    return devs, hub, clock, key


def run_async(devs, clock, rounds, seed=0, step=0.01, skip=()):
    """Each sweep fires every device once, in a random order, ``step`` s apart (unsynchronised)."""
    rng = np.random.default_rng(seed)
    for _ in range(rounds):
        for i in rng.permutation(len(devs)):
            clock.t += step
            if i not in skip:
                devs[i].step()


def dijkstra(positions, radius, source=0, removed=()):
    """Shortest-path distances (unit disk within ``radius``), by Floyd–Warshall."""
    p = np.asarray(positions, float)
    d = np.sqrt(((p[:, None] - p[None]) ** 2).sum(-1))
    w = np.where(d <= radius, d, np.inf)
    for r in removed:
        w[r, :] = w[:, r] = np.inf
    np.fill_diagonal(w, 0.0)
    for k in range(len(p)):
        w = np.minimum(w, w[:, k : k + 1] + w[k : k + 1, :])
    return w[source]
