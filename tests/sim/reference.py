"""Test references: an all-pairs neighbour search with the contract of the simulator's."""

from __future__ import annotations

import numpy as np

from macroswarm.sim.world.search.cells_numpy import _squared_distance, _validate_inputs


def brute_force_neighbours(
    positions: np.ndarray,
    radius: float | np.ndarray,
    active: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """All-pairs ``O(N^2)`` reference with the same contract as :func:`unit_disk_neighbours`.

    Args:
        positions: ``(B, N, 3)`` or ``(N, 3)`` float array.
        radius: Scalar or ``(B,)`` radius, finite and ``> 0``.
        active: Optional ``(B, N)`` bool mask.

    Returns:
        ``(idx, valid)``, both ``(B, N, K)`` with ``K = 1 + max degree`` (at least 1); ``idx`` is
        int64. Same slot convention as :func:`unit_disk_neighbours`.

    Raises:
        ValueError: On invalid inputs, as :func:`unit_disk_neighbours`.
    """
    pos, r, act = _validate_inputs(positions, radius, active)
    n_rep, n_dev, _ = pos.shape
    ids = np.arange(n_dev, dtype=np.int64)
    keys = np.full((n_rep, n_dev, n_dev), n_dev, dtype=np.int64)
    for b in range(n_rep):
        p = np.where(act[b][:, None], pos[b], 0.0)
        d2 = _squared_distance(p[None, :, :] - p[:, None, :])  # [i, j] uses p_j - p_i
        adj = (d2 <= r[b] * r[b]) & act[b][:, None] & act[b][None, :]
        adj[ids, ids] = False
        keys[b] = np.where(adj, ids[None, :], n_dev)
    keys.sort(axis=-1)
    n_nbr = int((keys < n_dev).sum(axis=-1).max()) if n_rep * n_dev else 0
    keys = keys[..., :n_nbr]
    self_ids = np.broadcast_to(ids[None, :, None], (n_rep, n_dev, 1))
    idx = np.concatenate([self_ids, np.where(keys < n_dev, keys, self_ids)], axis=-1)
    valid = np.concatenate([np.ones((n_rep, n_dev, 1), dtype=bool), keys < n_dev], axis=-1)
    return idx, valid
