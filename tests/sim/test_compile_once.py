"""A JAX run compiles its chunk once: the state handed from one chunk to the next keeps the
input types of the first (no weakly typed leaf that would make JAX trace and compile again)."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import mid, random_direction, rep
from macroswarm.lib import gradient
from macroswarm.sim import Schedule, Simulation
from macroswarm.sim.world import deployments

pytest.importorskip("jax")


def program():
    d = gradient(mid() == 0)
    rep(0.0, lambda c: c + 0.5)
    return {"velocity": random_direction() * 0.5, "d": d}


def make(schedule: Schedule, loss: float) -> Simulation:
    return Simulation(
        program,
        deployments.grid((0, 0), (30, 30), step=10, jitter=1.0),
        replicas=2,
        seed=3,
        radius=12.0,
        schedule=schedule,
        loss=loss,
        backend="jax",
    )


@pytest.mark.parametrize(
    "schedule, loss",
    [(Schedule.sync(1.0), 0.0), (Schedule.periodic(1.0), 0.2)],
    ids=["synchronous", "periodic-lossy"],
)
def test_every_chunk_after_the_first_reuses_its_compiled_program(schedule, loss) -> None:
    sim = make(schedule, loss)
    r = sim.run(12.0, record=("d",), chunk=2)  # 6 chunks of 2 samples
    assert r.times.shape[0] == 12
    fns = list(sim.runner.compiled._fns.values())
    assert len(fns) == 1
    assert fns[0]._cache_size() == 1  # 2: the second chunk was traced and compiled again
    # the numbers do not depend on the chunking
    whole = make(schedule, loss).run(12.0, record=("d",))
    np.testing.assert_array_equal(np.asarray(r.outputs["d"]), np.asarray(whole.outputs["d"]))


def test_a_user_loop_of_steps_compiles_one_step() -> None:
    sim = make(Schedule.sync(1.0), 0.0)
    world, state = sim.init(duration=10.0)
    for _ in range(3):
        state = sim.step(world, state)
    fns = list(sim.runner.compiled._fns.values())
    assert len(fns) == 1 and fns[0]._cache_size() == 1
    assert int(np.asarray(state.tick)) == 3
