"""Committing a round: the devices that fire take the new state, export and outputs.

A tick evaluates the program for every device; only the devices that fire keep the results
(the others keep theirs, as a device that did not run a round). :func:`commit` is that step of
the platform round (:mod:`.platform`): :func:`tree_where` selects per device;
:func:`tree_replace` is the same when everyone fires, without the selection (the all-fire
shortcut of synchronous runs).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core.context import ContextError


def missing_export(path: str) -> ContextError:
    """The error for a read of a path no neighbour ever exported."""
    return ContextError(
        f"no export for {path}: the program's structure changed since the first round "
        "(a construct called only in some rounds?). Call every construct in every round; "
        "choose results with mux/branch instead of Python if."
    )


def check_structure(new: dict, old: dict) -> None:
    """Raise if a round produced other paths than the first one."""
    if new.keys() != old.keys():
        extra = sorted(set(new) ^ set(old))
        raise ContextError(
            f"the program's structure changed between rounds (paths {extra[:4]}). A program "
            "must call the same constructs in every round; use mux/branch to choose values."
        )


def commit(xp: Any, fire: Any, new: Any, old: Any) -> Any:
    """``new`` for the devices in ``fire`` ``(B, N)``, ``old`` for the others, leaf by leaf
    (:func:`tree_where`).

    ``fire=None``: every device fired, and ``new`` takes the place of ``old`` without a
    selection. On numpy that is ``new`` itself, its paths checked (a round's leaves have the
    first round's dtypes and shapes); on JAX :func:`tree_replace`, so that a scan's carry keeps
    ``old``'s dtypes and shapes exactly.
    """
    if fire is not None:
        return tree_where(xp, fire, new, old)
    if xp is not np:
        return tree_replace(xp, new, old)
    if isinstance(new, dict):
        check_structure(new, old)
    return new


def tree_where(xp: Any, cond: Any, new: Any, old: Any) -> Any:
    """Leaf-wise ``where(cond, new, old)`` with ``cond`` ``(B, N)`` broadcast over values (dicts,
    tuples, named tuples such as :class:`~macroswarm.core.state.Kept` and lists; a None leaf
    stays None)."""
    if isinstance(new, dict):
        check_structure(new, old)
        return {k: tree_where(xp, cond, new[k], old[k]) for k in new}
    if isinstance(new, tuple | list):
        return _rebuild(new, [tree_where(xp, cond, a, b) for a, b in zip(new, old, strict=True)])
    if new is None:  # an empty field of a named tuple (a state's sig outside every align)
        return None
    c = cond.reshape(cond.shape + (1,) * (new.ndim - 2))
    return xp.where(c, new, old)


def tree_replace(xp: Any, new: Any, old: Any) -> Any:
    """``new`` in place of ``old``, leaf by leaf, with ``old``'s dtypes and shapes: what
    :func:`tree_where` gives when ``cond`` is true everywhere, without the selection."""
    if isinstance(new, dict):
        check_structure(new, old)
        return {k: tree_replace(xp, new[k], old[k]) for k in new}
    if isinstance(new, tuple | list):
        return _rebuild(new, [tree_replace(xp, a, b) for a, b in zip(new, old, strict=True)])
    if new is None:
        return None
    a = xp.asarray(new, dtype=old.dtype)
    return a if a.shape == old.shape else xp.broadcast_to(a, old.shape)


def _rebuild(like: Any, items: list[Any]) -> Any:
    """A tuple, named tuple (:class:`~macroswarm.core.state.Kept`, ...) or list like ``like``
    holding ``items``."""
    if hasattr(like, "_make"):
        return like._make(items)
    return type(like)(items)
