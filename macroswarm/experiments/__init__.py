"""Experiments on top of the simulator: :func:`run_scenario` (run and save one scenario),
:func:`rerun` (repeat a saved run), the progress line and the JAX compilation cache."""

from .runs.run import RunConfigError, rerun, run_scenario

__all__ = ["RunConfigError", "rerun", "run_scenario"]
