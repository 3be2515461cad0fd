"""An independent, per-device interpreter of the field calculus, for equivalence tests.

Everything in the first part of this module is plain Python: one device is evaluated at a
time, values are Python floats / ints / bools / tuples / :class:`Vec`, a neighbour field is a
dict ``device id -> value`` (:class:`NF`), and a device's export is a dict ``path -> value``.

Semantics (field calculus with ``share``, as the language docs, docs/language.md, state them):

* Every construct call gets a *path*: the enclosing scope's path, the construct's kind and its
  call counter inside that scope. ``branch`` puts the side taken in the path (``branch0.T``),
  ``align`` puts the key (``align0[2]``).
* A neighbour is aligned with me at a path only if its last export contains that path.
  ``branch`` / ``align`` export a marker at the scope path, so inside a scope only the
  neighbours that entered the same scope (same side, same key) are neighbours, also for
  ``nbr_range`` / ``nbr_vector``. At top level every device in range is a neighbour.
* ``rep`` / ``share`` state is read from the device's own previous round (its last firing):
  where that round did not evaluate the path, the state restarts from ``init``.
* ``share(init, f)``: ``f`` gets a neighbour field with my own previous value at my slot and
  each aligned neighbour's last shared value; the result is stored and exported.
* ``nbr(e)``: my slot holds the current value, neighbours the value they exported at that path.
* ``timestamp`` is the step index × ``dt`` (1 s); ``delta_time`` the time since the device's
  previous round (``dt`` in its first), as on the engine's ``Network``.
* Reductions visit my slot first (when included), then neighbours by ascending device id; the
  ``min_select`` choice keeps the first strict minimum (ties: me, then the lowest id).
* A reduction (fold, min, count, select, ...) only visits the neighbours aligned in the scope
  where it is *evaluated*: a neighbour field built outside a ``branch`` side or an ``align``
  body and reduced inside it loses the neighbours that took another side (another key). The
  interpreter keeps the device's current scope (the set of aligned neighbour ids) on a stack of
  running devices that every reduction reads.

Execution: :meth:`Interpreter.step` fires a set of devices that all read the exports as they
were before the step (a synchronous round fires everyone; an asynchronous step fires one).

The second part re-implements the general blocks (gradient, G, broadcast, G_along,
broadcast_along, C, S, count_in) in this interpreter's language, and the last part has the
same programs written with macroswarm, for the vectorised engine.
"""

from __future__ import annotations

import heapq
import math
import operator
import random
from collections.abc import Callable, Iterable
from typing import Any

INF = math.inf

# =============================================================================================
# Values
# =============================================================================================


class Vec:
    """A small immutable 3-vector of Python floats."""

    __slots__ = ("c",)

    def __init__(self, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> None:
        self.c = (float(x), float(y), float(z))

    def _zip(self, other: Any, op: Callable[[Any, Any], Any]) -> Vec:
        if isinstance(other, Vec):
            return Vec(*(op(a, b) for a, b in zip(self.c, other.c, strict=True)))
        return Vec(*(op(a, other) for a in self.c))

    def __add__(self, other: Any) -> Vec:
        return self._zip(other, operator.add)

    def __radd__(self, other: Any) -> Vec:
        return Vec(*(other + a for a in self.c))

    def __sub__(self, other: Any) -> Vec:
        return self._zip(other, operator.sub)

    def __mul__(self, other: Any) -> Vec:
        return self._zip(other, operator.mul)

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> Vec:
        return self._zip(other, operator.truediv)

    def __neg__(self) -> Vec:
        return Vec(*(-a for a in self.c))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Vec) and self.c == other.c

    def __hash__(self) -> int:
        return hash(self.c)

    def __getitem__(self, i: int) -> float:
        return self.c[i]

    def __iter__(self):
        return iter(self.c)

    def norm(self) -> float:
        x, y, z = self.c
        return math.sqrt((x * x + y * y) + z * z)

    def __repr__(self) -> str:
        return f"Vec{self.c}"


def _lift(op: Callable[..., Any], *xs: Any) -> Any:
    """Apply ``op`` elementwise to neighbour fields (on the common domain) and plain values."""
    if len(xs) == 2:  # fast paths for binary operators
        a, b = xs
        if isinstance(a, NF):
            av = a.vals
            if isinstance(b, NF):
                bv = b.vals
                return NF(a.me, {j: op(x, bv[j]) for j, x in av.items() if j in bv})
            return NF(a.me, {j: op(x, b) for j, x in av.items()})
        if isinstance(b, NF):
            return NF(b.me, {j: op(a, y) for j, y in b.vals.items()})
        return op(a, b)
    nfs = [x for x in xs if isinstance(x, NF)]
    if not nfs:
        return op(*xs)
    first = nfs[0]
    ids = [j for j in first.vals if all(j in f.vals for f in nfs[1:])]  # slot order kept
    cols = [[x.vals[j] for j in ids] if isinstance(x, NF) else [x] * len(ids) for x in xs]
    return NF(first.me, dict(zip(ids, map(op, *cols), strict=True)))


def _op2(op: Callable[[Any, Any], Any]):
    def fwd(self: NF, other: Any) -> Any:
        return _lift(op, self, other)

    def rev(self: NF, other: Any) -> Any:
        return _lift(op, other, self)

    return fwd, rev


