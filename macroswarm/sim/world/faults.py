"""Node failures: a fraction of the devices removed at a time, optionally back later.

Exactly ``round(fraction · N)`` devices of a replica fail (half-way values round up), chosen by
ranking counter-based draws of (replica seed, event index, device id), so the choice does not
depend on the batch. A removed device neither computes nor is anyone's neighbour; its position
is frozen. When it comes back (``back_at``) it restarts with fresh state (every ``rep`` from its
init, nothing received).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...core.random import stable_hash, uniform
from ...engine.checks import per_replica
from ...files import jsonable


@dataclass(frozen=True)
class Failures:
    """One failure event.

    Attributes:
        fraction: fraction K of the devices removed, in [0, 1] (a number or one per replica).
        at: time T_k of the removal, s (a number or one per replica).
        back_at: time the removed devices come back, s (None: never).
        protected: ``(N,)`` boolean mask (or a list of ids) of devices that never fail, e.g.
            the leader; the fraction still counts all N devices.
    """

    fraction: Any
    at: Any
    back_at: Any = None
    protected: Any = None

    def resolve(self, seeds: np.ndarray, n: int, index: int) -> dict[str, np.ndarray]:
        """``removed`` ``(B, N)`` bool, ``at`` ``(B,)`` and ``back`` ``(B,)`` seconds."""
        b = len(seeds)
        frac = per_replica(self.fraction, b, "failure fraction", low=0.0, high=1.0)
        at = per_replica(self.at, b, "failure time", low=0.0, unit="s")
        back = (
            np.full(b, np.inf)
            if self.back_at is None
            else per_replica(self.back_at, b, "failure back_at", low=0.0, allow_inf=True)
        )
        if np.any(back <= at):
            raise ValueError(
                f"failure back_at must be after at, got at={self.at}, back_at={self.back_at}"
            )
        prot = np.zeros(n, dtype=bool)
        if self.protected is not None:
            p = np.asarray(self.protected)
            if p.dtype == bool:
                if p.shape != (n,):
                    raise ValueError(
                        f"failure protected mask must have shape (N,) = ({n},), got {p.shape}"
                    )
                prot = p.copy()
            else:
                ids = p.astype(np.int64).ravel()
                if ids.size and (ids.min() < 0 or ids.max() >= n):
                    raise ValueError(
                        f"failure protected ids must be in 0..{n - 1}, got {self.protected!r}"
                    )
                prot[ids] = True
        count = np.floor(frac * n + 0.5).astype(np.int64)
        if np.any(count > n - prot.sum()):
            raise ValueError(
                f"cannot remove {int(count.max())} of {n} devices with {int(prot.sum())} "
                "protected; lower the fraction or protect fewer devices"
            )
        ids = np.broadcast_to(np.arange(n, dtype=np.int64), (b, n))
        u = uniform(np, np.asarray(seeds, np.uint64), index, stable_hash("failures"), ids)
        u = np.where(prot, 2.0, u)
        rank = np.argsort(np.argsort(u, axis=1, kind="stable"), axis=1, kind="stable")
        removed = rank < count[:, None]
        return {"removed": removed, "at": at, "back": back, "count": count}

    def config(self, resolved: dict[str, np.ndarray]) -> dict[str, Any]:
        return jsonable(
            {
                "fraction": self.fraction,
                "at": resolved["at"],
                "back_at": resolved["back"],
                "count": resolved["count"],
                "protected": None
                if self.protected is None
                else np.flatnonzero(np.asarray(self.protected)).tolist()
                if np.asarray(self.protected).dtype == bool
                else np.asarray(self.protected).tolist(),
            }
        )


def as_events(failures: Failures | Sequence[Failures] | None) -> list[Failures]:
    """``failures`` as a list of events (None → none)."""
    if failures is None:
        return []
    if isinstance(failures, Failures):
        return [failures]
    out = list(failures)
    if not all(isinstance(f, Failures) for f in out):
        raise ValueError("failures must be a Failures(...) or a list of them")
    return out


def alive_at(xp: Any, static: dict[str, Any], t: Any) -> Any:
    """``(B, N)`` devices not removed at time ``t`` (static from :func:`stack`)."""
    removed = static["removed"]  # (E, B, N)
    down = removed & (static["at"][:, :, None] <= t) & (t < static["back"][:, :, None])
    return ~down.any(axis=0)


def stack(resolved: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The events' arrays stacked on a leading event axis."""
    return {
        "removed": np.stack([r["removed"] for r in resolved]),
        "at": np.stack([r["at"] for r in resolved]),
        "back": np.stack([r["back"] for r in resolved]),
    }
