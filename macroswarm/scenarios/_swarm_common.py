"""What the block-library scenarios (movement, flocking, leader, planning, consensus) share.

A lattice deployment, the usual platform parameters, a builder for the
:class:`~macroswarm.sim.Simulation`, and metric functions computed from the true positions and
the applied velocities (each ``fn(frame, xp) -> (B,)``, jnp-traceable). Every metric ignores the
removed devices (``frame.alive``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .registry import Param

Metric = Callable[[Any, Any], Any]


def lattice_params(
    rows: int = 6,
    cols: int = 6,
    step: float = 10.0,
    jitter: float = 2.0,
    radius: float = 40.0,
    max_speed: float = 1.0,
    record_every: float = 1.0,
) -> dict[str, Param]:
    """Deployment and platform parameters, with scenario-specific defaults."""
    return {
        "rows": Param(rows, "lattice rows", int, min=1, max=200),
        "cols": Param(cols, "lattice columns", int, min=1, max=200),
        "step": Param(step, "lattice step, m", float, min=0.01),
        "jitter": Param(jitter, "lattice jitter, ± m", float, min=0.0),
        "radius": Param(radius, "communication range, m", float, min=0.01),
        "max_speed": Param(max_speed, "devices' top speed, m/s", float, min=0.0),
        "loss": Param(0.0, "probability that a message is lost", float, min=0.0, max=1.0),
        "noise": Param(0.0, "position perception noise sigma, m", float, min=0.0),
        "record_every": Param(record_every, "seconds between recorded samples", float, min=0.01),
    }


def n_devices(p: dict[str, Any]) -> int:
    """Devices of the lattice."""
    return int(p["rows"]) * int(p["cols"])


def centre_id(p: dict[str, Any]) -> int:
    """The id of the device at (or nearest) the centre of the lattice."""
    return (int(p["rows"]) // 2) * int(p["cols"]) + int(p["cols"]) // 2


def build_simulation(
    p: dict[str, Any],
    program: Callable[[], Any],
    *,
    sensors: dict[str, Any] | None = None,
    environment: Any = None,
    deployment: Any = None,
) -> Any:
    """The :class:`~macroswarm.sim.Simulation` of a scenario from its resolved parameters."""
    from ..sim import Simulation, deployments

    if deployment is None:
        end = ((int(p["cols"]) - 1) * p["step"], (int(p["rows"]) - 1) * p["step"])
        deployment = deployments.grid((0.0, 0.0), end, p["step"], p["jitter"])
    return Simulation(
        program,
        deployment,
        replicas=p["replicas"],
        seed=p["seed"],
        radius=p["radius"],
        dt=1.0,
        max_speed=p["max_speed"],
        loss=p["loss"],
        noise=p["noise"],
        sensors=sensors,
        environment=environment,
        backend=p["backend"],
    )


# -- metrics ----------------------------------------------------------------------------------


def _alive_mean(values: Any, mask: Any, xp: Any) -> Any:
    return xp.where(mask, values, 0.0).sum(axis=-1) / xp.maximum(mask.sum(axis=-1), 1)


def _length(v: Any, xp: Any) -> Any:
    return xp.sqrt((v * v).sum(axis=-1))


def order(frame: Any, xp: Any) -> Any:
    """Vicsek order parameter: ``|mean heading|`` of the moving alive devices (0..1)."""
    v = frame.velocity
    s = _length(v, xp)
    h = xp.where((s > 0)[..., None], v / xp.where(s > 0, s, 1.0)[..., None], 0.0)
    h = xp.where(frame.alive[..., None], h, 0.0)
    return _length(h.sum(axis=1), xp) / xp.maximum(frame.alive.sum(axis=-1), 1)


def speed(frame: Any, xp: Any) -> Any:
    """Mean speed of the alive devices, m/s."""
    return _alive_mean(_length(frame.velocity, xp), frame.alive, xp)


def spread(frame: Any, xp: Any) -> Any:
    """RMS distance of the alive devices from their centroid, m."""
    alive = frame.alive[..., None]
    n = xp.maximum(frame.alive.sum(axis=-1), 1)[:, None]
    c = xp.where(alive, frame.positions, 0.0).sum(axis=1) / n
    d2 = ((frame.positions - c[:, None, :]) ** 2).sum(axis=-1)
    return xp.sqrt(xp.where(frame.alive, d2, 0.0).sum(axis=-1) / n[:, 0])


def centroid_axis(axis: int) -> Metric:
    """Metric: the ``axis`` coordinate (0 = x, 1 = y) of the alive devices' centroid, m."""

    def fn(frame: Any, xp: Any) -> Any:
        return _alive_mean(frame.positions[..., axis], frame.alive, xp)

    return fn


