"""How a run's configuration names what it was given: the program and large arrays."""

from __future__ import annotations

import hashlib
import math
from typing import Any

import numpy as np


def program_name(fn: Any) -> str:
    """``module:qualname`` of a program (``<locals>`` scopes dropped; a partial names its
    function)."""
    import functools

    if isinstance(fn, functools.partial):
        return program_name(fn.func)
    mod = getattr(fn, "__module__", None) or "?"
    qual = getattr(fn, "__qualname__", None) or type(fn).__qualname__
    return f"{mod}:{qual.replace('<locals>.', '')}"


def program_values(fn: Any) -> dict[str, Any]:
    """The plain values a program closes over (numbers, strings, booleans: the parameters a
    scenario bakes into its program), by name."""
    import functools

    out: dict[str, Any] = {}
    if isinstance(fn, functools.partial):
        out.update({f"arg{i}": a for i, a in enumerate(fn.args) if _plain(a)})
        out.update({k: v for k, v in fn.keywords.items() if _plain(v)})
        fn = fn.func
    code = getattr(fn, "__code__", None)
    cells = getattr(fn, "__closure__", None) or ()
    if code is not None:
        for name, cell in zip(code.co_freevars, cells, strict=False):
            try:
                v = cell.cell_contents
            except ValueError:
                continue
            if _plain(v):
                out[name] = v
    return out


def _plain(v: Any) -> bool:
    return isinstance(v, bool | int | float | str) and not (
        isinstance(v, float) and not math.isfinite(v)
    )


def describe_array(a: np.ndarray) -> dict[str, Any]:
    """Shape, dtype and the values (or a SHA-256 digest above 10 000 elements)."""
    d: dict[str, Any] = {"shape": list(a.shape), "dtype": str(a.dtype)}
    if a.size <= 10_000:
        d["values"] = a.tolist()
    else:
        d["sha256"] = hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()
    return d
