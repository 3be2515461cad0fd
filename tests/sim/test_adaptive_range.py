"""Adaptive range (``Simulation(adaptive_range=m)``): crowded devices lower their range.

Checked against an independent all-pairs computation, across the searches (numpy exact, JAX
dense and cells) and through whole runs on both backends."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import mid
from macroswarm.lib import gradient
from macroswarm.sim import Simulation
from macroswarm.sim.world.search import SearchPlan, unit_disk_neighbours
from macroswarm.sim.world.search.plan import initial_plan
from macroswarm.sim.world.search.ranges import initial_ranges, next_ranges


def crowd(n: int, seed: int, replicas: int = 1) -> np.ndarray:
    """A dense core in a sparser cloud, ``(B, N, 3)`` m (some z spread: 3-D cells too)."""
    rng = np.random.default_rng(seed)
    core = rng.normal(0.0, 25.0, (replicas, n // 2, 2))
    cloud = rng.uniform(-500.0, 500.0, (replicas, n - n // 2, 2))
    xy = np.concatenate([core, cloud], axis=1)
    return np.concatenate([xy, rng.normal(0.0, 2.0, (replicas, n, 1))], axis=2)


def brute_links(pos: np.ndarray, radius: float, rho2: np.ndarray) -> np.ndarray:
    """``(N, N)`` links of one replica: within the radio range and within both ranges."""
    d = pos[:, None, :] - pos[None, :, :]
    d2 = (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + d[..., 2] * d[..., 2]
    n = len(pos)
    return (
        (d2 <= radius * radius)
        & (d2 <= np.minimum(rho2[:, None], rho2[None, :]))
        & ~np.eye(n, dtype=bool)
    )


def as_sets(idx: np.ndarray, valid: np.ndarray) -> list:
    b, n, _ = idx.shape
    return [[frozenset(idx[r, i][valid[r, i]].tolist()) - {i} for i in range(n)] for r in range(b)]


def test_numpy_links_equal_an_all_pairs_computation() -> None:
    pos = crowd(240, 0)
    r = 100.0
    _, v0 = unit_disk_neighbours(pos, r)
    rho2 = initial_ranges(np, v0.sum(axis=2) - 1, r * r, 10)
    idx, valid = unit_disk_neighbours(pos, r, ranges=rho2)
    want = brute_links(pos[0], r, rho2[0])
    got = np.zeros_like(want)
    for i, s in enumerate(as_sets(idx, valid)[0]):
        got[i, list(s)] = True
    np.testing.assert_array_equal(got, want)
    assert (got == got.T).all()  # symmetric: a parent hears its child
    assert v0.sum(axis=2).max() - 1 > 100  # the crowd is real ...
    assert (rho2 < r * r).any() and (rho2 == r * r).any()  # ... and lowers some ranges only


@pytest.mark.parametrize("m", [12, 20])
def test_adapt_bounds_the_degree_of_a_uniform_crowd_and_keeps_it_connected(m: int) -> None:
    rng = np.random.default_rng(3)
    pos = np.concatenate([rng.uniform(0, 400, (1, 900, 2)), np.zeros((1, 900, 1))], axis=2)
    r = 100.0
    _, v0 = unit_disk_neighbours(pos, r)
    rho2 = initial_ranges(np, v0.sum(axis=2) - 1, r * r, m)
    for _ in range(3):  # the tick's update, from the degrees it had
        idx, valid = unit_disk_neighbours(pos, r, ranges=rho2)
        rho2 = next_ranges(np, rho2, valid.sum(axis=2) - 1, r * r, m)
    deg = valid.sum(axis=2) - 1
    assert (v0.sum(axis=2) - 1).mean() > 4 * m  # crowded at the radio's range
    assert deg.mean() <= 1.2 * m and deg.max() <= 3 * m
    assert n_components(idx[0], valid[0]) == 1


def n_components(idx: np.ndarray, valid: np.ndarray) -> int:
    """Connected components of a slot layout ``(N, K)`` (label propagation to the minimum)."""
    label = np.arange(len(idx))
    while True:
        new = np.where(valid, label[idx], len(idx)).min(axis=1)
        if (new == label).all():
            return len(np.unique(label))
        label = new


def test_a_table_as_large_as_the_crowd_is_the_unit_disk() -> None:
    pos = crowd(200, 1, replicas=2)
    r = np.array([90.0, 60.0])
    idx0, valid0 = unit_disk_neighbours(pos, r)
    idx, valid = unit_disk_neighbours(pos, r, adapt=int(valid0.sum(axis=2).max()))
    np.testing.assert_array_equal(idx, idx0)
    np.testing.assert_array_equal(valid, valid0)


def test_jax_searches_equal_numpy() -> None:
    import jax

    from macroswarm.core.backend import get
    from macroswarm.sim.world.search import cells_jax, dense_jax

    jnp = get("jax")  # 64-bit JAX, as the simulator runs it
    pos = crowd(300, 2, replicas=2)
    r = np.array([100.0, 70.0])
    alive = np.random.default_rng(5).random((2, 300)) > 0.1
    _, v0 = unit_disk_neighbours(pos, r, active=alive)
    rho2 = initial_ranges(np, v0.sum(axis=2) - 1, (r * r)[:, None], 12)
    idx, valid = unit_disk_neighbours(pos, r, active=alive, ranges=rho2)
    want = as_sets(idx, valid)
    k = idx.shape[2] + 3
    args = (jnp.asarray(pos), jnp.asarray(r), jnp.asarray(alive), jnp.asarray(rho2))
    plan = SearchPlan(k, adapt=12)
    out = jax.jit(lambda p, rr, a, g: dense_jax.search(p, rr, a, plan, g))(*args)
    assert as_sets(np.asarray(out[0]), np.asarray(out[1])) == want and not out[2].any()
    cplan, _ = initial_plan(pos, r, k, "cells", 12)
    out = jax.jit(lambda p, rr, a, g: cells_jax.search(p, rr, a, cplan, g))(*args)
    assert as_sets(np.asarray(out[0]), np.asarray(out[1])) == want and not out[2].any()


def _gradient_run(backend: str, adapt: int | None, seconds: float = 6.0):
    def program():
        return {"g": gradient(mid() == 0), "velocity": np.zeros(3)}

    sim = Simulation(program, crowd(160, 4)[0], radius=80.0, backend=backend, adaptive_range=adapt)
    return sim, sim.run(seconds, record=("g", "neighbours"))


def test_runs_agree_on_both_backends_and_bound_the_neighbours() -> None:
    _, a = _gradient_run("numpy", 10)
    sim, b = _gradient_run("jax", 10)
    # the same links (the neighbour counts, exactly); the distances up to XLA's rounding
    np.testing.assert_allclose(np.asarray(a.outputs["g"]), np.asarray(b.outputs["g"]), rtol=1e-12)
    nb = np.asarray(a.outputs["neighbours"])
    np.testing.assert_array_equal(nb, np.asarray(b.outputs["neighbours"]))
    _, u = _gradient_run("numpy", None)
    assert np.asarray(u.outputs["neighbours"]).max() > 4 * nb.max()
    assert nb.max() <= 2 * 10  # the peaked core too (its ranges settled before the first tick)
    assert sim.config()["adaptive_range"] == 10


def test_adaptive_range_is_checked() -> None:
    with pytest.raises(ValueError, match="adaptive_range"):
        Simulation(lambda: {}, np.zeros((2, 3)), radius=1.0, adaptive_range=0)
