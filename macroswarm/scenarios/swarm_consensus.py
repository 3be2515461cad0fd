"""``consensus``: the swarm agrees on one of several headings and flies it (Sect. 4.9).

The paper's consensus experiment: every drone starts from random preferences over
``choices`` directions; with ``leader=true`` the centre drone prefers direction ``favourite``
(one-hot) and weighs ``leader_weight`` in its neighbours' updates against ``weight`` for the
others. Each drone flies the direction it currently prefers at ``speed``:
``from_angle(2π · consensus(...) / choices) · speed``.

Metrics: ``options`` (number of distinct choices in the swarm: 1 once agreed), ``on_leader``
(the fraction of the drones holding the leader's current choice, 0..1: 1 when the swarm agrees
with the leader, the paper's "converges to [...] the one of the leader"; with ``leader=false``
the centre drone's), ``on_favourite`` (fraction of the drones whose choice is ``favourite``: 1
when the leader wins), ``order``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..core import from_angle, mid, mux, random_uniform, rep
from ..metrics import distinct, order, paper
from ..swarm.consensus import consensus_with_preferences
from ._swarm_common import describe
from ._template import LATTICE, build_run, centre_id, lattice, platform
from .registry import Param, Scenario, register


def program_of(p: dict[str, Any], leader: int):
    """The aggregate program; also outputs ``choice``."""
    n = int(p["choices"])
    fav = np.eye(n)[int(p["favourite"]) % n]
    use_leader = bool(p["leader"])
    lw, w = p["leader_weight"], p["weight"]

    def program() -> dict[str, Any]:
        random = rep(random_uniform(shape=(n,)), lambda r: r)
        if use_leader:
            lead = mid() == leader
            prefs = mux(lead, fav, random)
            choice = consensus_with_preferences(prefs, lambda i: mux(i == leader, lw, w))
        else:
            choice = consensus_with_preferences(random, w)
        velocity = from_angle(choice * (2.0 * math.pi / n), p["speed"])
        return {"velocity": velocity, "choice": choice}

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    lead = centre_id(p)
    fav = int(p["favourite"]) % int(p["choices"])

    def on_favourite(frame: Any, xp: Any) -> Any:
        ok = (frame.outputs["choice"] == fav) & frame.alive
        return ok.sum(axis=-1) / xp.maximum(frame.alive.sum(axis=-1), 1)

    metrics = {
        "options": distinct("choice", int(p["choices"])),
        "on_favourite": on_favourite,
        "on_leader": paper.make_on_leader(lead, "choice"),
        "order": order,
    }
    return build_run(
        p,
        program_of(p, lead),
        lattice(p),
        metrics=metrics,
        record=("choice",),
        leader=lead if p["leader"] else None,
    )


params = platform(*LATTICE, rows=7, cols=7, step=150.0, jitter=12.5, radius=350.0, record_every=5.0)
params["choices"] = Param(10, "number of options (directions)", int, min=1, max=64)
params["leader"] = Param(True, "the centre drone leads with a one-hot preference", bool)
params["favourite"] = Param(3, "the leader's preferred option", int, min=0)
params["leader_weight"] = Param(1.0, "the leader's importance", float, min=0.0)
params["weight"] = Param(0.01, "the other drones' importance", float, min=0.0)
params["speed"] = Param(1.0, "m/s along the chosen direction", float, min=0.0)


def check(p: dict[str, Any]) -> None:
    """``favourite`` must be one of the ``choices`` options."""
    if not p["favourite"] < p["choices"]:
        raise ValueError(
            f"favourite={p['favourite']}: must be below choices={p['choices']} (options are "
            f"0..{p['choices'] - 1})"
        )


SCENARIO = register(
    Scenario(
        name="consensus",
        summary="drones agree on one of several headings, a weighted leader's if any",
        params=params,
        build=build,
        metrics=describe(
            "order",
            options="number of distinct options the drones hold (1 once agreed)",
            on_favourite="fraction of the drones whose choice is favourite, 0..1",
            on_leader="fraction of the drones holding the leader's (centre drone's) current "
            "choice, 0..1",
        ),
        columns={
            "choice": "the option the drone prefers now, 0..choices-1 (heading 360°·choice/choices)"
        },
        duration=300.0,
        tags=("consensus",),
        check=check,
    )
)
