"""Exports on the wire: one fixed binary layout per program, versioned, no pickle.

A device's export is ``path ->`` :class:`~macroswarm.core.state.Sent` (value leaves, domain
mask) with every array of leading axes
``(1, 1)`` (B = N = 1). The program's structure is static, so every device running the same
program (the same program hash) exports the same paths with the same leaf dtypes and shapes:
the :class:`Layout` discovered from the program fixes, once, a packed little-endian numpy
structured dtype with one field per mask and per leaf, in path order. A payload is the raw bytes
of one record of that dtype (so a gradient's export is 9 bytes: a float64 and a mask byte);
decoding is a zero-copy ``frombuffer``. Received payloads are stored as rows of a
``(C, itemsize)`` byte table and read back for all neighbours at once through the same dtype
(see :mod:`.neighbours`).

What a message carries besides the payload is in :mod:`.security`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.state import Export, Sent

FORMAT_VERSION = 1
"""Version of the payload layout (bumped on any change; part of the program hash)."""

_KINDS = "biuf"  # bool, signed / unsigned integers, floats: the value types of a field


class CodecError(ValueError):
    """A payload that does not match the program's layout (size or structure)."""


@dataclass(frozen=True)
class Layout:
    """The wire layout of one program's exports.

    Attributes:
        paths: the exported paths, sorted.
        leaves: per path, ``(dtype, per-device shape)`` of each value leaf.
        dtype: the packed structured dtype of one payload (fields ``m<i>`` for the mask of
            path ``i``, ``v<i>_<j>`` for its leaf ``j``).
    """

    paths: tuple[str, ...]
    leaves: tuple[tuple[tuple[str, tuple[int, ...]], ...], ...]
    dtype: np.dtype

    @classmethod
    def of(cls, export: Export) -> Layout:
        """The layout of an export ``path -> (leaves (1, 1, ...), mask (1, 1))``."""
        paths = tuple(sorted(export))
        leaves = []
        fields: list[tuple[str, Any, tuple[int, ...]]] = []
        for i, p in enumerate(paths):
            vals, mask = export[p]
            if tuple(np.shape(mask)) != (1, 1):
                raise CodecError(
                    f"export {p}: a device's mask must have shape (1, 1) (B = N = 1), "
                    f"got {np.shape(mask)}"
                )
            fields.append((f"m{i}", "?", ()))
            per = []
            for j, v in enumerate(vals):
                dt = np.dtype(getattr(v, "dtype", np.asarray(v).dtype))
                if dt.kind not in _KINDS:
                    raise CodecError(
                        f"export {p}: leaf {j} has dtype {dt}; only bool, integer and float "
                        "values can be sent to neighbours"
                    )
                shape = tuple(np.shape(v))[2:]
                le = dt.newbyteorder("<")
                per.append((le.str, shape))
                fields.append((f"v{i}_{j}", le, shape))
            leaves.append(tuple(per))
        dtype = np.dtype([(n, t, s) for n, t, s in fields]) if fields else np.dtype([])
        return cls(paths, tuple(leaves), dtype)

    @property
    def size(self) -> int:
        """Bytes of one payload."""
        return self.dtype.itemsize

    def signature(self) -> bytes:
        """A digest of the layout (paths, dtypes, shapes, format version)."""
        text = repr((FORMAT_VERSION, self.paths, self.leaves))
        return hashlib.sha256(text.encode()).digest()

    # -- one export ---------------------------------------------------------------------------
    def encode(self, export: Export) -> bytes:
        """The payload of ``export`` (the same paths and leaf shapes as the layout)."""
        if set(export) != set(self.paths):
            extra = sorted(set(export) ^ set(self.paths))
            raise CodecError(
                f"the export's paths changed (e.g. {extra[:3]}): a program must call the same "
                "constructs in every round"
            )
        rec = np.zeros((), dtype=self.dtype)
        for i, p in enumerate(self.paths):
            vals, mask = export[p]
            rec[f"m{i}"] = bool(np.asarray(mask).reshape(-1)[0])
            for j, v in enumerate(vals):
                rec[f"v{i}_{j}"] = np.asarray(v)[0, 0]
        return rec.tobytes()

    def decode(self, payload: bytes) -> Export:
        """``path ->`` :class:`~macroswarm.core.state.Sent` (leaves ``(1, 1, ...)``, mask
        ``(1, 1)``) from a payload (read-only views)."""
        rec = self.rows(payload)
        out = {}
        for i, p in enumerate(self.paths):
            vals = tuple(
                rec[f"v{i}_{j}"].reshape((1, 1) + rec[f"v{i}_{j}"].shape[1:])
                for j in range(len(self.leaves[i]))
            )
            out[p] = Sent(vals, rec[f"m{i}"].reshape(1, 1))
        return out

    def rows(self, payload: bytes) -> np.ndarray:
        """The payload as a ``(1,)`` structured array; CodecError if its size is wrong."""
        if len(payload) != self.size:
            raise CodecError(
                f"payload of {len(payload)} bytes, but this program's exports take {self.size}"
            )
        if self.size == 0:  # a program that exports nothing
            return np.zeros(1, dtype=self.dtype)
        return np.frombuffer(payload, dtype=self.dtype, count=1)

    def column(self, table: np.ndarray, path: str) -> tuple[list[np.ndarray], np.ndarray]:
        """``(leaves (R, ...), mask (R,))`` of ``path`` in a ``(R,)`` structured table."""
        try:
            i = self.paths.index(path)
        except ValueError:
            raise CodecError(
                f"no export for {path}: the program's structure changed since the first round "
                "(a construct called only in some rounds?). Call every construct in every "
                "round; choose results with mux/branch instead of Python if."
            ) from None
        return [table[f"v{i}_{j}"] for j in range(len(self.leaves[i]))], table[f"m{i}"]
