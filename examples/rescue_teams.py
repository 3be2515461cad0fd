"""The first phases of the paper's find-and-rescue case study (Sect. 6.2): teams around the
healers, then each team a circle around its healer.

    val teamFormedLogic =
      (leader: ID) => isTeamFormed(leader, minimumDistance + confidence)
    def createTeam() =
      teamFormation(sense("healer"), minimumDistance, teamFormedLogic)
    team.insideTeam { healerId =>
      val leading = healerId == mid() // team leader
      ... plan(formation(leading)).endWhen(circleIsFormed) ...
    }

The artifact's setup: 49 explorers on a 7×7 lattice (250..700 m, 75 m step) and 9 healers
(300..650 m, 175 m step), 100 m range, 1 m/s; ``minimumDistance`` 20 m, ``confidence`` 5 m,
circles of 50 m; a team needs more than 3 members (the artifact's ``countIn(l) > 3``). The two
lattices share the point (475, 475): the healers' lattice is shifted by 2 m so that no explorer
sits exactly on a healer (at distance 0 the gradient would take it for a second source). Run:
``python examples/rescue_teams.py``.
"""

from __future__ import annotations

import numpy as np

from macroswarm.core import mid, sense
from macroswarm.lib import count_in
from macroswarm.sim import Simulation
from macroswarm.swarm.pattern import centered_circle, is_circle_formed
from macroswarm.swarm.team import is_team_formed, team_formation_with_leader

MINIMUM_DISTANCE, CONFIDENCE, RADIUS = 20.0, 5.0, 50.0


def rescue_positions() -> tuple[np.ndarray, np.ndarray]:
    """``(58, 3)`` positions (explorers first, ids 0..48; healers 49..57) and the healer mask."""
    ex = np.arange(250.0, 701.0, 75.0)
    he = np.arange(300.0, 651.0, 175.0) + 2.0
    explorers = np.stack(np.meshgrid(ex, ex), axis=-1).reshape(-1, 2)
    healers = np.stack(np.meshgrid(he, he), axis=-1).reshape(-1, 2)
    xy = np.concatenate([explorers, healers])
    pos = np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)
    return pos, np.arange(len(pos)) >= len(explorers)


def team_formed_logic(leader):
    """The listing's ``teamFormedLogic`` (with the artifact's ``countIn(l) > 3``)."""
    return is_team_formed(leader, MINIMUM_DISTANCE + CONFIDENCE) & (count_in(leader) > 3)


def create_team():
    """The listing's ``createTeam``."""
    return team_formation_with_leader(sense("healer"), MINIMUM_DISTANCE, 2.0, team_formed_logic)


def program():
    """Teams, then a circle inside each team; reports whether each team's circle is formed."""
    team = create_team()

    def inside(healer_id):
        leading = healer_id == mid()
        return centered_circle(leading, RADIUS, CONFIDENCE)

    velocity = team.inside_team(inside)
    circle_ok = team.inside_team(
        lambda healer_id: (
            is_circle_formed(healer_id == mid(), RADIUS, 2 * CONFIDENCE)
            .astype(float)
            .map(lambda a: np.stack([a, 0 * a, 0 * a], axis=-1))
        )
    )[..., 0]
    return {
        "velocity": velocity,
        "leader": team.leader,
        "formed": team.is_formed,
        "circle": circle_ok > 0.5,
    }


def main(quick: bool = False) -> dict[str, float]:
    """Run for 600 s (200 s when ``quick``) on 2 replicas.

    Returns:
        ``formed`` (fraction of drones whose team is formed: 1), ``teams`` (number of teams:
        9, one per healer), ``circle_formed`` (fraction of drones whose team's circle is
        formed, ``is_circle_formed(healer, 50, 10)``), ``radius_error`` (mean
        ``| |p − p_healer| − 50 |`` of the explorers, m).
    """
    pos, healer = rescue_positions()
    sim = Simulation(
        program, pos, replicas=2, radius=100.0, max_speed=1.0, sensors={"healer": healer}
    )
    res = sim.run(200.0 if quick else 600.0, record=("leader", "formed", "circle"))
    lid, formed = res.outputs["leader"][-1], res.outputs["formed"][-1]
    p = res.positions[-1]
    b = np.arange(p.shape[0])[:, None]
    d = np.linalg.norm(p - p[b, lid], axis=-1)[:, ~healer]
    return {
        "formed": float(formed.mean()),
        "teams": float(np.mean([len(np.unique(x)) for x in lid])),
        "circle_formed": float(res.outputs["circle"][-1].mean()),
        "radius_error": float(np.abs(d - RADIUS).mean()),
    }


if __name__ == "__main__":
    print(main())
