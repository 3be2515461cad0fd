"""Shapes: where each follower's slot is, in the leader's frame (the reference's ``suggestion``).

A shape is any function ``(rank, n, heading, xp) -> offsets``; :class:`Line`, :class:`Circle`
and :class:`VShape` are the ones of the paper (ScaFi ``line``, ``centeredCircle``, ``vShape``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from ..leader import NORTH

__all__ = ["ANCHORS", "ARMS", "DEFAULT_ARMS", "NORTH", "Circle", "Line", "Shape", "VShape"]

ARMS = ("alternating", "halves")
"""How :class:`VShape` puts the followers on its two arms (see there)."""

DEFAULT_ARMS = "halves"
"""The default of :class:`VShape`'s ``arms``: the one measured to re-form faster after
failures (``bench/bench_vshape_reform.py``)."""


class Shape(Protocol):
    """Slots of a formation, in the leader's frame.

    ``shape(rank, n, heading, xp) -> offsets``: the offset from the leader (metres, ``(..., 3)``)
    of the slot with the given rank (``0 .. n-1``) when the formation has ``n`` followers and the
    leader heads along ``heading`` (a unit vector ``(..., 3)``). All arguments broadcast.

    A shape may say how its ranks lie along it with a ``rank_order`` attribute (read by the
    scalable allocation's ``keep_order``, :class:`~.ranking.TreeRanked`): ``"chain"`` (the
    default when absent: consecutive ranks are neighbouring slots, as around a circle),
    ``"halves"`` (two such chains from the leader: the first ``ceil(n/2)`` ranks and the
    rest) or anything else (no order to keep: ``TreeRanked(keep_order=True)`` refuses such a
    shape, naming the fix, e.g. ``arms='halves'`` for a V).
    """

    def __call__(self, rank: Any, n: Any, heading: Any, xp: Any) -> Any: ...


def _rotate_to(offsets: Any, heading: Any, xp: Any) -> Any:
    """Rotate offsets given for a leader heading north ``(0, 1, 0)`` to ``heading``."""
    c, s = heading[..., 1], -heading[..., 0]  # cos/sin of (angle(heading) - pi/2)
    x, y = offsets[..., 0], offsets[..., 1]
    nx, ny = c * x - s * y, s * x + c * y
    return xp.stack([nx, ny, offsets[..., 2] + xp.zeros_like(nx)], axis=-1)


def _halves(rank: Any, n: Any, xp: Any) -> tuple[Any, Any]:
    """(first side?, index on that side): the first ``ceil(n/2)`` ranks are the first side."""
    half = (n + 1) // 2
    first = rank < half
    return first, xp.where(first, rank, rank - half)


def _alternate(rank: Any, xp: Any) -> tuple[Any, Any]:
    """(first side?, index on that side): even ranks on the first side, odd on the other."""
    return rank % 2 == 0, rank // 2


@dataclass(frozen=True)
class Line:
    """Slots of a line through the leader (ScaFi ``line``): ``o -- o -- x -- o -- o``.

    Followers in rank order fill the left half at ``(-(i+1)·distance, 0)`` and the right half at
    ``(+(i+1)·distance, 0)``. With ``oriented`` the line is turned with the leader's heading
    (perpendicular to it, abreast); otherwise it lies along the x axis, as in the reference.

    Args:
        distance: spacing between neighbours on the line, metres.
        oriented: turn the line with the leader's heading.

    Example:
        >>> offsets = Line(20.0)(np.arange(4), 4, NORTH, np)   # (4, 3): x = -20, -40, 20, 40
        >>> v = form_shape(mid() == 0, ZERO, Line(20.0), confidence=1.0)
    """

    distance: float
    oriented: bool = False
    rank_order: ClassVar[str] = "halves"  # two chains from the leader (see Shape)

    def __call__(self, rank: Any, n: Any, heading: Any, xp: Any) -> Any:
        left, i = _halves(rank, n, xp)
        x = xp.where(left, -(i + 1.0), i + 1.0) * self.distance
        zero = xp.zeros_like(x)
        off = xp.stack([x, zero, zero], axis=-1)
        return _rotate_to(off, heading, xp) if self.oriented else off


ANCHORS = ("centre", "rim")
"""Where :class:`Circle` puts its leader (see there)."""


@dataclass(frozen=True)
class Circle:
    """Slots on a circle around (ScaFi ``centeredCircle``) or through the leader.

    ``anchor`` says where the leader is:

    * ``"centre"`` (default, the reference): follower of rank ``i`` of ``n`` sits at angle
      ``2π·i/n`` clockwise from north, ``(sin·radius, cos·radius)``.
    * ``"rim"``: the leader is on the circle, at its north point, and the circle lies south of
      it (behind it, when ``oriented``); leader and followers share the circle evenly, follower
      ``i`` at angle ``2π·(i+1)/(n+1)`` around the centre ``(0, −radius)``. A formed ring is
      then a chain of neighbours through the leader, so it stays in the leader's reach however
      wide it is; a centred circle wider than the communication range is cut off from its
      leader once formed (its followers can only dead-reckon, and do not hear of failures).

    Args:
        radius: circle radius, metres (finite, ``>= 0``).
        oriented: turn the circle with the leader's heading (rank 0 ahead of the leader for
            ``"centre"``; the ring trailing the leader for ``"rim"``).
        anchor: ``"centre"`` or ``"rim"``.

    Example:
        >>> offsets = Circle(50.0)(np.arange(4), 4, NORTH, np)  # N, E, S, W of the leader
        >>> ring = Circle(50.0, anchor="rim")(np.arange(3), 3, NORTH, np)  # E, S, W of (0, -50)
        >>> v = form_shape(mid() == 0, ZERO, Circle(50.0), confidence=1.0)
    """

    radius: float
    oriented: bool = False
    anchor: str = "centre"
    rank_order: ClassVar[str] = "chain"  # consecutive ranks are neighbours (see Shape)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and self.radius >= 0.0):
            raise ValueError(f"Circle: radius must be a finite distance >= 0 m, got {self.radius}")
        if self.anchor not in ANCHORS:
            raise ValueError(f"Circle: anchor must be one of {ANCHORS}, got {self.anchor!r}")

    def __call__(self, rank: Any, n: Any, heading: Any, xp: Any) -> Any:
        if self.anchor == "rim":
            a = 2.0 * np.pi * (rank + 1.0) / (xp.maximum(n, 0) + 1.0)
            y = xp.cos(a) * self.radius - self.radius
        else:
            a = 2.0 * np.pi * rank / xp.maximum(n, 1)
            y = xp.cos(a) * self.radius
        off = xp.stack([xp.sin(a) * self.radius, y, xp.zeros_like(a)], axis=-1)
        return _rotate_to(off, heading, xp) if self.oriented else off


@dataclass(frozen=True)
class VShape:
    """Slots of a V with the leader at the tip, opening backwards (ScaFi ``vShape``).

    The two arms leave the leader behind it, ``opening`` radians apart: one along the leader's
    backward direction turned counter-clockwise by ``opening / 2``, the other turned clockwise
    by ``opening / 2`` (for a leader heading north and ``opening = π/2``: south-east and
    south-west). The ``i``-th slot of an arm (``i = 0, 1, ...``) is ``(i + 1)·distance`` from
    the leader.

    ``arms`` says which follower goes on which arm:

    * ``"halves"`` (default, the reference): the first ``ceil(n / 2)`` ranks on the first arm,
      the rest on the other. When followers fail, the survivors above them on an arm move
      inward by one slot per failed rank below; only the ranks at the middle cross over (the
      tip of the first arm goes to the front of the other).
    * ``"alternating"``: even ranks on the first arm, odd ranks on the other, so slot ``i`` of
      both arms goes to ranks ``2i`` and ``2i + 1``. Every failed rank below a follower flips
      its parity: after a failure about half of the survivors cross to the same depth on the
      other arm.

    Measured after 30 % failures at the paper's scale (``bench/bench_vshape_reform.py``; 7×7
    and 9×9 lattices, id-based allocation), ``"halves"`` re-forms faster and moves the
    survivors less (see ``docs/blocks.md``), hence the default.

    **The paper's angle.** The reference's parameter (ScaFi ``vShape``'s ``radius``, the
    paper's "V-shapes of 30°, 60° and 120°") is not the angle between the arms: it is the
    *sweep* ``r`` — each arm lies ``r/2`` behind the line through the leader perpendicular to
    its heading, so the arms are ``π − r`` apart (``r = 30°``: arms 150° apart, the widest V;
    ``r = 120°``: 60° apart). ``VShape.from_sweep(distance, r)`` builds that V.

    Args:
        distance: spacing along each arm, metres.
        opening: the angle between the two arms, radians, in ``[0, π]``.
        arms: ``"alternating"`` or ``"halves"`` (see above).

    Example:
        >>> offsets = VShape(30.0, np.pi / 2)(np.arange(2), 2, NORTH, np)  # behind, SE and SW
        >>> paper_120 = VShape.from_sweep(30.0, np.radians(120))           # arms 60° apart
        >>> v = form_shape(mid() == 0, ZERO, VShape(30.0, np.pi / 3), confidence=1.0)
    """

    distance: float
    opening: float
    arms: str = DEFAULT_ARMS

    def __post_init__(self) -> None:
        if not 0.0 <= self.opening <= math.pi:
            raise ValueError(
                f"VShape: opening is the angle between the arms, radians in [0, pi]; got "
                f"{self.opening} (for the paper's angle use VShape.from_sweep(distance, r))"
            )
        if self.arms not in ARMS:
            raise ValueError(f"VShape: arms must be one of {ARMS}, got {self.arms!r}")

    @classmethod
    def from_sweep(cls, distance: float, sweep: float, arms: str = DEFAULT_ARMS) -> VShape:
        """The V of the reference's parameter (the paper's V angle, ScaFi ``radius``).

        Args:
            distance: spacing along each arm, metres.
            sweep: radians in ``[0, π]``; each arm lies ``sweep / 2`` behind the line
                perpendicular to the leader's heading, so the arms are ``π − sweep`` apart.
            arms: ``"alternating"`` or ``"halves"``.
        Returns:
            ``VShape(distance, π − sweep, arms)``.
        """
        if not 0.0 <= sweep <= math.pi:
            raise ValueError(f"VShape.from_sweep: sweep must be in [0, pi] radians, got {sweep}")
        return cls(distance, math.pi - sweep, arms)

    @property
    def rank_order(self) -> str:
        """How the ranks lie along the V (see :class:`Shape`): ``"halves"`` (each arm a chain
        from the leader) or ``"alternating"`` (consecutive ranks on opposite arms)."""
        return "halves" if self.arms == "halves" else "alternating"

    @property
    def sweep(self) -> float:
        """The reference's parameter of this V, ``π − opening`` (radians)."""
        return math.pi - self.opening

    def __call__(self, rank: Any, n: Any, heading: Any, xp: Any) -> Any:
        first, i = _alternate(rank, xp) if self.arms == "alternating" else _halves(rank, n, xp)
        half = self.opening / 2.0
        # arm directions for a leader heading north: south turned by +-opening/2
        fx, fy = math.sin(half), -math.cos(half)
        sx, sy = -math.sin(half), -math.cos(half)
        k = (i + 1.0) * self.distance
        x = k * xp.where(first, fx, sx)
        y = k * xp.where(first, fy, sy)
        off = xp.stack([x, y, xp.zeros_like(x)], axis=-1)
        return _rotate_to(off, heading, xp)
