"""``line``: the followers line up through the leader (MacroSwarm ``line``, paper Sect. 6).

The paper's block-verification setup (see :mod:`._formation`): followers in id order fill the
left half and the right half of a line along x, ``spacing`` metres apart.

Metrics (see :mod:`._formation`): the paper's ``errors``, ``error_fraction`` and ``v_bar``
(its v̄(t), the mean ``|y − y_leader|`` of the alive followers, metres; 0 once formed); the
diagnostics ``in_slot``, ``slot_error``, ``lost`` and ``line_deviation`` (the same mean
``|y − y_leader|``, kept under its old name). Recorded:
``offset`` (slot offset, m), ``lost`` and ``leader`` (true at the leader device).
"""

from __future__ import annotations

from typing import Any

from ..metrics import paper
from ._formation import (
    build_formation,
    common_params,
    formation_scenario,
    relative,
)
from ._template import centre_id
from .registry import Param, register


def line_deviation(frame: Any, xp: Any) -> Any:
    """Metric: ``|y − y_leader|`` of every device, metres."""
    return xp.abs(relative(frame)[..., 1])


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    from ..swarm.pattern import Line

    v_bar = ("v_bar", paper.make_vertical_variation(centre_id(p)))
    return build_formation(
        p, Line(p["spacing"]), ("line_deviation", line_deviation), paper_metric=v_bar
    )


params = common_params()
params["spacing"] = Param(20.0, "distance between neighbours on the line, m", float, min=0.0)

SCENARIO = register(
    formation_scenario(
        "line",
        "followers line up through the leader (pattern formation, line)",
        params,
        build,
        ("line_deviation", "mean |y - y_leader| of the followers, m (0 once formed)"),
        ("v_bar", "the paper's v_bar(t): mean |y - y_leader| of the followers, m (0 once formed)"),
    )
)
