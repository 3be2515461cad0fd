"""The constructs of the field calculus, evaluated for every device at once.

ScaFi name → here: ``mid`` → :func:`mid`, ``sense`` → :func:`sense`, ``rep(init)(f)`` →
``rep(init, f)``, ``share(init)(f)`` → ``share(init, f)``, ``nbr(e)`` → :func:`nbr`,
``foldhood`` / ``foldhoodPlus`` → :func:`foldhood` / :func:`foldhood_plus` (and the reductions
of :class:`~macroswarm.core.values.NbrField`), ``mux`` → :func:`mux`, ``branch`` →
:func:`branch`, ``align`` → :func:`align`, ``nbrRange`` / ``nbrVector`` → :func:`nbr_range` /
:func:`nbr_vector`, ``deltaTime`` → :func:`delta_time`, ``timestamp`` → :func:`timestamp`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

import numpy as np

from . import random as _rnd
from .context import Context, current
from .errors import AlignmentError, FieldShapeError, UnknownSensorError
from .tree import flatten, unflatten
from .types import Array, FieldLike, NbrLike, Value
from .values import Field, NbrField, Vec, apply
from .vector import norm


def mid() -> Field:
    """The device's id: an int64 field ``(B, N)`` (ScaFi ``mid()``)."""
    return Field(current().env.ids)


def sense(name: str) -> Field:
    """The value of sensor ``name`` at every device, ``(B, N, ...)`` (ScaFi ``sense``)."""
    env = current().env
    if name not in env.sensors:
        known = ", ".join(sorted(env.sensors)) or "(none)"
        hint = _SENSOR_HINTS.get(name, "")
        raise UnknownSensorError(
            f"unknown sensor {name!r}; this platform provides: {known}. Pass it to the runner, "
            f"e.g. run(program, rounds, sensors={{{name!r}: array}}).{hint}"
        )
    return Field(env.sensors[name])


_SENSOR_HINTS = {
    "velocity": (
        " The simulator (Simulation) and the device runtime provide 'velocity' (the velocity "
        "applied since the last tick); a static Network does not: give it zeros there, or run "
        "without the motion correction that reads it (the large formations: --set "
        "compensate=false; formation(sensed_velocity=None))."
    ),
}


def delta_time() -> Field:
    """Seconds since the device's previous round, ``(B, N)`` (ScaFi ``deltaTime``)."""
    return Field(current().env.dt)


def timestamp() -> Field:
    """The current time in seconds at every device, ``(B, N)`` (ScaFi ``timestamp``)."""
    return Field(current().env.time)


def _check_same(what: str, path: str, init: list[Field], new: list[Field]) -> list[Field]:
    out = []
    for i, (a, b) in enumerate(zip(init, new, strict=True)):
        if a.value_shape != b.value_shape:
            raise FieldShapeError(
                f"{what} at {path}: value {i} has shape {a.value_shape} at init but the function "
                f"returned shape {b.value_shape}; a {what} must keep the shape of its init"
            )
        if a.dtype != b.dtype:
            if not np.can_cast(b.dtype, a.dtype, casting="same_kind"):
                raise FieldShapeError(
                    f"{what} at {path}: init has dtype {a.dtype} but the function returned "
                    f"{b.dtype}; give the init the type of the result (e.g. 0.0 instead of 0)"
                )
            b = b.astype(a.dtype)
        out.append(b)
    return out


def _lift_result(ctx: Context, what: str, path: str, init: list[Field], new: Any) -> list[Field]:
    leaves, _ = ctx.lift(new, what)
    if len(leaves) != len(init):
        raise FieldShapeError(
            f"{what} at {path}: the function returned {len(leaves)} values but init has "
            f"{len(init)}; return the same tuple structure as init"
        )
    return _check_same(what, path, init, leaves)


