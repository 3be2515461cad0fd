"""Simulation: fixed networks (:class:`Network`) and moving swarms (:class:`Simulation`).

Both run on the round runtime of :mod:`macroswarm.engine`; :class:`Schedule` says when devices
fire. What a metric sees at a sample, :class:`~macroswarm.metrics.Frame`, is in
:mod:`macroswarm.metrics`.
"""

from ..engine.schedule import Schedule
from . import deployments
from .environment import Alarms, Environment, Obstacles
from .faults import Failures
from .network import Network, NetworkState, RunResult
from .recording import Samples
from .result import ResultError, SimulationResult
from .simulation import Simulation
from .state import SimState, World

__all__ = [
    "Alarms",
    "Environment",
    "Failures",
    "Network",
    "NetworkState",
    "Obstacles",
    "ResultError",
    "RunResult",
    "Samples",
    "Schedule",
    "SimState",
    "Simulation",
    "SimulationResult",
    "World",
    "deployments",
]
