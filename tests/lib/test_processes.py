"""spawn: a process spreads from its source over the region that accepts it, ends, and two
instances with different keys do not interfere (also two keys in one slot, apart); an
overflow of the slots is detected, and the capacity grows until it fits."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from libgraphs import RADIUS, SETTINGS, assert_backends_agree, graphs, shortest

from macroswarm.core import mid, mux, nbr
from macroswarm.lib import gradient, round_counter
from macroswarm.lib.processes import SpawnCapacityError, run_growing, spawn
from macroswarm.sim import Network

REACH = 2.0  # metres: the region that accepts an instance
LIFE = 6  # rounds a device stays in an instance


def process(key, _):
    d = gradient(mid() == key)
    return d, (d <= REACH) & (round_counter() <= LIFE)


def program(sources: tuple[int, ...], n_keys: int, life: bool = True):
    def p():
        t = round_counter()
        starts = -1
        for s in sources:
            starts = mux((t == 1) & (mid() == s), s, starts)
        proc = (
            process
            if life
            else (lambda k, a: (gradient(mid() == k), gradient(mid() == k) <= REACH))
        )
        r = spawn(proc, starts, None, capacity=n_keys)
        return r.present, r.values

    return p


@SETTINGS
@given(graphs())
def test_a_process_covers_the_region_that_accepts_it_and_ends(pos):
    n = len(pos)
    net = Network(pos, RADIUS)
    d = shortest(pos, np.arange(n) == 0)
    rounds = n + 3
    present, values = net.run(program((0,), n, life=False), rounds).outputs
    np.testing.assert_array_equal(present[0, :, 0], d <= REACH)
    np.testing.assert_allclose(values[0, :, 0][d <= REACH], d[d <= REACH])
    assert not present[0, :, 1:].any()  # no other instance was started
    # with a lifetime, every device leaves and the instance is gone for good
    hist = net.run(program((0,), n), rounds + LIFE + 4, history=True).history[0]
    assert hist[:LIFE].any()
    assert not hist[-3:].any()


@SETTINGS
@given(graphs())
def test_two_instances_do_not_interfere(pos):
    """Each instance's values where present are those it has when run alone."""
    n = len(pos)
    net = Network(pos, RADIUS)
    a, b = 0, n - 1
    both_p, both_v = net.run(program((a, b), n, life=False), n + 3).outputs
    for k in (a, b):
        alone_p, alone_v = net.run(program((k,), n, life=False), n + 3).outputs
        np.testing.assert_array_equal(both_p[0, :, k], alone_p[0, :, k])
        where = alone_p[0, :, k]
        np.testing.assert_allclose(both_v[0, :, k][where], alone_v[0, :, k][where])


def test_an_instance_sees_only_its_members():
    """Inside an instance, neighbours are the devices running the same instance."""
    net = Network(np.array([[float(i), 0.0, 0.0] for i in range(5)]), 1.5)  # a line

    def p():
        starts = mux(round_counter() == 1, mux(mid() == 0, 0, mux(mid() == 4, 1, -1)), -1)
        r = spawn(
            lambda k, _: (nbr(1).count(include_self=False), mux(k == 0, mid() <= 1, mid() >= 3)),
            starts,
            None,
            2,
        )
        return r.present, r.values

    present, values = net.run(p, 6).outputs
    np.testing.assert_array_equal(present[0, :, 0], [1, 1, 0, 0, 0])
    np.testing.assert_array_equal(present[0, :, 1], [0, 0, 0, 1, 1])
    # device 1 in instance 0: neighbours 0 and 2 both run it (2 runs it and leaves each round)
    np.testing.assert_array_equal(values[0, :2, 0], [1, 2])


def test_an_instance_state_starts_when_a_device_joins_it():
    """The instance's rep state counts the rounds in the instance, not since the program began:
    started at round 4, device 0 is in rounds 4..6 (three rounds), with values 1, 2, 3."""
    net = Network(np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]), 1.0)  # two isolated devices

    def p():
        starts = mux((round_counter() == 4) & (mid() == 0), 0, -1)
        r = spawn(lambda k, _: (round_counter(), round_counter() <= 3), starts, None, 1)
        return r.present, r.values

    present, values = net.run(p, 9, history=True).history
    np.testing.assert_array_equal(present[:, 0, 0, 0], [0, 0, 0, 1, 1, 1, 0, 0, 0])
    np.testing.assert_array_equal(values[3:6, 0, 0, 0], [1, 2, 3])
    assert not present[:, 0, 1].any()


def test_bad_keys_are_refused():
    net = Network(np.zeros((2, 3)), 1.0)
    with pytest.raises(ValueError, match="negative"):
        net.run(lambda: spawn(process, mid() - 5, None, 3).present, 1)
    with pytest.raises(ValueError, match="capacity"):
        net.run(lambda: spawn(process, mid(), None, 0).present, 1)
    with pytest.raises(ValueError, match="capacity"):
        net.run(lambda: spawn(process, mid(), None).present, 1)
    with pytest.raises(ValueError, match="on_overflow"):
        net.run(lambda: spawn(process, mid(), None, 2, on_overflow="drop").present, 1)


def test_non_integer_keys_say_what_they_got():
    net = Network(np.zeros((2, 3)), 1.0)
    with pytest.raises(ValueError, match="integer key per device.*got float64"):
        net.run(lambda: spawn(process, mid() * 1.0, None, 3).present, 1)
    with pytest.raises(ValueError, match="integer key per device.*got bool"):
        net.run(lambda: spawn(process, mid() == 1, None, 3).present, 1)


