"""Pictures of runs: :func:`save_trace` draws trajectories as a PNG (matplotlib, Agg)."""

from .trace import save_trace

__all__ = ["save_trace"]
