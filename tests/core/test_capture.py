"""Captured neighbour fields: built outside a branch side / an align body, reduced inside it.

A neighbour field reduced, selected or folded inside a domain sees only the neighbours aligned
in that domain, whatever scope it was built in (docs/language.md, "Domains and captured
neighbour fields"). Expected values are computed here from the adjacency and the sides, not by
the engine.
"""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import (
    align,
    branch,
    foldhood,
    mid,
    nbr,
    nbr_range,
    nbr_vector,
    sense,
    share,
)
from macroswarm.sim import Network

BACKENDS = ["numpy", "jax"]
SCHEDULES = ["sync", "random"]


def _jax_or_skip(backend: str) -> None:
    if backend == "jax":
        pytest.importorskip("jax")


def _run(net: Network, program, backend: str, schedule: str, rounds: int = 40, **kw):
    _jax_or_skip(backend)
    return net.run(program, rounds, backend=backend, schedule=schedule, **kw).outputs


def triangle() -> Network:
    """Three devices 0, 1, 2, all connected."""
    return Network(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.5, 0.0]]), 5.0)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("schedule", SCHEDULES)
def test_issue_case_count_of_captured_nbr(backend: str, schedule: str) -> None:
    """The issue's program: device 0 alone on its side, 1 and 2 together on theirs."""

    def captured():
        outer = nbr(1)
        return branch(
            mid() == 0,
            lambda: outer.count(include_self=False),
            lambda: outer.count(include_self=False),
        )

    def built_inside():
        return branch(
            mid() == 0,
            lambda: nbr(1).count(include_self=False),
            lambda: nbr(1).count(include_self=False),
        )

    net = triangle()
    got = _run(net, captured, backend, schedule)
    np.testing.assert_array_equal(got[0], [0, 1, 1])
    np.testing.assert_array_equal(got, _run(net, built_inside, backend, schedule))


@pytest.mark.parametrize("backend", BACKENDS)
def test_outside_the_side_the_field_is_whole_again(backend: str) -> None:
    """Restriction is per reduction: the same field reduced after the branch sees everyone."""

    def program():
        outer = nbr(1)
        inside = branch(
            mid() == 0,
            lambda: outer.count(include_self=False),
            lambda: outer.count(include_self=False),
        )
        return inside, outer.count(include_self=False)

    inside, after = _run(triangle(), program, backend, "sync", rounds=3)
    np.testing.assert_array_equal(inside[0], [0, 1, 1])
    np.testing.assert_array_equal(after[0], [2, 2, 2])


def four_connected() -> tuple[Network, np.ndarray]:
    """Four devices on a line 1 m apart, everyone in range of everyone."""
    pos = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0]])
    return Network(pos, 10.0), pos


def expected_count(keys: np.ndarray) -> np.ndarray:
    """Neighbours with my key (everyone connected)."""
    return (keys[:, None] == keys[None, :]).sum(axis=1) - 1


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("schedule", SCHEDULES)
@pytest.mark.parametrize("kind", ["bool", "int"])
def test_align_restricts_a_captured_field(backend: str, schedule: str, kind: str) -> None:
    net, _ = four_connected()
    ids = np.arange(4)
    keys = ids == 0 if kind == "bool" else ids % 3  # int keys: {0, 3}, {1}, {2}

    def program():
        outer = nbr(mid())
        key = mid() == 0 if kind == "bool" else mid() % 3
        return align(key, lambda k: outer.count(include_self=False))

    got = _run(net, program, backend, schedule)
    np.testing.assert_array_equal(got[0], expected_count(keys))


@pytest.mark.parametrize("backend", BACKENDS)
def test_captured_nbr_range_and_nbr_vector(backend: str) -> None:
    """Sum, min and max of distances, and the sum of vectors, to the same-side neighbours."""
    net, pos = four_connected()
    side = np.array([True, False, True, False])  # {0, 2} and {1, 3}

    def program():
        r, v = nbr_range(), nbr_vector()

        def inside():
            return (
                r.sum(include_self=False),
                r.max(include_self=False),
                v.sum(include_self=False),
                foldhood(0.0, lambda a, b: a + b, r),
            )

        return branch(sense("side"), inside, inside)

    s, mx, vs, fold = _run(net, program, backend, "sync", rounds=3, sensors={"side": side})
    same = (side[:, None] == side[None, :]) & ~np.eye(4, dtype=bool)
    d = np.linalg.norm(pos[None, :] - pos[:, None], axis=-1)
    want_vec = np.where(same[:, :, None], pos[None, :] - pos[:, None], 0.0).sum(axis=1)
    np.testing.assert_allclose(s[0], np.where(same, d, 0.0).sum(axis=1))
    np.testing.assert_allclose(mx[0], np.where(same, d, -np.inf).max(axis=1))
    np.testing.assert_allclose(vs[0], want_vec)
    np.testing.assert_allclose(fold[0], s[0])


@pytest.mark.parametrize("backend", BACKENDS)
def test_captured_selection_picks_only_same_side(backend: str) -> None:
    """min_select over a captured key: the nearest neighbour on my side, not across."""
    net, _ = four_connected()
    side = np.array([True, False, True, False])

    def program():
        r, ids = nbr_range(), nbr(mid())
        return branch(
            sense("side"),
            lambda: r.min_select(ids, include_self=False, default=-1),
            lambda: r.min_select(ids, include_self=False, default=-1),
        )

    got = _run(net, program, backend, "sync", rounds=3, sensors={"side": side})
    np.testing.assert_array_equal(got[0], [2, 3, 0, 1])  # without restriction: [1, 0, 1, 2]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("schedule", SCHEDULES)
def test_share_field_reduced_inside_align(backend: str, schedule: str) -> None:
    """A share's neighbour field reduced inside an align of its update function."""
    net, _ = four_connected()
    keys = np.arange(4) % 2

    def program():
        seen = []

        def update(v):
            seen.append(align(mid() % 2, lambda k: v.count(include_self=False)))
            return v.local

        share(1.0, update)
        return seen[0]

    got = _run(net, program, backend, schedule)
    np.testing.assert_array_equal(got[0], expected_count(keys))


@pytest.mark.parametrize("backend", BACKENDS)
def test_nested_scopes_restrict_to_the_innermost(backend: str) -> None:
    """Captured at top level, reduced in an align nested in a branch side."""
    net, _ = four_connected()
    ids = np.arange(4)
    side = ids < 3  # {0, 1, 2} | {3}

    def program():
        outer = nbr(mid())
        return branch(
            sense("side"),
            lambda: align(mid() % 2, lambda k: outer.count(include_self=False)),
            lambda: outer.count(include_self=False),
        )

    got = _run(net, program, backend, "sync", rounds=4, sensors={"side": side})
    # 0 and 2 share side and key; 1 is alone with key 1 on its side; 3 alone on its side
    np.testing.assert_array_equal(got[0], [1, 0, 1, 0])
