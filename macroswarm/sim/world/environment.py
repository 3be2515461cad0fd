"""The world around the devices: static obstacles and points of interest (alarms).

An :class:`Environment` is a set of components; each adds named sensors, may read named
actuators, and may keep a state that changes over time (per replica):

* :class:`Obstacles` — static discs; sensor ``obstacles`` ``(B, N, M, 3)``: the vector from the
  device to the nearest point of each obstacle's edge (a short vector toward the centre when the
  device is inside), and ``obstacles_mask`` ``(B, N, M)``: true for the obstacles within the
  sensing range.
* :class:`Alarms` — points that appear over time (a spawn process) and are switched off by a
  device's ``heal`` actuator (the rescue scenario). Sensors ``danger`` ``(B, N)`` (an active alarm
  is within ``sense_radius``), ``danger_position`` and ``danger_vector`` ``(B, N, 3)`` (the nearest
  such alarm, zero when none). A device whose ``heal`` actuator is true deactivates every active
  alarm within ``heal_radius``.

Metric functions see the environment's state in ``frame.env``: ``alarms_active`` ``(B, A)``,
``alarms_position`` ``(B, A, 3)``, ``alarms_spawned`` ``(B, A)``, ``alarms_healed_at`` ``(B, A)``.
Spawn positions are counter-based draws of (replica seed, alarm index): the same whatever the
batch.

Example:
    >>> env = Environment(
    ...     obstacles=Obstacles([(300, 300), (600, 500)], radii=40, sensing_range=70),
    ...     alarms=Alarms(every=83.0, box=((125, 125), (875, 875)), until=3000.0),
    ... )
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...core.random import stable_hash, uniform
from ...engine.checks import finite_float, positive_int
from ...files import jsonable


class Component:
    """Base class of an environment component (sensors, actuators, state)."""

    sensor_names: tuple[str, ...] = ()
    actuator_names: tuple[str, ...] = ()
    name = "component"

    def resolve(self, seeds: np.ndarray, n: int, duration: float) -> dict[str, np.ndarray]:
        """Static per-replica arrays (numpy) for a run of ``duration`` seconds."""
        return {}

    def init(self, xp: Any, static: dict[str, Any]) -> dict[str, Any]:
        """The state at time 0."""
        return {}

    def sense(
        self, xp: Any, static: dict[str, Any], state: dict[str, Any], pos: Any, t: Any
    ) -> dict[str, Any]:
        """Sensor values ``(B, N, ...)`` at true positions ``pos`` ``(B, N, 3)``, time ``t``."""
        return {}

    def act(
        self,
        xp: Any,
        static: dict[str, Any],
        state: dict[str, Any],
        pos: Any,
        alive: Any,
        actuators: dict[str, Any],
        t: Any,
    ) -> dict[str, Any]:
        """The state after the devices' actuation at time ``t``."""
        return state

    def frame(self, xp: Any, static: dict[str, Any], state: dict[str, Any], t: Any) -> dict:
        """What metric functions see in ``frame.env``."""
        return {}

    def config(self, static: dict[str, np.ndarray]) -> dict[str, Any]:
        return {}


