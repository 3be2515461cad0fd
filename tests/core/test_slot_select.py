"""``core.slots.select`` (the slot a min/max-select picks) on both backends, against a
brute-force reference, at slot counts on both sides of the JAX runs' boundaries."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import slots


def reference(key: np.ndarray, mask: np.ndarray, largest: bool) -> tuple[np.ndarray, np.ndarray]:
    """The first valid slot holding the extreme valid key (0 where none), per device."""
    b, n, k = key.shape
    idx = np.zeros((b, n), np.int64)
    empty = ~mask.any(axis=2)
    for i in range(b):
        for j in range(n):
            ok = np.flatnonzero(mask[i, j])
            if ok.size:
                vals = key[i, j, ok]
                best = vals.max() if largest else vals.min()
                idx[i, j] = ok[np.flatnonzero(vals == best)[0]]
    return idx, empty


@pytest.mark.parametrize("k", [1, 2, 7, 8, 9, 15, 16, 17, 31, 33])
@pytest.mark.parametrize("largest", [False, True])
def test_select_matches_brute_force_on_both_backends(k: int, largest: bool) -> None:
    jnp = pytest.importorskip("jax.numpy")
    rng = np.random.default_rng(100 * k + largest)
    # few distinct keys, so that ties within and across runs are common; some infinities
    key = rng.integers(0, 4, size=(3, 40, k)).astype(float)
    key[rng.random(key.shape) < 0.1] = np.inf if not largest else -np.inf
    mask = rng.random(key.shape) < 0.6
    mask[0, :5] = False  # empty neighbourhoods
    want = reference(key, mask, largest)
    got_np = slots.select(np, key, mask, largest)
    got_jax = slots.select(jnp, jnp.asarray(key), jnp.asarray(mask), largest)
    for got in (got_np, got_jax):
        np.testing.assert_array_equal(np.asarray(got[0]), want[0])
        np.testing.assert_array_equal(np.asarray(got[1]), want[1])


@pytest.mark.parametrize("k", [3, 9, 17, 33])
def test_select_with_nan_keys_agrees_between_backends(k: int) -> None:
    """NaN keys (a bug upstream, but not one to make the backends disagree about)."""
    jnp = pytest.importorskip("jax.numpy")
    rng = np.random.default_rng(k)
    key = rng.integers(0, 4, size=(2, 60, k)).astype(float)
    key[rng.random(key.shape) < 0.2] = np.nan
    mask = rng.random(key.shape) < 0.7
    for largest in (False, True):
        want = slots.select(np, key, mask, largest)
        got = slots.select(jnp, jnp.asarray(key), jnp.asarray(mask), largest)
        np.testing.assert_array_equal(np.asarray(got[0]), want[0])
        np.testing.assert_array_equal(np.asarray(got[1]), want[1])
