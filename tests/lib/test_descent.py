"""``descent``: one choice of the neighbour along a potential, shared by several casts — the
same results as each cast choosing for itself, and chosen again inside a ``branch`` side."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import branch, mid, mux, sense, vec
from macroswarm.lib import broadcast_along, descent, gradient, hops
from macroswarm.sim import Schedule, Simulation
from macroswarm.swarm.leader import vector_to_leader


def _positions(n: int = 30, seed: int = 5) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pos = np.zeros((2, n, 3))
    pos[..., :2] = rng.uniform(0.0, 120.0, (2, n, 2))
    return pos


def _shared_program():
    lead = mid() == 0
    pot = gradient(lead, hops)
    d = descent(pot, hops)
    vel = sense("velocity")
    payload = (mid() * 1.0, vec(1.0, 0.0, 0.0) * mid())
    return {
        "velocity": mux(lead, vec(0.0, 0.0, 0.0), vec(0.3, 0.7, 0.0)),
        "rel_own": vector_to_leader(lead, hops, potential=pot, velocity=vel),
        "rel_shared": vector_to_leader(lead, hops, potential=pot, velocity=vel, descent=d),
        "id_own": broadcast_along(pot, payload, hops)[0],
        "id_shared": broadcast_along(pot, payload, hops, descent=d)[0],
        "v_own": broadcast_along(pot, payload, hops)[1],
        "v_shared": broadcast_along(pot, payload, hops, descent=d)[1],
    }


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_a_shared_descent_equals_each_cast_choosing_for_itself(backend: str) -> None:
    sim = Simulation(
        _shared_program, _positions(), replicas=2, radius=40.0, dt=0.5, max_speed=1.0,
        backend=backend, seed=3, schedule=Schedule.bernoulli(0.6), noise=0.3, loss=0.2,
    )  # fmt: skip
    names = ("rel_own", "rel_shared", "id_own", "id_shared", "v_own", "v_shared")
    out = {k: np.asarray(v) for k, v in sim.run(20.0, record=names).outputs.items()}
    assert np.abs(out["rel_own"]).max() > 10.0  # the vectors travel
    for a in ("rel", "id", "v"):
        np.testing.assert_array_equal(out[f"{a}_shared"], out[f"{a}_own"])


def _branch_program():
    lead = mid() == 0
    pot = gradient(lead, hops)
    d = descent(pot, hops)  # chosen among every neighbour
    side = (mid() % 3) != 1  # the leader's side, and a third of the swarm apart
    value = mid() * 1.0
    return {
        "outer": broadcast_along(pot, value, hops, descent=d),
        "with": branch(side, lambda: broadcast_along(pot, value, hops, descent=d), lambda: -1.0),
        "own": branch(side, lambda: broadcast_along(pot, value, hops), lambda: -1.0),
    }


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_a_descent_used_inside_a_branch_chooses_among_that_side(backend: str) -> None:
    sim = Simulation(_branch_program, _positions(40, 2)[:1], radius=35.0, backend=backend)
    res = sim.run(12.0, record=("outer", "with", "own"))
    out = {k: np.asarray(v) for k, v in res.outputs.items()}
    np.testing.assert_array_equal(out["with"], out["own"])
    # the side's choice differs from the whole swarm's somewhere: the scope mattered
    side = (np.arange(40) % 3) != 1
    assert (out["with"][-1, 0, side] != out["outer"][-1, 0, side]).any()
