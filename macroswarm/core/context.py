"""The evaluation context of one round: paths, domains, alignment, state and exports.

A program is an ordinary Python function that calls the constructs of
:mod:`macroswarm.core.constructs`; they find the round being evaluated through
:func:`current`. Every construct call gets a *path* — its kind and call order inside the
enclosing ``branch`` / ``align`` scopes — which is the same on every device, in every round and
on every backend, because the program's structure does not depend on data.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from .active import current, pop, push
from .backend import widen
from .errors import ContextError, FieldShapeError, NestedNeighbourFieldError
from .state import Export, Kept, Sent, State
from .tree import flatten
from .types import Array, Namespace, Value
from .values import Field, NbrField


class Inbox(Protocol):
    """What a device has received from its neighbours (slots ``1..K-1``)."""

    def read(self, path: str, leaves: list[Array]) -> tuple[list[Array], Array]:
        """Neighbours' last export at ``path``.

        Args:
            path: the construct's path.
            leaves: this device's current value leaves, each ``(B, N, ...)`` (for shapes).
        Returns:
            ``(values, mask)``: values ``(B, N, K-1, ...)`` per leaf; mask ``(B, N, K-1)``,
            true where the neighbour exported ``path`` (it was in that domain) and is in range.
        """
        ...

    def read_root(self, path: str, leaves: list[Array]) -> tuple[list[Array], Array]:
        """:meth:`read` of a path outside every ``branch`` / ``align``: the same values, and a
        mask within the in-range slots (``nbr_valid[:, :, 1:]``; the context does not restrict
        it again). An inbox may return the same mask array for every root path."""
        ...

    def pickers(self, path: str, leaves: list[Array]) -> list[Callable[[Array], Array] | None]:
        """Per leaf, ``pick(slot (B, N)) -> (B, N, ...)``: the value at one slot (0: the
        device's own) read from what was received, or None where the inbox has no such
        reader (a selection then reads the neighbour field)."""
        ...


class EmptyInbox:
    """Nothing received yet: every neighbour slot is masked out."""

    def __init__(self, xp: Namespace, k: int) -> None:
        self.xp, self.k = xp, k

    def read(self, path: str, leaves: list[Array]) -> tuple[list[Array], Array]:
        xp = self.xp
        vals = [
            xp.broadcast_to(v[:, :, None], v.shape[:2] + (self.k - 1,) + v.shape[2:])
            for v in leaves
        ]
        return vals, xp.zeros(leaves[0].shape[:2] + (self.k - 1,), dtype=bool)

    def read_root(self, path: str, leaves: list[Array]) -> tuple[list[Array], Array]:
        return self.read(path, leaves)

    def pickers(self, path: str, leaves: list[Array]) -> list[Callable[[Array], Array] | None]:
        return [None] * len(leaves)


@dataclass
class RoundEnv:
    """Everything a round reads from the platform.

    Attributes:
        xp: array namespace (numpy or jax.numpy).
        ids: ``(B, N)`` int64 device ids (``mid``).
        seed: ``(B,)`` replica seeds (counter-based randomness).
        tick: round counter (scalar); part of every random draw's key.
        time: ``(B, N)`` current time in seconds (``timestamp``).
        dt: ``(B, N)`` seconds since the device's previous round (``delta_time``).
        sensors: name → ``(B, N, ...)`` arrays (``sense``).
        nbr_vector: ``(B, N, K, 3)`` vector from each device to each neighbour slot, or None.
        nbr_valid: ``(B, N, K)`` true for real neighbours (slot 0, self, always true).
        inbox: the neighbours' exports.
        active: ``(B, N)`` devices that compute at all (failed ones don't).
        nbr_distance: ``(B, N, K)`` norms of ``nbr_vector`` if the platform has them at hand
            (saves recomputing them in every ``nbr_range`` call), else None.
        nbr_at: ``slot (B, N) -> (B, N, 3)``: ``nbr_vector`` at one slot per device, computed
            there alone, bit for bit the same values (what :meth:`NbrField.at` of
            ``nbr_vector()`` reads), or None.
    """

    xp: Namespace
    ids: Array
    seed: Array
    tick: Array | int
    time: Array
    dt: Array
    sensors: dict[str, Array]
    nbr_vector: Array | None
    nbr_valid: Array
    inbox: Inbox
    active: Array | None = None
    nbr_distance: Array | None = None
    nbr_at: Any = None


class _Scope:
    __slots__ = ("prefix", "counter", "domain", "nbr_mask", "sig", "_full")

    def __init__(self, prefix: str, domain: Any, nbr_mask: Any, sig: Any) -> None:
        self.prefix = prefix
        self.counter = 0
        self.domain = domain
        self.nbr_mask = nbr_mask  # (B, N, K-1): neighbours aligned in this scope
        self.sig = sig  # (B, N) uint64 hash of enclosing align keys, or None
        self._full: Any = None


class Context:
    """State of the round being evaluated (one per round; not thread-shared)."""

    def __init__(self, env: RoundEnv, state: State) -> None:
        self.env = env
        self.xp = env.xp
        self.state_in = state
        self.state_out: State = {}
        self.exports: Export = {}
        xp = env.xp
        b, n, k = env.nbr_valid.shape
        self.shape = (b, n)
        self.k = k
        domain = env.active if env.active is not None else xp.ones((b, n), dtype=bool)
        self.scope = self.root = _Scope("", domain, env.nbr_valid[:, :, 1:], None)
        self._root_read: tuple[Any, Any] | None = None  # (an inbox's root mask, its full mask)

    # -- paths and scopes ------------------------------------------------------------------
    def next_path(self, kind: str) -> str:
        s = self.scope
        p = f"{s.prefix}{kind}{s.counter}"
        s.counter += 1
        return p

    def enter(self, prefix: str, domain: Any, nbr_mask: Any, sig: Any) -> _Scope:
        outer = self.scope
        self.scope = _Scope(prefix, domain, nbr_mask, sig)
        return outer

    def leave(self, outer: _Scope) -> None:
        self.scope = outer

    def full_mask(self) -> Array:
        """``(B, N, K)`` mask of the current scope's neighbour slots, self included."""
        s = self.scope
        if s._full is None:
            xp = self.xp
            ones = xp.ones(self.shape + (1,), dtype=bool)
            s._full = xp.concatenate([ones, s.nbr_mask], axis=2)
        return s._full

    # -- values ----------------------------------------------------------------------------
    def lift(self, tree: Value, what: str) -> tuple[list[Field], Any]:
        """Leaves of ``tree`` as local fields of shape ``(B, N, ...)``."""
        leaves, struct = flatten(tree)
        out = []
        for leaf in leaves:
            if isinstance(leaf, NbrField):
                raise NestedNeighbourFieldError(
                    f"{what} got a neighbour field: only local values can be {_VERB[what]}. "
                    "Reduce it first, e.g. nbr(x).min(), .sum(), .mean(), or min_select(...)."
                )
            if isinstance(leaf, Field):
                if tuple(leaf.data.shape[:2]) != self.shape:
                    raise FieldShapeError(
                        f"{what} got a field over devices {tuple(leaf.data.shape[:2])}, but this "
                        f"round runs (B, N) = {self.shape}"
                    )
                out.append(leaf)
            else:
                if callable(leaf):
                    raise ContextError(
                        f"{what} got a function where a value is needed; call it first "
                        "(e.g. pass f() rather than f)"
                    )
                a = widen(self.xp.asarray(leaf))
                out.append(Field(self.xp.broadcast_to(a, self.shape + a.shape)))
        return out, struct

    def neighbour_values(self, path: str, own: list[Field]) -> list[NbrField]:
        """Neighbour fields of the values exported at ``path``; slot 0 holds ``own``."""
        xp = self.xp
        inbox = self.env.inbox
        if self.scope is self.root:
            # outside every branch an inbox may know the domain mask without reading it; its
            # mask lies within the in-range slots (the root's), and is often the same array
            vals, mask = inbox.read_root(path, [f.data for f in own])
            if self._root_read is None or self._root_read[0] is not mask:
                ones = xp.ones(self.shape + (1,), dtype=bool)
                self._root_read = (mask, xp.concatenate([ones, mask], axis=2))
            full = self._root_read[1]
        else:
            vals, mask = inbox.read(path, [f.data for f in own])
            full = xp.concatenate(
                [xp.ones(self.shape + (1,), dtype=bool), mask & self.scope.nbr_mask], axis=2
            )
        picks = inbox.pickers(path, [f.data for f in own])
        return [
            NbrField(
                xp.concatenate([f.data[:, :, None], _cast(v, f.data.dtype)], axis=2),
                full,
                self.scope,
                pick,
            )
            for f, v, pick in zip(own, vals, picks, strict=True)
        ]

    def export(self, path: str, leaves: list[Field]) -> None:
        self.exports[path] = Sent(tuple(f.data for f in leaves), self.scope.domain)

    def restore(self, path: str, init: list[Field]) -> list[Field]:
        """The state stored at ``path`` where it is still valid, else ``init``."""
        xp = self.xp
        st = self.state_in.get(path)
        if st is None:
            return init
        ok = st.alive
        sig = self.scope.sig
        if sig is not None:
            ok = ok & (st.sig == sig)
        out = []
        for f, old in zip(init, st.v, strict=True):
            m = ok.reshape(ok.shape + (1,) * (old.ndim - 2))
            out.append(Field(xp.where(m, old, f.data)))
        return out

    def store(self, path: str, leaves: list[Field]) -> None:
        self.state_out[path] = Kept(
            self.scope.domain, tuple(f.data for f in leaves), self.scope.sig
        )


def _cast(a: Any, dtype: Any) -> Any:
    return a if a.dtype == dtype else a.astype(dtype)


_VERB = {
    "rep": "kept as state",
    "share": "shared",
    "nbr": "sent to neighbours",
    "align": "used as keys",
    "branch": "used as conditions",
    "mux": "chosen",
    "the program's result": "returned by a program",
    "as_field": "made into local fields",
}

__all__ = ["Context", "EmptyInbox", "Inbox", "RoundEnv", "current", "pop", "push"]