def rep(init: Value, f: Callable[[Value], Value]) -> Value:
    """State that evolves round by round (ScaFi ``rep(init)(f)``).

    Args:
        init: the value in the first round (a number, an array, a field, or a tuple/dict of
            them); it is also the value a device restarts from when it re-enters the branch.
        f: previous value → new value, same structure and shapes.
    Returns:
        The new value (same structure as ``init``).

    Integer overflow: integer state wraps around silently, the same on numpy and JAX
    (two's-complement arithmetic; no round checks it): ``rep(0, lambda n: n + 1)`` is int64 and
    goes from ``2**63 - 1`` to ``-2**63``; a field made int32 (``.astype(np.int32)``) wraps at
    ``2**31``. Keep a quantity that grows without bound in floats (``rep(0.0, ...)``) or bound
    it (``mux(n < limit, n + 1, n)``); see "Integers" in docs/language.md.

    Example:
        >>> rounds = rep(0, lambda n: n + 1)
    """
    ctx = current()
    path = ctx.next_path("rep")
    init_l, struct = ctx.lift(init, "rep")
    prev = ctx.restore(path, init_l)
    new = _lift_result(ctx, "rep", path, init_l, f(unflatten(struct, prev)))
    ctx.store(path, new)
    return unflatten(struct, new)


def share(init: Value, f: Callable[[Value], Value]) -> Value:
    """Share a value with neighbours and update it from theirs (ScaFi ``share(init)(f)``).

    ``f`` receives a neighbour field (or a tuple of them) holding, at slot 0, the device's own
    previous value and, at each neighbour, the value it shared in its last round. The result is
    stored and sent. One round of propagation per round, as in Audrito et al. "field calculus
    with share".

    Example:
        >>> hops = share(np.inf, lambda d: mux(src, 0.0, (d + 1.0).min(include_self=False)))
    """
    ctx = current()
    path = ctx.next_path("share")
    init_l, struct = ctx.lift(init, "share")
    prev = ctx.restore(path, init_l)
    nbrs = ctx.neighbour_values(path, prev)
    new = _lift_result(ctx, "share", path, init_l, f(unflatten(struct, nbrs)))
    ctx.store(path, new)
    ctx.export(path, new)
    return unflatten(struct, new)


def nbr(e: Value) -> Value:
    """The value of ``e`` at every neighbour (ScaFi ``nbr(e)``): a :class:`NbrField`.

    Slot 0 holds this round's value of the device itself; neighbour slots hold the value each
    neighbour computed at the same point of the program in its last round.
    """
    ctx = current()
    path = ctx.next_path("nbr")
    leaves, struct = ctx.lift(e, "nbr")
    ctx.export(path, leaves)
    return unflatten(struct, ctx.neighbour_values(path, leaves))


def nbr_vector() -> NbrField:
    """Vector from the device to each neighbour, ``(B, N, K, 3)`` in metres (``nbrVector``).

    ``neighbour position − my position`` (as sensed: it carries perception noise in simulation);
    zero at slot 0.
    """
    ctx = current()
    if ctx.env.nbr_vector is None:
        raise UnknownSensorError(
            "nbr_vector/nbr_range need device positions; run on a Network or Simulation with "
            "positions"
        )
    # (the platform's reader of one slot, if it has one: ``NbrField.at`` computes that slot)
    return NbrField(ctx.env.nbr_vector, ctx.full_mask(), ctx.scope, ctx.env.nbr_at)


def nbr_range() -> NbrField:
    """Distance to each neighbour, ``(B, N, K)`` in metres (ScaFi ``nbrRange``); 0 at self."""
    ctx = current()
    if ctx.env.nbr_distance is not None:
        return NbrField(ctx.env.nbr_distance, ctx.full_mask(), ctx.scope)
    return norm(nbr_vector())


_TREES = (tuple, list, dict)


