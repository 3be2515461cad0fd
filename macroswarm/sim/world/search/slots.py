"""The slot layout every search returns, and padding it to a capacity.

``idx`` ``(B, N, K)`` and ``valid`` ``(B, N, K)``: slot 0 is the device itself (always valid);
slots ``1..K-1`` hold its unit-disk neighbours (true distance ``<= radius``, both alive) by
ascending id; unused slots hold the device itself, invalid.
"""

from __future__ import annotations

from typing import Any


def pad_slots(xp: Any, idx: Any, valid: Any, k: int) -> tuple[Any, Any]:
    """Pad a slot layout to ``k`` slots (self id, invalid)."""
    b, n, kk = idx.shape
    if kk >= k:
        return idx, valid
    selfs = xp.broadcast_to(xp.arange(n, dtype=idx.dtype)[None, :, None], (b, n, k - kk))
    return (
        xp.concatenate([idx, selfs], axis=2),
        xp.concatenate([valid, xp.zeros((b, n, k - kk), dtype=bool)], axis=2),
    )
