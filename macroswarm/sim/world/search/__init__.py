"""Neighbour search: one interface, one module per method.

Every method maps positions to the slot layout of :mod:`.slots` — ``idx``, ``valid``
``(B, N, K)``, slot 0 the device itself, then its unit-disk neighbours (distance ``<= radius``,
both alive) by ascending id — plus an overflow flag per replica and the largest degree seen:

* ``"exact"`` (:mod:`.cells_numpy`): numpy, a vectorised cell list; ``K`` is at least the
  plan's capacity and grows as needed (never truncated, never overflows);
* ``"dense"`` (:mod:`.dense_jax`): JAX, all pairs of a replica, fixed ``K``;
* ``"cells"`` (:mod:`.cells_jax`): JAX, a static cell grid, fixed ``K`` and cell capacity;
* ``"verlet"`` (:mod:`.verlet`): JAX, lists of the devices within ``radius + skin`` built by
  the cell search and kept over ticks (the simulator's default for a moving swarm).

With a plan's ``adapt`` = m > 0 every device has its own range, lowered in a crowd toward
``m`` neighbours (:mod:`.ranges`): the tick passes the ranges, the same on every backend.

A :class:`SearchPlan` (:mod:`.plan`) holds the method and its static capacities; under JAX an
overflow makes the runner redo the chunk with :meth:`SearchPlan.grown`.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from . import cells_jax, dense_jax, verlet
from .cells_numpy import cell_list_neighbours, check_capacity
from .plan import DENSE_MAX_N, METHODS, SearchPlan, initial_plan
from .ranges import settled_ranges
from .slots import pad_slots


class Search(Protocol):
    """One neighbour-search method."""

    def __call__(
        self, pos: Any, radius: Any, alive: Any, plan: SearchPlan, ranges: Any = None
    ) -> tuple[Any, ...]:
        """Neighbours of every device.

        Args:
            pos: ``(B, N, 3)`` positions, m. radius: ``(B,)`` communication range, m.
            alive: ``(B, N)`` devices that take part (the others have no neighbours).
            plan: the method's static parameters.
            ranges: ``(B, N)`` every device's squared range, m² (``plan.adapt``; links need
                both ends within range), or None (the unit disk of ``radius``).
        Returns:
            ``(idx (B, N, K) int64, valid (B, N, K) bool, overflow (B,) bool, max_degree)``.
        """
        ...


def unit_disk_neighbours(
    positions: np.ndarray,
    radius: float | np.ndarray,
    *,
    capacity: int | None = None,
    active: np.ndarray | None = None,
    adapt: int | None = None,
    ranges: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact neighbours on numpy: ``(idx, valid)`` ``(B, N, K)``, ``K = 1 + max degree`` unless
    ``capacity`` is given (the cell list of :func:`.cells_numpy.cell_list_neighbours`, whose
    other arguments these are).

    Args:
        adapt: a device with more devices in range lowers its range toward this many (the
            first tick's ranges at these positions, :func:`.ranges.settled_ranges`); None:
            the unit disk.
        ranges: ``(B, N)`` every device's squared range, m² (links need both within range;
            overrides ``adapt``).
    """
    if capacity is not None:
        check_capacity(capacity)
    if ranges is None and adapt is not None:
        ranges = settled_ranges(positions, radius, check_capacity(adapt, "adapt"), active)
    return cell_list_neighbours(positions, radius, capacity=capacity, active=active, ranges=ranges)


def exact(
    pos: np.ndarray, radius: np.ndarray, alive: np.ndarray, plan: SearchPlan, ranges: Any = None
) -> tuple:
    """The ``"exact"`` method: the numpy cell list, padded to at least ``plan.capacity``."""
    idx, valid = cell_list_neighbours(pos, radius, active=alive, ranges=ranges)
    idx, valid = pad_slots(np, idx, valid, plan.capacity)
    degree = int(valid.sum(axis=2).max()) - 1 if valid.size else 0
    return idx, valid, np.zeros(pos.shape[0], bool), degree


SEARCHES: dict[str, Search] = {
    "exact": exact,
    "dense": dense_jax.search,
    "cells": cells_jax.search,
    "verlet": verlet.search,
}


def search(
    pos: Any, radius: Any, alive: Any, plan: SearchPlan, ranges: Any = None
) -> tuple[Any, Any, Any, Any]:
    """Run the plan's method (see :class:`Search`)."""
    return SEARCHES[plan.method](pos, radius, alive, plan, ranges)


__all__ = [
    "DENSE_MAX_N",
    "METHODS",
    "SearchPlan",
    "SEARCHES",
    "Search",
    "initial_plan",
    "pad_slots",
    "search",
    "unit_disk_neighbours",
]
