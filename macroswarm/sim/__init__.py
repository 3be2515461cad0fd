"""Simulation: fixed networks (:class:`Network`) and moving swarms."""

from .network import Network, RunResult

__all__ = ["Network", "RunResult"]
