"""Shared helpers for the core tests: independent references computed with plain numpy.

Nothing here calls the engine: adjacency, hop distances and shortest paths are computed from the
device positions directly, so the tests compare the engine against an independent oracle.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest


def grid_xy(rows: int, cols: int, step: float = 1.0) -> np.ndarray:
    """``(rows*cols, 3)`` positions, id = row*cols + col, x = col*step, y = row*step."""
    r, c = np.divmod(np.arange(rows * cols), cols)
    return np.stack([c * step, r * step, np.zeros(rows * cols)], axis=-1).astype(float)


def adjacency(pos: np.ndarray, radius: float) -> np.ndarray:
    """``(N, N)`` unit-disk adjacency (inclusive), no self loops."""
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    a = d <= radius
    np.fill_diagonal(a, False)
    return a


def distances(pos: np.ndarray) -> np.ndarray:
    """``(N, N)`` Euclidean distances."""
    return np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)


def bfs_hops(adj: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """Hop distance from the nearest source (inf where unreachable), by plain BFS."""
    n = adj.shape[0]
    dist = np.full(n, np.inf)
    frontier = [int(i) for i in np.flatnonzero(sources)]
    for i in frontier:
        dist[i] = 0.0
    while frontier:
        nxt = []
        for i in frontier:
            for j in np.flatnonzero(adj[i]):
                if dist[j] == np.inf:
                    dist[j] = dist[i] + 1.0
                    nxt.append(int(j))
        frontier = nxt
    return dist


def shortest_paths(weights: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """Distance from the nearest source in a weighted graph (``inf`` = no edge), Bellman-Ford."""
    n = weights.shape[0]
    dist = np.where(sources, 0.0, np.inf)
    for _ in range(n):
        new = np.minimum(dist, (dist[:, None] + weights).min(axis=0))
        if np.array_equal(new, dist):
            break
        dist = new
    return dist


def edge_weights(pos: np.ndarray, radius: float, keep: np.ndarray | None = None) -> np.ndarray:
    """Euclidean edge weights of the unit-disk graph (inf where no edge), optionally restricted
    to the subgraph induced by the devices where ``keep`` is true."""
    adj = adjacency(pos, radius)
    if keep is not None:
        adj = adj & keep[:, None] & keep[None, :]
    return np.where(adj, distances(pos), np.inf)


@pytest.fixture
def ref():
    """The numpy reference helpers of this module, as a namespace."""
    return SimpleNamespace(
        grid_xy=grid_xy,
        adjacency=adjacency,
        distances=distances,
        bfs_hops=bfs_hops,
        shortest_paths=shortest_paths,
        edge_weights=edge_weights,
    )


@pytest.fixture
def line4():
    """A line of 4 devices 1 m apart, radius 1.5: 0-1-2-3."""
    from macroswarm.sim import Network

    return Network(grid_xy(1, 4), 1.5)


@pytest.fixture
def grid34():
    """A 3 x 4 grid, step 1, Moore neighbourhood (radius 1.5)."""
    from macroswarm.sim import Network

    return Network.grid(3, 4)
