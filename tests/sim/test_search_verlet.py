"""The ``"verlet"`` search (lists kept over ticks) against the numpy cell list, and its edge
carry against :func:`macroswarm.engine.inbox.carry_edges`."""

from __future__ import annotations

import numpy as np
import pytest

jax = pytest.importorskip("jax")

from macroswarm.core.backend import get  # noqa: E402
from macroswarm.engine import inbox  # noqa: E402
from macroswarm.sim.world.search import (  # noqa: E402
    initial_plan,
    pad_slots,
    unit_disk_neighbours,
    verlet,  # noqa: E402
)

jnp = get("jax")
R = 20.0


def lattice(b: int, side: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2) * 10.0
    p = np.zeros((b, side * side, 3))
    p[..., :2] = g[None] + rng.uniform(-2.0, 2.0, (b, side * side, 2))
    return p


def moved(p: np.ndarray, by: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 2 * np.pi, p.shape[:2])
    r = by * rng.uniform(0, 1, p.shape[:2])
    return p + np.stack([np.cos(a) * r, np.sin(a) * r, 0 * a], -1)


def exact(p: np.ndarray, alive: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    idx, valid = unit_disk_neighbours(p, np.full(p.shape[0], R), active=alive)
    return pad_slots(np, idx, valid, k)


@pytest.mark.parametrize("seed", [0, 1])
def test_kept_list_gives_the_exact_slots(seed):
    p0 = lattice(2, 24, seed)  # 576 devices, ~12 in range
    plan, _ = initial_plan(p0, np.full(2, R), None, "verlet", step=1.0)
    assert plan.method == "verlet" and plan.skin > 0 and plan.listed > 0
    alive = np.ones(p0.shape[:2], bool)
    alive[1, ::7] = False
    radius = jnp.full((2,), R)
    cand, count, over, _ = jax.jit(lambda p, a: verlet.build(p, radius, a, plan))(
        jnp.asarray(p0), jnp.asarray(alive)
    )
    assert not bool(over.any())
    fn = jax.jit(lambda c, n, p, a: verlet.slots(c, n, p, radius, a, plan.capacity))
    for step in range(4):  # still within the skin: the same slots as a fresh exact search
        p = moved(p0, verlet.MARGIN * plan.skin * 0.999, seed * 10 + step)
        assert not bool(verlet.stale(jnp.asarray(p), jnp.asarray(p0), alive, alive, plan.skin))
        idx, valid, overflow, degree, _ = fn(cand, count, jnp.asarray(p), jnp.asarray(alive))
        want_idx, want_valid = exact(p, alive, plan.capacity)
        assert not bool(overflow.any())
        np.testing.assert_array_equal(np.asarray(valid), want_valid)
        np.testing.assert_array_equal(np.asarray(idx), want_idx)
        np.testing.assert_array_equal(np.asarray(degree), want_valid.sum(axis=2) - 1)
    far = moved(p0, 0.0, 0)
    far[0, 3, 0] += verlet.MARGIN * plan.skin * 1.01
    assert bool(verlet.stale(jnp.asarray(far), jnp.asarray(p0), alive, alive, plan.skin))
    assert bool(verlet.stale(jnp.asarray(p0), jnp.asarray(p0), alive, ~alive, plan.skin))


def test_stateless_search_matches_exact():
    p = lattice(1, 25, 3)
    plan, _ = initial_plan(p, np.full(1, R), None, "verlet", step=1.0)
    alive = np.ones(p.shape[:2], bool)
    idx, valid, overflow, _ = jax.jit(
        lambda p: verlet.search(p, jnp.full((1,), R), jnp.asarray(alive), plan)
    )(jnp.asarray(p))
    want_idx, want_valid = exact(p, alive, plan.capacity)
    np.testing.assert_array_equal(np.asarray(idx), want_idx)
    np.testing.assert_array_equal(np.asarray(valid), want_valid)


def test_carry_by_words_equals_carry_edges():
    p0 = lattice(2, 24, 5)
    plan, _ = initial_plan(p0, np.full(2, R), None, "verlet", step=1.0)
    alive = jnp.ones(p0.shape[:2], bool)
    radius = jnp.full((2,), R)
    cand, count, _, _ = verlet.build(jnp.asarray(p0), radius, alive, plan)
    p1 = moved(p0, 2.0, 6)
    p2 = moved(p1, 2.0, 7)
    i1, v1, _, d1, w1 = verlet.slots(cand, count, jnp.asarray(p1), radius, alive, plan.capacity)
    i2, v2, _, d2, w2 = verlet.slots(cand, count, jnp.asarray(p2), radius, alive, plan.capacity)
    assert not np.array_equal(np.asarray(i1), np.asarray(i2))  # the topology changed
    rng = np.random.default_rng(8)
    t1 = jnp.asarray(np.where(np.asarray(v1)[:, :, 1:], rng.integers(0, 50, v1[:, :, 1:].shape),
                              inbox.NEVER))  # fmt: skip
    at = verlet.positions_of(w2, d2, cand.shape[2], plan.capacity)
    got = verlet.carry_by_words(w1, t1, at, v2, inbox.NEVER)
    want = inbox.carry_edges(jnp, i1, v1, t1, i2, v2, changed=True)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(want))


@pytest.mark.parametrize("spread", [1.0, 1e4])  # cells counted in a table / binary search
def test_cells_search_both_window_paths(spread):
    from macroswarm.sim.world.search import cells_jax

    p = lattice(2, 23, 9)
    p[1, ::5, :2] *= spread  # a few devices far out: the second replica's grid is huge
    alive = np.ones(p.shape[:2], bool)
    alive[0, ::4] = False
    plan, _ = initial_plan(p, np.full(2, R), None, "cells")
    idx, valid, overflow, _ = jax.jit(lambda p, a: cells_jax.search(p, jnp.full((2,), R), a, plan))(
        jnp.asarray(p), jnp.asarray(alive)
    )
    want_idx, want_valid = exact(p, alive, plan.capacity)
    assert not bool(overflow.any())
    np.testing.assert_array_equal(np.asarray(valid), want_valid)
    np.testing.assert_array_equal(np.asarray(idx), want_idx)
