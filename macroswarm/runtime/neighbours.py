"""What a device holds of its neighbours: their last accepted exports, a row per sender.

Received payloads are copied, as raw bytes, into a ``(C, payload bytes)`` table that is read
through the program's structured dtype (:class:`~.codec.Layout`), so a round gathers the
exports of all its neighbours with one fancy index per leaf, with no per-neighbour decoding.
A row also keeps the sender's id, the local arrival time and the position it reported. Rows
older than the retention are freed (a device that stops publishing leaves the neighbourhood);
the capacity doubles when full.
"""

from __future__ import annotations

import numpy as np

from .codec import Layout

EMPTY = -1


class NeighbourTable:
    """Last accepted export of every sender heard.

    Args:
        layout: the program's wire layout.
        capacity: initial rows (grows by doubling).
    """

    raw: np.ndarray  # (C, payload bytes) uint8
    ids: np.ndarray  # (C,) int64, EMPTY for a free row
    arrival: np.ndarray  # (C,) local arrival time, s
    position: np.ndarray  # (C, 3) reported position, m

    def __init__(self, layout: Layout, capacity: int = 8) -> None:
        self.layout = layout
        self._alloc(max(1, capacity))
        self.row_of: dict[int, int] = {}

    def _alloc(self, c: int) -> None:
        size = max(1, self.layout.size)
        old = getattr(self, "raw", None)
        raw = np.zeros((c, size), np.uint8)
        ids = np.full(c, EMPTY, np.int64)
        arrival = np.full(c, -np.inf)
        pos = np.zeros((c, 3))
        if old is not None:
            n = old.shape[0]
            raw[:n], ids[:n], arrival[:n], pos[:n] = old, self.ids, self.arrival, self.position
        self.raw, self.ids, self.arrival, self.position = raw, ids, arrival, pos

    @property
    def records(self) -> np.ndarray:
        """The table as ``(C,)`` structured records of the layout's dtype."""
        if self.layout.size == 0:
            return np.zeros(self.raw.shape[0], self.layout.dtype)
        return self.raw.view(self.layout.dtype)[:, 0]

    def put(self, sender: int, arrival: float, position: tuple, payload: bytes) -> None:
        """Store ``sender``'s export (``payload``, already checked for size)."""
        row = self.row_of.get(sender)
        if row is None:
            free = np.flatnonzero(self.ids == EMPTY)
            if free.size == 0:
                row = self.raw.shape[0]
                self._alloc(2 * row)
            else:
                row = int(free[0])
            self.row_of[sender] = row
            self.ids[row] = sender
        if self.layout.size:
            self.raw[row] = np.frombuffer(payload, np.uint8)
        self.arrival[row] = arrival
        self.position[row] = position

    def remove(self, sender: int) -> None:
        """Forget ``sender`` now (e.g. its credential was revoked)."""
        row = self.row_of.pop(sender, None)
        if row is not None:
            self.ids[row] = EMPTY
            self.arrival[row] = -np.inf

    def expire(self, now: float, retention: float) -> None:
        """Free the rows whose last arrival is older than ``retention`` seconds."""
        old = (self.ids != EMPTY) & (now - self.arrival > retention)
        for row in np.flatnonzero(old):
            del self.row_of[int(self.ids[row])]
        self.ids[old] = EMPTY
        self.arrival[old] = -np.inf

    def select(self, me: np.ndarray, radius: float | None) -> np.ndarray:
        """Rows of the senders in the neighbourhood, ordered by sender id.

        Args:
            me: ``(3,)`` this device's position, m.
            radius: communication range, m (None: everyone heard is a neighbour).
        """
        ok = self.ids != EMPTY
        if radius is not None:
            d = np.sqrt(((self.position - me) ** 2).sum(axis=1))
            ok &= d <= radius
        rows = np.flatnonzero(ok)
        return rows[np.argsort(self.ids[rows], kind="stable")]
