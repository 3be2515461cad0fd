"""One policy for compiled JAX programs: a small least-recently-used cache per owner.

A compiled chunk of a run (or a whole :class:`~macroswarm.sim.Network` run) is keyed by
everything static it depends on: the program object, the schedule kind, shapes and lengths.
Each owner keeps at most ``size`` programs; the least recently used one is dropped first (the
last, shorter chunk of a run must not evict the one the next run starts with).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from contextlib import nullcontext
from typing import Any


class JitCache:
    """At most ``size`` compiled functions, least recently used evicted first.

    Args:
        size: how many compiled functions to keep (>= 1).
    """

    def __init__(self, size: int) -> None:
        if size < 1:
            raise ValueError(f"a jit cache holds at least 1 program, got size={size}")
        self.size = size
        self._fns: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()  # (shared by the batches of a group on two threads)

    def __len__(self) -> int:
        return len(self._fns)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._fns

    def get(
        self,
        key: Hashable,
        build: Callable[[], Callable[..., Any]],
        on_compile: Callable[[], None] | None = None,
    ) -> Callable[..., Any]:
        """The jitted function for ``key``, built with ``jax.jit(build())`` on a miss.

        Args:
            key: a hashable description of everything static.
            build: returns the Python function to jit.
            on_compile: called on a miss (before the first call compiles it).
        """
        with self._lock:
            fn = self._fns.get(key)
            if fn is not None:
                self._fns.move_to_end(key)
                return fn
        import jax

        if on_compile is not None:
            on_compile()
        fn = jax.jit(build())
        with self._lock:
            self._fns[key] = fn
            while len(self._fns) > self.size:
                self._fns.popitem(last=False)
        return fn

    def clear(self) -> None:
        self._fns.clear()


def stage(xp: Any, name: str) -> Any:
    """A context naming the operations traced inside it ``name`` (``jax.named_scope``) on
    JAX, so that a profile of a compiled tick attributes its kernels to the tick's stages
    (``bench/profile_tick.py``); nothing on numpy."""
    if getattr(xp, "__name__", "") == "numpy":
        return nullcontext()
    import jax

    return jax.named_scope(name)
