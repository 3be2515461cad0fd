"""State utilities and neighbourhood helpers against plain-Python references."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from libgraphs import RADIUS, SETTINGS, adjacency, assert_backends_agree, graphs

from macroswarm.core import mid, nbr
from macroswarm.lib import IdMap
from macroswarm.lib.hood import any_hood, every_hood, merge_hood, union_hood
from macroswarm.lib.state import delay, goes_down, goes_up, once, round_counter, stable_for
from macroswarm.sim import Network


def state_program(period: int):
    def p():
        t = round_counter()
        c = (t + mid()) % period == 0
        return (
            t,
            goes_up(c),
            goes_down(c),
            delay(t * 10 + mid(), -1),
            once(t + mid()),
            (stable_for((t + mid()) // period)),
        )

    return p


@SETTINGS
@given(st.integers(2, 5), st.integers(2, 6))
def test_state_utilities_follow_the_round_history(period, n):
    net = Network(np.array([[float(i), 0.0, 0.0] for i in range(n)]), 0.5)
    rounds = 3 * period + 2
    hist = net.run(state_program(period), rounds, history=True).history
    ids = np.arange(n)
    for r in range(rounds):
        t = r + 1
        c = (t + ids) % period == 0
        before = (t - 1 + ids) % period == 0 if t > 1 else np.zeros(n, bool)
        counter, up, down, late, first, stable = (h[r][0] for h in hist)
        np.testing.assert_array_equal(counter, t)
        np.testing.assert_array_equal(up, c & ~before)
        np.testing.assert_array_equal(down, ~c & before)
        np.testing.assert_array_equal(late, (t - 1) * 10 + ids if t > 1 else -1)
        np.testing.assert_array_equal(first, 1 + ids)
        key = (np.arange(1, t + 1)[:, None] + ids) // period  # (t, n) history of the value
        same = np.cumprod((key[::-1] == key[-1])[1:], axis=0).sum(axis=0)
        np.testing.assert_array_equal(stable, same)


M = 5


def hood_program():
    ids = mid()
    flag = ids % 3 == 0
    members = (ids % M).map(lambda a: a[..., None] == np.arange(M))
    local = IdMap.single(M, ids * 1.0, key=ids % M)
    out = []
    for inc in (True, False):
        merged = merge_hood(local, include_self=inc)
        out += [any_hood(flag, inc), every_hood(flag, inc), union_hood(members, inc)]
        out += [merged.present, merged.values]
    return tuple(out)


@SETTINGS
@given(graphs())
def test_hood_helpers_match_the_adjacency(pos):
    n = len(pos)
    a = adjacency(pos)
    ids = np.arange(n)
    res = Network(pos, RADIUS).run(hood_program, 2).outputs
    flag = ids % 3 == 0
    for j, inc in enumerate((True, False)):
        hood = a | np.eye(n, dtype=bool) if inc else a
        anyh, every, union, present, values = (x[0] for x in res[5 * j : 5 * j + 5])
        np.testing.assert_array_equal(anyh, (hood & flag).any(axis=1))
        np.testing.assert_array_equal(every, (~hood | flag).all(axis=1))
        want_union = np.zeros((n, M), bool)
        want_present = np.zeros((n, M), bool)
        want_values = np.zeros((n, M))
        for i in range(n):
            order = ([i] if inc else []) + [k for k in range(n) if a[i, k]]  # self, then by id
            for k in order:
                want_union[i, k % M] = True
                if not want_present[i, k % M]:
                    want_present[i, k % M] = True
                    want_values[i, k % M] = k
        np.testing.assert_array_equal(union, want_union)
        np.testing.assert_array_equal(present, want_present)
        np.testing.assert_array_equal(np.where(present, values, 0.0), want_values)


def test_numpy_and_jax_agree():
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 1, 0], [2, 1, 0]], float)
    net = Network(pos, RADIUS)

    def p():
        return (*state_program(3)(), *hood_program(), nbr(mid()).count())

    assert_backends_agree(net, p, 6)