class Obstacles(Component):
    """Static disc obstacles.

    Args:
        centers: ``(M, 2)`` / ``(M, 3)`` centres, m (or ``(B, M, 3)``, one set per replica).
        radii: disc radii, m (a number or ``(M,)``); 0 makes point obstacles.
        sensing_range: a device senses the obstacles whose edge is within this distance, m.
    """

    sensor_names = ("obstacles", "obstacles_mask")
    name = "obstacles"

    def __init__(self, centers: Any, radii: Any = 0.0, sensing_range: float = np.inf) -> None:
        c = np.asarray(centers, dtype=float)
        if c.ndim == 2 and c.shape[-1] == 2:
            c = np.concatenate([c, np.zeros(c.shape[:-1] + (1,))], axis=-1)
        if c.ndim not in (2, 3) or c.shape[-1] != 3 or c.shape[-2] < 1:
            raise ValueError(
                f"obstacle centers must have shape (M, 2), (M, 3) or (B, M, 3), got {c.shape}"
            )
        if not np.all(np.isfinite(c)):
            raise ValueError("obstacle centers must be finite")
        m = c.shape[-2]
        r = np.broadcast_to(np.asarray(radii, dtype=float), (m,)) if np.ndim(radii) <= 1 else None
        if r is None or np.any(~np.isfinite(r)) or np.any(r < 0):
            raise ValueError(
                f"obstacle radii must be >= 0, a number or ({m},) values; got {radii!r}"
            )
        self.centers, self.radii = c, np.array(r)
        if not float(sensing_range) > 0:
            raise ValueError(f"obstacle sensing_range must be > 0 m, got {sensing_range!r}")
        self.sensing_range = float(sensing_range)

    def resolve(self, seeds: np.ndarray, n: int, duration: float) -> dict[str, np.ndarray]:
        b = len(seeds)
        c = self.centers
        if c.ndim == 3 and c.shape[0] != b:
            raise ValueError(f"obstacle centers have {c.shape[0]} replicas, the simulation {b}")
        return {"centers": np.broadcast_to(c, (b,) + c.shape[-2:]).copy(), "radii": self.radii}

    def sense(self, xp: Any, static: dict, state: dict, pos: Any, t: Any) -> dict[str, Any]:
        v = static["centers"][:, None, :, :] - pos[:, :, None, :]  # (B, N, M, 3)
        d = xp.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2 + v[..., 2] ** 2)
        gap = d - static["radii"]
        length = xp.maximum(gap, 1e-6)
        vec = v * (length / xp.where(d > 0, d, 1.0))[..., None]
        return {"obstacles": vec, "obstacles_mask": gap <= self.sensing_range}

    def config(self, static: dict[str, np.ndarray]) -> dict[str, Any]:
        return jsonable(
            {
                "centers": self.centers,
                "radii": self.radii,
                "sensing_range": self.sensing_range,
            }
        )


POISSON_TAIL = 1e-12
"""A replica spawns more alarms than :func:`poisson_slots` with at most this probability."""


def poisson_slots(lam: float) -> int:
    """Alarm slots for a Poisson count of mean ``lam``: the smallest ``k >= 1`` with
    ``P(count > k) < POISSON_TAIL`` (lam = 10: 39; 36: 86), independent of the seeds."""
    lam = finite_float(lam, "expected alarms", low=0.0)
    if lam == 0.0:
        return 1
    cap = int(lam + 10 * np.sqrt(lam) + 20)  # (what was drawn before; far in the tail)
    log_p, cdf, k = -lam, float(np.exp(-lam)), 0
    while 1.0 - cdf >= POISSON_TAIL and k < cap:
        k += 1
        log_p += float(np.log(lam / k))
        cdf += float(np.exp(log_p))
    return positive_int(max(1, k), "alarm slots")


