"""Counter-based randomness: a draw is a hash of (replica seed, tick, path, device, index).

No generator state exists anywhere, so a replica's draws do not depend on the batch it runs in,
on the order devices are evaluated, or on the backend: numpy and JAX compute the same 64-bit
splitmix-style mix in unsigned integer arithmetic (JAX with x64 enabled).
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

_GOLDEN = 0x9E3779B97F4A7C15
_M1 = 0xBF58476D1CE4E5B9
_M2 = 0x94D049BB133111EB


def stable_hash(text: str) -> int:
    """A 63-bit hash of a string that is the same in every process (unlike ``hash``)."""
    return int.from_bytes(hashlib.blake2b(text.encode(), digest_size=8).digest(), "little") >> 1


def mix(xp: Any, h: Any, v: Any) -> Any:
    """One splitmix64 step of ``h`` combined with ``v`` (both uint64 arrays)."""
    u = xp.uint64
    z = (h ^ v) + u(_GOLDEN)
    z = (z ^ (z >> u(30))) * u(_M1)
    z = (z ^ (z >> u(27))) * u(_M2)
    return z ^ (z >> u(31))


def hash_counters(xp: Any, *counters: Any) -> Any:
    """Mix integer counters (broadcasting arrays) into one uint64 array."""
    h = xp.asarray(np.uint64(0x243F6A8885A308D3))
    for c in counters:
        c = xp.asarray(c)
        if c.dtype != np.uint64:
            c = c.astype(np.int64).astype(np.uint64)
        h = mix(xp, h, c)
    return h


def to_uniform(xp: Any, h: Any) -> Any:
    """uint64 hash → float64 uniform in [0, 1) (53 random bits)."""
    return (h >> xp.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def uniform(xp: Any, seed: Any, tick: Any, path_id: int, device: Any, shape: tuple = ()) -> Any:
    """Uniform [0, 1) draws of shape ``device.shape + shape``.

    Args:
        seed: ``(B,)`` replica seeds. tick: the round counter. path_id: the construct's path.
        device: ``(B, N)`` device ids. shape: extra value axes (one draw per element).
    """
    size = int(np.prod(shape)) if shape else 1
    idx = xp.arange(size, dtype=np.uint64).reshape(shape) if shape else xp.asarray(0)
    extra = (None,) * len(shape)
    s = xp.asarray(seed)[(slice(None), None, *extra)]
    d = xp.asarray(device)[(..., *extra)]
    h = hash_counters(xp, s, tick, np.int64(path_id), d, idx)
    return to_uniform(xp, h)
