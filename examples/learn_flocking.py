"""Learn a flocking-with-spacing rule by gradient through the simulation (``[learn]`` extra).

The program is the paper's flocking schema with a learned operator::

    rep(brownian(), v -> normalize(v + learned(policy, neighbour_features(v)))) * speed

``policy`` is a small Flax NNX network (13 features → 8 → 2, float64) whose output layer starts
at zero, so the initial rule is ``normalize(v)`` (every drone keeps its random heading). Its
parameters are trained with Adam (gradients clipped to norm 1) on
``−order + ((nearest − D)/D)² + softplus(4 − soft_min_distance)`` over a batch of 16 seeds of
a 20 s run, by reverse mode through every tick (``macroswarm.learn.value_and_grad``). The
trained rule is then run for 60 s on seeds it never saw and on a swarm 4× larger; the
parameters are saved and loaded back. Run: ``python examples/learn_flocking.py``.

JAX runs in 64-bit mode (``jax_enable_x64``, as ``backend="jax"`` does), switched on before
the policy is made: the parameters are float64 whether or not anything enabled it earlier, so
the training is the same alone and inside a test suite.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from macroswarm.core import normalize, rep
from macroswarm.learn import objectives, value_and_grad
from macroswarm.learn.blocks import (
    FEATURES,
    learned,
    load_params,
    merged,
    neighbour_features,
    params_of,
    save_params,
)
from macroswarm.metrics import min_distance, nearest, order
from macroswarm.sim import Simulation, deployments
from macroswarm.swarm.movement import brownian

SPACING = 10.0
"""D, the wanted nearest-neighbour distance, m."""

COLLISION = 2.0
"""Two drones closer than this collide, m."""


def policy(seed: int = 0):
    """The network: ``tanh`` MLP 13 → 8 → 2, float64, the output layer zero (the rule starts
    as ``normalize(v)``)."""
    import jax

    # The project's precision (macroswarm.core.backend), before any parameter is made: with
    # 64-bit mode off, param_dtype=float64 would silently give float32 parameters.
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    from flax import nnx

    class Policy(nnx.Module):
        def __init__(self, rngs: nnx.Rngs) -> None:
            self.hidden = nnx.Linear(FEATURES, 8, rngs=rngs, param_dtype=jnp.float64)
            self.out = nnx.Linear(
                8, 2, rngs=rngs, param_dtype=jnp.float64, kernel_init=nnx.initializers.zeros
            )

        def __call__(self, x):
            return self.out(jnp.tanh(self.hidden(x)))

    return Policy(nnx.Rngs(seed))


def simulation(module, side: int, seed: int, replicas: int) -> Simulation:
    """``side × side`` drones on an 8 m lattice running the learned flocking rule at 1 m/s."""

    def program():
        def step(v):
            return normalize(v + learned(module, neighbour_features(v, length=SPACING)))

        return rep(brownian(), step) * 1.0

    end = (side - 1) * 8.0
    return Simulation(
        program,
        deployments.grid((0, 0), (end, end), step=8.0, jitter=2.0),
        replicas=replicas,
        seed=seed,
        radius=30.0,
        backend="jax",
    )


def train(
    steps: int, side: int = 4, replicas: int = 16, duration: float = 20.0, seed: int = 0
) -> tuple[Any, list[float]]:
    """Train ``policy(seed)`` for ``steps`` Adam steps (learning rate 0.02, gradient clipped
    to global norm 1) on ``replicas`` seeds of a ``duration`` s run; returns (module, losses).

    The short run keeps the reverse-mode gradient informative (over 40 s from random headings
    its norm reaches 10²–10³ and jumps between steps); the clipping stops the large early
    gradients from swamping Adam's scale; 16 replicas average the seed-to-seed noise (they
    cost little more than 4, being one batch).
    """
    import jax
    import optax

    net = policy(seed)
    soft = objectives.soft_min_distance(0.5)

    def loss(r):
        settled = slice(-10, None)
        o = r.metrics["order"][settled].mean()
        near = r.metrics["nearest"][settled].mean()
        closest = r.metrics["closest"].min(axis=0).mean()
        return -o + ((near - SPACING) / SPACING) ** 2 + jax.nn.softplus(2 * COLLISION - closest)

    vg = value_and_grad(
        lambda th: simulation(merged(net, th), side, seed, replicas),
        loss,
        duration,
        metrics={"order": objectives.order, "nearest": objectives.nearest, "closest": soft},
        mode="reverse",
    )
    theta = params_of(net)
    opt = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(0.02))
    state = opt.init(theta)
    losses = []
    for _ in range(steps):
        value, g = vg(theta)
        losses.append(float(value))
        updates, state = opt.update(g, state, theta)
        theta = optax.apply_updates(theta, updates)
    return merged(net, theta), losses


def evaluate(module, side: int, seed: int, replicas: int = 3, duration: float = 60.0):
    """``(order, nearest, closest)`` of the trained rule at the end of a run: the mean order
    and nearest distance (m) of the last sample, the closest pair over the whole run (m)."""
    r = simulation(module, side, seed, replicas).run(
        duration, metrics={"order": order, "nearest": nearest, "closest": min_distance}
    )
    m = r.metrics
    return float(m["order"][-1].min()), float(m["nearest"][-1].mean()), float(m["closest"].min())


def main(quick: bool = False) -> dict[str, float]:
    """Train (30 steps quick, 80 otherwise), evaluate on unseen seeds (4×4 drones) and on a
    4× swarm (8×8), save and load the parameters.

    Returns:
        ``loss_first`` / ``loss_last``, and for the
        unseen seeds (``unseen_*``) and the 4× swarm (``large_*``): ``order`` (the least over
        the replicas), ``nearest`` (m) and ``closest`` (m, the closest pair of the run).
    """
    module, losses = train(30 if quick else 80)
    out = {"loss_first": losses[0], "loss_last": losses[-1]}
    with tempfile.TemporaryDirectory() as tmp:
        path = save_params(Path(tmp) / "policy.npz", module)
        module = load_params(path, policy(seed=1))  # (another init: the file decides)
    for name, side, seed in (("unseen", 4, 100), ("large", 8, 200)):
        o, near, closest = evaluate(module, side, seed)
        out.update({f"{name}_order": o, f"{name}_nearest": near, f"{name}_closest": closest})
    return out


if __name__ == "__main__":
    for k, v in main().items():
        print(f"{k:>16} = {v:.4g}")
