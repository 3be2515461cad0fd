"""A structural fingerprint of a program, a metric or a configuration object.

Two cells can share one compiled program only if their programs compute the same thing: the
same code with the same captured values. :func:`fingerprint` walks a function (its code, its
defaults, the values its closure captured, recursively), dataclasses, objects' attributes,
containers and numpy arrays, and hashes what it finds. A scenario's resolved-parameter dict is
special: a program that captured it is fingerprinted only on the keys it actually *read* while
the program ran (a :class:`TrackedParams` records them), so a captured dict whose ``loss`` only
went to the ``Simulation`` does not separate two cells that differ in ``loss``.

Anything the walk cannot see into (an object without attributes, a C extension object) is
fingerprinted by its identity: the cells then run in separate batches — slower, never wrong.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import types
from typing import Any

import numpy as np

MAX_DEPTH = 40


class TrackedParams(dict):
    """A dict of scenario parameters that records the keys read while :attr:`tracking`."""

    def __init__(self, *args: Any, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.tracking = False
        self.read: set[str] = set()

    def __getitem__(self, key: str) -> Any:
        if self.tracking:
            self.read.add(key)
        return super().__getitem__(key)

    def get(self, key: str, default: Any = None) -> Any:
        if self.tracking:
            self.read.add(key)
        return super().get(key, default)

    def __contains__(self, key: object) -> bool:
        if self.tracking and isinstance(key, str):
            self.read.add(key)
        return super().__contains__(key)

    def _all(self) -> None:
        if self.tracking:  # a program that walks the whole dict depends on all of it
            self.read.update(dict.keys(self))

    def __iter__(self) -> Any:
        self._all()
        return super().__iter__()

    def keys(self) -> Any:
        self._all()
        return super().keys()

    def values(self) -> Any:
        self._all()
        return super().values()

    def items(self) -> Any:
        self._all()
        return super().items()

    def copy(self) -> dict:
        self._all()
        return dict(super().items())


def fingerprint(obj: Any) -> str:
    """A hex hash of ``obj``'s structure and captured values (see the module docstring)."""
    h = hashlib.blake2b(digest_size=16)
    _walk(obj, h, {}, 0)
    return h.hexdigest()


def _put(h: Any, *parts: Any) -> None:
    for p in parts:
        h.update(repr(p).encode())
        h.update(b"\x00")


def _walk(obj: Any, h: Any, seen: dict[int, int], depth: int) -> None:
    if depth > MAX_DEPTH:
        _put(h, "deep", id(obj))
        return
    if obj is None or isinstance(obj, bool | int | float | complex | str | bytes):
        _put(h, type(obj).__name__, obj)
        return
    if isinstance(obj, np.generic):
        _put(h, "np", obj.dtype.str, obj.tobytes())
        return
    if isinstance(obj, np.ndarray):
        _put(h, "nd", obj.dtype.str, obj.shape)
        h.update(np.ascontiguousarray(obj).tobytes())
        return
    oid = id(obj)
    if oid in seen:  # a cycle or a shared object: refer to its first visit
        _put(h, "ref", seen[oid])
        return
    seen[oid] = len(seen)
    if isinstance(obj, TrackedParams):
        _put(h, "params")
        for k in sorted(obj.read):
            _put(h, k)
            _walk(dict.get(obj, k), h, seen, depth + 1)
        return
    if isinstance(obj, dict):
        _put(h, "dict", len(obj))
        for k in sorted(obj, key=repr):
            _put(h, k)
            _walk(obj[k], h, seen, depth + 1)
        return
    if isinstance(obj, list | tuple | set | frozenset):
        items = sorted(obj, key=repr) if isinstance(obj, set | frozenset) else obj
        _put(h, type(obj).__name__, len(items))
        for v in items:
            _walk(v, h, seen, depth + 1)
        return
    if isinstance(obj, types.ModuleType):
        _put(h, "module", obj.__name__)
        return
    if isinstance(obj, type):
        _put(h, "type", obj.__module__, obj.__qualname__)
        return
    if isinstance(obj, types.CodeType):
        _put(h, "code", obj.co_qualname, obj.co_code, obj.co_names, obj.co_varnames)
        for c in obj.co_consts:
            _walk(c, h, seen, depth + 1)
        return
    if isinstance(obj, types.FunctionType):
        _put(h, "fn", obj.__module__, obj.__qualname__)
        _walk(obj.__code__, h, seen, depth + 1)
        _walk(obj.__defaults__, h, seen, depth + 1)
        _walk(obj.__kwdefaults__, h, seen, depth + 1)
        for cell in obj.__closure__ or ():
            try:
                v = cell.cell_contents
            except ValueError:  # an empty cell
                v = "<empty>"
            _walk(v, h, seen, depth + 1)
        return
    if isinstance(obj, types.MethodType):
        _put(h, "method")
        _walk(obj.__func__, h, seen, depth + 1)
        _walk(obj.__self__, h, seen, depth + 1)
        return
    if isinstance(obj, types.BuiltinFunctionType | types.BuiltinMethodType):
        _put(h, "builtin", getattr(obj, "__module__", None), obj.__qualname__)
        return
    if dataclasses.is_dataclass(obj):
        _put(h, "dc", type(obj).__module__, type(obj).__qualname__)
        for f in dataclasses.fields(obj):
            _put(h, f.name)
            _walk(getattr(obj, f.name), h, seen, depth + 1)
        return
    if hasattr(obj, "__dict__") or hasattr(type(obj), "__slots__"):
        state = dict(getattr(obj, "__dict__", {}))
        for s in getattr(type(obj), "__slots__", ()):
            if hasattr(obj, s):
                state[s] = getattr(obj, s)
        if state or not callable(obj):
            _put(h, "obj", type(obj).__module__, type(obj).__qualname__)
            _walk(state, h, seen, depth + 1)
            return
    if isinstance(obj, functools.partial):
        _put(h, "partial")
        _walk((obj.func, obj.args, obj.keywords), h, seen, depth + 1)
        return
    _put(h, "opaque", type(obj).__qualname__, id(obj))


__all__ = ["TrackedParams", "fingerprint"]
