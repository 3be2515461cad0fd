"""Reinforcement-learning environments over a simulated swarm (Gymnasium, PettingZoo).

The swarm's program reads an *action field*: ``velocity = clamp(sense("action")) · max_speed``
(:func:`action_program`), where ``action`` ``(B, N, 3)`` is a constant sensor of the
Simulation that each step replaces in the :class:`~macroswarm.sim.World` (same shape, so the
jitted tick is compiled once). One env step is ``ticks`` simulator ticks (JAX).

Observation of device i, ``(OBS,)``, dimensionless: own velocity ``v_i / c`` (2), the mean
relative position of its neighbours ``mean_j r_ij / L`` (2), their mean relative velocity
``mean_j (v_j − v_i) / c`` (2), the vector to its nearest neighbour ``r_i,nn / L`` (2) and its
neighbour count / 10 (1) (x, y only: the swarm is planar; ``L`` = ``spacing``, ``c`` =
``max_speed``). Reward of a replica: the order parameter minus ``crowding`` (the fraction of
devices closer than ``spacing / 2`` to a neighbour): flock, and keep apart.

* :class:`SwarmVectorEnv` — a ``gymnasium.vector.VectorEnv`` of B replicas batched in one
  Simulation (obs ``(B, N, OBS)``, actions ``(B, N, 2)`` in ``[−1, 1]``, rewards ``(B,)``);
* :class:`SwarmEnv` — one swarm as a ``gymnasium.Env`` (what Gymnasium's env checker takes);
* :class:`SwarmParallelEnv` — a PettingZoo ``ParallelEnv``: agents = devices.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core import Field, sense
from ..sim import Simulation, deployments

OBS = 9
"""The length of one device's observation."""


def action_program(max_speed: float) -> Any:
    """The program: ``{"velocity": clamp(sense("action"), 1) · max_speed}`` (m/s)."""

    def program() -> Any:
        a = sense("action")
        xp = a.xp
        n = xp.sqrt((a.data * a.data).sum(axis=-1, keepdims=True))
        return {"velocity": Field(a.data / xp.maximum(n, 1.0) * max_speed)}

    return program


