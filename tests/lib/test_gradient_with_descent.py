"""``gradient_with_descent``: the gradient and its descent in one pass — the same potential as
``gradient``, the same choice as ``descent``; and ``C`` / ``find_parent`` along a descent: for
hops the same parents as ScaFi's ``findParent``, for any metric a tree that reaches the source."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import mid, mux, nbr_range, vec
from macroswarm.lib import C, descent, find_parent, gradient, gradient_with_descent, hops
from macroswarm.sim import Schedule, Simulation


def _positions(n: int = 36, seed: int = 8) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pos = np.zeros((2, n, 3))
    pos[..., :2] = rng.uniform(0.0, 130.0, (2, n, 2))
    return pos


def _program(metric):
    def program():
        lead = mid() == 0
        pot, along = gradient_with_descent(lead, metric)
        ref = gradient(lead, metric)
        own = descent(ref, metric)
        walk = vec(0.4, -0.3, 0.0) * (mid() % 3)
        return {
            "velocity": mux(lead, vec(0.0, 0.0, 0.0), walk),
            "pot": pot,
            "pot_ref": ref,
            "slot": mux(along.empty, -1, along.slot),
            "slot_ref": mux(own.empty, -1, own.slot),
            "parent": find_parent(pot, along),
            "parent_ref": find_parent(ref),
            "count": C(pot, "sum", 1.0, descent=along),
            "count_ref": C(ref, "sum", 1.0),
        }

    return program


NAMES = ("pot", "slot", "parent", "count")


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_one_pass_equals_the_gradient_and_its_descent(backend: str) -> None:
    sim = Simulation(
        _program(hops), _positions(), replicas=2, radius=35.0, dt=0.5, max_speed=1.0,
        backend=backend, seed=4, schedule=Schedule.bernoulli(0.7), noise=0.4, loss=0.2,
    )  # fmt: skip
    rec = [f"{n}{s}" for n in NAMES for s in ("", "_ref")]
    out = {k: np.asarray(v) for k, v in sim.run(30.0, record=rec).outputs.items()}
    assert np.isfinite(out["pot"][-1]).mean() > 0.8  # the gradient reached most devices
    assert (out["slot"][-1] > 0).mean() > 0.8
    for n in NAMES:  # hops: the descent's parents are findParent's, the sums the same
        np.testing.assert_array_equal(out[n], out[f"{n}_ref"], err_msg=n)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_a_collection_along_a_metric_descent_counts_everyone_reached(backend: str) -> None:
    def program():  # a still swarm, metres: the descent's tree is the shortest-path tree
        lead = mid() == 0
        pot, along = gradient_with_descent(lead, nbr_range)
        ref = gradient(lead, nbr_range)
        own = descent(ref, nbr_range)
        return {
            "pot": pot,
            "pot_ref": ref,
            "slot": mux(along.empty, -1, along.slot),
            "slot_ref": mux(own.empty, -1, own.slot),
            "count": C(pot, "sum", 1.0, descent=along),
        }

    sim = Simulation(program, _positions(30, 3)[:1], radius=40.0, backend=backend, seed=1)
    rec = ("pot", "pot_ref", "count", "slot", "slot_ref")
    out = {k: np.asarray(v) for k, v in sim.run(25.0, record=rec).outputs.items()}
    np.testing.assert_array_equal(out["pot"], out["pot_ref"])
    np.testing.assert_array_equal(out["slot"], out["slot_ref"])
    reached = np.isfinite(out["pot"][-1, 0]).sum()
    assert reached > 20
    # at the source, the tree along the descent holds every device the gradient reached
    assert out["count"][-1, 0, 0] == reached


def test_find_parent_along_a_descent_refuses_nothing_silently() -> None:
    # a descent's parent is a neighbour strictly below me, or -1: never myself
    pos = _positions(20, 1)[:1]

    def program():
        pot, along = gradient_with_descent(mid() == 0, hops)
        return {"parent": find_parent(pot, along), "pot": pot}

    out = Simulation(program, pos, radius=45.0, seed=0).run(10.0, record=("parent", "pot")).outputs
    parent, pot = np.asarray(out["parent"])[-1, 0], np.asarray(out["pot"])[-1, 0]
    has = parent >= 0
    assert has.sum() > 10 and (parent[has] != np.arange(20)[has]).all()
    assert (pot[parent[has]] < pot[has]).all()
    assert (parent[pot == 0] == -1).all()


def test_a_descent_that_is_not_one_is_refused_with_what_to_pass() -> None:
    def program():
        pot = gradient(mid() == 0, hops)
        return {"c": C(pot, "sum", 1.0, descent=pot)}

    sim = Simulation(program, _positions(10, 1)[:1], radius=45.0, seed=0)
    with pytest.raises(TypeError, match="gradient_with_descent"):
        sim.run(2.0, record=("c",))
