"""numpy and JAX run the same programs to the same numbers; history has shape (R, B, N, ...)."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import (
    align,
    branch,
    mid,
    mux,
    nbr,
    nbr_range,
    nbr_vector,
    random_direction,
    random_normal,
    random_uniform,
    rep,
    sense,
    vec,
)
from macroswarm.lib import C, G, S, gradient
from macroswarm.sim import Network

RADIUS = 30.0


@pytest.fixture(scope="module")
def rnet():
    """Two random placements of 18 devices (mostly connected, maybe not fully)."""
    return Network.random(18, RADIUS, box=(100.0, 100.0), replicas=2, seed=4)


def leaves(tree):
    if isinstance(tree, dict):
        return [x for k in sorted(tree) for x in leaves(tree[k])]
    if isinstance(tree, tuple | list):
        return [x for t in tree for x in leaves(t)]
    return [tree]


def assert_same(a, b):
    la, lb = leaves(a), leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb, strict=True):
        assert x.shape == y.shape and x.dtype == y.dtype
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12)


def both(net, program, rounds, **kw):
    a = net.run(program, rounds, backend="numpy", history=True, **kw)
    b = net.run(program, rounds, backend="jax", history=True, **kw)
    assert_same(a.history, b.history)
    assert_same(a.outputs, b.outputs)
    return a


def src_field():
    return (mid() == 0) | (mid() == 11)


def test_gradient_agrees_and_is_the_shortest_path(ref, rnet):
    res = both(rnet, lambda: gradient(src_field()), 20)
    assert res.history.shape == (20, 2, 18)
    for b in range(2):
        pos = rnet.positions[b]
        src = np.isin(np.arange(18), [0, 11])
        want = ref.shortest_paths(ref.edge_weights(pos, RADIUS), src)
        np.testing.assert_allclose(res.outputs[b], want, rtol=1e-12)


def test_G_with_vector_accumulation_agrees_and_telescopes(ref, rnet):
    def program():
        src = mid() == 0
        return G(src, vec(), lambda v: v - nbr_vector()), gradient(src)

    res = both(rnet, program, 20)
    (vecs, dist) = res.outputs
    assert res.history[0].shape == (20, 2, 18, 3)
    for b in range(2):
        pos = rnet.positions[b]
        reach = np.isfinite(dist[b])
        # hop vectors summed along any path from the source give my position minus its
        np.testing.assert_allclose(vecs[b][reach], (pos - pos[0])[reach], atol=1e-9)
        hops = ref.bfs_hops(ref.adjacency(pos, RADIUS), np.arange(18) == 0)
        np.testing.assert_array_equal(reach, np.isfinite(hops))


def test_C_sum_agrees_and_counts_the_component(ref, rnet):
    def program():
        src = mid() == 0
        return C(gradient(src), "sum", 1.0)

    res = both(rnet, program, 30)
    for b in range(2):
        hops = ref.bfs_hops(ref.adjacency(rnet.positions[b], RADIUS), np.arange(18) == 0)
        assert res.outputs[b, 0] == np.isfinite(hops).sum()


def test_S_agrees(ref, rnet):
    res = both(rnet, lambda: S(40.0), 25, seed=3)
    leaders = res.outputs
    assert leaders.dtype == np.bool_
    assert leaders.any(axis=1).all()


def test_branch_and_align_agree(ref):
    net = Network.grid(4, 5, replicas=2)

    def program():
        c = rep(0, lambda n: n + 1)
        left = (mid() % 5) < 2
        side = branch(
            left,
            lambda: gradient(mid() == 0),
            lambda: rep(0.0, lambda x: x + nbr_range().sum()),
        )
        grouped = align(
            (mid() + c // 3) % 3 - 1,
            lambda k: (rep(0, lambda n: n + 1), nbr(k * 1.0).sum(), nbr(1).sum()),
        )
        return {"side": side, "grouped": grouped, "pos": sense("position")}

    res = both(net, program, 8)
    assert res.history["side"].shape == (8, 2, 20)
    assert res.history["pos"].shape == (8, 2, 20, 3)
    assert res.history["grouped"][0].dtype == np.int64


def test_random_draws_and_random_schedule_agree(rnet):
    def program():
        u = rep(random_uniform(), lambda r: r)
        return (
            random_uniform(shape=(2,)),
            random_normal(),
            random_direction(3),
            gradient(u < 0.3),
            rep(0, lambda n: n + 1),
        )

    res = both(rnet, program, 12, schedule="random", seed=8, fire_probability=0.6)
    assert res.history[0].shape == (12, 2, 18, 2)
    assert res.history[2].shape == (12, 2, 18, 3)
    fired = res.outputs[4]
    assert fired.min() > 0 and fired.max() < 12


def test_explicit_schedule_and_continued_state_agree():
    net = Network.grid(3, 3)
    mask = np.random.default_rng(0).random((3, 1, 9)) < 0.7

    def program():
        return gradient(mid() == 4), rep(0, lambda n: n + 1)

    both(net, program, 3, schedule=mask)
    a = net.run(program, 3, backend="jax")
    a2 = net.run(program, 3, backend="jax", state=a.state)  # the same compiled run, reused
    b = net.run(program, 6)
    assert_same(a2.outputs, b.outputs)
    np.testing.assert_array_equal(a2.outputs[1], 6)


def test_history_shapes_for_every_kind_of_output():
    net = Network.grid(2, 3, replicas=4)

    def program():
        return {
            "n": mid(),
            "v": sense("position") * 2.0,
            "pair": (mid() > 2, random_uniform(shape=(5,))),
            "const": 1.5,
            "vc": vec(1, 2),
            "m": mux(mid() > 2, vec(1, 0), vec(0, 1)),
        }

    r = net.run(program, 3, history=True)
    h = r.history
    assert h["n"].shape == (3, 4, 6)
    assert h["v"].shape == (3, 4, 6, 3)
    assert h["pair"][0].shape == (3, 4, 6) and h["pair"][0].dtype == np.bool_
    assert h["pair"][1].shape == (3, 4, 6, 5)
    assert h["const"].shape == (3, 4, 6)
    assert h["vc"].shape == (3, 4, 6, 3)
    assert h["m"].shape == (3, 4, 6, 3)
    assert r.outputs["v"].shape == (4, 6, 3)
    np.testing.assert_array_equal(h["const"], 1.5)
    assert net.run(program, 3).history is None


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_zero_rounds_are_refused_and_the_initial_state_is_explicit(backend):
    net = Network.grid(2, 2, replicas=3)

    def program():
        return mid(), rep(vec(), lambda v: v + vec(1, 0))

    with pytest.raises(ValueError, match="rounds must be an integer >= 1.*initial_state"):
        net.run(program, 0, history=True, backend=backend)
    s0 = net.initial_state(program, backend=backend)
    assert np.asarray(s0.outputs[1]).shape == (3, 4, 3) and int(s0.tick) == 0


def test_a_reused_program_sees_new_inputs_on_jax(ref):
    # the same program object run on other positions, sensors and seeds (same shapes)
    def program():
        return gradient(sense("src")), random_uniform()

    for seed, placement in ((1, 0), (2, 1)):
        net = Network.random(12, 35.0, box=(100.0, 100.0), seed=placement)
        src = np.arange(12) == placement * 5
        a = net.run(program, 15, sensors={"src": src}, seed=seed)
        b = net.run(program, 15, sensors={"src": src}, seed=seed, backend="jax")
        assert_same(a.outputs, b.outputs)
        want = ref.shortest_paths(ref.edge_weights(net.positions[0], 35.0), src)
        np.testing.assert_allclose(b.outputs[0][0], want, rtol=1e-12)


def test_compiled_run_is_reused_with_new_sensor_values_on_jax():
    """On JAX the compiled run is cached per program (as jax.jit caches per function), so data
    that changes between runs travels as sensors: a re-used compilation must see new values."""
    net = Network.grid(1, 4)

    def program():
        return gradient(sense("src"))

    for src in (0, 3):
        mask = np.arange(4) == src
        got = net.run(program, 6, backend="jax", sensors={"src": mask}).outputs
        want = net.run(program, 6, sensors={"src": mask}).outputs
        np.testing.assert_array_equal(got, want)
        assert got[0, src] == 0.0


def test_computed_once_is_the_function_on_both_backends() -> None:
    """``computed_once`` changes where XLA computes a value, never the value: the same numbers
    as calling the function, on numpy, eagerly on JAX, under ``jit`` with a traced tick, and
    for a tree of results."""
    from macroswarm.core.backend import computed_once, get

    jnp = get("jax")  # (64-bit mode)
    import jax

    def fn(tick, x):
        return {"a": x * tick + 1.0, "b": (x > 0.5, tick * 2)}

    x = np.linspace(0.0, 1.0, 12).reshape(3, 4)
    want = fn(np.int64(7), x)
    got_np = computed_once(np, fn, np.int64(7), x)
    got_eager = computed_once(jnp, fn, jnp.int64(7), jnp.asarray(x))
    got_jit = jax.jit(lambda t, x: computed_once(jnp, fn, t, x))(jnp.int64(7), jnp.asarray(x))
    for got in (got_np, got_eager, got_jit):  # (XLA may fuse x * t + 1 into one FMA: 1 ulp)
        np.testing.assert_allclose(np.asarray(got["a"]), want["a"], rtol=1e-15, atol=0)
        np.testing.assert_array_equal(np.asarray(got["b"][0]), want["b"][0])
        assert int(got["b"][1]) == 14
    # the predicate (args[0] >= 0) decides nothing: a negative first argument is just as good
    z = jax.jit(lambda t, x: computed_once(jnp, fn, t, x))(jnp.int64(-2), jnp.asarray(x))
    np.testing.assert_allclose(np.asarray(z["a"]), 1.0 - 2.0 * x, rtol=1e-15, atol=1e-15)


def test_computed_if_takes_one_branch_on_both_backends() -> None:
    """``computed_if`` is ``fn`` where the predicate holds and ``otherwise`` where not, on
    numpy (where the other branch is not even called), eagerly on JAX and under ``jit`` with
    a traced predicate."""
    from macroswarm.core.backend import computed_if, get

    jnp = get("jax")
    import jax

    def fn(x, k):
        return x * k + 1

    def otherwise(x, k):
        return x * 0 - 1

    def refuse(x, k):
        raise AssertionError("the branch not taken was computed")

    x = np.arange(6).reshape(2, 3)
    np.testing.assert_array_equal(computed_if(np, np.bool_(True), fn, refuse, x, 2), 2 * x + 1)
    np.testing.assert_array_equal(computed_if(np, np.any(x > 9), refuse, otherwise, x, 2), -1)
    run = jax.jit(lambda p, x: computed_if(jnp, p, fn, otherwise, x, 3))
    np.testing.assert_array_equal(np.asarray(run(jnp.bool_(True), jnp.asarray(x))), 3 * x + 1)
    np.testing.assert_array_equal(np.asarray(run(jnp.bool_(False), jnp.asarray(x))), -1)
    eager = computed_if(jnp, jnp.any(jnp.asarray(x) > 4), fn, otherwise, jnp.asarray(x), 1)
    np.testing.assert_array_equal(np.asarray(eager), x + 1)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_smallest_equals_the_first_k_of_a_sort(backend) -> None:
    from macroswarm.core.backend import get, smallest

    xp = get(backend)
    rng = np.random.default_rng(5)
    a = rng.integers(0, 6, size=(3, 7, 9)).astype(float)  # many ties
    a[rng.random(a.shape) < 0.3] = np.inf
    a[0, 0] = np.inf  # a row of infinities only
    for k in (1, 2, 3, 4, 5, 9, 12):
        got = np.asarray(smallest(xp, xp.asarray(a), k))
        want = np.sort(a, axis=-1)[..., : min(k, 9)]
        np.testing.assert_array_equal(got, want, err_msg=f"k={k}")
    assert np.asarray(smallest(xp, xp.asarray(a), 0)).shape == (3, 7, 0)
