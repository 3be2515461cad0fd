"""The paper's find-and-rescue case study, the whole mission (Sect. 6.2), as its listings read.

    val team = createTeam()                      // teamFormation(sense("healer"), ...)
    rep(Vector.Zero) { v =>
      insideTeamPlanning(team) +                 // execute.repeat(formation, wander, go, heal)
      separation(v, OneHopNeighbourhoodWithinRange(avoidDistance))
    }

Inside each team the healer leads a repeated plan: circle of 50 m around it until formed →
wander in formation (the healer explores, the circle follows) until a member senses a danger
(``C`` towards the healer, then ``broadcast``) → go to the danger in formation until the healer
is within 10 m (``G`` of the danger positions: the nearest) → heal (an actuation: the alarm
disappears) → again. Outside the team logic everyone keeps 5 m from everyone else.

Low-level calls: like the paper's program, this one calls ``rep`` **once** (the main program's
velocity); ``nbr``, ``share``, ``foldhood`` are never called directly — teams, circles, plans,
``C`` and ``G`` come from the library. (The ``rescue`` scenario adds one more ``rep``, the
``inside_team`` that also returns the plan index for its recordings.)

Setup: 50 explorers and 5 healers at random in 1 km², 100 m range, 20 km/h, alarms at random
places and times within the first 50 minutes, 90 minutes (``quick``: 10 + 2 in 400 m², 5 min).
Run: ``python examples/rescue_mission.py``.
"""

from __future__ import annotations

import numpy as np

from macroswarm.core import ZERO, mid, mux, norm, rep, sense
from macroswarm.lib import C, broadcast, count_in, gradient
from macroswarm.metrics import paper
from macroswarm.sim import Alarms, Environment, Simulation
from macroswarm.sim.world import deployments
from macroswarm.swarm.flocking import separation
from macroswarm.swarm.movement import explore, go_to
from macroswarm.swarm.neighbourhood import OneHopNeighbourhoodWithinRange
from macroswarm.swarm.pattern import centered_circle, is_circle_formed
from macroswarm.swarm.planning import execute, plan
from macroswarm.swarm.team import is_team_formed, team_formation_with_leader

MINIMUM_DISTANCE, CONFIDENCE, RADIUS = 20.0, 5.0, 50.0
AVOID_DISTANCE, REACH, MAX_SPEED = 5.0, 10.0, 5.5
AREA = [1000.0]  # side of the square, m (main() sets it)


def team_formed_logic(leader):
    """The listing's ``teamFormedLogic`` (with the artifact's ``countIn(l) > 3``)."""
    return is_team_formed(leader, MINIMUM_DISTANCE + CONFIDENCE) & (count_in(leader) > 3)


def create_team():
    """The listing's ``createTeam``."""
    return team_formation_with_leader(sense("healer"), MINIMUM_DISTANCE, 2.0, team_formed_logic)


def danger_found(leading):
    """The listing's ``dangerFound``: ``C`` of the members' alarms to the healer, broadcast."""
    seen = C(gradient(leading), "or", sense("danger"))
    return broadcast(leading, seen)


def in_danger():
    """The listing's ``inDanger``: the position of the alarm nearest along the team (``G``)."""
    return broadcast(sense("danger"), sense("danger_position"))


def formation(leading, healer_velocity=ZERO):
    """The circle around the healer, following the healer's own velocity."""
    v_lead = mux(leading, healer_velocity, ZERO)
    return centered_circle(leading, RADIUS, CONFIDENCE, v_lead, max_speed=MAX_SPEED)


def danger_reached():
    """Is the healer within ``REACH`` of an active alarm."""
    return sense("danger") & (norm(sense("danger_vector")) <= REACH)


def inside_team_planning(team):
    """The listing's ``insideTeamPlanning``: the repeated plan of each team."""

    def mission(healer_id):
        leading = healer_id == mid()  # team leader
        box = ((0.0, 0.0), (AREA[0], AREA[0]))
        found = danger_found(leading)
        return execute.repeat(
            plan(formation(leading)).end_when(is_circle_formed(leading, RADIUS, 2 * CONFIDENCE)),
            plan(formation(leading, explore(*box, MAX_SPEED / 2))).end_when(found),
            plan(formation(leading, go_to(in_danger(), MAX_SPEED / 2))).end_when(
                danger_reached() | ~found
            ),
            plan(formation(leading)).end_when(~danger_reached()),  # heal: see program()
        ).run(leading)

    return team.inside_team(mission)


def program():
    """The main program: teams, their plans, separation outside the team logic; heals."""
    team = create_team()
    velocity = rep(
        ZERO,
        lambda v: (
            inside_team_planning(team)
            + separation(v, OneHopNeighbourhoodWithinRange(AVOID_DISTANCE))
        ),
    )
    # the healer actuates heal wherever it stands within REACH of an alarm: in the heal phase
    # (where go-to-danger brought it), or on its way if it passes over another one
    heal = sense("healer") & team.is_formed & danger_reached()
    return {
        "velocity": velocity,
        "actuators": {"heal": heal},
        "team": mux(team.is_formed, team.leader, -1),
    }


def main(quick: bool = False) -> dict[str, float]:
    """Run the mission (2 seeds; ``quick``: a small world for 5 minutes).

    Returns:
        ``alarms_healed`` and ``alarms_active`` at the end (per seed, mean), the last
        ``intra_team_distance`` (m, → 50), the run's ``min_distance`` (m, > 0) and the peak and
        last ``in_danger`` counts.
    """
    explorers, healers = (10, 2) if quick else (50, 5)
    AREA[0] = 400.0 if quick else 1000.0
    duration, until = (300.0, 200.0) if quick else (5400.0, 3000.0)
    n = explorers + healers
    healer = np.arange(n) >= explorers
    alarms = Alarms(
        rate=(4 if quick else 10) / until, box=((0, 0), (AREA[0], AREA[0])), until=until
    )
    sim = Simulation(
        program,
        deployments.uniform_box(n, (0.0, 0.0), (AREA[0], AREA[0])),
        replicas=2,
        radius=100.0,
        max_speed=MAX_SPEED,
        environment=Environment(alarms=alarms),
        sensors={"healer": healer},
    )
    metrics = {
        "intra": paper.make_intra_team_distance("team"),
        "min_distance": paper.min_distance,
        "in_danger": paper.make_nodes_in_danger(50.0),
        "healed": paper.alarms_healed,
        "active": paper.alarms_active,
    }
    res = sim.run(duration, record=("team",), metrics=metrics, record_every=10.0)
    m = res.metrics
    return {
        "alarms_healed": float(m["healed"][-1].mean()),
        "alarms_active": float(m["active"][-1].mean()),
        "intra_team_distance": float(m["intra"][-1].mean()),
        "min_distance": float(m["min_distance"].min()),
        "in_danger_peak": float(m["in_danger"].max(axis=0).mean()),
        "in_danger_last": float(m["in_danger"][-1].mean()),
    }


if __name__ == "__main__":
    print(main())
