"""The RL environments pass Gymnasium's and PettingZoo's checkers and behave as documented."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")

from macroswarm.learn.envs import OBS, SwarmEnv, SwarmParallelEnv, SwarmVectorEnv  # noqa: E402


def test_gymnasium_env_checker():
    from gymnasium.utils.env_checker import check_env

    check_env(SwarmEnv(side=3, horizon=4), skip_render_check=True)


def test_pettingzoo_parallel_api_test():
    from pettingzoo.test import parallel_api_test

    parallel_api_test(SwarmParallelEnv(side=3, horizon=4), num_cycles=8)


def test_vector_env_flocks_under_a_common_command_and_autoresets():
    env = SwarmVectorEnv(3, side=3, horizon=3, spacing=10.0)
    obs, _ = env.reset(seed=7)
    assert obs.shape == (3, 9, OBS)
    # every drone told to fly +x at full speed: they move in unison, 1 m per tick, the order
    # is 1 and no one crowds (the lattice keeps its spacing), so the reward is 1
    start = np.asarray(env.core.state.motion.pos)
    go = np.zeros((3, 9, 2))
    go[..., 0] = 1.0
    for k in range(1, 4):
        obs, reward, term, trunc, _ = env.step(go)
        np.testing.assert_allclose(reward, 1.0, atol=1e-12)
        moved = np.asarray(env.core.state.motion.pos) - start
        np.testing.assert_allclose(moved[..., 0], k, atol=1e-9)
        np.testing.assert_allclose(obs[..., 0], 1.0, atol=1e-12)  # own velocity / c
        assert not term.any() and trunc.all() == (k == 3)
    obs, reward, term, trunc, _ = env.step(go)  # (next-step autoreset: a new episode)
    assert not trunc.any() and np.all(reward == 0)
    assert np.abs(np.asarray(env.core.state.motion.vel)).max() == 0.0
    with pytest.raises(ValueError, match="action must have shape"):
        env.step(np.zeros((3, 9, 3)))
