"""The round runtime: a user-owned loop of ``step``, chunking, events, layering, the builder."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from macroswarm.core import mid, nbr_vector, normalize, random_direction, sense
from macroswarm.lib import gradient
from macroswarm.sim import Failures, Schedule, Simulation
from macroswarm.sim.world import deployments

ROOT = Path(__file__).resolve().parents[2] / "macroswarm"


def program():
    away = normalize(-nbr_vector().sum()) * 0.5
    return {"velocity": away + random_direction() * 0.3, "d": gradient(mid() == 0)}


def make(backend: str, **kw) -> Simulation:
    return Simulation(
        program,
        deployments.grid((0, 0), (40, 40), step=10, jitter=2.0),
        replicas=2,
        seed=5,
        radius=14.0,
        loss=0.1,
        schedule=Schedule.periodic(1.0),
        failures=Failures(0.2, at=3.0),
        backend=backend,
        **kw,
    )


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_a_user_loop_of_step_equals_run(backend: str) -> None:
    if backend == "jax":
        pytest.importorskip("jax")
    sim = make(backend)
    ref = sim.run(12.0, record_every=12.0, record=("d",))
    world, state = sim.init(12.0)
    for _ in range(12):
        state = sim.step(world, state)
    atol = 0.0 if backend == "numpy" else 1e-9
    np.testing.assert_allclose(np.asarray(state.motion.pos), ref.positions[-1], rtol=0, atol=atol)
    np.testing.assert_allclose(np.asarray(state.memory.out["d"]), ref.outputs["d"][-1], atol=atol)
    assert int(state.tick) == 12 and np.asarray(state.counters.sent).tolist() == ref.stats["sent"]


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_progress_does_not_change_chunking_nor_results(backend: str, tmp_path) -> None:
    if backend == "jax":
        pytest.importorskip("jax")
    seen: list[tuple[float, float]] = []
    a = make(backend).run(30.0, record=("d",))
    b = make(backend).run(30.0, record=("d",), progress=lambda d, t: seen.append((d, t)))
    c = make(backend).run(30.0, record=("d",), out=tmp_path / "s")
    assert len(seen) > 1 and seen[-1] == (30.0, 30.0)
    for r in (b, c):
        np.testing.assert_array_equal(a.positions, r.positions)
        np.testing.assert_array_equal(a.outputs["d"], r.outputs["d"])


def test_jax_events_say_compiling_and_capacity_growth() -> None:
    pytest.importorskip("jax")
    events: list[str] = []
    sim = Simulation(
        lambda: normalize(-nbr_vector().sum()) * -1.0,  # gather: degrees grow
        deployments.grid((0, 0), (60, 60), step=10),
        radius=14.0,
        capacity=3,
        backend="jax",
    )
    r = sim.run(5.0, on_event=events.append)  # (one growth, in the first seconds)
    assert events[0].startswith("compiling")
    grew = [e for e in events if e.startswith("neighbour capacity")]
    assert grew and all(e.endswith(", recompiling") for e in grew)
    first = r.stats["reallocations"][0]
    want = f"neighbour capacity {first['from']['capacity']} → {first['to']['capacity']}"
    assert grew[0] == want + ", recompiling"


def test_engine_imports_only_core_and_files() -> None:
    allowed = ("macroswarm.core", "macroswarm.files", "macroswarm.engine")
    for path in sorted((ROOT / "engine").glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = "macroswarm.engine" if node.level == 1 else "macroswarm"
                name = f"{base}.{node.module}" if node.module else base
            elif isinstance(node, ast.ImportFrom):
                name = node.module or ""
            elif isinstance(node, ast.Import):
                name = node.names[0].name
            else:
                continue
            if name.startswith("macroswarm"):
                assert name.startswith(allowed), f"{path.name} imports {name}"


def test_round_env_builds_a_single_device_round() -> None:
    """The builder alone: one device, two neighbours (as a device runtime would)."""
    from macroswarm.core.context import EmptyInbox
    from macroswarm.core.round import evaluate
    from macroswarm.engine import round_env

    env = round_env(
        np,
        ids=np.array([[7]]),
        seeds=np.array([0], np.uint64),
        tick=3,
        time=3.0,
        sensors={"temp": np.array([[21.5]])},
        nbr_vector=np.array([[[[0, 0, 0], [3, 4, 0], [0, 1, 0]]]], float),
        nbr_valid=np.ones((1, 1, 3), bool),
        inbox=EmptyInbox(np, 3),
        last_round=np.array([[2.5]]),
        first_dt=1.0,
    )
    out, _, _ = evaluate(lambda: (mid(), sense("temp"), nbr_vector().sum()), env, {})
    assert env.dt.tolist() == [[0.5]] and env.time.tolist() == [[3.0]]
    assert out[0].tolist() == [[7]] and out[1].tolist() == [[21.5]]
    assert out[2].tolist() == [[[3.0, 5.0, 0.0]]]
