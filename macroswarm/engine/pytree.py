"""Frozen dataclasses as JAX pytrees (the runners' states), registered lazily.

Decorate a frozen dataclass with :func:`pytree`; it is registered with JAX (every field a
child) as soon as JAX is loaded — at once if it already is, else by :func:`ensure_registered`,
which every JAX path of a runner calls. numpy-only use never imports JAX.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any, TypeVar

T = TypeVar("T")
_CLASSES: list[type] = []
_DONE: set[type] = set()


def pytree(cls: type[T]) -> type[T]:
    """Register the frozen dataclass ``cls`` as a JAX pytree (now or when JAX is loaded)."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls.__name__} must be a dataclass to be a pytree")
    _CLASSES.append(cls)
    if "jax" in sys.modules:
        ensure_registered()
    return cls


def ensure_registered() -> None:
    """Register every :func:`pytree` class not registered yet (imports JAX)."""
    import jax

    for cls in _CLASSES:
        if cls not in _DONE:
            names = [f.name for f in dataclasses.fields(cls)]
            jax.tree_util.register_dataclass(cls, data_fields=names, meta_fields=[])
            _DONE.add(cls)


def replace(obj: T, **changes: Any) -> T:
    """A copy of the dataclass ``obj`` with ``changes`` (``dataclasses.replace``)."""
    return dataclasses.replace(obj, **changes)  # type: ignore[type-var]
