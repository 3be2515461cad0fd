"""Adaptive range (``Simulation(adaptive_range=m)``): a crowded device lowers its range.

Transmit power control: every device has its own range ``ρ_i <= R`` (``R`` the radio's
``radius``), and two devices are linked iff each is within the other's range,
``d²_ij <= min(ρ_i², ρ_j²)`` — a symmetric relation, as the slots' ``C``/``nbr(parent)``
logic needs (a parent must hear its child). After each tick a device sets its range for the
next one from the degree ``n`` it had:

    ρ_i² ← min(R², ρ_i² · m / max(n, 1))

which, for neighbours spread evenly around it, gives it about ``m`` neighbours at once, and
returns to ``R`` as the crowd thins. Initially (:func:`settled_ranges`) ``ρ_i² = R² · min(1,
m / n₀)`` with ``n₀`` the devices within ``R``, then ``SETTLE`` updates at the first positions.
Where nobody has more than ``m`` devices within ``R`` it is the unit disk, bit for bit; a
crowd keeps about ``m`` neighbours (more where they are not spread evenly, e.g. on a line; the
capacity then grows as for any overflow), so ``K`` and a tick's cost stay bounded where they
would grow with the crowd. The update reads the tick's own degree — no second pass over the
candidates (the search's costliest part) — and every operation is in the same floating-point
order on numpy and JAX, so both backends link the same pairs. Too small an ``m`` can cut a
device off (all its neighbours lowered their range below its distance): a random deployment
stays connected from ``m`` ≈ 10–12 up (tested at 12 and 20).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .cells_numpy import cell_list_neighbours


def initial_ranges(xp: Any, count: Any, r2: Any, m: int) -> Any:
    """``ρ²`` from the number of devices within range: ``r2 · m / count`` where ``count > m``,
    else ``r2`` (``count``, ``r2`` broadcast: ``(B, N)``, ``(B, 1)``)."""
    return xp.where(count > m, (r2 * m) / xp.maximum(count, 1), r2)


SETTLE = 3
"""Updates applied at the initial positions (a peaked crowd needs a few: its core is denser
than the average within ``R``)."""


def settled_ranges(
    positions: np.ndarray,
    radius: float | np.ndarray,
    m: int,
    active: np.ndarray | None = None,
) -> np.ndarray:
    """``(B, N)`` squared ranges for the first tick at ``positions`` ``(B, N, 3)`` (numpy):
    the initial estimate, then :data:`SETTLE` updates (as ticks would do without moving)."""
    r2 = (np.asarray(radius, float) ** 2).reshape(-1, 1)
    _, valid = cell_list_neighbours(positions, radius, active=active)
    rho2 = initial_ranges(np, valid.sum(axis=2) - 1, r2, m)
    for _ in range(SETTLE):
        _, valid = cell_list_neighbours(positions, radius, active=active, ranges=rho2)
        rho2 = next_ranges(np, rho2, valid.sum(axis=2) - 1, r2, m)
    return rho2


def next_ranges(xp: Any, rho2: Any, degree: Any, r2: Any, m: int) -> Any:
    """``ρ²`` for the next tick from this tick's ``rho2`` and ``degree`` ``(B, N)``; ``r2``
    ``(B, 1)`` the radio's squared range."""
    return xp.minimum(r2, (rho2 * m) / xp.maximum(degree, 1))
