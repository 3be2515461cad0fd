"""What the large formation scenarios (``v-shape-large``, ``line-large``, ``circle-large``) share.

``n`` drones (``--set n=10000``) start on a square jittered lattice whose step and
communication range keep the paper's ratio (range = 4/3 × step: 150 m / 200 m in the paper),
so the network is connected however large ``n`` is. The defaults are the paper's (150 m step,
±12.5 m jitter, 200 m range, 20 km/h, 1 m confidence, ε = 2 m). The leader is the device
nearest the lattice centre. A V of ``n`` followers, whose arms are ``n/2 × spacing`` long,
takes about ``n/2 × spacing / max_speed`` simulated seconds to form. The default allocation is
the scalable :data:`~macroswarm.swarm.pattern.tree_ranked` (O(K) messages; ``--set
allocation=id`` ships the whole swarm's membership in every message, O(N)).

``adaptive_range`` (default 20; see :mod:`macroswarm.sim.world.search.ranges`): a drone with more
than that many devices in range lowers its range toward that many; elsewhere it keeps the unit
disk, and ``--set adaptive_range=0`` keeps the unit disk throughout. A value below the
lattice's neighbours one step away (4; fewer on a lattice of one or two rows) is refused
(:func:`check_large`): a drone would drop them all at once, and the allocation would place
(almost) nobody.

``eager`` (default true; see :class:`~macroswarm.swarm.pattern.TreeRanked`): after failures
the survivors fly to their new slots as soon as they count them rather than after the
leader's *go* (re-forming near the travel time; ``bench/results/reform_bound.md``;
``--set eager=false`` waits for the go).

``compensate`` (default true; see :func:`~macroswarm.swarm.leader.vector_to_leader`) corrects
``leader − me`` for the motion of the followers and of the leader since their last round.

Metrics: ``in_slot``, ``slot_error``, ``lost`` (:func:`macroswarm.metrics.formation_metrics`
around the leader) and ``placed`` (the fraction of the followers that have a slot). Recorded:
``offset``, ``lost``, ``leader``. Why the adaptive range and the compensation, with what was
measured: docs/scenarios-notes.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from ..core import ZERO, mid, mux, sense
from ..metrics import alive_mean, formation_metrics
from ._formation import FORMATION, FORMATION_METRICS, RECORD, leader_velocity
from ._template import DT, build_run, platform
from .registry import Param, Scenario

ALLOCATIONS = ("tree", "id", "distance")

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
    """The parameters every large formation scenario takes (plus ``extra``): the platform's
    and some of :data:`~._formation.FORMATION`, with the paper's lengths and speeds."""
    params = platform(
        "n", "step", "jitter", "radius", "max_speed",
        n=1000, step=150.0, jitter=12.5, radius=None, max_speed=5.5,
    )  # fmt: skip
    params.update({k: FORMATION[k] for k in ("confidence", "eps", "gain")})
    params["allocation"] = Param(
        "tree",
        "slot allocation: 'tree' (O(K) messages), 'id' or 'distance' (O(N))",
        str,
        choices=ALLOCATIONS,
    )
    params["settle"] = Param(
        10.0, "tree allocation: seconds before a bad freeze is redone", float, min=0.0
    )
    params["keep_order"] = Param(
        True,
        "tree allocation: after a membership change, the survivors keep their order along "
        "the shape (false: the new tree is ranked afresh; a V with alternating arms always is)",
        bool,
    )
    params["eager"] = Param(
        True,
        "tree allocation with keep_order: after a membership change the survivors fly to "
        "their compacted slots as soon as they count them, each arm counted from its tip "
        "(re-forming near the travel time; false: they wait for the leader's go)",
        bool,
    )
    params.update(platform("capacity", "adaptive_range"))
    params["compensate"] = Param(
        True,
        "correct leader − me for the followers' and the leader's motion since their last "
        "round (false: the reference's plain sum of hop vectors)",
        bool,
    )
    params.update({k: FORMATION[k] for k in ("leader_speed", "leader_heading")})
    params.update(
        platform(
            "failure_fraction", "failure_at", "record_every", failure_at=600.0, record_every=10.0
        )
    )
    params["n"] = replace(params["n"], help="number of drones (leader included)", min=2, max=MAX_N)
    params["radius"] = replace(
        params["radius"], help="communication range, m (default: 4/3 x step, the paper's ratio)"
    )
    params["record_every"] = replace(
        params["record_every"], help="seconds between recorded samples (whole ticks of 1 s)", min=DT
    )
    params.update(extra)
    return params


def radius_of(p: dict[str, Any]) -> float:
    """The communication range, m: ``radius``, else 4/3 × ``step`` (the paper's 200 m / 150 m)."""
    return p["radius"] if p["radius"] is not None else 4.0 / 3.0 * p["step"]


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
    radius = radius_of(p)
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
    order if ``p["keep_order"]`` and ``keep_order``, the shape allowing it, and flies the
    survivors early if ``p["eager"]`` as well; see
    :class:`~macroswarm.swarm.pattern.TreeRanked`)."""
    from ..swarm.pattern import TreeRanked, distance_based, id_based

    keep = bool(p["keep_order"] and keep_order)
    tree = TreeRanked(p["settle"], keep_order=keep, eager=bool(p.get("eager", False)) and keep)
    return {"tree": tree, "id": id_based, "distance": distance_based}[p["allocation"]]


def placed(frame: Any, xp: Any) -> Any:
    """Metric: fraction (0..1) of the alive followers that have a slot (a follower without one
    has a zero ``offset``: no slot is at the leader)."""
    has = (frame.outputs["offset"] != 0.0).any(axis=-1)
    follower = frame.alive & ~frame.outputs["leader"]
    return alive_mean(has * 1.0, follower, xp)


def build_large(
    p: dict[str, Any], shape: Any, keep_order: bool = True
) -> tuple[Any, dict[str, Any]]:
    """The ``Simulation`` and run options of a large formation scenario (``keep_order``: whether
    the shape lets the tree allocation keep the survivors' order, see :func:`allocation_of`)."""
    from ..swarm.pattern import formation

    check_large(p)
    positions, leader_id = lattice(p["n"], p["step"], p["jitter"], p["seed"])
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

    return build_run(
        p,
        program,
        positions,
        metrics={**formation_metrics(leader_id, p["eps"]), "placed": placed},
        record=RECORD,
        spare=[leader_id],
        radius=radius_of(p),
    )


LARGE_METRICS = {
    **FORMATION_METRICS,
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


def large_scenario(
    name: str,
    summary: str,
    params: dict[str, Param],
    build: Callable[[dict[str, Any]], tuple[Any, dict[str, Any]]],
) -> Scenario:
    """The :class:`~.registry.Scenario` of a large formation: :data:`LARGE_METRICS`,
    :data:`LARGE_COLUMNS`, :func:`check_large`, 600 s, tags ``pattern`` and ``large``."""
    return Scenario(
        name=name,
        summary=summary,
        params=params,
        build=build,
        metrics=LARGE_METRICS,
        columns=LARGE_COLUMNS,
        check=check_large,
        duration=600.0,
        tags=("pattern", "large"),
    )
