"""One run over several JAX devices (``Simulation(shard=...)``): the replica axis or the swarm's
device axis split over 4 host CPU devices gives the unsharded run's samples — bit for bit by
replicas, to the last bits by devices (bit for bit today; see ULPS) — for a moving swarm with a
gradient, a collection, loss, noise, failures, Poisson rounds, metrics, a neighbour capacity
that grows mid-run, the dense, cells and verlet neighbour searches; and a request that cannot
be split says what would be right.

XLA's device count is fixed when JAX starts, so the runs are a script in a fresh interpreter
(``XLA_FLAGS=--xla_force_host_platform_device_count=4``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from macroswarm.sim import Simulation
from macroswarm.sim.world import deployments

pytest.importorskip("jax")

SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    import jax
    assert len(jax.devices()) == 4, jax.devices()
    from macroswarm.core import mid, mux, nbr, normalize, random_direction, random_uniform, sense
    from macroswarm.lib import C, gradient
    from macroswarm.metrics import flock_metrics
    from macroswarm.scenarios.swarm_vicsek import program_of
    from macroswarm.sim import Failures, Schedule, Simulation
    from macroswarm.sim.world import deployments
    from macroswarm.swarm.neighbourhood import OneHopNeighbourhood

    def program():
        d = gradient(mid() == 0)
        size = C(d, "sum", 1.0)
        wander = random_direction() * random_uniform(0.5, 1.5) * sense("gain")
        pull = normalize(nbr(sense("position")).mean(include_self=False) - sense("position"))
        return {"velocity": mux(mid() == 0, wander * 0.0, wander + pull), "d": d, "size": size}

    B = 8
    GRID = deployments.grid((0, 0), (70, 70), step=10, jitter=2.0)  # N = 64

    def rich(**kw):
        return Simulation(
            program, GRID, replicas=B, seed=40, radius=np.linspace(12.0, 19.0, B),
            schedule=Schedule.poisson(0.8), dt=0.5, max_speed=np.linspace(0.5, 2.0, B),
            loss=np.linspace(0.0, 0.3, B), noise=np.linspace(0.0, 2.0, B),
            failures=Failures(fraction=0.2, at=3.0, back_at=7.0, protected=[0]),
            params={"gain": np.linspace(0.5, 1.5, B)}, backend="jax", capacity=4, **kw,
        )

    def flock(**kw):
        prog = program_of(OneHopNeighbourhood(), 0.3, 0.1, 1.0)
        return Simulation(prog, GRID, replicas=B, seed=3, radius=15.0, backend="jax", **kw)

    CASES = {
        "rich": (rich, 10.0, ("d", "size", "velocity", "rounds")),
        "flock-cells": (
            lambda **kw: flock(neighbour_search="cells", **kw), 12.0, ("velocity", "neighbours")
        ),
        "flock-verlet": (  # (the list kept over the chunk is sharded with the state)
            lambda **kw: flock(neighbour_search="verlet", **kw), 12.0, ("velocity", "neighbours")
        ),
    }
    out = {}
    for name, (make, duration, record) in CASES.items():
        runs = {}
        for mode in (None, "replicas", "devices"):
            sim = make(shard=mode, threads=1)
            runs[mode] = sim.run(duration, record=record, metrics=flock_metrics())
        base = runs[None]
        for mode in ("replicas", "devices"):
            r = runs[mode]
            got = {"positions": r.positions, "alive": r.alive}
            want = {"positions": base.positions, "alive": base.alive}
            for k in record:
                got[k], want[k] = r.outputs[k], base.outputs[k]
            for k in base.metrics:
                got["metric " + k], want["metric " + k] = r.metrics[k], base.metrics[k]
            got["stats"] = json.dumps(r.outcome["stats"]["sent"]) + json.dumps(
                r.outcome["stats"]["delivered"]) + json.dumps(r.outcome["neighbours"])
            want["stats"] = json.dumps(base.outcome["stats"]["sent"]) + json.dumps(
                base.outcome["stats"]["delivered"]) + json.dumps(base.outcome["neighbours"])
            def compare(g, w):
                if isinstance(g, str):
                    return {"same": g == w, "float": False}
                g, w = np.asarray(g), np.asarray(w)
                fl = bool(np.issubdtype(w.dtype, np.floating))
                fin = np.isfinite(w)
                return {
                    "same": bool(np.array_equal(g, w)),
                    "float": fl,
                    "diff": float(np.max(np.abs(g[fin] - w[fin]), initial=0.0)) if fl else None,
                    "scale": float(np.max(np.abs(w[fin]), initial=1.0)) if fl else None,
                    "nonfinite_same": bool(np.array_equal(g[~fin], w[~fin])) if fl else True,
                }
            out[f"{name}/{mode}"] = {k: compare(got[k], want[k]) for k in want}
            out[f"{name}/{mode}"]["grew"] = len(r.outcome["stats"]["reallocations"])
            out[f"{name}/{mode}"]["shard"] = r.config["shard"]["mode"]
    errors = {}
    for label, kw in {
        "replicas": dict(replicas=6, shard="replicas"),
        "devices": dict(replicas=2, shard="devices", deployment=deployments.grid(
            (0, 0), (60, 60), step=10)),
        "count": dict(replicas=4, shard="replicas", shard_devices=5),
    }.items():
        dep = kw.pop("deployment", GRID)
        try:
            Simulation(program, dep, radius=15.0, backend="jax", **kw)
            errors[label] = None
        except ValueError as e:
            errors[label] = str(e)
    ok = Simulation(program, GRID, replicas=6, radius=15.0, backend="jax", shard="replicas",
                    shard_devices=2)
    errors["two"] = ok.config()["shard"]["devices"]
    print("RESULT" + json.dumps({"runs": out, "errors": errors}))
    """
)