class Alarms(Component):
    """Points of interest that appear over time and are healed by devices.

    Give exactly one spawn process: ``every`` (one alarm every ``every`` s from ``start``),
    ``rate`` (a Poisson process of ``rate`` alarms per second from ``start``), or explicit
    ``times`` ``(A,)`` with ``positions`` ``(A, 2|3)``. Spawned positions are uniform in ``box``;
    no alarm appears after ``until`` (or after the run's end). A Poisson process gets
    :func:`poisson_slots` alarm slots, the same for every batch of replicas (a slot whose
    alarm would come after the end never spawns): the arrays' shapes then do not depend on the
    seeds, so every batch of a sweep runs one compiled program.

    Args:
        every: seconds between two alarms.
        rate: alarms per second (Poisson).
        times, positions: explicit spawn times (s) and positions (m).
        box: ``((x0, y0), (x1, y1))`` where alarms appear, m.
        start, until: the spawn window, s.
        sense_radius: a device senses the nearest active alarm within this distance, m.
        heal_radius: a device with ``heal`` true deactivates alarms within this distance, m.
    """

    sensor_names = ("danger", "danger_position", "danger_vector")
    actuator_names = ("heal",)
    name = "alarms"

    def __init__(
        self,
        every: float | None = None,
        *,
        rate: float | None = None,
        times: Any = None,
        positions: Any = None,
        box: Any = ((0.0, 0.0), (1000.0, 1000.0)),
        start: float = 0.0,
        until: float = np.inf,
        sense_radius: float = 50.0,
        heal_radius: float = 10.0,
    ) -> None:
        given = [every is not None, rate is not None, times is not None]
        if sum(given) != 1:
            raise ValueError("Alarms needs exactly one spawn process: every=, rate= or times=")
        self.every = (
            None if every is None else finite_float(every, "alarms every", low=0.0, strict=True)
        )
        self.rate = (
            None if rate is None else finite_float(rate, "alarms rate", low=0.0, strict=True)
        )
        if times is not None:
            t = np.asarray(times, dtype=float).ravel()
            p = np.asarray(positions, dtype=float) if positions is not None else None
            if p is None or p.ndim != 2 or p.shape[0] != t.size or p.shape[1] not in (2, 3):
                raise ValueError(
                    f"explicit alarms need positions of shape (A, 2) or (A, 3) with A = {t.size} "
                    "(one per time)"
                )
            if p.shape[1] == 2:
                p = np.concatenate([p, np.zeros((t.size, 1))], axis=1)
            self.times, self.positions = t, p
        else:
            self.times, self.positions = None, None
        b = np.asarray(box, dtype=float)
        if b.shape != (2, 2) or not np.all(np.isfinite(b)) or np.any(b[1] < b[0]):
            raise ValueError(
                f"alarms box must be ((x0, y0), (x1, y1)) with x1 >= x0, y1 >= y0; got {box!r}"
            )
        self.box = b
        self.start = finite_float(start, "alarms start", low=0.0)
        self.until = float(until)
        self.sense_radius = finite_float(sense_radius, "alarms sense_radius", low=0.0)
        self.heal_radius = finite_float(heal_radius, "alarms heal_radius", low=0.0)

    def resolve(self, seeds: np.ndarray, n: int, duration: float) -> dict[str, np.ndarray]:
        b = len(seeds)
        end = min(self.until, duration)
        seeds = np.asarray(seeds, dtype=np.uint64)
        if self.times is not None:
            times = np.broadcast_to(self.times, (b, self.times.size)).copy()
            pos = np.broadcast_to(self.positions, (b,) + self.positions.shape).copy()
            return {"times": times, "positions": pos}
        if self.every is not None:
            count = (
                int(np.floor((end - self.start) / self.every + 1e-9)) + 1
                if end >= self.start
                else 0
            )
            times = np.broadcast_to(self.start + self.every * np.arange(count), (b, count)).copy()
        else:
            # Poisson: a fixed number of slots (not the most any of these replicas drew:
            # that differed between batches, and each shape was compiled again)
            k = poisson_slots(self.rate * max(0.0, end - self.start))
            idx = np.broadcast_to(np.arange(k, dtype=np.int64), (b, k))
            u = uniform(np, seeds, 0, stable_hash("alarms.times"), idx)
            times = self.start + np.cumsum(-np.log1p(-u) / self.rate, axis=1)
            times = np.where(times <= end, times, np.inf)
        count = times.shape[1]
        idx = np.broadcast_to(np.arange(count, dtype=np.int64), (b, count))
        u = uniform(np, seeds, 0, stable_hash("alarms.positions"), idx, (2,))
        pos = np.zeros((b, count, 3))
        pos[..., :2] = self.box[0] + u * (self.box[1] - self.box[0])
        return {"times": times, "positions": pos}

    def init(self, xp: Any, static: dict[str, Any]) -> dict[str, Any]:
        return {"healed_at": xp.full(static["times"].shape, np.inf)}

    def _active(self, xp: Any, static: dict, state: dict, t: Any) -> Any:
        return (static["times"] <= t) & ~(state["healed_at"] <= t)

    def sense(self, xp: Any, static: dict, state: dict, pos: Any, t: Any) -> dict[str, Any]:
        b, n = pos.shape[:2]
        if static["times"].shape[1] == 0:
            z = xp.zeros((b, n, 3))
            return {"danger": xp.zeros((b, n), bool), "danger_position": z, "danger_vector": z}
        active = self._active(xp, static, state, t)  # (B, A)
        v = static["positions"][:, None, :, :] - pos[:, :, None, :]  # (B, N, A, 3)
        d = xp.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2 + v[..., 2] ** 2)
        d = xp.where(active[:, None, :] & (d <= self.sense_radius), d, np.inf)
        k = xp.argmin(d, axis=2)
        found = xp.take_along_axis(d, k[..., None], axis=2)[..., 0] < np.inf
        ap = xp.take_along_axis(
            xp.broadcast_to(static["positions"][:, None], v.shape), k[..., None, None], axis=2
        )[:, :, 0]
        ap = xp.where(found[..., None], ap, 0.0)
        vec = xp.where(found[..., None], ap - pos, 0.0)
        return {"danger": found, "danger_position": ap, "danger_vector": vec}

    def act(
        self, xp: Any, static: dict, state: dict, pos: Any, alive: Any, actuators: dict, t: Any
    ) -> dict[str, Any]:
        heal = actuators.get("heal")
        if heal is None or static["times"].shape[1] == 0:
            return state
        healer = xp.asarray(heal).astype(bool) & alive  # (B, N)
        v = static["positions"][:, None, :, :] - pos[:, :, None, :]
        d2 = v[..., 0] ** 2 + v[..., 1] ** 2 + v[..., 2] ** 2
        hit = (healer[:, :, None] & (d2 <= self.heal_radius**2)).any(axis=1)  # (B, A)
        active = self._active(xp, static, state, t)
        return {"healed_at": xp.where(hit & active, t, state["healed_at"])}

    def frame(self, xp: Any, static: dict, state: dict, t: Any) -> dict[str, Any]:
        return {
            "alarms_active": self._active(xp, static, state, t),
            "alarms_position": static["positions"],
            "alarms_spawned": static["times"] <= t,
            "alarms_healed_at": state["healed_at"],
        }

    def config(self, static: dict[str, np.ndarray]) -> dict[str, Any]:
        return jsonable(
            {
                "every": self.every,
                "rate": self.rate,
                "times": self.times,
                "positions": self.positions,
                "box": self.box,
                "start": self.start,
                "until": self.until,
                "sense_radius": self.sense_radius,
                "heal_radius": self.heal_radius,
                "slots": static["times"].shape[1],
            }
        )