@pytest.mark.parametrize("capacity", [0, -1, 1.5, None, True, "2"])
def test_run_growing_refuses_a_capacity_that_is_no_integer_above_zero(capacity):
    with pytest.raises(
        ValueError, match=f"run_growing: capacity must be an integer >= 1, got {capacity!r}"
    ):
        run_growing(lambda c: c, capacity, lambda r: False)


def test_run_growing_refuses_a_limit_below_the_first_capacity():
    with pytest.raises(ValueError, match="run_growing: limit 4 is below the first capacity 8"):
        run_growing(lambda c: c, 8, lambda r: False, limit=4)


# -- arbitrary keys in C slots (key k in slot k mod C) ---------------------------------------

LINE = np.array([[float(i), 0.0, 0.0] for i in range(10)])  # a line, 1 m apart


def keyed(starts: dict[int, int], capacity: int, reach: float = REACH, on_overflow="raise"):
    """Device ``s`` starts key ``starts[s]`` in round 1; outputs, for each key in ``starts``
    order, (present, value) via ``get``, and the overflow flag."""

    def p():
        first = round_counter() == 1
        new = -1
        for s, k in starts.items():
            new = mux(first & (mid() == s), k, new)

        def proc(key, _):
            src = mux(key == 0, False, False)
            for s, k in starts.items():
                src = src | ((key == k) & (mid() == s))
            d = gradient(src)
            return d, d <= reach

        r = spawn(proc, new, None, capacity, on_overflow=on_overflow)
        got = [r.get(k) for k in starts.values()]
        return tuple(g[0] for g in got), tuple(g[1] for g in got), r.overflow

    return p


def _masked(out):
    present, values, _ = out
    return [np.where(p, v, -1.0) for p, v in zip(present, values, strict=True)], present


def test_keys_with_the_same_residue_at_different_places_do_not_interfere():
    """Keys 1 and 3 share slot 1 at capacity 2; their regions are apart, so each one's
    presence and values are those it has when run alone (with room to spare)."""
    net = Network(LINE, 1.5)
    both = net.run(keyed({0: 1, 9: 3}, 2), 12).outputs
    assert not both[2].any()
    for s, k, i in ((0, 1, 0), (9, 3, 1)):
        alone = net.run(keyed({s: k}, 8), 12).outputs
        np.testing.assert_array_equal(both[0][i], alone[0][0])
        np.testing.assert_array_equal(_masked(both)[0][i], _masked(alone)[0][0])
    np.testing.assert_array_equal(both[0][0][0], np.arange(10) <= REACH)
    np.testing.assert_array_equal(both[0][1][0], np.arange(10) >= 9 - REACH)


def test_an_overflow_raises_on_numpy_and_is_flagged_under_jax():
    """Keys 1 and 3 meet in the middle at capacity 2: a device needs both in slot 1. Flagged,
    each device keeps the key it had (the first to reach it): numpy and JAX agree."""
    net = Network(LINE, 1.5)
    prog = keyed({0: 1, 9: 3}, 2, reach=20.0)
    with pytest.raises(SpawnCapacityError, match="capacity 2 is too small"):
        net.run(prog, 12)
    flagged = keyed({0: 1, 9: 3}, 2, reach=20.0, on_overflow="flag")
    present, _, flags = net.run(flagged, 12).outputs
    np.testing.assert_array_equal(flags[0], [0, 0, 0, 0, 1, 1, 0, 0, 0, 0])  # where they met
    np.testing.assert_array_equal(present[0][0], np.arange(10) <= 4)
    np.testing.assert_array_equal(present[1][0], np.arange(10) >= 5)
    pytest.importorskip("jax")
    assert net.run(prog, 12, backend="jax").outputs[2].any()
    assert_backends_agree(net, flagged, 12)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_capacity_grows_until_it_fits_and_equals_a_large_capacity_run(backend):
    """Three overlapping instances (keys 0, 4, 9: every pair collides at capacity 1, 0 and 4
    at 2 and 4) start at capacity 1 and grow to 8; the result is the one of capacity 16."""
    if backend == "jax":
        pytest.importorskip("jax")
    net = Network(LINE, 1.5)
    starts = {0: 0, 5: 4, 9: 9}
    tried: list[int] = []

    def run(c):
        tried.append(c)
        return net.run(keyed(starts, c, reach=20.0), 14, backend=backend)

    res, c = run_growing(run, 1, overflowed=lambda r: bool(r.outputs[2].any()))
    assert (c, tried) == (8, [1, 2, 4, 8])
    big = net.run(keyed(starts, 16, reach=20.0), 14, backend=backend).outputs
    got, want = _masked(res.outputs), _masked(big)
    for a, b in zip([*got[1], *got[0]], [*want[1], *want[0]], strict=True):
        np.testing.assert_array_equal(a, b)
    assert got[1][0].all() and got[1][2].all()  # every instance covers the whole line


def test_numpy_and_jax_agree():
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 1, 0], [2, 1, 0], [3, 1, 0]], float)
    assert_backends_agree(Network(pos, RADIUS), program((0, 5), 6), 12)
    # arbitrary keys in fewer slots than keys
    assert_backends_agree(Network(LINE, 1.5), keyed({0: 1, 9: 3, 4: 6}, 4), 12)
