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

from .cells_numpy import unit_disk_neighbours

METHODS = ("exact", "dense", "cells")
DENSE_MAX_N = 512  # JAX: all-pairs search up to this many devices per replica


@dataclass(frozen=True)
class SearchPlan:
    """Static (compile-time) neighbour-search parameters.

    Attributes:
        capacity: slots K per device, self included.
        method: ``"exact"`` (numpy), ``"dense"`` or ``"cells"`` (JAX).
        cell_capacity: devices in 3 adjacent cells of a column (``"cells"``).
        box_min, box_max: ``(x, y)`` corners of the cell grid, m (``"cells"``).
        cell_size: the cells' side, m (``>=`` every replica's radius).
        adapt: a device with more devices in range lowers its range toward this many
            (:mod:`.ranges`); 0: every device in range (the unit disk).
    """

    capacity: int
    method: str = "dense"
    cell_capacity: int = 0
    box_min: tuple[float, float] = (0.0, 0.0)
    box_max: tuple[float, float] = (0.0, 0.0)
    cell_size: float = 1.0
    adapt: int = 0

    def grown(
        self,
        n: int,
        needed: int | None,
        lo: Any = None,
        hi: Any = None,
        seen: tuple[Any, Any, Any] | None = None,
    ) -> SearchPlan:
        """A plan with larger capacities after an overflow (capped at ``n`` devices).

        Args:
            n: devices per replica.
            needed: the largest ``degree + 1`` seen (dense search), or None if unknown.
            lo, hi: ``(3,)`` range of the positions seen (to refit the cell grid's box).
            seen: ``(positions (B, N, 3), alive (B, N), radius (B,))`` at the end of the
                overflowing chunk (cells): the slots and the cells' runs are sized for them
                too, with headroom, so that a crowding swarm does not overflow again at once.
        """
        if self.method == "dense":
            # generous steps: every re-allocation costs a recompilation and a redone chunk
            # (a swarm forming a V from a lattice grew 12 -> 18 -> 24 -> 32 in steps of 1.25x,
            # and grows 12 -> 21 -> 33 in steps of 1.5x)
            need = max(needed or 0, self.capacity + 1)
            return replace(self, capacity=min(n, max(need + 8, int(np.ceil(need * 1.5)))))
        box_min, box_max = self.box_min, self.box_max
        escaped = False
        if lo is not None:
            lo, hi = np.asarray(lo, float), np.asarray(hi, float)
            # how far the swarm went past the old box this chunk (devices outside are clamped
            # into the border cells: exact, but their runs grow). The new box leaves room for
            # four more such chunks or half the span, whichever is more, so that a swarm
            # spreading at a steady pace refits (recompiles, redoes a chunk) a few times in
            # all; and a run overflowed by the clamping does not double the runs (a 10 000-drone
            # V's arms: runs 62 -> 124 -> 248 -> 496 in 2 000 s, each refit taken for a crowd)
            past = max(
                0.0,
                self.box_min[0] - lo[0],
                self.box_min[1] - lo[1],
                hi[0] - self.box_max[0],
                hi[1] - self.box_max[1],
            )
            escaped = past > 0.0
            room = max(4.0 * past, 0.5 * float(max(hi[0] - lo[0], hi[1] - lo[1]))) if escaped else 0
            box_min, box_max = _box(lo, hi, self.cell_size, room)
        need = needed or 0
        run_need = 0
        if seen is not None:  # what the end of the chunk needs (on the refitted grid)
            from .cells_jax import column_counts

            pos, alive, radius = (np.asarray(a) for a in seen)
            _, valid = unit_disk_neighbours(pos, radius, active=alive, adapt=self.adapt or None)
            need = max(need, int(valid.sum(axis=2).max()) if valid.size else 0)
            refit = replace(self, box_min=box_min, box_max=box_max)
            run_need = column_counts(pos, alive, refit)
        capacity, cell_capacity = self.capacity, self.cell_capacity
        if need > self.capacity:
            capacity = min(n, max(need + 8, int(np.ceil(need * 1.5))))
        if run_need > self.cell_capacity:
            cell_capacity = min(n, max(run_need + 4, int(np.ceil(run_need * 1.5))))
        if (capacity, cell_capacity) == (self.capacity, self.cell_capacity) and not escaped:
            cell_capacity = min(n, 2 * self.cell_capacity)  # a run overflowed mid-chunk
        return replace(
            self,
            capacity=capacity,
            cell_capacity=cell_capacity,
            box_min=box_min,
            box_max=box_max,
        )

    def config(self) -> dict[str, Any]:
        out: dict[str, Any] = {"capacity": self.capacity, "method": self.method}
        if self.adapt:
            out["adapt"] = self.adapt
        if self.method == "cells":
            out.update(
                cell_capacity=self.cell_capacity,
                box_min=list(self.box_min),
                box_max=list(self.box_max),
                cell_size=self.cell_size,
            )
        return out


def _box(lo: np.ndarray, hi: np.ndarray, cell: float, extra: float = 0.0) -> tuple[tuple, tuple]:
    margin = 2.0 * cell + extra
    return (
        (float(lo[0] - margin), float(lo[1] - margin)),
        (float(hi[0] + margin), float(hi[1] + margin)),
    )


def initial_plan(
    positions: np.ndarray,
    radius: np.ndarray,
    capacity: int | None,
    method: str | None,
    adapt: int = 0,
) -> tuple[SearchPlan, int]:
    """A JAX plan with headroom from the initial positions; also the initial max degree."""
    b, n, _ = positions.shape
    idx, valid = unit_disk_neighbours(positions, radius, adapt=adapt or None)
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
    lo, hi = positions.reshape(-1, 3).min(axis=0), positions.reshape(-1, 3).max(axis=0)
    box_min, box_max = _box(lo, hi, cell)
    plan = SearchPlan(k, "cells", 1, box_min, box_max, cell, adapt)
    from .cells_jax import column_counts

    occ = column_counts(positions, None, plan)
    return replace(plan, cell_capacity=min(n, max(8, int(np.ceil(occ * 1.5)) + 4))), need
