"""``carry_edges`` on JAX (id bitmasks up to 512 devices, compares above) equals numpy's."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("jax")


@pytest.mark.parametrize("n", [2, 40, 64, 65, 130, 600])
def test_jax_carry_matches_numpy(n: int) -> None:
    """Same arrival ticks as the numpy sort + searchsorted, one word and several words of ids,
    with removed devices and a capacity change (old slots wider than new)."""
    from macroswarm.core.backend import get
    from macroswarm.engine import inbox
    from macroswarm.sim.world import search as topology

    jnp = get("jax")
    rng = np.random.default_rng(n)
    b = 2
    side = 10.0 * np.sqrt(n)
    p0 = rng.uniform(0, side, (b, n, 3)) * [1, 1, 0]
    p1 = p0 + rng.normal(0, 3.0, p0.shape) * [1, 1, 0]
    alive = rng.random((b, n)) > 0.1
    old_idx, old_valid = topology.unit_disk_neighbours(p0, 15.0, active=alive)
    new_idx, new_valid = topology.unit_disk_neighbours(p1, 15.0)
    old_idx, old_valid = topology.pad_slots(np, old_idx, old_valid, old_idx.shape[2] + 3)
    old_tick = rng.integers(0, 1000, old_idx[:, :, 1:].shape)
    args = (old_idx, old_valid, old_tick, new_idx, new_valid)
    want = inbox.carry_edges(np, *args)
    got = np.asarray(inbox.carry_edges(jnp, *(jnp.asarray(a) for a in args)))
    np.testing.assert_array_equal(got, want)
    if n >= 40:
        assert (want != inbox.NEVER).any() and (new_valid[:, :, 1:] & (want == inbox.NEVER)).any()


@pytest.mark.parametrize("n", [30, 64, 150])
def test_slot_words_equal_neighbour_words_unless_cut(n: int) -> None:
    """The dense search's bitmasks equal those of the slots it picks (so an unchanged topology
    can keep the old slots), and differ where the capacity cut some neighbours."""
    from macroswarm.core.backend import get
    from macroswarm.engine import inbox
    from macroswarm.sim.world.search import dense_jax, unit_disk_neighbours

    jnp = get("jax")
    rng = np.random.default_rng(n)
    pos = rng.uniform(0, 8.0 * np.sqrt(n), (2, n, 3)) * [1, 1, 0]
    alive = rng.random((2, n)) > 0.1
    radius = jnp.full((2,), 15.0)
    words, degree = dense_jax.neighbour_words(jnp.asarray(pos), radius, jnp.asarray(alive))
    idx, valid = unit_disk_neighbours(pos, 15.0, active=alive)
    k = idx.shape[2]
    got = dense_jax.slots_of(words, degree, k + 2)
    np.testing.assert_array_equal(np.asarray(got[0])[:, :, :k], idx)
    np.testing.assert_array_equal(np.asarray(got[1])[:, :, :k], valid)
    same = inbox.slot_words(jnp, got[0], got[1])
    np.testing.assert_array_equal(np.asarray(same), np.asarray(words))
    cut = dense_jax.slots_of(words, degree, k - 1)
    assert bool(np.asarray(cut[2]).any())
    short = np.asarray(inbox.slot_words(jnp, cut[0], cut[1]))
    assert not np.array_equal(short, np.asarray(words))