class NF:
    """A neighbour field at device ``me``: ``vals`` maps device id -> value (``me`` included)."""

    __slots__ = ("me", "vals")
    __hash__ = None  # type: ignore[assignment]

    def __init__(self, me: int, vals: dict[int, Any]) -> None:
        # invariant: ``vals`` is in slot order (me first, then neighbours by ascending id)
        assert next(iter(vals)) == me, "a neighbour field starts with the device itself"
        self.me = me
        self.vals = vals

    __add__, __radd__ = _op2(operator.add)
    __sub__, __rsub__ = _op2(operator.sub)
    __mul__, __rmul__ = _op2(operator.mul)
    __truediv__, __rtruediv__ = _op2(operator.truediv)
    __and__, __rand__ = _op2(operator.and_)
    __or__, __ror__ = _op2(operator.or_)
    __lt__ = _op2(operator.lt)[0]
    __le__ = _op2(operator.le)[0]
    __gt__ = _op2(operator.gt)[0]
    __ge__ = _op2(operator.ge)[0]
    __eq__ = _op2(operator.eq)[0]  # type: ignore[assignment]
    __ne__ = _op2(operator.ne)[0]  # type: ignore[assignment]

    def __getitem__(self, i: Any) -> NF:
        """Component ``i`` of every value (tuple element or vector component)."""
        return NF(self.me, {j: v[i] for j, v in self.vals.items()})

    def map(self, fn: Callable[[Any], Any]) -> NF:
        return NF(self.me, {j: fn(v) for j, v in self.vals.items()})

    @property
    def local(self) -> Any:
        return self.vals[self.me]

    def order(self, include_self: bool) -> list[int]:
        """Slot order: me first (if included), then neighbours by ascending id, keeping only
        the neighbours aligned in the scope being evaluated now."""
        ids = list(self.vals)
        if _RUNNING:
            aligned = _RUNNING[-1].scope_set
            ids = [ids[0]] + [j for j in ids[1:] if j in aligned]
        return ids if include_self else ids[1:]

    def __repr__(self) -> str:
        return f"NF(me={self.me}, {self.vals})"


def mux(cond: Any, a: Any, b: Any) -> Any:
    """Choice (both sides are already evaluated by the caller); lifted over neighbour fields."""
    if isinstance(cond, NF) or isinstance(a, NF) or isinstance(b, NF):
        return _lift(lambda c, x, y: x if c else y, cond, a, b)
    return a if cond else b


def foldhood(init: Any, acc: Callable[[Any, Any], Any], nf: NF, include_self: bool = True):
    res = init
    for j in nf.order(include_self):
        res = acc(res, nf.vals[j])
    return res


def min_hood(nf: NF, include_self: bool = True, empty: Any = INF) -> Any:
    return foldhood(empty, lambda a, b: b if b < a else a, nf, include_self)


def max_hood(nf: NF, include_self: bool = True, empty: Any = -INF) -> Any:
    return foldhood(empty, lambda a, b: b if b > a else a, nf, include_self)


def sum_hood(nf: NF, include_self: bool = True) -> Any:
    return foldhood(0, operator.add, nf, include_self)


def count_hood(nf: NF, include_self: bool = True) -> int:
    return len(nf.order(include_self))


def any_hood(nf: NF, include_self: bool = True) -> bool:
    return foldhood(False, lambda a, b: bool(a or b), nf, include_self)


def all_hood(nf: NF, include_self: bool = True) -> bool:
    return foldhood(True, lambda a, b: bool(a and b), nf, include_self)


def mean_hood(nf: NF, include_self: bool = True, default: float = 0.0) -> Any:
    n = count_hood(nf, include_self)
    return sum_hood(nf, include_self) / n if n else default


def argmin_hood(key: NF, include_self: bool = True) -> int | None:
    """The id with the smallest key (first strict minimum in slot order), None if empty."""
    best = None
    for j in key.order(include_self):
        if best is None or key.vals[j] < key.vals[best]:
            best = j
    return best


def min_select(key: NF, values: Any, include_self: bool = True, default: Any = None) -> Any:
    """The value(s) at the slot with the smallest key (ScaFi ``minHoodSelector``).

    ``values`` is a neighbour field or a tuple of them; empty neighbourhood: ``default`` if
    given, else my own value(s).
    """
    j = argmin_hood(key, include_self)
    single = isinstance(values, NF)
    vs = (values,) if single else tuple(values)
    if j is None:
        out = tuple(v.local if default is None else default for v in vs)
    else:
        out = tuple(v.vals[j] for v in vs)
    return out[0] if single else out


# =============================================================================================
# The interpreter
# =============================================================================================


_RUNNING: list[VM] = []  # the device being evaluated (its current scope), innermost last


