"""Consensus: one update checked by hand; agreement on fixed networks and with a leader."""

from __future__ import annotations

import numpy as np
import pytest
from swarmsim import integrate, jittered_grid, run_example, run_scenario

from macroswarm.core import from_angle, mid, mux, random_uniform, sense
from macroswarm.sim import Network
from macroswarm.swarm.consensus import (
    FLOOR,
    certainty,
    consensus,
    consensus_on,
    consensus_state,
    consensus_with_preferences,
)

# the paper's setting: a 7 × 7 lattice of 150 m with ±12.5 m jitter, range 350 m, 10 options
START = jittered_grid(7, 7, 150.0, 12.5, replicas=4, seed=0)
NET = Network(START, 350.0)


def _softmax(a: np.ndarray) -> np.ndarray:
    e = np.exp(a - a.max(-1, keepdims=True))
    return e / e.sum(-1, keepdims=True)


def _entropy(p: np.ndarray) -> np.ndarray:
    return -(p * np.log2(p)).sum(-1)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_one_update_equals_hand_computation(backend: str) -> None:
    net = Network.random(25, 30.0, box=(100.0, 100.0), replicas=2, seed=1)
    b, n = net.shape
    prefs = np.random.default_rng(2).uniform(0.0, 3.0, (b, n, 4))
    weight = np.where(np.arange(n) % 3 == 0, 1.0, 0.2)

    def program():
        w = lambda i: mux(i % 3 == 0, 1.0, 0.2)  # noqa: E731
        return {
            "p": consensus_state(sense("prefs"), w),
            "c": consensus_with_preferences(sense("prefs"), w),
        }

    # round 0 sees no neighbour (keeps softmax), round 1 the neighbours' round-0 decisions
    out = net.run(program, rounds=2, sensors={"prefs": prefs}, backend=backend).outputs
    p0 = _softmax(prefs)
    dec = np.eye(4)[p0.argmax(-1)] * (1.0 / (_entropy(p0) + 1.0))[..., None] * weight[:, None]
    others = net.valid.copy()
    others[:, :, 0] = False
    got = (dec[np.arange(b)[:, None, None], net.idx] * others[..., None]).sum(2)
    q = p0 + got
    q = np.maximum(q / q.sum(-1, keepdims=True), FLOOR)
    want = np.where(others.any(-1)[..., None], q, p0)
    np.testing.assert_allclose(out["p"], want, atol=1e-12)
    np.testing.assert_array_equal(out["c"], want.argmax(-1))


def test_certainty() -> None:
    net = Network.grid(1, 2)
    out = net.run(
        lambda: {"one": certainty(sense("a")), "flat": certainty(sense("b"))},
        rounds=1,
        sensors={"a": np.tile([0.0, 1.0, 0.0, 0.0], (2, 1)), "b": np.full((2, 4), 0.25)},
    ).outputs
    np.testing.assert_allclose(out["one"], 1.0)
    np.testing.assert_allclose(out["flat"], 1.0 / 3.0)  # H = 2 bits


def test_an_isolated_device_keeps_its_preference() -> None:
    net = Network(np.array([[0.0, 0.0], [1000.0, 0.0]]), 10.0)
    prefs = np.array([[0.0, 2.0, 1.0], [3.0, 0.0, 0.0]])
    out = net.run(lambda: consensus_state(sense("p")), rounds=10, sensors={"p": prefs}).outputs
    np.testing.assert_allclose(out[0], _softmax(prefs))


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_all_agree_within_bounded_rounds(backend: str) -> None:
    """Random preferences over 10 options, equal weights: one option everywhere within 100
    rounds, in every replica (measured: all agree from rounds 17, 19, 30 and 37)."""
    h = NET.run(lambda: consensus_on(10), rounds=100, history=True, backend=backend).history
    distinct = np.array([[len(np.unique(h[t, b])) for b in range(4)] for t in range(100)])
    assert distinct[0].min() >= 3  # real disagreement at the start
    assert (distinct[-1] == 1).all()
    first = (distinct == 1).argmax(0)
    assert (distinct[first.max() :] == 1).all()  # and it stays agreed
    assert first.max() <= 100


def test_a_strongly_weighted_leader_wins() -> None:
    """The paper's consensus experiment: a central leader prefers option 3 (one-hot) and
    weighs 1, the others weigh 0.01 and start from random preferences: everyone ends on 3."""
    leader = 24

    def program():
        one_hot = np.eye(10)[3]
        prefs = mux(mid() == leader, one_hot, random_uniform(shape=(10,)))
        return consensus(prefs, lambda i: mux(i == leader, 1.0, 0.01))

    h = NET.run(program, rounds=150, history=True, backend="jax").history  # (R, B, N)
    assert (h[-1] == 3).all()
    agreed = (h == 3).all(-1)  # (R, B)
    first = agreed.argmax(0)
    assert agreed.any(0).all() and (first <= 50).all()  # measured rounds 11 to 14
    # without the leader's weight, random preferences do not single out option 3
    free = NET.run(lambda: consensus_on(10), rounds=150).outputs
    assert not (free == 3).all()


def test_consensus_on_a_heading_moves_the_swarm_together() -> None:
    """Consensus on one of 8 headings, then everyone flies it: the velocities end equal."""
    start = jittered_grid(5, 5, 20.0, 2.0, replicas=3, seed=1)

    def program():
        k = consensus_on(8)
        return {"velocity": from_angle(k * (2.0 * np.pi / 8.0)), "k": k}

    tr = integrate(program, start, 60.0, 60, record=("k",))
    k = tr.outputs["k"]
    assert all(len(np.unique(k[-1, b])) == 1 for b in range(3))
    spread = np.linalg.norm(tr.velocity[-1] - tr.velocity[-1][:, :1], axis=-1)
    np.testing.assert_allclose(spread, 0.0, atol=1e-12)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="n_choices"):
        NET.run(lambda: consensus_on(0), rounds=1)
    with pytest.raises(ValueError, match="one preference vector"):
        NET.run(lambda: consensus_with_preferences(mid() * 1.0), rounds=1)


def test_consensus_scenario_and_example() -> None:
    m = run_scenario("consensus", 150.0)
    assert (m["options"][0] >= 5).all()
    assert (m["options"][-1] == 1).all() and (m["on_favourite"][-1] == 1.0).all()
    m = run_example("consensus_heading")
    assert m["options_end"] == 1.0 and m["on_leader_choice"] == 1.0
