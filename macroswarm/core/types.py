"""Type aliases of the public API (for annotations; shapes are in the docstrings).

numpy and JAX arrays share no common static type, so :data:`Array` is ``Any`` to a type
checker: it documents *what* is expected (an array of the shape a docstring gives) where the
checker cannot. The field aliases are precise unions of the language's value types.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np

if TYPE_CHECKING:
    from .values import Field, NbrField

Array: TypeAlias = Any
"""A numpy ``ndarray`` or a ``jax.Array`` (leading axes ``(B, N)`` for field data)."""

Namespace: TypeAlias = Any
"""An array namespace: the ``numpy`` or the ``jax.numpy`` module."""

Scalar: TypeAlias = int | float | bool | np.generic
"""A Python or numpy number (a constant, the same at every device)."""

FieldLike: TypeAlias = "Field | Array | Scalar"
"""A local value: a :class:`~macroswarm.core.Field`, or a constant (number, per-device-shaped
array such as ``vec(1, 0)``) that is the same at every device."""

NbrLike: TypeAlias = "NbrField | Field | Array | Scalar"
"""Anything field arithmetic accepts: neighbour fields, local fields and constants."""

Value: TypeAlias = Any
"""A tree (tuple, list, namedtuple, dict) of :data:`FieldLike` leaves, or one leaf: what
``rep``, ``share``, ``nbr``, ``mux`` and ``branch`` carry."""

Program: TypeAlias = Callable[[], Value]
"""An aggregate program: a function of no arguments written with the constructs."""

__all__ = ["Array", "FieldLike", "Namespace", "NbrLike", "Program", "Scalar", "Value"]