def mux(cond: NbrLike, then: Value, otherwise: Value) -> Value:
    """Per-device choice: ``then`` where ``cond`` holds, else ``otherwise`` (both evaluated).

    Works on fields, neighbour fields, constants and tuples/dicts of them.
    """
    if isinstance(cond, bool | np.bool_):
        return then if cond else otherwise
    local = type(cond) is Field and cond.data.ndim == 2
    if local and not isinstance(then, _TREES) and not isinstance(otherwise, _TREES):
        return _where_local(cast(Field, cond), then, otherwise)
    t_leaves, ts = flatten(then)
    o_leaves, os_ = flatten(otherwise)
    if len(t_leaves) != len(o_leaves):
        raise FieldShapeError(
            f"mux: the two sides have different structures ({len(t_leaves)} vs {len(o_leaves)} "
            "values); return the same tuple shape on both sides"
        )
    if isinstance(cond, Field | NbrField) and cond.value_shape != ():
        raise FieldShapeError(
            f"mux needs a boolean field of value shape (), got {cond.value_shape}"
        )
    if local:
        field = cast(Field, cond)  # (local: a Field, checked above)
        out = [_where_local(field, a, b) for a, b in zip(t_leaves, o_leaves, strict=True)]
        return unflatten(ts, out)
    xp = cond.xp if isinstance(cond, Field | NbrField) else np
    out = [
        apply(xp.where, cond, a, b, what="mux(cond, then, otherwise)")
        for a, b in zip(t_leaves, o_leaves, strict=True)
    ]
    return unflatten(ts, out)


_CONSTANTS = (int, float, bool, np.generic, np.ndarray)


def _where_local(cond: Field, then: Any, otherwise: Any) -> Any:
    """:func:`mux` of a boolean local field ``(B, N)``: where both sides are local fields of
    one value shape (or constants that broadcast to it), ``where`` of the condition reshaped to
    that shape, as :func:`~macroswarm.core.values.apply` aligns it; the general alignment
    otherwise (neighbour fields, value shapes to pad, errors)."""
    c = cond.data
    vs: Any = None
    args = []
    consts = []
    for x in (then, otherwise):
        if type(x) is Field:
            d = x.data
            if d.shape[:2] != c.shape or (vs is not None and d.shape[2:] != vs):
                return _mux_apply(cond, then, otherwise)
            vs = d.shape[2:]
            args.append(d)
        elif isinstance(x, _CONSTANTS):
            a = x.view(np.ndarray) if type(x) is Vec else x
            args.append(a)
            if not isinstance(a, _SCALARS):
                consts.append(a.shape)
        else:
            return _mux_apply(cond, then, otherwise)
    if vs is None or not all(_broadcasts(s, vs) for s in consts):
        return _mux_apply(cond, then, otherwise)
    return Field(cond.xp.where(c.reshape(c.shape + (1,) * len(vs)), args[0], args[1]))


def _mux_apply(cond: Any, then: Any, otherwise: Any) -> Any:
    return apply(cond.xp.where, cond, then, otherwise, what="mux(cond, then, otherwise)")


_SCALARS = (int, float, bool, np.generic)


def _broadcasts(shape: tuple[int, ...], target: tuple[int, ...]) -> bool:
    """Whether a constant of ``shape`` broadcasts to ``target`` without extending it."""
    if len(shape) > len(target):
        return False
    return all(d == 1 or d == t for d, t in zip(shape[::-1], target[::-1], strict=False))


def _scope_key(ctx: Context, path: str, key: Field) -> Array:
    """Export ``key`` at ``path``; return the neighbour mask of those with the same key."""
    ctx.export(path, [key])
    (vals,), mask = ctx.env.inbox.read(path, [key.data])
    return mask & (vals == key.data[:, :, None]) & ctx.scope.nbr_mask


def _as_key(ctx: Context, key: FieldLike, what: str, boolean: bool) -> Field:
    (k,), _ = ctx.lift(key, what)
    if k.value_shape != ():
        raise AlignmentError(
            f"{what} needs one key per device (value shape ()), got {k.value_shape}"
        )
    kind = np.dtype(k.dtype).kind
    if boolean and kind != "b":
        raise AlignmentError(
            f"branch needs a boolean condition field, got dtype {k.dtype}; compare first, "
            "e.g. branch(x > 0, ...)"
        )
    if not boolean and kind not in "biu":
        raise AlignmentError(
            f"align needs an integer (or boolean) key field, got dtype {k.dtype}; round or "
            "classify it first, e.g. align(team_id.astype(int), f)"
        )
    return k


