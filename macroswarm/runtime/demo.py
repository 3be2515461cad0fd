"""Small programs for devices (``macroswarm device --program macroswarm.runtime.demo:NAME``).

Each is an ordinary aggregate program: the same object runs in the simulator.
"""

from __future__ import annotations

from typing import Any

from ..core import mid
from ..lib import broadcast
from ..lib import gradient as _gradient
from ..scenarios import _runtime

SOURCE = 0
"""The id of the source of :func:`gradient` and :func:`gradient_broadcast`."""


def gradient() -> Any:
    """Distance from device :data:`SOURCE` along the neighbourhood (metres, ``nbr_range``)."""
    return _gradient(mid() == SOURCE)


def gradient_broadcast() -> dict[str, Any]:
    """``{"distance": gradient from SOURCE, "value": the source's id × 10 + 7, broadcast}``."""
    src = mid() == SOURCE
    d = _gradient(src)
    return {"distance": d, "value": broadcast(src, mid() * 10 + 7)}


# -- a small line formation, as a scenario object for ``swarm-local`` -------------------------
# built in the scenarios layer (it needs the simulator, which the runtime does not import)
LINE = _runtime.LINE
"""``swarm-local 6 macroswarm.runtime.demo:LINE``: six devices line up through device 0."""
LINE_LEADER = _runtime.LINE_LEADER
"""The leader of :data:`LINE`: device 0."""
line_program = _runtime.line_program
