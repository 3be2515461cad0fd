"""What the pattern-formation scenarios (line, circle, V) share: the paper's setup and metrics.

The swarm starts on the paper's 7×7 jittered lattice (150 m step, ±12.5 m jitter; ``size``
for the paper's 8×8 and 9×9); the centre device (id 24 for 7×7,
:func:`~._template.centre_id`) is the leader; the followers form a shape around it with
:func:`macroswarm.swarm.pattern.formation`. The defaults are the paper's text: 200 m range,
20 km/h (5.5 m/s) top speed; the artifact's values (350 m / 250 m range, ~1 m/s) are a
``--set`` away. ``noise_model`` chooses the perception noise: ``pair`` (a draw per neighbour
vector, the default) or ``position`` (the paper's: perceived positions; see
:mod:`macroswarm.sim.world.perception`).

Metrics. The paper's (Sect. 6.1, :mod:`macroswarm.metrics.paper`), from the true positions:

- ``errors``: the paper's error(t), the number of alive followers farther than ``eps`` from
  p*, the slot the block assigns with *perfect* communication (the leader's true position and
  heading, the slots re-allocated in id order among the alive followers);
- ``error_fraction``: ``errors`` over the alive followers, 0..1 (the paper's "error rate");
- one paper shape metric per scenario (V: ``alpha``, line: ``v_bar``, circle: ``rho_bar``).

Diagnostics (:func:`macroswarm.metrics.formation_metrics`, from the slot each follower holds,
recorded as the program's ``offset``: what the follower steers to, stale through lost
messages):

- ``in_slot``: fraction of the alive followers within ``eps`` of their held slot;
- ``slot_error``: mean distance of the alive followers from their held slot, metres;
- ``lost``: number of followers cut off from the leader (dead-reckoning);
- one shape measure per scenario (arm angle, line deviation, radius).

Recorded columns: ``offset`` (each device's slot offset from the leader, m; zero at the leader),
``lost`` (bool, dead-reckoning) and ``leader`` (bool, true at the leader device).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from ..core import ZERO, mid, mux, norm, rep, vec
from ..metrics import formation_metrics, paper, relative_to
from ._template import build_run, centre_id, lattice, n_devices, platform
from .registry import Param, Scenario

FORMATION: dict[str, Param] = {
    "confidence": Param(1.0, "a follower stops this close to its slot, m", float, min=0.0),
    "eps": Param(
        2.0,
        "errors (and in_slot) count followers farther than (within) eps of their slot, m",
        float,
        min=0,
    ),  # fmt: skip
    "approach": Param(
        "proportional",
        "'proportional' (P-controller + leader feed-forward) or 'unit' (the reference)",
        str,
        choices=("proportional", "unit"),
    ),
    "gain": Param(0.5, "proportional gain, 1/s", float, min=0.0),
    "allocation": Param(
        "id", "slot allocation: 'id' (reference) or 'distance'", str, choices=("id", "distance")
    ),
    "leader_speed": Param(0.0, "the leader's speed, m/s", float, min=0.0),
    "leader_heading": Param(90.0, "the leader's heading, degrees from +x", float),
}
"""The parameters of the formation block and its leader, declared once (the large formations
pick some of them)."""


def common_params(**defaults: Any) -> dict[str, Param]:
    """The parameters every formation scenario takes: the platform's at the paper's values
    (lattice, range, top speed; a step or a range below 1 m refused) and :data:`FORMATION`;
    ``defaults`` replaces some defaults (e.g. ``max_speed=3.0``)."""
    params = platform(
        "size", "step", "jitter", "radius", "max_speed",
        step=150.0, jitter=12.5, radius=200.0, max_speed=5.5,
    )  # fmt: skip
    params.update(FORMATION)
    params.update(
        platform(
            "failure_fraction",
            "failure_at",
            "loss",
            "noise",
            "noise_model",
            "record_every",
            record_every=5.0,
        )  # fmt: skip
    )
    params["step"] = replace(params["step"], min=1.0)
    params["radius"] = replace(params["radius"], min=1.0)
    unknown = sorted(set(defaults) - set(params))
    if unknown:
        raise KeyError(f"common_params: no parameter(s) {unknown}; known: {sorted(params)}")
    for k, v in defaults.items():
        params[k] = replace(params[k], default=v)
    return params


def leader_velocity(p: dict[str, Any]) -> np.ndarray:
    """The leader's constant velocity from ``leader_speed`` and ``leader_heading``."""
    t = math.radians(p["leader_heading"])
    return p["leader_speed"] * vec(math.cos(t), math.sin(t))


def formation_program(p: dict[str, Any], shape: Any, own_heading: bool = False) -> Callable:
    """The aggregate program: ``formation`` of ``shape`` around the centre device
    (:func:`~._template.centre_id`).

    Returns ``{"velocity", "offset", "lost", "leader"}``. With ``own_heading`` every device
    orients the slots by its own previous velocity (the reference's ``vShape`` listing).
    """
    from ..swarm.pattern import distance_based, formation, id_based

    lv = leader_velocity(p)
    lead_id = centre_id(p)
    options = {
        "allocation": id_based if p["allocation"] == "id" else distance_based,
        "approach": p["approach"],
        "max_speed": p["max_speed"],
        "gain": p["gain"],
        # the id universe is the lattice, not the field's width: on a device N = 1
        "n_ids": n_devices(p),
    }

    def program() -> dict[str, Any]:
        leader = mid() == lead_id
        v_lead = mux(leader, lv, ZERO)
        if own_heading:

            def step(state: tuple) -> tuple:
                st = formation(
                    leader, shape, p["confidence"], v_lead, old_velocity=state[0], **options
                )
                return st.velocity, st.offset, st.lost

            velocity, offset, lost = rep((ZERO, ZERO, False), step)
        else:
            st = formation(leader, shape, p["confidence"], v_lead, **options)
            velocity, offset, lost = st.velocity, st.offset, st.lost
        return {"velocity": velocity, "offset": held_slot(offset), "lost": lost, "leader": leader}

    return program


