"""``v-shape``: the followers form a V behind the leader (MacroSwarm ``vShape``, paper Sect. 6).

The paper's block-verification setup (see :mod:`._formation`): 7×7 jittered lattice, leader in
the centre, V of ``spacing`` metres per slot and ``opening`` degrees **between the arms**,
oriented by the leader's heading (north while it stands still). ``sweep`` sets the V by the
paper's own parameter instead (its "V-shapes of 30°, 60°, 120°"; ScaFi ``vShape``'s
``radius``): each arm lies ``sweep / 2`` behind the line perpendicular to the leader's heading,
so the arms are ``180° − sweep`` apart (``--set sweep=30`` is a 150° V). ``arms`` chooses how
followers go on the arms (the reference's ``halves``, default, or ``alternating`` ranks).
``orient=own`` reproduces the paper's listing, where every follower orients the V by its own
previous velocity (it never forms).

Metrics (see :mod:`._formation`): the paper's ``errors``, ``error_fraction`` and ``alpha``
(its α(t), degrees: the mean angle of the followers seen from the leader, from the line
perpendicular to its heading, both arms folded alike: ``sweep / 2`` once formed,
:func:`macroswarm.metrics.paper.make_v_angle`); the diagnostics ``in_slot``, ``slot_error``,
``lost`` and ``arm_angle``, the mean angle (degrees) between a follower's offset from the
leader and the leader's backward heading: half the opening once formed. Recorded: ``offset``,
``lost``, ``leader``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..metrics import length, paper
from ._formation import (
    build_formation,
    common_params,
    formation_scenario,
    leader_velocity,
    relative,
)
from ._template import centre_id
from .registry import Param, register


def arm_angle(heading: np.ndarray):
    """Metric: angle between each device's offset from the leader and ``-heading``, degrees."""
    back = -np.asarray(heading, dtype=float)

    def fn(frame: Any, xp: Any) -> Any:
        r = relative(frame)
        n = length(r, xp)
        c = (r * xp.asarray(back)).sum(axis=-1) / xp.maximum(n, 1e-9)
        return xp.degrees(xp.arccos(xp.clip(c, -1.0, 1.0)))

    return fn


def v_of(p: dict[str, Any]) -> Any:
    """The :class:`~macroswarm.swarm.pattern.VShape` of the parameters (``sweep`` wins)."""
    from ..swarm.pattern import VShape

    if p.get("sweep") is not None:
        return VShape.from_sweep(p["spacing"], math.radians(p["sweep"]), p["arms"])
    return VShape(p["spacing"], math.radians(p["opening"]), p["arms"])


def vshape_params(**defaults: Any) -> dict[str, Param]:
    """The parameters of a V scenario (``common_params`` plus the V's own)."""
    from ..swarm.pattern import ARMS, DEFAULT_ARMS

    params = common_params(**defaults)
    params.update(
        {
            "spacing": Param(30.0, "distance between slots of an arm, m", float, min=0.0),
            "opening": Param(90.0, "angle between the arms, degrees", float, min=0.0, max=180.0),
            "sweep": Param(
                None,
                "instead of opening, the paper's V angle (ScaFi radius), degrees: arms "
                "180 - sweep apart (default: unset, opening is used)",
                float,
                min=0.0,
                max=180.0,
            ),
            "arms": Param(
                DEFAULT_ARMS,
                "which follower on which arm: 'alternating' ranks or the reference's 'halves'",
                str,
                choices=ARMS,
            ),
        }
    )
    return params


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    v = leader_velocity(p)
    speed = float(np.linalg.norm(v))
    heading = v / speed if speed > 0 else np.array([0.0, 1.0, 0.0])
    alpha = ("alpha", paper.make_v_angle(centre_id(p)))
    return build_formation(
        p, v_of(p), ("arm_angle", arm_angle(heading)), p["orient"] == "own", alpha
    )


params = vshape_params()
params["orient"] = Param(
    "leader",
    "orient by the 'leader' heading or by each follower's 'own' velocity (reference)",
    str,
    choices=("leader", "own"),
)

SCENARIO = register(
    formation_scenario(
        "v-shape",
        "followers form a V behind the leader (pattern formation, vShape)",
        params,
        build,
        (
            "arm_angle",
            "mean angle between a follower's offset from the leader and the leader's "
            "backward heading, degrees (half the opening once formed)",
        ),
        (
            "alpha",
            "the paper's alpha(t): mean angle of the followers seen from the leader, measured "
            "from the perpendicular to its heading, degrees (sweep / 2 once formed)",
        ),
    )
)
