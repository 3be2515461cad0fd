"""Leader-based blocks (MacroSwarm ``LeaderBasedLib``): follow, reach, orbit a leader.

A leader is a boolean field (true at leaders): predetermined (a sensor), virtual, or elected
(:func:`~macroswarm.lib.S`). Each leader has an area of influence — the devices nearer to it
than to any other leader, along the network — spread with gradient-cast
(:func:`~macroswarm.lib.G`), so every block here is self-stabilising.

Paper / ScaFi name → Python: ``alignWithLeader`` → :func:`align_with_leader`, ``sinkAt`` →
:func:`sink_at`, ``spinAround`` → :func:`spin_around`; the plumbing they share:
:func:`vector_to_leader` (the hop-by-hop vector to the leader), :func:`last_heading` (a
device's last direction of motion) and :func:`leader_heading` (the leader's, the same at every
follower) — the pattern formations use them too.
"""

from __future__ import annotations

from typing import Any

from ..core import (
    Field,
    as_field,
    cross,
    mux,
    nbr,
    nbr_vector,
    norm,
    normalize,
    rep,
    timestamp,
    vec,
)
from ..core.vector import ZERO
from ..lib import Descent, G, G_along, broadcast
from ..lib.distances import DistanceMetric

UP = vec(0.0, 0.0, 1.0)
"""The z axis: ``spin_around`` turns around it."""

NORTH = vec(0.0, 1.0, 0.0)
"""The heading of a leader that has not moved yet (ScaFi's ``Point3D(0, 1, 0)``)."""


def align_with_leader(source: Any, velocity: Any) -> Any:
    """Move as the leader does (MacroSwarm ``alignWithLeader``).

    ``G(source, velocity, identity)``: every device takes the velocity of its nearest leader.

    Args:
        source: boolean field ``(B, N)``, true at leaders.
        velocity: the leaders' velocity field ``(B, N, 3)``, m/s (only its value at leaders
            matters).
    Returns:
        Velocity field ``(B, N, 3)``, m/s: the nearest leader's velocity (a device that no
        leader reaches keeps its own ``velocity``).

    Example:
        >>> leader = mid() == 0
        >>> v = align_with_leader(leader, maintain_trajectory(brownian, 30.0))
    """
    return broadcast(source, velocity)


def vector_to_leader(
    source: Any,
    metric: DistanceMetric | None = None,
    *,
    potential: Any = None,
    velocity: Any = None,
    descent: Descent | None = None,
) -> Field:
    """The vector from the device to its nearest leader, accumulated hop by hop.

    ``G(source, zero, v → v + nbr_vector)``: the sum of the hop vectors along the gradient,
    i.e. ``leader − me`` in metres, without any device knowing absolute positions. Zero at
    leaders and at devices no leader reaches.

    A neighbour's value is as old as its last round, but ``nbr_vector`` is measured now: where
    the devices along the chain move, the sum is off by what each of them moved since its last
    round, and along a chain of h hops all flying the same way that adds up (at the paper's
    20 km/h: 5.5 m a hop a round, hundreds of metres along a long arm). With ``velocity``, each
    neighbour's value is advanced over its age by the neighbour's velocity and by the leader's
    (``v + (velocity_leader − velocity_nbr) · (now − time_nbr)``; the leader's velocity travels
    with the sum, from the leader's own ``velocity``), which is exact while they keep their
    velocities; what is left is what they changed them by in a round. Without the leader's
    term, a moving leader's followers lag behind their slots by its speed times the summed
    ages, about one round a hop (2 m/s, 1 800 m from the leader: 19 m behind).

    Args:
        source: boolean field ``(B, N)``, true at leaders.
        metric: the neighbour distance the gradient is built on (default ``nbr_range``; e.g.
            :func:`~macroswarm.lib.hops`).
        potential: an already computed gradient from ``source`` on ``metric`` (``(B, N)``):
            the hop vectors are then summed along it (``G_along``) instead of a gradient-cast of
            its own — how :func:`~macroswarm.swarm.pattern.formation` shares one potential.
        velocity: ``(B, N, 3)`` m/s, every device's velocity as it moves after its round (e.g.
            the simulator's ``sense("velocity")``, the velocity applied in the last tick); None
            (default, the reference): no correction.
        descent: with ``potential``, the neighbour each device reads along it, already
            chosen (:func:`~macroswarm.lib.descent` of ``potential`` and ``metric``).
    Returns:
        Vector field ``(B, N, 3)``, metres.

    Example:
        >>> to_leader = vector_to_leader(mid() == 0)
        >>> far = norm(to_leader) > 100.0
        >>> along = vector_to_leader(lead, hops, potential=gradient(lead, hops))
        >>> moving = vector_to_leader(lead, hops, velocity=sense("velocity"))
    """
    # acc works slot by slot: it runs on the chosen neighbour's values only (``slotwise``)
    if velocity is None:
        slotwise: tuple = (nbr_vector(),)

        def acc(v: Any, hop: Any) -> Any:
            return v + hop
    else:
        now = timestamp()
        own_vel = as_field(velocity)
        nb_vel, nb_time = nbr((own_vel, now))
        slotwise = (nb_vel, now - nb_time, nbr_vector())

        def acc(v: Any, vel: Any, age: Any, hop: Any) -> Any:
            # (leader − me, the leader's velocity): both advanced to now
            rel, lead_vel = v
            return rel + (lead_vel - vel) * age + hop, lead_vel

    if potential is None and descent is not None:
        raise ValueError(
            "vector_to_leader: a descent is the choice along a given potential; pass "
            "potential= with it (or neither)"
        )
    start = ZERO if velocity is None else (ZERO, own_vel)
    if potential is None:
        out = G(source, start, acc, metric, slotwise=slotwise)
    else:
        out = G_along(potential, start, acc, metric, slotwise=slotwise, descent=descent)
    return out if velocity is None else out[0]


