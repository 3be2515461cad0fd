"""Shared helpers for the lib tests: random graphs and plain-numpy references (imported as
``libgraphs``; conftest.py puts this folder on the path)."""

from __future__ import annotations

import numpy as np
from hypothesis import settings
from hypothesis import strategies as st

SETTINGS = settings(max_examples=12, deadline=None, derandomize=True, database=None)
RADIUS = 1.5


@st.composite
def graphs(draw: st.DrawFn, max_n: int = 12) -> np.ndarray:
    """``(N, 3)`` positions of 3..max_n devices: uniform in a box or on a coarse lattice
    (coincident devices: edges of length 0)."""
    n = draw(st.integers(3, max_n))
    seed = draw(st.integers(0, 2**31 - 1))
    lattice = draw(st.booleans())
    rng = np.random.default_rng(seed)
    side = np.sqrt(n) * 0.9
    if lattice:
        xy = rng.integers(0, max(2, int(side) + 1), (n, 2)).astype(float)
    else:
        xy = rng.uniform(0.0, side, (n, 2))
    return np.concatenate([xy, np.zeros((n, 1))], axis=1)


def distances(pos: np.ndarray) -> np.ndarray:
    return np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)


def adjacency(pos: np.ndarray, radius: float = RADIUS) -> np.ndarray:
    a = distances(pos) <= radius
    np.fill_diagonal(a, False)
    return a


def shortest(pos: np.ndarray, sources: np.ndarray, radius: float = RADIUS) -> np.ndarray:
    """Bellman-Ford distances from the nearest source over the unit-disk graph."""
    w = np.where(adjacency(pos, radius), distances(pos), np.inf)
    d = np.where(sources, 0.0, np.inf)
    for _ in range(len(d)):
        d = np.minimum(d, (d[:, None] + w).min(axis=0))
    return d


def components(pos: np.ndarray, radius: float = RADIUS) -> np.ndarray:
    """Component label of each device (smallest id in its component)."""
    a = adjacency(pos, radius) | np.eye(len(pos), dtype=bool)
    reach = a.copy()
    for _ in range(len(pos)):
        reach = reach | (reach.astype(int) @ a.astype(int) > 0)
    return np.argmax(reach, axis=1)


def assert_backends_agree(net, program, rounds: int, **kw) -> None:
    """numpy and JAX give the same outputs (within 1e-9), leaf by leaf."""
    import pytest

    pytest.importorskip("jax")
    from macroswarm.core.tree import flatten

    a = flatten(net.run(program, rounds, backend="numpy", **kw).outputs)[0]
    b = flatten(net.run(program, rounds, backend="jax", **kw).outputs)[0]
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(
            np.asarray(y, dtype=float), np.asarray(x, dtype=float), rtol=1e-9, atol=1e-9
        )