def _pair_distances(frame: Any, xp: Any) -> Any:
    p = frame.positions
    d = _length(p[:, :, None, :] - p[:, None, :, :], xp)
    n = p.shape[1]
    ok = frame.alive[:, :, None] & frame.alive[:, None, :] & ~xp.eye(n, dtype=bool)[None]
    return xp.where(ok, d, xp.inf)


def nearest(frame: Any, xp: Any) -> Any:
    """Mean distance of the alive devices to their nearest neighbour, m."""
    nn = _pair_distances(frame, xp).min(axis=-1)
    return _alive_mean(xp.where(xp.isfinite(nn), nn, 0.0), frame.alive, xp)


def nearest_k(k: int) -> Metric:
    """Metric: mean distance to the ``k`` nearest devices (the paper's ρ with k = 3), m."""

    def fn(frame: Any, xp: Any) -> Any:
        d = xp.sort(_pair_distances(frame, xp), axis=-1)[..., :k]
        d = xp.where(xp.isfinite(d), d, 0.0).mean(axis=-1)
        return _alive_mean(d, frame.alive, xp)

    return fn


def min_distance(frame: Any, xp: Any) -> Any:
    """The smallest distance between two alive devices, m."""
    return _pair_distances(frame, xp).min(axis=(-1, -2))


def _relative(frame: Any, leader: int) -> Any:
    return frame.positions - frame.positions[:, leader : leader + 1]


def _followers(frame: Any, leader: int, xp: Any) -> Any:
    ids = xp.arange(frame.positions.shape[1])
    return frame.alive & (ids != leader)[None, :]


def leader_distance(leader: int) -> Metric:
    """Metric: mean distance of the alive followers from device ``leader``, m."""

    def fn(frame: Any, xp: Any) -> Any:
        d = _length(_relative(frame, leader), xp)
        return _alive_mean(d, _followers(frame, leader, xp), xp)

    return fn


def velocity_error(leader: int) -> Metric:
    """Metric: mean ``|v_i − v_leader|`` of the alive followers, m/s."""

    def fn(frame: Any, xp: Any) -> Any:
        v = frame.velocity
        e = _length(v - v[:, leader : leader + 1], xp)
        return _alive_mean(e, _followers(frame, leader, xp), xp)

    return fn


def angular_velocity(leader: int) -> Metric:
    """Metric: mean angular velocity of the followers around device ``leader``, rad/s
    (positive counter-clockwise): ``(r × (v_i − v_leader))_z / |r|²``."""

    def fn(frame: Any, xp: Any) -> Any:
        r = _relative(frame, leader)
        v = frame.velocity - frame.velocity[:, leader : leader + 1]
        cz = r[..., 0] * v[..., 1] - r[..., 1] * v[..., 0]
        r2 = (r * r).sum(axis=-1)
        w = xp.where(r2 > 0, cz / xp.where(r2 > 0, r2, 1.0), 0.0)
        return _alive_mean(w, _followers(frame, leader, xp), xp)

    return fn


