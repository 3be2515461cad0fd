"""branch, align and mux: domains, alignment of neighbours, state restarts, per-device choice."""

from __future__ import annotations

import numpy as np

from macroswarm.core import (
    Field,
    NbrField,
    align,
    branch,
    mid,
    mux,
    nbr,
    nbr_range,
    rep,
    sense,
    share,
    vec,
)
from macroswarm.sim import Network


def dist_gradient(src):
    """Share-based distance gradient written with core constructs only."""
    return share(np.inf, lambda d: mux(src, 0.0, (d + nbr_range()).min(include_self=False)))


def counter():
    return rep(0, lambda n: n + 1)


# -- branch -----------------------------------------------------------------------------------


def test_branch_gradient_does_not_leak_across_sides(ref):
    rows, cols = 4, 6
    pos = ref.grid_xy(rows, cols)
    left = (np.arange(rows * cols) % cols) < 3
    src = np.isin(np.arange(rows * cols), [0, 3])  # right-side source sits at the border
    net = Network(pos, 1.5)

    def program():
        s, side = sense("src"), sense("left")
        inside = branch(side, lambda: dist_gradient(s), lambda: dist_gradient(s))
        return inside, dist_gradient(s)

    inside, everywhere = net.run(program, 20, sensors={"src": src, "left": left}).outputs
    want_l = ref.shortest_paths(ref.edge_weights(pos, 1.5, keep=left), src & left)
    want_r = ref.shortest_paths(ref.edge_weights(pos, 1.5, keep=~left), src & ~left)
    want = np.where(left, want_l, want_r)
    np.testing.assert_allclose(inside[0], want, rtol=1e-12)
    # without the branch the right-hand source is nearer to part of the left side
    global_ = ref.shortest_paths(ref.edge_weights(pos, 1.5), src)
    np.testing.assert_allclose(everywhere[0], global_, rtol=1e-12)
    assert (np.abs(global_ - want) > 1e-9).any()


