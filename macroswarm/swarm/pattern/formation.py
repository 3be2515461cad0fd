"""``formShape`` as a composition of sub-blocks, and :func:`formation`, which composes them.

The sub-blocks, in the order :func:`formation` uses them (each usable on its own):

1. :func:`formation_potential` — the potential every tree of the formation is built on;
2. :func:`~macroswarm.swarm.leader.vector_to_leader` — ``leader − me``, hop by hop along it;
3. :func:`~macroswarm.swarm.leader.last_heading` — the leader's heading;
4. :func:`collect_members` — who the followers are (and where), at the leader, held a while;
5. :func:`allocate_slots` — the leader's ranks, re-allocated when the membership changes;
6. :func:`broadcast_slots` — one broadcast of everything the leader tells its followers;
7. :func:`slot_of` — my rank, the formation's size and my slot offset;
8. :func:`approach_velocity` — the controller toward the slot;
9. :func:`dead_reckoning` — what a follower does while it hears nothing new from the leader.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from ...core import (
    ZERO,
    Field,
    as_field,
    delta_time,
    mid,
    mux,
    norm,
    normalize,
    rep,
    timestamp,
)
from ...lib import C, Descent, IdMap, broadcast_along, gradient, gradient_with_descent
from ...lib.distances import DistanceMetric, hops
from ...lib.idmap import count_ids, pack_ids, rank_in, unpack_ids
from ..leader import NORTH, last_heading, vector_to_leader
from .allocation import Allocation, IdBased, id_based
from .shapes import Shape

__all__ = [
    "APPROACHES",
    "FormationState",
    "LeaderNews",
    "allocate_slots",
    "approach_velocity",
    "broadcast_slots",
    "collect_members",
    "dead_reckoning",
    "formation",
    "formation_potential",
    "slot_of",
]

APPROACHES = ("proportional", "unit")
"""The controllers of :func:`approach_velocity`."""


def formation_potential(leader: Any, metric: DistanceMetric | None = hops) -> Field:
    """The potential a formation is built on: ``gradient(leader, metric)``, ``(B, N)``.

    Every tree of the formation (``leader − me``, the collection, the broadcast) follows it.
    The default :func:`~macroswarm.lib.hops` counts hops: followers crowd at their slots, and
    on a metric gradient two devices a few decimetres apart prop each other's distance up when
    the real one grows (count to infinity at centimetres per round), the broadcast loops, and
    followers lose the leader for minutes; a hop count rises a hop per round, and the fewest
    hops is also the freshest path. ``None`` uses ``nbr_range`` (the reference).

    Example:
        >>> potential = formation_potential(mid() == 24)
    """
    return gradient(leader, metric)


def _held(present: Field, values: Field | None, hold: float) -> tuple[Field, Field | None]:
    """Keep ids (and their last values) for ``hold`` seconds after they were last collected."""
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


def collect_members(
    potential: Field,
    members: Field,
    relative: Field | None = None,
    hold: float = 5.0,
    descent: Descent | None = None,
) -> tuple[Field, Field | None]:
    """Who the followers are — and, given ``relative``, where — collected at the leader.

    ``C`` along ``potential`` of each device's one-hot id (an ``or``), or of an
    :class:`~macroswarm.lib.IdMap` of id → position relative to the leader (a union). As
    devices move, the collection tree changes and a subtree can be missing from the leader's
    map for a few rounds; without a hold every rank above a missing id would shift, so an id
    (and its last position) is kept ``hold`` seconds after it last arrived.

    Args:
        potential: ``(B, N)`` the formation's potential.
        members: ``(B, N, M)`` bool, each device's one-hot id (all false at the leader).
        relative: ``(B, N, 3)`` metres, ``leader − me``; None collects only the ids.
        hold: seconds an id is kept after it was last collected.
        descent: collect along this descent of ``potential`` (``C``'s ``descent=``: the tree
            the leader's broadcast reads); None: ``C``'s own parents.
    Returns:
        ``(present, positions)``: ``(B, N, M)`` bool and ``(B, N, M, 3)`` metres (each
        follower's position relative to the leader), or None without ``relative``. Meaningful
        at the leader (elsewhere: what the device's subtree holds).

    Example:
        >>> present, _ = collect_members(potential, onehot & ~leader_mask)
    """
    if relative is None:
        # the union of id sets, packed in bits (64 ids per word; the same sets as C "or")
        words = C(potential, "bits", pack_ids(members), descent=descent)
        return _held(unpack_ids(words, members.value_shape[-1]), None, hold)
    xp = members.xp
    m = members.value_shape[-1]
    pos = (-relative).map(lambda a: xp.broadcast_to(a[:, :, None], a.shape[:2] + (m, 3)))
    collected = C(potential, "union", IdMap(members, pos), descent=descent)
    return _held(collected.present, collected.values, hold)


def allocate_slots(
    allocation: Allocation, present: Field, positions: Field, shape: Shape, heading: Field
) -> Field:
    """The leader's ranks for an allocation that needs positions, ``(B, N, M)`` int.

    Re-allocates only when the membership changes: allocating from positions every round makes
    the slots chatter as the followers move (measured: a few followers swap slots for good).

    Args:
        allocation: an :class:`~.allocation.Allocation` (``needs_positions`` true).
        present: ``(B, N, M)`` bool, the followers (from :func:`collect_members`).
        positions: ``(B, N, M, 3)`` metres, their positions relative to the leader.
        shape: the shape whose slots are allocated.
        heading: ``(B, N, 3)`` the leader's heading the slots are oriented by.
    Returns:
        ``(B, N, M)`` the rank of each follower id, −1 where absent.
    """
    xp = present.xp
    m = present.value_shape[-1]
    n_here = present.map(lambda a: a.sum(axis=-1))
    slots = shape(xp.arange(m), n_here.data[..., None], heading.data[:, :, None, :], xp)
    fresh = Field(allocation(present.data, positions.data, slots, xp))

    def keep(state: tuple[Field, Field]) -> tuple[Field, Field]:
        was, ranks_prev = state
        same = Field((was.data == present.data).all(axis=-1))
        return present, mux(same, ranks_prev, fresh)

    return rep((present, fresh), keep)[1]


class LeaderNews(NamedTuple):
    """What a follower hears from its leader (:func:`broadcast_slots`).

    Attributes:
        leader_id: ``(B, N)`` int, the leader's id.
        heading: ``(B, N, 3)`` the leader's heading.
        velocity: ``(B, N, 3)`` m/s, the leader's velocity.
        slots: the leader's allocation message: ranks ``(B, N, M)`` int32, or the
            membership packed in bits ``(B, N, ceil(M / 64))`` uint64 (see
            :func:`~macroswarm.lib.idmap.pack_ids`).
        clock: ``(B, N)`` s, the leader's timestamp (−inf where no leader's value arrived).
    """

    leader_id: Field
    heading: Field
    velocity: Field
    slots: Field
    clock: Field


def broadcast_slots(
    potential: Field,
    leader: Field,
    heading: Field,
    velocity: Field,
    slots: Field,
    metric: DistanceMetric | None = hops,
    *,
    descent: Descent | None = None,
) -> LeaderNews:
    """One broadcast, along ``potential``, of everything the leader tells its followers.

    The leader's clock tells a follower whether what it hears is news: a device with no
    neighbour "hears" its own values, so non-leaders send −inf.

    Args:
        potential: ``(B, N)`` the formation's potential. leader: ``(B, N)`` bool.
        heading: ``(B, N, 3)``. velocity: ``(B, N, 3)`` m/s. slots: ranks or membership.
        metric: the potential's metric. descent: the neighbour each device reads along the
            potential, already chosen (:func:`~macroswarm.lib.descent`).
    Returns:
        A :class:`LeaderNews`.
    """
    clock = mux(leader, timestamp(), -np.inf)
    value = (mid(), heading, velocity, slots, clock)
    return LeaderNews(*broadcast_along(potential, value, metric, descent=descent))


def slot_of(ranks: Field, shape: Shape, heading: Field) -> tuple[Field, Field, Field]:
    """My rank, the formation's size and my slot, from the ranks of all follower ids.

    Args:
        ranks: ``(B, N, M)`` int, the rank of each follower id (−1 where absent).
        shape: the formation's shape. heading: ``(B, N, 3)`` the leader's heading.
    Returns:
        ``(rank, size, offset)``: ``(B, N)`` int (−1 if I am not a follower), ``(B, N)`` int,
        and ``(B, N, 3)`` metres, my slot's offset from the leader.
    """
    xp = ranks.xp
    me = mid()
    my_rank = Field(xp.take_along_axis(ranks.data, me.data[..., None], axis=2)[..., 0])
    size = ranks.map(lambda a: (a >= 0).sum(axis=-1))
    offset = Field(shape(my_rank.data, size.data, heading.data, xp))
    return my_rank, size, offset


def approach_velocity(
    direction: Field,
    confidence: float,
    approach: str = "proportional",
    max_speed: float = 1.0,
    gain: float = 0.5,
    leader_velocity: Any = ZERO,
) -> Field:
    """The controller that takes a follower to its slot, ``(B, N, 3)`` m/s.

    ``"proportional"``: ``normalize(direction)·min(max_speed, gain·|direction|)`` plus the
    leader's velocity (feed-forward); ``"unit"`` (the reference): ``normalize(direction)·
    max_speed`` and no feed-forward. Either stops correcting within ``confidence``.

    Args:
        direction: ``(B, N, 3)`` metres, what is left to my slot (``offset + leader − me``).
        confidence: metres. approach: ``"proportional"`` or ``"unit"``.
        max_speed: m/s, the top approach speed. gain: 1/s (``gain·dt ≤ 1`` avoids overshoot).
        leader_velocity: ``(B, N, 3)`` m/s, the leader's velocity as heard.
    """
    dist = norm(direction)
    if approach == "unit":
        move = normalize(direction) * max_speed
        follow: Any = ZERO
    else:
        move = normalize(direction) * Field(dist.xp.minimum(max_speed, gain * dist.data))
        follow = leader_velocity
    return mux(dist < confidence, ZERO, move) + follow


def dead_reckoning(
    relative: Field,
    offset: Field,
    in_formation: Field,
    is_leader: Field,
    news: LeaderNews,
    patience: float,
    control: Callable[[Field, Field, Field, Any], Field],
) -> tuple[Field, Field, Field, Field]:
    """Follow the slot while hearing the leader; dead-reckon toward it while cut off.

    A follower that hears no newer leader clock for ``patience`` seconds is *lost*: it moves
    its last ``leader − me`` by the leader's last known velocity and by its own output, and
    keeps heading to its last slot (rather than stopping where nobody can hear it) until it
    hears the leader again. Assumes the platform moves the device as told.

    Args:
        relative: ``(B, N, 3)`` m, ``leader − me`` this round. offset: ``(B, N, 3)`` m, my slot.
        in_formation: ``(B, N)`` bool, I know my slot. is_leader: ``(B, N)`` bool.
        news: this round's :class:`LeaderNews`. patience: seconds.
        control: ``(relative, offset, active, leader_velocity) -> velocity`` (the controller,
            zero where not ``active``).
    Returns:
        ``(velocity, relative_used, offset_used, lost)``.
    """
    now, dt = timestamp(), delta_time()

    def step(state: tuple) -> tuple:
        v_prev, rel_prev, seen, since, off_prev, lv_prev, had_slot = state[:7]
        fresh = (news.clock > seen) | is_leader
        since = mux(fresh, now, since)
        cut_off = (now - since > patience) & ~is_leader
        lv_known = mux(fresh, news.velocity, lv_prev)
        rel = mux(fresh, relative, rel_prev + (lv_known - v_prev) * dt)
        heard = in_formation & fresh
        off = mux(heard, offset, off_prev)
        had = (heard | had_slot) & ~is_leader
        v = control(rel, off, had, lv_known)
        return (v, rel, mux(fresh, news.clock, seen), since, off, lv_known, had, cut_off)

    init = (ZERO, ZERO, -np.inf, 0.0, ZERO, ZERO, False, False)
    velocity, rel_used, _, _, off_used, _, _, lost = rep(init, step)
    return velocity, rel_used, off_used, lost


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
    metric: DistanceMetric | None = hops,
    n_ids: int | None = None,
    sensed_velocity: Any = None,
) -> FormationState:
    """Form ``shape`` around ``leader`` (MacroSwarm ``formShape``), returning all the state.

    Steps (the sub-blocks of this module): ``potential = gradient(leader)``; every device
    computes ``leader − me`` as the sum of hop vectors along the potential (every round);
    ``C`` collects the follower ids (and, for ``distance_based``, their relative positions) at
    the leader, which allocates slot ranks and sends them back with its heading, velocity and
    clock (one broadcast); each follower takes its slot offset ``shape(rank, n, heading)`` and
    moves by ``direction = offset + (leader − me)``.

    Args:
        leader: boolean field, true at the leader(s); with several leaders each device follows
            its nearest one (each leader forms its own shape).
        shape: the slots, e.g. ``VShape(30, np.pi / 2)`` (see :class:`~.shapes.Shape`).
        confidence: metres; a follower whose remaining displacement is shorter stops.
        leader_velocity: the leader's own velocity goal ``(B, N, 3)`` m/s (only the leader's
            value is used); it also gives the heading shapes are oriented by.
        allocation: an :class:`~.allocation.Allocation`: :data:`~.allocation.id_based`
            (reference), :data:`~.allocation.distance_based` (both O(N) per message), or the
            scalable :data:`~.ranking.tree_ranked` (O(K): ranks along the tree, frozen once
            formed; ``hold`` and ``n_ids`` do not apply to it).
        approach: ``"proportional"`` or ``"unit"`` (the reference): see
            :func:`approach_velocity`.
        max_speed: m/s, the followers' top approach speed (the reference moves at 1).
        gain: 1/s, the proportional gain (``gain·dt ≤ 1`` avoids overshooting).
        old_velocity: if given, each device orients the slots by its own ``old_velocity``
            instead of the leader's heading (the reference ``vShape``; the V does not form).
        hold: seconds the leader keeps a follower after it last reached it through ``C``
            (0 keeps only what arrived this round). A failed follower leaves the shape
            ``hold`` seconds after its last message expires.
        patience: seconds without fresher news from the leader after which a follower
            dead-reckons (:func:`dead_reckoning`); None disables it (and ``"unit"`` never uses
            it, as the reference). Keep ``max_speed`` within the platform's.
        metric: the neighbour distance of the potential (see :func:`formation_potential`).
        n_ids: number of possible device ids M (ids are ``0..M-1``; default: N).
        sensed_velocity: ``(B, N, 3)`` m/s, each device's velocity (e.g. ``sense("velocity")``
            in the simulator): ``leader − me`` is then corrected for how far the devices along
            the chain, and the leader, moved since their last round (see
            :func:`~macroswarm.swarm.leader.vector_to_leader`). Worth it when many followers
            fly the same way along long chains (the large formations); None (default, the
            reference) sums the hop vectors as they are.
    Returns:
        A :class:`FormationState`; ``.velocity`` is what
        :func:`~macroswarm.swarm.pattern.form_shape` returns.

    Example:
        >>> st = formation(mid() == 24, VShape(30.0, np.pi / 2), confidence=1.0)
        >>> velocity, slot_offset = st.velocity, st.offset
    """
    if approach not in APPROACHES:
        raise ValueError(f"approach must be one of {APPROACHES}, got {approach!r}")
    if not confidence >= 0:
        raise ValueError(f"confidence must be >= 0 metres, got {confidence}")
    if not isinstance(allocation, Allocation):
        raise TypeError(
            "allocation must be an Allocation (id_based, distance_based, or an object with "
            f"needs_positions and __call__(present, positions, slots, xp)); got {allocation!r}"
        )
    me = mid()
    xp = me.xp
    m = me.data.shape[1] if n_ids is None else int(n_ids)
    lead = as_field(leader)
    lv = as_field(leader_velocity)

    # every cast along the potential reads the same neighbour: chosen once, by the gradient
    # itself (formation_potential's field), for the hop vectors, the collection, the
    # leader's broadcast and the tree's
    potential, along = gradient_with_descent(lead, metric)
    relative = vector_to_leader(
        lead, metric, potential=potential, velocity=sensed_velocity, descent=along
    )
    own_heading = last_heading(lv)

    scalable = getattr(allocation, "scalable", False)
    if scalable:  # O(K) ranks along the tree (ranking.TreeRanked): no id map at all
        follower = ~lead & (potential < np.inf)
        order = getattr(shape, "rank_order", "chain")  # for keep_order (ranking.ORDERS)
        # eager re-forming (TreeRanked(eager=True)) reads whether the followers are settled
        eager = {"relative": relative} if getattr(allocation, "eager", False) else {}
        tree_rank, tree_n = allocation.ranks(
            potential, lead, follower, metric, descent=along, order=order, **eager
        )
        message: Any = Field(xp.zeros(me.data.shape, dtype=bool))
    elif allocation.needs_positions:
        members = me.map(lambda a: a[..., None] == xp.arange(m)) & ~lead.map(lambda a: a[..., None])
        present, positions = collect_members(potential, members, relative, hold, along)
        ranks = allocate_slots(allocation, present, positions, shape, own_heading)
        message = ranks.astype(np.int32)  # ranks < M: exact, half the bytes
    else:
        members = me.map(lambda a: a[..., None] == xp.arange(m)) & ~lead.map(lambda a: a[..., None])
        # only who the followers are: send the membership in place of the ranks and let every
        # device rank it, packed in bits (64 ids per word: 512x less than the leader's ranks)
        held, _ = collect_members(potential, members, None, hold, along)
        message = pack_ids(held)
    news = broadcast_slots(potential, lead, own_heading, lv, message, metric, descent=along)
    by_id = isinstance(allocation, IdBased) and not scalable
    ranks = news.slots
    if allocation.needs_positions:
        ranks = ranks.astype(np.int64)
    elif not scalable and not by_id:
        ranks = Field(allocation(unpack_ids(ranks, m).data, None, None, xp))
    heading = news.heading
    if old_velocity is not None:
        ov = as_field(old_velocity)
        heading = mux(norm(ov) > 0.0, normalize(ov), NORTH)

    if scalable or by_id:
        # id order straight from the packed set: my rank is the number of members below me
        my_rank, size = (tree_rank, tree_n) if scalable else (rank_in(ranks), count_ids(ranks))
        offset = Field(shape(my_rank.data, size.data, heading.data, xp))
    else:
        my_rank, size, offset = slot_of(ranks, shape, heading)
    is_leader = lead & (potential == 0.0)
    in_formation = (my_rank >= 0) & (potential < np.inf) & ~is_leader
    offset = mux(in_formation, offset, ZERO)

    def control(rel: Field, off: Field, active: Field, lead_v: Any) -> Field:
        v = approach_velocity(off + rel, confidence, approach, max_speed, gain, lead_v)
        return mux(lead, lv, mux(active, v, ZERO))

    if approach == "unit" or patience is None:
        velocity = control(relative, offset, in_formation, news.velocity)
        direction = offset + relative
        lost = Field(xp.zeros(me.data.shape, dtype=bool))
    else:
        velocity, rel_used, off_used, lost = dead_reckoning(
            relative, offset, in_formation, is_leader, news, patience, control
        )
        direction = off_used + rel_used

    return FormationState(
        velocity=velocity,
        offset=offset,
        relative=relative,
        direction=direction,
        rank=mux(in_formation, my_rank, -1),
        size=size,
        leader_id=news.leader_id,
        heading=heading,
        in_formation=in_formation,
        lost=lost,
    )
