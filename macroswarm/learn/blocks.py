"""Learned blocks: a Flax (NNX) module evaluated per device inside an aggregate program.

``learned(module, features)`` applies ``module`` to every device's feature vector at once —
``(B, N, F) → (B·N, F) → module → (B, N, out)`` — so it composes with the other blocks like any
field: ``mux(leader, go_to(goal), learned(policy, neighbour_features(v)))``. The module's
parameters are captured values of the program: :func:`macroswarm.learn.value_and_grad` (with
``theta = nnx.state(module, nnx.Param)`` and ``make`` merging it back, see :func:`merged`)
differentiates through them.

:func:`neighbour_features` builds the usual local, neighbour-aggregated features from what a
device perceives (the vectors to its neighbours) and what they share (their velocity):

=====  ==========================================================================  =======
slots  feature                                                                     unit
=====  ==========================================================================  =======
0:3    own velocity ``v``                                                          m/s / c
3:6    mean relative position of the neighbours ``mean_j r_ij``                    m / L
6:9    mean relative velocity of the neighbours ``mean_j (v_j − v)``               m/s / c
9:12   crowding ``mean_j −r_ij·L/|r_ij|²`` (grows as a neighbour comes close)      1
12     neighbour count                                                             1 / 10
=====  ==========================================================================  =======

(``r_ij`` the vector from device i to neighbour j; ``L`` the length scale, ``c`` the speed
scale; an empty neighbourhood gives zeros.)
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..core import Field, as_field, nbr, nbr_vector
from ..files import OutputError, atomic

FEATURES = 13
"""The length of :func:`neighbour_features`' vector."""

MARK = "__macroswarm_learned__"
"""The key :func:`save_params` writes into its ``.npz`` (a file without it is not ours)."""


def neighbour_features(
    velocity: Any, query: Any = None, *, length: float = 10.0, speed: float = 1.0
) -> Field:
    """The features of the module docstring's table: ``(B, N, 13)``, dimensionless.

    Args:
        velocity: the device's current velocity field ``(B, N, 3)`` m/s (the ``rep`` state of
            a flocking schema, or ``sense("velocity")``).
        query: a :class:`~macroswarm.swarm.flocking.NeighbourhoodQuery` restricting the
            neighbours (default: every neighbour in range).
        length: L, m. speed: c, m/s.
    """
    v = as_field(velocity)
    xp = v.xp
    r, nv = nbr_vector(), nbr(v)
    if query is not None:
        r, nv = query.select((r, nv))
    rel = r.mean(include_self=False).data / length
    dv = (nv - v).mean(include_self=False).data / speed
    d2 = r.map(lambda a: (a * a).sum(axis=-1, keepdims=True))
    push = (r * d2.map(lambda a: xp.where(a > 0, -length / xp.where(a > 0, a, 1.0), 0.0))).mean(
        include_self=False
    )
    count = r.count(include_self=False).data[..., None] / 10.0
    return Field(xp.concatenate([v.data / speed, rel, dv, push.data, count * 1.0], axis=-1))


def learned(module: Callable[[Any], Any], features: Any) -> Field:
    """``module`` applied to every device's features: a field ``(B, N, out)``.

    Args:
        module: a Flax NNX module (or any function) mapping ``(M, F)`` to ``(M, out)``.
        features: a field ``(B, N, F)`` (e.g. :func:`neighbour_features`).
    Returns:
        ``(B, N, out)``; a 2-wide output is padded with a zero z to a ``(B, N, 3)`` vector.
    """
    f = as_field(features)
    data = f.data
    if data.ndim != 3:
        raise ValueError(
            f"learned: features must be a (B, N, F) field of vectors, got shape {data.shape}"
        )
    b, n, k = data.shape
    out = module(data.reshape(b * n, k))
    if out.ndim != 2 or out.shape[0] != b * n:
        raise ValueError(
            f"learned: the module must map (M, F) = ({b * n}, {k}) to (M, out), gave {out.shape}"
        )
    out = out.reshape(b, n, out.shape[1])
    if out.shape[2] == 2:
        out = f.xp.concatenate([out, f.xp.zeros_like(out[..., :1])], axis=-1)
    return Field(out)


def params_of(module: Any) -> Any:
    """The module's trainable parameters (``nnx.state(module, nnx.Param)``), a pytree."""
    from flax import nnx

    return nnx.state(module, nnx.Param)


def merged(module: Any, params: Any) -> Any:
    """A module like ``module`` with ``params`` (e.g. JAX tracers inside ``value_and_grad``)."""
    from flax import nnx

    graphdef, _, rest = nnx.split(module, nnx.Param, ...)
    return nnx.merge(graphdef, params, rest)


def _flat(params: Any) -> dict[str, np.ndarray]:
    import jax

    pairs = jax.tree_util.tree_flatten_with_path(params)[0]
    return {jax.tree_util.keystr(k): np.asarray(v) for k, v in pairs}


def save_params(path: str | Path, module: Any, *, overwrite: bool = False) -> Path:
    """Write the module's parameters to ``path`` (``.npz``), atomically.

    An existing file is replaced only with ``overwrite=True`` and only if this function wrote
    it (it holds the :data:`MARK` key); anything else is refused (:class:`OutputError`).
    """
    path = Path(path)
    if path.suffix != ".npz":
        raise OutputError(f"save_params: the file must end in .npz, got {str(path)!r}")
    if path.exists():
        ours = False
        try:
            with np.load(path, allow_pickle=False) as z:
                ours = MARK in z.files
        except (OSError, ValueError):
            pass
        if not ours:
            raise OutputError(f"{str(path)!r} exists and was not written by save_params")
        if not overwrite:
            raise OutputError(f"{str(path)!r} exists; pass overwrite=True to replace it")
    arrays = _flat(params_of(module))
    with atomic(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **{MARK: np.array(1)}, **arrays)
    return path


def load_params(path: str | Path, module: Any) -> Any:
    """``module`` with the parameters of ``path`` (written by :func:`save_params` for a
    module of the same structure; ValueError naming what differs otherwise)."""
    import jax

    with np.load(Path(path), allow_pickle=False) as z:
        if MARK not in z.files:
            raise ValueError(f"{str(path)!r} was not written by save_params")
        stored = {k: z[k] for k in z.files if k != MARK}
    state = params_of(module)
    pairs, tree = jax.tree_util.tree_flatten_with_path(state)
    names = [jax.tree_util.keystr(k) for k, _ in pairs]
    if sorted(names) != sorted(stored):
        raise ValueError(
            f"{str(path)!r} holds parameters {sorted(stored)}; the module has {sorted(names)}"
        )
    for name, (_, old) in zip(names, pairs, strict=True):
        if stored[name].shape != np.shape(old):
            raise ValueError(
                f"{str(path)!r}: {name} has shape {stored[name].shape}, the module's "
                f"{np.shape(old)}"
            )
    new = jax.tree_util.tree_unflatten(tree, [stored[n] for n in names])
    return merged(module, new)


__all__ = [
    "FEATURES",
    "learned",
    "load_params",
    "merged",
    "neighbour_features",
    "params_of",
    "save_params",
]
