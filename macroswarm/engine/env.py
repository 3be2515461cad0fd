"""The one builder of a round's :class:`~macroswarm.core.context.RoundEnv`.

Every runner — :class:`~macroswarm.sim.Network` (a fixed topology), the moving-swarm
:class:`~macroswarm.sim.Simulation` and the real-device runtime (``B = 1``, ``N = 1``, ``K`` =
its neighbours + 1) — assembles what a round reads through :func:`round_env`, so ``timestamp``
and ``delta_time`` mean the same everywhere.

Example (one device with two neighbours, standalone)::

    >>> import numpy as np
    >>> from macroswarm.core.context import EmptyInbox
    >>> from macroswarm.engine import round_env
    >>> env = round_env(
    ...     np, ids=np.array([[7]]), seeds=np.array([0], np.uint64), tick=3, time=3.0,
    ...     sensors={}, nbr_vector=np.zeros((1, 1, 3, 3)), nbr_valid=np.ones((1, 1, 3), bool),
    ...     inbox=EmptyInbox(np, 3), dt=1.0)
    >>> env.time.shape, env.dt.shape
    ((1, 1), (1, 1))
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core.context import Inbox, RoundEnv


def round_env(
    xp: Any,
    *,
    ids: Any,
    seeds: Any,
    tick: Any,
    time: Any,
    sensors: dict[str, Any],
    nbr_vector: Any,
    nbr_valid: Any,
    inbox: Inbox,
    dt: Any = None,
    last_round: Any = None,
    first_dt: Any = None,
    active: Any = None,
    nbr_distance: Any = None,
    nbr_at: Any = None,
) -> RoundEnv:
    """What a round reads, for ``B`` replicas × ``N`` devices.

    Args:
        xp: the array namespace (numpy or jax.numpy).
        ids: ``(B, N)`` int64 device ids (``mid``).
        seeds: ``(B,)`` replica seeds (uint64: counter-based randomness).
        tick: the round counter (a scalar); part of every random draw's key.
        time: the current time, s: a scalar (the same for everyone) or ``(B, N)``.
        sensors: name → ``(B, N, ...)`` arrays (``sense``).
        nbr_vector: ``(B, N, K, 3)`` vectors from each device to each neighbour slot, m.
        nbr_valid: ``(B, N, K)`` real neighbours (slot 0, self, always true).
        inbox: what each device received from its neighbours.
        dt: ``delta_time``, s, when the runner knows it exactly (a scalar or ``(B, N)``);
            otherwise give ``last_round`` and ``first_dt``.
        last_round: ``(B, N)`` time of each device's previous round, s (``-inf``: none yet);
            ``delta_time`` is then ``time - last_round``.
        first_dt: ``delta_time`` of a device's first round (a scalar or ``(B, 1)``), s.
        active: ``(B, N)`` devices that compute at all (None: everyone).
        nbr_distance: ``(B, N, K)`` norms of ``nbr_vector`` if at hand, else None.
        nbr_at: ``slot (B, N) -> (B, N, 3)``, ``nbr_vector`` at one slot per device computed
            there alone (bit for bit the same values), if the platform can; else None.
    Returns:
        The :class:`RoundEnv`, with ``time`` and ``dt`` ``(B, N)``.
    """
    shape = tuple(ids.shape)
    t = xp.zeros(shape) + time
    if dt is not None:
        d = xp.zeros(shape) + dt
    elif last_round is not None and first_dt is not None:
        d = xp.where(last_round > -np.inf, t - last_round, first_dt)
    else:
        raise ValueError("round_env needs dt, or last_round and first_dt")
    return RoundEnv(
        xp=xp,
        ids=ids,
        seed=seeds,
        tick=tick,
        time=t,
        dt=d,
        sensors=sensors,
        nbr_vector=nbr_vector,
        nbr_valid=nbr_valid,
        inbox=inbox,
        active=active,
        nbr_distance=nbr_distance,
        nbr_at=nbr_at,
    )
