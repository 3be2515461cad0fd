"""Counter-based randomness: reproducibility, independence, batch invariance, moments."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import (
    mid,
    random_direction,
    random_normal,
    random_uniform,
    rep,
)
from macroswarm.core import random as rnd
from macroswarm.sim import Network


def draws():
    return random_uniform(), random_normal(), random_direction(), random_direction(dim=3)


def test_same_seed_same_draws(grid34):
    a = grid34.run(draws, 3, seed=5, history=True).history
    b = grid34.run(draws, 3, seed=5, history=True).history
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_draws_differ_across_seeds_rounds_devices_and_call_sites(grid34):
    def program():
        return random_uniform(), random_uniform(), random_uniform(shape=(4,))

    u1, u2, u4 = grid34.run(program, 4, seed=5, history=True).history
    v1, _, _ = grid34.run(program, 4, seed=6, history=True).history
    assert u1.shape == (4, 1, 12)
    assert u4.shape == (4, 1, 12, 4)
    assert np.all(u1 != v1)  # seeds
    assert np.all(u1[1:] != u1[:-1])  # rounds
    assert np.all(u1 != u2)  # call sites
    assert len(np.unique(u1)) == u1.size  # devices and rounds: all distinct
    assert len(np.unique(u4)) == u4.size  # elements of a shaped draw
    assert np.all((u1 >= 0.0) & (u1 < 1.0))


def test_replica_b_equals_single_run_with_seed_plus_b():
    def program():
        c = rep(0, lambda n: n + 1)  # counts firings under the random schedule
        kept = rep(random_uniform(), lambda r: r)
        return draws(), c, kept

    batch = Network.grid(2, 3, replicas=3).run(program, 4, seed=10, schedule="random")
    single = Network.grid(2, 3)
    for b in range(3):
        one = single.run(program, 4, seed=10 + b, schedule="random").outputs
        (d_b, c_b, k_b), (d_1, c_1, k_1) = batch.outputs, one
        for x, y in zip(d_b, d_1, strict=True):
            np.testing.assert_array_equal(x[b], y[0])
        np.testing.assert_array_equal(c_b[b], c_1[0])
        np.testing.assert_array_equal(k_b[b], k_1[0])


def test_explicit_per_replica_seeds():
    net = Network.grid(1, 4, replicas=2)
    a = net.run(random_uniform, 1, seed=[7, 3]).outputs
    b = net.run(random_uniform, 1, seed=3).outputs
    np.testing.assert_array_equal(a[1], b[0])
    np.testing.assert_array_equal(a[0], net.run(random_uniform, 1, seed=6).outputs[1])


def test_numpy_and_jax_give_identical_bits():
    net = Network.grid(2, 3, replicas=2)

    def program():
        c = rep(0, lambda n: n + 1)
        return random_uniform(shape=(3,)), random_normal(), random_direction(), c

    a = net.run(program, 5, seed=2, schedule="random", history=True)
    b = net.run(program, 5, seed=2, schedule="random", history=True, backend="jax")
    np.testing.assert_array_equal(a.history[0], b.history[0])  # uniform: bit for bit
    np.testing.assert_array_equal(a.history[3], b.history[3])  # same firing pattern
    np.testing.assert_allclose(a.history[1], b.history[1], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(a.history[2], b.history[2], rtol=1e-12, atol=1e-14)


def test_uniform_moments_and_range():
    net = Network.grid(10, 10, replicas=10)

    def program():
        return random_uniform(shape=(100,)), random_uniform(-2.0, 3.0, shape=(10,))

    u, w = net.run(program, 1, seed=1).outputs
    u = u.ravel()
    assert u.size == 100_000
    assert u.min() >= 0.0 and u.max() < 1.0
    assert u.mean() == pytest.approx(0.5, abs=0.005)
    assert u.std() == pytest.approx(np.sqrt(1 / 12), abs=0.003)
    hist = np.histogram(u, bins=10, range=(0, 1))[0] / u.size
    np.testing.assert_allclose(hist, 0.1, atol=0.005)
    # neighbouring draws are uncorrelated
    assert abs(np.corrcoef(u[:-1], u[1:])[0, 1]) < 0.01
    assert w.min() >= -2.0 and w.max() < 3.0
    assert w.mean() == pytest.approx(0.5, abs=0.03)


def test_normal_moments():
    net = Network.grid(10, 10, replicas=10)

    def program():
        return random_normal(shape=(100,)), random_normal(3.0, 2.0, shape=(10,))

    z, y = net.run(program, 1, seed=2).outputs
    z = z.ravel()
    assert z.mean() == pytest.approx(0.0, abs=0.01)
    assert z.std() == pytest.approx(1.0, abs=0.01)
    assert np.mean(np.abs(z) < 1.0) == pytest.approx(0.6827, abs=0.005)
    assert np.mean(z**4) == pytest.approx(3.0, abs=0.06)  # kurtosis of a Gaussian
    assert y.mean() == pytest.approx(3.0, abs=0.04)
    assert y.std() == pytest.approx(2.0, abs=0.04)


def test_direction_is_a_uniform_unit_vector():
    net = Network.grid(10, 10, replicas=10)
    d2, d3 = net.run(lambda: (random_direction(), random_direction(3)), 20, seed=3).outputs
    np.testing.assert_allclose(np.linalg.norm(d2, axis=-1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(d3, axis=-1), 1.0, rtol=1e-12)
    np.testing.assert_array_equal(d2[..., 2], 0.0)
    n = d2.shape[0] * d2.shape[1]
    tol = 4 / np.sqrt(n)
    assert abs(d2[..., 0].mean()) < tol and abs(d2[..., 1].mean()) < tol
    assert (d2[..., 0] ** 2).mean() == pytest.approx(0.5, abs=tol)
    for axis in range(3):
        assert abs(d3[..., axis].mean()) < tol
        assert (d3[..., axis] ** 2).mean() == pytest.approx(1 / 3, abs=tol)


def test_direction_rejects_other_dimensions(line4):
    with pytest.raises(ValueError, match="dim must be 2 or 3"):
        line4.run(lambda: random_direction(4), 1)


@pytest.mark.parametrize("p", [0.2, 0.5, 0.9])
def test_random_schedule_fires_about_fire_probability(p):
    net = Network.grid(10, 10)
    rounds = 50
    c = net.run(lambda: rep(0, lambda n: n + 1), rounds, schedule="random", fire_probability=p)
    frac = c.outputs / rounds  # each device's fraction of rounds it fired
    assert frac.mean() == pytest.approx(p, abs=4 * np.sqrt(p * (1 - p) / 5000))
    assert frac.std() > 0  # devices fire independently


def test_random_schedule_depends_on_seed():
    net = Network.grid(4, 4)

    def run(seed):
        return net.run(
            lambda: rep(0, lambda n: n + 1), 10, schedule="random", seed=seed, history=True
        ).history

    np.testing.assert_array_equal(run(4), run(4))
    assert (run(4) != run(5)).any()


def test_uniform_matches_a_pure_python_splitmix_reference():
    """``core.random.uniform`` is the documented counter hash of (seed, tick, path, device,
    index), recomputed here with Python integers."""
    mask64 = (1 << 64) - 1

    def mix(h, v):
        z = ((h ^ v) + 0x9E3779B97F4A7C15) & mask64
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask64
        return z ^ (z >> 31)

    def ref(seed, tick, path, dev, idx):
        h = 0x243F6A8885A308D3
        for c in (seed, tick, path, dev, idx):
            h = mix(h, c & mask64)
        return (h >> 11) * (1.0 / 2**53)

    seed = np.array([0, 12345], dtype=np.uint64)
    dev = np.array([[0, 1, 2], [0, 1, 2]], dtype=np.int64)
    path = rnd.stable_hash("some/path")
    got = rnd.uniform(np, seed, np.int64(7), path, dev, (2,))
    assert got.shape == (2, 3, 2)
    for b in range(2):
        for n in range(3):
            for i in range(2):
                assert got[b, n, i] == ref(int(seed[b]), 7, path, n, i)
    assert rnd.stable_hash("some/path") == path  # stable across calls
    assert 0 <= path < 2**63


def test_draws_are_independent_of_other_devices_and_the_network():
    # a device's draw depends on (seed, round, call site, id), not on the topology
    a = Network.grid(1, 4).run(lambda: (random_uniform(), mid()), 2, seed=9).outputs[0]
    far = np.stack([np.arange(4) * 100.0, np.zeros(4)], axis=-1)
    b = Network(far, 1.0).run(lambda: (random_uniform(), mid()), 2, seed=9).outputs[0]
    np.testing.assert_array_equal(a, b)
