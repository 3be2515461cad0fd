"""Ready scenarios (the paper's and demos), one small module each; see :mod:`.registry`."""

from .registry import Param, Scenario, get, register, scenarios

__all__ = ["Param", "Scenario", "get", "register", "scenarios"]
