"""The environment: obstacle sensing, alarms that spawn over time and are healed by actuation."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import mid, mux, norm, sense, vec
from macroswarm.sim import Alarms, Environment, Obstacles, Simulation


def test_obstacles_are_sensed_as_vectors_to_their_edge_within_range() -> None:
    env = Environment(
        obstacles=Obstacles([(10, 0), (50, 0), (0, 1)], radii=[2.0, 1.0, 3.0], sensing_range=9.0)
    )
    pos = np.array([[0.0, 0, 0], [40.0, 0, 0]])
    sim = Simulation(lambda: vec(), pos, radius=1.0, environment=env)
    r = sim.run(1.0, record=("obstacles", "obstacles_mask"))
    o, m = r.outputs["obstacles"][0, 0], r.outputs["obstacles_mask"][0, 0]
    assert np.allclose(o[0, 0], [8, 0, 0]) and m[0, 0]  # 10 - 2 m away, in range
    assert not m[0, 1] and m[1, 1]  # the far obstacle: only device 1 (9 m from its edge)
    assert np.allclose(o[1, 1], [9, 0, 0]) and not m[1, 0]  # 40 → 10: 28 m away
    assert m[0, 2] and np.linalg.norm(o[0, 2]) < 1e-5  # inside: a tiny vector to the centre
    assert o[0, 2, 1] > 0


def test_alarms_spawn_are_sensed_and_healed_by_actuation() -> None:
    alarms = Alarms(
        times=[0.0, 5.0, 5.0],
        positions=[(10, 0), (20, 0), (100, 100)],
        sense_radius=15.0,
        heal_radius=2.0,
    )

    def program():
        healer = sense("healer")
        target = sense("danger_position")
        go = mux(sense("danger") & healer, target - sense("position"), vec())
        near = norm(target - sense("position")) <= 1.0
        return {"velocity": go, "actuators": {"heal": healer & sense("danger") & near}}

    pos = np.array([[0.0, 0, 0], [25.0, 0, 0]])
    sim = Simulation(
        program,
        pos,
        radius=100.0,
        max_speed=2.0,
        environment=Environment(alarms=alarms),
        sensors={"healer": np.array([True, False])},
    )

    def active(frame, xp):
        return frame.env["alarms_active"].sum(axis=1)

    r = sim.run(30.0, record=("danger", "danger_vector"), metrics={"active": active})
    act = r.metrics["active"][:, 0]
    assert act[r.times == 1.0] == 1 and act[r.times == 5.0] == 3  # 1 at 0 s, 2 more at 5 s
    assert act[r.times == 6.0] == 2  # the healer reached (10, 0) at 5 s and healed it
    # the healer reaches (10, 0) at 5 s (2 m/s), heals it, then goes for (20, 0), leaving
    # (100, 100) out of everyone's range: one alarm remains
    assert act[-1] == 1
    assert r.outputs["danger"][0, 0, 1]  # device 1 senses (10, 0) 15 m away at 1 s ...
    assert np.allclose(r.outputs["danger_vector"][0, 0, 1], [-15, 0, 0])
    assert not r.outputs["danger"][-1, 0, 1]  # ... and nothing once both are healed


def test_alarm_spawn_processes_are_per_replica_and_batch_independent() -> None:
    def run(replicas: int, seed: int) -> np.ndarray:
        env = Environment(alarms=Alarms(every=10.0, box=((100, 100), (200, 300)), until=55.0))
        sim = Simulation(
            lambda: vec(),
            np.zeros((2, 3)),
            replicas=replicas,
            seed=seed,
            radius=1.0,
            environment=env,
        )

        def spawned(frame, xp):
            return frame.env["alarms_spawned"].sum(axis=1)

        r = sim.run(100.0, record_every=10.0, metrics={"spawned": spawned})
        static = sim.world(100.0).env["alarms"]
        assert np.array_equal(r.metrics["spawned"][:, 0], [2, 3, 4, 5, 6, 6, 6, 6, 6, 6])
        return static["positions"]

    batch, alone = run(4, 10), run(1, 12)
    assert np.array_equal(batch[2], alone[0]) and not np.array_equal(batch[0], batch[1])
    assert np.all((batch[..., 0] >= 100) & (batch[..., 0] <= 200))
    assert np.all((batch[..., 1] >= 100) & (batch[..., 1] <= 300))
    poisson = Alarms(rate=0.1, box=((0, 0), (1, 1)), until=1000.0)
    t = poisson.resolve(np.arange(50, dtype=np.uint64), 1, 2000.0)["times"]
    assert abs(np.isfinite(t).sum(axis=1).mean() - 100) < 5 and np.nanmax(t[np.isfinite(t)]) <= 1000


def test_poisson_alarm_slots_do_not_depend_on_the_replicas_seeds() -> None:
    # every batch of a sweep gets the same array shapes (one compiled program), and a batch's
    # draws are those of its replicas alone
    from macroswarm.sim.world.environment import POISSON_TAIL, poisson_slots

    poisson = Alarms(rate=10 / 3000, box=((0, 0), (1, 1)), until=3000.0)
    parts = [poisson.resolve(np.arange(s, s + 64, dtype=np.uint64), 1, 5400.0) for s in (0, 64)]
    counts = [np.isfinite(p["times"]).sum(axis=1) for p in parts]
    assert counts[0].max() != counts[1].max() or counts[0].tolist() != counts[1].tolist()
    assert parts[0]["times"].shape == parts[1]["times"].shape == (64, poisson_slots(10.0))
    both = poisson.resolve(np.arange(0, 128, dtype=np.uint64), 1, 5400.0)
    assert np.array_equal(both["times"][64:], parts[1]["times"])
    assert np.array_equal(both["positions"][:64], parts[0]["positions"])
    # the slots cover the count but in a tail of probability < POISSON_TAIL (checked by the
    # Poisson pmf summed independently, in log space)
    from math import exp, lgamma, log

    for lam in (0.5, 10.0, 36.0, 400.0):
        k = poisson_slots(lam)
        tail = 1.0 - sum(exp(i * log(lam) - lam - lgamma(i + 1)) for i in range(k + 1))
        below = 1.0 - sum(exp(i * log(lam) - lam - lgamma(i + 1)) for i in range(k))
        assert tail < POISSON_TAIL + 1e-13 and below >= POISSON_TAIL - 1e-13, lam
    assert poisson_slots(0.0) == 1


def test_environment_errors() -> None:
    with pytest.raises(ValueError, match="exactly one spawn process"):
        Alarms()
    with pytest.raises(ValueError, match="obstacle centers"):
        Obstacles(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="provided by the simulator"):
        Simulation(
            lambda: vec(),
            np.zeros((2, 3)),
            radius=1.0,
            environment=Environment(alarms=Alarms(every=1.0)),
            sensors={"danger": np.zeros(2)},
        )
    with pytest.raises(ValueError, match="actuators"):
        Simulation(
            lambda: {"velocity": vec(), "actuators": mid()}, np.zeros((2, 3)), radius=1.0
        ).run(1.0)
