"""What the large formation scenarios (``v-shape-large``, ``line-large``, ``circle-large``) share.

``n`` drones (``--set n=10000``) start on a square jittered lattice whose step and
communication range keep the paper's ratio (range = 4/3 × step: 150 m / 200 m in the paper),
so the network is connected however large ``n`` is. The defaults are the paper's (150 m step,
±12.5 m jitter, 200 m range, 20 km/h, 1 m confidence, ε = 2 m). Scaling every length down does
not shorten the formation: the paper's ratio of a round's flight to the range (5.5 m / 200 m)
must stay small for the trees to follow the motion, so a V of ``n`` followers, whose arms are
``n/2 × spacing`` long, takes about ``n/2 × spacing / 5.5`` simulated seconds (≈ 45 min for
1 000 drones at 30 m). The leader is the device nearest the lattice centre. The default
allocation is the scalable :data:`~macroswarm.swarm.pattern.tree_ranked` (O(K) messages; ``--set
allocation=id`` ships the whole swarm's membership in every message, O(N)).

The radios use an adaptive range (``adaptive_range``, default 20; see
:mod:`macroswarm.sim.search.ranges`): flying straight to their slots, the followers bound for
the far end of a long arm converge on it and crowd (a 10 000-drone V at the paper's geometry:
up to ~100 devices within 200 m, where the lattice has 4–8), and with a neighbour capacity
shared by every device one crowd made every device's tick pay for it. A crowded drone lowers
its range toward 20 neighbours; elsewhere (the lattice, the formed V: at most ~14 within
200 m) it is the unit disk. ``--set adaptive_range=0`` keeps the unit disk throughout. A
value below the lattice's neighbours one step away (4; fewer on a lattice of one or two rows)
is refused (:func:`check_large`): a drone would drop them all at once, and the allocation
would place (almost) nobody.

``leader − me`` is corrected for the motion of the followers and of the leader since their
last round (``compensate``, default true; see :func:`~macroswarm.swarm.leader.vector_to_leader`):
summed as they are, the hop vectors along an arm whose followers all fly outward are off by
5.5 m a hop, and a group cut off meanwhile dead-reckons from that estimate to a point hundreds
of metres beside its slots, out of range of the arm for good (23.5 % of a 10 000-drone V); and
behind a moving leader each hop adds a round's flight of the leader (2 m/s, 120 drones: the
followers 11 m behind their slots on average, in_slot 0).

Metrics: ``in_slot``, ``slot_error``, ``lost`` as in :mod:`._formation`, with the leader's id
taken from the recorded ``leader`` column, and ``placed`` (the fraction of the followers that
have a slot). Recorded: ``offset``, ``lost``, ``leader``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..core import ZERO, mid, mux, sense
from ._formation import leader_velocity
from .registry import Param

ALLOCATIONS = ("tree", "id", "distance")

DT = 1.0
"""The tick of the large formations, s."""

MAX_N = 1_000_000
"""The most drones a large formation takes (its lattice and neighbour tables must fit)."""


def lattice(n: int, step: float, jitter: float, seed: int) -> tuple[np.ndarray, int]:
    """``(n, 3)`` positions on a square lattice (row-major, ``ceil(√n)`` columns) jittered by
    ``± jitter`` metres, and the id of the device nearest its centre."""
    cols = math.ceil(math.sqrt(n))
    i = np.arange(n)
    xy = np.stack([(i % cols) * step, (i // cols) * step], axis=-1).astype(float)
    rng = np.random.default_rng(seed)
    xy = xy + rng.uniform(-jitter, jitter, size=xy.shape)
    centre = xy.mean(axis=0)
    leader = int(np.argmin(((xy - centre) ** 2).sum(axis=-1)))
    return np.concatenate([xy, np.zeros((n, 1))], axis=-1), leader


def large_params(**extra: Param) -> dict[str, Param]:
    """The parameters every large formation scenario takes (plus ``extra``)."""
    params = {
        "n": Param(1000, "number of drones (leader included)", int, min=2, max=MAX_N),
        "step": Param(150.0, "lattice step, m", float, min=0.01),
        "jitter": Param(12.5, "lattice jitter, ± m", float, min=0.0),
        "radius": Param(
            None,
            "communication range, m (default: 4/3 x step, the paper's ratio)",
            float,
            min=0.01,
        ),
        "max_speed": Param(5.5, "drones' top speed, m/s", float, min=0.0),
        "confidence": Param(1.0, "a follower stops this close to its slot, m", float, min=0.0),
        "eps": Param(2.0, "in_slot counts followers within eps of their slot, m", float, min=0),
        "gain": Param(0.5, "proportional gain, 1/s", float, min=0.0),
        "allocation": Param(
            "tree",
            "slot allocation: 'tree' (O(K) messages), 'id' or 'distance' (O(N))",
            str,
            choices=ALLOCATIONS,
        ),
        "settle": Param(
            10.0, "tree allocation: seconds before a bad freeze is redone", float, min=0.0
        ),
        "keep_order": Param(
            True,
            "tree allocation: after a membership change, the survivors keep their order along "
            "the shape (false: the new tree is ranked afresh; a V with alternating arms always is)",
            bool,
        ),
        "capacity": Param(
            32,
            "neighbour slots per device at the start, self included (grown as needed; at most n)",
            int,
            min=1,
        ),
        "adaptive_range": Param(
            20,
            "transmit power control: a drone with more than this many in range lowers its "
            "range toward that many (0: everyone in range, the unit disk; else at least the "
            "lattice's neighbours one step away, 4)",
            int,
            min=0,
        ),
        "compensate": Param(
            True,
            "correct leader − me for the followers' and the leader's motion since their last "
            "round (false: the reference's plain sum of hop vectors)",
            bool,
        ),
        "leader_speed": Param(0.0, "the leader's speed, m/s", float, min=0.0),
        "leader_heading": Param(90.0, "the leader's heading, degrees from +x", float),
        "failure_fraction": Param(
            0.0, "fraction of the devices removed (the leader never)", float, min=0.0, max=0.9
        ),
        "failure_at": Param(600.0, "when they are removed, s", float, min=0.0),
        "record_every": Param(
            10.0, "seconds between recorded samples (whole ticks of 1 s)", float, min=DT
        ),
    }
    params.update(extra)
    return params


def lattice_links(n: int) -> int:
    """The most neighbours one lattice step away that a drone of :func:`lattice`'s ``n`` has
    (4 inside the lattice; fewer on a lattice of one or two rows)."""
    cols = math.ceil(math.sqrt(n))
    i = np.arange(min(n, 3 * cols))  # the second row has the interior's degree, if any
    c = i % cols
    degree = (c > 0) * 1 + ((c < cols - 1) & (i + 1 < n)) + (i >= cols) + (i + cols < n)
    return int(degree.max())


def check_large(p: dict[str, Any]) -> None:
    """Refuse parameters with which the allocation cannot place the swarm (a ValueError that
    says why and what would work): an ``adaptive_range`` below the lattice's neighbours one
    step away (:func:`lattice_links`), when they are within the range."""
    m = p["adaptive_range"]
    radius = p["radius"] if p["radius"] is not None else 4.0 / 3.0 * p["step"]
    links = lattice_links(p["n"])
    if m and radius >= p["step"] and m < links:
        raise ValueError(
            f"adaptive_range={m} is below the {links} neighbours one step ({p['step']:g} m) "
            f"away that a drone of the lattice has within the {radius:g} m range: lowering its "
            f"range toward {m} neighbours, a drone drops all of them at once (they are about "
            "equally far), the lattice falls apart or its links change every tick, and the "
            "tree allocation places (almost) nobody (placed stays near 0). Use "
            f"adaptive_range=0 (the unit disk) or >= {links} (default 20)"
        )


def allocation_of(p: dict[str, Any], keep_order: bool = True) -> Any:
    """The allocation object named by ``p["allocation"]`` (the tree's keeps the survivors'
    order if ``p["keep_order"]`` and ``keep_order``, the shape allowing it; see
    :class:`~macroswarm.swarm.pattern.TreeRanked`)."""
    from ..swarm.pattern import TreeRanked, distance_based, id_based

    tree = TreeRanked(p["settle"], keep_order=bool(p["keep_order"] and keep_order))
    return {"tree": tree, "id": id_based, "distance": distance_based}[p["allocation"]]


def _metrics(eps: float) -> dict[str, Callable]:
    def errors(frame: Any, xp: Any) -> tuple[Any, Any]:
        lead = frame.outputs["leader"]
        pos = frame.positions
        lp = (pos * lead[..., None]).sum(axis=1, keepdims=True)
        d = pos - lp - frame.outputs["offset"]
        follower = frame.alive & ~lead
        return xp.sqrt((d * d).sum(axis=-1)), follower

    def mean(v: Any, m: Any, xp: Any) -> Any:
        return xp.where(m, v, 0.0).sum(axis=-1) / xp.maximum(m.sum(axis=-1), 1)

    def in_slot(frame: Any, xp: Any) -> Any:
        e, f = errors(frame, xp)
        return mean((e <= eps) * 1.0, f, xp)

    def slot_error(frame: Any, xp: Any) -> Any:
        e, f = errors(frame, xp)
        return mean(e, f, xp)

    def lost(frame: Any, xp: Any) -> Any:
        return (frame.outputs["lost"] & frame.alive).sum(axis=-1) * 1.0

    def placed(frame: Any, xp: Any) -> Any:
        # a follower without a slot has a zero offset (no slot is at the leader)
        off = frame.outputs["offset"]
        has = (off != 0.0).any(axis=-1)
        follower = frame.alive & ~frame.outputs["leader"]
        return mean(has * 1.0, follower, xp)

    return {"in_slot": in_slot, "slot_error": slot_error, "lost": lost, "placed": placed}


def build_large(
    p: dict[str, Any], shape: Any, keep_order: bool = True
) -> tuple[Any, dict[str, Any]]:
    """The ``Simulation`` and run options of a large formation scenario (``keep_order``: whether
    the shape lets the tree allocation keep the survivors' order, see :func:`allocation_of`)."""
    from ..sim import Failures, Simulation
    from ..swarm.pattern import formation

    check_large(p)
    positions, leader_id = lattice(p["n"], p["step"], p["jitter"], p["seed"])
    radius = p["radius"] if p["radius"] is not None else 4.0 / 3.0 * p["step"]
    lv = leader_velocity(p)
    allocation = allocation_of(p, keep_order)

    def program() -> dict[str, Any]:
        leader = mid() == leader_id
        st = formation(
            leader,
            shape,
            p["confidence"],
            mux(leader, lv, ZERO),
            allocation=allocation,
            max_speed=p["max_speed"],
            gain=p["gain"],
            n_ids=len(positions),  # the swarm's ids, not the field's width (N = 1 on a device)
            sensed_velocity=sense("velocity") if p["compensate"] else None,
        )
        return {"velocity": st.velocity, "offset": st.offset, "lost": st.lost, "leader": leader}

    failures = None
    if p["failure_fraction"] > 0:
        failures = Failures(
            fraction=p["failure_fraction"], at=p["failure_at"], protected=[leader_id]
        )
    sim = Simulation(
        program,
        positions,
        replicas=p["replicas"],
        seed=p["seed"],
        radius=radius,
        dt=DT,
        max_speed=p["max_speed"],
        failures=failures,
        backend=p["backend"],
        capacity=min(p["capacity"], p["n"]),  # no device has more than n slots
        neighbour_search="cells" if p["backend"] == "jax" and p["n"] > 512 else None,
        adaptive_range=p["adaptive_range"] or None,
    )
    run = {
        "record_every": p["record_every"],
        "record": ("offset", "lost", "leader"),
        "metrics": _metrics(p["eps"]),
    }
    return sim, run


LARGE_METRICS = {
    "in_slot": "fraction of the followers within eps of their slot, 0..1",
    "slot_error": "mean distance of the followers from their slot (leader position + offset), m",
    "lost": "number of devices cut off from the leader (moving by dead reckoning)",
    "placed": "fraction of the followers that have a slot (the rest hold still), 0..1",
}
"""What the large formations' metrics mean (for ``macroswarm list -v``)."""

LARGE_COLUMNS = {
    "offset": "the device's slot relative to the leader, m: offset_x, offset_y, offset_z (zero "
    "for the leader)",
    "lost": "whether the device is cut off from the leader (true/false)",
    "leader": "whether the device is the formation's leader (true/false)",
}
"""What the large formations record in samples.parquet."""
