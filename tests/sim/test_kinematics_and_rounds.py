"""Actuation and kinematics (max speed, round-based vs long-standing goals) and round schedules."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import delta_time, mid, mux, nbr, rep, vec
from macroswarm.sim import Schedule, Simulation
from macroswarm.sim.world import deployments


def line(n: int, step: float = 1.0) -> np.ndarray:
    return np.stack([np.arange(n) * step, np.zeros(n), np.zeros(n)], axis=1)


def test_max_speed_is_respected_and_direction_kept() -> None:
    def program():
        return mux(mid() == 0, vec(10.0, 0.0), vec(0.3, 0.4))  # 10 m/s and 0.5 m/s

    sim = Simulation(
        program,
        line(2, 100.0),
        replicas=2,
        radius=1.0,
        dt=0.5,
        schedule=Schedule.sync(2.0),
        max_speed=[2.0, 0.25],
    )
    r = sim.run(5.0, record_every=0.5, record=("velocity",))
    speed = np.linalg.norm(r.outputs["velocity"], axis=-1)
    assert np.all(speed <= np.array([2.0, 0.25])[None, :, None] + 1e-12)
    moved = r.positions[-1] - r.initial_positions
    assert np.allclose(moved[0, 0], [10.0, 0, 0]) and np.allclose(moved[1, 0], [1.25, 0, 0])
    assert np.allclose(moved[0, 1], [1.5, 2.0, 0])  # under the limit: unchanged
    assert np.allclose(moved[1, 1] / np.linalg.norm(moved[1, 1]), [0.6, 0.8, 0])  # clamped


@pytest.mark.parametrize(("mode", "distance"), [("round", 5.0), ("long", 10.0)])
def test_round_goals_stop_with_the_rounds_long_goals_keep(mode: str, distance: float) -> None:
    sim = Simulation(
        lambda: vec(1.0, 0.0),
        line(3, 10.0),
        radius=1.0,
        dt=0.5,
        schedule=Schedule.sync(1.0, until=4.5),  # rounds at 0, 1, 2, 3, 4 s, then none
        actuation=mode,
        max_speed=5.0,
    )
    r = sim.run(10.0, record_every=0.5, record=("velocity", "rounds"))
    assert np.all(r.outputs["rounds"][-1] == 5)
    moved = r.positions[-1, 0, :, 0] - r.initial_positions[0, :, 0]
    assert np.allclose(moved, distance)
    v = r.outputs["velocity"][:, 0, :, 0]
    if mode == "round":  # valid for one period after the round of 4 s: moving until 5 s
        assert np.all(v[r.times <= 5.0] == 1.0) and np.all(v[r.times > 5.0] == 0.0)
    else:
        assert np.all(v == 1.0)


def test_periodic_rounds_fire_at_the_rate_with_a_phase_each() -> None:
    sim = Simulation(
        lambda: {"velocity": vec(), "dt": delta_time()},
        line(20),
        replicas=2,
        radius=1.0,
        dt=0.1,
        schedule=Schedule.periodic(0.5),
    )
    r = sim.run(20.0, record_every=0.1, record=("fired", "dt"))
    fired = r.outputs["fired"]  # (T, B, N)
    assert np.all(fired.sum(axis=0) == 10)  # 20 s at 0.5 Hz
    for b in range(2):
        for j in range(20):
            t = r.times[fired[:, b, j]] - 0.1  # the tick's start time
            assert np.allclose(np.diff(t), 2.0)
    phases = (r.times[fired.argmax(axis=0)] - 0.1).ravel()
    assert len(np.unique(np.round(phases, 6))) > 15 and phases.max() < 2.0
    dts = r.outputs["dt"][-1]
    assert np.allclose(dts, 2.0)  # delta_time: seconds since the previous round


def test_poisson_rounds_have_the_mean_rate() -> None:
    sim = Simulation(
        lambda: vec(), line(200), replicas=2, radius=1.0, dt=0.1, schedule=Schedule.poisson(1.0)
    )
    r = sim.run(50.0, record_every=50.0, record=("rounds",))
    per = r.outputs["rounds"][-1]
    assert abs(per.mean() - 50.0) < 1.5  # 400 counts ≈ Poisson(50): s.e. of the mean 0.35
    assert abs(per.std() - np.sqrt(50.0)) < 1.5  # exponential gaps: Poisson spread


def test_devices_that_do_not_fire_keep_state_goal_and_export() -> None:
    def program():
        count = rep(0, lambda c: c + 1)
        seen = nbr(count).max(include_self=False)
        return {"velocity": mux(count % 2 == 0, vec(1.0), vec(-1.0)), "count": count, "seen": seen}

    sim = Simulation(
        program,
        line(2),
        radius=1000.0,
        dt=0.1,
        schedule=Schedule.poisson(0.5),
        actuation="long",
        retention=1000.0,
    )
    r = sim.run(60.0, record_every=0.1, record=("count", "rounds", "goal", "seen", "fired"))
    count, rounds_ = r.outputs["count"][:, 0], r.outputs["rounds"][:, 0]
    assert np.array_equal(count, rounds_)  # state advances exactly once per round
    goal = r.outputs["goal"][:, 0, :, 0]
    assert np.array_equal(goal, np.where(count == 0, 0.0, np.where(count % 2 == 0, 1.0, -1.0)))
    # device 0's view of device 1, taken at device 0's rounds, is device 1's count as of
    # the tick before (its last export), never a value device 1 has not sent
    f0 = r.outputs["fired"][:, 0, 0]
    prev1 = np.concatenate([[0], count[:-1, 1]])
    seen = r.outputs["seen"][:, 0, 0]
    got = f0 & (prev1 > 0)
    assert got.sum() > 10 and np.array_equal(seen[got], prev1[got])


def test_schedule_errors() -> None:
    with pytest.raises(ValueError, match="above one round per tick"):
        Simulation(lambda: vec(), line(2), radius=1.0, dt=1.0, schedule=Schedule.sync(2.0))
    with pytest.raises(ValueError, match="kind must be one of"):
        Schedule("sometimes")
    with pytest.raises(ValueError, match="rate must be > 0"):
        Simulation(lambda: vec(), line(2), radius=1.0, schedule=Schedule.sync(0.0))
    with pytest.raises(ValueError, match="actuation must be"):
        Simulation(lambda: vec(), line(2), radius=1.0, actuation="forever")
    with pytest.raises(ValueError, match="velocity must be a vector field"):
        Simulation(lambda: mid() * 1.0, line(2), radius=1.0).run(1.0)
    with pytest.raises(ValueError, match="max_speed must be >= 0"):
        Simulation(lambda: vec(), line(2), radius=1.0, max_speed=-1.0)
    with pytest.raises(ValueError, match="one per replica"):
        Simulation(lambda: vec(), line(2), radius=[1.0, 2.0, 3.0], replicas=2)
    with pytest.raises(ValueError, match="whole number of ticks"):
        Simulation(lambda: vec(), line(2), radius=1.0, dt=0.3).run(1.0)


def test_deployment_and_max_speed_per_replica_in_one_run() -> None:
    d = deployments.grid((0, 0), (3, 3), step=1.0)
    sim = Simulation(lambda: vec(1.0), d, replicas=3, radius=1.5, max_speed=[0.0, 1.0, 2.0])
    r = sim.run(3.0)
    dx = (r.positions[-1] - r.initial_positions)[..., 0]
    assert np.allclose(dx, np.array([0.0, 3.0, 3.0])[:, None])  # goal 1 m/s under 2 m/s
