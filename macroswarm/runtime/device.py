"""A device: the aggregate program running on one body, round after round, on its own clock.

Each round (:meth:`Device.step`):

1. drain the transport; every message from a sender that could be a neighbour passes the
   :class:`~.guard.Guard` (authenticated, same program, newer round, fresh) and lands in the
   :class:`~.neighbours.NeighbourTable` (messages from beyond the range, of senders not in the
   table, are skipped unchecked: counted as ``far``);
2. forget the senders not heard for ``retention`` seconds; the neighbourhood is the senders
   heard whose reported position is within ``radius`` of the body's position (or every sender
   heard, ``radius=None``: a radio-defined neighbourhood);
3. the platform round of every runner (:func:`macroswarm.engine.platform.aggregate`: evaluate,
   check the structure, split the outputs, commit; B = N = 1, K = neighbours + 1): the same
   program object, and the same round, as in the simulator;
4. publish the export (signed) and apply the velocity goal and the actuators to the body;
   with an identity, also the revocation list it holds, every :data:`LIST_EVERY` seconds.

:meth:`Device.run` repeats rounds every ``period`` seconds of the device's own clock until
stopped; devices are not synchronised with each other.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import os
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..core.context import RoundEnv
from ..core.round import initial
from ..core.state import Export
from ..core.tree import flatten
from ..engine import round_env
from ..engine.platform import aggregate
from .body import Body
from .codec import Layout
from .guard import Guard
from .identity import Identity, IdentityError
from .inbox import DeviceInbox
from .neighbours import NeighbourTable
from .security import MAX_ID, Header, SwarmKey, program_hash, seal
from .transport import Transport

LIST_EVERY = 1.0
"""Seconds between two publications of a device's revocation list (identity mode). A newly
adopted list is published at the device's next round, so a list spreads one round per hop; the
periodic publication reaches devices that were away (or restarted) within this time."""


class Device:
    """One device of a real (or locally simulated) swarm.

    Args:
        id: the device id (``mid()``), unique in the swarm.
        body: position provider, velocity actuator, sensors, actuators (:class:`~.body.Body`).
        program: the aggregate program (a function of no arguments).
        transport: how exports travel (:mod:`.transport`).
        key: the swarm key (shared-key mode) or the device's :class:`~.identity.Identity`
            (its credential must be for ``id`` and ``swarm``, and allow the program).
        period: seconds between rounds.
        radius: communication range, m; None = every device heard is a neighbour.
        retention: seconds a received export stays valid (default: 5 periods).
        seed: the replica seed of the program's random draws.
        description: what the program is (part of the program hash; default: its module,
            name and source).
        clock: wall-clock seconds (timestamps are compared across devices; default
            ``time.time``).
        origin: the time the swarm's ``timestamp()`` counts from (default: this device's start).
        on_round: called after each round with ``(device, outputs)``.
        swarm: the swarm's name (covered by every signature; the transport's key space).
        report: called with a line to show an operator (a duplicate id heard, a revoked
            credential), once per kind of event.
    """

    def __init__(
        self,
        id: int,
        body: Body,
        program: Callable[[], Any],
        transport: Transport,
        key: SwarmKey | Identity,
        *,
        period: float = 0.1,
        radius: float | None = None,
        retention: float | None = None,
        seed: int = 0,
        description: str | None = None,
        clock: Callable[[], float] = time.time,
        origin: float | None = None,
        on_round: Callable[[Device, Any], None] | None = None,
        swarm: str = "default",
        report: Callable[[str], None] | None = None,
    ) -> None:
        if not isinstance(id, int | np.integer) or not 0 <= id <= MAX_ID:
            raise ValueError(f"device id must be an integer from 0 to {MAX_ID}, got {id!r}")
        if not (period > 0 and np.isfinite(period)):
            raise ValueError(f"period must be a positive number of seconds, got {period}")
        if radius is not None and not radius > 0:
            raise ValueError(f"radius must be a range > 0 m or None (everyone heard), got {radius}")
        self.id = int(id)
        self.body, self.program, self.transport, self.key = body, program, transport, key
        self.period = float(period)
        self.radius = None if radius is None else float(radius)
        self.retention = 5.0 * self.period if retention is None else float(retention)
        if not self.retention > 0:
            raise ValueError(f"retention must be > 0 s, got {retention}")
        self.seed = int(seed)
        self.clock = clock
        self.on_round = on_round
        self.swarm = swarm
        self.report = report
        self._reported: set[str] = set()
        self.identity = key if isinstance(key, Identity) else None
        if self.identity is not None:
            cert = self.identity.credential.certificate
            if cert.device != self.id or cert.swarm != swarm:
                raise IdentityError(
                    f"the credential is for device {cert.device} of swarm {cert.swarm!r}, not "
                    f"device {self.id} of swarm {swarm!r}"
                )
        self._list_sent = -np.inf
        self._lists = 0
        now = clock()
        # boot epoch: start time (this device's clock) in µs, then 12 random bits (two boots in
        # one µs still differ); receivers refuse an epoch beyond their clock + the skew
        self.epoch = int(now * 1e6) << 12 | int.from_bytes(os.urandom(2), "little") >> 4
        self.origin = now if origin is None else float(origin)
        self.rounds = 0
        self.last_time: float | None = None
        self.neighbours = 0
        self.outputs: Any = None  # the last round's outputs, leaves (1, 1, ...)
        self.export: Export = {}  # the last round's export, path -> Sent(leaves, mask)
        self.latency: list[float] = []  # ages of the exports accepted for the last round, s
        self.message_bytes = 0  # size of the last message sent

        self._p = np.asarray(body.position(), float).reshape(3)
        env0 = self._env(now, np.zeros((1, 1, 1, 3)), None, 0.0)
        try:
            self.state, export0, out0 = initial(program, env0)
        except Exception as e:
            raise ValueError(
                f"the program could not run one round ({type(e).__name__}: {e}); is it an "
                "aggregate program (a function of no arguments written with the constructs)?"
            ) from e
        leaves, _ = flatten(out0)
        bad = [np.asarray(v).dtype for v in leaves if np.asarray(v).dtype.kind not in "biuf"]
        if not leaves or bad:
            raise ValueError(
                f"not an aggregate program: it returned {_what(out0, bad)}; a program returns "
                "fields (numbers, booleans, vectors, or tuples / dicts of them), e.g. "
                "def program(): return gradient(mid() == 0)"
            )
        self.layout = Layout.of(export0)
        self.program_hash = program_hash(description or describe(program), self.layout.signature())
        self.table = NeighbourTable(self.layout)
        if self.identity is not None:
            cert = self.identity.credential.certificate
            if not cert.allows(self.program_hash):
                raise IdentityError(
                    f"the credential of device {self.id} does not allow this program (hash "
                    f"{self.program_hash.hex()}; it allows "
                    f"{', '.join(p.hex() for p in cert.programs)}): issue one with "
                    f"--program-hash {self.program_hash.hex()}"
                )
        self.guard = Guard(
            key,
            self.program_hash,
            self.id,
            self.epoch,
            self.layout.size,
            self.retention,
            swarm=swarm,
            boot=now,
            layout=self.layout,
        )
        self._stop = threading.Event()

    # -- one round -----------------------------------------------------------------------------
    def _env(self, now: float, nbr_vector: np.ndarray, inbox: Any, dt: float) -> RoundEnv:
        k = nbr_vector.shape[2]
        sens = {k2: np.asarray(v)[None, None] for k2, v in self.body.sensors().items()}
        sens["position"] = np.asarray(self._p, float).reshape(1, 1, 3)
        sens["velocity"] = np.asarray(self.body.velocity(), float).reshape(1, 1, 3)
        return round_env(  # the one RoundEnv builder, as the simulator's (B = N = 1)
            np,
            ids=np.full((1, 1), self.id, np.int64),
            seeds=np.full(1, self.seed, np.uint64),
            tick=np.int64(self.rounds),
            time=now - self.origin,
            dt=dt if dt > 0 else self.period,
            sensors=sens,
            nbr_vector=nbr_vector,
            nbr_valid=np.ones((1, 1, k), bool),
            nbr_distance=np.sqrt((nbr_vector**2).sum(axis=-1)),
            inbox=inbox,
        )

    def receive(self, now: float) -> None:
        """Check every queued message and store the accepted ones.

        ``latency`` becomes the ages (s, ``now`` − the sender's timestamp) of the exports
        accepted for this round: publish → the neighbour's next round, one hop.
        """
        self.latency = []
        for channel, msg in self.transport.drain():
            ok = self.guard.check(msg, now, channel, self._near)
            if ok is not None:
                head, payload = ok
                self.table.put(head.sender, now, head.position, payload)
                self.latency.append(now - head.time)
        if self.guard.lists_adopted != self._lists:  # a newer revocation list: pass it on now
            self._lists = self.guard.lists_adopted
            self._list_sent = -np.inf
        for sender in self.guard.take_revoked():  # and forget the devices it revokes, now
            self.table.remove(sender)
        if self.guard.dropped["duplicate_id"]:
            self._say(
                "duplicate",
                f"device {self.id}: another device sends as id {self.id} (counted as "
                "duplicate_id; this device keeps running)",
            )
        if self.identity is not None and self.identity.credential.certificate.serial in (
            self.identity.revoked
        ):
            self._say(
                "revoked",
                f"device {self.id}: its own credential is revoked (revocation list "
                f"#{self.guard.counters()['revocations']}): no peer accepts its messages",
            )

    def _near(self, sender: int, x: float, y: float, z: float) -> bool:
        """Whether a sender at (x, y, z) could be a neighbour this round: no range, a sender
        already in the table (it may be moving away: its message updates its row), or within
        the range of this device's position (the neighbourhood's own test)."""
        if self.radius is None or sender in self.table.row_of:
            return True
        px, py, pz = (float(v) for v in self._p)
        dx, dy, dz = x - px, y - py, z - pz
        return bool(math.sqrt(dx * dx + dy * dy + dz * dz) <= self.radius)

    def _say(self, kind: str, line: str) -> None:
        if kind not in self._reported:
            self._reported.add(kind)
            if self.report is not None:
                self.report(line)

    def step(self) -> Any:
        """Run one round now; returns the program's outputs (leaves ``(1, 1, ...)``)."""
        now = self.clock()
        self._p = np.asarray(self.body.position(), float).reshape(3)
        self.receive(now)
        self.table.expire(now, self.retention)
        rows = self.table.select(self._p, self.radius)
        vec = np.zeros((1, 1, rows.size + 1, 3))
        vec[0, 0, 1:] = self.table.position[rows] - self._p
        inbox = DeviceInbox(self.layout, self.table.records[rows])
        dt = 0.0 if self.last_time is None else now - self.last_time
        # the platform round of every runner (a device fires in each of its rounds)
        r = aggregate(self.program, self._env(now, vec, inbox, dt), self.state)
        self.state = r.state
        head = Header(self.id, self.epoch, self.rounds, now, self.program_hash, tuple(self._p))
        message = seal(self.key, head, self.layout.encode(r.export), self.swarm)
        self.transport.publish(message)
        self.message_bytes = len(message)
        crl = self.identity.revocations if self.identity is not None else None
        if crl is not None and now - self._list_sent >= LIST_EVERY:
            self.transport.publish(crl.raw)  # gossip: every peer learns the newest list
            self._list_sent = now
        velocity = r.velocity
        if velocity is not None and (isinstance(r.outputs, dict) or is_velocity(velocity)):
            v = np.asarray(velocity)
            if not is_velocity(v):
                raise ValueError(
                    f"the program's velocity must be a float vector field, (1, 1, 3) on a "
                    f"device, got shape {v.shape} dtype {v.dtype}"
                )
            self.body.set_velocity(v[0, 0], hold=self.period)
        for name, value in r.actuators.items():
            self.body.actuate(name, np.asarray(value)[0, 0])
        self.rounds += 1
        self.last_time = now
        self.neighbours = int(rows.size)
        self.outputs, self.export = r.outputs, r.export
        if self.on_round is not None:
            self.on_round(self, r.outputs)
        return r.outputs

    # -- the loop --------------------------------------------------------------------------------
    def run(
        self, duration: float | None = None, should_stop: Callable[[], bool] | None = None
    ) -> None:
        """Run rounds every ``period`` seconds until :meth:`stop`, ``duration`` seconds, or
        ``should_stop()`` returns true (checked every round)."""
        start = self.clock()
        nxt = start
        while not self._stop.is_set():
            now = self.clock()
            if duration is not None and now - start >= duration:
                break
            if now >= nxt:
                self.step()
                if should_stop is not None and should_stop():
                    break
                nxt += self.period
                if nxt <= now:  # overran: skip the missed rounds, keep the period
                    nxt = now + self.period
            self._stop.wait(max(0.0, min(nxt - self.clock(), 0.05)))

    def stop(self) -> None:
        """Make :meth:`run` return after the current round."""
        self._stop.set()

    def counters(self) -> dict[str, int]:
        """Messages accepted and dropped (by reason), and rounds run."""
        return {"rounds": self.rounds, **self.guard.counters()}


def _what(out: Any, bad: list) -> str:
    if out is None:
        return "None"
    return f"values of dtype {bad[0]}" if bad else f"an empty {type(out).__name__}"


def is_velocity(value: Any) -> bool:
    """Whether a bare output is a velocity goal: a float vector ``(1, 1, 3)``."""
    a = np.asarray(value)
    return a.shape == (1, 1, 3) and a.dtype.kind == "f"


def describe(program: Callable[[], Any]) -> str:
    """A description of a program object: module, qualified name and source digest."""
    name = f"{getattr(program, '__module__', '?')}:{getattr(program, '__qualname__', '?')}"
    try:
        src = inspect.getsource(program)
    except (OSError, TypeError):
        src = ""
    return name + ":" + hashlib.sha256(src.encode()).hexdigest()
