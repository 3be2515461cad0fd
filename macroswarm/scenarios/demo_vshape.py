"""``demo-vshape``: 49 drones form a V behind a leader that flies a straight line.

The showcase that ``macroswarm demo`` runs: the library's V
(:func:`macroswarm.swarm.pattern.formation` with a :class:`~macroswarm.swarm.pattern.VShape`,
the same block as the ``v-shape`` scenario) on the paper's 7×7 jittered lattice (step 150 m,
jitter ±12.5 m, communication range 200 m). The centre device (id 24) is the leader and flies
at constant heading and speed (1 m/s, north); the 48 followers (top speed 3 m/s) take the
slots of a V behind it, arms ``opening`` degrees apart, ``spacing`` metres between slots, and
keep it while the leader flies.

How the block works (see ``docs/blocks.md``): a hop-count gradient from the leader; every
device learns *leader − me* by summing hop vectors along it; ``C`` collects the follower ids at
the leader, which holds them a few seconds (the collection tree changes as the drones move);
one broadcast sends back the membership with the leader's heading, velocity and clock; every
device ranks the followers by id, takes the slot of its rank, oriented by the **leader's**
heading, and moves with the leader's velocity plus a proportional correction toward it.

Parameters and metrics are those of ``v-shape`` (``in_slot``, ``slot_error``, ``lost``,
``arm_angle``; see :mod:`._formation`), with the demo's defaults: the leader flies at 1 m/s,
the followers correct at gain 0.2 /s up to 3 m/s, and ``in_slot`` counts followers within 5 m.
"""

from __future__ import annotations

from .registry import Scenario, register
from .swarm_vshape import SCENARIO as SCENARIO_VSHAPE
from .swarm_vshape import build, vshape_params

params = vshape_params(leader_speed=1.0, max_speed=3.0, gain=0.2, eps=5.0)
params.pop("failure_fraction")
params.pop("failure_at")


def build_demo(p: dict) -> tuple:
    """Simulation and run options: the ``v-shape`` build, no failures, leader heading."""
    return build({**p, "failure_fraction": 0.0, "failure_at": 0.0, "orient": "leader"})


SCENARIO = register(
    Scenario(
        name="demo-vshape",
        summary="49 drones form a V behind a moving leader (the library's V block)",
        params=params,
        build=build_demo,
        metrics=SCENARIO_VSHAPE.metrics,
        columns=SCENARIO_VSHAPE.columns,
        duration=600.0,
        tags=("demo",),
    )
)
