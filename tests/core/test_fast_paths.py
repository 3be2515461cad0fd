"""The numpy fast paths of the core give exactly what the general code gives.

``mux`` of a local condition, the value-shape broadcast of the alignment, ``take_along`` on
numpy, the slot selection's reductions and the one-leaf tree: each against the general path it
short-cuts (the same values bit for bit, the same dtype, the same errors).
"""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import mux, slots, vec
from macroswarm.core.backend import _take_along_numpy
from macroswarm.core.constructs import _mux_apply
from macroswarm.core.errors import FieldShapeError
from macroswarm.core.tree import flatten, unflatten
from macroswarm.core.values import Field, NbrField, _broadcast_shapes

B, N = 2, 5
RNG = np.random.default_rng(7)
COND = Field(RNG.random((B, N)) < 0.5)


def operands():
    return [
        Field(RNG.random((B, N, 3))),
        Field(RNG.random((B, N))),
        Field(RNG.integers(0, 9, (B, N))),
        Field(RNG.integers(0, 9, (B, N, 1)).astype(np.uint64)),
        vec(1.0, 2.0, 3.0),
        np.array([1.0, 2.0, 3.0]),
        np.array([4]),
        np.zeros((2, 3)),
        2.5,
        3,
        True,
        np.uint64(5),
    ]


def _same(a, b):
    if isinstance(a, Field):
        assert type(b) is Field
        a, b = a.data, b.data
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape
    assert np.array_equal(a, b, equal_nan=True)


def test_mux_local_equals_the_general_alignment():
    ops = operands()
    for t in ops:
        for o in ops:
            try:
                want = _mux_apply(COND, t, o)
            except FieldShapeError:
                with pytest.raises(FieldShapeError):
                    mux(COND, t, o)
                continue
            _same(mux(COND, t, o), want)
            _same(mux(COND, (t, o), (o, t))[1], _mux_apply(COND, o, t))


def test_mux_local_with_neighbour_fields_takes_the_general_path():
    nf = NbrField(RNG.random((B, N, 4)), np.ones((B, N, 4), bool))
    got = mux(COND, nf, 0.0)
    assert isinstance(got, NbrField)
    _same(got.data, _mux_apply(COND, nf, 0.0).data)


def test_broadcast_shapes_is_numpys():
    shapes = [(), (1,), (3,), (2, 3), (2, 1), (0,), (1, 0), (4, 1, 3), (2,)]
    for a in shapes:
        for b in shapes:
            for c in ((), (3,), (1, 1)):
                try:
                    want = np.broadcast_shapes(a, b, c)
                except ValueError:
                    with pytest.raises(ValueError):
                        _broadcast_shapes([a, b, c])
                    continue
                assert _broadcast_shapes([a, b, c]) == want


def test_take_along_is_numpys():
    a = RNG.random((2, 5, 7, 3))
    cases = [
        (RNG.integers(-7, 7, (2, 5, 1, 1)), 2),
        (RNG.integers(0, 3, (2, 5, 7, 2)), -1),
        (RNG.integers(0, 2, (1, 5, 7, 3)), 0),
        (RNG.integers(0, 7, (2, 5, 4, 3)).astype(np.uint8), 2),
    ]
    for idx, axis in cases:
        got = _take_along_numpy(a, idx, axis)
        want = np.take_along_axis(a, idx, axis=axis)
        assert got.shape == want.shape and np.array_equal(got, want)


def _chains(key, mask, largest):
    k = key.shape[2]
    runs = [
        slots._chain_numpy(np, key, mask, lo, min(lo + slots._RUN, k), largest)
        for lo in range(0, k, slots._RUN)
    ]
    best, idx, found = runs[0]
    for b2, i2, f2 in runs[1:]:
        better = (b2 > best) if largest else (b2 < best)
        take = f2 & (~found | better)
        best, idx, found = np.where(take, b2, best), np.where(take, i2, idx), found | f2
    return idx, ~found


def test_select_reductions_equal_the_chains():
    rng = np.random.default_rng(0)
    for trial in range(400):
        b, n, k = rng.integers(1, 4), rng.integers(1, 6), rng.integers(1, 40)
        kind = trial % 4
        if kind == 0:
            key = rng.integers(-3, 3, (b, n, k)).astype(float)
        elif kind == 1:
            key = rng.integers(-3, 3, (b, n, k))
        elif kind == 2:
            key = rng.choice([np.inf, -np.inf, 0.0, -0.0, 1.0], (b, n, k))
        else:  # large integers: compared as float64 by both
            key = rng.integers(0, 2**63 - 1, (b, n, k), dtype=np.int64) // 7 * 7
        mask = rng.random((b, n, k)) < rng.random()
        for largest in (False, True):
            idx, empty = slots.select(np, key, mask, largest)
            want_idx, want_empty = _chains(key, mask, largest)
            assert idx.dtype == want_idx.dtype == np.int64
            assert np.array_equal(idx, want_idx) and np.array_equal(empty, want_empty)


def test_select_with_nan_keys_keeps_the_chains_rule():
    key = np.array([[[np.nan, 1.0, 0.5] * 4]])
    mask = np.ones(key.shape, bool)
    assert slots._select_numpy(key, mask, False) is None
    for largest in (False, True):
        idx, empty = slots.select(np, key, mask, largest)
        want = _chains(key, mask, largest)
        assert np.array_equal(idx, want[0]) and np.array_equal(empty, want[1])


def test_one_leaf_tree_round_trips():
    for leaf in (1.0, Field(np.zeros((1, 2))), None, "x"):
        leaves, s = flatten(leaf)
        assert leaves == [leaf] or leaves[0] is leaf
        assert unflatten(s, leaves) is leaf
    tree = (1, [2, {"a": 3}], 4)
    leaves, s = flatten(tree)
    assert leaves == [1, 2, 3, 4] and unflatten(s, leaves) == tree


def test_slot_reductions_equal_the_slot_by_slot_loop():
    rng = np.random.default_rng(3)
    datas = [
        rng.integers(-5, 5, (2, 4, 9)),
        rng.integers(0, 5, (2, 4, 9, 3)).astype(np.uint8),
        rng.integers(-5, 5, (2, 4, 9)).astype(np.int32),
        rng.random((2, 4, 9)) < 0.5,
        rng.random((2, 4, 9, 3)),
        rng.choice([0.0, -0.0, 1.0, np.inf, -np.inf], (2, 4, 9)),
        np.where(rng.random((2, 4, 9)) < 0.2, np.nan, rng.random((2, 4, 9))),
    ]
    for d in datas:
        for kind in ("min", "max", "sum", "any", "all"):
            if kind in ("any", "all") and d.dtype != bool:
                continue
            with np.errstate(invalid="ignore"):  # inf + -inf
                got = slots.reduce(np, kind, d)
                want = slots._reduce_slots(slots._UFUNC[kind], kind, d)
            assert got.dtype == want.dtype and got.shape == want.shape
            assert np.array_equal(got.view(np.uint8), want.view(np.uint8)), (kind, d.dtype)