class VM:
    """The evaluation of one round of one device."""

    def __init__(self, interp: Interpreter, me: int) -> None:
        self.interp = interp
        self.me = me
        self.prev = interp.state[me]  # path -> value of my previous round
        self.state_out: dict[str, Any] = {}
        self.export: dict[str, Any] = {}
        self.prefix = ""
        self.counter = 0
        self.scope_nbrs: list[int] = list(interp.nbrs[me])  # aligned in the current scope
        self.scope_set: set[int] = set(self.scope_nbrs)

    # -- paths and alignment --------------------------------------------------------------
    def _path(self, kind: str) -> str:
        p = f"{self.prefix}{kind}{self.counter}"
        self.counter += 1
        return p

    def _aligned(self, path: str) -> list[int]:
        ex = self.interp.exports
        return [j for j in self.scope_nbrs if ex[j] is not None and path in ex[j]]

    def _neighbour_field(self, path: str, own: Any) -> NF:
        vals = {self.me: own}
        for j in self._aligned(path):
            vals[j] = self.interp.exports[j][path]
        return NF(self.me, vals)

    def _scope(self, path: str, fn: Callable[[], Any]) -> Any:
        self.export[path] = True  # marker: I entered this scope
        saved = (self.prefix, self.counter, self.scope_nbrs, self.scope_set)
        self.scope_nbrs = self._aligned(path)
        self.scope_set = set(self.scope_nbrs)
        self.prefix, self.counter = path + "/", 0
        try:
            return fn()
        finally:
            self.prefix, self.counter, self.scope_nbrs, self.scope_set = saved

    # -- constructs ---------------------------------------------------------------------------
    def mid(self) -> int:
        return self.me

    def sense(self, name: str) -> Any:
        return self.interp.sensors[name][self.me]

    def timestamp(self) -> float:
        """The time of this step, s (step index × dt, as the engine's Network)."""
        return self.interp.clock * self.interp.dt

    def delta_time(self) -> float:
        """Seconds since this device's previous round (dt in its first round)."""
        last = self.interp.last_time[self.me]
        return self.interp.dt if last is None else self.timestamp() - last

    def rep(self, init: Any, f: Callable[[Any], Any]) -> Any:
        path = self._path("rep")
        new = f(self.prev.get(path, init))
        self.state_out[path] = new
        return new

    def share(self, init: Any, f: Callable[[NF], Any]) -> Any:
        path = self._path("share")
        own = self.prev.get(path, init)
        new = f(self._neighbour_field(path, own))
        self.state_out[path] = new
        self.export[path] = new
        return new

    def nbr(self, e: Any) -> NF:
        path = self._path("nbr")
        self.export[path] = e
        return self._neighbour_field(path, e)

    def nbr_vector(self) -> NF:
        vecs = self.interp.vectors[self.me]
        vals = {self.me: Vec()}
        for j in self.scope_nbrs:
            vals[j] = vecs[j]
        return NF(self.me, vals)

    def nbr_range(self) -> NF:
        dist = self.interp.ranges[self.me]
        vals = {self.me: 0.0}
        for j in self.scope_nbrs:
            vals[j] = dist[j]
        return NF(self.me, vals)

    def branch(self, cond: Any, then: Callable[[], Any], otherwise: Callable[[], Any]) -> Any:
        path = self._path("branch")
        side = ".T" if cond else ".F"
        return self._scope(path + side, then if cond else otherwise)

    def align(self, key: Any, f: Callable[[Any], Any]) -> Any:
        path = self._path("align")
        return self._scope(f"{path}[{key!r}]", lambda: f(key))


class Interpreter:
    """A network of devices at fixed positions running ``program(vm)`` one device at a time.

    Args:
        positions: N points (2-D or 3-D tuples/lists of floats).
        radius: unit-disk communication range (``|p_i - p_j| <= radius``).
        program: a function of a :class:`VM` returning the device's output.
        sensors: name -> list of N per-device values.
    """

    def __init__(
        self,
        positions: Iterable[Iterable[float]],
        radius: float,
        program: Callable[[VM], Any] | None = None,
        sensors: dict[str, list[Any]] | None = None,
    ) -> None:
        pts = []
        for p in positions:
            c = [float(x) for x in p]
            pts.append(Vec(*(c + [0.0] * (3 - len(c)))))
        self.pos = pts
        self.n = len(pts)
        r2 = float(radius) * float(radius)
        self.nbrs: list[list[int]] = []
        for i in range(self.n):
            row = []
            for j in range(self.n):
                if j != i:
                    dx, dy, dz = (self.pos[j] - self.pos[i]).c
                    if (dx * dx + dy * dy) + dz * dz <= r2:
                        row.append(j)
            self.nbrs.append(row)
        # vector / distance from each device to each neighbour (neighbour minus me)
        self.vectors = [
            {j: self.pos[j] - self.pos[i] for j in row} for i, row in enumerate(self.nbrs)
        ]
        self.ranges = [{j: v.norm() for j, v in vs.items()} for vs in self.vectors]
        self.program = program
        self.sensors = sensors or {}
        self.state: list[dict[str, Any]] = [{} for _ in range(self.n)]
        self.exports: list[dict[str, Any] | None] = [None] * self.n  # None: never fired
        self.outputs: list[Any] = [None] * self.n
        self.clock = 0  # steps run so far (the engine's tick)
        self.dt = 1.0  # seconds per step
        self.last_time: list[float | None] = [None] * self.n  # time of each device's last round

    def evaluate(self, i: int) -> tuple[Any, dict[str, Any], dict[str, Any]]:
        """One round of device ``i`` against the current exports (nothing committed)."""
        vm = VM(self, i)
        _RUNNING.append(vm)
        try:
            out = self.program(vm)
        finally:
            _RUNNING.pop()
        return out, vm.state_out, vm.export

    def step(self, firing: Iterable[int]) -> list[Any]:
        """Fire ``firing`` devices; they all read the exports as they were before the step."""
        results = {i: self.evaluate(i) for i in firing}
        for i, (out, st, ex) in results.items():
            self.outputs[i], self.state[i], self.exports[i] = out, st, ex
            self.last_time[i] = self.clock * self.dt
        self.clock += 1
        return list(self.outputs)

    def run_sync(self, rounds: int) -> list[list[Any]]:
        """Synchronous rounds; returns every round's outputs."""
        return [self.step(range(self.n)) for _ in range(rounds)]

    def run_schedule(self, schedule: Iterable[Iterable[int]]) -> list[list[Any]]:
        """One step per entry of ``schedule`` (the devices that fire in it)."""
        return [self.step(f) for f in schedule]


# =============================================================================================
# Blocks in the interpreter's language
# =============================================================================================

Metric = Callable[[VM], NF]


def _m(vm: VM, metric: Metric | None) -> NF:
    return vm.nbr_range() if metric is None else metric(vm)


def hops(vm: VM) -> NF:
    """Hop-count metric: 1 at every slot (the self slot is never used by the blocks)."""
    return vm.nbr_range().map(lambda _: 1.0)


def gradient(vm: VM, source: bool, metric: Metric | None = None) -> float:
    m = _m(vm, metric)
    return vm.share(INF, lambda d: mux(source, 0.0, min_hood(d + m, include_self=False)))


