"""The static parameters of a neighbour search (a JAX program is compiled for one plan).

A :class:`SearchPlan` names the method and its capacities: ``"exact"`` (numpy: the cell list of
:mod:`.cells_numpy`, width grown as needed), ``"dense"`` (JAX, all pairs: :mod:`.dense_jax`) or
``"cells"`` (JAX, a static cell grid: :mod:`.cells_jax`). Under JAX the capacities are fixed
and an overflow makes the runner redo the chunk with :meth:`SearchPlan.grown`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .cells_grid import candidate_counts, capacities_for
from .cells_numpy import cell_list_neighbours
from .ranges import settled_ranges

METHODS = ("exact", "dense", "cells")
DENSE_MAX_N = 512  # JAX: all-pairs search up to this many devices per replica


@dataclass(frozen=True)
class SearchPlan:
    """Static (compile-time) neighbour-search parameters.

    Attributes:
        capacity: slots K per device, self included.
        method: ``"exact"`` (numpy), ``"dense"`` or ``"cells"`` (JAX).
        candidates: ``"cells"``: the candidates each device scans, for each of
            ``len(candidates)`` equal groups of the devices sorted by how many they have
            (ascending; :mod:`.cells_jax`, sized by :mod:`.cells_grid`).
        origin: ``(x, y)`` a corner of one of the cells, m (``"cells"``; the cells tile the
            whole plane: a swarm never leaves the grid).
        cell_size: the largest range the cells serve, m (``>=`` every replica's radius; the
            cells' side is half of it).
        adapt: a device with more devices in range lowers its range toward this many
            (:mod:`.ranges`); 0: every device in range (the unit disk).
    """

    capacity: int
    method: str = "dense"
    candidates: tuple[int, ...] = ()
    origin: tuple[float, float] = (0.0, 0.0)
    cell_size: float = 1.0
    adapt: int = 0

    def grown(self, n: int, needed: int | None, seen: tuple[Any, ...] | None = None) -> SearchPlan:
        """A plan with larger capacities after an overflow (capped at ``n`` devices).

        Args:
            n: devices per replica.
            needed: the largest ``degree + 1`` seen, or None if unknown.
            seen: ``(positions (B, N, 3), alive (B, N), radius (B,)[, ranges (B, N)])`` at the
                end of the overflowing chunk (cells; ``ranges`` the devices' squared ranges
                under ``adapt``): the slots and the groups' candidates are sized for them too,
                with headroom, so that a crowding swarm does not overflow again at once.
        """
        if self.method == "dense":
            # generous steps: every re-allocation costs a recompilation and a redone chunk
            # (a swarm forming a V from a lattice grew 12 -> 18 -> 24 -> 32 in steps of 1.25x,
            # and grows 12 -> 21 -> 33 in steps of 1.5x)
            need = max(needed or 0, self.capacity + 1)
            return replace(self, capacity=min(n, max(need + 8, int(np.ceil(need * 1.5)))))
        need = needed or 0
        fit: tuple[int, ...] = ()
        if seen is not None:  # what the end of the chunk needs
            pos, alive, radius = (np.asarray(a) for a in seen[:3])
            ranges = np.asarray(seen[3]) if len(seen) > 3 and seen[3] is not None else None
            settled = settled_ranges(pos, radius, self.adapt, alive) if self.adapt else None
            _, valid = cell_list_neighbours(pos, radius, active=alive, ranges=settled)
            need = max(need, int(valid.sum(axis=2).max()) if valid.size else 0)
            counts = candidate_counts(pos, alive, radius, self, ranges if self.adapt else None)
            fit = capacities_for(counts, len(self.candidates), n)
        capacity, candidates = self.capacity, self.candidates
        if need > self.capacity:
            capacity = min(n, max(need + 8, int(np.ceil(need * 1.5))))
        if fit and any(f > c for f, c in zip(fit, candidates, strict=True)):
            grown = [_room(f, n) if f > c else c for f, c in zip(fit, candidates, strict=True)]
            candidates = tuple(int(c) for c in np.maximum.accumulate(grown))
        if (capacity, candidates) == (self.capacity, self.candidates):
            candidates = _roomy(candidates, n)  # a group overflowed mid-chunk
        return replace(self, capacity=capacity, candidates=candidates)

    def config(self) -> dict[str, Any]:
        out: dict[str, Any] = {"capacity": self.capacity, "method": self.method}
        if self.adapt:
            out["adapt"] = self.adapt
        if self.method == "cells":
            out.update(
                candidates=list(self.candidates),
                origin=list(self.origin),
                cell_size=self.cell_size,
            )
        return out


def initial_plan(
    positions: np.ndarray,
    radius: np.ndarray,
    capacity: int | None,
    method: str | None,
    adapt: int = 0,
    ranges: np.ndarray | None = None,
) -> tuple[SearchPlan, int]:
    """A JAX plan with headroom from the initial positions; also the initial max degree.

    ``ranges``: with ``adapt``, the devices' settled squared ranges at ``positions``
    (:func:`.ranges.settled_ranges`) if the caller has them (else they are computed here).
    """
    b, n, _ = positions.shape
    if adapt and ranges is None:
        ranges = settled_ranges(positions, radius, adapt)
    idx, valid = cell_list_neighbours(positions, radius, ranges=ranges if adapt else None)
    need = int(valid.sum(axis=2).max())  # max degree + 1
    if capacity is None:
        k = min(n, max(need + 4, int(np.ceil(need * 1.5))))
    else:
        k = min(n, max(int(capacity), need))
    if method is None:
        method = "dense" if n <= DENSE_MAX_N else "cells"
    if method not in ("dense", "cells"):
        raise ValueError(
            f"the JAX neighbour search method must be 'dense' or 'cells', got {method!r}"
        )
    if method == "dense":
        return SearchPlan(k, adapt=adapt), need
    cell = float(radius.max())
    lo = positions.reshape(-1, 3).min(axis=0)
    plan = SearchPlan(k, "cells", (), (float(lo[0]), float(lo[1])), cell, adapt)
    counts = candidate_counts(positions, None, radius, plan, ranges if adapt else None)
    fit = capacities_for(counts, min(GROUPS, n), n)
    return replace(plan, candidates=_roomy(tuple(max(8, f) for f in fit), n)), need


GROUPS = 4
"""Groups of the ``"cells"`` search (each compiled separately: more groups fit the spread of
the density better, and lengthen the compilation)."""


def _room(c: int, n: int) -> int:
    """A capacity with headroom: at least 1.5× and 4 more, at most ``n``."""
    return min(n, max(c + 4, int(np.ceil(c * 1.5))))


def _roomy(caps: tuple[int, ...], n: int) -> tuple[int, ...]:
    """Every capacity of ``caps`` with headroom (:func:`_room`; ascending stays ascending)."""
    return tuple(_room(c, n) for c in caps)
