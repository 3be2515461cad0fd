"""Team formation: every device ends in exactly one team with one leader, the condition holds
when ``formed`` is reported, and behaviours inside a team do not leak across teams.

The swarm: a 7×7 lattice of 15 m (±1.25 m jitter), 35 m range, 1 m/s; teams keep 6 m between
members and are formed when every member has a neighbour within 8 m and the team has more
than 3 members (the paper's rescue condition, scaled).
"""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import ZERO, Field, mid, sense
from macroswarm.lib import broadcast, gradient
from macroswarm.lib import count_in as lib_count_in
from macroswarm.sim import Network, Simulation
from macroswarm.sim.world import deployments
from macroswarm.swarm.pattern import centered_circle
from macroswarm.swarm.team import (
    Team,
    count_in,
    is_team_formed,
    team_formation,
    team_formation_with_leader,
)

N = 49
STEP, RADIUS = 15.0, 35.0
INTRA, TARGET, MIN_MEMBERS = 6.0, 8.0, 3
GIVEN = np.zeros(N, dtype=bool)
GIVEN[[8, 12, 36, 40]] = True


def condition(leader):
    return is_team_formed(leader, TARGET) & (count_in(leader) > MIN_MEMBERS)


def simulate(program, duration, seeds=(0, 1), record=("leader", "formed")):
    sim = Simulation(
        program,
        deployments.grid((0.0, 0.0), (6 * STEP, 6 * STEP), step=STEP, jitter=STEP / 12),
        replicas=len(seeds),
        seed=list(seeds),
        radius=RADIUS,
        dt=1.0,
        max_speed=1.0,
        sensors={"leader": GIVEN},
    )
    return sim.run(duration=duration, record_every=1.0, record=record)


def nearest_distance(p: np.ndarray) -> np.ndarray:
    """``(N,)`` distance of each device to its nearest other device."""
    d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(len(p)) * 1e9
    return d.min(axis=1)


def check_teams(res, leaders_must_be=None) -> dict:
    """Assert the team properties; return the measured numbers."""
    leader, formed = res.outputs["leader"], res.outputs["formed"]
    out = {"teams": [], "formed_at": [], "excess_at_report": [], "final_nn_max": []}
    for b in range(leader.shape[1]):
        lid, f = leader[-1, b], formed[-1, b]
        assert f.all(), f"replica {b}: {int((~f).sum())} devices never formed"
        teams = np.unique(lid)
        out["teams"].append(len(teams))
        assert len(teams) >= 2
        for t in teams:  # each team has exactly one leader: the device t, leading itself
            members = lid == t
            assert lid[t] == t, f"team {t}: its leader is in team {lid[t]}"
            if leaders_must_be is not None:
                assert leaders_must_be[members].sum() == 1 and leaders_must_be[t]
            assert members.sum() > MIN_MEMBERS
        # the condition held when formed was reported: at the first sample where a device is
        # formed, every member of its team had a neighbour within TARGET (ground truth)
        first = np.argmax(formed[:, b], axis=0)
        out["formed_at"].append(int(res.times[first].max()))
        worst = 0.0
        for i in range(N):
            s = first[i]
            team = leader[s, b] == leader[s, b, i]
            nn = nearest_distance(res.positions[s, b])
            worst = max(worst, float(nn[team].max() - TARGET))
            assert team.sum() > MIN_MEMBERS
        out["excess_at_report"].append(worst)
        final_nn = nearest_distance(res.positions[-1, b])
        out["final_nn_max"].append(float(final_nn.max()))
        assert final_nn.max() <= TARGET  # and still holds, the teams being frozen
    return out


def test_team_formation_with_given_leaders(record_property):
    def program():
        team = team_formation_with_leader(sense("leader"), INTRA, 1.0, condition)
        return {"velocity": team.velocity, "leader": team.leader, "formed": team.is_formed}

    res = simulate(program, 120.0)
    m = check_teams(res, leaders_must_be=GIVEN)
    for k, v in m.items():
        record_property(k, v)
    assert set(np.unique(res.outputs["leader"][-1])) == set(np.flatnonzero(GIVEN))
    # frozen: nobody moves once its team is formed
    assert np.abs(res.positions[-1] - res.positions[-5]).max() == 0.0
    assert max(m["excess_at_report"]) <= 1.0  # metres over TARGET, members still moving


def test_team_formation_with_elected_leaders(record_property):
    def program():
        team = team_formation(INTRA, 45.0, 1.0, condition)
        return {"velocity": team.velocity, "leader": team.leader, "formed": team.is_formed}

    res = simulate(program, 150.0)
    m = check_teams(res)
    for k, v in m.items():
        record_property(k, v)
    assert max(m["excess_at_report"]) <= 1.0


def _interleaved_teams() -> tuple[Network, np.ndarray]:
    """A 7×7 lattice split in two teams as a checkerboard (leaders 0 and 1)."""
    net = Network.grid(7, 7, step=10.0, radius=25.0)  # same-team cells 14 m, 20 m apart
    team_of = np.where(np.arange(N) % 2 == 0, 0, 1)
    return net, team_of


def test_inside_team_does_not_leak_across_teams():
    net, team_of = _interleaved_teams()

    def inside(k):
        lead = mid() == k
        got = broadcast(lead, mid()).astype(float)
        size = lib_count_in(lead)
        hops = gradient(lead, lambda: _ones())
        return Field(np.stack([got.data, size.data, hops.data], axis=-1))

    def leaky():  # the same, without the team's alignment: the other team's leader leaks in
        lead = (mid() == 0) | (mid() == 1)
        return broadcast(lead, mid()).astype(float)

    def program():
        team = Team(Field(np.asarray(team_of)[None] + 0 * mid().data), mid() >= 0, _zero_v())
        return {"inside": team.inside_team(inside), "leaky": leaky()}

    out = net.run(program, rounds=30).outputs
    got, size, hops = out["inside"][0, :, 0], out["inside"][0, :, 1], out["inside"][0, :, 2]
    np.testing.assert_array_equal(got, team_of)  # every device hears its own leader only
    for t in (0, 1):
        assert size[t] == (team_of == t).sum()  # C inside the team counts only its members
    # hop counts inside a team go through its own cells only
    assert hops[2] == 1.0 and hops[4] == 2.0
    assert (out["leaky"][0] != team_of).any()  # sanity: without align the test would fail


def _ones():
    from macroswarm.core import nbr_range

    d = nbr_range()
    return d.map(lambda a: d.xp.ones_like(a))


def _zero_v():
    return mid().map(lambda a: np.zeros(a.shape + (3,)))


@pytest.mark.parametrize("radius", [10.0])
def test_each_team_forms_its_own_circle_inside_team(radius, record_property):
    def program():
        team = team_formation_with_leader(sense("leader"), INTRA, 1.0, condition)
        v = team.inside_team(lambda lid: centered_circle(mid() == lid, radius, 0.5))
        return {"velocity": v, "leader": team.leader, "formed": team.is_formed}

    res = simulate(program, 200.0)
    lid = res.outputs["leader"][-1]
    p = res.positions[-1]
    fr = []
    for b in range(2):
        own = p[b, lid[b]]  # each device's own leader's position
        d = np.linalg.norm(p[b] - own, axis=-1)[~GIVEN]
        fr.append(float((np.abs(d - radius) <= 1.0).mean()))
    record_property("fraction_on_own_circle", fr)
    assert min(fr) >= 0.95, fr
    assert res.outputs["formed"][-1].all()


def test_count_in_is_the_library_block():
    assert count_in is lib_count_in
    assert ZERO.shape == (3,)