class Environment:
    """The world's components (sensors from the environment, actuators acting on it).

    Args:
        obstacles: an :class:`Obstacles` (or None).
        alarms: an :class:`Alarms` (or None).
        components: further :class:`Component` objects.
    """

    def __init__(
        self,
        obstacles: Obstacles | None = None,
        alarms: Alarms | None = None,
        components: tuple[Component, ...] | list[Component] = (),
    ) -> None:
        comps: list[Component] = [c for c in (obstacles, alarms) if c is not None]
        comps += list(components)
        for c in comps:
            if not isinstance(c, Component):
                raise ValueError(f"environment components must be Component objects, got {c!r}")
        names = [n for c in comps for n in c.sensor_names]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"two environment components provide the same sensors: {dup}")
        keys = [c.name for c in comps]
        if len(set(keys)) != len(keys):
            raise ValueError(f"environment component names must be unique, got {keys}")
        self.components = comps

    @property
    def sensor_names(self) -> tuple[str, ...]:
        return tuple(n for c in self.components for n in c.sensor_names)

    @property
    def actuator_names(self) -> tuple[str, ...]:
        return tuple(n for c in self.components for n in c.actuator_names)

    def resolve(self, seeds: np.ndarray, n: int, duration: float) -> dict[str, dict]:
        return {c.name: c.resolve(seeds, n, duration) for c in self.components}

    def init(self, xp: Any, static: dict[str, dict]) -> dict[str, dict]:
        return {c.name: c.init(xp, static[c.name]) for c in self.components}

    def sense(self, xp: Any, static: dict, state: dict, pos: Any, t: Any) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for c in self.components:
            out.update(c.sense(xp, static[c.name], state[c.name], pos, t))
        return out

    def act(
        self, xp: Any, static: dict, state: dict, pos: Any, alive: Any, actuators: dict, t: Any
    ) -> dict[str, dict]:
        return {
            c.name: c.act(xp, static[c.name], state[c.name], pos, alive, actuators, t)
            for c in self.components
        }

    def frame(self, xp: Any, static: dict, state: dict, t: Any) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for c in self.components:
            out.update(c.frame(xp, static[c.name], state[c.name], t))
        return out

    def config(self, static: dict[str, dict]) -> dict[str, Any]:
        return {c.name: c.config(static[c.name]) for c in self.components}
