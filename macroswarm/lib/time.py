"""Time: countdown timers and periodic impulses, on each device's own clock (``delta_time``).

ScaFi names: ``T`` / ``timer`` → :func:`timer`, ``impulsesEvery`` → :func:`impulses_every`.
"""

from __future__ import annotations

from ..core import Field, delta_time, mux, rep


def timer(duration: float) -> Field:
    """Seconds left of a countdown that starts at ``duration`` and stops at 0 (ScaFi ``T``)."""
    d = float(duration)
    return rep(d, lambda t: mux(t - delta_time() > 0.0, t - delta_time(), 0.0))


def timer_expired(duration: float) -> Field:
    """True once ``duration`` seconds have passed since the device started this code."""
    return timer(duration) <= 0.0


def impulses_every(period: float) -> Field:
    """True in the first round and then once every ``period`` seconds (``impulsesEvery``)."""
    p = float(period)
    if not p > 0:
        raise ValueError(f"impulses_every: period must be > 0 seconds, got {period}")

    def tick(state: tuple) -> tuple:
        elapsed, _ = state
        e = elapsed + delta_time()
        fire = e >= p
        return (mux(fire, 0.0, e), fire)

    return rep((p, False), tick)[1]