def held_slot(offset: Any) -> Any:
    """``offset`` (the slot this round, zero where the follower heard no slot), held from the
    last round that had one: the slot a follower keeps steering to through lost messages.

    The paper's error compares a drone with its desired position p* ("computed with a perfect
    communication"): a follower without news this round is still compared with its slot, not
    with the leader's own position. Zero until a first slot.
    """
    return rep(ZERO, lambda prev: mux(norm(offset) > 0.0, offset, prev))


def relative(frame: Any) -> Any:
    """``(B, N, 3)`` every device's true position relative to the leader (the centre of the
    recorded ``size`` × ``size`` lattice, N = size²), m."""
    size = math.isqrt(frame.positions.shape[1])
    return relative_to(frame, centre_id({"size": size}))


FORMATION_METRICS = {
    "in_slot": "diagnostic: fraction of the followers within eps of the slot they hold "
    "(leader position + recorded offset), 0..1",
    "slot_error": "diagnostic: mean distance of the followers from the slot they hold "
    "(leader position + recorded offset), m",
    "lost": "number of devices cut off from the leader (moving by dead reckoning)",
}
"""What the formation metrics mean (for ``macroswarm list -v``)."""

PAPER_METRICS = {
    "errors": "the paper's error(t): alive followers farther than eps from p*, the slot "
    "assigned with perfect communication from the leader's true position and heading",
    "error_fraction": "errors / alive followers, 0..1 (the paper's error rate)",
}
"""What the paper's error metrics mean (the ready formation scenarios, not the large ones)."""

FORMATION_COLUMNS = {
    "offset": "the device's slot relative to the leader (device 24), m: offset_x, offset_y, "
    "offset_z (zero for the leader)",
    "lost": "whether the device is cut off from the leader (true/false)",
    "leader": "whether the device is the formation's leader (true/false; device 24)",
}
"""What the formation scenarios record in samples.parquet."""

RECORD = ("offset", "lost", "leader")
"""The outputs every formation scenario records."""


def paper_metrics(
    p: dict[str, Any], shape: Any, leader: int, paper_metric: tuple[str, Callable] | None = None
) -> dict[str, Callable]:
    """The paper's metrics of a formation of ``shape`` around ``leader``: ``errors`` and
    ``error_fraction`` (ε = ``eps`` m; p* oriented by the leader's true velocity, or while it
    stands still by the heading its block uses: ``leader_velocity``'s, north when zero) and
    ``paper_metric = (name, fn)`` if given.

    p* is the slot the block assigns with ``allocation="id"`` (the reference's and the
    default; every study of ``macroswarm reproduce`` uses it): the follower's rank in id order
    among the followers the leader collects, which with perfect communication are the alive
    ones, and ``shape(rank, count, heading)`` — :func:`~macroswarm.swarm.pattern.formation`'s
    own call. With ``allocation="distance"`` the block's ranks come from where the followers
    were when the membership last changed, which one frame does not hold: ``errors`` still
    counts against the id-order slots there, so read the held-slot ``in_slot`` instead."""
    v = leader_velocity(p)
    speed = float(np.linalg.norm(v))
    still = np.asarray(v / speed if speed > 0 else (0.0, 1.0, 0.0), float)
    out: dict[str, Callable] = {
        "errors": paper.make_formation_error(shape, leader, p["eps"], default_heading=still),
        "error_fraction": paper.make_error_fraction(shape, leader, p["eps"], default_heading=still),
    }
    if paper_metric is not None:
        out[paper_metric[0]] = paper_metric[1]
    return out


def build_formation(
    p: dict[str, Any],
    shape: Any,
    shape_metric: tuple[str, Callable],
    own_heading: bool = False,
    paper_metric: tuple[str, Callable] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """The ``Simulation`` and the run options of a formation scenario: ``shape`` around the
    centre device, :func:`~macroswarm.metrics.formation_metrics` with ``shape_metric`` (the
    held-slot diagnostics) and :func:`paper_metrics` with ``paper_metric``."""
    leader = centre_id(p)
    metrics = formation_metrics(leader, p["eps"], shape_metric)
    metrics.update(paper_metrics(p, shape, leader, paper_metric))
    return build_run(
        p,
        formation_program(p, shape, own_heading),
        lattice(p),
        metrics=metrics,
        record=RECORD,
        spare=[leader],
    )


def formation_scenario(
    name: str,
    summary: str,
    params: dict[str, Param],
    build: Callable[[dict[str, Any]], tuple[Any, dict[str, Any]]],
    shape_metric: tuple[str, str],
    paper_metric: tuple[str, str] | None = None,
) -> Scenario:
    """The :class:`~.registry.Scenario` of a formation: :data:`FORMATION_METRICS` and the
    shape metric (its name and meaning), :data:`PAPER_METRICS` and the paper's shape metric
    (its name and meaning), :data:`FORMATION_COLUMNS`, 600 s, tag ``pattern``."""
    name_, text = shape_metric
    extra = dict([paper_metric]) if paper_metric is not None else {}
    return Scenario(
        name=name,
        summary=summary,
        params=params,
        build=build,
        metrics={**FORMATION_METRICS, name_: text, **PAPER_METRICS, **extra},
        columns=FORMATION_COLUMNS,
        duration=600.0,
        tags=("pattern",),
    )
