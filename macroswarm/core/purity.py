"""Catch programs that read something besides the aggregate inputs (Python's ``random``, ...).

An aggregate program must be a function of its inputs (sensors, neighbours, state, the
counter-based draws of :func:`~macroswarm.core.random_uniform`): the runners evaluate it for
every device at once and, on JAX, compile it once. A Python-level draw (``random.random()``,
``np.random.rand()``, ``time.time()``) gives one value for every device, a different one in
every numpy run and a value frozen at compile time on JAX. :func:`discover` evaluates the
first round twice (numpy) or traces it twice (JAX) and refuses a program whose two
evaluations differ — cheap (one extra round of discovery, or one extra trace) and exact for
the common cases.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from .errors import ImpureProgramError

T = TypeVar("T")

ADVICE = (
    "the program gave different results in two evaluations of the same first round: it reads "
    "something other than its aggregate inputs — Python's random module, numpy's global "
    "random generator, the clock, or a global variable that changes. Python randomness would "
    "give one value to every device (and, on JAX, a value frozen at compile time). Draw per "
    "device and per round with macroswarm.core.random_uniform() / random_normal() / "
    "random_direction() (counter-based: reproducible on both backends), and pass data that "
    "changes between runs as sensors."
)


def _leaves(tree: Any) -> list[Any]:
    from .tree import flatten

    out: list[Any] = []
    stack = [tree]
    while stack:
        t = stack.pop()
        if isinstance(t, dict):
            stack.extend(t[k] for k in sorted(t, key=str))
        elif isinstance(t, tuple | list):
            stack.extend(t)
        else:
            leaves, _ = flatten(t)
            out.extend(leaves)
    return out


def _same(a: Any, b: Any) -> bool:
    la, lb = _leaves(a), _leaves(b)
    if len(la) != len(lb):
        return False
    for x, y in zip(la, lb, strict=True):
        x, y = np.asarray(x), np.asarray(y)
        if x.shape != y.shape or x.dtype != y.dtype:
            return False
        if not np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"):
            return False
    return True


_CHECKED: dict[str, weakref.WeakSet[Any]] = {"numpy": weakref.WeakSet(), "jax": weakref.WeakSet()}


def discover(fn: Callable[..., T], *args: Any, xp: Any = np, program: Any = None) -> T:
    """The result of the first-round discovery ``fn(*args)``, checked to be repeatable.

    Args:
        fn: evaluates one round of a program (e.g. ``lambda: evaluate(program, env, {})``).
        args: its array arguments (traced on JAX).
        xp: numpy (``fn`` is called twice, the results compared) or jax.numpy (``fn`` is
            traced twice with ``jax.make_jaxpr`` and the two jaxprs and constants compared;
            nothing is computed).
        program: the program ``fn`` evaluates, if known: each program object is checked once
            per backend (later discoveries evaluate or trace once, as a repeated run of a
            cached JAX program would otherwise pay a second trace every time).
    Returns:
        numpy: ``fn(*args)``; JAX: its ``jax.ShapeDtypeStruct`` tree (as ``jax.eval_shape``).
    Raises:
        ImpureProgramError: the two evaluations differ.
    """
    checked = _CHECKED["numpy" if xp is np else "jax"]
    known = program is not None and _weakable(program) and program in checked
    if xp is np:
        first = fn(*args)
        if not known:
            if not _same(first, fn(*args)):
                raise ImpureProgramError(ADVICE)
            _remember(checked, program)
        return first
    import jax

    if known:
        return jax.eval_shape(lambda *a: fn(*a), *args)

    def trace() -> Any:  # a new function object each time: JAX caches traces per function
        return jax.make_jaxpr(lambda *a: fn(*a), return_shape=True)(*args)

    j1, shapes = trace()
    j2, _ = trace()
    f1, f2 = _fingerprint(j1), _fingerprint(j2)
    if f1[0] != f2[0] or not _same(f1[1], f2[1]):
        raise ImpureProgramError(ADVICE)
    _remember(checked, program)
    return shapes


def _weakable(program: Any) -> bool:
    try:
        weakref.ref(program)
    except TypeError:
        return False
    return True


def _remember(checked: weakref.WeakSet[Any], program: Any) -> None:
    if program is not None and _weakable(program):
        checked.add(program)


def _fingerprint(closed: Any) -> tuple[list[Any], list[Any]]:
    """(primitive names and shapes, literal and constant values) of a closed jaxpr, nested
    jaxprs included: what a Python value read at trace time can change."""
    from jax.extend.core import Literal

    ops: list[Any] = []
    values: list[Any] = list(closed.consts)
    stack = [closed.jaxpr]
    while stack:
        jaxpr = stack.pop()
        for eqn in jaxpr.eqns:
            ops.append(eqn.primitive.name)
            for v in eqn.invars:
                if isinstance(v, Literal):
                    values.append(v.val)
                else:
                    ops.append(v.aval.str_short())
            for p in eqn.params.values():
                for q in p if isinstance(p, tuple | list) else (p,):
                    inner = getattr(q, "jaxpr", None)
                    if inner is not None:
                        stack.append(inner if hasattr(inner, "eqns") else inner.jaxpr)
                        values.extend(getattr(q, "consts", ()))
    return ops, values
