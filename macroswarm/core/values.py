"""Field values: one array for every device of every replica.

* :class:`Field` — a *local field*: ``data`` has leading axes ``(B, N)`` (replicas × devices)
  followed by the value's own axes (``(3,)`` for a vector, ``()`` for a number).
* :class:`NbrField` — a *neighbour field* (ScaFi's ``nbr(e)`` seen from every device): ``data``
  ``(B, N, K, ...)`` and a boolean ``mask`` ``(B, N, K)``; slot 0 is the device itself and is
  always valid. Reductions come with and without self (ScaFi's ``foldhood`` / ``foldhoodPlus``)
  and each has a documented identity for an empty neighbourhood.

Arithmetic between fields aligns the *value* axes (right-aligned, as numpy does), never the
device axes: a number field times a vector field scales every vector. Values of different value
shapes that cannot be broadcast raise :class:`FieldShapeError`.
"""

from __future__ import annotations

import operator
from collections.abc import Callable
from typing import Any, Self

import numpy as np

from . import active as _active
from . import slots as _slots
from .backend import computed_once, namespace_of
from .errors import (
    CONVERSION_MESSAGE,
    TRUTH_MESSAGE,
    FieldConversionError,
    FieldShapeError,
    FieldTruthError,
    NestedNeighbourFieldError,
)
from .types import Array, Namespace, NbrLike, Value


def _value_shape(x: Any) -> tuple[tuple[int, ...], int]:
    """(value shape, number of leading device axes) of an operand."""
    if isinstance(x, NbrField):
        return tuple(x.data.shape[3:]), 3
    if isinstance(x, Field):
        return tuple(x.data.shape[2:]), 2
    return tuple(np.shape(x)), 0


def _describe(x: Any) -> str:
    if isinstance(x, NbrField):
        return f"neighbour field of value shape {tuple(x.data.shape[3:])}"
    if isinstance(x, Field):
        return f"field of value shape {tuple(x.data.shape[2:])}"
    return f"constant of shape {tuple(np.shape(x))}"


_SYMBOLS = {
    operator.add: "+",
    operator.sub: "-",
    operator.mul: "*",
    operator.truediv: "/",
    operator.floordiv: "//",
    operator.mod: "%",
    operator.pow: "**",
    operator.and_: "&",
    operator.or_: "|",
    operator.xor: "^",
    operator.lt: "<",
    operator.le: "<=",
    operator.gt: ">",
    operator.ge: ">=",
    operator.eq: "==",
    operator.ne: "!=",
}
"""The operators' symbols, to name the operation in a shape error."""


def _operation(fn: Callable[..., Any] | None, what: str | None) -> str:
    """How a shape error names the operation: ``what``, an operator's symbol or the name."""
    if what is not None:
        return what
    try:
        sym = _SYMBOLS.get(fn) if fn is not None else None
    except TypeError:  # an unhashable callable
        sym = None
    if sym is not None:
        return f"`{sym}`"
    name = getattr(fn, "__name__", "")
    return f"{name}()" if name and name != "<lambda>" else "an elementwise operation"


def _arguments(what: str | None) -> list[str]:
    """The argument names of ``what`` when it reads ``name(a, b, ...)`` (else none)."""
    if not what or not what.endswith(")") or "(" not in what:
        return []
    return [a.strip() for a in what[what.index("(") + 1 : -1].split(",") if a.strip()]


