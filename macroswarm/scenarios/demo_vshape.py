"""``demo-vshape``: 49 drones form a V behind a leader that flies a straight line.

The showcase that ``macroswarm demo`` runs. The swarm starts on the paper's 7×7 jittered lattice
(step 150 m, jitter ±12.5 m, communication range 200 m); the centre device (id 24) is the
leader and flies at constant heading and speed; the 48 followers take slots of a V behind it.

The program is written with the language and the general blocks only (no swarm library),
following the reference's ``formShape`` (see REFERENCE.md, "Pattern formation"):

1. ``potential = gradient(leader)``; the leader's id is broadcast down it;
2. every device learns the vector to the leader, *leader − me*, by summing hop vectors along the
   potential (``G_along(potential, 0, v -> v + nbr_vector())``);
3. ``C`` with a union of :class:`~macroswarm.lib.IdMap` collects id → position relative to the
   leader at the leader, which keeps an id for ``hold`` seconds after it last arrived (the
   collection tree changes as the drones move), and ``broadcast_along`` sends the map back to
   everyone; from it the swarm also estimates its own formation error (``believed_error``);
4. every device ranks the followers it knows by id (leader excluded) and takes the slot of its
   rank, ranks alternating between the left and the right arm, ``spacing`` apart (the reference
   splits the followers in two halves instead: then one follower missing from the map for a
   round moves a whole half to the other arm, and the V never settles on a moving swarm);
5. the V is oriented by the **leader's** heading, broadcast to everyone (so that all followers
   compute the same slots — orienting by each follower's own velocity, as the paper's listing
   does, never forms the V), and each follower moves with the leader's velocity plus a
   correction toward its slot, standing in its slot once within ``confidence``.

``opening`` is the angle between the two arms (the reference's ``radius`` r gives arms π − r
apart; for the paper's r = π/2 the two agree).

Metrics (from the true positions): ``slot_error``, the mean distance of the followers from their
slot (metres) and ``in_slot``, the fraction of followers within ``eps`` of it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..core import ZERO, Field, mid, mux, nbr_vector, norm, normalize, rep, sense, timestamp
from ..lib import C, G_along, IdMap, broadcast_along, gradient
from .registry import Param, Scenario, register

ROWS = COLS = 7
"""The lattice: 7 × 7 = 49 drones, the leader in the centre (id 24)."""


def v_offsets(rank: Any, heading: Any, spacing: float, opening: float, xp: Any) -> Any:
    """Slot offsets from the leader of the followers of the given ranks.

    Ranks alternate between the arms — even ranks on the left, odd ranks on the right — and the
    ``i``-th slot of an arm is ``(i + 1) * spacing`` from the leader. (The reference splits the
    followers in two halves; alternating makes a follower's slot depend only on the ids below
    its own, so a follower that drops out of the collected map for a moment does not send
    half of the swarm to the other arm.)

    Args:
        rank: ``(...)`` integer rank of each follower (0 = the lowest id).
        heading: ``(..., 3)`` unit heading of the leader (broadcast against ``rank``).
        spacing: metres between consecutive slots of an arm.
        opening: angle between the two arms, radians.
        xp: array namespace.
    Returns:
        ``(..., 3)`` offsets from the leader, in the xy-plane.
    """
    left = rank % 2 == 0
    i = rank // 2 + 1
    a = xp.where(left, math.pi - opening / 2, math.pi + opening / 2)
    c, s = xp.cos(a), xp.sin(a)
    hx, hy = heading[..., 0], heading[..., 1]
    ax, ay = c * hx - s * hy, s * hx + c * hy
    arm = xp.stack([ax, ay, xp.zeros_like(ax)], axis=-1)
    return (i * spacing)[..., None] * arm


def _held(present: Field, hold: float) -> Field:
    """Ids seen in ``present`` during the last ``hold`` seconds (per device; a ``rep``)."""
    xp = present.xp
    now = timestamp()
    last = rep(
        np.full(present.value_shape, -np.inf),
        lambda t: Field(xp.where(present.data, now.data[..., None], t.data)),
    )
    return Field(now.data[..., None] - last.data <= hold)


def v_shape_program(
    n_ids: int,
    leader_velocity: np.ndarray,
    spacing: float,
    opening: float,
    confidence: float,
    gain: float,
    hold: float = 10.0,
):
    """The aggregate program (see the module docstring).

    Args:
        n_ids: number of device ids (ids are ``0 .. n_ids - 1``).
        leader_velocity: the leader's constant velocity, m/s (3-vector).
        spacing: metres between slots; opening: angle between the arms, radians.
        confidence: distance to the slot under which a follower stops correcting, metres.
        gain: correction toward the slot, 1/s.
        hold: seconds the leader keeps a follower in the formation after it last reached it
            through ``C`` (the collection tree changes as the drones move).
    Returns:
        A zero-argument program returning ``{"velocity", "slot_distance", "believed_error",
        "known"}``; it reads the sensor ``leader`` (boolean per device).
    """
    lead_v = np.asarray(leader_velocity, dtype=float)

    def program() -> dict[str, Any]:
        leader = sense("leader")
        potential = gradient(leader)
        leader_id = broadcast_along(potential, mid())
        to_leader = G_along(potential, ZERO, lambda v: v + nbr_vector())  # leader - me
        collected = C(potential, "union", IdMap.single(n_ids, -to_leader))
        present, relative = broadcast_along(
            potential, (_held(collected.present, hold), collected.values)
        )
        velocity = broadcast_along(potential, mux(leader, lead_v, ZERO))
        heading = normalize(velocity)

        xp = present.xp
        ids = xp.arange(n_ids)
        followers = present.data & (ids != leader_id.data[..., None])
        ranks = xp.cumsum(followers, axis=-1) - 1  # rank of every id among the followers
        rank = (followers & (ids < mid().data[..., None])).sum(axis=-1)
        offset = heading.map(lambda h: v_offsets(rank, h, spacing, opening, xp))

        # what the swarm believes of its formation: collected positions vs their slots
        slots = heading.map(lambda h: v_offsets(ranks, h[:, :, None], spacing, opening, xp))
        gap = xp.sqrt(((relative.data - slots.data) ** 2).sum(axis=-1))
        count = followers.sum(axis=-1)
        believed = xp.where(followers, gap, 0.0).sum(axis=-1) / xp.maximum(count, 1)

        direction = offset + to_leader  # my slot - me
        far = norm(direction) >= confidence
        follow = velocity + mux(far, gain * direction, ZERO)
        return {
            "velocity": mux(leader, lead_v, follow),
            "slot_distance": mux(leader, 0.0, norm(direction)),
            "believed_error": Field(believed),
            "known": Field(count),
        }

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    from ..sim import Simulation, deployments

    n = ROWS * COLS
    leader_id = n // 2
    theta = math.radians(p["heading"])
    heading = np.array([math.cos(theta), math.sin(theta), 0.0])
    lead_v = p["leader_speed"] * heading
    opening = math.radians(p["opening"])
    program = v_shape_program(n, lead_v, p["spacing"], opening, p["confidence"], p["gain"])

    ids = np.arange(n)
    followers = ids != leader_id
    rank = np.cumsum(followers) - 1
    offsets = np.where(
        followers[:, None],
        v_offsets(rank, heading, p["spacing"], opening, np),
        0.0,
    )
    eps = p["eps"]
    follower_ids = np.nonzero(followers)[0]

    def _errors(frame: Any, xp: Any) -> Any:
        pos = frame.positions
        target = pos[:, leader_id : leader_id + 1] + xp.asarray(offsets)
        return xp.sqrt(((pos - target) ** 2).sum(axis=-1))[:, follower_ids]

    def slot_error(frame: Any, xp: Any) -> Any:
        return _errors(frame, xp).mean(axis=-1)

    def in_slot(frame: Any, xp: Any) -> Any:
        return (_errors(frame, xp) <= eps).mean(axis=-1)

    step = p["step"]
    sim = Simulation(
        program,
        deployments.grid(
            (0.0, 0.0), ((COLS - 1) * step, (ROWS - 1) * step), step=step, jitter=p["jitter"]
        ),
        replicas=p["replicas"],
        seed=p["seed"],
        radius=p["radius"],
        dt=1.0,
        max_speed=p["max_speed"],
        loss=p["loss"],
        sensors={"leader": ids == leader_id},
        backend=p["backend"],
    )
    run = {
        "record_every": p["record_every"],
        "record": ("slot_distance", "believed_error"),
        "metrics": {"slot_error": slot_error, "in_slot": in_slot},
    }
    return sim, run


SCENARIO = register(
    Scenario(
        name="demo-vshape",
        summary="49 drones form a V behind a moving leader (language + general blocks only)",
        params={
            "step": Param(150.0, "lattice step, m", float, min=1.0),
            "jitter": Param(12.5, "lattice jitter, ± m", float, min=0.0),
            "radius": Param(200.0, "communication range, m", float, min=1.0),
            "spacing": Param(30.0, "distance between slots of an arm, m", float, min=0.0),
            "opening": Param(90.0, "angle between the arms, degrees", float, min=0.0, max=180.0),
            "heading": Param(90.0, "leader's heading, degrees from +x", float),
            "leader_speed": Param(1.0, "leader's speed, m/s", float, min=0.0),
            "max_speed": Param(3.0, "drones' max speed, m/s", float, min=0.0),
            "gain": Param(0.2, "followers' correction toward their slot, 1/s", float, min=0.0),
            "confidence": Param(
                1.0, "distance to the slot a follower settles at, m", float, min=0.0
            ),
            "eps": Param(
                5.0, "in_slot counts followers within eps of their slot, m", float, min=0.0
            ),
            "loss": Param(0.0, "probability that a message is lost", float, min=0.0, max=1.0),
            "record_every": Param(5.0, "seconds between recorded samples", float, min=0.01),
        },
        build=build,
        metrics={
            "slot_error": "mean distance of the followers from their slot, m (leader: device 24)",
            "in_slot": "fraction of the followers within eps of their slot, 0..1",
        },
        columns={
            "slot_distance": "its distance from its slot as it computes it, m (0: leader, id 24)",
            "believed_error": "the swarm's own estimate of its mean slot error, m",
        },
        duration=600.0,
        tags=("demo",),
    )
)