def tangential_speed(leader: int) -> Metric:
    """Metric: mean speed of the followers around device ``leader``, m/s (positive
    counter-clockwise): ``(r × (v_i − v_leader))_z / |r|``."""

    def fn(frame: Any, xp: Any) -> Any:
        r = _relative(frame, leader)
        v = frame.velocity - frame.velocity[:, leader : leader + 1]
        cz = r[..., 0] * v[..., 1] - r[..., 1] * v[..., 0]
        rr = _length(r, xp)
        w = xp.where(rr > 0, cz / xp.where(rr > 0, rr, 1.0), 0.0)
        return _alive_mean(w, _followers(frame, leader, xp), xp)

    return fn


def distance_to(point: Any) -> Metric:
    """Metric: mean distance of the alive devices from a fixed point, m."""
    q = np.asarray(point, dtype=float)

    def fn(frame: Any, xp: Any) -> Any:
        return _alive_mean(_length(frame.positions - q, xp), frame.alive, xp)

    return fn


def inside_box(low: Any, high: Any) -> Metric:
    """Metric: fraction of the alive devices inside the xy box ``[low, high]``."""
    lo, hi = np.asarray(low, dtype=float)[:2], np.asarray(high, dtype=float)[:2]

    def fn(frame: Any, xp: Any) -> Any:
        xy = frame.positions[..., :2]
        inside = ((xy >= lo - 1e-9) & (xy <= hi + 1e-9)).all(axis=-1)
        return _alive_mean(inside * 1.0, frame.alive, xp)

    return fn


def occupied_cells(low: Any, high: Any, cells: int) -> Metric:
    """Metric: fraction of the ``cells × cells`` partition of the box holding a device now."""
    lo, hi = np.asarray(low, dtype=float)[:2], np.asarray(high, dtype=float)[:2]
    size = (hi - lo) / cells

    def fn(frame: Any, xp: Any) -> Any:
        ij = xp.clip(((frame.positions[..., :2] - lo) // size).astype(np.int64), 0, cells - 1)
        cell = ij[..., 0] * cells + ij[..., 1]  # (B, N)
        hit = (cell[..., None] == xp.arange(cells * cells)) & frame.alive[..., None]
        return hit.any(axis=1).mean(axis=-1) * 1.0

    return fn


def distinct(name: str, n_values: int) -> Metric:
    """Metric: how many distinct values in ``0..n_values-1`` the alive devices hold in the
    recorded output ``name``."""

    def fn(frame: Any, xp: Any) -> Any:
        v = frame.outputs[name]
        hit = (v[..., None] == xp.arange(n_values)) & frame.alive[..., None]
        return hit.any(axis=1).sum(axis=-1) * 1.0

    return fn


def mean_output(name: str) -> Metric:
    """Metric: mean over the alive devices of the recorded number output ``name``."""

    def fn(frame: Any, xp: Any) -> Any:
        return _alive_mean(frame.outputs[name] * 1.0, frame.alive, xp)

    return fn


# -- flocking ---------------------------------------------------------------------------------


def query_params(default: str = "one-hop", size: float = 30.0) -> dict[str, Param]:
    """The neighbourhood query of a flocking scenario: its kind and its range / count."""
    return {
        "query": Param(
            default,
            "neighbourhood: 'one-hop', 'range' (within query_size m) or 'nearest' (query_size "
            "nearest, self included)",
            str,
            choices=("one-hop", "range", "nearest"),
        ),
        "query_size": Param(size, "range (m) or number of nearest of the query", float, min=1.0),
    }


def make_query(kind: str, size: float) -> Any:
    """The :mod:`~macroswarm.swarm.neighbourhood` query named by ``kind``."""
    from ..swarm.neighbourhood import (
        OneHopNeighbourhood,
        OneHopNeighbourhoodNearestN,
        OneHopNeighbourhoodWithinRange,
    )

    if kind == "range":
        return OneHopNeighbourhoodWithinRange(float(size))
    if kind == "nearest":
        return OneHopNeighbourhoodNearestN(int(size))
    return OneHopNeighbourhood()


def flock_metrics() -> dict[str, Metric]:
    """``order``, ``spread``, ``nearest``, ``min_distance``."""
    return {"order": order, "spread": spread, "nearest": nearest, "min_distance": min_distance}
