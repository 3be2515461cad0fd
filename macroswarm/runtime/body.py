"""Bodies: what a device perceives of itself and how it moves.

A :class:`Body` is the platform under the aggregate program: a position provider, a velocity
actuator, named sensors and named actuators. The runtime calls it once per round:
``position()`` and ``sensors()`` before evaluating, ``set_velocity(v, hold)`` and
``actuate(name, value)`` after. A real platform implements the same four methods (see
docs/runtime.md for a MAVLink adapter); :class:`SimulatedBody` implements them with the
simulator's kinematics, for local swarms and tests.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np


class Body(Protocol):
    """The platform of one device."""

    def position(self) -> np.ndarray:
        """``(3,)`` where the device perceives itself, m (any fixed frame shared by the swarm:
        local ENU metres from a common origin)."""
        ...

    def velocity(self) -> np.ndarray:
        """``(3,)`` the velocity currently applied, m/s (the ``velocity`` sensor)."""
        ...

    def sensors(self) -> dict[str, np.ndarray]:
        """Named sensor readings (what ``sense(name)`` returns), each an array ``(...)``."""
        ...

    def set_velocity(self, velocity: np.ndarray, hold: float) -> None:
        """Apply the velocity goal ``(3,)`` m/s for ``hold`` seconds (then stop unless a new
        goal arrives: round-based actuation)."""
        ...

    def actuate(self, name: str, value: np.ndarray) -> None:
        """Apply the named actuator's value (round-based: valid until the next round)."""
        ...


class SimulatedBody:
    """A point mass moved in real time like the simulator moves a device.

    The velocity goal is clamped to ``max_speed`` (the direction kept) and integrated,
    ``p ← p + v·Δt``, over the wall-clock time that passes, until it expires ``hold`` seconds
    after it was set. The perceived position has Gaussian noise of σ = ``noise`` per axis (in
    the plane for planar bodies); the true position (``true_position``) is what moves.

    Args:
        position: ``(2,)`` or ``(3,)`` start, m.
        max_speed: m/s.
        noise: σ of the perceived position, m.
        seed: seed of the noise.
        sensors: constant named sensor values.
        clock: seconds (monotonic); defaults to ``time.monotonic``.
    """

    def __init__(
        self,
        position: Any,
        *,
        max_speed: float = 1.0,
        noise: float = 0.0,
        seed: int = 0,
        sensors: dict[str, Any] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        p = np.asarray(position, dtype=float).reshape(-1)
        if p.shape not in ((2,), (3,)) or not np.all(np.isfinite(p)):
            raise ValueError(f"position must be 2 or 3 finite numbers (metres), got {position!r}")
        if not (max_speed >= 0 and np.isfinite(max_speed)):
            raise ValueError(f"max_speed must be a speed >= 0 m/s, got {max_speed}")
        if not noise >= 0:
            raise ValueError(f"noise must be a standard deviation >= 0 m, got {noise}")
        self.planar = p.shape == (2,) or p[2] == 0.0
        self._p = np.concatenate([p, [0.0]]) if p.shape == (2,) else p.copy()
        self.max_speed = float(max_speed)
        self.noise = float(noise)
        self.rng = np.random.default_rng(seed)
        self.clock = clock
        self._v = np.zeros(3)
        self._t = clock()
        self._until = self._t
        self._sensors = {k: np.asarray(v) for k, v in (sensors or {}).items()}
        self.actuators: dict[str, np.ndarray] = {}

    def _advance(self) -> float:
        now = self.clock()
        run = max(0.0, min(now, self._until) - self._t)
        self._p = self._p + self._v * run
        self._t = now
        if now >= self._until:
            self._v = np.zeros(3)
        return now

    def true_position(self) -> np.ndarray:
        """``(3,)`` where the body really is, m."""
        self._advance()
        return self._p.copy()

    def position(self) -> np.ndarray:
        p = self.true_position()
        if self.noise > 0:
            axes = np.array([1.0, 1.0, 0.0 if self.planar else 1.0])
            p = p + self.noise * axes * self.rng.standard_normal(3)
        return p

    def velocity(self) -> np.ndarray:
        self._advance()
        return self._v.copy()

    def sensors(self) -> dict[str, np.ndarray]:
        return dict(self._sensors)

    def set_velocity(self, velocity: np.ndarray, hold: float) -> None:
        now = self._advance()
        v = np.asarray(velocity, dtype=float).reshape(3)
        v = np.where(np.isfinite(v), v, 0.0)
        if self.planar:
            v = v * np.array([1.0, 1.0, 0.0])
        s = float(np.sqrt((v * v).sum()))
        if s > self.max_speed:
            v = v * (self.max_speed / s)
        self._v = v
        self._until = now + max(0.0, hold)

    def actuate(self, name: str, value: np.ndarray) -> None:
        self.actuators[name] = np.asarray(value)
