"""``rescue``: the paper's find-and-rescue case study, the whole mission (Sect. 6.2).

Explorers and healers start at random places (uniform in ``area`` × ``area`` m, a fresh draw
per seed). Each device joins its nearest healer (``team_formation_with_leader``) until
``is_team_formed(leader, intra + confidence)`` and the team has more than ``min_members``
members; then, inside each team (``Team.inside_team``), the healer leads a repeated plan
(``execute.repeat``):

0. **circle**: the team forms a circle of ``circle_radius`` around its healer until
   ``is_circle_formed(healer, circle_radius, 2 · confidence)``;
1. **explore**: the healer wanders the area (``explore``) and the circle follows it, until a
   member senses an alarm (``C`` of the members' ``danger`` towards the healer; the alarm's
   position by ``G`` from the members that sense one: the nearest along the team's network);
2. **go to the danger**: the healer heads to that position, the circle following, until within
   ``reach`` of it (or the alarm is gone);
3. **heal**: the healer actuates ``heal`` (the alarm within ``heal_radius`` disappears) until no
   active alarm is within ``reach``; then back to 0.

Outside the team logic every device keeps ``separation`` m from every other node (teams
included): ``v + separation(v, OneHopNeighbourhoodWithinRange(separation))``.

Alarms: ``alarms`` of them, at uniform random places in the area and times in
``[0, alarms_until]`` s (a fresh draw per seed), sensed within ``sense_radius`` m.

Metrics: ``intra_team_distance`` (mean distance of the team members from their healer, m: →
``circle_radius``), ``min_distance`` (min over pairs, m: > 0), ``danger_nodes`` (the paper's
"number of nodes in danger": the active alarms, found or not; → 0 after ``alarms_until``),
``in_danger`` (a diagnostic: devices within ``sense_radius`` of an active alarm),
``alarms_healed``, ``alarms_active``, ``formed`` (fraction of the devices whose team is
formed), ``team_healers`` / ``team_explorers`` (the fewest healers / explorers in one team,
over the formed teams: the paper's "teams of at least one healer and several explorers").
Recorded: ``team`` (the healer's id, −1 while forming),
``phase`` (the plan index, −1 while forming), ``heal``, ``healer``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from ..core import ZERO, mid, mux, norm, sense
from ..lib import C, count_in, gradient
from ..lib.spreading import broadcast
from ._template import build_run, platform, uniform
from .registry import Param, Scenario, register

PHASES = ("circle", "explore", "go_to_danger", "heal")
"""The plan's phases, by index."""


def rescue_program(p: dict[str, Any]):
    """The aggregate program of the mission (the paper's listing, in Python)."""
    from ..swarm.flocking import separation
    from ..swarm.movement import explore, go_to
    from ..swarm.neighbourhood import OneHopNeighbourhoodWithinRange
    from ..swarm.pattern import centered_circle, is_circle_formed
    from ..swarm.planning import execute, plan
    from ..swarm.team import is_team_formed, team_formation_with_leader

    intra, conf, radius = p["intra"], p["confidence"], p["circle_radius"]
    vmax, lead_speed, reach = p["max_speed"], p["max_speed"] * p["leader_share"], p["reach"]
    box = ((0.0, 0.0), (p["area"], p["area"]))
    apart = OneHopNeighbourhoodWithinRange(p["separation"])

    def team_formed(leader: Any) -> Any:
        return is_team_formed(leader, intra + conf) & (count_in(leader) > p["min_members"])

    def mission(healer_id: Any) -> Any:
        leading = mid() == healer_id
        potential = gradient(leading)  # the team's tree towards its healer
        danger_found = C(potential, "or", sense("danger"))  # C: does any member sense one?
        danger_at = broadcast(sense("danger"), sense("danger_position"))  # G: the nearest one
        close = sense("danger") & (norm(sense("danger_vector")) <= reach)
        # the plans' behaviours are the healer's own velocity; the circle follows it
        index, healer_velocity = execute.repeat(
            plan(ZERO).end_when(is_circle_formed(leading, radius, 2 * conf)),
            plan(explore(*box, lead_speed)).end_when(danger_found),
            plan(go_to(danger_at, lead_speed)).end_when(close | ~danger_found),
            plan(ZERO).end_when(~close),
        ).run_with_index(leading)
        v_lead = mux(leading, healer_velocity, ZERO)
        velocity = centered_circle(leading, radius, conf, v_lead, max_speed=vmax)
        return velocity, index

    def program() -> dict[str, Any]:
        team = team_formation_with_leader(
            sense("healer"), intra, p["separation_weight"], team_formed
        )
        velocity, index = inside_team(team, mission)
        velocity = velocity + separation(velocity, apart)
        heal = sense("healer") & (index == 3)
        return {
            "velocity": velocity,
            "actuators": {"heal": heal},
            "team": mux(team.is_formed, team.leader, -1),
            "phase": index,
            "heal": heal,
            "healer": sense("healer"),
        }

    return program


def inside_team(team: Any, mission: Any) -> tuple[Any, Any]:
    """``Team.inside_team`` for a behaviour that also returns its plan index.

    Until the team is formed: the team-formation velocity and index −1; from the round after,
    ``mission(leader_id)`` → ``(velocity (B, N, 3), index (B, N))`` under ``align`` on the
    leader's id (each team a sub-swarm).
    """
    from ..core import align, branch, rep

    minus = mux(team.is_formed, -1, -1)

    def step(state: tuple) -> tuple:
        formed = state[0]
        return branch(
            ~formed,
            lambda: (team.is_formed, team.velocity, minus),
            lambda: align(team.leader, lambda k: (formed | True, *mission(k))),
        )

    _, velocity, index = rep((team.is_formed, team.velocity, minus), step)
    return velocity, index


