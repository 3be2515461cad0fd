"""Ready scenarios (the paper's and demos), one small module each; see :mod:`.registry`."""

from .registry import (
    ENTRY_POINTS,
    RUN_SETTINGS,
    Param,
    Scenario,
    find,
    get,
    load_errors,
    parse_sets,
    register,
    scenarios,
    source,
)

__all__ = [
    "ENTRY_POINTS",
    "RUN_SETTINGS",
    "Param",
    "Scenario",
    "find",
    "get",
    "load_errors",
    "parse_sets",
    "register",
    "scenarios",
    "source",
]
