"""A tiny pytree: tuples, lists and dicts of leaves, so blocks can carry several values at once.

The core does not depend on JAX; this is the few lines it needs to flatten ``(distance, value)``
pairs and dicts of outputs in ``rep``, ``share``, ``nbr`` and ``mux``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

_LEAF = ("*",)
"""The structure of a tree that is one leaf."""


def flatten(tree: Any) -> tuple[list[Any], Any]:
    """Split ``tree`` into its leaves and a structure that :func:`unflatten` rebuilds."""
    if not isinstance(tree, tuple | list | dict):  # one leaf (the common case)
        return [tree], _LEAF
    leaves: list[Any] = []

    def walk(t: Any) -> Any:
        if isinstance(t, tuple) and not hasattr(t, "_fields"):
            return ("t", [walk(x) for x in t])
        if isinstance(t, tuple):  # namedtuple
            return ("n", type(t), [walk(x) for x in t])
        if isinstance(t, list):
            return ("l", [walk(x) for x in t])
        if isinstance(t, dict):
            keys = list(t.keys())
            return ("d", keys, [walk(t[k]) for k in keys])
        leaves.append(t)
        return _LEAF

    return leaves, walk(tree)


def unflatten(structure: Any, leaves: list[Any]) -> Any:
    """Inverse of :func:`flatten`."""
    if structure is _LEAF:
        return leaves[0]
    it = iter(leaves)

    def build(s: Any) -> Any:
        kind = s[0]
        if kind == "*":
            return next(it)
        if kind == "t":
            return tuple(build(x) for x in s[1])
        if kind == "n":
            return s[1](*[build(x) for x in s[2]])
        if kind == "l":
            return [build(x) for x in s[1]]
        return {k: build(x) for k, x in zip(s[1], s[2], strict=True)}

    return build(structure)


def tree_map(fn: Callable[..., Any], tree: Any, *rest: Any) -> Any:
    """Apply ``fn`` leaf by leaf to trees of the same structure."""
    leaves, s = flatten(tree)
    others = [flatten(r)[0] for r in rest]
    for o in others:
        if len(o) != len(leaves):
            raise ValueError(
                f"tree structures differ: {len(leaves)} leaves against {len(o)}; "
                "both sides must be the same tuple/list/dict shape"
            )
    return unflatten(s, [fn(*xs) for xs in zip(leaves, *others, strict=True)])