def G(vm: VM, source: bool, value: Any, acc: Callable[[NF], NF], metric: Metric | None = None):
    m = _m(vm, metric)

    def step(dv: NF) -> Any:
        d, v = dv[0], dv[1]
        key = d + m
        got = acc(v)
        j = argmin_hood(key, include_self=False)
        # no neighbour, or none reached: (inf, value)
        reached = j is not None and key.vals[j] < INF
        other = (key.vals[j], got.vals[j]) if reached else (INF, value)
        return mux(source, (0.0, value), other)

    return vm.share((INF, value), step)[1]


def broadcast(vm: VM, source: bool, value: Any, metric: Metric | None = None) -> Any:
    return G(vm, source, value, lambda v: v, metric)


def G_along(vm: VM, potential: float, value: Any, acc: Callable[[NF], NF], metric=None) -> Any:
    m = _m(vm, metric)
    pot = vm.nbr(potential)

    def step(v: NF) -> Any:
        key = pot + m
        got = min_select(key, acc(v), include_self=False)
        empty = count_hood(key, include_self=False) == 0
        return mux(potential == 0, value, mux(empty, value, got))

    return vm.share(value, step)


def broadcast_along(vm: VM, potential: float, value: Any, metric: Metric | None = None) -> Any:
    return G_along(vm, potential, value, lambda v: v, metric)


def find_parent(vm: VM, potential: float) -> int:
    pot = vm.nbr(potential)
    ids = vm.nbr(vm.mid())
    best, pid = min_select(pot, (pot, ids), include_self=False)
    return mux(best < potential, pid, -1)


_C_REDUCERS: dict[str, tuple[Callable[[Any, NF], Any], Any]] = {
    "sum": (lambda loc, nf: loc + sum_hood(nf, include_self=False), 0),
    "min": (lambda loc, nf: min(loc, min_hood(nf, include_self=False)), INF),
    "max": (lambda loc, nf: max(loc, max_hood(nf, include_self=False)), -INF),
    "or": (lambda loc, nf: bool(loc or any_hood(nf, include_self=False)), False),
    "and": (lambda loc, nf: bool(loc and all_hood(nf, include_self=False)), True),
}


def C(vm: VM, potential: float, acc: str, local: Any, null: Any = None) -> Any:
    """Collect-cast: share(local) of acc(local, children's shared values)."""
    fn, default_null = _C_REDUCERS[acc]
    null = default_null if null is None else null
    parent = find_parent(vm, potential)

    def step(v: NF) -> Any:
        mine = vm.nbr(parent) == vm.mid()
        return fn(local, mux(mine, v, null))

    return vm.share(local, step)


def S(vm: VM, grain: float, uid: float, metric: Metric | None = None) -> bool:
    """Sparse choice, as macroswarm.lib.election.S (uid passed in, no randomness)."""
    my_id = float(vm.mid())
    half = 0.5 * grain

    def compete(lead: tuple[float, float]) -> tuple[float, float]:
        lu, lid = lead
        is_lead = lu == uid and lid == my_id
        d = G(vm, is_lead, mux(is_lead, 0.0, INF), lambda v: v + _m(vm, metric), metric)
        nd = vm.nbr(d) + _m(vm, metric)
        far_n = nd >= half
        cand_u = mux(far_n, INF, vm.nbr(lu))
        cand_id = mux(far_n, vm.nbr(my_id), vm.nbr(lid))
        pairs = _lift(lambda a, b: (a, b), cand_u, cand_id)
        best_u, best_id = min_hood(pairs, include_self=True, empty=(INF, INF))
        if d > grain:
            return (uid, my_id)
        if d >= half:
            return (INF, my_id)
        return (best_u, best_id)

    lu, lid = vm.rep((uid, my_id), compete)
    return lu == uid and lid == my_id


def count_in(vm: VM, source: bool) -> float:
    potential = gradient(vm, source)
    return broadcast_along(vm, potential, C(vm, potential, "sum", 1.0))


def summarize(vm: VM, sink: bool, acc: str, local: Any) -> Any:
    """C toward the sink on the hop gradient, broadcast back along it (lib.summarize)."""
    potential = gradient(vm, sink, metric=hops)
    return broadcast_along(vm, potential, C(vm, potential, acc, local), metric=hops)


def average(vm: VM, sink: bool, value: float) -> float:
    potential = gradient(vm, sink, metric=hops)
    total = broadcast_along(vm, potential, C(vm, potential, "sum", value), metric=hops)
    count = broadcast_along(vm, potential, C(vm, potential, "sum", 1.0), metric=hops)
    return total / count


def channel(vm: VM, source: bool, target: bool, width: float) -> bool:
    ds, dt = gradient(vm, source), gradient(vm, target)
    between = broadcast(vm, source, gradient(vm, target))
    return ds + dt <= between + width and between < INF


