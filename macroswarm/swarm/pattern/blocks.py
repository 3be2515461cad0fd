"""The named formation blocks of the paper: ``formShape``, ``line``, ``centeredCircle``,
``vShape`` and ``isCircleFormed``, each a thin layer over :func:`.formation.formation`."""

from __future__ import annotations

from typing import Any

from ...core import ZERO, Field, as_field, norm
from ...lib import C, broadcast_along, gradient
from ...lib.distances import hops
from ..leader import vector_to_leader
from .formation import formation
from .shapes import DEFAULT_ARMS, Circle, Line, Shape, VShape

__all__ = ["centered_circle", "form_shape", "is_circle_formed", "line", "v_shape"]


def form_shape(
    leader: Any,
    leader_velocity: Any,
    shape: Shape,
    confidence: float,
    **options: Any,
) -> Field:
    """The velocity that forms ``shape`` around ``leader`` (MacroSwarm ``formShape``).

    Args:
        leader: boolean field, true at the leader.
        leader_velocity: the leader's velocity ``(B, N, 3)`` m/s.
        shape: the slots (:class:`Line`, :class:`Circle`, :class:`VShape` or any
            :class:`Shape`) — the reference's ``suggestion``.
        confidence: metres; followers closer than this to their slot stop.
        **options: ``allocation``, ``approach``, ``max_speed``, ``gain``, ``old_velocity``,
            ``hold``, ``patience``, ``metric``, ``n_ids`` (see :func:`formation`).
    Returns:
        ``(B, N, 3)`` velocity goal, m/s.

    Example:
        >>> v = form_shape(mid() == 0, ZERO, Circle(50.0), confidence=1.0)
    """
    return formation(leader, shape, confidence, leader_velocity, **options).velocity


def line(
    leader: Any,
    distance: float,
    confidence: float,
    leader_velocity: Any = ZERO,
    *,
    oriented: bool = False,
    **options: Any,
) -> Field:
    """Line formation through the leader (MacroSwarm ``line``), ``o - o - x - o - o``.

    Args:
        leader: boolean field, true at the leader.
        distance: spacing on the line, metres.
        confidence: metres; followers closer than this to their slot stop.
        leader_velocity: the leader's velocity, m/s (the line follows it).
        oriented: turn the line abreast of the leader's heading (default: along x).
        **options: see :func:`formation` (``approach``, ``max_speed``, ``allocation``, ...).
    Returns:
        ``(B, N, 3)`` velocity goal, m/s.

    Example:
        >>> v = line(mid() == 24, distance=20.0, confidence=1.0)
    """
    return form_shape(leader, leader_velocity, Line(distance, oriented), confidence, **options)


def centered_circle(
    leader: Any,
    radius: float,
    confidence: float,
    leader_velocity: Any = ZERO,
    *,
    oriented: bool = False,
    **options: Any,
) -> Field:
    """Circle of followers centred on the leader (MacroSwarm ``centeredCircle``).

    Args:
        leader: boolean field, true at the leader.
        radius: circle radius, metres.
        confidence: metres; followers closer than this to their slot stop.
        leader_velocity: the leader's velocity, m/s (the circle follows it).
        oriented: turn the circle with the leader's heading.
        **options: see :func:`formation`.
    Returns:
        ``(B, N, 3)`` velocity goal, m/s.

    Example:
        >>> v = centered_circle(mid() == 24, radius=60.0, confidence=1.0)
    """
    return form_shape(leader, leader_velocity, Circle(radius, oriented), confidence, **options)


def v_shape(
    leader: Any,
    distance: float,
    opening: float | None,
    confidence: float,
    leader_velocity: Any = ZERO,
    *,
    sweep: float | None = None,
    arms: str = DEFAULT_ARMS,
    old_velocity: Any = None,
    **options: Any,
) -> Field:
    """V formation with the leader at the tip (MacroSwarm ``vShape``).

    The V opens backwards from the leader's heading (its last non-zero velocity; north while it
    has not moved), its arms ``opening`` radians apart. The reference orients it by an
    ``oldVelocity`` argument instead (its second parameter); pass ``old_velocity=`` for that
    behaviour — with each device's own previous velocity, as in the paper's listing, the V never
    forms (measured: mean slot error 720 m).

    Args:
        leader: boolean field, true at the leader.
        distance: spacing along each arm, metres.
        opening: the angle between the two arms, radians in ``[0, π]``; None when ``sweep``
            is given.
        confidence: metres; followers closer than this to their slot stop.
        leader_velocity: the leader's velocity, m/s (the V follows and turns with it).
        sweep: the reference's parameter instead (ScaFi ``radius``, the paper's "30°, 60°,
            120°" V angle), radians: each arm lies ``sweep / 2`` behind the line perpendicular
            to the heading, the arms ``π − sweep`` apart (see :meth:`VShape.from_sweep`).
        arms: ``"halves"`` (default, the reference: the first half of the ranks on one arm)
            or ``"alternating"`` (even ranks on one arm, odd on the other); see
            :class:`VShape`.
        old_velocity: orient by this per-device vector instead (reference behaviour).
        **options: see :func:`formation`.
    Returns:
        ``(B, N, 3)`` velocity goal, m/s.

    Example:
        >>> v = v_shape(mid() == 24, distance=30.0, opening=np.pi / 2, confidence=1.0)
        >>> paper_30 = v_shape(mid() == 24, 30.0, None, 1.0, sweep=np.radians(30))  # 150° V
    """
    if (opening is None) == (sweep is None):
        raise ValueError(
            "v_shape: give exactly one of opening (the angle between the arms) and sweep (the "
            f"reference's V parameter, arms pi - sweep apart); got opening={opening}, "
            f"sweep={sweep}"
        )
    shape = (
        VShape(distance, opening, arms)
        if sweep is None
        else VShape.from_sweep(distance, sweep, arms)
    )
    return form_shape(
        leader, leader_velocity, shape, confidence, old_velocity=old_velocity, **options
    )


def is_circle_formed(source: Any, target_distance: float, confidence: float) -> Field:
    """True when every follower is ``target_distance ± confidence`` from the leader
    (MacroSwarm ``isCircleFormed``), known at every device of the leader's area.

    Distances are the hop-vector estimate of ``|leader − me|`` (Euclidean), along a hop-count
    potential (see :func:`formation`'s ``metric``); the reference uses the distance
    gradient's path length, which equals it when every follower is one hop away. False while
    the leader has no follower.

    Args:
        source: boolean field, true at the leader.
        target_distance: the circle's radius, metres.
        confidence: tolerance, metres.
    Returns:
        ``(B, N)`` bool.

    Example:
        >>> done = is_circle_formed(mid() == 24, 60.0, 5.0)
    """
    src = as_field(source)
    potential = gradient(src, hops)
    d = norm(vector_to_leader(src, hops, potential=potential))
    ok = src | ((d > target_distance - confidence) & (d < target_distance + confidence))
    all_ok = C(potential, "and", ok)
    any_follower = C(potential, "or", ~src)
    return broadcast_along(potential, all_ok & any_follower, hops)
