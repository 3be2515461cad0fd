"""Actuation: from the program's goals to motion (paper Sect. 4.2).

The program returns a velocity goal (m/s) and optionally named actuators. A goal is set by the
round that computed it and applied by the platform every tick while it is valid:

* ``"round"`` (round-based): valid for one round period (``1 / rate`` s) after the round that set
  it, then zero — a device whose rounds stop, stops;
* ``"long"`` (long-standing): valid until the device's next round revises it.

Velocities are clamped to the maximum speed (the direction is kept; a goal that is NaN or inf is
not applied, counted in the run's stats and reported once per run) and integrated every tick:
``p ← p + v · dt``. Removed devices do not move.
"""

from __future__ import annotations

from typing import Any

import numpy as np

MODES = ("round", "long")


def check_velocity(v: Any, b: int, n: int) -> None:
    """Raise a ValueError unless ``v`` (an array or a shape struct) is ``(B, N, 3)``."""
    shape = tuple(getattr(v, "shape", ()))
    if shape != (b, n, 3):
        raise ValueError(
            f"the program's velocity must be a vector field of shape (B, N, 3) = ({b}, {n}, 3), "
            f"got shape {shape}; return e.g. normalize(v) * speed, or a dict "
            "{'velocity': ..., 'other output': ...}"
        )
    if not np.issubdtype(np.dtype(v.dtype), np.floating):
        raise ValueError(f"the program's velocity must be a float field, got dtype {v.dtype}")


def clamp_checked(xp: Any, v: Any, max_speed: Any) -> tuple[Any, Any]:
    """``v`` ``(B, N, 3)`` with norms above ``max_speed`` ``(B,)`` scaled down to it, and the
    ``(B, N)`` devices whose goal was not finite (NaN or inf: zeroed).

    The norm does not overflow: where ``vx² + vy² + vz²`` is not representable (components
    above ~1e154) it is computed from the components divided by the largest one, so a goal of
    ``1e160`` m/s moves at the maximum speed, in its direction.
    """
    with np.errstate(over="ignore", invalid="ignore"):  # (numpy: overflow handled below)
        return _clamp(xp, v, max_speed)


def _clamp(xp: Any, v: Any, max_speed: Any) -> tuple[Any, Any]:
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    finite = xp.isfinite(x) & xp.isfinite(y) & xp.isfinite(z)
    s2 = x**2 + y**2 + z**2
    speed = xp.sqrt(s2)
    huge = finite & ~xp.isfinite(s2)
    m = xp.maximum(xp.maximum(xp.abs(x), xp.abs(y)), xp.abs(z))
    m = xp.where(huge, m, 1.0)
    speed = xp.where(huge, m * xp.sqrt((x / m) ** 2 + (y / m) ** 2 + (z / m) ** 2), speed)
    top = max_speed[:, None]
    scale = xp.where(speed > top, top / xp.where(speed > 0, speed, 1.0), 1.0)
    out = v * scale[..., None]
    return xp.where(finite[..., None], out, 0.0), ~finite


def clamp(xp: Any, v: Any, max_speed: Any) -> Any:
    """``v`` ``(B, N, 3)`` with norms above ``max_speed`` ``(B,)`` scaled down to it (NaN/inf
    goals zeroed; see :func:`clamp_checked`)."""
    return clamp_checked(xp, v, max_speed)[0]


def valid_goal(xp: Any, mode: str, last_round: Any, t: Any, period: Any, dt: float) -> Any:
    """``(B, N)`` devices whose last goal still applies at time ``t``."""
    if mode == "long":
        return last_round > -np.inf
    return (t - last_round) < period[:, None] - 1e-9 * dt


def hold(xp: Any, value: Any, ok: Any) -> Any:
    """``value`` where ``ok`` ``(B, N)``, else zero (false for booleans)."""
    m = ok.reshape(ok.shape + (1,) * (value.ndim - 2))
    return xp.where(m, value, xp.zeros((), value.dtype))


def integrate(xp: Any, pos: Any, v: Any, dt: float) -> Any:
    """Positions after one tick: ``pos + v · dt``."""
    return pos + v * dt
