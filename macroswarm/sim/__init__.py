"""Simulation: fixed networks (:class:`Network`) and moving swarms (:class:`Simulation`)."""

from . import deployments
from .environment import Alarms, Environment, Obstacles
from .faults import Failures
from .network import Network, RunResult
from .recording import Frame, SimulationResult
from .rounds import Rounds
from .simulation import Simulation

__all__ = [
    "Alarms",
    "Environment",
    "Failures",
    "Frame",
    "Network",
    "Obstacles",
    "Rounds",
    "RunResult",
    "Simulation",
    "SimulationResult",
    "deployments",
]
