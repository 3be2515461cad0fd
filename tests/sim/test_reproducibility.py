"""Reproducibility: a replica depends only on its seed and parameters, whatever the batch size or
the backend; JAX's fixed neighbour capacity grows on overflow instead of truncating."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import mid, mux, nbr, normalize, random_direction, random_uniform, sense
from macroswarm.lib import C, gradient
from macroswarm.sim import Alarms, Environment, Failures, Schedule, Simulation
from macroswarm.sim.world import deployments


def program():
    d = gradient(mid() == 0)
    size = C(d, "sum", 1.0)
    wander = random_direction() * random_uniform(0.5, 1.5)
    pull = normalize(nbr(sense("position")).mean(include_self=False) - sense("position"))
    heal = sense("danger") & (random_uniform() < 0.5)
    return {
        "velocity": mux(mid() == 0, wander * 0.0, wander + pull + sense("danger_vector") * 0.1),
        "actuators": {"heal": heal},
        "d": d,
        "size": size,
    }


def build(replicas: int, seed: int, pick: slice, backend: str = "numpy", **kw) -> Simulation:
    grid = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.0, 0.3])
    return Simulation(
        program,
        deployments.grid((0, 0), (60, 60), step=10, jitter=2.0),
        replicas=replicas,
        seed=seed,
        radius=np.linspace(12.0, 19.0, 8)[pick],
        schedule=Schedule.poisson(0.8),
        dt=0.5,
        max_speed=np.linspace(0.5, 2.0, 8)[pick],
        loss=grid[pick],
        noise=np.linspace(0.0, 2.0, 8)[pick],
        failures=Failures(
            fraction=np.linspace(0.0, 0.35, 8)[pick], at=5.0, back_at=12.0, protected=[0]
        ),
        environment=Environment(
            alarms=Alarms(every=3.0, box=((0, 0), (60, 60)), sense_radius=20.0, heal_radius=8.0)
        ),
        backend=backend,
        **kw,
    )


RECORD = ("d", "size", "heal", "position", "rounds", "neighbours")
METRICS = {
    "active": lambda f, xp: f.env["alarms_active"].sum(axis=1),
    "spread": lambda f, xp: f.positions[..., 0].std(axis=1),
}


def test_replica_b_of_a_batch_equals_the_same_seed_alone_bit_for_bit() -> None:
    batch = build(8, 100, slice(None)).run(20.0, record=RECORD, metrics=METRICS)
    assert batch.metrics["active"].min() < batch.metrics["active"].max()  # alarms do get healed
    for b in (0, 3, 7):
        alone = build(1, 100 + b, slice(b, b + 1)).run(20.0, record=RECORD, metrics=METRICS)
        assert np.array_equal(batch.positions[:, b], alone.positions[:, 0])
        assert np.array_equal(batch.alive[:, b], alone.alive[:, 0])
        for k in RECORD:
            assert np.array_equal(batch.outputs[k][:, b], alone.outputs[k][:, 0]), k
        for k in METRICS:
            assert np.array_equal(batch.metrics[k][:, b], alone.metrics[k][:, 0]), k
        assert batch.stats["delivered"][b] == alone.stats["delivered"][0]


def test_numpy_and_jax_agree() -> None:
    pytest.importorskip("jax")
    pick = slice(2, 5)
    ref = build(3, 5, pick).run(10.0, record=RECORD, metrics=METRICS)
    jx = build(3, 5, pick, backend="jax").run(10.0, record=RECORD, metrics=METRICS)
    assert np.allclose(jx.positions, ref.positions, rtol=0, atol=1e-9)
    assert np.array_equal(jx.alive, ref.alive)
    for k in RECORD:
        assert np.allclose(jx.outputs[k], ref.outputs[k], rtol=1e-12, atol=1e-9), k
    for k in METRICS:
        assert np.allclose(jx.metrics[k], ref.metrics[k], rtol=1e-12, atol=1e-9), k
    assert jx.stats["delivered"] == ref.stats["delivered"]


@pytest.mark.parametrize("method", ["cells", "dense", "verlet"])
def test_jax_overflow_grows_the_capacity_and_matches_numpy(method: str) -> None:
    pytest.importorskip("jax")

    def gather():
        pull = normalize(nbr(sense("position")).mean(include_self=False) - sense("position"))
        return {"velocity": random_direction() + pull * 2.0, "d": gradient(mid() == 0)}

    kw = dict(replicas=2, radius=15.0, max_speed=3.0)
    dep = deployments.uniform_box(60, (0, 0), (60, 60))
    ref = Simulation(gather, dep, **kw).run(5.0, record=("d", "neighbours"))
    # capacity=2: no headroom over the initial topology (the capacity is at least the initial
    # max degree + 1); the swarm contracts, the degree outgrows it inside the scan
    # (dense: the slots kept while the topology holds, the padded ring indices with them).
    # 5 s: one growth (in the first second; each growth is a compilation)
    jx = Simulation(gather, dep, backend="jax", neighbour_search=method, capacity=2, **kw).run(
        5.0, record=("d", "neighbours")
    )
    realloc = jx.stats["reallocations"]
    assert realloc, "expected the neighbour capacity to overflow and be re-allocated"
    assert realloc[-1]["to"]["capacity"] > realloc[0]["from"]["capacity"]
    assert jx.outcome["neighbours"]["capacity"] >= ref.outputs["neighbours"].max() + 1
    assert jx.outcome["neighbours"]["method"] == method
    assert np.array_equal(jx.outputs["neighbours"], ref.outputs["neighbours"])
    assert np.allclose(jx.positions, ref.positions, atol=1e-9)
    assert np.allclose(jx.outputs["d"], ref.outputs["d"], rtol=1e-12)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_commit_shortcut_when_everyone_fires_changes_nothing(
    backend: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Synchronous rounds at the tick rate without failures skip the per-device commit
    selection (``Spec.all_fire``); the run is the same as with the selection."""
    if backend == "jax":
        pytest.importorskip("jax")

    def sim() -> Simulation:
        return Simulation(
            program,
            deployments.grid((0, 0), (60, 60), step=10, jitter=2.0),
            replicas=2,
            seed=7,
            radius=15.0,
            loss=np.array([0.0, 0.3]),
            environment=Environment(
                alarms=Alarms(every=3.0, box=((0, 0), (60, 60)), sense_radius=20.0)
            ),
            backend=backend,
        )

    original = Simulation._spec
    seen: list[bool] = []

    def spy(self: Simulation, **kw) -> object:
        spec = original(self, **kw)
        seen.append(spec.all_fire)
        return spec

    def no_shortcut(self: Simulation, **kw) -> object:
        return original(self, **{**kw, "all_fire": False})

    monkeypatch.setattr(Simulation, "_spec", spy)
    a = sim().run(15.0, record=RECORD, metrics=METRICS)
    assert True in seen  # the run took the shortcut
    monkeypatch.setattr(Simulation, "_spec", no_shortcut)
    b = sim().run(15.0, record=RECORD, metrics=METRICS)
    tol = 0.0 if backend == "numpy" else 1e-9
    np.testing.assert_allclose(a.positions, b.positions, atol=tol, rtol=0)
    for k in RECORD:
        np.testing.assert_allclose(a.outputs[k], b.outputs[k], atol=tol, rtol=0)