def test_nbr_range_inside_branch_sees_only_same_side(ref):
    pos = ref.grid_xy(3, 4)
    n = len(pos)
    side = (np.arange(n) // 4) == 1  # the middle row against the others
    adj = ref.adjacency(pos, 1.5)
    same = adj & (side[:, None] == side[None, :])
    dist = ref.distances(pos)

    def program():
        c = sense("side")

        def body():
            r = nbr_range()
            return r.count(include_self=False), r.sum()

        inside = branch(c, body, body)
        out = nbr_range()
        return inside, (out.count(include_self=False), out.sum())

    h = Network(pos, 1.5).run(program, 3, sensors={"side": side}, history=True).history
    (cnt_in, sum_in), (cnt_out, sum_out) = h
    # round 0: no side is known yet, so nobody is aligned inside the branch
    np.testing.assert_array_equal(cnt_in[0, 0], 0)
    for r in (1, 2):
        np.testing.assert_array_equal(cnt_in[r, 0], same.sum(axis=1))
        np.testing.assert_allclose(sum_in[r, 0], (dist * same).sum(axis=1), rtol=1e-12)
        np.testing.assert_array_equal(cnt_out[r, 0], adj.sum(axis=1))
        np.testing.assert_allclose(sum_out[r, 0], (dist * adj).sum(axis=1), rtol=1e-12)


def test_branch_evaluates_each_side_once_per_round(line4):
    calls = {"then": 0, "else": 0}

    def then():
        calls["then"] += 1
        return mid() * 1.0

    def otherwise():
        calls["else"] += 1
        return -mid() * 1.0

    out = line4.run(lambda: branch(mid() % 2 == 0, then, otherwise), 3).outputs
    np.testing.assert_array_equal(out[0], [0.0, -1.0, 2.0, -3.0])
    # discovery (two evaluations, see core.purity) + 3 rounds: each side evaluated once each
    # time, for the whole swarm
    assert calls == {"then": 5, "else": 5}


def test_branch_with_python_bool_and_tuples(line4):
    def program():
        a = branch(True, lambda: (mid(), vec(1, 0)), lambda: (mid() * 0, vec(0, 1)))
        b = branch(mid() > 1, lambda: (mid(), vec(1, 0)), lambda: (mid() * 0, vec(0, 1)))
        return a, b

    (a_id, a_v), (b_id, b_v) = line4.run(program, 1).outputs
    np.testing.assert_array_equal(a_id[0], [0, 1, 2, 3])
    np.testing.assert_array_equal(a_v[0], np.broadcast_to([1.0, 0, 0], (4, 3)))
    np.testing.assert_array_equal(b_id[0], [0, 0, 2, 3])
    np.testing.assert_array_equal(b_v[0], [[0, 1, 0], [0, 1, 0], [1, 0, 0], [1, 0, 0]])


def test_rep_restarts_from_init_when_re_entering_a_branch():
    n, rounds = 5, 10
    net = Network(np.stack([np.arange(n), np.zeros(n)], axis=-1), 1.5)

    def program():
        c = counter()  # outside the branch: never restarts
        cond = ((c + mid()) % 4) < 2
        inner = branch(cond, lambda: rep(0, lambda k: k + 1), lambda: rep(100, lambda k: k + 1))
        return c, inner

    c, inner = net.run(program, rounds, history=True).history
    np.testing.assert_array_equal(c[:, 0], np.repeat(np.arange(1, rounds + 1)[:, None], n, 1))
    want = np.zeros((rounds, n), dtype=int)
    for i in range(n):
        prev_side, val = None, 0
        for r in range(rounds):
            side = ((r + 1 + i) % 4) < 2
            init = 0 if side else 100
            val = val + 1 if side == prev_side else init + 1
            prev_side = side
            want[r, i] = val
    np.testing.assert_array_equal(inner[:, 0], want)
    assert (want == 1).sum() > n  # re-entries happened


# -- align ------------------------------------------------------------------------------------


def test_align_neighbours_with_another_key_are_not_neighbours(ref):
    pos = ref.grid_xy(3, 4)
    n = len(pos)
    key = np.arange(n) % 3 - 1  # keys -1, 0, 1
    adj = ref.adjacency(pos, 1.5)
    same = adj & (key[:, None] == key[None, :])

    def program():
        def body(k):
            return nbr(1).sum(), nbr_range().count(include_self=False), k

        return align(mid() % 3 - 1, body)

    s, cnt, k = Network(pos, 1.5).run(program, 3).outputs
    np.testing.assert_array_equal(k[0], key)  # f receives the key
    np.testing.assert_array_equal(s[0], same.sum(axis=1) + 1)
    np.testing.assert_array_equal(cnt[0], same.sum(axis=1))
    assert (same.sum(axis=1) < adj.sum(axis=1)).all()


def test_align_with_changing_keys_uses_neighbours_last_key(ref):
    pos = ref.grid_xy(2, 4)
    n, rounds = len(pos), 7
    adj = ref.adjacency(pos, 1.5)

    def key_of(r, i):
        return ((r + 1 + i) // 3) % 2

    def program():
        c = counter()
        k = ((c + mid()) // 3) % 2
        return align(k, lambda _: (rep(0, lambda m: m + 1), nbr(1).sum()))

    reps, sums = Network(pos, 1.5).run(program, rounds, history=True).history
    keys = np.array([[key_of(r, i) for i in range(n)] for r in range(rounds)])
    want_rep = np.zeros((rounds, n), dtype=int)
    want_sum = np.zeros((rounds, n), dtype=int)
    for i in range(n):
        for r in range(rounds):
            same_key = r > 0 and keys[r, i] == keys[r - 1, i]
            want_rep[r, i] = want_rep[r - 1, i] + 1 if same_key else 1
            if r > 0:
                # aligned: neighbours whose key in their last round equals my key now
                want_sum[r, i] = 1 + sum(
                    adj[i, j] and keys[r - 1, j] == keys[r, i] for j in range(n)
                )
            else:
                want_sum[r, i] = 1
    np.testing.assert_array_equal(reps[:, 0], want_rep)
    np.testing.assert_array_equal(sums[:, 0], want_sum)
    assert (want_rep == 1).sum() > n  # keys did change


def test_nested_align_and_branch(ref):
    pos = ref.grid_xy(3, 4)
    n = len(pos)
    key = np.arange(n) % 2
    cond = np.arange(n) >= 6
    adj = ref.adjacency(pos, 1.5)
    same = adj & (key[:, None] == key[None, :]) & (cond[:, None] == cond[None, :])

    def count():
        return nbr(1).sum(include_self=False)

    def program():
        c = sense("cond")
        a = align(mid() % 2, lambda _: branch(c, count, lambda: count() * 10))
        b = branch(c, lambda: align(mid() % 2, lambda _: count()), lambda: 10 * count())
        inner = align(mid() % 2, lambda _: align(mid() >= 6, lambda _: count()))
        return a, b, inner

    a, b, inner = Network(pos, 1.5).run(program, 3, sensors={"cond": cond}).outputs
    want_ab = np.where(cond, same.sum(axis=1), 10 * same.sum(axis=1))
    np.testing.assert_array_equal(a[0], want_ab)
    # else side of b is not split by key: neighbours on the same side, any key
    same_side = adj & (cond[:, None] == cond[None, :])
    np.testing.assert_array_equal(b[0], np.where(cond, same.sum(axis=1), 10 * same_side.sum(1)))
    np.testing.assert_array_equal(inner[0], same.sum(axis=1))


def test_rep_inside_align_restarts_when_key_changes_and_keeps_otherwise(line4):
    def program():
        c = counter()
        key = mux(c > 3, 1, 0) * (mid() >= 2)  # devices 2, 3 switch key after round 3
        return align(key, lambda _: rep(0, lambda m: m + 1))

    h = line4.run(program, 6, history=True).history
    np.testing.assert_array_equal(h[:, 0, 0], [1, 2, 3, 4, 5, 6])
    np.testing.assert_array_equal(h[:, 0, 3], [1, 2, 3, 1, 2, 3])


# -- mux --------------------------------------------------------------------------------------


def test_mux_picks_per_device():
    c = Field(np.array([[True, False, True]]))
    a = Field(np.array([[1.0, 2.0, 3.0]]))
    b = Field(np.array([[-1.0, -2.0, -3.0]]))
    np.testing.assert_array_equal(mux(c, a, b).data, [[1.0, -2.0, 3.0]])
    np.testing.assert_array_equal(mux(c, a, 0.0).data, [[1.0, 0.0, 3.0]])
    np.testing.assert_array_equal(mux(c, 5, 7).data, [[5, 7, 5]])
    # a boolean number field choosing between vectors
    v = mux(c, vec(1, 0), Field(np.zeros((1, 3, 3))))
    np.testing.assert_array_equal(v.data, [[[1, 0, 0], [0, 0, 0], [1, 0, 0]]])
    assert mux(True, a, b) is a
    assert mux(np.bool_(False), a, b) is b


def test_mux_on_tuples_and_neighbour_fields():
    c = Field(np.array([[True, False]]))
    x, y = mux(c, (1, vec(1, 0)), (2, vec(0, 1)))
    np.testing.assert_array_equal(x.data, [[1, 2]])
    np.testing.assert_array_equal(y.data, [[[1, 0, 0], [0, 1, 0]]])
    d = {"a": Field(np.array([[1.0, 2.0]])), "b": Field(np.array([[3.0, 4.0]]))}
    e = {"a": Field(np.array([[5.0, 6.0]])), "b": Field(np.array([[7.0, 8.0]]))}
    out = mux(c, d, e)
    np.testing.assert_array_equal(out["a"].data, [[1.0, 6.0]])
    np.testing.assert_array_equal(out["b"].data, [[3.0, 8.0]])
    m = np.ones((1, 2, 3), bool)
    nf = NbrField(np.arange(6.0).reshape(1, 2, 3), m)
    got = mux(nf > 2, nf, -1.0)
    assert isinstance(got, NbrField)
    np.testing.assert_array_equal(got.data, [[[-1, -1, -1], [3, 4, 5]]])


def test_mux_in_a_run_and_under_jax(line4):
    def program():
        return mux(mid() % 2 == 0, (mid() * 1.0, vec(1, 0)), (-1.0, vec(0, 1)))

    for backend in ("numpy", "jax"):
        s, v = line4.run(program, 1, backend=backend).outputs
        np.testing.assert_array_equal(s[0], [0.0, -1.0, 2.0, -1.0])
        np.testing.assert_array_equal(v[0, :, :2], [[1, 0], [0, 1], [1, 0], [0, 1]])
