"""Silently wrong programs refused: branch sides of different shapes, Python randomness."""

from __future__ import annotations

import random

import numpy as np
import pytest

from macroswarm.core import (
    ZERO,
    FieldShapeError,
    ImpureProgramError,
    MacroswarmError,
    branch,
    mid,
    random_uniform,
    rep,
    vec,
)
from macroswarm.sim import Network

BACKENDS = ["numpy", "jax"]


@pytest.fixture
def net():
    return Network.grid(2, 2)


def _backend(name: str) -> str:
    if name == "jax":
        pytest.importorskip("jax")
    return name


# -- branch sides (issue 8, item 9) -----------------------------------------------------------


def test_branch_sides_of_different_value_shapes_name_both(net):
    with pytest.raises(FieldShapeError) as e:
        net.run(lambda: branch(mid() == 0, lambda: vec(1, 0, 0), lambda: mid() * 1.0), 1)
    msg = str(e.value)
    assert "then side returned value shape (3,)" in msg
    assert "otherwise side returned value shape ()" in msg


def test_branch_sides_of_different_structures_name_both(net):
    with pytest.raises(FieldShapeError, match=r"\(value shape \(\), value shape \(3,\)\)"):
        net.run(lambda: branch(mid() == 0, lambda: (1.0, ZERO), lambda: 2.0), 1)
    with pytest.raises(FieldShapeError, match=r"\{'a'.*\{'b'"):
        net.run(lambda: branch(mid() == 0, lambda: {"a": 1.0}, lambda: {"b": 1.0}), 1)


def test_branch_sides_that_agree_still_run(net):
    """A constant and a field of the same value shape, ints and floats: fine."""
    out = net.run(
        lambda: branch(mid() < 2, lambda: (0, ZERO), lambda: (mid() * 1.0, ZERO + mid())), 1
    ).outputs
    np.testing.assert_array_equal(out[0][0], [0.0, 0.0, 2.0, 3.0])
    np.testing.assert_array_equal(out[1][0][:, 0], [0.0, 0.0, 2.0, 3.0])


# -- Python randomness (issue 8, item 10) -----------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "draw",
    [random.random, np.random.rand, lambda: random.gauss(0.0, 1.0)],
    ids=["random.random", "np.random.rand", "random.gauss"],
)
def test_python_randomness_in_a_program_is_refused(net, backend, draw):
    with pytest.raises(ImpureProgramError, match="random_uniform"):
        net.run(lambda: mid() * draw(), 2, backend=_backend(backend))


@pytest.mark.parametrize("backend", BACKENDS)
def test_python_randomness_hidden_in_state_and_a_side_is_refused(net, backend):
    def program():
        return branch(
            mid() == 1,
            lambda: rep(0.0, lambda x: x + random.random()),
            lambda: rep(0.0, lambda x: x + 1.0),
        )

    with pytest.raises(MacroswarmError, match="two evaluations"):
        net.run(program, 2, backend=_backend(backend))


@pytest.mark.parametrize("backend", BACKENDS)
def test_counter_based_draws_pass_and_repeat(net, backend):
    """The alternative the error names runs, and gives the same numbers run after run."""
    b = _backend(backend)

    def program():
        return random_uniform() + mid()

    a = net.run(program, 3, backend=b).outputs
    np.testing.assert_array_equal(a, net.run(program, 3, backend=b).outputs)
    assert np.unique(a[0] - np.arange(4)).size == 4  # one draw per device


def test_a_program_is_checked_once_per_backend(net):
    """The second run of the same program object evaluates the discovery round once."""
    calls = []

    def program():
        calls.append(1)
        return mid() * 1.0

    net.run(program, 1)
    first = len(calls)
    net.run(program, 1)
    assert first == 3 and len(calls) == first + 2  # discovery 2 + 1 round; then 1 + 1
