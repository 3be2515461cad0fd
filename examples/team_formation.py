"""The paper's team-formation listings (Sect. 4.6): teams around elected leaders, each then a
sub-swarm that aligns with its leader.

    teamFormation(targetIntraDistance = 30, // separation
      targetExtraDistance = 300, // influence of the leader
      condition = leader => isTeamFormed(leader, targetDistance = 40)
    ).velocity // use the velocity vector to create the Team

    team.insideTeam{leader => alignWithLeader(leader)(rep(brownian())(x => x))}

``S`` elects leaders about 300 m apart; every drone heads to its nearest leader keeping 30 m
from its neighbours until every member of the team has a neighbour within 40 m; then the team
is frozen and, inside it (``align`` on the leader's id), every member takes the velocity of
its leader — a random heading the leader keeps — so each team flies off on its own. Run:
``python examples/team_formation.py``.
"""

from __future__ import annotations

import numpy as np

from macroswarm.core import mid, rep
from macroswarm.sim import Simulation
from macroswarm.sim.world import deployments
from macroswarm.swarm.leader import align_with_leader
from macroswarm.swarm.movement import brownian
from macroswarm.swarm.team import is_team_formed, team_formation


def program():
    """The listings."""
    team = team_formation(
        target_intra=30.0,
        target_extra=300.0,
        separation_weight=1.0,
        condition=lambda leader: is_team_formed(leader, target_distance=40.0),
    )
    velocity = team.inside_team(
        lambda leader: align_with_leader(leader == mid(), rep(brownian(), lambda x: x))
    )
    return {"velocity": velocity, "leader": team.leader, "formed": team.is_formed}


def main(quick: bool = False) -> dict[str, float]:
    """Run 49 drones (7×7 lattice, 60 m step, 100 m range, 1 m/s) for 300 s (150 s quick).

    Returns:
        ``formed`` (fraction of drones in a formed team: 1), ``teams`` (number of teams),
        ``leaderless`` (teams whose leader is not in the team: 0), ``velocity_error`` (largest
        ``|v − v_leader|`` of a formed drone at the end, m/s: 0).
    """
    duration = 150.0 if quick else 300.0
    sim = Simulation(
        program,
        deployments.grid((0, 0), (360, 360), step=60, jitter=5),
        replicas=2,
        radius=100.0,
        max_speed=1.0,
    )
    res = sim.run(duration, record=("leader", "formed", "velocity"))
    lid, formed = res.outputs["leader"][-1], res.outputs["formed"][-1]
    v = res.outputs["velocity"][-1]
    b = np.arange(lid.shape[0])[:, None]
    teams, leaderless = [], 0
    for r in range(lid.shape[0]):
        ids = np.unique(lid[r][formed[r]])
        teams.append(len(ids))
        leaderless += int((lid[r][ids] != ids).sum())
    gap = np.linalg.norm(v - v[b, lid], axis=-1)  # my velocity vs my leader's
    return {
        "formed": float(formed.mean()),
        "teams": float(np.mean(teams)),
        "leaderless": float(leaderless),
        "velocity_error": float(gap[formed].max()) if formed.any() else float("inf"),
    }


if __name__ == "__main__":
    print(main())
