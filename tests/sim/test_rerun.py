"""A second run of one Simulation reuses what the first prepared on the host.

The program's structure (JAX: traced once), the first neighbour plan and the adaptive range's
settled ranges are kept between runs; they are redone when a setting they came from changes,
and a run gives the same bits whether it prepared them or found them.
"""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import mid, nbr, sense
from macroswarm.lib import gradient
from macroswarm.sim import Simulation


def crowd(n: int, seed: int, replicas: int) -> np.ndarray:
    """``(B, N, 3)`` m: a third of the devices packed within 30 m, the rest spread over 600 m."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-300.0, 300.0, (replicas, n, 2))
    xy[:, : n // 3] = rng.normal(0.0, 15.0, (replicas, n // 3, 2))
    return np.concatenate([xy, np.zeros((replicas, n, 1))], axis=2)


def counted_program() -> tuple:
    traces = {"n": 0}

    def program() -> dict:
        traces["n"] += 1  # a Python side effect outside the computed values (still pure)
        d = gradient(mid() == 0)
        return {"d": d, "x": nbr(sense("position")).map(lambda v: v.sum(axis=-1)).min()}

    return program, traces


def make(program, backend: str, radius: float = 120.0) -> Simulation:
    return Simulation(
        program,
        crowd(60, 3, replicas=3),
        replicas=3,
        seed=5,
        radius=radius,
        dt=1.0,
        backend=backend,
        adaptive_range=8,
    )


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_a_second_run_gives_the_same_bits(backend: str) -> None:
    program, _ = counted_program()
    sim = make(program, backend)
    a = sim.run(12.0, record_every=4.0, record=("d", "x", "neighbours"))
    b = sim.run(12.0, record_every=4.0, record=("d", "x", "neighbours"))
    fresh = make(program, backend).run(12.0, record_every=4.0, record=("d", "x", "neighbours"))
    for k in ("d", "x", "neighbours"):
        np.testing.assert_array_equal(np.asarray(a.outputs[k]), np.asarray(b.outputs[k]))
        np.testing.assert_array_equal(np.asarray(a.outputs[k]), np.asarray(fresh.outputs[k]))
    assert np.asarray(a.outputs["neighbours"]).max() > 8  # the ranges were lowered somewhere


def test_jax_traces_the_program_once_for_repeated_runs() -> None:
    program, traces = counted_program()
    sim = make(program, "jax")
    sim.run(6.0, record=("d",))
    after_first = traces["n"]
    assert after_first >= 1
    sim.run(6.0, record=("d",))
    assert traces["n"] == after_first  # neither discovered nor compiled again
    sim.run(9.0, record=("d",))  # another duration, the same chunks (one sample each)
    assert traces["n"] == after_first
    sim.run(80.0, record=("d",), record_every=2.0)  # a new chunk (the counter counts)
    assert traces["n"] > after_first


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_changed_settings_are_prepared_again(backend: str) -> None:
    program, _ = counted_program()
    sim = make(program, backend)
    sim.run(6.0, record=("d",))
    with pytest.raises(AttributeError, match=r"frozen configuration.*sim.replace\(radius=...\)"):
        sim.radius = np.full(3, 80.0)
    # another simulation on the same runner: what the plan and the settled ranges came from
    sim = sim.replace(radius=80.0, runner=sim.runner)
    got = sim.run(6.0, record=("d", "neighbours"))
    want = make(program, backend, radius=80.0).run(6.0, record=("d", "neighbours"))
    for k in ("d", "neighbours"):
        np.testing.assert_array_equal(np.asarray(got.outputs[k]), np.asarray(want.outputs[k]))
    # (a stale plan would keep the 120 m neighbours, stale ranges the 120 m crowd's)
    got = sim.replace(adaptive_range=4, runner=sim.runner).run(6.0, record=("neighbours",))
    want4 = Simulation(
        program, crowd(60, 3, replicas=3), replicas=3, seed=5, radius=80.0, dt=1.0,
        backend=backend, adaptive_range=4,
    ).run(6.0, record=("neighbours",))  # fmt: skip
    np.testing.assert_array_equal(
        np.asarray(got.outputs["neighbours"]), np.asarray(want4.outputs["neighbours"])
    )
    assert not np.array_equal(
        np.asarray(want4.outputs["neighbours"]), np.asarray(want.outputs["neighbours"])
    )
