"""Fields and neighbour fields: arithmetic, comparisons, indexing, reductions and selection."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from macroswarm.core import Field, NbrField, foldhood, foldhood_plus, mid, mux, nbr, vec
from macroswarm.core.errors import FieldShapeError
from macroswarm.sim import Network

RNG = np.random.default_rng(1234)


def nbr_field(data, mask):
    mask = np.asarray(mask, dtype=bool).copy()
    mask[:, :, 0] = True  # slot 0 (self) is always valid
    return NbrField(np.asarray(data), mask)


def ref_reduce(data, mask, fn, include_self, empty):
    """Loop reference: ``fn`` over the valid slots of each device, ``empty`` if there are none."""
    b, n, k = mask.shape
    out = []
    for bi in range(b):
        row = []
        for ni in range(n):
            vals = [data[bi, ni, s] for s in range(0 if include_self else 1, k) if mask[bi, ni, s]]
            row.append(fn(vals) if vals else empty)
        out.append(row)
    return np.array(out)


# -- arithmetic -------------------------------------------------------------------------------


def test_number_field_times_vector_field_scales_each_vector():
    a = RNG.normal(size=(2, 5))
    v = RNG.normal(size=(2, 5, 3))
    got = Field(a) * Field(v)
    assert isinstance(got, Field)
    assert got.value_shape == (3,)
    want = np.array([[a[b, n] * v[b, n] for n in range(5)] for b in range(2)])
    np.testing.assert_allclose(got.data, want, rtol=1e-15)
    np.testing.assert_allclose((Field(v) * Field(a)).data, want, rtol=1e-15)
    # division aligns the same way: every component divided by the device's number
    np.testing.assert_allclose((Field(v) / Field(a)).data, v / a[..., None], rtol=1e-15)


def test_neighbour_field_with_local_field_broadcasts_over_slots():
    d = RNG.normal(size=(1, 4, 3))
    m = RNG.random((1, 4, 3)) < 0.5
    nf = nbr_field(d, m)
    loc = RNG.normal(size=(1, 4))
    got = nf + Field(loc)
    assert isinstance(got, NbrField)
    for n in range(4):
        for k in range(3):
            assert got.data[0, n, k] == pytest.approx(d[0, n, k] + loc[0, n])
    np.testing.assert_array_equal(got.mask, nf.mask)
    # a number neighbour field scaling a vector local field: (B, N, K, 3)
    v = RNG.normal(size=(1, 4, 3))
    sv = nf * Field(v)
    assert sv.data.shape == (1, 4, 3, 3)
    np.testing.assert_allclose(sv.data[0, 2, 1], d[0, 2, 1] * v[0, 2])


def test_neighbour_field_masks_combine_with_and():
    m1 = np.array([[[1, 1, 0, 1]]], bool)
    m2 = np.array([[[1, 0, 1, 1]]], bool)
    a = NbrField(np.ones((1, 1, 4)), m1)
    b = NbrField(np.ones((1, 1, 4)), m2)
    np.testing.assert_array_equal((a + b).mask, [[[True, False, False, True]]])


def test_constants_broadcast_as_values():
    a = np.arange(6.0).reshape(2, 3)
    f = Field(a)
    np.testing.assert_array_equal((f + 1).data, a + 1)
    np.testing.assert_array_equal((2 * f).data, 2 * a)
    np.testing.assert_array_equal((1 - f).data, 1 - a)
    np.testing.assert_array_equal((np.float64(3) - f).data, 3 - a)
    np.testing.assert_array_equal((f**2).data, a**2)
    np.testing.assert_array_equal((2**f).data, 2**a)
    np.testing.assert_array_equal((f % 2).data, a % 2)
    np.testing.assert_array_equal((7 // (f + 1)).data, 7 // (a + 1))
    np.testing.assert_array_equal((-f).data, -a)
    np.testing.assert_array_equal(abs(f - 3).data, np.abs(a - 3))
    # a number field plus a constant vector gives a vector field
    g = f + vec(1, 2)
    assert g.value_shape == (3,)
    np.testing.assert_array_equal(g.data[1, 2], [a[1, 2] + 1, a[1, 2] + 2, a[1, 2]])


def test_comparisons_produce_bool_fields():
    a = np.array([[1.0, 2.0, 3.0]])
    f = Field(a)
    for got, want in [
        (f < 2, a < 2),
        (f <= 2, a <= 2),
        (f > 2, a > 2),
        (f >= 2, a >= 2),
        (f == 2, a == 2),
        (f != 2, a != 2),
        (2 < f, 2 < a),  # noqa: SIM300  # the reflected comparison is the point
        (f == Field(a[:, ::-1]), a == a[:, ::-1]),
    ]:
        assert isinstance(got, Field)
        assert got.dtype == np.bool_
        np.testing.assert_array_equal(got.data, want)
    b = f > 1
    np.testing.assert_array_equal((b & (f < 3)).data, [[False, True, False]])
    np.testing.assert_array_equal((b | (f < 2)).data, [[True, True, True]])
    np.testing.assert_array_equal((~b).data, [[True, False, False]])
    np.testing.assert_array_equal((b ^ True).data, [[True, False, False]])
    nb = nbr_field(np.array([[[1.0, 5.0]]]), [[[1, 0]]]) > 2
    assert isinstance(nb, NbrField)
    assert nb.dtype == np.bool_
    np.testing.assert_array_equal(nb.mask, [[[True, False]]])


def test_indexing_value_axes():
    v = RNG.normal(size=(2, 3, 3))
    f = Field(v)
    np.testing.assert_array_equal(f.x.data, v[..., 0])
    np.testing.assert_array_equal(f.y.data, v[..., 1])
    np.testing.assert_array_equal(f.z.data, v[..., 2])
    np.testing.assert_array_equal(f[1].data, v[..., 1])
    np.testing.assert_array_equal(f[..., :2].data, v[..., :2])
    assert f[..., :2].value_shape == (2,)
    nv = RNG.normal(size=(2, 3, 4, 3))
    nf = nbr_field(nv, np.ones((2, 3, 4)))
    np.testing.assert_array_equal(nf.x.data, nv[..., 0])
    np.testing.assert_array_equal(nf[2].data, nv[..., 2])
    np.testing.assert_array_equal(nf.local.data, nv[:, :, 0])
    assert nf.y.mask is nf.mask


def test_astype_and_map():
    f = Field(np.array([[1.7, -2.2]]))
    assert f.astype(np.int64).dtype == np.int64
    np.testing.assert_array_equal(f.astype(np.int64).data, [[1, -2]])
    np.testing.assert_array_equal(f.map(np.floor).data, [[1.0, -3.0]])


def test_different_device_axes_are_rejected():
    with pytest.raises(FieldShapeError, match="different swarms"):
        Field(np.zeros((1, 3))) + Field(np.zeros((1, 4)))


# -- reductions -------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(
    data=hnp.arrays(np.float64, (2, 3, 4), elements=st.floats(-100, 100, width=32)),
    mask=hnp.arrays(np.bool_, (2, 3, 4)),
    include_self=st.booleans(),
)
def test_reductions_match_loop_reference(data, mask, include_self):
    nf = nbr_field(data, mask)
    m = nf.mask
    cases = {
        "min": (nf.min(include_self), min, np.inf),
        "max": (nf.max(include_self), max, -np.inf),
        "sum": (nf.sum(include_self), sum, 0.0),
        "count": (nf.count(include_self), len, 0),
        "mean": (nf.mean(include_self, default=-7.0), lambda v: sum(v) / len(v), -7.0),
    }
    for name, (got, fn, empty) in cases.items():
        want = ref_reduce(data, m, fn, include_self, empty)
        np.testing.assert_allclose(got.data, want, rtol=1e-12, atol=1e-9, err_msg=name)
    pos = nbr_field(data > 0, m)
    np.testing.assert_array_equal(
        pos.any(include_self).data, ref_reduce(data > 0, m, any, include_self, False)
    )
    np.testing.assert_array_equal(
        pos.all(include_self).data, ref_reduce(data > 0, m, all, include_self, True)
    )


def test_reductions_with_and_without_self():
    # device 0: self 5, neighbours 1 (valid), 9 (masked); device 1: self 2, neighbours 7, 3
    nf = nbr_field([[[5.0, 1.0, 9.0], [2.0, 7.0, 3.0]]], [[[1, 1, 0], [1, 1, 1]]])
    np.testing.assert_array_equal(nf.min().data, [[1.0, 2.0]])
    np.testing.assert_array_equal(nf.min(include_self=False).data, [[1.0, 3.0]])
    np.testing.assert_array_equal(nf.max().data, [[5.0, 7.0]])
    np.testing.assert_array_equal(nf.max(include_self=False).data, [[1.0, 7.0]])
    np.testing.assert_array_equal(nf.sum().data, [[6.0, 12.0]])
    np.testing.assert_array_equal(nf.sum(include_self=False).data, [[1.0, 10.0]])
    np.testing.assert_array_equal(nf.count().data, [[2, 3]])
    np.testing.assert_array_equal(nf.count(include_self=False).data, [[1, 2]])
    np.testing.assert_allclose(nf.mean().data, [[3.0, 4.0]])
    np.testing.assert_allclose(nf.mean(include_self=False).data, [[1.0, 5.0]])


def test_empty_neighbourhood_identities():
    # one device with no valid neighbours (only itself)
    nf = nbr_field([[[4.0, 1.0, 2.0]]], [[[1, 0, 0]]])
    assert nf.min(include_self=False).data[0, 0] == np.inf
    assert nf.max(include_self=False).data[0, 0] == -np.inf
    assert nf.sum(include_self=False).data[0, 0] == 0.0
    assert nf.count(include_self=False).data[0, 0] == 0
    assert nf.mean(include_self=False).data[0, 0] == 0.0
    assert nf.mean(include_self=False, default=42.0).data[0, 0] == 42.0
    b = nbr_field([[[True, True, True]]], [[[1, 0, 0]]])
    assert not b.any(include_self=False).data[0, 0]
    assert b.all(include_self=False).data[0, 0]
    nb = nbr_field([[[False, False, False]]], [[[1, 0, 0]]])
    assert nb.all(include_self=False).data[0, 0]  # vacuously true
    assert not nb.all().data[0, 0]
    # with self, the neighbourhood is never empty: the own value
    assert nf.min().data[0, 0] == 4.0
    assert nf.max().data[0, 0] == 4.0
    # integers: the dtype's extremes
    ni = nbr_field(np.array([[[4, 1, 2]]], dtype=np.int64), [[[1, 0, 0]]])
    assert ni.min(include_self=False).data[0, 0] == np.iinfo(np.int64).max
    assert ni.max(include_self=False).data[0, 0] == np.iinfo(np.int64).min
    assert ni.sum(include_self=False).data[0, 0] == 0


def test_vector_reductions_are_componentwise():
    d = RNG.normal(size=(1, 2, 3, 3))
    m = np.array([[[1, 1, 0], [1, 0, 1]]], bool)
    nf = NbrField(d, m)
    want_sum = np.stack([d[0, 0, 0] + d[0, 0, 1], d[0, 1, 0] + d[0, 1, 2]])[None]
    np.testing.assert_allclose(nf.sum().data, want_sum)
    np.testing.assert_allclose(nf.mean().data, want_sum / 2)
    np.testing.assert_allclose(nf.mean(include_self=False).data[0], d[0, [0, 1], [1, 2]])
    empty = NbrField(d, np.array([[[1, 0, 0], [1, 0, 0]]], bool))
    np.testing.assert_array_equal(empty.mean(include_self=False).data, np.zeros((1, 2, 3)))


# -- selection --------------------------------------------------------------------------------


def test_min_select_and_max_select_pick_the_extreme_slot():
    key = nbr_field([[[3.0, 1.0, 2.0, 0.5], [1.0, 4.0, 4.0, 9.0]]], [[[1, 1, 1, 0], [1, 1, 1, 0]]])
    val = NbrField(np.array([[[10, 11, 12, 13], [20, 21, 22, 23]]]), key.mask)
    np.testing.assert_array_equal(key.min_select(val).data, [[11, 20]])
    np.testing.assert_array_equal(key.min_select(val, include_self=False).data, [[11, 21]])
    np.testing.assert_array_equal(key.max_select(val).data, [[10, 21]])
    np.testing.assert_array_equal(key.max_select(val, include_self=False).data, [[12, 21]])


def test_select_ties_go_to_the_lowest_slot():
    key = nbr_field([[[2.0, 1.0, 1.0, 1.0]]], [[[1, 0, 1, 1]]])
    val = NbrField(np.array([[[0, 1, 2, 3]]]), key.mask)
    # slot 1 is masked out: among the valid tying slots 2, 3, slot 2 wins
    assert key.min_select(val).data[0, 0] == 2
    assert key.min_select(val, include_self=False).data[0, 0] == 2
    tie_self = nbr_field([[[5.0, 5.0, 1.0]]], [[[1, 1, 1]]])
    v2 = NbrField(np.array([[[7, 8, 9]]]), tie_self.mask)
    assert tie_self.max_select(v2).data[0, 0] == 7  # self (slot 0) ties slot 1 and wins
    assert tie_self.max_select(v2, include_self=False).data[0, 0] == 8


def test_select_on_empty_neighbourhood_gives_default_or_own_value():
    key = nbr_field([[[3.0, 1.0, 2.0]]], [[[1, 0, 0]]])
    val = NbrField(np.array([[[10.0, 11.0, 12.0]]]), key.mask)
    assert key.min_select(val, include_self=False).data[0, 0] == 10.0
    assert key.min_select(val, include_self=False, default=-1.0).data[0, 0] == -1.0
    assert key.max_select(val, include_self=False).data[0, 0] == 10.0
    # with self the neighbourhood is never empty
    assert key.min_select(val, default=-1.0).data[0, 0] == 10.0


def test_select_tuples_and_vector_values():
    key = nbr_field([[[3.0, 1.0, 2.0], [0.0, 5.0, 6.0]]], [[[1, 1, 1], [1, 1, 1]]])
    vecs = RNG.normal(size=(1, 2, 3, 3))
    ids = NbrField(np.array([[[0, 1, 2], [3, 4, 5]]]), key.mask)
    k, v, i = key.min_select((key, NbrField(vecs, key.mask), ids), include_self=False)
    np.testing.assert_array_equal(k.data, [[1.0, 5.0]])
    np.testing.assert_array_equal(i.data, [[1, 4]])
    np.testing.assert_array_equal(v.data[0], np.stack([vecs[0, 0, 1], vecs[0, 1, 1]]))


# -- folds ------------------------------------------------------------------------------------


def test_fold_equals_named_reductions():
    data = RNG.normal(size=(2, 3, 5))
    nf = nbr_field(data, RNG.random((2, 3, 5)) < 0.5)

    def lo(a, b):
        return mux(a < b, a, b)

    def hi(a, b):
        return mux(a > b, a, b)

    def add(a, b):
        return a + b

    for inc, fold in ((True, foldhood), (False, foldhood_plus)):
        np.testing.assert_array_equal(fold(np.inf, lo, nf).data, nf.min(inc).data)
        np.testing.assert_array_equal(fold(-np.inf, hi, nf).data, nf.max(inc).data)
        np.testing.assert_allclose(fold(0.0, add, nf).data, nf.sum(inc).data, rtol=1e-12)
        np.testing.assert_array_equal(
            nf.fold(0.0, add, include_self=inc).data, fold(0.0, add, nf).data
        )
        ones = nf.map(np.ones_like)
        np.testing.assert_array_equal(fold(0.0, add, ones).data, nf.count(inc).data)
        pos = nf > 0
        np.testing.assert_array_equal(fold(False, lambda a, b: a | b, pos).data, pos.any(inc).data)
        np.testing.assert_array_equal(fold(True, lambda a, b: a & b, pos).data, pos.all(inc).data)


def test_fold_runs_in_slot_order():
    nf = nbr_field(np.array([[[1.0, 2.0, 3.0, 4.0]]]), [[[1, 1, 0, 1]]])
    # a non-commutative accumulator reveals the order: digits in slot order
    assert foldhood(0.0, lambda a, b: a * 10 + b, nf).data[0, 0] == 124.0
    assert foldhood_plus(0.0, lambda a, b: a * 10 + b, nf).data[0, 0] == 24.0


def test_fold_keeps_the_init_type_over_integer_values():
    # init decides the accumulator's type (ScaFi foldhood[A](init: A)): a float init over
    # integer values must neither be truncated nor overflow
    nf = nbr_field(np.array([[[3, 1, 2], [5, 4, 0]]]), [[[1, 1, 0], [1, 0, 1]]])
    np.testing.assert_allclose(foldhood(0.5, lambda a, b: a + b, nf).data, [[4.5, 5.5]])
    got = foldhood_plus(np.inf, lambda a, b: mux(a < b, a, b), nf)
    np.testing.assert_array_equal(got.data, [[1.0, 0.0]])


def test_fold_over_vectors():
    d = RNG.normal(size=(1, 2, 3, 3))
    nf = nbr_field(d, [[[1, 0, 1], [1, 1, 1]]])
    got = foldhood(vec(), lambda a, b: a + b, nf)
    np.testing.assert_allclose(got.data, nf.sum().data)


# -- through real runs ------------------------------------------------------------------------


def test_reductions_of_neighbour_ids_in_a_run(ref):
    pos = ref.grid_xy(3, 4)
    adj = ref.adjacency(pos, 1.5)
    net = Network(pos, 1.5)

    def program():
        ids = nbr(mid())
        return (
            ids.min(include_self=False),
            ids.max(include_self=False),
            ids.sum(),
            ids.count(include_self=False),
            ids.mean(include_self=False),
            (ids > mid()).any(include_self=False),
            (ids >= mid()).all(),
        )

    mn, mx, sm, ct, mean, anyg, allge = net.run(program, 2).outputs
    ids = np.arange(12)
    nb = [ids[adj[i]] for i in range(12)]
    np.testing.assert_array_equal(mn[0], [a.min() for a in nb])
    np.testing.assert_array_equal(mx[0], [a.max() for a in nb])
    np.testing.assert_array_equal(sm[0], [a.sum() + i for i, a in enumerate(nb)])
    np.testing.assert_array_equal(ct[0], adj.sum(axis=1))
    np.testing.assert_allclose(mean[0], [a.mean() for a in nb])
    np.testing.assert_array_equal(anyg[0], [(a > i).any() for i, a in enumerate(nb)])
    np.testing.assert_array_equal(allge[0], [(a >= i).all() for i, a in enumerate(nb)])


def test_isolated_device_identities_in_a_run():
    # device 2 is far from everyone: its neighbourhood without self is empty
    net = Network(np.array([[0.0, 0.0], [1.0, 0.0], [50.0, 0.0]]), 1.5)

    def program():
        x = nbr(mid() * 1.0)
        sel = x.min_select(nbr(mid()), include_self=False)
        return x.min(include_self=False), x.max(include_self=False), x.sum(False), sel

    mn, mx, sm, sel = net.run(program, 2).outputs
    np.testing.assert_array_equal(mn[0], [1.0, 0.0, np.inf])
    np.testing.assert_array_equal(mx[0], [1.0, 0.0, -np.inf])
    np.testing.assert_array_equal(sm[0], [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(sel[0], [1, 0, 2])  # the isolated device gets its own id


def test_general_path_combines_masks_and_aligns_values():
    # a number neighbour field times a vector neighbour field (different value shapes)
    m1 = np.array([[[1, 1, 0]]], bool)
    m2 = np.array([[[1, 0, 1]]], bool)
    a = NbrField(np.array([[[1.0, 2.0, 3.0]]]), m1)
    v = NbrField(np.arange(9.0).reshape(1, 1, 3, 3), m2)
    got = a * v
    assert got.data.shape == (1, 1, 3, 3)
    np.testing.assert_array_equal(got.mask, [[[True, False, False]]])
    np.testing.assert_array_equal(got.data[0, 0, 2], 3.0 * np.array([6.0, 7.0, 8.0]))


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(
    data=hnp.arrays(np.int64, (1, 4, 5), elements=st.integers(-50, 50)),
    mask=hnp.arrays(np.bool_, (1, 4, 5)),
)
def test_integer_and_boolean_reductions_match_reference(data, mask):
    nf = nbr_field(data, mask)
    m = nf.mask
    for inc in (True, False):
        np.testing.assert_array_equal(
            nf.min(inc).data, ref_reduce(data, m, min, inc, np.iinfo(np.int64).max)
        )
        np.testing.assert_array_equal(
            nf.max(inc).data, ref_reduce(data, m, max, inc, np.iinfo(np.int64).min)
        )
        np.testing.assert_array_equal(nf.sum(inc).data, ref_reduce(data, m, sum, inc, 0))
        flags = nf > 0
        got = flags.sum(inc)
        assert got.dtype.kind == "i"  # a sum of booleans counts, it does not "or"
        np.testing.assert_array_equal(got.data, ref_reduce(data > 0, m, sum, inc, 0))
        np.testing.assert_array_equal(flags.min(inc).data, ref_reduce(data > 0, m, all, inc, True))
        np.testing.assert_array_equal(flags.max(inc).data, ref_reduce(data > 0, m, any, inc, False))


def test_select_with_all_infinite_keys_picks_first_valid_slot():
    # +inf is a real key (an unreached neighbour), not an empty neighbourhood
    key = nbr_field([[[np.inf, np.inf, np.inf, np.inf]]], [[[1, 0, 1, 1]]])
    val = NbrField(np.array([[[0, 1, 2, 3]]]), key.mask)
    assert key.min_select(val, include_self=False, default=-1).data[0, 0] == 2
    neg = nbr_field([[[-np.inf, -np.inf, -np.inf]]], [[[1, 1, 1]]])
    assert neg.max_select(NbrField(np.array([[[5, 6, 7]]]), neg.mask), False).data[0, 0] == 6


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_min_select_with_empty_is_min_select_and_no_valid_slot(backend):
    """The emptiness that comes with the selection is ``count == 0``; the picks are
    ``min_select``'s — on random neighbourhoods, some of them empty, in a round (JAX: traced,
    where the index is computed once) as outside one."""
    from macroswarm.core import sense

    rng = np.random.default_rng(7)
    pts = rng.uniform(0, 30, size=(40, 2))  # range 6 m: some devices alone
    net = Network(pts, 6.0)

    def program():
        key = nbr(sense("w"))
        ids = nbr(mid())
        (k, i), empty = key.min_select_with_empty((key, ids), include_self=False)
        k0, i0 = key.min_select((key, ids), include_self=False)
        return k, i, empty, k0, i0, key.count(include_self=False) == 0

    w = rng.integers(0, 5, size=(1, 40)).astype(float)  # ties: the lowest slot wins in both
    res = net.run(program, 2, sensors={"w": w}, backend=backend)
    out = [np.asarray(x) for x in res.outputs]
    k, i, empty, k0, i0, none = out
    assert none.any() and not none.all()
    np.testing.assert_array_equal(empty, none)
    np.testing.assert_array_equal(k, k0)
    np.testing.assert_array_equal(i, i0)
    key = nbr_field([[[3.0, 1.0, 2.0], [4.0, 0.0, 0.0]]], [[[1, 1, 1], [1, 0, 0]]])
    (picked,), alone = key.min_select_with_empty((key,), include_self=False)
    np.testing.assert_array_equal(alone.data, [[False, True]])
    np.testing.assert_array_equal(picked.data[0, 0], 1.0)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_network_without_edges_has_empty_neighbourhoods(backend):
    # nobody is in range: one slot per device (K = 1), every neighbourhood without self empty
    net = Network(np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]]), 1.0)
    assert net.valid.shape == (1, 3, 1)

    def program():
        x = nbr(mid() * 1.0)
        sel = x.min_select((x, nbr(mid())), include_self=False)
        return (
            x.min(include_self=False),
            x.max(include_self=False),
            x.sum(include_self=False),
            x.count(include_self=False),
            x.mean(include_self=False, default=-1.0),
            (x > 0).any(include_self=False),
            (x > 0).all(include_self=False),
            sel,
            x.min(),
            foldhood_plus(5.0, lambda a, b: a + b, x),
        )

    mn, mx, sm, ct, mean, an, al, (sk, sid), mn_self, fp = net.run(
        program, 2, backend=backend
    ).outputs
    np.testing.assert_array_equal(mn, np.full((1, 3), np.inf))
    np.testing.assert_array_equal(mx, np.full((1, 3), -np.inf))
    np.testing.assert_array_equal(sm, 0.0)
    np.testing.assert_array_equal(ct, 0)
    np.testing.assert_array_equal(mean, -1.0)
    assert not an.any() and al.all()
    np.testing.assert_array_equal(sk, [[0.0, 1.0, 2.0]])  # own values
    np.testing.assert_array_equal(sid, [[0, 1, 2]])
    np.testing.assert_array_equal(mn_self, [[0.0, 1.0, 2.0]])
    np.testing.assert_array_equal(fp, 5.0)
