"""spawn: a process spreads from its source over the region that accepts it, ends, and two
instances with different keys do not interfere."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from libgraphs import RADIUS, SETTINGS, assert_backends_agree, graphs, shortest

from macroswarm.core import mid, mux, nbr
from macroswarm.lib import gradient, round_counter
from macroswarm.lib.processes import spawn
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
        r = spawn(proc, starts, None, n_keys=n_keys)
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
    with pytest.raises(ValueError, match="outside the key universe"):
        net.run(lambda: spawn(process, mid() * 5, None, 3).present, 1)
    with pytest.raises(ValueError, match="n_keys"):
        net.run(lambda: spawn(process, mid(), None, 0).present, 1)


def test_numpy_and_jax_agree():
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 1, 0], [2, 1, 0], [3, 1, 0]], float)
    assert_backends_agree(Network(pos, RADIUS), program((0, 5), 6), 12)