def branch(cond: FieldLike, then: Callable[[], Value], otherwise: Callable[[], Value]) -> Value:
    """Split the swarm in two (ScaFi ``branch(cond)(th)(el)``).

    Devices where ``cond`` holds compute ``then()``, the others ``otherwise()``; inside each
    side only the neighbours that took the same side are neighbours, and state (``rep``) is
    restarted from its init when a device enters a side again. Both sides are evaluated once
    for the whole swarm (vectorised) and each device keeps its side's result.

    Args:
        cond: boolean field ``(B, N)`` (or a Python bool).
        then, otherwise: zero-argument functions returning values of the same structure.
    """
    ctx = current()
    path = ctx.next_path("branch")
    c = _as_key(ctx, cond, "branch", boolean=True)
    same = _scope_key(ctx, path, c)
    s = ctx.scope
    outer = ctx.enter(f"{path}.T/", s.domain & c.data, same, s.sig)
    try:
        t = then()
    finally:
        ctx.leave(outer)
    outer = ctx.enter(f"{path}.F/", s.domain & ~c.data, same, s.sig)
    try:
        o = otherwise()
    finally:
        ctx.leave(outer)
    _check_sides(path, t, o)
    return mux(c, t, o)


def _leaf_shape(x: Any) -> tuple[int, ...]:
    return x.value_shape if isinstance(x, Field) else tuple(np.shape(x))


def _describe_tree(structure: Any, leaves: list[Any]) -> str:
    """A value's structure and value shapes, e.g. ``(value shape (3,), value shape ())``."""
    shapes = iter(f"value shape {_leaf_shape(v)}" for v in leaves)

    def walk(s: Any) -> str:
        kind = s[0]
        if kind == "*":
            return next(shapes)
        if kind == "d":
            return (
                "{" + ", ".join(f"{k!r}: {walk(x)}" for k, x in zip(s[1], s[2], strict=True)) + "}"
            )
        inner = ", ".join(walk(x) for x in s[-1])
        if kind == "l":
            return f"[{inner}]"
        name = s[1].__name__ if kind == "n" else ""
        return f"{name}({inner}{',' if kind == 't' and len(s[-1]) == 1 else ''})"

    return walk(structure)


def _check_sides(path: str, then: Any, otherwise: Any) -> None:
    """Both sides of a branch return the same structure with the same value shapes."""
    t_leaves, ts = flatten(then)
    o_leaves, os_ = flatten(otherwise)
    for side, leaves in (("then", t_leaves), ("otherwise", o_leaves)):
        if any(isinstance(v, NbrField) for v in leaves):
            raise FieldShapeError(
                f"branch: the {side} side returned a neighbour field; reduce it inside the side"
            )
    same = ts == os_ and all(
        _leaf_shape(a) == _leaf_shape(b) for a, b in zip(t_leaves, o_leaves, strict=True)
    )
    if not same:
        raise FieldShapeError(
            f"branch at {path}: the then side returned {_describe_tree(ts, t_leaves)} but the "
            f"otherwise side returned {_describe_tree(os_, o_leaves)}; both sides must return "
            "the same structure with the same value shapes (broadcast explicitly where "
            "that is meant, e.g. ZERO + x turns a number x into a vector)"
        )