def _align(
    operands: list[Any], fn: Callable[..., Any] | None = None, what: str | None = None
) -> tuple[list[Any], int, Any]:
    """Expand operands so that device axes line up and value axes broadcast.

    Returns the raw arrays, the number of leading device axes of the result (2 or 3) and the
    combined neighbour mask (or None). ``fn`` / ``what`` name the operation in a shape error.
    """
    shapes = [_value_shape(x) for x in operands]
    try:
        target = _broadcast_shapes([s for s, _ in shapes])
    except ValueError:
        described = [_describe(x) for x in operands]
        names = _arguments(what)
        if len(names) == len(operands):  # what = "mux(cond, then, otherwise)": label each
            described = [f"{a} = {d}" for a, d in zip(names, described, strict=True)]
        raise FieldShapeError(
            f"{_operation(fn, what)}: cannot combine "
            + " with ".join(described)
            + ": value shapes must be equal or broadcast (a number field with a vector field is "
            "fine; a 3-vector with a 2-vector is not). Reshape or index one side, e.g. v[..., :2]."
        ) from None
    lead = max(n for _, n in shapes)
    leads = [x.data.shape[:n] for x, (_, n) in zip(operands, shapes, strict=True) if n]
    dev = [s[:2] for s in leads]
    if any(d != dev[0] for d in dev):
        raise FieldShapeError(
            f"fields over different swarms: device axes {sorted(set(dev))}. Every field of a round "
            "has leading axes (B, N) = (replicas, devices); combine fields of the same round only."
        )
    ks = {s[2] for s in leads if len(s) == 3}
    if len(ks) > 1:
        raise FieldShapeError(f"neighbour fields with different neighbour capacities {sorted(ks)}")
    out = []
    mask = None
    scope: Any = _UNSET
    for x, (vs, n) in zip(operands, shapes, strict=True):
        if n == 0:
            # a vector constant enters as a plain array (its operators would check again)
            out.append(x.view(np.ndarray) if type(x) is Vec else x)
            continue
        d = x.data
        pad = (1,) * (len(target) - len(vs))
        if n == 2 and lead == 3:
            d = d.reshape(d.shape[:2] + (1,) + pad + tuple(vs))
        elif pad:
            d = d.reshape(d.shape[:n] + pad + tuple(vs))
        out.append(d)
        if isinstance(x, NbrField):
            mask = _and_masks(mask, scope, x)
            scope = x._scope if scope is _UNSET or scope is x._scope else None
    return out, lead, (mask, scope)


_UNSET = object()


def _broadcast_shapes(shapes: list[tuple[int, ...]]) -> tuple[int, ...]:
    """``np.broadcast_shapes(*shapes)`` without numpy's per-call setup (the same result, and
    ValueError where numpy raises it)."""
    first = shapes[0]
    if all(s == first for s in shapes):
        return first
    ndim = max(len(s) for s in shapes)
    out = [1] * ndim
    for s in shapes:
        off = ndim - len(s)
        for i, d in enumerate(s):
            o = out[off + i]
            if d != o:
                if o == 1:
                    out[off + i] = d
                elif d != 1:
                    raise ValueError(f"shapes {shapes} do not broadcast")
    return tuple(out)


def _and_masks(mask: Any, scope: Any, x: NbrField) -> Any:
    """``mask & x``'s mask, for the mask of operands of alignment scope ``scope``.

    Every neighbour field built in a scope has a mask within that scope's whole mask (the
    in-range, aligned slots: :meth:`Context.full_mask`), so where one of two masks of one
    scope is that whole mask the other is their conjunction, with no pass over the slots.
    """
    m = x._mask
    if mask is None or mask is m:
        return m
    if scope is x._scope and scope is not None:
        whole = getattr(scope, "_full", None)
        if whole is not None:
            if mask is whole:
                return m
            if m is whole:
                return mask
    return mask & m


def _wrap(data: Any, lead: int, mask: Any) -> Field | NbrField:
    """A local field (``lead`` 2) or a neighbour field of ``mask = (raw mask, scope)``."""
    if lead == 3:
        return NbrField(data, mask[0], mask[1])
    return Field(data)


_SCALARS = (int, float, bool, np.generic)


