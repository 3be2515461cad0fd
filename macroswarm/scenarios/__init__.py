"""Ready scenarios (the paper's and demos), one small module each, all built from one template
(:mod:`._template`: the platform parameters and the builder); see :mod:`.registry`."""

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
