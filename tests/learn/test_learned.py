"""learned(): composes with the other blocks; the trained example reaches its targets;
parameters save and load (and a file not ours is never overwritten)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("flax")

from macroswarm.core import mid, mux, sense, vec  # noqa: E402
from macroswarm.files import OutputError  # noqa: E402
from macroswarm.learn.blocks import (  # noqa: E402
    FEATURES,
    learned,
    load_params,
    neighbour_features,
    params_of,
    save_params,
)
from macroswarm.sim import Simulation, deployments  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "learn_flocking.py"


def _example():
    spec = importlib.util.spec_from_file_location("learn_flocking", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def test_learned_composes_with_mux_and_sees_the_neighbours():
    seen = {}

    def module(x):  # (M, F) -> (M, 2): steer along the mean relative position
        seen["shape"] = x.shape
        return x[:, 3:5]

    def program():
        f = neighbour_features(sense("velocity"), length=1.0)
        return mux(mid() == 0, vec(1.0, 0.0), learned(module, f))

    sim = Simulation(program, deployments.grid((0, 0), (2, 2), step=1.0), radius=1.5)
    r = sim.run(1.0, record=("velocity",))
    v = r.outputs["velocity"][0, 0]  # (N, 3)
    pos = sim.initial_positions[0]
    assert seen["shape"] == (9, FEATURES)
    np.testing.assert_allclose(v[0], [1.0, 0.0, 0.0])  # the mux's leader side
    for i in range(1, 9):  # the mean vector to the neighbours within 1.5 m (self excluded)
        d = np.linalg.norm(pos - pos[i], axis=1)
        nbrs = (d > 0) & (d <= 1.5)
        np.testing.assert_allclose(v[i], (pos[nbrs] - pos[i]).mean(axis=0), atol=1e-12)


@pytest.fixture(scope="module")
def trained():
    """One quick training + evaluation of the example, shared by the asserts below."""
    ex = _example()
    return ex, ex.main(quick=True)


def test_trained_example_learns(trained):
    _, m = trained
    assert m["loss_last"] < m["loss_first"], m


@pytest.mark.parametrize("name", ["unseen", "large"])
def test_trained_example_flocks_on_unseen_seeds_and_a_4x_swarm(trained, name):
    ex, m = trained
    assert m[f"{name}_order"] > 0.9, m
    assert m[f"{name}_closest"] > ex.COLLISION, m


def test_policy_is_float64_whatever_the_mode_before():
    """The example switches 64-bit mode on itself: its parameters (and so its training) do not
    depend on whether an earlier test or import did."""
    import jax

    ex = _example()
    before = jax.config.jax_enable_x64
    try:
        jax.config.update("jax_enable_x64", False)
        net = ex.policy(seed=0)
        assert jax.config.jax_enable_x64
    finally:
        jax.config.update("jax_enable_x64", before)
    for leaf in _leaves(params_of(net)):
        assert leaf.dtype == np.float64
    for leaf in _leaves(params_of(net.out)):  # the rule starts as normalize(v)
        np.testing.assert_array_equal(leaf, 0.0)


def test_save_and_load(tmp_path):
    ex = _example()
    a, b = ex.policy(seed=0), ex.policy(seed=1)
    path = save_params(tmp_path / "p.npz", a)
    loaded = load_params(path, b)
    for x, y in zip(_leaves(params_of(a)), _leaves(params_of(loaded)), strict=True):
        np.testing.assert_array_equal(x, y)
    with pytest.raises(OutputError, match="overwrite=True"):
        save_params(path, b)
    save_params(path, b, overwrite=True)
    foreign = tmp_path / "other.npz"
    np.savez(foreign, w=np.zeros(2))
    with pytest.raises(OutputError, match="not written by save_params"):
        save_params(foreign, a, overwrite=True)
    with pytest.raises(ValueError, match="not written by save_params"):
        load_params(foreign, a)


def _leaves(tree):
    import jax

    return [np.asarray(x) for x in jax.tree_util.tree_leaves(tree)]
