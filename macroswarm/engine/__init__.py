"""The round runtime shared by every runner: what happens around one evaluation of a round.

:mod:`macroswarm.core` evaluates a program once (``evaluate(program, env, state)``); this layer
is what a runner does around it, written once for :class:`~macroswarm.sim.Network` (a fixed
topology), :class:`~macroswarm.sim.Simulation` (a moving swarm) and a real-device runtime:

* :func:`round_env` — the one builder of a round's :class:`~macroswarm.core.context.RoundEnv`
  (usable standalone: a device runtime builds its ``B = 1``, ``N = 1`` environment with it);
* :func:`discover` — the program's structure from one round on an empty state;
* :func:`aggregate` — the platform round of every runner: evaluate → check the structure →
  split the outputs → commit where fired (:mod:`.platform`);
* :mod:`.inbox` — what a round reads of its neighbours: :class:`EmptyInbox`,
  :class:`GatherInbox` (fixed table), :class:`RingInbox` (lossy, with retention);
* :mod:`.commit` — keeping a round's results only for the devices that fire;
* :class:`Schedule` — when devices fire (sync, periodic, poisson, bernoulli, explicit);
* :class:`JitCache` — the one policy for compiled JAX programs;
* :mod:`.checks` — input validation shared by the runners (seeds, dt, sensors, ranges).

It imports only :mod:`macroswarm.core` and :mod:`macroswarm.files`.
"""

from ..core.round import discover
from .checks import device_sensors, positive_dt, replica_seeds
from .commit import check_structure, commit, tree_replace, tree_where
from .env import round_env
from .inbox import EmptyInbox, GatherInbox, RingInbox
from .jit import JitCache
from .platform import Round, aggregate, split_outputs
from .schedule import Resolved, Schedule

__all__ = [
    "EmptyInbox",
    "GatherInbox",
    "JitCache",
    "Resolved",
    "RingInbox",
    "Round",
    "Schedule",
    "aggregate",
    "check_structure",
    "commit",
    "device_sensors",
    "discover",
    "positive_dt",
    "replica_seeds",
    "round_env",
    "split_outputs",
    "tree_replace",
    "tree_where",
]
