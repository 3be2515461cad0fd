"""Helpers of the runtime tests: a manual clock, loopback swarms (shared key or identities),
Dijkstra, and waiting on device processes' round logs.

(A module of its own, not conftest.py: another test folder has a conftest too, and
``from conftest import ...`` would find whichever was imported first.)
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from macroswarm.runtime import Device, LoopbackHub, SimulatedBody, SwarmKey

TIMEOUT = 90.0
"""Seconds :func:`wait_for` waits by default."""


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
            hub.transport(i),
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


def identities(folder, n, clock, swarm="default", programs=()):
    """A fresh authority in ``folder`` and an Identity for devices 0..n-1 (valid on ``clock``)."""
    from macroswarm.runtime.authority import AuthorityDir
    from macroswarm.runtime.identity import Identity

    authority = AuthorityDir.init(folder, swarm)
    out = []
    for i in range(n):
        cred, _ = authority.issue(i, days=1.0, programs=programs, not_before=clock.t - 60.0)
        out.append(Identity(cred, authority.authority))
    return authority, out


def identity_swarm(program, positions, folder, *, radius=1.5, clock=None, **kw):
    """Devices 0..N-1 with their own credentials (one authority) on one loopback hub."""
    clock = clock or Clock()
    hub = LoopbackHub()
    authority, ids = identities(folder, len(positions), clock)
    devs = [
        Device(
            i,
            SimulatedBody(p, max_speed=0.0, clock=clock),
            program,
            hub.transport(i),
            ids[i],
            radius=radius,
            clock=clock,
            origin=clock.t,
            **kw,
        )  # fmt: skip
        for i, p in enumerate(np.asarray(positions, float))
    ]
    return devs, hub, clock, authority


def last(logs: Path, i: int) -> dict | None:
    """Device ``i``'s last complete log record."""
    f = logs / f"device-{i}.jsonl"
    if not f.is_file():
        return None
    lines = f.read_text().splitlines()
    for line in reversed(lines):
        try:
            return json.loads(line)
        except json.JSONDecodeError:
            continue
    return None


def wait_for(cond, what: str, timeout: float = TIMEOUT) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.25)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