class SwarmCore:
    """The shared machinery: B replicas × N devices, reset and step on JAX.

    Args:
        side: the swarm is ``side × side`` drones on a lattice ``spacing`` m apart (N = side²).
        replicas: B. spacing: m. radius: communication range, m. max_speed: m/s.
        ticks: simulator ticks (1 s) per env step. horizon: env steps per episode.
    """

    def __init__(
        self,
        side: int = 4,
        replicas: int = 1,
        *,
        spacing: float = 10.0,
        radius: float = 30.0,
        max_speed: float = 1.0,
        ticks: int = 1,
        horizon: int = 100,
    ) -> None:
        import jax

        for name, v in (("side", side), ("replicas", replicas), ("ticks", ticks)):
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"{name} must be an int >= 1, got {v!r}")
        if not (isinstance(horizon, int) and horizon >= 1):
            raise ValueError(f"horizon must be an int >= 1 env steps, got {horizon!r}")
        self.side, self.b, self.n = side, replicas, side * side
        self.spacing, self.radius, self.max_speed = spacing, radius, max_speed
        self.ticks, self.horizon = ticks, horizon
        self.program = action_program(max_speed)
        self._step = None
        self.t = 0
        self._jax = jax

    def simulation(self, seed: int) -> Simulation:
        """The Simulation of replicas ``seed .. seed + B − 1``."""
        end = (self.side - 1) * self.spacing
        return Simulation(
            self.program,
            deployments.grid((0, 0), (end, end), step=self.spacing, jitter=self.spacing / 5),
            replicas=self.b,
            seed=seed,
            radius=self.radius,
            max_speed=self.max_speed,
            capacity=self.n,
            sensors={"action": np.zeros((self.b, self.n, 3))},
            backend="jax",
        )

    def reset(self, seed: int) -> np.ndarray:
        """Start new episodes; returns the observations ``(B, N, OBS)``."""
        import jax
        import jax.numpy as jnp

        sim = self.simulation(seed)
        world, self.state = sim.init(float(self.ticks * (self.horizon + 1)))
        self.world = world
        if self._step is None:
            tick = sim.pure_step(self.state)
            ticks, spacing, speed = self.ticks, self.spacing, self.max_speed

            def step(w: Any, s: Any, action: Any) -> Any:
                a = jnp.concatenate([action, jnp.zeros_like(action[..., :1])], axis=-1)
                w = _with_action(w, a)
                s = jax.lax.fori_loop(0, ticks, lambda _, c: tick(w, c), s)
                obs, reward = observe(s, spacing, speed)
                return s, obs, reward

            self._step = jax.jit(step)
            self._observe = jax.jit(lambda s: observe(s, spacing, speed))
        self.t = 0
        return np.asarray(self._observe(self.state)[0])

    def step(self, action: Any) -> tuple[np.ndarray, np.ndarray, bool]:
        """Apply ``action`` ``(B, N, 2)`` for ``ticks`` ticks: (obs, rewards ``(B,)``,
        truncated)."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.b, self.n, 2):
            raise ValueError(
                f"action must have shape (B, N, 2) = {(self.b, self.n, 2)}, got {a.shape}"
            )
        self.state, obs, reward = self._step(self.world, self.state, a)
        self.t += 1
        return np.asarray(obs), np.asarray(reward), self.t >= self.horizon


def _with_action(world: Any, action: Any) -> Any:
    from dataclasses import replace

    return replace(world, consts={**world.consts, "action": action})


def observe(state: Any, spacing: float, speed: float) -> tuple[Any, Any]:
    """``(obs (B, N, OBS), reward (B,))`` of a state (see the module docstring)."""
    import jax.numpy as jnp

    pos, vel = state.motion.pos, state.motion.vel
    idx, valid = state.links.idx, state.links.valid  # (B, N, K), slot 0 = self
    b = jnp.arange(pos.shape[0])[:, None, None]
    rel = pos[b, idx] - pos[:, :, None, :]  # (B, N, K, 3)
    dv = vel[b, idx] - vel[:, :, None, :]
    m = valid.at[:, :, 0].set(False)
    cnt = m.sum(-1)
    w = m[..., None] / jnp.maximum(cnt, 1)[..., None, None]
    d2 = jnp.where(m, (rel * rel).sum(-1), jnp.inf)
    nn = jnp.argmin(d2, axis=-1)
    to_nn = jnp.take_along_axis(rel, nn[..., None, None], axis=2)[:, :, 0]
    to_nn = jnp.where((cnt > 0)[..., None], to_nn, 0.0)
    obs = jnp.concatenate(
        [
            vel[..., :2] / speed,
            (rel * w).sum(2)[..., :2] / spacing,
            (dv * w).sum(2)[..., :2] / speed,
            to_nn[..., :2] / spacing,
            cnt[..., None] / 10.0,
        ],
        axis=-1,
    )
    s = jnp.sqrt((vel * vel).sum(-1))
    h = jnp.where((s > 0)[..., None], vel / jnp.where(s > 0, s, 1.0)[..., None], 0.0)
    order = jnp.sqrt((h.sum(1) ** 2).sum(-1)) / pos.shape[1]
    near = jnp.sqrt(jnp.min(d2, axis=-1))
    crowding = (near < spacing / 2).mean(-1)
    return obs, order - crowding


class SwarmVectorEnv:
    """A Gymnasium vector env: B replicas of one swarm batched in one Simulation.

    Observations ``(B, N, OBS)``, actions ``(B, N, 2)`` in ``[−1, 1]`` (each device's velocity
    command, × ``max_speed``), rewards ``(B,)``; every episode ends (truncated) after
    ``horizon`` steps and the next step resets (Gymnasium's next-step autoreset).
    Keywords: those of :class:`SwarmCore`.
    """

    def __new__(cls, num_envs: int = 1, **kw: Any) -> Any:
        return _vector_class()(num_envs, **kw)


def _vector_class() -> type:
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode, VectorEnv

    class _SwarmVectorEnv(VectorEnv):
        metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

        def __init__(self, num_envs: int = 1, **kw: Any) -> None:
            self.core = SwarmCore(replicas=num_envs, **kw)
            n = self.core.n
            self.num_envs = num_envs
            self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (n, OBS), np.float64)
            self.single_action_space = gym.spaces.Box(-1.0, 1.0, (n, 2), np.float64)
            self.observation_space = gym.vector.utils.batch_space(
                self.single_observation_space, num_envs
            )
            self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
            self._seed = 0
            self._done = False

        def reset(self, *, seed: int | None = None, options: dict | None = None) -> Any:
            if seed is not None:
                self._seed = int(seed)
            else:
                self._seed += self.num_envs
            self._done = False
            return self.core.reset(self._seed), {}

        def step(self, actions: Any) -> Any:
            b = self.num_envs
            if self._done:
                obs, _ = self.reset()
                z = np.zeros(b, bool)
                return obs, np.zeros(b), z, z, {}
            obs, reward, trunc = self.core.step(actions)
            self._done = trunc
            return obs, reward, np.zeros(b, bool), np.full(b, trunc), {}

    return _SwarmVectorEnv


class SwarmEnv:
    """One swarm as a ``gymnasium.Env``: obs ``(N, OBS)``, action ``(N, 2)``, a float reward.
    Keywords: those of :class:`SwarmCore` (``replicas`` is 1)."""

    def __new__(cls, **kw: Any) -> Any:
        import gymnasium as gym

        class _SwarmEnv(gym.Env):
            metadata = {"render_modes": []}

            def __init__(self, **kw: Any) -> None:
                self.core = SwarmCore(replicas=1, **kw)
                n = self.core.n
                self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n, OBS), np.float64)
                self.action_space = gym.spaces.Box(-1.0, 1.0, (n, 2), np.float64)

            def reset(self, *, seed: int | None = None, options: dict | None = None) -> Any:
                super().reset(seed=seed)
                s = int(self.np_random.integers(0, 2**31)) if seed is None else int(seed)
                return self.core.reset(s)[0], {}

            def step(self, action: Any) -> Any:
                obs, reward, trunc = self.core.step(np.asarray(action)[None])
                return obs[0], float(reward[0]), False, bool(trunc), {}

        return _SwarmEnv(**kw)


class SwarmParallelEnv:
    """A PettingZoo ``ParallelEnv``: agents ``drone_0 .. drone_{N−1}`` (the devices), each
    observing ``(OBS,)`` and acting ``(2,)`` in ``[−1, 1]``; every agent gets the swarm's
    reward. Keywords: those of :class:`SwarmCore` (``replicas`` is 1)."""

    def __new__(cls, **kw: Any) -> Any:
        import gymnasium as gym
        from pettingzoo import ParallelEnv

        class _SwarmParallelEnv(ParallelEnv):
            metadata = {"name": "macroswarm_swarm_v0", "render_modes": []}

            def __init__(self, **kw: Any) -> None:
                self.core = SwarmCore(replicas=1, **kw)
                self.possible_agents = [f"drone_{i}" for i in range(self.core.n)]
                self.agents: list[str] = []
                self._obs = gym.spaces.Box(-np.inf, np.inf, (OBS,), np.float64)
                self._act = gym.spaces.Box(-1.0, 1.0, (2,), np.float64)
                self._rng = np.random.default_rng()

            def observation_space(self, agent: str) -> Any:
                return self._obs

            def action_space(self, agent: str) -> Any:
                return self._act

            def _split(self, obs: np.ndarray) -> dict[str, np.ndarray]:
                return {a: obs[0, i] for i, a in enumerate(self.possible_agents)}

            def reset(self, seed: int | None = None, options: dict | None = None) -> Any:
                if seed is not None:
                    self._rng = np.random.default_rng(seed)
                    for space in (self._obs, self._act):
                        space.seed(seed)
                s = int(self._rng.integers(0, 2**31)) if seed is None else int(seed)
                self.agents = list(self.possible_agents)
                obs = self._split(self.core.reset(s))
                return obs, {a: {} for a in self.agents}

            def step(self, actions: dict[str, Any]) -> Any:
                a = np.zeros((1, self.core.n, 2))
                for i, name in enumerate(self.possible_agents):
                    if name in actions:
                        a[0, i] = actions[name]
                obs, reward, trunc = self.core.step(a)
                agents = self.agents
                out = self._split(obs)
                rewards = {n: float(reward[0]) for n in agents}
                terms = {n: False for n in agents}
                truncs = {n: bool(trunc) for n in agents}
                infos: dict[str, dict] = {n: {} for n in agents}
                if trunc:
                    self.agents = []
                return {n: out[n] for n in agents}, rewards, terms, truncs, infos

        return _SwarmParallelEnv(**kw)


__all__ = [
    "OBS",
    "SwarmCore",
    "SwarmEnv",
    "SwarmParallelEnv",
    "SwarmVectorEnv",
    "action_program",
    "observe",
]
