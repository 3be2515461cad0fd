"""Small programs for devices (``macroswarm device --program macroswarm.runtime.demo:NAME``).

Each is an ordinary aggregate program: the same object runs in the simulator.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..core import mid
from ..lib import broadcast
from ..lib import gradient as _gradient

SOURCE = 0
"""The id of the source of :func:`gradient` and :func:`gradient_broadcast`."""


def gradient() -> Any:
    """Distance from device :data:`SOURCE` along the neighbourhood (metres, ``nbr_range``)."""
    return _gradient(mid() == SOURCE)


def gradient_broadcast() -> dict[str, Any]:
    """``{"distance": gradient from SOURCE, "value": the source's id × 10 + 7, broadcast}``."""
    src = mid() == SOURCE
    d = _gradient(src)
    return {"distance": d, "value": broadcast(src, mid() * 10 + 7)}


# -- a small line formation, as a scenario object for ``swarm-local`` -------------------------
LINE_LEADER = 0
"""The leader of :data:`LINE`: device 0."""


def line_program(n: int, spacing: float, max_speed: float) -> Callable[[], dict[str, Any]]:
    """Followers line up along x through device :data:`LINE_LEADER` (MacroSwarm ``line``).

    ``n_ids`` is the swarm size: on a device ``N = 1``, so id-keyed maps cannot take their size
    from the field's shape.
    """
    from ..core import ZERO
    from ..swarm.pattern import Line, formation

    def program() -> dict[str, Any]:
        st = formation(
            mid() == LINE_LEADER,
            Line(spacing),
            0.05,
            ZERO,
            max_speed=max_speed,
            gain=1.0,
            n_ids=n,
        )
        return {"velocity": st.velocity, "offset": st.offset}

    return program


def _line_deviation(frame: Any, xp: Any) -> Any:
    """Metric: mean ``|y − y_leader|`` over the alive devices, m (0 once the line formed)."""
    y = frame.positions[..., 1]
    dev = xp.abs(y - y[:, LINE_LEADER : LINE_LEADER + 1])
    return xp.where(frame.alive, dev, 0.0).sum(axis=1) / xp.maximum(frame.alive.sum(axis=1), 1)


def _build_line(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    from ..sim import Simulation
    from ..sim.world import deployments

    n = int(p["rows"]) * int(p["cols"])
    end = ((int(p["cols"]) - 1) * p["step"], (int(p["rows"]) - 1) * p["step"])
    sim = Simulation(
        line_program(n, p["spacing"], p["max_speed"]),
        deployments.grid((0.0, 0.0), end, p["step"]),
        replicas=p["replicas"],
        seed=p["seed"],
        radius=p["radius"],
        max_speed=p["max_speed"],
        backend=p["backend"],
    )
    return sim, {"record_every": 1.0, "record": ("offset",), "metrics": {"line": _line_deviation}}


def _line_scenario() -> Any:
    from ..scenarios.registry import Param, Scenario

    return Scenario(
        name="runtime-line",
        summary="a small swarm lines up through device 0 (not registered; for swarm-local)",
        params={
            "rows": Param(2, "lattice rows", int, min=1),
            "cols": Param(3, "lattice columns", int, min=1),
            "step": Param(2.0, "lattice step, m", float, min=0.1),
            "spacing": Param(1.5, "spacing on the line, m", float, min=0.1),
            "radius": Param(20.0, "communication range, m", float, min=0.1),
            "max_speed": Param(2.0, "top speed, m/s", float, min=0.0),
        },
        build=_build_line,
        duration=8.0,
    )


LINE = _line_scenario()
"""``swarm-local 6 macroswarm.runtime.demo:LINE``: six devices line up through device 0."""
