"""Flocking blocks and neighbourhood queries: exact updates on fixed networks, emergent order
and spacing in moving swarms (integrated with :mod:`swarmsim`)."""

from __future__ import annotations

import numpy as np
import pytest
from swarmsim import (
    integrate,
    jittered_grid,
    order_parameter,
    pair_distances,
    run_example,
    run_scenario,
)

from macroswarm.core import ZERO, mid, nbr, nbr_range, normalize, rep, sense
from macroswarm.sim import Network
from macroswarm.swarm.flocking import (
    OneHopNeighbourhood,
    OneHopNeighbourhoodNearestN,
    OneHopNeighbourhoodWithinRange,
    alignment,
    cohesion,
    cucker_smale,
    reynolds,
    separation,
    vicsek,
)
from macroswarm.swarm.leader import sink_at
from macroswarm.swarm.movement import brownian


def _net(seed: int = 0, n: int = 30, radius: float = 35.0, replicas: int = 2) -> Network:
    return Network.random(n, radius, box=(100.0, 100.0), replicas=replicas, seed=seed)


def _velocities(net: Network, seed: int = 1) -> np.ndarray:
    b, n = net.shape
    return np.random.default_rng(seed).normal(size=(b, n, 3)) * [1.0, 1.0, 0.0]


def _nbrs(net: Network) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(idx, valid, vectors) of the network, slot 0 = self."""
    return net.idx, net.valid, net.nbr_vector


def _norm(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 0, v / np.where(n > 0, n, 1.0), 0.0)


def _gather(values: np.ndarray, idx: np.ndarray) -> np.ndarray:
    b = np.arange(values.shape[0])[:, None, None]
    return values[b, idx]


# -- queries ---------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_within_range_selects_exactly_the_near_ones(backend: str) -> None:
    net = _net()
    r = 20.0
    out = net.run(
        lambda: OneHopNeighbourhoodWithinRange(r).select(nbr(mid())).count(include_self=False),
        rounds=2,
        backend=backend,
    ).outputs
    d = np.linalg.norm(net.nbr_vector, axis=-1)
    want = (net.valid[:, :, 1:] & (d[:, :, 1:] < r)).sum(-1)
    np.testing.assert_array_equal(out, want)


@pytest.mark.parametrize(
    ("backend", "k"), [("numpy", 1), ("numpy", 2), ("numpy", 4), ("numpy", 7), ("jax", 4)]
)
def test_nearest_n_selects_exactly_k_with_self_ranked(backend: str, k: int) -> None:
    net = _net(seed=3)

    def program():
        sel = OneHopNeighbourhoodNearestN(k).select(nbr(mid()))
        # the ids selected, as a bitmask over ids (N = 30 < 63)
        bits = sel.map(lambda i: 2**i).sum(include_self=True)
        return {"count": sel.count(include_self=True), "bits": bits}

    out = net.run(program, rounds=2, backend=backend).outputs
    d = np.where(net.valid, np.linalg.norm(net.nbr_vector, axis=-1), np.inf)
    deg = net.valid.sum(-1)
    np.testing.assert_array_equal(out["count"], np.minimum(k, deg))
    order = np.argsort(d, axis=-1, kind="stable")[..., :k]
    chosen = np.take_along_axis(net.idx, order, axis=-1)
    ok = np.take_along_axis(net.valid, order, axis=-1)
    want = np.where(ok, 2**chosen, 0).sum(-1)
    np.testing.assert_array_equal(out["bits"], want)


def test_nearest_n_rejects_zero() -> None:
    with pytest.raises(ValueError, match="n must be >= 1"):
        OneHopNeighbourhoodNearestN(0)


def test_select_needs_a_neighbour_field() -> None:
    net = _net()
    with pytest.raises(TypeError, match="neighbour field"):
        net.run(lambda: OneHopNeighbourhood().select(mid()), rounds=1)


# -- exact updates on a fixed network ----------------------------------------------------------


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_vicsek_update_equals_hand_computation(backend: str) -> None:
    net = _net()
    v0 = _velocities(net)
    q = OneHopNeighbourhoodWithinRange(25.0)
    out = net.run(
        lambda: vicsek(sense("v"), q, alpha=0.3, epsilon=0.0),
        rounds=2,
        sensors={"v": v0},
        backend=backend,
    ).outputs
    idx, valid, vecs = _nbrs(net)
    seen = valid & (np.linalg.norm(vecs, axis=-1) < 25.0)
    vn = _gather(v0, idx)
    mean = (vn * seen[..., None]).sum(2) / seen.sum(2)[..., None]
    np.testing.assert_allclose(out, 0.7 * v0 + 0.3 * mean, atol=1e-12)


def test_vicsek_noise_has_length_epsilon() -> None:
    net = _net()
    v0 = _velocities(net)
    a = net.run(lambda: vicsek(sense("v"), epsilon=0.25), rounds=2, sensors={"v": v0}).outputs
    b = net.run(lambda: vicsek(sense("v"), epsilon=0.0), rounds=2, sensors={"v": v0}).outputs
    np.testing.assert_allclose(np.linalg.norm(a - b, axis=-1), 0.25, atol=1e-12)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_cucker_smale_update_equals_hand_computation(backend: str) -> None:
    net = _net(seed=2)
    v0 = _velocities(net)
    out = net.run(
        lambda: cucker_smale(sense("v"), OneHopNeighbourhood(), strength=2.0, epsilon=0.0),
        rounds=2,
        sensors={"v": v0},
        backend=backend,
    ).outputs
    idx, valid, vecs = _nbrs(net)
    d = np.linalg.norm(vecs, axis=-1)
    w = np.where(valid & (d > 0), 2.0 / np.where(d > 0, d, 1.0), 0.0)
    w[:, :, 0] = 0.0
    want = v0 + ((_gather(v0, idx) - v0[:, :, None]) * w[..., None]).sum(2)
    np.testing.assert_allclose(out, want, atol=1e-12)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_reynolds_rules_equal_hand_computation(backend: str) -> None:
    net = _net(seed=4)
    v0 = _velocities(net)
    vis, sq = OneHopNeighbourhood(), OneHopNeighbourhoodWithinRange(15.0)

    def program():
        v = sense("v")
        return {
            "sep": separation(v, sq),
            "sep_inv": separation(v, sq, weighting="inverse_distance"),
            "ali": alignment(v, vis),
            "coh": cohesion(v, vis),
            "rey": reynolds(v, vis, sq, 2.0, 1.0, 0.5),
        }

    out = net.run(program, rounds=2, sensors={"v": v0}, backend=backend).outputs
    idx, valid, vecs = _nbrs(net)
    others = valid.copy()
    others[:, :, 0] = False
    d = np.linalg.norm(vecs, axis=-1)
    near = others & (d < 15.0)

    def mean(x: np.ndarray, m: np.ndarray) -> np.ndarray:
        return (x * m[..., None]).sum(2) / np.maximum(m.sum(2), 1)[..., None]

    def rule(x: np.ndarray, m: np.ndarray) -> np.ndarray:
        return np.where(m.any(2)[..., None], _norm(mean(x, m)) - v0, 0.0)

    sep = rule(-vecs, near)
    inv = rule(-vecs / np.where(d > 0, d * d, 1.0)[..., None], near)
    ali = rule(_gather(v0, idx), others)
    coh = rule(vecs, others)
    np.testing.assert_allclose(out["sep"], sep, atol=1e-12)
    np.testing.assert_allclose(out["sep_inv"], inv, atol=1e-12)
    np.testing.assert_allclose(out["ali"], ali, atol=1e-12)
    np.testing.assert_allclose(out["coh"], coh, atol=1e-12)
    want = v0 + 2.0 * _norm(sep) + 1.0 * _norm(ali) + 0.5 * _norm(coh)
    np.testing.assert_allclose(out["rey"], want, atol=1e-12)
    assert (~near.any(2)).any() and near.any(2).any()  # both cases exercised


def test_rules_are_zero_without_neighbours() -> None:
    net = Network(np.array([[0.0, 0.0], [500.0, 0.0]]), 10.0)
    v0 = np.ones((1, 2, 3))

    def program():
        v = sense("v")
        return {"s": separation(v), "a": alignment(v), "c": cohesion(v)}

    out = net.run(program, rounds=2, sensors={"v": v0}).outputs
    for k in "sac":
        np.testing.assert_array_equal(out[k], 0.0)


def test_separation_rejects_unknown_weighting() -> None:
    net = _net()
    with pytest.raises(ValueError, match="weighting"):
        net.run(lambda: separation(sense("position"), weighting="nope"), rounds=1)


# -- emergent behaviour in moving swarms -------------------------------------------------------

START = jittered_grid(6, 6, 10.0, 3.0, replicas=4, seed=1)  # 36 devices, 4 replicas


def test_vicsek_flock_orders() -> None:
    """Order parameter (norm of the mean heading) from ≈ 0.1 to > 0.9."""
    q = OneHopNeighbourhood()
    tr = integrate(
        lambda: rep(brownian(), lambda v: normalize(vicsek(v, q, alpha=0.3))), START, 40.0, 60
    )
    op = order_parameter(tr.velocity)  # (T, B)
    assert op[0].max() < 0.4
    assert op[-1].min() > 0.95, op[-1]  # measured 0.99 after 60 s
    assert op[30:].min() > 0.9


def test_cucker_smale_flock_orders() -> None:
    q = OneHopNeighbourhood()
    tr = integrate(
        lambda: rep(brownian(), lambda v: normalize(cucker_smale(v, q, strength=0.5))),
        START,
        40.0,
        60,
    )
    op = order_parameter(tr.velocity)
    assert op[0].max() < 0.4
    assert op[-1].min() > 0.95, op[-1]  # measured 0.996 after 60 s
    assert op[30:].min() > 0.9


def test_reynolds_keeps_pairs_apart() -> None:
    """Every pair farther than 0.75 × the separation range in >= 95 % of the rounds (and
    never closer than half of it), while cohesion keeps the flock together."""
    s = 10.0
    start = jittered_grid(6, 6, 15.0, 2.0, replicas=4, seed=2)
    vis, sep = OneHopNeighbourhoodWithinRange(40.0), OneHopNeighbourhoodWithinRange(s)
    tr = integrate(
        lambda: rep(brownian(), lambda v: normalize(reynolds(v, vis, sep, 3.0, 1.0, 0.3))),
        start,
        60.0,
        120,
    )
    closest = pair_distances(tr.positions).min(axis=(-1, -2))  # (T, B)
    assert (closest > 0.75 * s).mean() >= 0.95
    assert closest.min() > 0.5 * s  # measured 8.0 m
    nn = pair_distances(tr.positions[-1]).min(axis=-1)
    assert nn.max() < 20.0  # nobody strays from the flock


@pytest.mark.parametrize("target", [20.0])
def test_separation_settles_at_target_distance(target: float) -> None:
    """The paper's separation experiment: ``normalize(0.05·sink_at + separation)``; the
    nearest-neighbour distances settle within 10 % of the target."""
    start = jittered_grid(7, 7, 15.0, 2.0, replicas=3, seed=3)
    q = OneHopNeighbourhoodWithinRange(target)

    def program():
        lead = mid() == 24

        def step(v):
            return normalize(sink_at(lead) * 0.05 + separation(v, q, weighting="inverse_distance"))

        return rep(ZERO, step)

    tr = integrate(program, start, 60.0, 250)
    nn = pair_distances(tr.positions[-1]).min(axis=-1)  # (B, N)
    assert abs(nn.mean() - target) < 0.1 * target, nn.mean()  # measured 19.1 m
    assert np.quantile(nn, 0.05) > 0.85 * target
    assert nn.max() < 1.1 * target
    # the group stays compact around the leader
    d = np.linalg.norm(tr.positions[-1] - tr.positions[-1][:, 24:25], axis=-1)
    assert d.max() < 5 * target


def test_flocking_same_on_both_backends() -> None:
    net = _net(seed=5)
    q = OneHopNeighbourhoodNearestN(5)

    def program():
        v = rep(brownian(), lambda v: normalize(vicsek(v, q) + cucker_smale(v, q, 0.2)))
        return reynolds(v, q, OneHopNeighbourhoodWithinRange(10.0)) + nbr_range().mean()

    a = net.run(program, rounds=6, backend="numpy").outputs
    b = net.run(program, rounds=6, backend="jax").outputs
    np.testing.assert_allclose(a, b, atol=1e-10)


# -- the scenarios and examples of the family ------------------------------------------------


@pytest.mark.parametrize("name", ["vicsek", "cucker-smale"])
def test_flock_scenarios_order(name: str) -> None:
    m = run_scenario(name, 60.0)
    assert m["order"][0].max() < 0.5
    assert (m["order"][-1] > 0.9).all()  # measured 0.99 / 0.996 at 60 s


def test_reynolds_scenario_keeps_distance() -> None:
    m = run_scenario("reynolds", 120.0)
    assert (m["min_distance"].min(axis=0) > 5.0).all()  # measured 8.0 m
    assert (m["nearest"][-1] > 8.0).all() and (m["spread"][-1] < 40.0).all()


def test_flocking_examples() -> None:
    m = run_example("vicsek_flock")
    assert m["vicsek_order_start"] < 0.4
    assert m["vicsek_order"] > 0.9 and m["cucker_smale_order"] > 0.9
    m = run_example("reach_keeping_distance")
    assert m["centroid_to_goal"] < 30.0 and m["min_distance"] > 0.3 * 10.0
