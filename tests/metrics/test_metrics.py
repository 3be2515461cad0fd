"""The public metrics against direct per-device computations on random frames."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from macroswarm import metrics as M  # noqa: N812
from macroswarm.metrics import Frame

B, N = 3, 9


@pytest.fixture
def frame() -> Frame:
    rng = np.random.default_rng(7)
    alive = rng.uniform(size=(B, N)) > 0.25
    alive[:, 0] = True  # the leader
    return Frame(
        positions=rng.uniform(-50, 50, (B, N, 3)) * [1, 1, 0],
        velocity=rng.normal(size=(B, N, 3)) * [1, 1, 0],
        alive=alive,
        outputs={
            "offset": rng.uniform(-20, 20, (B, N, 3)),
            "lost": rng.uniform(size=(B, N)) > 0.5,
            "choice": rng.integers(0, 4, (B, N)),
        },
        env={},
        time=1.0,
    )


def per_replica(frame: Frame, fn) -> np.ndarray:
    return np.array([fn(b, np.flatnonzero(frame.alive[b])) for b in range(B)])


def test_motion(frame: Frame) -> None:
    p, v = frame.positions, frame.velocity
    want = per_replica(frame, lambda b, ids: np.mean([np.linalg.norm(v[b, i]) for i in ids]))
    np.testing.assert_allclose(M.speed(frame, np), want)
    unit = v / np.linalg.norm(v, axis=-1, keepdims=True)
    want = per_replica(frame, lambda b, ids: np.linalg.norm(unit[b, ids].sum(0)) / len(ids))
    np.testing.assert_allclose(M.order(frame, np), want)
    want = per_replica(
        frame,
        lambda b, ids: math.sqrt(
            np.mean([np.sum((p[b, i] - p[b, ids].mean(0)) ** 2) for i in ids])
        ),
    )
    np.testing.assert_allclose(M.spread(frame, np), want)
    want = per_replica(frame, lambda b, ids: p[b, ids, 1].mean())
    np.testing.assert_allclose(M.centroid_axis(1)(frame, np), want)


def test_spacing(frame: Frame) -> None:
    p = frame.positions

    def dists(b, ids, i):
        return sorted(np.linalg.norm(p[b, i] - p[b, j]) for j in ids if j != i)

    want = per_replica(frame, lambda b, ids: np.mean([dists(b, ids, i)[0] for i in ids]))
    np.testing.assert_allclose(M.nearest(frame, np), want)
    want = per_replica(frame, lambda b, ids: np.mean([np.mean(dists(b, ids, i)[:3]) for i in ids]))
    np.testing.assert_allclose(M.nearest_k(3)(frame, np), want)
    want = per_replica(frame, lambda b, ids: min(min(dists(b, ids, i)) for i in ids))
    np.testing.assert_allclose(M.min_distance(frame, np), want)


def test_leader_metrics(frame: Frame) -> None:
    p, v = frame.positions, frame.velocity

    def fol(ids):
        return [i for i in ids if i != 0]

    want = per_replica(
        frame, lambda b, ids: np.mean([np.linalg.norm(p[b, i] - p[b, 0]) for i in fol(ids)])
    )
    np.testing.assert_allclose(M.leader_distance(0)(frame, np), want)
    want = per_replica(
        frame, lambda b, ids: np.mean([np.linalg.norm(v[b, i] - v[b, 0]) for i in fol(ids)])
    )
    np.testing.assert_allclose(M.velocity_error(0)(frame, np), want)

    def omega(b, i):
        r, dv = p[b, i] - p[b, 0], v[b, i] - v[b, 0]
        return np.cross(r, dv)[2] / np.dot(r, r)

    want = per_replica(frame, lambda b, ids: np.mean([omega(b, i) for i in fol(ids)]))
    np.testing.assert_allclose(M.angular_velocity(0)(frame, np), want)
    want = per_replica(
        frame,
        lambda b, ids: np.mean([omega(b, i) * np.linalg.norm(p[b, i] - p[b, 0]) for i in fol(ids)]),
    )
    np.testing.assert_allclose(M.tangential_speed(0)(frame, np), want)


def test_region_and_outputs(frame: Frame) -> None:
    p = frame.positions
    q = np.array([3.0, -4.0, 0.0])
    want = per_replica(frame, lambda b, ids: np.mean([np.linalg.norm(p[b, i] - q) for i in ids]))
    np.testing.assert_allclose(M.distance_to(q)(frame, np), want)
    inside = lambda x: bool(np.all((x[:2] >= -10) & (x[:2] <= 20)))  # noqa: E731
    want = per_replica(frame, lambda b, ids: np.mean([inside(p[b, i]) for i in ids]))
    np.testing.assert_allclose(M.inside_box((-10, -10), (20, 20))(frame, np), want)

    def cells(b, ids):
        hit = {tuple(np.clip(((p[b, i, :2] + 50) // 25).astype(int), 0, 3)) for i in ids}
        return len(hit) / 16

    np.testing.assert_allclose(
        M.occupied_cells((-50, -50), (50, 50), 4)(frame, np), per_replica(frame, cells)
    )
    c = frame.outputs["choice"]
    want = per_replica(frame, lambda b, ids: len(set(c[b, ids].tolist())))
    np.testing.assert_allclose(M.distinct("choice", 4)(frame, np), want)
    want = per_replica(frame, lambda b, ids: c[b, ids].mean())
    np.testing.assert_allclose(M.mean_output("choice")(frame, np), want)


def test_formation_metrics(frame: Frame) -> None:
    p, off = frame.positions, frame.outputs["offset"]
    err = np.linalg.norm(p - p[:, :1] - off, axis=-1)
    fns = M.formation_metrics(0, 30.0, ("x", lambda f, xp: f.positions[..., 0]))
    assert set(fns) == {"in_slot", "slot_error", "lost", "x"}

    def fol(ids):
        return [i for i in ids if i != 0]

    want = per_replica(frame, lambda b, ids: np.mean([err[b, i] <= 30.0 for i in fol(ids)]))
    np.testing.assert_allclose(fns["in_slot"](frame, np), want)
    want = per_replica(frame, lambda b, ids: np.mean([err[b, i] for i in fol(ids)]))
    np.testing.assert_allclose(fns["slot_error"](frame, np), want)
    want = per_replica(frame, lambda b, ids: sum(frame.outputs["lost"][b, i] for i in ids))
    np.testing.assert_allclose(fns["lost"](frame, np), want)
    want = per_replica(frame, lambda b, ids: np.mean([p[b, i, 0] for i in fol(ids)]))
    np.testing.assert_allclose(fns["x"](frame, np), want)


def test_metrics_trace_on_jax(frame: Frame) -> None:
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jnp = jax.numpy
    fns = {**M.flock_metrics(), "rho": M.nearest_k(3), "w": M.angular_velocity(0)}

    @jax.jit
    def all_metrics(pos, vel, alive, outputs):
        f = Frame(positions=pos, velocity=vel, alive=alive, outputs=outputs, env={}, time=1.0)
        return {name: fn(f, jnp) for name, fn in fns.items()}

    got = all_metrics(frame.positions, frame.velocity, frame.alive, frame.outputs)
    for name, fn in fns.items():
        np.testing.assert_allclose(got[name], fn(frame, np), rtol=1e-9, err_msg=name)


def test_metrics_import_only_core_and_sim() -> None:
    root = Path(M.__file__).parent
    for path in root.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 2:
                assert (node.module or "").split(".")[0] in ("core", "sim"), (
                    path.name,
                    node.module,
                )
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                assert not node.module.startswith("macroswarm.") or node.module.split(".")[1] in (
                    "core",
                    "sim",
                ), (path.name, node.module)


def test_every_metric_documents_its_unit() -> None:
    for name in M.__all__:
        obj = getattr(M, name)
        if callable(obj) and name not in ("Frame", "FrameMetric"):
            assert obj.__doc__ and len(obj.__doc__) > 20, name
