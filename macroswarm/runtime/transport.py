"""How exports travel: a :class:`Transport` interface, an in-memory loopback and Zenoh.

A transport broadcasts one device's messages to every device of the swarm (its key space) and
queues what it receives; the device drains the queue at the start of each round. Bytes are
opaque here: authentication is :mod:`.security`'s job, so a transport needs no trust.

* :class:`LoopbackHub` / :class:`LoopbackTransport`: in one process, for unit tests and
  deterministic stepping (optionally lossy, counter-free: loss drawn from a seeded generator).
* :class:`ZenohTransport`: a Zenoh session in peer mode (no broker). Each device publishes on
  ``macroswarm/<swarm>/export/<id>`` and subscribes to ``macroswarm/<swarm>/export/*``.
  ``listen`` / ``connect`` are Zenoh endpoints (``tcp/127.0.0.1:7447``); multicast scouting is
  off unless asked for, so a test swarm on loopback finds only its own peers.
"""

from __future__ import annotations

import json
import threading
from collections import deque
from collections.abc import Sequence
from typing import Protocol

import numpy as np

MAX_QUEUE = 4096  # messages kept between two rounds; older ones are dropped first


class TransportError(RuntimeError):
    """A transport that cannot start (an endpoint that cannot be bound, no zenoh, ...)."""


class Transport(Protocol):
    """What a device needs from a network."""

    def publish(self, message: bytes) -> None:
        """Send ``message`` to every other device (best effort)."""
        ...

    def drain(self) -> list[bytes]:
        """Every message received since the last call, oldest first."""
        ...

    def close(self) -> None:
        """Stop sending and receiving."""
        ...


class _Queue:
    def __init__(self) -> None:
        self.q: deque[bytes] = deque(maxlen=MAX_QUEUE)
        self.lock = threading.Lock()

    def put(self, m: bytes) -> None:
        with self.lock:
            self.q.append(m)

    def drain(self) -> list[bytes]:
        with self.lock:
            out = list(self.q)
            self.q.clear()
        return out


class LoopbackHub:
    """An in-memory broadcast medium shared by the transports of one process.

    Args:
        loss: probability that one delivery is lost.
        seed: seed of the loss draws.
    """

    def __init__(self, loss: float = 0.0, seed: int = 0) -> None:
        if not 0.0 <= loss <= 1.0:
            raise ValueError(f"loss must be a probability in [0, 1], got {loss}")
        self.loss = loss
        self.rng = np.random.default_rng(seed)
        self.members: list[LoopbackTransport] = []
        self.lock = threading.Lock()

    def transport(self) -> LoopbackTransport:
        """A new member of the medium."""
        t = LoopbackTransport(self)
        with self.lock:
            self.members.append(t)
        return t

    def broadcast(self, sender: LoopbackTransport | None, message: bytes) -> None:
        """Deliver ``message`` to every member but ``sender`` (None: to everyone, e.g. a
        rogue outside the swarm)."""
        with self.lock:
            members = [m for m in self.members if m is not sender]
        keep = self.rng.random(len(members)) >= self.loss if self.loss > 0 else None
        for i, m in enumerate(members):
            if keep is None or keep[i]:
                m.inbox.put(message)

    def leave(self, t: LoopbackTransport) -> None:
        with self.lock:
            if t in self.members:
                self.members.remove(t)


class LoopbackTransport:
    """One device's end of a :class:`LoopbackHub`."""

    def __init__(self, hub: LoopbackHub) -> None:
        self.hub = hub
        self.inbox = _Queue()

    def publish(self, message: bytes) -> None:
        self.hub.broadcast(self, message)

    def drain(self) -> list[bytes]:
        return self.inbox.drain()

    def close(self) -> None:
        self.hub.leave(self)


def zenoh_config(
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    scouting: bool = False,
    file: str | None = None,
) -> object:
    """A Zenoh peer-mode configuration.

    Args:
        listen, connect: endpoints (they replace the file's when given).
        scouting: multicast scouting on (without a file it is off otherwise).
        file: a Zenoh JSON5 configuration to start from (TLS certificates, ...).
    """
    try:
        import zenoh
    except ImportError as e:  # pragma: no cover - depends on the install
        raise TransportError(
            "the Zenoh transport needs the eclipse-zenoh package: pip install 'macroswarm[runtime]'"
        ) from e
    for ep in (*listen, *connect):
        if not isinstance(ep, str) or "/" not in ep:
            raise TransportError(
                f"endpoint {ep!r} is not a Zenoh endpoint; write PROTOCOL/ADDRESS:PORT, e.g. "
                "tcp/127.0.0.1:7447"
            )
    if file is not None:
        try:
            conf = zenoh.Config.from_file(str(file))
        except Exception as e:
            raise TransportError(
                f"cannot read the Zenoh configuration {str(file)!r}: {_first_line(e)}"
            ) from None
    else:
        conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    if listen or file is None:
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect or file is None:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    if scouting or file is None:
        conf.insert_json5("scouting/multicast/enabled", "true" if scouting else "false")
    return conf


class ZenohTransport:
    """Exports over a Zenoh session in peer mode.

    Args:
        device: this device's id (its key: ``macroswarm/<swarm>/export/<id>``).
        swarm: the swarm's name (its key space).
        listen, connect: Zenoh endpoints to bind and to reach.
        scouting: enable multicast scouting (find peers on the LAN without endpoints).
        config_file: a Zenoh JSON5 configuration to start from (e.g. TLS, see docs/runtime.md).
    Raises:
        TransportError: Zenoh is missing or an endpoint cannot be bound (the message says
            which and what to do).
    """

    def __init__(
        self,
        device: int,
        swarm: str = "default",
        *,
        listen: Sequence[str] = (),
        connect: Sequence[str] = (),
        scouting: bool = False,
        config_file: str | None = None,
    ) -> None:
        import zenoh

        if not swarm or any(c in swarm for c in "/*$?# "):
            raise TransportError(
                f"swarm name {swarm!r} must be a non-empty word without / * $ ? # or spaces"
            )
        conf = zenoh_config(listen, connect, scouting, config_file)
        try:
            self.session = zenoh.open(conf)
        except Exception as e:
            raise TransportError(
                f"cannot open a Zenoh session (listen {list(listen)}, connect {list(connect)}): "
                f"{_first_line(e)}. If the address is in use, choose another port for --listen "
                "(e.g. tcp/127.0.0.1:0 for any free port)."
            ) from None
        self.inbox = _Queue()
        self.key = f"macroswarm/{swarm}/export/{int(device)}"
        self._sub = self.session.declare_subscriber(f"macroswarm/{swarm}/export/*", self._on_sample)
        self._pub = self.session.declare_publisher(self.key)
        self._closed = False

    def _on_sample(self, sample: object) -> None:
        self.inbox.put(sample.payload.to_bytes())  # type: ignore[attr-defined]

    def publish(self, message: bytes) -> None:
        if not self._closed:
            self._pub.put(message)

    def drain(self) -> list[bytes]:
        return self.inbox.drain()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._sub.undeclare()
            self._pub.undeclare()
        finally:
            self.session.close()


def _first_line(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    return text[0][:300] if text else type(e).__name__
