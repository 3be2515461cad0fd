"""The round being evaluated, for the code that needs it without being handed it.

Constructs find the :class:`~macroswarm.core.context.Context` of the current round here, and
so do the reductions of :class:`~macroswarm.core.values.NbrField`: a neighbour field reduced
inside a ``branch`` side or an ``align`` body is restricted to the neighbours aligned there,
whatever scope it was built in (they read :func:`top`). One stack per thread.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

from .errors import ContextError

if TYPE_CHECKING:
    from .context import Context

_local = threading.local()


def top() -> Context | None:
    """The context of the round being evaluated, or None outside a round."""
    stack = getattr(_local, "stack", None)
    return stack[-1] if stack else None


def current() -> Context:
    """The context of the round being evaluated (a :class:`ContextError` outside a round)."""
    ctx = top()
    if ctx is None:
        raise ContextError(
            "an aggregate construct (rep, nbr, share, mid, sense, ...) was called outside of a "
            "round. Write the program as a function and run it, e.g. "
            "Network.grid(7, 7).run(program, rounds=50)."
        )
    return ctx


def push(ctx: Context) -> None:
    """Make ``ctx`` the current round (nested rounds stack)."""
    if not hasattr(_local, "stack"):
        _local.stack = []
    _local.stack.append(ctx)


def pop() -> None:
    """End the current round."""
    _local.stack.pop()
