"""What the device runtime needs of the simulator, built in the scenarios layer.

:mod:`macroswarm.runtime` does not import :mod:`macroswarm.sim`; where a device swarm meets the
simulator it goes through here:

* :data:`LINE`, a small scenario for ``swarm-local`` (``macroswarm.runtime.demo:LINE``): a
  lattice of devices lines up through device :data:`LINE_LEADER` (not registered);
* :func:`save_merged`: a swarm's merged logs (:class:`macroswarm.runtime.log.Merged`, plain
  arrays) as a :class:`~macroswarm.sim.SimulationResult`, its files written to a folder.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..core import ZERO, mid
from .registry import Param, Scenario

LINE_LEADER = 0
"""The leader of :data:`LINE`: device 0."""


def line_program(n: int, spacing: float, max_speed: float) -> Callable[[], dict[str, Any]]:
    """Followers line up along x through device :data:`LINE_LEADER` (MacroSwarm ``line``).

    ``n_ids`` is the swarm size: on a device ``N = 1``, so id-keyed maps cannot take their size
    from the field's shape.
    """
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


LINE = Scenario(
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
"""``swarm-local 6 macroswarm.runtime.demo:LINE``: six devices line up through device 0."""


def save_merged(merged: Any, folder: str | Path) -> Any:
    """The :class:`~macroswarm.sim.SimulationResult` of a swarm's merged logs, its files
    written into ``folder`` (which exists).

    Args:
        merged: a :class:`macroswarm.runtime.log.Merged` (``B = 1``: times ``(T,)``, metrics
            ``(T, 1)``, positions ``(T, 1, N, 3)``, alive ``(T, 1, N)``, outputs
            ``(T, 1, N, ...)``, initial positions ``(1, N, 3)``).
        folder: where the result's files go.
    """
    from ..sim import Samples, SimulationResult

    result = SimulationResult(
        times=merged.times,
        metrics=merged.metrics,
        config=merged.config,
        initial_positions=merged.initial_positions,
        samples=Samples(positions=merged.positions, alive=merged.alive, outputs=merged.outputs),
        outcome=merged.outcome,
    )
    result.write_files(folder)
    return result


__all__ = ["LINE", "LINE_LEADER", "line_program", "save_merged"]