def sink_at(source: Any) -> Field:
    """Head toward the leader (MacroSwarm ``sinkAt``).

    ``normalize(G(source, zero, v → v + nbr_vector))``: the unit vector toward the nearest
    leader along the network (:func:`vector_to_leader`, normalised).

    Args:
        source: boolean field ``(B, N)``, true at leaders.
    Returns:
        Velocity field ``(B, N, 3)``, m/s: unit length at followers, zero at leaders.

    Alone, it makes every follower collapse onto the leader; then devices at (almost) the
    same point give each other zero-length hops, and a pair can keep passing each other a
    stale vector and drift off together (the fast gradient's slow rise). Compose it with
    :func:`~macroswarm.swarm.flocking.separation` to keep devices apart.

    Example:
        >>> v = sink_at(mid() == 0)                         # everyone gathers at device 0
        >>> v = rep(ZERO, lambda v: normalize(sink_at(lead) + separation(v, near)))
    """
    return normalize(vector_to_leader(source))


def spin_around(center: Any) -> Field:
    """Orbit the leader (MacroSwarm ``spinAround``).

    ``sink_at(center) × (0, 0, 1)``: the unit vector perpendicular to the direction of the
    leader, in the xy-plane — counter-clockwise around the leader seen from +z (positive
    angular velocity ``|v| / r``). Moving along the tangent in discrete steps drifts outward;
    add a little :func:`sink_at` to hold the radius (or subtract the block for clockwise).

    Args:
        center: boolean field ``(B, N)``, true at the leader(s).
    Returns:
        Velocity field ``(B, N, 3)``, m/s: unit length at followers, zero at the leader.

    Example:
        >>> lead = mid() == 0
        >>> v = normalize(spin_around(lead) + sink_at(lead) * 0.1)
    """
    return cross(sink_at(center), UP)


def last_heading(velocity: Any, default: Any = None) -> Field:
    """The direction of a device's last non-zero velocity (a ``rep``), ``default`` before.

    Args:
        velocity: velocity field ``(B, N, 3)``, m/s.
        default: unit vector used until the velocity is first non-zero (default
            :data:`NORTH`, ``(0, 1, 0)``).
    Returns:
        Unit vector field ``(B, N, 3)``.

    Example:
        >>> h = last_heading(leader_velocity)    # keeps pointing ahead while the leader pauses
    """
    d = NORTH if default is None else default
    return rep(d, lambda h: mux(norm(velocity) > 1e-9, normalize(velocity), h))


def leader_heading(source: Any, velocity: Any, default: Any = None) -> Field:
    """The leader's direction of motion, the same at every device of its area.

    ``broadcast(source, last_heading(velocity, default))``: the leader's last non-zero heading
    (``default`` until it first moves), spread to every follower. Used to orient shapes by one
    common heading (orienting by each follower's own velocity lets the slots turn with the
    follower, and the shape never forms). A device no leader reaches keeps its own.

    Args:
        source: boolean field ``(B, N)``, true at leaders.
        velocity: the leaders' velocity field ``(B, N, 3)``, m/s.
        default: unit vector used while the leader has not moved (default ``(0, 1, 0)``,
            north).
    Returns:
        Unit vector field ``(B, N, 3)``.

    Example:
        >>> heading = leader_heading(lead, leader_velocity)
        >>> ahead = heading * 10.0     # 10 m ahead of me, in the leader's frame
    """
    return broadcast(source, last_heading(velocity, default))


__all__ = [
    "NORTH",
    "UP",
    "align_with_leader",
    "last_heading",
    "leader_heading",
    "sink_at",
    "spin_around",
    "vector_to_leader",
]
