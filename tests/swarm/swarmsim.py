"""Running the emergent-behaviour tests of the swarm blocks on the moving-swarm simulator.

:func:`integrate` runs a program on :class:`macroswarm.sim.Simulation` (numpy backend,
synchronous 1 Hz rounds, round-based actuation clamped to ``max_speed``) and returns the
trajectory with the initial positions prepended. :func:`integrate_explicit` is the same with
a tiny explicit integrator (a :class:`macroswarm.sim.Network` rebuilt at every round), kept as
an independent cross-check of the simulator.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from macroswarm.sim import Environment, Network, Obstacles, Simulation


@dataclass
class Trace:
    """What :func:`integrate` returns.

    Attributes:
        positions: ``(T + 1, B, N, 3)`` positions before each round and after the last.
        velocity: ``(T, B, N, 3)`` the clamped velocity applied in each round.
        outputs: name → ``(T, B, N, ...)`` the program's other recorded outputs per round.
    """

    positions: np.ndarray
    velocity: np.ndarray
    outputs: dict[str, np.ndarray]


def integrate(
    program: Callable[[], Any],
    positions: np.ndarray,
    radius: float,
    rounds: int,
    *,
    max_speed: float = 1.0,
    seed: int = 0,
    sensors: dict[str, Any] | None = None,
    obstacles: tuple[Any, Any] | None = None,
    record: Sequence[str] = (),
) -> Trace:
    """Move a swarm by a program's velocity for ``rounds`` one-second rounds.

    Args:
        program: returns a velocity field or a dict with ``"velocity"``.
        positions: ``(B, N, 3)`` start positions, metres.
        radius: communication range, metres.
        obstacles: ``(centres (M, 3), radii (M,))`` of disc obstacles (sensors ``obstacles``,
            ``obstacles_mask``).
        record: the program's named outputs to return (besides the velocity).
    """
    pos = np.asarray(positions, dtype=float)
    env = None
    if obstacles is not None:
        env = Environment(obstacles=Obstacles(obstacles[0], radii=obstacles[1]))
    sim = Simulation(
        program,
        pos,
        replicas=pos.shape[0],
        seed=seed,
        radius=radius,
        dt=1.0,
        max_speed=max_speed,
        sensors=sensors,
        environment=env,
        backend="numpy",
    )
    r = sim.run(float(rounds), record=("velocity", *record))
    out = {k: np.asarray(v) for k, v in r.outputs.items()}
    traj = np.concatenate([pos[None], np.asarray(r.positions)], axis=0)
    return Trace(traj, out.pop("velocity"), out)


def clamp(v: np.ndarray, max_speed: float) -> np.ndarray:
    """Velocities longer than ``max_speed`` scaled down to it."""
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(s > max_speed, v * (max_speed / np.maximum(s, 1e-300)), v)


def integrate_explicit(
    program: Callable[[], Any],
    positions: np.ndarray,
    radius: float,
    rounds: int,
    *,
    max_speed: float = 1.0,
    seed: int = 0,
    sensors: dict[str, Any] | None = None,
) -> Trace:
    """:func:`integrate` without the simulator: each round, a :class:`Network` at the current
    positions runs one synchronous round (carrying the state over), the velocity is clamped
    and the devices move by ``velocity · 1 s``."""
    pos = np.asarray(positions, dtype=float)
    state = None
    traj = [pos.copy()]
    vels: list[np.ndarray] = []
    outs: dict[str, list[np.ndarray]] = {}
    for _ in range(rounds):
        r = Network(pos, radius).run(program, rounds=1, state=state, sensors=sensors, seed=seed)
        state = r.state
        out = r.outputs
        v = clamp(np.asarray(out["velocity"] if isinstance(out, dict) else out), max_speed)
        if isinstance(out, dict):
            for k, val in out.items():
                if k != "velocity":
                    outs.setdefault(k, []).append(np.asarray(val))
        vels.append(v)
        pos = pos + v
        traj.append(pos.copy())
    return Trace(np.stack(traj), np.stack(vels), {k: np.stack(x) for k, x in outs.items()})


def jittered_grid(
    rows: int, cols: int, step: float, jitter: float, replicas: int, seed: int = 0
) -> np.ndarray:
    """``(B, rows·cols, 3)`` lattice positions (id = row·cols + col) with uniform xy jitter."""
    r, c = np.divmod(np.arange(rows * cols), cols)
    base = np.stack([c * step, r * step, np.zeros(rows * cols)], axis=-1).astype(float)
    rng = np.random.default_rng(seed)
    j = rng.uniform(-jitter, jitter, (replicas, rows * cols, 3))
    j[..., 2] = 0.0
    return base[None] + j


def order_parameter(v: np.ndarray) -> np.ndarray:
    """Norm of the mean heading (unit velocity) over the devices: ``(..., N, 3) -> (...)``."""
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    h = np.where(s > 0, v / np.maximum(s, 1e-300), 0.0)
    return np.linalg.norm(h.mean(axis=-2), axis=-1)


def pair_distances(p: np.ndarray) -> np.ndarray:
    """``(..., N, 3) -> (..., N, N)`` distances, +inf on the diagonal."""
    d = np.linalg.norm(p[..., :, None, :] - p[..., None, :, :], axis=-1)
    n = p.shape[-2]
    return d + np.where(np.eye(n, dtype=bool), np.inf, 0.0)


def run_scenario(
    name: str, duration: float, replicas: int = 2, seed: int = 0, **overrides: Any
) -> dict[str, np.ndarray]:
    """Run a registered scenario on numpy; its metrics, name → ``(T, B)``."""
    from macroswarm.scenarios import get

    sc = get(name)
    params = sc.resolve(overrides)
    settings = {"seed": seed, "replicas": replicas, "duration": duration, "backend": "numpy"}
    sim, run = sc.build({**params, **settings})
    return sim.run(duration, **run).metrics


def run_example(name: str) -> dict[str, float]:
    """``examples/<name>.py``'s ``main(quick=True)``."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"example_{name}", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.main(quick=True)