def _fast(operands: tuple[Any, ...]) -> tuple[list[Any], int, Any] | None:
    """The common cases without shape analysis: operands of one kind and one shape, plus
    Python / numpy scalars. None when the general alignment is needed."""
    shape = None
    kind = None
    mask = None
    scope: Any = _UNSET
    arrays = []
    for x in operands:
        if isinstance(x, _SCALARS):
            arrays.append(x)
            continue
        t = type(x)
        if t is not Field and t is not NbrField:
            return None
        if kind is None:
            kind, shape = t, x.data.shape
        elif t is not kind or x.data.shape != shape:
            return None
        if t is NbrField:
            mask = _and_masks(mask, scope, x)
            scope = x._scope if scope is _UNSET or scope is x._scope else None
        arrays.append(x.data)
    if kind is None:
        return None
    return arrays, (3 if kind is NbrField else 2), (mask, scope)


def apply(fn: Callable[..., Array], *operands: NbrLike, what: str | None = None) -> Any:
    """Apply an elementwise array function to fields, neighbour fields and constants.

    Value shapes that do not broadcast raise :class:`FieldShapeError` naming the operation
    (``what``, e.g. ``"dot"``; by default the operator's symbol or ``fn``'s name) and the shapes.
    """
    fast = _fast(operands)
    if fast is not None:
        arrays, lead, mask = fast
        return _wrap(fn(*arrays), lead, mask)
    if not any(isinstance(x, Field | NbrField) for x in operands):
        return fn(*operands)
    arrays, lead, mask = _align(list(operands), fn, what)
    return _wrap(fn(*arrays), lead, mask)


def _binary(
    op: Callable[[Any, Any], Any],
) -> tuple[Callable[[Any, Any], Any], Callable[[Any, Any], Any]]:
    def fwd(self: Any, other: Any) -> Any:
        return apply(op, self, other)

    def rev(self: Any, other: Any) -> Any:
        return apply(op, other, self)

    return fwd, rev


class _FieldOps:
    """Operators shared by local and neighbour fields."""

    __slots__ = ()
    __array_priority__ = 1000  # numpy scalars and arrays defer to our operators
    __hash__ = None  # type: ignore[assignment]  # == is elementwise

    data: Any

    __add__, __radd__ = _binary(operator.add)
    __sub__, __rsub__ = _binary(operator.sub)
    __mul__, __rmul__ = _binary(operator.mul)
    __truediv__, __rtruediv__ = _binary(operator.truediv)
    __floordiv__, __rfloordiv__ = _binary(operator.floordiv)
    __mod__, __rmod__ = _binary(operator.mod)
    __pow__, __rpow__ = _binary(operator.pow)
    __and__, __rand__ = _binary(operator.and_)
    __or__, __ror__ = _binary(operator.or_)
    __xor__, __rxor__ = _binary(operator.xor)
    __lt__ = _binary(operator.lt)[0]
    __le__ = _binary(operator.le)[0]
    __gt__ = _binary(operator.gt)[0]
    __ge__ = _binary(operator.ge)[0]
    __eq__ = _binary(operator.eq)[0]
    __ne__ = _binary(operator.ne)[0]

    def __neg__(self) -> Any:
        return apply(operator.neg, self)

    def __pos__(self) -> Any:
        return self

    def __abs__(self) -> Any:
        return apply(abs, self)

    def __invert__(self) -> Any:
        return apply(operator.invert, self)

    def __bool__(self) -> bool:
        raise FieldTruthError(TRUTH_MESSAGE)

    def __float__(self) -> float:
        raise FieldConversionError(CONVERSION_MESSAGE.format(what="float"))

    def __int__(self) -> int:
        raise FieldConversionError(CONVERSION_MESSAGE.format(what="int"))

    def __index__(self) -> int:
        raise FieldConversionError(CONVERSION_MESSAGE.format(what="integer (an index, a size)"))

    def __iter__(self) -> Any:
        raise FieldConversionError(
            CONVERSION_MESSAGE.format(what="sequence")
            + " To take vector components, index them: v[0], v.x, v[..., :2]."
        )

    def __len__(self) -> int:
        raise FieldConversionError(CONVERSION_MESSAGE.format(what="length"))

    @property
    def xp(self) -> Namespace:
        """The array namespace of the data (numpy or jax.numpy)."""
        return namespace_of(self.data)

    @property
    def dtype(self) -> np.dtype:
        return self.data.dtype

    def astype(self, dtype: Any) -> Self:
        """The same field with its values converted to ``dtype``."""
        return self._like(self.data.astype(dtype))

    def map(self, fn: Callable[[Array], Array]) -> Self:
        """Apply an elementwise array function to the values (``fn(data)``)."""
        return self._like(fn(self.data))

    def _like(self, data: Array) -> Self:
        raise NotImplementedError


