"""Neighbourhood queries: which neighbours a flocking block sees (MacroSwarm ``FlockLib``).

The logical neighbourhood of aggregate computing (everyone within communication range and
aligned) need not be the one a swarm rule wants: Reynolds' separation looks only at the very
near, a topological flock at the k nearest. A *query* restricts a neighbour field to a subset
of its slots: ``query.select(nbr(x))`` is the same :class:`~macroswarm.core.NbrField` with a
narrower mask, so the block stays vectorised (no lists, no loops over devices).

Paper / ScaFi name → Python: ``OneHopNeighbourhood`` → :class:`OneHopNeighbourhood`,
``OneHopNeighbourhoodWithinRange(radius)`` → :class:`OneHopNeighbourhoodWithinRange`,
``OneHopNeighbourhoodNearestN(n)`` → :class:`OneHopNeighbourhoodNearestN`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core import NbrField, nbr_range


class NeighbourhoodQuery:
    """Base class of the queries: subclasses define :meth:`keep`.

    Slot 0 (the device itself) stays valid in every selected field, as every
    :class:`~macroswarm.core.NbrField` requires; blocks choose with ``include_self`` whether
    their reduction counts it.
    """

    def keep(self, mask: Any) -> Any:
        """The ``(B, N, K)`` slots to keep, given the slots valid in the field (``mask``)."""
        raise NotImplementedError

    def select(self, field: Any) -> Any:
        """``field`` (a neighbour field, or a tuple/list of them sharing one mask) restricted
        to the neighbours this query sees."""
        if isinstance(field, tuple | list):
            if not field:
                return field
            m = self._mask(field[0])
            return type(field)(NbrField(f.data, f.mask & m) for f in field)
        m = self._mask(field)
        return NbrField(field.data, field.mask & m)

    def _mask(self, field: NbrField) -> Any:
        if not isinstance(field, NbrField):
            raise TypeError(
                f"{type(self).__name__}.select needs a neighbour field (e.g. nbr(velocity) or "
                f"nbr_vector()), got {type(field).__name__}"
            )
        k = self.keep(field.mask)
        xp = field.xp
        # slot 0 is always valid
        return xp.concatenate([xp.ones_like(k[:, :, :1]), k[:, :, 1:]], axis=2)

    def __call__(self, field: Any) -> Any:
        """Same as :meth:`select`."""
        return self.select(field)


@dataclass(frozen=True)
class OneHopNeighbourhood(NeighbourhoodQuery):
    """Every aligned neighbour, as the aggregate model sees them (``OneHopNeighbourhood``).

    Example:
        >>> q = OneHopNeighbourhood()
        >>> mean_v = q.select(nbr(v)).mean()
    """

    def keep(self, mask: Any) -> Any:
        return mask


@dataclass(frozen=True)
class OneHopNeighbourhoodWithinRange(NeighbourhoodQuery):
    """The neighbours closer than ``radius`` (``OneHopNeighbourhoodWithinRange``).

    Attributes:
        radius: metres; a neighbour is seen when ``nbr_range() < radius``.

    Example:
        >>> near = OneHopNeighbourhoodWithinRange(30.0)
        >>> v = separation(v, near)
    """

    radius: float

    def keep(self, mask: Any) -> Any:
        return mask & (nbr_range().data < self.radius)


@dataclass(frozen=True)
class OneHopNeighbourhoodNearestN(NeighbourhoodQuery):
    """The ``n`` nearest slots, the device itself counted (``OneHopNeighbourhoodNearestN``).

    As in the reference, the device is part of the ranking (at distance 0, so always first):
    ``n = 4`` sees the device and its 3 nearest neighbours. Ties go to the lower slot (lower
    id). Vectorised: slots are ranked by ``nbr_range`` with a stable sort along the K axis.

    Attributes:
        n: number of slots kept, self included (>= 1).

    Example:
        >>> q = OneHopNeighbourhoodNearestN(7)        # me and my 6 nearest
        >>> v = vicsek(v, q)
    """

    n: int

    def __post_init__(self) -> None:
        if int(self.n) < 1:
            raise ValueError(f"OneHopNeighbourhoodNearestN: n must be >= 1, got {self.n}")

    def keep(self, mask: Any) -> Any:
        d = nbr_range()
        xp = d.xp
        key = xp.where(mask, d.data, np.inf)
        if xp is np:
            order = np.argsort(key, axis=2, kind="stable")
            rank = np.argsort(order, axis=2, kind="stable")
        else:
            order = xp.argsort(key, axis=2, stable=True)
            rank = xp.argsort(order, axis=2, stable=True)
        return mask & (rank < int(self.n))


__all__ = [
    "NeighbourhoodQuery",
    "OneHopNeighbourhood",
    "OneHopNeighbourhoodNearestN",
    "OneHopNeighbourhoodWithinRange",
]