def _alarms(p: dict[str, Any]) -> Any:
    from ..sim import Alarms

    a = p["area"]
    count = int(p["alarms"])
    if count == 0:
        return Alarms(times=[], positions=np.zeros((0, 2)))
    return Alarms(
        rate=count / max(p["alarms_until"], 1e-9),
        box=((0.0, 0.0), (a, a)),
        until=p["alarms_until"],
        sense_radius=p["sense_radius"],
        heal_radius=p["heal_radius"],
    )


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    from ..metrics import min_distance, paper
    from ..sim import Environment

    n_exp, n_heal = int(p["explorers"]), int(p["healers"])
    healer = np.zeros(n_exp + n_heal, bool)
    healer[n_exp:] = True

    def formed(frame: Any, xp: Any) -> Any:
        ok = (frame.outputs["team"] >= 0) & frame.alive
        return ok.sum(axis=-1) / xp.maximum(frame.alive.sum(axis=-1), 1)

    metrics = {
        "intra_team_distance": paper.make_intra_team_distance("team"),
        "min_distance": min_distance,
        "danger_nodes": paper.danger_nodes,
        "in_danger": paper.make_nodes_in_danger(p["sense_radius"]),
        "alarms_healed": paper.alarms_healed,
        "alarms_active": paper.alarms_active,
        "formed": formed,
        "team_healers": paper.make_team_fewest(healers=True),
        "team_explorers": paper.make_team_fewest(healers=False),
    }
    return build_run(
        p,
        rescue_program(p),
        uniform(n_exp + n_heal, p["area"]),
        metrics=metrics,
        record=("team", "phase", "heal", "healer"),
        sensors={"healer": healer},
        environment=Environment(alarms=_alarms(p)),
    )


PARAMS = {
    "explorers": Param(50, "explorers (paper: 50)", int, min=0),
    "healers": Param(5, "healers, the teams' leaders (paper: 5)", int, min=1),
    "area": Param(1000.0, "side of the square area, m (paper: 1 km²)", float, min=1.0),
    **platform("radius", "max_speed", radius=100.0, max_speed=5.5),
    "leader_share": Param(0.5, "the healer moves at this fraction of max_speed", float, min=0),
    "intra": Param(20.0, "distance kept between forming team members, m", float, min=0.0),
    "separation_weight": Param(2.0, "weight of separation while forming teams", float, min=0),
    "confidence": Param(5.0, "tolerance of is_team_formed and of the circle, m", float, min=0),
    "min_members": Param(3, "a team needs more members than this", int, min=0),
    "circle_radius": Param(50.0, "radius of each team's circle, m", float, min=0.0),
    "separation": Param(5.0, "every node keeps this far from any other, m", float, min=0.0),
    "reach": Param(10.0, "the healer has reached the danger within this, m", float, min=0.0),
    "alarms": Param(10, "alarms expected in [0, alarms_until] (Poisson)", int, min=0),
    "alarms_until": Param(3000.0, "alarms appear until this time, s (paper: 50 min)", float),
    "sense_radius": Param(50.0, "a node senses an alarm within this, m", float, min=0.0),
    "heal_radius": Param(10.0, "a healing healer clears alarms within this, m", float, min=0),
    **platform(
        "loss", "noise", "noise_model", "record_every", noise_model="position", record_every=10.0
    ),
}
PARAMS["radius"] = replace(PARAMS["radius"], min=1.0)
PARAMS["max_speed"] = replace(
    PARAMS["max_speed"], help=PARAMS["max_speed"].help + " (paper: 20 km/h)"
)

SCENARIO = register(
    Scenario(
        name="rescue",
        summary="find and rescue: teams around healers explore, reach alarms and heal them",
        params=PARAMS,
        build=build,
        metrics={
            "intra_team_distance": "mean distance of the team members from their healer, m "
            "(the paper: tends to the circle's radius, 50 m)",
            "min_distance": "the closest pair of devices, m (the paper: > 0 always)",
            "danger_nodes": "the paper's nodes in danger: alarms spawned and not yet healed, "
            "found or not (tends to 0 once alarms stop)",
            "in_danger": "diagnostic: number of devices within sense_radius of an active alarm",
            "alarms_healed": "number of alarms healed so far",
            "alarms_active": "number of alarms spawned and not yet healed",
            "formed": "fraction of the devices whose team is formed, 0..1",
            "team_healers": "the fewest healers in one team, over the formed teams "
            "(the paper: at least one; NaN while none is formed)",
            "team_explorers": "the fewest explorers in one team, over the formed teams "
            "(the paper: several; NaN while none is formed)",
        },
        columns={
            "team": "the device's team: its healer's id (-1 while forming)",
            "phase": "the team's plan step: 0 circle, 1 explore, 2 go to the danger, 3 heal "
            "(-1 while forming)",
            "heal": "whether the device actuates heal this round (true/false; healers only)",
            "healer": "whether the device is a healer (true/false)",
        },
        duration=5400.0,
        tags=("team", "planning", "case-study"),
        devices=lambda p: int(p["explorers"]) + int(p["healers"]),
        pair_metrics=True,  # min_distance
    )
)