class Field(_FieldOps):
    """A local field: one value per device, ``data`` of shape ``(B, N, *value_shape)``."""

    __slots__ = ("data",)

    def __init__(self, data: Any) -> None:
        if isinstance(data, _FieldOps):
            raise NestedNeighbourFieldError("Field(...) got a field; pass its .data instead")
        self.data = data

    def _like(self, data: Any) -> Field:
        return Field(data)

    @property
    def value_shape(self) -> tuple[int, ...]:
        """The shape of the value at one device (``()`` for numbers, ``(3,)`` for vectors)."""
        return tuple(self.data.shape[2:])

    def __getitem__(self, key: Any) -> Field:
        """Index the value axes (``v[0]`` is the x component of a vector field)."""
        if not isinstance(key, tuple):
            key = (key,)
        return Field(self.data[(slice(None), slice(None), *key)])

    @property
    def x(self) -> Field:
        return self[0]

    @property
    def y(self) -> Field:
        return self[1]

    @property
    def z(self) -> Field:
        return self[2]

    def __repr__(self) -> str:
        return f"Field(shape={tuple(self.data.shape)}, dtype={self.data.dtype})"


class NbrField(_FieldOps):
    """A neighbour field: ``data`` ``(B, N, K, *value_shape)`` with ``mask`` ``(B, N, K)``.

    Slot 0 is the device itself (always valid); slots ``1..K-1`` are neighbours, valid where
    ``mask`` is true (in range, alive, and aligned at this point of the program).

    *Domain restriction*: a neighbour field remembers the alignment scope it was built in
    (``scope``, an identity token; None when unknown). Read inside a round, :attr:`mask` — and
    so every reduction, selection and fold — is the field's own mask and, when the current
    ``branch`` side / ``align`` body is another scope, that scope's aligned neighbours: a field
    captured from outside a side only sees the neighbours that took the same side.
    """

    __slots__ = ("data", "_mask", "_scope", "_pick")

    def __init__(self, data: Any, mask: Any, scope: Any = None, pick: Any = None) -> None:
        self.data = data
        self._mask = mask
        self._scope = scope
        # the inbox's reader of one slot (``pick(slot (B, N)) -> (B, N, ...)``), for fields
        # read from neighbours as they are (nbr, share): a selection then reads one row per
        # device instead of the (B, N, K, ...) data; None for computed fields
        self._pick = pick

    @property
    def mask(self) -> Array:
        """``(B, N, K)`` valid slots, restricted to the current alignment scope (see above)."""
        ctx = _active.top()
        if ctx is None or ctx.scope is self._scope:
            return self._mask
        return self._mask & ctx.full_mask()

    @property
    def raw_mask(self) -> Array:
        """``(B, N, K)`` the mask the field was built with (not restricted to the scope)."""
        return self._mask

    def _like(self, data: Any) -> NbrField:
        return NbrField(data, self._mask, self._scope)

    def keep(self, slots: Array) -> NbrField:
        """The same field with only the slots where ``slots`` ``(B, N, K)`` is true still valid
        (a neighbourhood query's narrowing); the field keeps its scope."""
        return NbrField(self.data, self._mask & slots, self._scope, self._pick)

    def at(self, slot: Any) -> Field:
        """The value at one slot per device: ``slot`` ``(B, N)`` int in ``0..K-1`` (0: the
        device itself) → ``(B, N, ...)``. Whether the slot is valid is the caller's to check
        (:attr:`mask`). A field read from neighbours as it is (``nbr``, ``share``) is read
        from the inbox at that slot alone, not at all K.
        """
        k = _data(slot)
        return Field(self._take(k))

    def _take(self, k: Any) -> Any:
        if self._pick is not None:
            return self._pick(k)
        vd = self.data
        if vd.shape[:3] != self._mask.shape:  # data broadcast over devices or slots
            vd = self.xp.broadcast_to(vd, self._mask.shape + vd.shape[3:])
        return _slots.take(self.xp, vd, k)

    @property
    def value_shape(self) -> tuple[int, ...]:
        return tuple(self.data.shape[3:])

    def __getitem__(self, key: Any) -> NbrField:
        """Index the value axes (``v[0]`` is the x component at every neighbour)."""
        if not isinstance(key, tuple):
            key = (key,)
        return self._like(self.data[(slice(None), slice(None), slice(None), *key)])

    @property
    def x(self) -> NbrField:
        return self[0]

    @property
    def y(self) -> NbrField:
        return self[1]

    @property
    def z(self) -> NbrField:
        return self[2]

    @property
    def local(self) -> Field:
        """The device's own value (slot 0) as a local field."""
        return Field(self.data[:, :, 0])

    def _view(self, include_self: bool) -> tuple[Any, Any]:
        """(data, mask) over the slots a reduction looks at (slot 0 dropped without self)."""
        if include_self:
            return self.data, self.mask
        return self.data[:, :, 1:], self.mask[:, :, 1:]

    def _valid(self, include_self: bool) -> Any:
        return self._view(include_self)[1]

    def _masked(self, include_self: bool, fill: Any) -> Any:
        d, m = self._view(include_self)
        m = m.reshape(m.shape + (1,) * (d.ndim - 3))
        return self.xp.where(m, d, fill)

    def _identity(self, kind: str) -> Any:
        return _slots.identity(kind, self.data.dtype)

    def min(self, include_self: bool = True) -> Field:
        """Minimum over the neighbourhood (ScaFi ``minHood`` / ``minHoodPlus``); empty → +inf
        (the dtype's largest value for integers)."""
        return Field(
            _slots.reduce(self.xp, "min", self._masked(include_self, self._identity("min")))
        )

    def max(self, include_self: bool = True) -> Field:
        """Maximum over the neighbourhood; empty → -inf (smallest integer)."""
        return Field(
            _slots.reduce(self.xp, "max", self._masked(include_self, self._identity("max")))
        )

    def sum(self, include_self: bool = True) -> Field:
        """Sum over the neighbourhood (``sumHood``); empty → 0."""
        return Field(_slots.reduce(self.xp, "sum", self._masked(include_self, 0)))

    def count(self, include_self: bool = True) -> Field:
        """Number of valid slots (``foldhood(0)(_+_)(1)``); without self, the neighbour count."""
        return Field(_slots.reduce(self.xp, "sum", self._valid(include_self)))

    def mean(self, include_self: bool = True, default: float = 0.0) -> Field:
        """Mean over the neighbourhood; empty → ``default`` (0 by default)."""
        xp = self.xp
        n = _slots.reduce(xp, "sum", self._valid(include_self))
        n = n.reshape(n.shape + (1,) * (self.data.ndim - 3))
        s = _slots.reduce(xp, "sum", self._masked(include_self, 0))
        return Field(xp.where(n > 0, s / xp.maximum(n, 1), default))

    def any(self, include_self: bool = True) -> Field:
        """True if any valid slot is true (``anyHood``); empty → False."""
        return Field(_slots.reduce(self.xp, "any", self._masked(include_self, False).astype(bool)))

    def all(self, include_self: bool = True) -> Field:
        """True if every valid slot is true (``everyHood``); empty → True."""
        return Field(_slots.reduce(self.xp, "all", self._masked(include_self, True).astype(bool)))

    def _select(
        self, values: Any, include_self: bool, default: Any, largest: bool, with_empty: bool = False
    ) -> Any:
        from .tree import tree_map

        xp = self.xp
        if self.value_shape:
            raise FieldShapeError(
                f"min_select/max_select rank neighbours by a number field, got value shape "
                f"{self.value_shape}; select a component first (e.g. key[0])"
            )
        d, _ = self._view(include_self)
        k, empty = self._index(include_self, largest)

        def pick(v: Any) -> Any:
            if not isinstance(v, NbrField):
                raise NestedNeighbourFieldError(
                    "min_select/max_select choose among neighbour fields: pass nbr(...) values"
                )
            vd = v.data
            if vd.shape[:3] != d.shape[:2] + (self.data.shape[2],):
                vd = xp.broadcast_to(vd, self.data.shape[:3] + vd.shape[3:])
            out = v._take(k)
            e = empty.reshape(empty.shape + (1,) * (out.ndim - 2))
            return Field(xp.where(e, vd[:, :, 0] if default is None else default, out))

        picked = tree_map(pick, values)
        return (picked, Field(empty)) if with_empty else picked

    def _index(self, include_self: bool, largest: bool) -> tuple[Any, Any]:
        """``(slot, empty)`` ``(B, N)`` of the first valid slot with the smallest (largest)
        value, slots counted from 0 (the device itself); 0 where empty."""
        xp = self.xp
        d, m = self._view(include_self)
        ctx = _active.top()
        if xp is not np and ctx is not None and not isinstance(ctx.env.tick, int):
            # the index, computed once: XLA would repeat the K-slot chain in every take
            def index(_: Any, d: Any, m: Any) -> Any:
                return _slots.select(xp, d, m, largest)

            k, empty = computed_once(xp, index, ctx.env.tick, d, m)
        else:
            k, empty = _slots.select(xp, d, m, largest)
        if not include_self and d.shape[2] > 0:  # (with no neighbour slot, k = 0 is empty)
            k = k + 1
        return k, empty

    def min_slot(self, include_self: bool = True) -> tuple[Field, Field]:
        """Where this field is smallest: ``(slot, empty)``, ``(B, N)`` int and bool.

        The slot (0 is the device itself; ties go to the lowest) that :meth:`min_select`
        picks, for reading several fields there with :meth:`at`; ``empty`` where no slot is
        valid (the slot then points at no neighbour: mask what is read there).
        """
        if self.value_shape:
            raise FieldShapeError(
                f"min_slot ranks neighbours by a number field, got value shape "
                f"{self.value_shape}; select a component first (e.g. key[0])"
            )
        k, empty = self._index(include_self, largest=False)
        return Field(k), Field(empty)

    @property
    def in_scope(self) -> bool:
        """Whether the field was built in the alignment scope now current (its mask is then
        its own: see the class docstring); True outside a round."""
        ctx = _active.top()
        return ctx is None or ctx.scope is self._scope

    def min_select(self, values: Value, include_self: bool = True, default: Value = None) -> Value:
        """The value(s) of ``values`` at the slot where this field is smallest.

        ScaFi's ``minHoodSelector``. Ties go to the lowest slot (neighbours are ordered by
        device id). ``values`` is a neighbour field or a tuple/dict of them. For an empty
        neighbourhood, returns ``default`` if given, else the device's own value (slot 0).
        """
        return self._select(values, include_self, default, largest=False)

    def max_select(self, values: Value, include_self: bool = True, default: Value = None) -> Value:
        """Like :meth:`min_select`, at the slot where this field is largest."""
        return self._select(values, include_self, default, largest=True)

    def min_select_with_empty(
        self, values: Value, include_self: bool = True
    ) -> tuple[Value, Field]:
        """:meth:`min_select` and whether the neighbourhood is empty, ``(B, N)`` bool.

        The emptiness comes with the selection (no second pass over the slots): it is
        ``count(include_self) == 0``, which a block that treats "no neighbour" apart would
        otherwise reduce once more over the K slots (:meth:`min_slot` gives the slot instead).
        """
        return self._select(values, include_self, None, largest=False, with_empty=True)

    def fold(
        self,
        init: Field | Array | float | int | bool,
        acc: Callable[[Field, Field], Field | Array | float | int | bool],
        include_self: bool = True,
    ) -> Field:
        """General ``foldhood(init)(acc)``: folds ``acc`` over the valid slots, in slot order.

        Vectorised over devices; loops over the K slots, so prefer the named reductions
        (min, sum, ...) in hot paths.
        """
        xp = self.xp
        m = self.mask
        first = 0 if include_self else 1
        res = (
            init
            if isinstance(init, Field)
            else Field(
                xp.broadcast_to(
                    xp.asarray(init, dtype=xp.result_type(init, self.data.dtype)),
                    self.data.shape[:2] + self.data.shape[3:],
                )
            )
        )
        for k in range(first, self.data.shape[2]):
            nxt = acc(res, Field(self.data[:, :, k]))
            mk = m[:, :, k].reshape(m.shape[:2] + (1,) * (self.data.ndim - 3))
            res = Field(xp.where(mk, _data(nxt), res.data))
        return res

    def __repr__(self) -> str:
        return f"NbrField(shape={tuple(self.data.shape)}, dtype={self.data.dtype})"


