"""Array backends: ``"numpy"`` (eager, the default) and ``"jax"`` (jitted, 64-bit)."""

from __future__ import annotations

from typing import Any

import numpy as np

BACKENDS = ("numpy", "jax")


def get(name: str) -> Any:
    """The array namespace for a backend name.

    JAX is switched to 64-bit mode (``jax_enable_x64``) so that floats are float64 and the
    counter-based random hashes use uint64, giving the same numbers as numpy.
    """
    if name == "numpy":
        return np
    if name == "jax":
        try:
            import jax
        except ImportError as e:  # pragma: no cover - depends on the install
            raise ImportError(
                "backend='jax' needs JAX: pip install 'macroswarm[jax]' (or pip install jax)"
            ) from e
        jax.config.update("jax_enable_x64", True)
        import jax.numpy as jnp

        return jnp
    raise ValueError(f"unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")


def to_numpy(tree: Any) -> Any:
    """Convert every array leaf of a (tuple/list/dict) tree to numpy."""
    from .tree import tree_map

    return tree_map(lambda a: np.asarray(a), tree)


def take_rows(xp: Any, a: Any, index: Any) -> Any:
    """``a[index]`` (along axis 0) for indices known to be in bounds.

    On JAX the gather is told so (no clamping, no negative-index wrapping), which saves work in
    the neighbour reads of a tick. Out-of-bounds indices are a bug of the caller.
    """
    if xp is np:
        return a[index]
    return a.at[index].get(mode="promise_in_bounds", wrap_negative_indices=False)


def take_along(xp: Any, a: Any, index: Any, axis: int) -> Any:
    """``take_along_axis`` for indices known to be in bounds (see :func:`take_rows`)."""
    if xp is np:
        return _take_along_numpy(a, index, axis)
    return xp.take_along_axis(a, index, axis=axis, mode="promise_in_bounds")


def _take_along_numpy(a: Any, index: Any, axis: int) -> Any:
    """``np.take_along_axis(a, index, axis)`` as the one fancy index it builds, without its
    per-call checks (integer indices of ``a``'s rank; anything else goes to numpy)."""
    nd = a.ndim
    kind = getattr(getattr(index, "dtype", None), "kind", "")
    if kind not in ("i", "u") or getattr(index, "ndim", -1) != nd or not -nd <= axis < nd:
        return np.take_along_axis(a, index, axis=axis)
    axis %= nd
    fancy = []
    for dim, size in enumerate(a.shape):
        if dim == axis:
            fancy.append(index)
        else:
            fancy.append(np.arange(size).reshape((1,) * dim + (size,) + (1,) * (nd - dim - 1)))
    return a[tuple(fancy)]


def smallest(xp: Any, a: Any, k: int) -> Any:
    """The ``k`` smallest values of ``a`` along its last axis, ascending: ``(..., min(k, M))``.

    For ``k <= 4``, ``k`` passes of a min (each removing the first slot that held it) instead
    of a sort of the whole axis: the same values in the same order as
    ``sort(a, axis=-1)[..., :k]`` for numbers and infinities. On JAX's CPU backend a sort is
    slow — it was a seventh of the rescue mission's tick (``is_team_formed``) and a ninth of the
    separation study's run (the ρ metric's sort of every pair distance).
    """
    k = min(int(k), a.shape[-1])
    if k > 4 or k == 0:
        return xp.sort(a, axis=-1)[..., :k]
    slots = xp.arange(a.shape[-1])
    out = []
    for j in range(k):
        out.append(a.min(axis=-1))
        if j + 1 < k:
            a = xp.where(slots == xp.argmin(a, axis=-1)[..., None], np.inf, a)
    return xp.stack(out, axis=-1)


def computed_once(xp: Any, fn: Any, *args: Any) -> Any:
    """``fn(*args)``, on JAX computed once into memory before its consumers read it.

    XLA fuses an elementwise producer into each of its consumers; when a consumer is a gather
    (a neighbour read) or when there are several, the producer is recomputed for every
    element read: the perceived positions' noise hashes were recomputed for each of the K
    slots and in four fusions (timings: ``bench/results/tick.md``). XLA on CPU
    drops ``optimization_barrier`` before fusing, so the value is computed inside a
    conditional, whose result is a buffer: both branches are ``fn`` (XLA keeps the
    conditional), its predicate ``args[0] >= 0`` only has to be traced — ``args[0]`` an
    integer array such as the tick — and decides nothing. Plain ``fn(*args)`` on numpy.
    """
    if xp is np:
        return fn(*args)
    import jax

    return jax.lax.cond(args[0] >= 0, fn, fn, *args)


def computed_if(xp: Any, pred: Any, fn: Any, otherwise: Any, *args: Any) -> Any:
    """``fn(*args)`` if the scalar ``pred`` holds, else ``otherwise(*args)`` (the same shapes and
    dtypes), without computing the branch not taken: a real branch on JAX (``lax.cond``, whose
    predicate is one boolean for the whole batch, not per device), a Python ``if`` on numpy.

    For work that a round needs only now and then (an allocation's re-ranking): the skipped
    branch must give what the taken one would have where it is read, so that a replica's
    results do not depend on the others in its batch.
    """
    if xp is np:
        return fn(*args) if bool(pred) else otherwise(*args)
    import jax

    return jax.lax.cond(pred, fn, otherwise, *args)


def prefix_sum(xp: Any, a: Any, axis: int = -1) -> Any:
    """Inclusive prefix sums of ``a`` along ``axis`` (``cumsum``).

    On JAX a parallel scan (``associative_scan``), quicker than XLA's CPU cumsum for the
    slot-sized axes here (the same integers; for floats the sums are associated differently,
    so this is for exact types).
    """
    if xp is np:
        return np.cumsum(a, axis=axis)
    import jax

    return jax.lax.associative_scan(xp.add, a, axis=axis % a.ndim)


def namespace_of(a: Any) -> Any:
    """The array namespace that owns ``a``: numpy for numpy arrays and scalars and Python
    numbers, else ``jax.numpy`` (the one namespace helper of the package)."""
    if isinstance(a, np.ndarray | np.generic | int | float | bool):
        return np
    import jax.numpy as jnp

    return jnp


def widen(a: Any) -> Any:
    """``a`` with 32-bit ints and floats widened to int64 / float64 (every other dtype kept).

    The language computes in 64 bits on both backends; constants and sensors given as int32 or
    float32 arrays are widened once, where they enter (the one widener of the package).
    """
    dtype = getattr(a, "dtype", None)
    if dtype == np.int32:
        return a.astype(np.int64)
    if dtype == np.float32:
        return a.astype(np.float64)
    return a
