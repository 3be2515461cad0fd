"""Election: sparse choice of leaders about ``grain`` apart (ScaFi ``S``).

Every device draws a random uid once (a random number, tie-broken by its id) and keeps it.
Devices share a (leader uid, distance) pair; a device farther than ``grain`` from its leader
proposes itself, one at least ``grain / 2`` away yields, and the others take the smallest
candidate among neighbours that are within ``grain / 2``. Self-stabilising.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..core import Field, NbrField, as_field, mid, mux, nbr, random_uniform, rep
from ..core.types import FieldLike
from .spreading import G, metric_field


def _lexmin(a: NbrField, b: NbrField) -> tuple[Field, Field]:
    """Lexicographic minimum of pairs ``(a, b)`` over the neighbourhood, self included."""
    amin = a.min()
    tie = a == amin
    bmin = mux(tie, b, np.inf).min()
    return amin, bmin


def S(
    grain: float, metric: Callable[[], NbrField] | None = None, uid: FieldLike | None = None
) -> Field:
    """Sparse choice (ScaFi ``S``): true at elected leaders, spaced about ``grain`` apart.

    Args:
        grain: the leaders' mutual distance in metres (a Python number).
        metric: neighbour distances (default :func:`nbr_range`).
        uid: the random number part of each device's uid (default: drawn once per device with
            :func:`random_uniform` and kept by a ``rep``).
    Returns:
        Boolean field ``(B, N)``.

    Example:
        >>> leaders = S(100.0)
    """
    grain = float(grain)
    if not grain > 0:
        raise ValueError(f"S: grain must be a positive number of metres, got {grain}")
    u = rep(random_uniform(), lambda r: r) if uid is None else uid
    u = as_field(u).astype(np.float64)
    if u.value_shape != ():
        raise ValueError(f"S: uid must be one number per device, got value shape {u.value_shape}")
    my_id = mid().astype(np.float64)

    def compete(lead: Any) -> Any:
        lu, lid = lead
        is_lead = (lu == u) & (lid == my_id)
        # distance to my leader; +inf where no leader is reachable (G's default value), so that
        # a device whose leader is gone proposes itself (0.0 there would keep a dead leader
        # forever and S would not self-stabilise)
        d = G(is_lead, mux(is_lead, 0.0, np.inf), lambda v: v + metric_field(metric), metric)
        nd = nbr(d) + metric_field(metric)
        cand_u = mux(nd >= 0.5 * grain, np.inf, nbr(lu))
        cand_id = mux(nd >= 0.5 * grain, nbr(my_id), nbr(lid))
        best_u, best_id = _lexmin(cand_u, cand_id)
        far = d > grain
        mid_way = d >= 0.5 * grain
        new_u = mux(far, u, mux(mid_way, np.inf, best_u))
        new_id = mux(far, my_id, mux(mid_way, my_id, best_id))
        return (new_u, new_id)

    lu, lid = rep((u, my_id), compete)
    return (lu == u) & (lid == my_id)
