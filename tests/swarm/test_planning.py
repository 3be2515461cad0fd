"""Swarm planning: missions of plans run once or repeatedly, by every device or led."""

from __future__ import annotations

import numpy as np
import pytest
from swarmsim import integrate, jittered_grid, run_example, run_scenario

from macroswarm.core import ZERO, mid, normalize, timestamp
from macroswarm.lib import broadcast
from macroswarm.sim import Network
from macroswarm.swarm.flocking import OneHopNeighbourhoodWithinRange, separation
from macroswarm.swarm.movement import go_to, is_close, stand_still
from macroswarm.swarm.planning import Mission, Plan, execute, plan

G1, G2 = np.array([80.0, 0.0, 0.0]), np.array([80.0, 80.0, 0.0])
START = jittered_grid(4, 4, 10.0, 2.0, replicas=3, seed=5)


def _two_goals(repeat: bool, lead=True):
    ex = execute.repeat if repeat else execute.once
    return ex(
        plan(go_to(G1)).end_when(is_close(G1)),
        plan(lambda: go_to(G2)).end_when(lambda: is_close(G2)),  # callables work too
    ).run_with_index(lead)


def _visits(near: np.ndarray) -> np.ndarray:
    """Number of separate arrivals in a (T, ...) boolean series."""
    a = near.astype(int)
    return (np.diff(a, axis=0) == 1).sum(0) + a[0]


def test_once_reaches_goal_one_then_goal_two_then_stops() -> None:
    def program():
        i, v = _two_goals(repeat=False)
        return {"velocity": v, "i": i}

    tr = integrate(program, START, 30.0, 200, record=("i",))
    p = tr.positions[:-1]
    near1 = np.linalg.norm(p - G1, axis=-1) <= 10.0
    near2 = np.linalg.norm(p - G2, axis=-1) <= 10.0
    t1, t2 = near1.argmax(0), near2.argmax(0)
    assert near1.any(0).all() and near2.any(0).all()
    assert (t1 < t2).all()  # measured: goal one by t = 77 s, goal two from t = 111 s
    assert (t2 - t1 >= 60).all()  # the 80 m leg between them, at 1 m/s
    np.testing.assert_array_equal(tr.outputs["i"][-1], 2)  # the mission is over
    np.testing.assert_array_equal(tr.velocity[-10:], 0.0)  # and everyone stands still
    assert (np.linalg.norm(tr.positions[-1] - G2, axis=-1) <= 10.0).all()


def test_repeat_loops_between_the_goals() -> None:
    def program():
        i, v = _two_goals(repeat=True)
        return {"velocity": v, "i": i}

    tr = integrate(program, START, 30.0, 400, record=("i",))
    p = tr.positions[:-1]
    v1 = _visits(np.linalg.norm(p - G1, axis=-1) <= 10.0)
    v2 = _visits(np.linalg.norm(p - G2, axis=-1) <= 10.0)
    assert v1.min() >= 3 and v2.min() >= 2  # measured 3 and 2 in 400 s
    i = tr.outputs["i"]
    assert set(np.unique(i)) == {0, 1}
    assert ((np.diff(i, axis=0) == -1).sum(0) >= 2).all()  # restarted at least twice


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_the_leader_decides_and_everyone_follows(backend: str) -> None:
    """On a 7-hop line, the leader's plan index reaches device k k rounds later; the plans end
    on the leader's clock."""
    net = Network.grid(1, 8, step=10.0)

    def program():
        mission = execute.once(
            plan(go_to((0.0, 100.0))).end_when(timestamp() >= 3.0),
            plan(go_to((100.0, 0.0))).end_when(timestamp() >= 6.0),
        )
        i, v = mission.run_with_index(mid() == 0)
        return {"i": i, "v": v}

    h = net.run(program, rounds=20, history=True, backend=backend).history
    i = h["i"][:, 0]  # (R, N)
    t_switch = (i >= 1).argmax(0)
    t_end = (i >= 2).argmax(0)
    np.testing.assert_array_equal(t_switch, 4 + np.arange(8))
    np.testing.assert_array_equal(t_end, 7 + np.arange(8))
    # a follower's velocity is the behaviour of its current plan
    v = h["v"][:, 0]
    np.testing.assert_allclose(v[i == 0][:, 1], 1.0, atol=0.2)
    np.testing.assert_array_equal(v[i == 2], 0.0)


def test_team_mission_of_the_paper() -> None:
    """The second listing of the paper: go to one goal, then the other, the leader deciding
    with the broadcast of its own `is_close`. The devices keep apart (separation): a cluster
    collapsed on one point would pass stale values around on zero-length hops and never hear
    of the leader's switch (the share-based gradient's slow rise)."""
    lead_id = 5
    q = OneHopNeighbourhoodWithinRange(8.0)

    def program():
        lead = mid() == lead_id
        keep = separation(ZERO, q, weighting="inverse_distance")
        m = execute.once(
            plan(normalize(go_to(G1) + keep)).end_when(broadcast(lead, is_close(G1))),
            plan(normalize(go_to(G2) + keep)).end_when(broadcast(lead, is_close(G2))),
        )
        i, v = m.run_with_index(lead)
        return {"velocity": v, "i": i}

    tr = integrate(program, START, 30.0, 220, record=("i",))
    i = tr.outputs["i"]
    # the whole group switches plans within a few rounds of the leader
    for k in (1, 2):
        t = (i >= k).argmax(0)
        assert (i[-1] >= k).all()
        assert (t.max(-1) - t.min(-1) <= 4).all()  # measured 3 rounds
        np.testing.assert_array_equal(t[:, lead_id], t.min(-1))  # the leader first
    np.testing.assert_array_equal(i[-1], 2)
    assert (np.linalg.norm(tr.positions[-1] - G2, axis=-1) <= 30.0).all()  # measured 25 m


def test_mission_building_errors() -> None:
    with pytest.raises(ValueError, match="at least one plan"):
        execute.once()
    with pytest.raises(TypeError, match="plan 1"):
        execute.repeat(plan(stand_still), stand_still)
    m = execute.once([plan(1.0), plan(2.0)])
    assert isinstance(m, Mission) and not m.repeat and len(m.plans) == 2
    p = plan(1.0)
    assert isinstance(p, Plan) and p.condition is False
    assert p.end_when(True).condition is True


# -- the scenario and the example of the family ------------------------------------------------


def test_two_goal_plan_scenario() -> None:
    m = run_scenario("two-goal-plan", 300.0)
    plan_index = m["plan"]  # mean over the devices, (T, B)
    assert (np.diff(plan_index, axis=0) >= 0).all()  # never back to an earlier goal
    assert (plan_index[-1] == 2.0).all()
    g1, g2 = m["goal_one_distance"], m["goal_two_distance"]
    t1 = g1.argmin(axis=0)
    assert (g1.min(axis=0) < 20.0).all() and (g2[-1] < 20.0).all()  # measured 13.7 m
    assert (g2[t1] > 60.0).all()  # goal one first, far from goal two then


def test_two_goal_plan_example() -> None:
    m = run_example("two_goal_plan")
    assert m["reached_one_first"] == 1.0 and m["final_plan"] == 2.0
    assert m["final_distance_two"] <= 10.0
