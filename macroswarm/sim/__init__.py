"""Simulation: fixed networks (:class:`Network`) and moving swarms (:class:`Simulation`).

Both run on the round runtime of :mod:`macroswarm.engine`; :class:`Schedule` (also reachable
as ``Rounds``, its former name) says when devices fire.
"""

from ..engine.schedule import Schedule
from . import deployments
from .environment import Alarms, Environment, Obstacles
from .faults import Failures
from .network import Network, NetworkState, RunResult
from .recording import Frame, Samples
from .result import ResultError, SimulationResult
from .simulation import Simulation
from .state import SimState, World

Rounds = Schedule  # the former name of the schedule type

__all__ = [
    "Alarms",
    "Environment",
    "Failures",
    "Frame",
    "Network",
    "NetworkState",
    "Obstacles",
    "ResultError",
    "Rounds",
    "RunResult",
    "Samples",
    "Schedule",
    "SimState",
    "Simulation",
    "SimulationResult",
    "World",
    "deployments",
]
