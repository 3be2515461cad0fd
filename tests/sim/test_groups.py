"""Replica groups (``Simulation(threads=G)``): a JAX run's replicas as G batches at once, one
thread each, with the same results as one batch — bit for bit, across every model that reads
per-replica inputs, a capacity that grows in one group only, and a streamed run."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import mid, mux, nbr, normalize, random_direction, random_uniform, sense
from macroswarm.lib import C, gradient
from macroswarm.sim import Failures, Schedule, Simulation
from macroswarm.sim.driver import runner
from macroswarm.sim.world import deployments
from macroswarm.sim.world.groups import bounds, group_count


def program():
    d = gradient(mid() == 0)
    size = C(d, "sum", 1.0)
    wander = random_direction() * random_uniform(0.5, 1.5) * sense("gain")
    pull = normalize(nbr(sense("position")).mean(include_self=False) - sense("position"))
    return {"velocity": mux(mid() == 0, wander * 0.0, wander + pull), "d": d, "size": size}


def build(threads: int, schedule: Schedule | None = None, **kw) -> Simulation:
    b = 6
    return Simulation(
        program,
        deployments.grid((0, 0), (60, 60), step=10, jitter=2.0),
        replicas=b,
        seed=40,
        radius=np.linspace(12.0, 19.0, b),
        schedule=schedule or Schedule.poisson(0.8),
        dt=0.5,
        max_speed=np.linspace(0.5, 2.0, b),
        loss=np.array([0.0, 0.1, 0.2, 0.0, 0.3, 0.05]),
        noise=np.linspace(0.0, 2.0, b),
        failures=Failures(fraction=np.linspace(0.0, 0.35, b), at=5.0, back_at=12.0, protected=[0]),
        params={"gain": np.linspace(0.5, 1.5, b)},
        backend="jax",
        threads=threads,
        **kw,
    )


RECORD = ("d", "size", "position", "rounds", "neighbours", "alive")
METRICS = {"spread": lambda f, xp: f.positions[..., 0].std(axis=1)}


def same(a, b) -> None:
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.alive, b.alive)
    for k in RECORD:
        np.testing.assert_array_equal(np.asarray(a.outputs[k]), np.asarray(b.outputs[k]), k)
    for k in METRICS:
        np.testing.assert_array_equal(np.asarray(a.metrics[k]), np.asarray(b.metrics[k]), k)
    for k in ("sent", "delivered", "rounds"):
        assert a.stats[k] == b.stats[k], k


def failures_happened_and_were_undone(want) -> None:
    alive = np.asarray(want.outputs["alive"])
    assert alive.all(axis=2).any()  # failures happened ...
    assert not alive.all()  # ... and were undone


def test_groups_give_the_bits_of_one_batch() -> None:
    # three groups of two (a middle group between two others); two groups of three, of the
    # same schedule, are the capacity test's below, and with an explicit schedule the next one
    one = build(1)
    assert len(runner.group_bounds(one)) == 1
    want = one.run(20.0, record=RECORD, metrics=METRICS, record_every=1.0)
    sim = build(3)
    assert len(runner.group_bounds(sim)) == 3
    got = sim.run(20.0, record=RECORD, metrics=METRICS, record_every=1.0)
    same(want, got)
    failures_happened_and_were_undone(want)
    assert got.config["threads"] == 3


def test_an_explicit_schedule_and_a_streamed_run(tmp_path) -> None:
    rng = np.random.default_rng(1)
    mask = rng.random((40, 6, 49)) < 0.7  # (ticks, B, N): sliced on its replica axis
    want = build(1, Schedule.explicit(mask)).run(20.0, record=RECORD, metrics=METRICS)
    got = build(2, Schedule.explicit(mask)).run(
        20.0, record=RECORD, metrics=METRICS, out=tmp_path / "run"
    )
    same(want, got)


def test_a_capacity_grown_in_one_group_serves_all() -> None:
    # two groups of three: replicas 0-2 stay within 12 m; 3-5 get 19 m and more neighbours
    # than 6 slots hold
    want = build(1, capacity=6).run(15.0, record=RECORD, metrics=METRICS)
    sim = build(2, capacity=6)
    assert len(runner.group_bounds(sim)) == 2
    got = sim.run(15.0, record=RECORD, metrics=METRICS)
    same(want, got)
    failures_happened_and_were_undone(want)
    assert got.config["threads"] == 2
    grown = got.outcome["stats"]["reallocations"]
    assert grown and {tuple(r["replicas"]) for r in grown} <= {(0, 3), (3, 6)}
    assert got.outcome["neighbours"]["capacity"] == want.outcome["neighbours"]["capacity"]


def test_the_group_count() -> None:
    assert group_count(80, 2) == 2 and group_count(81, 2) == 1 and group_count(9, 4) == 3
    assert group_count(1, None) == 1 and group_count(3, 8) == 1  # groups of two at least
    assert group_count(6, 8) == 3 and len(runner.group_bounds(build(6))) == 3
    assert bounds(6, 3) == [(0, 2), (2, 4), (4, 6)]
    with pytest.raises(ValueError, match="threads"):
        build(0)
