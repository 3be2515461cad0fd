"""Experiments on top of the simulator: result storage (and, later, sweeps and reports)."""

from .storage import OutputError, Staging, check_target, jsonable, write_json

__all__ = ["OutputError", "Staging", "check_target", "jsonable", "write_json"]
