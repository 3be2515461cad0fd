"""The pattern-formation blocks (Sect. 4.7) in the paper's evaluation setup (Sect. 6).

    line(leader, distance, confidence)                     // o - o - x - o - o
    centeredCircle(leader, radius, confidence)
    rep(Point3D.Zero)(v => vShape(leader, v, distance, radius, confidence))

The paper's swarm: 49 drones on a 7×7 lattice (150 m step, ±12.5 m jitter), 200 m range,
20 km/h (5.5 m/s), the centre drone (id 24) the leader. Here every shape is oriented by the
leader's heading and approached with a speed proportional to the remaining distance; the
reference's rules — unit speed, distance gradient, and for the V each follower's *own*
previous velocity as heading, as in the listing above — are run alongside for comparison.
The error metric is the paper's: a drone is in formation when within ε = 2 × confidence of
``leader position + its slot``. Run: ``python examples/pattern_formation.py``.
"""

from __future__ import annotations

import math

import numpy as np

from macroswarm.core import ZERO, mid, rep
from macroswarm.sim import Simulation
from macroswarm.sim.world import deployments
from macroswarm.swarm.pattern import (
    Circle,
    Line,
    VShape,
    centered_circle,
    formation,
    line,
    v_shape,
)

LEADER, CONF, SPEED = 24, 1.0, 5.5
EPS = 2.0 * CONF
SHAPES = {"line": Line(20.0), "circle": Circle(60.0), "v": VShape(30.0, math.pi / 2)}
REFERENCE = {"approach": "unit", "metric": None, "max_speed": SPEED}


def programs():
    """The shape programs: ours (through the named blocks) and the reference's rules.

    Each returns ``{"velocity", "offset"}``: the offset is the slot the follower was given
    (the same for every variant: the formation the swarm should reach).
    """
    lead = lambda: mid() == LEADER  # noqa: E731
    ours = {
        "line": lambda: line(lead(), 20.0, CONF, max_speed=SPEED),
        "circle": lambda: centered_circle(lead(), 60.0, CONF, max_speed=SPEED),
        "v": lambda: v_shape(lead(), 30.0, math.pi / 2, CONF, max_speed=SPEED),
        "v_reference_unit": lambda: v_shape(lead(), 30.0, math.pi / 2, CONF, **REFERENCE),
        "v_reference_own_heading": lambda: rep(
            ZERO,
            lambda v: v_shape(lead(), 30.0, math.pi / 2, CONF, old_velocity=v, **REFERENCE),
        ),
    }
    out = {}
    for name, velocity in ours.items():
        shape = SHAPES[name.split("_")[0]]

        def program(velocity=velocity, shape=shape):
            return {"velocity": velocity(), "offset": formation(lead(), shape, CONF).offset}

        out[name] = program
    return out


def shape_metric(name: str, rel: np.ndarray) -> np.ndarray:
    """The paper's shape metric of the followers' offsets from the leader ``(B, N-1, 3)``."""
    if name == "line":
        return np.abs(rel[..., 1]).mean(-1)  # mean |y - y_leader|: 0
    if name == "circle":
        return np.linalg.norm(rel, axis=-1).mean(-1)  # mean distance: the radius
    c = -rel[..., 1] / np.maximum(np.linalg.norm(rel, axis=-1), 1e-9)  # vs. south
    return np.degrees(np.arccos(np.clip(c, -1, 1))).mean(-1)  # arm angle: opening / 2


def main(quick: bool = False) -> dict[str, float]:
    """Run every variant for 400 s on 2 replicas (60 s on 1 when ``quick``).

    Returns, per variant: ``<name>_in_slot`` (fraction of followers within ε of their slot at
    the end: 1 for ours), ``<name>_slot_error`` (mean distance from the slot, m) and, for the
    three shapes, ``<name>_shape`` (line: mean |y − y_leader| → 0 m; circle: mean distance
    to the leader → 60 m; V: mean arm angle → 45°).
    """
    duration, replicas = (60.0, 1) if quick else (400.0, 2)
    followers = np.arange(49) != LEADER
    out: dict[str, float] = {}
    for name, program in programs().items():
        sim = Simulation(
            program,
            deployments.grid((0, 0), (900, 900), step=150, jitter=12.5),
            replicas=replicas,
            radius=200.0,
            max_speed=SPEED,
        )
        res = sim.run(duration, record_every=duration, record=("offset",))
        p = res.positions[-1]
        rel = (p - p[:, LEADER : LEADER + 1])[:, followers]
        err = np.linalg.norm(rel - res.outputs["offset"][-1][:, followers], axis=-1)
        out[f"{name}_in_slot"] = float((err <= EPS).mean())
        out[f"{name}_slot_error"] = float(err.mean())
        if name in SHAPES:
            out[f"{name}_shape"] = float(shape_metric(name, rel).mean())
    return out


if __name__ == "__main__":
    for k, v in main().items():
        print(f"{k:34s} {v:10.3f}")