def p_blocks(vm: VM) -> tuple:
    """Summaries, channel, state utilities and neighbourhood helpers (lib.summary, lib.channel,
    lib.state, lib.hood) in plain Python."""
    src, src2, val, flag = vm.sense("src"), vm.sense("src2"), vm.sense("val"), vm.sense("flag")
    t = vm.rep(0, lambda n: n + 1)
    cond = (t + vm.mid()) % 3 == 0
    prev = vm.rep((False, False), lambda s: (cond, s[0]))[1]
    late = vm.rep((-1.0, -1.0), lambda s: (val * t, s[0]))[1]
    first = vm.rep(val + t, lambda kept: kept)
    stable = vm.rep(
        ((t + vm.mid()) // 4, -1),
        lambda s: ((t + vm.mid()) // 4, s[1] + 1 if s[0] == (t + vm.mid()) // 4 else 0),
    )[1]
    nf = vm.nbr(flag)
    return (
        summarize(vm, src, "sum", 1.0),
        summarize(vm, src, "max", val),
        average(vm, src, val),
        channel(vm, src, src2, 0.5),
        cond and not prev,
        prev and not cond,
        late,
        first,
        stable,
        any_hood(nf, include_self=False),
        all_hood(nf, include_self=False),
        any_hood(nf),
    )


# =============================================================================================
# Programs in the interpreter's language (sensors: src, src2, val, flag, left, uid)
# =============================================================================================


def p_spreading(vm: VM) -> tuple:
    src, val = vm.sense("src"), vm.sense("val")
    d = gradient(vm, src)
    dh = gradient(vm, src, metric=hops)
    gv = G(vm, src, Vec(), lambda v: v + vm.nbr_vector())
    gn = G(vm, src, val, lambda v: v * 0.5 + vm.nbr_range())
    b = broadcast(vm, src, val)
    ba = broadcast_along(vm, d, val)
    ga = G_along(vm, d, val, lambda v: v + 1.0)
    return (d, dh, gv, gn, b, ba, ga)


def p_collect(vm: VM) -> tuple:
    src, val, flag = vm.sense("src"), vm.sense("val"), vm.sense("flag")
    d = gradient(vm, src)
    return (
        C(vm, d, "sum", 1.0),
        C(vm, d, "max", float(vm.mid())),
        C(vm, d, "min", val),
        C(vm, d, "or", flag),
        C(vm, d, "and", flag),
        count_in(vm, src),
    )


def make_p_election(grain: float) -> Callable[[VM], bool]:
    def p_election(vm: VM) -> bool:
        return S(vm, grain, vm.sense("uid"))

    return p_election


def p_branch(vm: VM) -> tuple:
    src, src2, left = vm.sense("src"), vm.sense("src2"), vm.sense("left")
    static = vm.branch(left, lambda: gradient(vm, src), lambda: gradient(vm, src2))
    t = vm.rep(0, lambda n: n + 1)
    cond = left ^ ((t + vm.mid()) % 4 == 0)
    dyn = vm.branch(
        cond,
        lambda: (gradient(vm, src), vm.rep(0, lambda k: k + 1)),
        lambda: (broadcast(vm, src2, vm.sense("val")), vm.rep(0, lambda k: k + 2)),
    )
    return (static, t, dyn[0], dyn[1])


def p_align(vm: VM) -> tuple:
    src, val, left = vm.sense("src"), vm.sense("val"), vm.sense("left")
    a = vm.align(vm.mid() % 3, lambda k: gradient(vm, src))
    t = vm.rep(0, lambda n: n + 1)
    b = vm.align(
        (vm.mid() + t // 3) % 3,
        lambda k: (gradient(vm, src or (vm.mid() % 3 == k)), vm.rep(0, lambda n: n + 1)),
    )

    def inner(k: int) -> float:
        d = gradient(vm, src)
        return vm.branch(left, lambda: C(vm, d, "sum", 1.0), lambda: broadcast(vm, src, val + k))

    c = vm.align(vm.mid() % 2, inner)
    # nested aligns, both keys changing over time: the inner state restarts on every change
    e = vm.align(
        (vm.mid() + t // 3) % 2,
        lambda k1: vm.align(
            (t // 2 + vm.mid()) % 2,
            lambda k2: vm.rep(0, lambda n: n + 1) * 10 + count_hood(vm.nbr(k1 + k2)) + k2,
        ),
    )
    return (a, b[0], b[1], c, e)


def p_nested(vm: VM) -> tuple:
    val = vm.sense("val")

    def outer(st: tuple) -> tuple:
        x, n = st
        s = vm.share(
            0.0,
            lambda v: (
                mean_hood(v + vm.nbr_range()) * 0.5 + x * 0.25 + vm.rep(1.0, lambda y: y * 0.5)
            ),
        )
        q = vm.share(n, lambda w: max_hood(w) + 1)
        return (s + x * 0.5, q)

    r = vm.rep((0.0, 0), outer)
    f = foldhood(0.0, lambda a, b: a * 0.5 + b, vm.nbr(r[0]) * vm.nbr_range())
    fp = foldhood(1.0, lambda a, b: a * 0.25 - b, vm.nbr(val), include_self=False)
    mn = mean_hood(vm.nbr(val), include_self=False, default=-1.0)
    cnt = count_hood(vm.nbr(vm.mid()), include_self=False)
    return (r[0], r[1], f, fp, mn, cnt)


def p_capture(vm: VM) -> tuple:
    """Neighbour fields built outside a branch side / an align body, reduced inside it."""
    src, val, left = vm.sense("src"), vm.sense("val"), vm.sense("left")
    outer = vm.nbr(val)
    rng = vm.nbr_range()
    vv = vm.nbr_vector()
    t = vm.rep(0, lambda n: n + 1)
    cond = left ^ ((t + vm.mid()) % 5 == 0)
    a = vm.branch(
        cond,
        lambda: (
            count_hood(outer, False),
            min_hood(outer + rng, False),
            gradient(vm, src, lambda _vm: rng),
        ),
        lambda: (sum_hood(outer, False), max_hood(rng, False), gradient(vm, src)),
    )
    b = vm.align(
        vm.mid() % 3,
        lambda k: (
            min_select(rng, outer, include_self=False, default=-1.0),
            foldhood(0.0, lambda x, y: x * 0.5 + y, outer * rng),
            foldhood(Vec(), operator.add, vv, include_self=False),
            mean_hood(vv[0], include_self=False, default=-2.0),
        ),
    )

    def shared(v: NF) -> float:
        inner = vm.align((vm.mid() + t // 4) % 2, lambda k: count_hood(v, False) + sum_hood(v))
        return inner * 0.125 + val

    s = vm.share(0.0, shared)
    nested = vm.branch(
        left,
        lambda: vm.align(vm.mid() % 2, lambda k: count_hood(outer, False) * 10 + k),
        lambda: count_hood(outer, False),
    )
    return (*a, *b, s, nested)


INTERP_PROGRAMS: dict[str, Callable[..., Any]] = {
    "spreading": p_spreading,
    "collect": p_collect,
    "branch": p_branch,
    "align": p_align,
    "nested": p_nested,
    "capture": p_capture,
    "blocks": p_blocks,
}


# =============================================================================================
# The same programs with macroswarm (the vectorised engine)
# =============================================================================================

import numpy as np  # noqa: E402  (only the engine side and the harness use numpy)

import macroswarm.core as mc  # noqa: E402
from macroswarm import lib  # noqa: E402
from macroswarm.core.tree import flatten as mc_flatten  # noqa: E402
from macroswarm.sim import Network  # noqa: E402


def e_hops():
    return mc.nbr_range().map(lambda r: r * 0.0 + 1.0)


def e_spreading():
    src, val = mc.sense("src"), mc.sense("val")
    d = lib.gradient(src)
    dh = lib.gradient(src, metric=e_hops)
    gv = lib.G(src, mc.vec(0.0, 0.0, 0.0), lambda v: v + mc.nbr_vector())
    gn = lib.G(src, val, lambda v: v * 0.5 + mc.nbr_range())
    b = lib.broadcast(src, val)
    ba = lib.broadcast_along(d, val)
    ga = lib.G_along(d, val, lambda v: v + 1.0)
    return (d, dh, gv, gn, b, ba, ga)


def e_collect():
    src, val, flag = mc.sense("src"), mc.sense("val"), mc.sense("flag")
    d = lib.gradient(src)
    return (
        lib.C(d, "sum", 1.0),
        lib.C(d, "max", mc.mid().astype(np.float64)),
        lib.C(d, "min", val),
        lib.C(d, "or", flag),
        lib.C(d, "and", flag),
        lib.count_in(src),
    )


def make_e_election(grain: float):
    def e_election():
        return lib.S(grain, uid=mc.sense("uid"))

    return e_election


def e_branch():
    src, src2, left = mc.sense("src"), mc.sense("src2"), mc.sense("left")
    static = mc.branch(left, lambda: lib.gradient(src), lambda: lib.gradient(src2))
    t = mc.rep(0, lambda n: n + 1)
    cond = left ^ ((t + mc.mid()) % 4 == 0)
    dyn = mc.branch(
        cond,
        lambda: (lib.gradient(src), mc.rep(0, lambda k: k + 1)),
        lambda: (lib.broadcast(src2, mc.sense("val")), mc.rep(0, lambda k: k + 2)),
    )
    return (static, t, dyn[0], dyn[1])


def e_align():
    src, val, left = mc.sense("src"), mc.sense("val"), mc.sense("left")
    a = mc.align(mc.mid() % 3, lambda k: lib.gradient(src))
    t = mc.rep(0, lambda n: n + 1)
    b = mc.align(
        (mc.mid() + t // 3) % 3,
        lambda k: (lib.gradient(src | (mc.mid() % 3 == k)), mc.rep(0, lambda n: n + 1)),
    )

    def inner(k):
        d = lib.gradient(src)
        return mc.branch(left, lambda: lib.C(d, "sum", 1.0), lambda: lib.broadcast(src, val + k))

    c = mc.align(mc.mid() % 2, inner)
    e = mc.align(
        (mc.mid() + t // 3) % 2,
        lambda k1: mc.align(
            (t // 2 + mc.mid()) % 2,
            lambda k2: mc.rep(0, lambda n: n + 1) * 10 + mc.nbr(k1 + k2).count() + k2,
        ),
    )
    return (a, b[0], b[1], c, e)


def e_nested():
    val = mc.sense("val")

    def outer(st):
        x, n = st
        s = mc.share(
            0.0,
            lambda v: (v + mc.nbr_range()).mean() * 0.5 + x * 0.25 + mc.rep(1.0, lambda y: y * 0.5),
        )
        q = mc.share(n, lambda w: w.max() + 1)
        return (s + x * 0.5, q)

    r = mc.rep((0.0, 0), outer)
    f = mc.foldhood(0.0, lambda a, b: a * 0.5 + b, mc.nbr(r[0]) * mc.nbr_range())
    fp = mc.foldhood_plus(1.0, lambda a, b: a * 0.25 - b, mc.nbr(val))
    mn = mc.nbr(val).mean(include_self=False, default=-1.0)
    cnt = mc.nbr(mc.mid()).count(include_self=False)
    return (r[0], r[1], f, fp, mn, cnt)


def e_capture():
    src, val, left = mc.sense("src"), mc.sense("val"), mc.sense("left")
    outer = mc.nbr(val)
    rng = mc.nbr_range()
    vv = mc.nbr_vector()
    t = mc.rep(0, lambda n: n + 1)
    cond = left ^ ((t + mc.mid()) % 5 == 0)
    a = mc.branch(
        cond,
        lambda: (
            outer.count(include_self=False).astype(np.float64),
            (outer + rng).min(include_self=False),
            lib.gradient(src, lambda: rng),
        ),
        lambda: (
            outer.sum(include_self=False),
            rng.max(include_self=False),
            lib.gradient(src),
        ),
    )
    b = mc.align(
        mc.mid() % 3,
        lambda k: (
            rng.min_select(outer, include_self=False, default=-1.0),
            mc.foldhood(0.0, lambda x, y: x * 0.5 + y, outer * rng),
            vv.sum(include_self=False),
            vv.x.mean(include_self=False, default=-2.0),
        ),
    )

    def shared(v):
        inner = mc.align((mc.mid() + t // 4) % 2, lambda k: v.count(include_self=False) + v.sum())
        return inner * 0.125 + val

    s = mc.share(0.0, shared)
    nested = mc.branch(
        left,
        lambda: mc.align(mc.mid() % 2, lambda k: outer.count(include_self=False) * 10 + k),
        lambda: outer.count(include_self=False),
    )
    return (*a, *b, s, nested)


def e_blocks():
    from macroswarm.lib import (
        any_hood,
        average,
        channel,
        delay,
        every_hood,
        goes_down,
        goes_up,
        once,
        round_counter,
        stable_for,
        summarize,
    )

    src, src2, val, flag = mc.sense("src"), mc.sense("src2"), mc.sense("val"), mc.sense("flag")
    t = round_counter()
    cond = (t + mc.mid()) % 3 == 0
    return (
        summarize(src, "sum", 1.0),
        summarize(src, "max", val),
        average(src, val),
        channel(src, src2, 0.5),
        goes_up(cond),
        goes_down(cond),
        delay(val * t, -1.0),
        once(val + t),
        stable_for((t + mc.mid()) // 4),
        any_hood(flag),
        every_hood(flag),
        any_hood(flag, include_self=True),
    )


ENGINE_PROGRAMS: dict[str, Callable[..., Any]] = {
    "spreading": e_spreading,
    "collect": e_collect,
    "branch": e_branch,
    "align": e_align,
    "nested": e_nested,
    "capture": e_capture,
    "blocks": e_blocks,
}


# =============================================================================================
# Harness: run both sides on the same graphs and firing sequences, compare
# =============================================================================================


def flat_value(v: Any) -> list[float]:
    """An interpreter output as a flat list of floats (tuples concatenated, vectors by x,y,z)."""
    if isinstance(v, tuple | list):
        return [x for e in v for x in flat_value(e)]
    if isinstance(v, Vec):
        return list(v.c)
    return [float(v)]


def flat_engine(tree: Any, lead: int) -> np.ndarray:
    """Engine outputs (a tuple tree of arrays with ``lead`` leading axes) as ``(..., L)``."""
    leaves, _ = mc_flatten(tree)
    cols = []
    for a in leaves:
        a = np.asarray(a, dtype=np.float64)
        cols.append(a.reshape(a.shape[:lead] + (-1,)))
    return np.concatenate(cols, axis=-1)


def interp_history(hist: list[list[Any]], width: int) -> np.ndarray:
    """``(R, N, L)`` from an interpreter history; never-fired devices read 0 (as the engine)."""
    out = np.zeros((len(hist), len(hist[0]) if hist else 0, width))
    for r, row in enumerate(hist):
        for i, v in enumerate(row):
            if v is not None:
                out[r, i] = flat_value(v)
    return out


def assert_close(got: np.ndarray, want: np.ndarray, label: str, tol: float = 1e-9) -> None:
    """Equal within ``tol`` (relative for large values); infinities must match exactly."""
    assert got.shape == want.shape, f"{label}: shapes {got.shape} vs {want.shape}"
    with np.errstate(invalid="ignore"):
        both_inf = np.isinf(got) & np.isinf(want) & (np.sign(got) == np.sign(want))
        err = np.abs(got - want)
        scale = np.maximum(1.0, np.maximum(np.abs(got), np.abs(want)))
        bad = ~both_inf & ~(err <= tol * scale)
    if bad.any():
        where = tuple(int(x[0]) for x in np.nonzero(bad))
        raise AssertionError(
            f"{label}: {int(bad.sum())} mismatches; first at index {where}: "
            f"engine {got[where]!r} vs interpreter {want[where]!r}"
        )


def engine_run(
    program: Callable[[], Any],
    positions: np.ndarray,
    radii: np.ndarray,
    sensors: dict[str, np.ndarray],
    rounds: int,
    schedule: Any = "sync",
    backend: str = "numpy",
    history: bool = True,
    state: Any = None,
    fire_probability: float = 0.5,
):
    """One engine run over B replicas (``positions`` ``(B, N, 2|3)``, ``radii`` ``(B,)``)."""
    net = make_network(positions, radii)
    return net.run(
        program,
        rounds,
        sensors=sensors,
        schedule=schedule,
        backend=backend,
        history=history,
        state=state,
        fire_probability=fire_probability,
    )


def pad3(positions: Any) -> np.ndarray:
    """``(..., 2)`` or ``(..., 3)`` positions as ``(..., 3)`` (z = 0)."""
    p = np.asarray(positions, dtype=float)
    if p.shape[-1] == 2:
        p = np.concatenate([p, np.zeros(p.shape[:-1] + (1,))], axis=-1)
    return p


def make_network(positions: Any, radii: Any) -> Network:
    """A macroswarm Network over B replicas: positions ``(B, N, 2|3)``, radii ``(B,)``."""
    return Network(pad3(positions), np.asarray(radii, dtype=float))


def schedule_mask(firings: list[list[list[int]]], n: int) -> np.ndarray:
    """``firings[b][r]`` (devices firing at step r in replica b) as a ``(R, B, N)`` mask."""
    b = len(firings)
    r = len(firings[0])
    m = np.zeros((r, b, n), dtype=bool)
    for bi, steps in enumerate(firings):
        assert len(steps) == r
        for ri, fire in enumerate(steps):
            m[ri, bi, list(fire)] = True
    return m


def compare(
    name: str,
    interp_program: Callable[[VM], Any],
    engine_program: Callable[[], Any],
    positions: np.ndarray,
    radii: np.ndarray,
    sensors: dict[str, np.ndarray],
    rounds: int,
    firings: list[list[list[int]]] | None = None,
    backend: str = "numpy",
) -> None:
    """Run both sides over every replica and compare every step's outputs.

    ``firings`` None: synchronous (engine ``schedule="sync"``); else one firing list per replica.
    """
    positions = np.asarray(positions, dtype=float)
    b, n = positions.shape[:2]
    schedule = "sync" if firings is None else schedule_mask(firings, n)
    res = engine_run(engine_program, positions, radii, sensors, rounds, schedule, backend)
    got = flat_engine(res.history, 3)  # (R, B, N, L)
    for bi in range(b):
        interp = Interpreter(
            positions[bi].tolist(),
            float(radii[bi]),
            interp_program,
            {k: np.asarray(v)[bi].tolist() for k, v in sensors.items()},
        )
        hist = interp.run_sync(rounds) if firings is None else interp.run_schedule(firings[bi])
        want = interp_history(hist, got.shape[-1])
        kind = "sync" if firings is None else "scheduled"
        assert_close(got[:, bi], want, f"{name} ({kind}, {backend}, replica {bi})")


def random_sensors(rng: np.random.Generator, b: int, n: int) -> dict[str, np.ndarray]:
    """The sensors the programs above read, one value per replica and device."""
    return {
        "src": rng.random((b, n)) < 0.15,
        "src2": rng.random((b, n)) < 0.2,
        "val": rng.uniform(-5.0, 5.0, (b, n)),
        "flag": rng.random((b, n)) < 0.7,
        "left": rng.random((b, n)) < 0.5,
        "uid": rng.random((b, n)),
    }


def random_positions(
    rng: np.random.Generator, b: int, n: int, box: float = 10.0, lattice: bool = False
) -> np.ndarray:
    """``(B, N, 2)`` uniform positions, or on a coarse lattice (ties, coincident devices)."""
    if lattice:
        return rng.integers(0, 6, (b, n, 2)).astype(float) * (box / 5.0)
    return rng.uniform(0.0, box, (b, n, 2))


def firing_sequences(
    seed: int, b: int, n: int, steps: int, kinds: list[str]
) -> list[list[list[int]]]:
    """Per replica, the devices firing at each step: ``"one"`` (one device chosen at random
    per step) or ``"subset"`` (each device with probability 0.4)."""
    rnd = random.Random(seed)
    out = []
    for bi in range(b):
        kind = kinds[bi % len(kinds)]
        if kind == "one":
            out.append([[rnd.randrange(n)] for _ in range(steps)])
        else:
            out.append([[i for i in range(n) if rnd.random() < 0.4] for _ in range(steps)])
    return out


# =============================================================================================
# Graph utilities (plain Python, on the interpreter's unit-disk graph)
# =============================================================================================


def dijkstra(interp: Interpreter, sources: Iterable[int]) -> list[float]:
    """Shortest-path distances (edge weight: Euclidean distance) from the nearest source."""
    dist = [INF] * interp.n
    heap = []
    for s in sources:
        dist[s] = 0.0
        heap.append((0.0, s))
    heapq.heapify(heap)
    done = [False] * interp.n
    while heap:
        d, u = heapq.heappop(heap)
        if done[u]:
            continue
        done[u] = True
        for v, w in interp.ranges[u].items():
            nd = d + w
            if nd < dist[v]:
                dist[v] = nd
                heapq.heappush(heap, (nd, v))
    return dist


def hop_distances(interp: Interpreter, sources: Iterable[int]) -> list[float]:
    """Breadth-first hop counts from the nearest source (inf where unreachable)."""
    dist = [INF] * interp.n
    frontier = list(sources)
    for s in frontier:
        dist[s] = 0.0
    while frontier:
        nxt = []
        for u in frontier:
            for v in interp.nbrs[u]:
                if dist[v] == INF:
                    dist[v] = dist[u] + 1.0
                    nxt.append(v)
        frontier = nxt
    return dist


def components(interp: Interpreter) -> list[int]:
    """Connected-component label of each device (the smallest id in its component)."""
    label = [-1] * interp.n
    for s in range(interp.n):
        if label[s] < 0:
            for v, d in enumerate(hop_distances(interp, [s])):
                if d < INF:
                    label[v] = s
    return label


def hop_diameter(interp: Interpreter) -> int:
    """The largest finite hop distance between two devices."""
    return int(max(d for s in range(interp.n) for d in hop_distances(interp, [s]) if d < INF))


def nearest_sources(interp: Interpreter, sources: list[int]) -> tuple[list[float], list[int]]:
    """Multi-source Dijkstra: distance to, and id of, the nearest source (-1: unreachable)."""
    dist = [INF] * interp.n
    owner = [-1] * interp.n
    for s in sources:
        d = dijkstra(interp, [s])
        for v in range(interp.n):
            if d[v] < dist[v]:
                dist[v], owner[v] = d[v], s
    return dist, owner


def chain_roots(interp: Interpreter, dist: list[float], key: str) -> tuple[list[int], int]:
    """Where each device's chain of parents ends (-1: unreachable), on limit distances, and the
    longest chain (in hops).

    ``key="parent"``: C's parent, the neighbour with the smallest distance if smaller than
    mine; ``key="path"``: G's choice, the neighbour minimising distance + edge length. Ties go
    to the lowest id; sources (distance 0) are their own roots.
    """

    def parent(v: int) -> int:
        best = None
        for u in interp.nbrs[v]:
            k = dist[u] if key == "parent" else dist[u] + interp.ranges[v][u]
            if best is None or k < best[0]:
                best = (k, u)
        if best is None or not dist[best[1]] < dist[v]:
            return -1
        return best[1]

    roots, longest = [], 0
    for v in range(interp.n):
        u, hops = v, 0
        while 0.0 < dist[u] < INF:
            u, hops = parent(u), hops + 1
            if u < 0:
                break
        if u >= 0 and dist[u] == 0.0:
            roots.append(u)
            longest = max(longest, hops)
        else:
            roots.append(-1)
    return roots, longest
