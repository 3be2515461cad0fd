"""``team-formation``: the swarm splits into teams, each then forms a circle around its leader.

The first phases of the paper's find-and-rescue case study (Sect. 6.2, the public artifact's
setup): 49 explorers on a 7×7 lattice (250..700 m, step 75 m) and 9 healers on a 3×3 lattice
(300..650 m, step 175 m), communication range 100 m. Each device joins its nearest healer
(``leaders=given``, MacroSwarm ``teamFormation(healer, ...)``) or a leader elected with ``S``
(``leaders=elected``, grain ``target_extra``) while keeping ``target_intra`` from its neighbours,
until ``is_team_formed(leader, target_intra + confidence)`` and the team has more than
``min_members`` members. Then each team is a sub-swarm (``Team.inside_team``) that forms a
circle of ``circle_radius`` around its leader.

Metrics:

- ``formed``: fraction of the devices whose team is formed;
- ``teams``: number of distinct teams among the formed devices;
- ``leaderless``: number of team ids whose leader does not lead itself (0 when sound);
- ``team_radius``: mean distance of the formed members from their leader, metres.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from ..core import mid, sense
from ..metrics import mean_output
from ._template import build_run, platform
from .registry import Param, Scenario, register


def rescue_positions(jitter: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """``(58, 3)`` positions (explorers first, ids 0..48; healers 49..57) and the healer mask.

    The two lattices share the point (475, 475): a fixed jitter of ±``jitter`` metres (seeded)
    keeps the explorer there from sitting exactly on the central healer (at distance 0 the
    distance gradient, hence ``count_in``, takes it for a second source).
    """
    ex = np.arange(250.0, 701.0, 75.0)
    he = np.arange(300.0, 651.0, 175.0)
    xs, ys = np.meshgrid(ex, ex)
    hx, hy = np.meshgrid(he, he)
    pos = np.zeros((xs.size + hx.size, 3))
    pos[: xs.size, 0], pos[: xs.size, 1] = xs.ravel(), ys.ravel()
    pos[xs.size :, 0], pos[xs.size :, 1] = hx.ravel(), hy.ravel()
    pos[:, :2] += np.random.default_rng(0).uniform(-jitter, jitter, (len(pos), 2))
    healer = np.zeros(len(pos), dtype=bool)
    healer[xs.size :] = True
    return pos, healer


def team_program(p: dict[str, Any]):
    """The aggregate program; returns ``{"velocity", "leader", "formed"}``."""
    from ..lib import count_in
    from ..swarm.pattern import centered_circle
    from ..swarm.team import is_team_formed, team_formation, team_formation_with_leader

    intra, conf = p["target_intra"], p["confidence"]

    def condition(leader: Any) -> Any:
        return is_team_formed(leader, intra + conf) & (count_in(leader) > p["min_members"])

    def program() -> dict[str, Any]:
        if p["leaders"] == "given":
            team = team_formation_with_leader(
                sense("healer"), intra, p["separation_weight"], condition
            )
        else:
            team = team_formation(intra, p["target_extra"], p["separation_weight"], condition)
        velocity = team.inside_team(
            lambda lid: centered_circle(
                mid() == lid, p["circle_radius"], conf, max_speed=p["max_speed"]
            )
        )
        return {"velocity": velocity, "leader": team.leader, "formed": team.is_formed}

    return program


def _formed(frame: Any, xp: Any) -> Any:
    return frame.alive & frame.outputs["formed"]


def _team_ids(frame: Any, xp: Any) -> Any:
    n = frame.positions.shape[1]
    hot = frame.outputs["leader"][..., None] == xp.arange(n)
    return (hot & _formed(frame, xp)[..., None]).any(axis=1)  # (B, N): id leads a formed team


def teams(frame: Any, xp: Any) -> Any:
    """Metric: number of distinct teams among the formed devices."""
    return _team_ids(frame, xp).sum(axis=-1) * 1.0


def leaderless(frame: Any, xp: Any) -> Any:
    """Metric: team ids whose device does not lead itself (a team without its leader)."""
    n = frame.positions.shape[1]
    own = frame.outputs["leader"] == xp.arange(n)
    return (_team_ids(frame, xp) & ~own).sum(axis=-1) * 1.0


def team_radius(frame: Any, xp: Any) -> Any:
    """Metric: mean distance of the formed members from their leader, metres."""
    pos = frame.positions
    lead = xp.take_along_axis(pos, frame.outputs["leader"][..., None], axis=1)
    d = xp.sqrt(((pos - lead) ** 2).sum(axis=-1))
    f = _formed(frame, xp) & (frame.outputs["leader"] != xp.arange(pos.shape[1]))
    return xp.where(f, d, 0.0).sum(axis=-1) / xp.maximum(f.sum(axis=-1), 1)


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    pos, healer = rescue_positions()
    metrics = {
        "formed": mean_output("formed"),
        "teams": teams,
        "leaderless": leaderless,
        "team_radius": team_radius,
    }
    program = team_program(p)
    record = ("leader", "formed")
    return build_run(p, program, pos, metrics=metrics, record=record, sensors={"healer": healer})


params = {
    "leaders": Param(
        "given", "'given' (the healers) or 'elected' (S)", str, choices=("given", "elected")
    ),
    "target_intra": Param(20.0, "distance kept between team members, m", float, min=0),
    "target_extra": Param(200.0, "S grain (elected leaders' spacing), m", float, min=1),
    "separation_weight": Param(2.0, "weight of separation vs. the pull", float, min=0),
    "confidence": Param(5.0, "tolerance of is_team_formed and the circle, m", float),
    "min_members": Param(3, "a team needs more members than this", int, min=0),
    "circle_radius": Param(50.0, "radius of each team's circle, m", float, min=0.0),
    **platform("radius", "max_speed", "loss", "record_every", radius=100.0, record_every=5.0),
}
params["radius"] = replace(params["radius"], min=1.0)

SCENARIO = register(
    Scenario(
        name="team-formation",
        summary="the swarm splits into teams around healers, each forms a circle (teamFormation)",
        params=params,
        build=build,
        metrics={
            "formed": "fraction of the devices whose team is formed, 0..1",
            "teams": "number of distinct teams among the formed devices",
            "leaderless": "team ids whose leader does not lead itself (0 when sound)",
            "team_radius": "mean distance of the formed members from their leader, m",
        },
        columns={
            "leader": "id of the device's team leader (healers are ids 49..57)",
            "formed": "whether the device's team is formed (true/false)",
        },
        duration=600.0,
        tags=("team",),
        devices=lambda p: len(rescue_positions()[0]),  # a fixed deployment
    )
)