class Vec(np.ndarray):
    """The constant vector :func:`vec` returns: a float64 numpy array of shape ``(3,)``.

    It is an ordinary array, except that arithmetic with an array whose shape does not
    broadcast against it (``vec(1, 0) + np.zeros(2)``) raises :class:`FieldShapeError` naming
    the operation and both shapes, as arithmetic between fields does, instead of numpy's
    broadcasting error. Results are plain arrays; with a field, the field's operators run.
    """

    __slots__ = ()


def _vec_op(name: str, symbol: str, reflected: bool) -> Any:
    base = getattr(np.ndarray, name)

    def op(self: Vec, other: Any) -> Any:
        if isinstance(other, Field | NbrField):
            return NotImplemented  # the field's operator aligns the device axes
        try:
            return base(self.view(np.ndarray), other)
        except ValueError:
            _check_broadcast(self, other, symbol, reflected)
            raise

    op.__name__ = name
    return op


def _check_broadcast(v: np.ndarray, other: Any, symbol: str, reflected: bool) -> None:
    """FieldShapeError if ``v`` and ``other`` do not broadcast (else nothing)."""
    shape = tuple(np.shape(other))
    try:
        np.broadcast_shapes(v.shape, shape)
    except ValueError:
        mine, theirs = f"vector constant of shape {v.shape}", f"array of shape {shape}"
        left, right = (theirs, mine) if reflected else (mine, theirs)
        raise FieldShapeError(
            f"`{symbol}`: cannot combine {left} with {right}: value shapes must be equal or "
            "broadcast (a vector's trailing axis is 3: x, y, z). Give the other side 3 "
            "components (vec(x, y) for a point in the plane) or index the vector, e.g. v[:2]."
        ) from None


for _name, _symbol in (
    ("add", "+"),
    ("sub", "-"),
    ("mul", "*"),
    ("truediv", "/"),
    ("floordiv", "//"),
    ("mod", "%"),
    ("pow", "**"),
):
    setattr(Vec, f"__{_name}__", _vec_op(f"__{_name}__", _symbol, False))
    setattr(Vec, f"__r{_name}__", _vec_op(f"__r{_name}__", _symbol, True))
del _name, _symbol


def _data(x: Any) -> Any:
    return x.data if isinstance(x, _FieldOps) else x


def is_field(x: object) -> bool:
    """True for local and neighbour fields."""
    return isinstance(x, _FieldOps)
