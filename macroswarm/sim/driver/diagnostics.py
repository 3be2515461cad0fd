"""What a run warns a person about once it has run: velocity goals that were not finite, and
positions so far from the origin that a step of ``max_speed · dt`` is lost in float64."""

from __future__ import annotations

import warnings

import numpy as np

from .state import SimState


def warn_nonfinite(final: SimState, dt: float) -> None:
    """Warn once (RuntimeWarning) when velocity goals were NaN or infinite: how many, the
    first tick, replica and devices (per replica in ``stats['nonfinite_velocities']``)."""
    total = int(final.counters.nonfinite.sum())
    if total == 0:
        return
    bt = np.where(final.counters.bad_tick >= 0, final.counters.bad_tick, np.iinfo(np.int64).max)
    r = int(np.argmin(bt))
    t = int(final.counters.bad_tick[r])
    ids = np.flatnonzero(final.counters.bad[r]).tolist()
    shown = ", ".join(map(str, ids[:10])) + (", ..." if len(ids) > 10 else "")
    warnings.warn(
        f"{total} velocity goal(s) were NaN or infinite and were not applied (the devices "
        f"stood still for those rounds); the first at tick {t} (t = {t * dt:g} s), "
        f"replica {r}, device(s) {shown}. Per replica: stats['nonfinite_velocities'].",
        RuntimeWarning,
        stacklevel=3,
    )


def warn_resolution(positions: np.ndarray, max_speed: np.ndarray, dt: float, when: str) -> None:
    """Warn (RuntimeWarning) when ``positions`` ``(B, N, 3)`` m are so large that float64
    cannot resolve a tenth of a step of ``max_speed`` ``(B,)`` m/s × ``dt`` s there."""
    step = max_speed * dt
    mag = np.abs(positions).reshape(len(step), -1).max(axis=1)
    bad = (step > 0) & (mag * np.finfo(np.float64).eps > step / 10)
    if bad.any():
        r = int(np.argmax(bad))
        warnings.warn(
            f"{when} positions reach |x| = {mag[r]:.3g} m (replica {r}), where float64 "
            f"resolves only {mag[r] * np.finfo(np.float64).eps:.3g} m: a step of max_speed·dt "
            f"= {step[r]:.3g} m is not representable there (motion is lost or rounded). "
            "Move the origin closer to the swarm.",
            RuntimeWarning,
            stacklevel=3,
        )
