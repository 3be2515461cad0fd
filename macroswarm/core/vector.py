"""Vector helpers for position / velocity fields (trailing axis of size 3: x, y, z).

Every function accepts local fields, neighbour fields or plain arrays with a trailing axis of 3.
The zero vector stays zero under :func:`normalize` (as in the reference implementation).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .backend import namespace_of
from .types import FieldLike, NbrLike
from .values import Field, NbrField, Vec, apply


def _xp(v: Any) -> Any:
    return namespace_of(v.data if isinstance(v, Field | NbrField) else v)


def _check_vec(v: Any, name: str) -> None:
    shape = v.value_shape if isinstance(v, Field | NbrField) else np.shape(v)
    if not shape or shape[-1] != 3:
        from .errors import FieldShapeError

        raise FieldShapeError(
            f"{name} needs a vector field with a trailing axis of size 3 (x, y, z), got value "
            f"shape {tuple(shape)}; build one with vec(x, y) or stack components"
        )


def vec(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Vec:
    """A constant 3-vector, e.g. ``vec(1, 0)``; broadcasts against vector fields.

    A float64 array of shape ``(3,)`` (a :class:`Vec`): combined with an array of a shape that
    does not broadcast, it raises :class:`FieldShapeError` naming both shapes.
    """
    return np.array([x, y, z], dtype=float).view(Vec)


ZERO = vec()


def dot(a: NbrLike, b: NbrLike) -> Any:
    """Dot product over the last axis: ``(B, N, 3) · (B, N, 3) -> (B, N)``."""
    _check_vec(a, "dot")
    _check_vec(b, "dot")
    return apply(
        lambda x, y: x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1] + x[..., 2] * y[..., 2],
        a,
        b,
        what="dot(a, b)",
    )


def norm(v: NbrLike) -> Any:
    """Euclidean length ``|v|``: ``(..., 3) -> (...)``."""
    _check_vec(v, "norm")
    xp = _xp(v)
    # explicit components: numpy sums a trailing axis of 3 several times slower
    return apply(lambda x: xp.sqrt(x[..., 0] ** 2 + x[..., 1] ** 2 + x[..., 2] ** 2), v)


def normalize(v: NbrLike) -> Any:
    """``v / |v|``, with the zero vector left at zero (ScaFi's ``normalize``)."""
    _check_vec(v, "normalize")
    xp = _xp(v)

    def f(x: Any) -> Any:
        n = xp.sqrt(x[..., 0:1] ** 2 + x[..., 1:2] ** 2 + x[..., 2:3] ** 2)
        return xp.where(n > 0, x / xp.where(n > 0, n, 1.0), 0.0)

    return apply(f, v)


def cross(a: NbrLike, b: NbrLike) -> Any:
    """Cross product ``a × b`` of 3-vectors."""
    _check_vec(a, "cross")
    _check_vec(b, "cross")
    xp = _xp(a) if isinstance(a, Field | NbrField) else _xp(b)

    def f(x: Any, y: Any) -> Any:
        x, y = xp.broadcast_arrays(x, y)
        return xp.stack(
            [
                x[..., 1] * y[..., 2] - x[..., 2] * y[..., 1],
                x[..., 2] * y[..., 0] - x[..., 0] * y[..., 2],
                x[..., 0] * y[..., 1] - x[..., 1] * y[..., 0],
            ],
            axis=-1,
        )

    return apply(f, a, b, what="cross(a, b)")


def rotate(v: NbrLike, angle: NbrLike) -> Any:
    """Rotate ``v`` around the z axis by ``angle`` radians (counter-clockwise)."""
    _check_vec(v, "rotate")
    xp = _xp(v) if isinstance(v, Field | NbrField) else _xp(angle)

    field_angle = isinstance(angle, Field | NbrField)

    def f(x: Any, a: Any) -> Any:
        a = xp.asarray(a)
        c, s = xp.cos(a), xp.sin(a)
        if field_angle or a.ndim == x.ndim:  # a field angle carries a trailing axis of 1
            c, s = c[..., 0], s[..., 0]
        rx, ry = c * x[..., 0] - s * x[..., 1], s * x[..., 0] + c * x[..., 1]
        return xp.stack([rx, ry, xp.broadcast_to(x[..., 2], rx.shape)], axis=-1)

    if isinstance(angle, Field | NbrField):
        # give the angle a trailing axis so it lines up with the vector's components
        angle = angle.map(lambda a: a[..., None])
    return apply(f, v, angle, what="rotate(v, angle)")


def angle(v: NbrLike) -> Any:
    """Heading of ``v`` in the xy-plane, ``atan2(y, x)`` in radians."""
    _check_vec(v, "angle")
    xp = _xp(v)
    return apply(lambda x: xp.arctan2(x[..., 1], x[..., 0]), v)


def from_angle(theta: FieldLike, length: FieldLike = 1.0) -> Any:
    """The xy-plane vector of heading ``theta`` (radians) and the given length."""
    xp = _xp(theta)
    return apply(
        lambda t, r: xp.stack([r * xp.cos(t), r * xp.sin(t), xp.zeros_like(t * r)], axis=-1),
        theta,
        length,
        what="from_angle(theta, length)",
    )
