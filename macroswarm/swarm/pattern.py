"""Pattern formation (MacroSwarm ``PatternFormationLib``, built on ``formShape``).

A leader collects who its followers are (and, for the distance-based allocation, where they are)
with ``C``, assigns each one a *slot* — an offset from the leader — and sends the assignment
back with ``G``. Every follower moves toward ``leader position + offset``, knowing where the
leader is from the hop-by-hop sum of neighbour vectors along the gradient. The shapes are
self-stabilising and self-healing: remove followers and the survivors re-form the shape.

Paper / ScaFi name → Python:

============================  ==========================================================
``formShape``                 :func:`form_shape` (velocity) / :func:`formation` (all state)
``line``                      :func:`line` (slots: :class:`Line`)
``centeredCircle``            :func:`centered_circle` (slots: :class:`Circle`)
``vShape``                    :func:`v_shape` (slots: :class:`VShape`)
``isCircleFormed``            :func:`is_circle_formed`
id-based / distance-based     :func:`id_based`, :func:`distance_based` (allocation)
============================  ==========================================================

Where this differs from the reference, measured on the reference (ScaFi simulator, 7×7
lattice, 150 m step, leader in the centre; see ``docs/blocks.md``):

* **Orientation by the leader.** The reference ``vShape`` orients the V by the ``oldVelocity``
  each device passes in — in the paper's listing, its *own* previous velocity — so slots rotate
  with every follower and the V never forms (mean slot error 720 m). Here every slot is computed
  in the frame of the *leader's* heading (its last non-zero velocity, broadcast), so all
  followers agree. Pass ``old_velocity=`` to :func:`v_shape` to get the reference behaviour.
* **Fresh positions and a proportional approach.** The reference leader computes every
  follower's *displacement* from the relative positions it collected (several rounds old by the
  time they arrive) and sends it back (older still); followers then move at a constant unit
  speed. At the paper's 20 km/h (5.5 m/s) followers overshoot, and the network splits (mean
  error 1013 m). Here the leader sends only the *assignment* (follower → slot offset); each
  follower adds its own leader-relative vector, recomputed every round with ``G_along``, and
  approaches with a speed proportional to the remaining distance (a P-controller,
  ``min(max_speed, gain·|d|)``) plus the leader's broadcast velocity (feed-forward), so a moving
  leader keeps its shape. ``approach="unit"`` restores the reference rule (unit direction times
  ``max_speed``, no feed-forward).

A follower stops once its *own estimate* of its displacement is within ``confidence``, so the
paper's error metric (drones farther than ε from their slot) should use ε ≥ 2 × confidence.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

from ..core import (
    ZERO,
    Field,
    NbrField,
    delta_time,
    mid,
    mux,
    nbr_vector,
    norm,
    normalize,
    rep,
    timestamp,
    vec,
)
from ..lib import C, G_along, IdMap, broadcast_along, gradient, hops

__all__ = [
    "Circle",
    "FormationState",
    "Line",
    "Shape",
    "VShape",
    "centered_circle",
    "distance_based",
    "form_shape",
    "formation",
    "hops",
    "id_based",
    "is_circle_formed",
    "line",
    "v_shape",
]

NORTH = vec(0.0, 1.0, 0.0)
"""The heading of a leader that has not moved yet (ScaFi's ``Point3D(0, 1, 0)``)."""


# -- shapes ------------------------------------------------------------------------------------


class Shape(Protocol):
    """Slots of a formation, in the leader's frame.

    ``shape(rank, n, heading, xp) -> offsets``: the offset from the leader (metres, ``(..., 3)``)
    of the slot with the given rank (``0 .. n-1``) when the formation has ``n`` followers and the
    leader heads along ``heading`` (a unit vector ``(..., 3)``). All arguments broadcast.
    """

    def __call__(self, rank: Any, n: Any, heading: Any, xp: Any) -> Any: ...


def _rotate_to(offsets: Any, heading: Any, xp: Any) -> Any:
    """Rotate offsets given for a leader heading north ``(0, 1, 0)`` to ``heading``."""
    c, s = heading[..., 1], -heading[..., 0]  # cos/sin of (angle(heading) - pi/2)
    x, y = offsets[..., 0], offsets[..., 1]
    return xp.stack([c * x - s * y, s * x + c * y, offsets[..., 2]], axis=-1)


def _halves(rank: Any, n: Any, xp: Any) -> tuple[Any, Any]:
    """(left?, index within the half): the first ``ceil(n/2)`` ranks are the left half."""
    half = (n + 1) // 2
    left = rank < half
    return left, xp.where(left, rank, rank - half)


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

    def __call__(self, rank: Any, n: Any, heading: Any, xp: Any) -> Any:
        left, i = _halves(rank, n, xp)
        x = xp.where(left, -(i + 1.0), i + 1.0) * self.distance
        zero = xp.zeros_like(x)
        off = xp.stack([x, zero, zero], axis=-1)
        return _rotate_to(off, heading, xp) if self.oriented else off


@dataclass(frozen=True)
class Circle:
    """Slots on a circle centred on the leader (ScaFi ``centeredCircle``).

    Follower of rank ``i`` of ``n`` sits at angle ``2π·i/n`` (clockwise from north):
    ``(sin·radius, cos·radius)``.

    Args:
        radius: circle radius, metres.
        oriented: turn the circle with the leader's heading (rank 0 ahead of the leader).

    Example:
        >>> offsets = Circle(50.0)(np.arange(4), 4, NORTH, np)  # N, E, S, W of the leader
        >>> v = form_shape(mid() == 0, ZERO, Circle(50.0), confidence=1.0)
    """

    radius: float
    oriented: bool = False

    def __call__(self, rank: Any, n: Any, heading: Any, xp: Any) -> Any:
        a = 2.0 * np.pi * rank / xp.maximum(n, 1)
        off = xp.stack(
            [xp.sin(a) * self.radius, xp.cos(a) * self.radius, xp.zeros_like(a)], axis=-1
        )
        return _rotate_to(off, heading, xp) if self.oriented else off


@dataclass(frozen=True)
class VShape:
    """Slots of a V with the leader at the tip, opening backwards (ScaFi ``vShape``).

    With ``amount = (2π − angle) / 2``, the left arm runs along ``-(heading rotated by
    amount − π/2)`` and the right arm along ``heading rotated by −amount − π/2``: both point
    behind the leader, ``angle`` apart. The first half of the followers (in rank order) sits on
    the left arm at ``(i+1)·distance``, the rest on the right arm.

    Args:
        distance: spacing along each arm, metres.
        angle: opening of the V, radians (the reference calls it ``radius``).

    Example:
        >>> offsets = VShape(30.0, np.pi / 2)(np.arange(2), 2, NORTH, np)  # behind, SE and SW
        >>> v = form_shape(mid() == 0, ZERO, VShape(30.0, np.pi / 2), confidence=1.0)
    """

    distance: float
    angle: float

    def __call__(self, rank: Any, n: Any, heading: Any, xp: Any) -> Any:
        left, i = _halves(rank, n, xp)
        amount = (2.0 * np.pi - self.angle) / 2.0
        # arm directions for a leader heading north, then turned to the real heading
        la, ra = amount - np.pi / 2.0, -amount - np.pi / 2.0
        lx, ly = -np.sin(la), np.cos(la)  # north rotated by la
        rx, ry = -np.sin(ra), np.cos(ra)
        k = (i + 1.0) * self.distance
        x = xp.where(left, -k * lx, k * rx)
        y = xp.where(left, -k * ly, k * ry)
        off = xp.stack([x, y, xp.zeros_like(x)], axis=-1)
        return _rotate_to(off, heading, xp)


# -- allocation strategies ---------------------------------------------------------------------


def id_based(present: Any, positions: Any, slots: Any, xp: Any) -> Any:
    """Allocate slots by id order, as the reference does: the follower with the i-th smallest
    id takes rank i.

    Args:
        present: ``(B, N, M)`` bool, the followers (by id) known to each device.
        positions: ignored (may be None).
        slots: ignored (may be None).
        xp: array namespace.
    Returns:
        ``(B, N, M)`` int: the rank of each follower id, −1 where absent.

    Example:
        >>> id_based(np.array([[[True, False, True]]]), None, None, np)   # [[[0, -1, 1]]]
        >>> v = v_shape(mid() == 0, 30.0, np.pi / 2, 1.0, allocation=id_based)
    """
    rank = xp.cumsum(present.astype(np.int64), axis=-1) - 1
    return xp.where(present, rank, -1)


id_based.needs_positions = False  # type: ignore[attr-defined]


def distance_based(present: Any, positions: Any, slots: Any, xp: Any) -> Any:
    """Nearest-first greedy allocation: followers, nearest to the leader first, each take the
    nearest free slot.

    Once the shape is formed it is a fixed point (every follower's nearest free slot is its
    own). :func:`formation` re-allocates only when the membership changes, from the positions
    of that moment. Cost O(M²) per device per round (M = number of ids): for small swarms.

    Args:
        present: ``(B, N, M)`` bool, the followers by id.
        positions: ``(B, N, M, 3)`` each follower's position relative to the leader, metres.
        slots: ``(B, N, M, 3)`` the slot offsets of ranks ``0..M-1`` (valid below the count).
        xp: array namespace.
    Returns:
        ``(B, N, M)`` int: the rank (slot) of each follower id, −1 where absent.

    Example:
        >>> v = v_shape(mid() == 0, 30.0, np.pi / 2, 1.0, allocation=distance_based)
        >>> st = formation(mid() == 0, Circle(50.0), 1.0, allocation=distance_based)
    """
    m = present.shape[-1]
    n = present.sum(axis=-1)  # (B, N)
    ids = xp.arange(m)
    dist = xp.where(present, xp.sqrt((positions * positions).sum(axis=-1)), np.inf)
    order = xp.argsort(dist, axis=-1)  # nearest first; absent ids (inf) last
    free = ids < n[..., None]  # (B, N, M) slots still to give
    rank = xp.full(present.shape, -1, dtype=np.int64)

    def turn(j: Any, carry: tuple[Any, Any]) -> tuple[Any, Any]:
        rank, free = carry
        f = order[..., j]  # (B, N) the follower whose turn it is
        active = j < n
        p = xp.take_along_axis(positions, f[..., None, None], axis=2)[:, :, 0]  # (B, N, 3)
        d = slots - p[:, :, None, :]
        d = xp.where(free, (d * d).sum(axis=-1), np.inf)
        s = xp.argmin(d, axis=-1)  # (B, N)
        rank = xp.where((ids == f[..., None]) & active[..., None], s[..., None], rank)
        free = free & ~((ids == s[..., None]) & active[..., None])
        return rank, free

    if xp is np:
        carry = (rank, free)
        for j in range(m):
            carry = turn(j, carry)
        return carry[0]
    import jax

    return jax.lax.fori_loop(0, m, turn, (rank, free))[0]


distance_based.needs_positions = True  # type: ignore[attr-defined]

Allocation = Callable[[Any, Any, Any, Any], Any]


# -- formShape ---------------------------------------------------------------------------------


class FormationState(NamedTuple):
    """Everything :func:`formation` computes, per device.

    Attributes:
        velocity: ``(B, N, 3)`` m/s, the velocity goal (the leader's is ``leader_velocity``).
        offset: ``(B, N, 3)`` metres, my slot's offset from the leader (zero at the leader).
        relative: ``(B, N, 3)`` metres, my estimate of ``leader − me`` (hop vectors along the
            gradient).
        direction: ``(B, N, 3)`` metres, ``offset + relative``: what is left to my slot.
        rank: ``(B, N)`` int, my slot's rank; −1 at the leader and at devices not (yet) in the
            formation.
        size: ``(B, N)`` int, the number of followers of my leader.
        leader_id: ``(B, N)`` int, the id of my leader.
        heading: ``(B, N, 3)`` the leader's heading the slots are oriented by.
        in_formation: ``(B, N)`` bool, followers that know their slot.
        lost: ``(B, N)`` bool, followers cut off from the leader (dead-reckoning).
    """

    velocity: Field
    offset: Field
    relative: Field
    direction: Field
    rank: Field
    size: Field
    leader_id: Field
    heading: Field
    in_formation: Field
    lost: Field


def _as_field(value: Any, like: Field) -> Field:
    if isinstance(value, Field):
        return value
    xp = like.xp
    a = xp.asarray(value, dtype=float)
    return Field(xp.broadcast_to(a, like.data.shape[:2] + a.shape))


def _held(present: Field, values: Field | None, hold: float) -> tuple[Field, Field | None]:
    """Keep ids (and their last values) for ``hold`` seconds after they were last collected.

    As devices move, the collection tree changes and a subtree can be missing from the
    leader's map for a few rounds; without this, every rank above a missing id would shift.
    """
    xp = present.xp
    dt = delta_time()
    if values is None:
        age = rep(
            xp.full(present.value_shape, np.inf),
            lambda a: Field(xp.where(present.data, 0.0, a.data + dt.data[..., None])),
        )
        return Field(age.data <= hold), None

    def step(state: tuple[Field, Field]) -> tuple[Field, Field]:
        a, v = state
        p = present.data
        return (
            Field(xp.where(p, 0.0, a.data + dt.data[..., None])),
            Field(xp.where(p[..., None], values.data, v.data)),
        )

    age, vals = rep((xp.full(present.value_shape, np.inf), values), step)
    return Field(age.data <= hold), vals


def formation(
    leader: Any,
    shape: Shape,
    confidence: float,
    leader_velocity: Any = ZERO,
    *,
    allocation: Allocation = id_based,
    approach: str = "proportional",
    max_speed: float = 1.0,
    gain: float = 0.5,
    old_velocity: Any = None,
    hold: float = 5.0,
    patience: float | None = 5.0,
    metric: Callable[[], NbrField] | None = hops,
    n_ids: int | None = None,
) -> FormationState:
    """Form ``shape`` around ``leader`` (MacroSwarm ``formShape``), returning all the state.

    Steps: ``potential = gradient(leader)``; every device computes ``leader − me`` as the sum
    of hop vectors along the potential (``G_along``, every round); ``C`` collects the follower
    ids (and, for ``distance_based``, their relative positions) at the leader, which allocates
    slot ranks and sends the map back (``broadcast_along``); each follower takes its slot offset
    ``shape(rank, n, heading)`` and moves by ``direction = offset + (leader − me)``.

    Args:
        leader: boolean field, true at the leader(s); with several leaders each device follows
            its nearest one (each leader forms its own shape).
        shape: the slots, e.g. ``VShape(30, np.pi / 2)`` (see :class:`Shape`).
        confidence: metres; a follower whose remaining displacement is shorter stops.
        leader_velocity: the leader's own velocity goal ``(B, N, 3)`` m/s (only the leader's
            value is used); it also gives the heading shapes are oriented by.
        allocation: :func:`id_based` (reference) or :func:`distance_based`.
        approach: ``"proportional"`` — speed ``min(max_speed, gain·|direction|)`` plus the
            leader's velocity (feed-forward) — or ``"unit"``, the reference rule:
            ``normalize(direction)·max_speed`` and no feed-forward.
        max_speed: m/s, the followers' top approach speed (the reference moves at 1).
        gain: 1/s, the proportional gain (``gain·dt ≤ 1`` avoids overshooting).
        old_velocity: if given, each device orients the slots by its own ``old_velocity``
            instead of the leader's heading (the reference ``vShape``; the V does not form).
        hold: seconds the leader keeps a follower after it last reached it through ``C``
            (the collection tree changes as devices move; 0 keeps only what arrived this
            round). A failed follower leaves the shape ``hold`` seconds after its last message
            expires.
        patience: seconds without fresher news from the leader (its timestamp, broadcast)
            after which a follower considers itself cut off and dead-reckons toward its slot
            (the last leader-relative vector, moved by the leader's last velocity and by its
            own output) until it hears the leader again; None disables it (and ``"unit"``
            never uses it, as the reference). Assumes the platform moves the device as told
            (keep ``max_speed`` within the platform's).
        metric: the neighbour distance the potential (and the trees of ``C`` and ``G``) is
            built on: :func:`hops` (default) or ``None`` for ``nbr_range``, the reference.
            Followers crowd at their slots, and two devices a few decimetres apart then prop
            each other's distance up when the real one grows: a metric gradient rises by
            centimetres per round (count to infinity), the broadcast loops, and followers
            lose the leader for minutes; a hop count rises a hop per round, and the fewest
            hops is also the freshest path.
        n_ids: number of possible device ids M (ids are ``0..M-1``; default: N).
    Returns:
        A :class:`FormationState`; ``.velocity`` is what :func:`form_shape` returns.

    Example:
        >>> st = formation(mid() == 24, VShape(30.0, np.pi / 2), confidence=1.0)
        >>> velocity, slot_offset = st.velocity, st.offset
    """
    if approach not in ("proportional", "unit"):
        raise ValueError(f"approach must be 'proportional' or 'unit', got {approach!r}")
    if not confidence >= 0:
        raise ValueError(f"confidence must be >= 0 metres, got {confidence}")
    me = mid()
    xp = me.xp
    m = me.data.shape[1] if n_ids is None else int(n_ids)
    lead = (
        leader
        if isinstance(leader, Field)
        else Field(xp.broadcast_to(xp.asarray(leader), me.data.shape))
    )
    lv = _as_field(leader_velocity, me)

    potential = gradient(lead, metric)
    relative = G_along(potential, ZERO, lambda v: v + nbr_vector(), metric)  # leader − me

    # the leader's heading: its last non-zero velocity, north before it moves
    speed = norm(lv)
    own_heading = rep(NORTH, lambda h: mux(speed > 1e-9, normalize(lv), h))

    ids = xp.arange(m)
    onehot = me.map(lambda a: a[..., None] == ids)
    mine = onehot & ~lead.map(lambda a: a[..., None])  # followers only
    needs_pos = getattr(allocation, "needs_positions", True)
    if needs_pos:
        pos_local = (-relative).map(lambda a: xp.broadcast_to(a[:, :, None], a.shape[:2] + (m, 3)))
        members = C(potential, "union", IdMap(mine, pos_local))
        present, positions = _held(members.present, members.values, hold)
        n_here = present.map(lambda a: a.sum(axis=-1))
        all_slots = shape(ids, n_here.data[..., None], own_heading.data[:, :, None, :], xp)
        fresh = Field(allocation(present.data, positions.data, all_slots, xp))

        def keep(state: tuple[Field, Field]) -> tuple[Field, Field]:
            # re-allocate only when the membership changes: allocating from positions every
            # round makes the slots chatter as the followers move (measured: a few followers
            # swap slots for good)
            was, ranks_prev = state
            same = Field((was.data == present.data).all(axis=-1))
            return present, mux(same, ranks_prev, fresh)

        _, ranks = rep((present, fresh), keep)
    else:
        # the allocation needs only who the followers are: send the (boolean) membership in
        # place of the ranks and let every device rank it (the leader's ranks, 8x less to send)
        ranks, _ = _held(C(potential, "or", mine), None, hold)
    # one broadcast for everything the leader tells its followers
    # (the leader's clock tells a follower whether what it hears is news: a device with no
    # neighbour "hears" its own values, so it sends -inf)
    clock = mux(lead, timestamp(), -np.inf)
    leader_id, heading, follow_v, ranks, leader_time = broadcast_along(
        potential, (me, own_heading, lv, ranks, clock), metric
    )
    if not needs_pos:
        ranks = Field(allocation(ranks.data, None, None, xp))
    if old_velocity is not None:
        ov = _as_field(old_velocity, me)
        heading = mux(norm(ov) > 0.0, normalize(ov), NORTH)

    my_rank = Field(xp.take_along_axis(ranks.data, me.data[..., None], axis=2)[..., 0])
    size = ranks.map(lambda a: (a >= 0).sum(axis=-1))
    is_leader = lead & (potential == 0.0)
    in_formation = (my_rank >= 0) & (potential < np.inf) & ~is_leader
    offset = Field(shape(my_rank.data, size.data, heading.data, xp))
    offset = mux(in_formation, offset, ZERO)

    def approach_slot(rel: Field, off: Field, active: Field, lead_v: Any) -> Field:
        direction = off + rel
        dist = norm(direction)
        if approach == "unit":
            move = normalize(direction) * max_speed
            follow: Any = ZERO
        else:
            move = normalize(direction) * Field(xp.minimum(max_speed, gain * dist.data))
            follow = lead_v
        velocity = mux(dist < confidence, ZERO, move) + follow
        return mux(lead, lv, mux(active, velocity, ZERO))

    if approach == "unit" or patience is None:
        velocity = approach_slot(relative, offset, in_formation, follow_v)
        direction = offset + relative
        lost = Field(xp.zeros(me.data.shape, dtype=bool))
    else:
        now, dt = timestamp(), delta_time()

        def remember(state: tuple) -> tuple:
            v_prev, rel_prev, seen, since, off_prev, lv_prev, had_slot = state
            fresh = (leader_time > seen) | is_leader
            since = mux(fresh, now, since)
            cut_off = (now - since > patience) & ~is_leader
            # without news, dead reckoning from the last news: the leader moved by its last
            # known velocity, I by my own output; and the slot is the last one I was given
            lv_known = mux(fresh, follow_v, lv_prev)
            rel = mux(fresh, relative, rel_prev + (lv_known - v_prev) * dt)
            news = in_formation & fresh
            off = mux(news, offset, off_prev)
            # a follower that drops out of the leader's map (cut off while crossing the swarm)
            # keeps heading to its last slot rather than stopping where nobody can hear it
            had = (news | had_slot) & ~is_leader
            v = approach_slot(rel, off, had, lv_known)
            state = (v, rel, mux(fresh, leader_time, seen), since, off, lv_known, had)
            return (*state, cut_off)

        init = (ZERO, ZERO, -np.inf, 0.0, ZERO, ZERO, False, False)
        velocity, rel_used, _, _, off_used, _, _, lost = rep(init, lambda st: remember(st[:7]))
        direction = off_used + rel_used

    return FormationState(
        velocity=velocity,
        offset=offset,
        relative=relative,
        direction=direction,
        rank=mux(in_formation, my_rank, -1),
        size=size,
        leader_id=leader_id,
        heading=heading,
        in_formation=in_formation,
        lost=lost,
    )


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
            ``n_ids`` (see :func:`formation`).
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
    return formation(
        leader, Line(distance, oriented), confidence, leader_velocity, **options
    ).velocity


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
    return formation(
        leader, Circle(radius, oriented), confidence, leader_velocity, **options
    ).velocity


def v_shape(
    leader: Any,
    distance: float,
    angle: float,
    confidence: float,
    leader_velocity: Any = ZERO,
    *,
    old_velocity: Any = None,
    **options: Any,
) -> Field:
    """V formation with the leader at the tip (MacroSwarm ``vShape``).

    The V opens backwards from the leader's heading (its last non-zero velocity; north while it
    has not moved). The reference orients it by an ``oldVelocity`` argument instead (its second
    parameter); pass ``old_velocity=`` for that behaviour — with each device's own previous
    velocity, as in the paper's listing, the V never forms (measured: mean slot error 720 m).

    Args:
        leader: boolean field, true at the leader.
        distance: spacing along each arm, metres.
        angle: the opening of the V, radians (the reference's ``radius``).
        confidence: metres; followers closer than this to their slot stop.
        leader_velocity: the leader's velocity, m/s (the V follows and turns with it).
        old_velocity: orient by this per-device vector instead (reference behaviour).
        **options: see :func:`formation`.
    Returns:
        ``(B, N, 3)`` velocity goal, m/s.

    Example:
        >>> v = v_shape(mid() == 24, distance=30.0, angle=np.pi / 2, confidence=1.0)
    """
    return formation(
        leader,
        VShape(distance, angle),
        confidence,
        leader_velocity,
        old_velocity=old_velocity,
        **options,
    ).velocity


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
    me = mid()
    src = (
        source
        if isinstance(source, Field)
        else Field(me.xp.broadcast_to(me.xp.asarray(source), me.data.shape))
    )
    potential = gradient(src, hops)
    d = norm(G_along(potential, ZERO, lambda v: v + nbr_vector(), hops))
    ok = src | ((d > target_distance - confidence) & (d < target_distance + confidence))
    all_ok = C(potential, "and", ok)
    any_follower = C(potential, "or", ~src)
    return broadcast_along(potential, all_ok & any_follower, hops)
