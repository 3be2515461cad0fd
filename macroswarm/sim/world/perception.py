"""What devices perceive of positions: the true geometry plus Gaussian noise of σ = P.

* the ``position`` sensor: ``p + ε`` with ``ε ~ N(0, σ²)`` per axis, drawn per device per tick;
* ``nbr_vector`` (and so ``nbr_range``), noise model ``"pair"`` (default):
  ``(p_j - p_i) + ε_ij``, one draw per axis per (receiver, sender) pair per tick — a
  range-and-bearing measurement of each neighbour;
* noise model ``"position"`` (the paper's, MacroSwarm Sect. 6.1: ``x_p = x + N(0, P²)``,
  ``y_p = y + N(0, P²)``): ``p̃_j - p̃_i`` from the devices' perceived positions (the
  ``position`` sensor's draws), so a device's error is shared by all who see it.

The noise is in the plane (x, y) for planar worlds and on every axis in 3-D worlds; the true
positions (what moves, what decides who is in range, what metrics see) are never touched. Draws
are counter-based (replica seed, tick, device ids), so they do not depend on the batch.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...core.backend import computed_once, take_along, take_rows
from ...core.random import hash_counters, mix, stable_hash, to_uniform

_POS = stable_hash("noise.position")
_NBR = stable_hash("noise.nbr_vector")
MODELS = ("pair", "position")
"""The noise models of neighbour vectors (see the module docstring)."""


def _normal3(xp: Any, h: Any) -> Any:
    """Three standard normals from the hash ``h`` ``(...)`` (Box–Muller, 6 uniforms)."""
    comp = xp.arange(6, dtype=np.uint64)
    u = to_uniform(xp, mix(xp, h[..., None], comp))  # (..., 6)
    u1, u2 = u[..., 0:3], u[..., 3:6]
    return xp.sqrt(-2.0 * xp.log1p(-u1)) * xp.cos(2.0 * np.pi * u2)


def sensed_position(
    xp: Any, pos: Any, sigma: Any, seeds: Any, tick: Any, ids: Any, axes: Any
) -> Any:
    """``(B, N, 3)`` perceived positions: ``pos + σ·z`` on the noisy ``axes`` (a 0/1 (3,))."""

    def perceived(tick: Any, pos: Any, sigma: Any, seeds: Any, ids: Any) -> Any:
        h = hash_counters(xp, seeds[:, None], tick, np.int64(_POS), ids)
        return pos + (sigma[:, None, None] * axes) * _normal3(xp, h)

    return computed_once(xp, perceived, tick, pos, sigma, seeds, ids)


def neighbour_vectors(
    xp: Any,
    pos: Any,
    idx: Any,
    valid: Any,
    sigma: Any | None,
    seeds: Any,
    tick: Any,
    ids: Any,
    axes: Any,
    perceived: Any | None = None,
) -> tuple[Any, Any, Any]:
    """``(nbr_vector (B, N, K, 3), nbr_distance (B, N, K), at)`` as the receivers perceive
    them. Zero at slot 0 (self) and at invalid slots; ``sigma`` None means no noise.
    ``perceived`` ``(B, N, 3)``: the paper's model, vectors between perceived positions
    (``sigma`` unused).

    ``at(slot (B, N)) -> (B, N, 3)``: the vectors at one slot per device, computed there alone
    (a program that reads the chosen neighbour's vector need not compute all K), where that is
    bit for bit the whole field's value: without per-pair noise, a vector is a difference of
    positions. None with per-pair noise (XLA may contract the noise's multiply-add differently
    in another fusion: the slot is then read from the whole field, computed once).
    """
    if perceived is not None:
        pos, sigma = perceived, None
    b, n, _ = idx.shape
    rows = pos.reshape(b * n, 3)
    base = xp.arange(b, dtype=idx.dtype) * n

    def vectors(tick: Any, pos: Any, idx: Any, valid: Any, sigma: Any, seeds: Any, ids: Any) -> Any:
        vec = take_rows(xp, rows, idx + base[:, None, None]) - pos[:, :, None, :]
        if sigma is not None:
            h = hash_counters(xp, seeds[:, None, None], tick, np.int64(_NBR), ids[:, :, None], idx)
            vec = vec + (sigma[:, None, None, None] * axes) * _normal3(xp, h)
        keep = valid.at[:, :, 0].set(False) if xp is not np else _no_self(valid)
        vec = xp.where(keep[..., None], vec, 0.0)
        return vec, xp.sqrt(vec[..., 0] ** 2 + vec[..., 1] ** 2 + vec[..., 2] ** 2)

    # computed once (JAX): the programs read the vectors and ranges in many places, and XLA
    # would otherwise repeat the gathers (and the per-pair noise hashes) in each reader
    nv, nd = computed_once(xp, vectors, tick, pos, idx, valid, sigma, seeds, ids)
    if sigma is not None:
        return nv, nd, None

    def at(k: Any) -> Any:
        j = take_along(xp, idx, k[..., None], axis=2)[..., 0]
        keep = take_along(xp, valid, k[..., None], axis=2)[..., 0] & (k != 0)
        return xp.where(keep[..., None], take_rows(xp, rows, j + base[:, None]) - pos, 0.0)

    return nv, nd, at


def _no_self(valid: np.ndarray) -> np.ndarray:
    out = valid.copy()
    out[:, :, 0] = False
    return out