def align(key: FieldLike, f: Callable[[Field], Value]) -> Value:
    """Evaluate ``f(key)`` with the swarm split by ``key`` (ScaFi ``align(key)(f)``).

    Inside ``f``, a neighbour is aligned only if it has the same key; a device whose key
    changes restarts the state inside ``f``. ``branch`` is ``align`` on a boolean.

    Args:
        key: integer or boolean field ``(B, N)`` (e.g. a team leader's id).
        f: key field → value.
    """
    ctx = current()
    path = ctx.next_path("align")
    k = _as_key(ctx, key, "align", boolean=False)
    same = _scope_key(ctx, path, k)
    s = ctx.scope
    base = s.sig if s.sig is not None else ctx.xp.zeros(ctx.shape, dtype=np.uint64)
    sig = _rnd.mix(ctx.xp, base, k.data.astype(np.int64).astype(np.uint64))
    outer = ctx.enter(f"{path}/", s.domain, same, sig)
    try:
        out = f(k)
    finally:
        ctx.leave(outer)
    return out


def foldhood(init: FieldLike, acc: Callable[[Field, Field], FieldLike], e: NbrField) -> Field:
    """ScaFi ``foldhood(init)(acc)(e)``: fold ``acc`` over every valid slot, self included."""
    return e.fold(init, acc, include_self=True)


def foldhood_plus(init: FieldLike, acc: Callable[[Field, Field], FieldLike], e: NbrField) -> Field:
    """ScaFi ``foldhoodPlus``: like :func:`foldhood` but without the device itself."""
    return e.fold(init, acc, include_self=False)


# -- randomness ------------------------------------------------------------------------------


def _draw(shape: tuple[int, ...]) -> Any:
    ctx = current()
    path = ctx.next_path("rnd")
    env = ctx.env
    return _rnd.uniform(ctx.xp, env.seed, env.tick, _rnd.stable_hash(path), env.ids, shape)


def random_uniform(low: float = 0.0, high: float = 1.0, shape: tuple[int, ...] = ()) -> Field:
    """Uniform draws in ``[low, high)``, new each round, ``(B, N, *shape)``.

    Counter-based: the value depends only on (replica seed, round, call site, device).
    """
    return Field(low + (high - low) * _draw(tuple(shape)))


def random_normal(mean: float = 0.0, std: float = 1.0, shape: tuple[int, ...] = ()) -> Field:
    """Gaussian draws (Box–Muller on two counter-based uniforms), ``(B, N, *shape)``."""
    xp = current().xp
    u = _draw((2, *shape))
    u1, u2 = u[:, :, 0], u[:, :, 1]
    z = xp.sqrt(-2.0 * xp.log1p(-u1)) * xp.cos(2.0 * np.pi * u2)
    return Field(mean + std * z)


def random_direction(dim: int = 2) -> Field:
    """A uniformly random unit vector ``(B, N, 3)``: in the xy-plane (``dim=2``) or in space."""
    xp = current().xp
    if dim == 2:
        t = 2.0 * np.pi * _draw(())
        return Field(xp.stack([xp.cos(t), xp.sin(t), xp.zeros_like(t)], axis=-1))
    if dim != 3:
        raise ValueError(f"random_direction: dim must be 2 or 3, got {dim}")
    u = _draw((2,))
    zc = 2.0 * u[:, :, 0] - 1.0
    t = 2.0 * np.pi * u[:, :, 1]
    r = xp.sqrt(xp.maximum(0.0, 1.0 - zc * zc))
    return Field(xp.stack([r * xp.cos(t), r * xp.sin(t), zc], axis=-1))


def as_field(value: Value) -> Value:
    """``value`` as local fields of the current round: ``(B, N, ...)`` per leaf.

    A Python number or a numpy/JAX array of per-device shape (e.g. ``(3,)`` for a vector) is
    broadcast to every device of every replica; a tuple, list or dict is a tree whose leaves
    are lifted one by one (as ``rep``'s initial value is). Fields pass through unchanged
    (checked to be of this round's ``(B, N)``). ints and floats widen to 64 bits.

    Example:
        >>> speed = as_field(5.0)                        # (B, N)
        >>> goal = as_field(np.array([10.0, 0.0, 0.0]))  # (B, N, 3)
    """
    ctx = current()
    leaves, struct = ctx.lift(value, "as_field")
    return unflatten(struct, leaves)
