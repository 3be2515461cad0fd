"""Shared helpers of the runtime tests: loopback swarms, Dijkstra, the zenoh skip mark."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.runtime import Device, LoopbackHub, SimulatedBody, SwarmKey


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "zenoh: needs a Zenoh session on loopback (skipped when none can be opened)"
    )


def _zenoh_reason() -> str | None:
    try:
        import zenoh

        from macroswarm.runtime.transport import zenoh_config

        s = zenoh.open(zenoh_config(listen=["tcp/127.0.0.1:0"]))
        s.close()
    except Exception as e:  # no package, no loopback, no sockets
        return f"cannot open a Zenoh session on loopback: {type(e).__name__}: {e}"
    return None


_REASON: list[str | None] = []


def pytest_collection_modifyitems(config: pytest.Config, items: list) -> None:
    marked = [it for it in items if it.get_closest_marker("zenoh")]
    if not marked:
        return
    if not _REASON:
        _REASON.append(_zenoh_reason())
    if _REASON[0]:
        skip = pytest.mark.skip(reason=_REASON[0])
        for it in marked:
            it.add_marker(skip)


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