@pytest.fixture(scope="module")
def four_devices() -> dict:
    env = dict(
        os.environ,
        XLA_FLAGS="--xla_force_host_platform_device_count=4",
        JAX_PLATFORMS="cpu",
        MACROSWARM_JAX_CACHE="off",
    )
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-4000:]
    line = [x for x in done.stdout.splitlines() if x.startswith("RESULT")][-1]
    return json.loads(line[len("RESULT") :])


CASES = ["rich", "flock-cells", "flock-verlet"]


def _fields(four_devices: dict, case: str, mode: str) -> dict:
    got = dict(four_devices["runs"][f"{case}/{mode}"])
    assert got.pop("shard") == mode
    if case == "rich":
        assert got["grew"] >= 1  # (capacity 4: grown mid-run, the state padded while sharded)
    got.pop("grew")
    return got


@pytest.mark.parametrize("case", CASES)
def test_sharding_the_replicas_is_the_unsharded_run_bit_for_bit(four_devices: dict, case: str):
    got = _fields(four_devices, case, "replicas")
    different = sorted(k for k, c in got.items() if not c["same"])
    assert different == [], f"{case}, shard='replicas': {different} differ from the unsharded run"


# The partitioned program is compiled with other fusions and per-device array lengths, so a
# floating-point operation may round its last bit otherwise (seen in bench_sharding's
# 1024-device swarm: one ulp of a position after 2 ticks); these runs are bit for bit today.
# Allowed: 2**-40 of the values' scale (~4000 float64 ulps: a few last-bit differences per tick
# over these 20-24 ticks, amplified a little by the swarm); counts and flags exact.
ULPS = 2.0**-40


@pytest.mark.parametrize("case", CASES)
def test_sharding_the_devices_is_the_unsharded_run_to_the_last_bits(four_devices: dict, case: str):
    got = _fields(four_devices, case, "devices")
    exact = sorted(k for k, c in got.items() if not c["float"] and not c["same"])
    assert exact == [], f"{case}, shard='devices': {exact} differ from the unsharded run"
    for k, c in got.items():
        if c["float"]:
            assert c["nonfinite_same"], k
            assert c["diff"] <= ULPS * c["scale"], (k, c)


def test_a_request_that_cannot_be_split_says_what_would(four_devices: dict):
    err = four_devices["errors"]
    assert "6 replicas" in err["replicas"] and "multiple of 4" in err["replicas"]
    assert "replicas = 8" in err["replicas"] and "[1, 2, 3]" in err["replicas"]
    assert "49 devices (N)" in err["devices"] and "devices = 52" in err["devices"]
    assert "choose 1 to 4" in err["count"]
    assert len(err["two"]) == 2


def test_shard_needs_jax_and_a_known_mode():
    grid = deployments.grid((0, 0), (30, 30), step=10)
    with pytest.raises(ValueError, match="needs backend='jax'"):
        Simulation(lambda: None, grid, radius=15.0, shard="replicas")
    with pytest.raises(ValueError, match="shard must be None, 'replicas'"):
        Simulation(lambda: None, grid, radius=15.0, backend="jax", shard="space")
    with pytest.raises(ValueError, match="shard_devices needs shard="):
        Simulation(lambda: None, grid, radius=15.0, backend="jax", shard_devices=2)
