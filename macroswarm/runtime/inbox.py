"""The device's inbox: the neighbours' exports for the core's round (B = N = 1).

This is the one module of the runtime that couples to the round runtime's inbox protocol
(:class:`macroswarm.core.context.Inbox`, the protocol the simulator's inboxes implement):
``read`` and ``read_root`` give values ``(1, 1, K-1, ...)`` per leaf and the mask
``(1, 1, K-1)`` of the neighbours that exported ``path`` in their last round; ``pickers`` has
no one-slot readers to offer.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core.context import ContextError
from .codec import CodecError, Layout


class DeviceInbox:
    """The exports of the ``K-1`` neighbours of this round.

    Args:
        layout: the program's wire layout.
        records: ``(K-1,)`` structured records (the neighbours' last exports, slot order).
    """

    def __init__(self, layout: Layout, records: np.ndarray) -> None:
        self.layout = layout
        self.records = records

    def read(self, path: str, leaves: list[Any]) -> tuple[list[Any], Any]:
        """Neighbours' last export at ``path``: ``(values (1, 1, K-1, ...), mask (1, 1, K-1))``."""
        try:
            vals, mask = self.layout.column(self.records, path)
        except CodecError as e:
            raise ContextError(str(e)) from None
        k1 = self.records.shape[0]
        out = [np.asarray(v).reshape((1, 1, k1) + v.shape[1:]) for v in vals]
        return out, np.asarray(mask).reshape(1, 1, k1)

    def read_root(self, path: str, leaves: list[Any]) -> tuple[list[Any], Any]:
        """:meth:`read` of a path outside every ``branch`` / ``align``: the same (every slot
        holds a neighbour in range)."""
        return self.read(path, leaves)

    def pickers(self, path: str, leaves: list[Any]) -> list[Any]:
        """No one-slot readers (None per leaf): a selection reads the neighbour field."""
        return [None] * len(leaves)
