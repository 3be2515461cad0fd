"""Simulation: fixed networks (:class:`Network`) and moving swarms (:class:`Simulation`).

Both run on the round runtime of :mod:`macroswarm.engine`; :class:`Schedule` says when devices
fire. What a metric sees at a sample, :class:`~macroswarm.metrics.Frame`, is in
:mod:`macroswarm.metrics`.
"""

from ..engine.schedule import Schedule
from .driver.network import Network, NetworkState, RunResult
from .driver.simulation import Simulation
from .driver.state import SimState, World
from .recording.recorder import Samples
from .recording.result import ResultError, SimulationResult
from .world import deployments
from .world.environment import Alarms, Environment, Obstacles
from .world.faults import Failures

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
