"""Learnable swarms (the ``[learn]`` extra): gradients through a run, tuning, learned blocks.

* :func:`value_and_grad` — reverse-mode gradient of an objective over a whole JAX run
  (:mod:`.gradients`), memory bounded by checkpointed chunks;
* :mod:`.objectives` — differentiable (NaN-free) metrics to build objectives from;
* :mod:`.tune` — ``macroswarm tune``: Adam (or a grid) on a scenario's float parameters;
* :mod:`.blocks` — ``learned(module, features)``: a Flax NNX module inside a program;
* :mod:`.envs` — a Gymnasium vector env and a PettingZoo ParallelEnv over a swarm.

Importing it imports no JAX (the ``tune`` command registers cheaply); :func:`value_and_grad`
and the environments switch JAX to 64-bit mode (``jax_enable_x64``), as ``backend="jax"``
does.
"""

from __future__ import annotations

from .gradients import GradientError, Rollout, frame_of, rollout_fn, value_and_grad

__all__ = ["GradientError", "Rollout", "frame_of", "rollout_fn", "value_and_grad"]
