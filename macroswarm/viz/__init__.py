"""Pictures of runs: :func:`save_trace` draws trajectories as a PNG (matplotlib, Agg);
:func:`save_run_trace` draws one replica of a result folder, reading only what it draws."""

from .trace import read_replica, save_run_trace, save_trace, world_of

__all__ = ["read_replica", "save_run_trace", "save_trace", "world_of"]
