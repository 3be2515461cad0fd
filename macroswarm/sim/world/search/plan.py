"""The static parameters of a neighbour search (a JAX program is compiled for one plan).

A :class:`SearchPlan` names the method and its capacities: ``"exact"`` (numpy: the cell list of
:mod:`.cells_numpy`, width grown as needed), ``"dense"`` (JAX, all pairs: :mod:`.dense_jax`) or
``"cells"`` (JAX, a static cell grid: :mod:`.cells_jax`) or ``"verlet"`` (JAX, lists of the
devices within ``radius + skin`` kept over ticks: :mod:`.verlet`). Under JAX the capacities
are fixed and an overflow makes the runner redo the chunk with :meth:`SearchPlan.grown`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .cells_grid import candidate_counts, capacities_for
from .cells_numpy import cell_list_neighbours
from .ranges import settled_ranges

METHODS = ("exact", "dense", "cells", "verlet")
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
        skin: ``"verlet"``: the lists hold the devices within ``radius + skin``, m (the
            cells, ``candidates`` and ``cell_size``, are those of that widened range).
        listed: ``"verlet"``: the list's capacity ``C`` per device.
    """

    capacity: int
    method: str = "dense"
    candidates: tuple[int, ...] = ()
    origin: tuple[float, float] = (0.0, 0.0)
    cell_size: float = 1.0
    adapt: int = 0
    skin: float = 0.0
    listed: int = 0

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
        wide = self.skin if self.method == "verlet" else 0.0  # the lists' extra range
        listed = self.listed
        if seen is not None:  # what the end of the chunk needs
            pos, alive, radius = (np.asarray(a) for a in seen[:3])
            ranges = np.asarray(seen[3]) if len(seen) > 3 and seen[3] is not None else None
            settled = settled_ranges(pos, radius, self.adapt, alive) if self.adapt else None
            _, valid = cell_list_neighbours(pos, radius, active=alive, ranges=settled)
            need = max(need, int(valid.sum(axis=2).max()) if valid.size else 0)
            use = ranges if self.adapt and not wide else None  # lists: the radio's range
            counts = candidate_counts(pos, alive, radius + wide, self, use)
            fit = capacities_for(counts, len(self.candidates), n)
            if wide:
                _, lv = cell_list_neighbours(pos, radius + wide, active=alive)
                longest = int(lv.sum(axis=2).max()) - 1 if lv.size else 0
                if longest > listed:
                    listed = min(n - 1, _room(longest, n))
        capacity, candidates = self.capacity, self.candidates
        if need > self.capacity:
            capacity = min(n, max(need + 8, int(np.ceil(need * 1.5))))
        if fit and any(f > c for f, c in zip(fit, candidates, strict=True)):
            grown = [_room(f, n) if f > c else c for f, c in zip(fit, candidates, strict=True)]
            candidates = tuple(int(c) for c in np.maximum.accumulate(grown))
        if (capacity, candidates, listed) == (self.capacity, self.candidates, self.listed):
            candidates = _roomy(candidates, n)  # a group (or a list) overflowed mid-chunk
            listed = min(n - 1, _room(listed, n)) if wide else listed
        return replace(self, capacity=capacity, candidates=candidates, listed=listed)

    def config(self) -> dict[str, Any]:
        out: dict[str, Any] = {"capacity": self.capacity, "method": self.method}
        if self.adapt:
            out["adapt"] = self.adapt
        if self.method == "verlet":
            out.update(skin=self.skin, listed=self.listed)
        if self.method in ("cells", "verlet"):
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
    step: float | None = None,
) -> tuple[SearchPlan, int]:
    """A JAX plan with headroom from the initial positions; also the initial max degree.

    ``ranges``: with ``adapt``, the devices' settled squared ranges at ``positions``
    (:func:`.ranges.settled_ranges`) if the caller has them (else they are computed here).
    ``step``: the farthest a device moves in a tick, m (top speed × tick), if known: with
    ``method`` None above :data:`DENSE_MAX_N` devices it picks ``"verlet"`` where a list
    lasts (:func:`verlet_skin`), else ``"cells"``.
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
    skin = verlet_skin(float(radius.max()), step)
    if method is None:
        method = "dense" if n <= DENSE_MAX_N else "verlet" if skin else "cells"
    if method not in ("dense", "cells", "verlet"):
        raise ValueError(
            f"the JAX neighbour search method must be 'dense', 'cells' or 'verlet', got {method!r}"
        )
    if method == "dense":
        return SearchPlan(k, adapt=adapt), need
    if method == "verlet" and not skin:
        skin = SKIN * float(radius.max())
    wide = skin if method == "verlet" else 0.0
    cell = float(radius.max()) + wide
    lo = positions.reshape(-1, 3).min(axis=0)
    plan = SearchPlan(k, method, (), (float(lo[0]), float(lo[1])), cell, adapt, wide)
    use = ranges if adapt and not wide else None
    counts = candidate_counts(positions, None, radius + wide, plan, use)
    fit = capacities_for(counts, min(GROUPS, n), n)
    plan = replace(plan, candidates=_roomy(tuple(max(8, f) for f in fit), n))
    if wide:
        _, lv = cell_list_neighbours(positions, radius + wide)
        plan = replace(plan, listed=min(n - 1, _room(int(lv.sum(axis=2).max()) - 1, n)))
    return plan, need


MARGIN = 0.49
"""A ``"verlet"`` list is rebuilt once a device moved more than ``MARGIN · skin`` (``< skin /
2``: a margin for rounding in the widened range's test; :mod:`.verlet`)."""

SKIN = 0.3
"""A list's skin as a fraction of the range (``"verlet"``): its length grows as
``(1 + SKIN)²``, the ticks it lasts as ``SKIN · range / step``."""

LASTS = 3.0
"""``method`` None picks ``"verlet"`` where a list of skin :data:`SKIN` lasts this many ticks."""


def verlet_skin(radius: float, step: float | None) -> float:
    """The skin of a list that lasts :data:`LASTS` ticks of ``step`` m (at least
    ``SKIN · radius``), or 0.0 where even a skin of half the range would not: use the cells."""
    if step is None or not np.isfinite(step) or step < 0:
        return 0.0
    need = LASTS * step / MARGIN
    skin = max(SKIN * radius, need)
    return float(skin) if skin <= 0.5 * radius else 0.0


GROUPS = 4
"""Groups of the ``"cells"`` search (each compiled separately: more groups fit the spread of
the density better, and lengthen the compilation)."""


def _room(c: int, n: int) -> int:
    """A capacity with headroom: at least 1.5× and 4 more, at most ``n``."""
    return min(n, max(c + 4, int(np.ceil(c * 1.5))))


def _roomy(caps: tuple[int, ...], n: int) -> tuple[int, ...]:
    """Every capacity of ``caps`` with headroom (:func:`_room`; ascending stays ascending)."""
    return tuple(_room(c, n) for c in caps)
