"""Packed id sets (lib.idmap): the same sets as bool maps, 64 ids per uint64 word."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from libgraphs import RADIUS, SETTINGS, assert_backends_agree, graphs

from macroswarm.core import Field, mid, sense
from macroswarm.lib import C, gradient, hops
from macroswarm.lib.idmap import (
    count_ids,
    first_true,
    n_words,
    pack_ids,
    rank_in,
    single_id,
    unpack_ids,
)
from macroswarm.sim import Network


@SETTINGS
@given(st.integers(1, 200), st.integers(0, 2**32 - 1))
def test_pack_unpack_round_trip_and_ranks(m, seed):
    rng = np.random.default_rng(seed)
    present = rng.random((2, 3, m)) < 0.4
    words = pack_ids(Field(present))
    assert words.data.dtype == np.uint64 and words.data.shape == (2, 3, n_words(m))
    np.testing.assert_array_equal(unpack_ids(words, m).data, present)
    np.testing.assert_array_equal(count_ids(words).data, present.sum(axis=-1))
    key = rng.integers(0, m, (2, 3))
    want = np.where(
        np.take_along_axis(present, key[..., None], axis=-1)[..., 0],
        (present & (np.arange(m) < key[..., None])).sum(axis=-1),
        -1,
    )  # id order: the ids of the set below the key (the id-based allocation's rank)
    np.testing.assert_array_equal(rank_in(words, Field(key)).data, want)


def _collect(n_ids: int):
    def program():
        d = gradient(mid() == 0, hops)
        mine = sense("member")
        onehot = Field(mid().data[..., None] == np.arange(n_ids)) & mine.map(lambda a: a[..., None])
        as_bools = C(d, "or", onehot)
        as_bits = C(d, "bits", pack_ids(onehot))
        return as_bools, unpack_ids(as_bits, n_ids), single_id(n_ids)

    return program


@SETTINGS
@given(graphs(max_n=12))
def test_bits_collection_is_the_or_collection(pos):
    n = len(pos)
    member = np.arange(n) % 3 != 1
    bools, bits, single = (
        x[0]
        for x in Network(pos, RADIUS)
        .run(_collect(n), 2 * n + 2, sensors={"member": member})
        .outputs
    )
    np.testing.assert_array_equal(bits, bools)
    np.testing.assert_array_equal(unpack_ids(Field(single[None]), n).data[0], np.eye(n, dtype=bool))


def test_bits_numpy_and_jax_agree():
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 1, 0], [3, 1, 0], [4, 1, 0]], float)
    member = np.array([False, True, True, False, True, True])
    assert_backends_agree(Network(pos, RADIUS), _collect(70), 12, sensors={"member": member})


@SETTINGS
@given(st.integers(0, 140), st.integers(1, 40), st.integers(0, 2**32 - 1))
def test_first_true_numpy_and_jax(c, count, seed):
    import pytest

    jax = pytest.importorskip("jax")
    import jax.numpy as jnp

    from macroswarm.core.backend import get

    get("jax")  # 64-bit mode
    mask = np.random.default_rng(seed).random((2, 3, c)) < 0.3
    want = np.array(
        [[(list(np.nonzero(r)[0][:count]) + [c] * count)[:count] for r in row] for row in mask]
    ).reshape(2, 3, count)
    np.testing.assert_array_equal(first_true(mask, count, np), want)
    # jitted, as inside a compiled round (one compilation per example, not one per operation)
    on_jax = jax.jit(first_true, static_argnums=(1, 2))
    np.testing.assert_array_equal(np.asarray(on_jax(jnp.asarray(mask), count, jnp)), want)


@pytest.mark.parametrize("m", [0, 1, 31, 32, 33, 63, 64, 65, 100, 129, 1000])
def test_pack_ids_on_jax_equals_numpy(m):
    """JAX packs up to two words in slices of 32 ids (numpy: one sum per word): the same words."""
    jnp = pytest.importorskip("jax.numpy")
    present = np.random.default_rng(m).random((2, 3, m)) < 0.5
    want = pack_ids(Field(present)).data
    got = pack_ids(Field(jnp.asarray(present))).data
    assert got.dtype == want.dtype and got.shape == want.shape
    np.testing.assert_array_equal(np.asarray(got), want)
