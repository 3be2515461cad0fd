"""Ready scenarios (the paper's and demos), one small module each; see :mod:`.registry`."""

from .registry import RUN_SETTINGS, Param, Scenario, get, load_errors, register, scenarios

__all__ = ["RUN_SETTINGS", "Param", "Scenario", "get", "load_errors", "register", "scenarios"]
