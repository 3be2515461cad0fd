"""How exports travel: a :class:`Transport` interface, an in-memory loopback and Zenoh.

A transport broadcasts one device's messages to every device of the swarm (its key space) and
queues what it receives, each with the sender id its channel names (Zenoh: the key expression
``export/<id>``; -1 when it names none); the device drains the queue at the start of each round.
Bytes are opaque here: authentication is :mod:`.guard`'s job (which also compares the channel's
id with the signed sender id), so a transport needs no trust.

* :class:`LoopbackHub` / :class:`LoopbackTransport`: in one process, for unit tests and
  deterministic stepping (optionally lossy, counter-free: loss drawn from a seeded generator).
* :class:`ZenohTransport`: a Zenoh session in peer mode (no broker). Each device publishes on
  ``macroswarm/<swarm>/export/<id>`` and subscribes to ``macroswarm/<swarm>/export/*``.
  ``listen`` / ``connect`` are Zenoh endpoints (``tcp/127.0.0.1:7447``); multicast scouting is
  off unless asked for, so a test swarm on loopback finds only its own peers.
"""

from __future__ import annotations

import errno
import ipaddress
import json
import re
import socket
import threading
from collections import deque
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

MAX_QUEUE = 4096  # messages kept between two rounds; older ones are dropped first


class TransportError(RuntimeError):
    """A transport that cannot start (an endpoint that cannot be bound, no zenoh, ...)."""


NO_ID = -1
"""The channel id of a message whose channel names no device (never a valid sender id)."""

Received = tuple[int | None, bytes]
"""A message as a transport delivers it: ``(the sender id its channel names, bytes)``; None
when the transport cannot tell (then the guard skips that comparison)."""


class Transport(Protocol):
    """What a device needs from a network."""

    def publish(self, message: bytes) -> None:
        """Send ``message`` to every other device (best effort)."""
        ...

    def drain(self) -> list[Received]:
        """Every message received since the last call, oldest first, with its channel's id."""
        ...

    def close(self) -> None:
        """Stop sending and receiving."""
        ...


class _Queue:
    def __init__(self) -> None:
        self.q: deque[Received] = deque(maxlen=MAX_QUEUE)
        self.lock = threading.Lock()

    def put(self, m: Received) -> None:
        with self.lock:
            self.q.append(m)

    def drain(self) -> list[Received]:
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

    def transport(self, device: int = NO_ID) -> LoopbackTransport:
        """A new member of the medium; its messages travel on the channel of ``device``."""
        t = LoopbackTransport(self, device)
        with self.lock:
            self.members.append(t)
        return t

    def broadcast(
        self, sender: LoopbackTransport | None, message: bytes, channel: int | None = None
    ) -> None:
        """Deliver ``message`` to every member but ``sender`` (None: to everyone, e.g. a
        rogue outside the swarm), on the channel of ``sender``'s device, or of ``channel``
        when given (a rogue chooses its channel as it chooses a Zenoh key; default: none)."""
        if channel is None:
            channel = sender.device if sender is not None else NO_ID
        with self.lock:
            members = [m for m in self.members if m is not sender]
        keep = self.rng.random(len(members)) >= self.loss if self.loss > 0 else None
        for i, m in enumerate(members):
            if keep is None or keep[i]:
                m.inbox.put((channel, message))

    def leave(self, t: LoopbackTransport) -> None:
        with self.lock:
            if t in self.members:
                self.members.remove(t)


class LoopbackTransport:
    """One device's end of a :class:`LoopbackHub`."""

    def __init__(self, hub: LoopbackHub, device: int = NO_ID) -> None:
        self.hub, self.device = hub, int(device)
        self.inbox = _Queue()

    def publish(self, message: bytes) -> None:
        self.hub.broadcast(self, message)

    def drain(self) -> list[Received]:
        return self.inbox.drain()

    def close(self) -> None:
        self.hub.leave(self)


def zenoh_config(
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    scouting: bool = False,
    file: str | None = None,
) -> Any:
    """A Zenoh peer-mode configuration (a ``zenoh.Config``).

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
    check_endpoints(listen, connect)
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
            hint = listen_hint(listen)
            raise TransportError(
                f"cannot open a Zenoh session (listen {list(listen)}, connect {list(connect)}): "
                f"{_first_line(e)}" + (f"; {hint}" if hint else "")
            ) from None
        self.inbox = _Queue()
        self.prefix = f"macroswarm/{swarm}/export/"
        self.key = f"{self.prefix}{int(device)}"
        self._sub = self.session.declare_subscriber(f"{self.prefix}*", self._on_sample)
        self._pub = self.session.declare_publisher(self.key)
        self._closed = False

    def _on_sample(self, sample: object) -> None:
        key = str(sample.key_expr)  # type: ignore[attr-defined]
        self.inbox.put((channel_id(key, self.prefix), sample.payload.to_bytes()))  # type: ignore[attr-defined]

    def publish(self, message: bytes) -> None:
        if not self._closed:
            self._pub.put(message)

    def drain(self) -> list[Received]:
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


def channel_id(key: str, prefix: str) -> int:
    """The device id a key expression ``<prefix><id>`` names (:data:`NO_ID` if none)."""
    tail = key[len(prefix) :] if key.startswith(prefix) else ""
    if tail.isascii() and tail.isdigit() and tail == str(int(tail)) and int(tail) < 2**63:
        return int(tail)
    return NO_ID


IP_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
"""Zenoh link protocols whose address is ``HOST:PORT`` (checked before Zenoh starts)."""

_LABEL = re.compile(r"(?!-)[A-Za-z0-9-]{1,63}(?<!-)")
_RUST_AT = re.compile(r"\s+at\s+\S+\.rs:\d+(?::\d+)?\.?")


def check_endpoints(listen: Sequence[str] = (), connect: Sequence[str] = ()) -> None:
    """Raise TransportError naming the first endpoint :func:`endpoint_problem` refuses."""
    for flag, eps in (("--listen", listen), ("--connect", connect)):
        for ep in eps:
            problem = endpoint_problem(ep, listen=flag == "--listen")
            if problem:
                raise TransportError(f"{flag} {ep!r}: {problem}")


def endpoint_problem(endpoint: object, *, listen: bool) -> str | None:
    """What is wrong with a Zenoh endpoint, or None if it looks valid.

    ``PROTOCOL/ADDRESS`` (then optional ``?metadata`` and ``#config``). For the IP protocols
    (:data:`IP_PROTOCOLS`) the address must be ``HOST:PORT``: an IPv4 address, an IPv6 address
    in brackets or a host name, and a port 1..65535 (0 too for ``listen``: any free port).
    Other protocols (``unixsock-stream/PATH``, ...) are left to Zenoh.
    """
    example = "e.g. tcp/127.0.0.1:7447"
    if not isinstance(endpoint, str) or "/" not in endpoint:
        return f"not a Zenoh endpoint; write PROTOCOL/HOST:PORT, {example}"
    proto, _, rest = endpoint.partition("/")
    address = re.split(r"[?#]", rest, maxsplit=1)[0]
    if proto not in IP_PROTOCOLS:
        return (
            None
            if proto and address
            else f"not a Zenoh endpoint; write PROTOCOL/HOST:PORT, {example}"
        )
    host, sep, port = address.rpartition(":")
    if not sep or not host:
        return f"no port: write {proto}/HOST:PORT, {example}"
    lowest = 0 if listen else 1
    zero = " (or 0 for any free port)" if listen else ""
    if not port.isdigit():
        return f"{port!r} is not a port number: give 1..65535{zero}, {example}"
    if not lowest <= int(port) <= 65535:
        return f"port {port} is out of range: give 1..65535{zero}, {example}"
    return _host_problem(host)


def _host_problem(host: str) -> str | None:
    if host.startswith("[") and host.endswith("]"):
        try:
            ipaddress.IPv6Address(host[1:-1])
        except ValueError:
            return f"{host[1:-1]!r} is not a valid IPv6 address (e.g. [::1])"
        return None
    if ":" in host:
        return f"the IPv6 address {host!r} goes in brackets, e.g. tcp/[::1]:7447"
    if re.fullmatch(r"[0-9.]+", host):
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            return (
                f"{host!r} is not a valid IPv4 address (four numbers 0..255 separated by dots, "
                "e.g. 127.0.0.1)"
            )
        return None
    labels = host.rstrip(".").split(".")
    if len(host) > 253 or not all(_LABEL.fullmatch(x) for x in labels) or labels[-1].isdigit():
        return (
            f"{host!r} is not a valid host name or IP address (letters, digits and '-' between "
            "dots, e.g. drone3.local, or an address such as 192.168.1.7)"
        )
    return None


def listen_hint(listen: Sequence[str]) -> str | None:
    """Why a ``listen`` endpoint cannot be bound, when a test bind tells: the port is in use,
    or the address is not one of this machine's (None when neither is the case)."""
    for ep in listen:
        proto, _, rest = ep.partition("/")
        if proto not in IP_PROTOCOLS or endpoint_problem(ep, listen=True):
            continue
        host, _, port = re.split(r"[?#]", rest, maxsplit=1)[0].rpartition(":")
        if int(port) == 0:
            continue
        kind = socket.SOCK_DGRAM if proto in ("udp", "quic") else socket.SOCK_STREAM
        try:
            infos = socket.getaddrinfo(host.strip("[]"), int(port), type=kind)
        except OSError:
            return f"{host!r} (in {ep}) cannot be resolved to an address"
        for family, socktype, protocol, _, addr in infos:
            try:
                with socket.socket(family, socktype, protocol) as s:
                    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                    s.bind(addr)
            except OSError as e:
                if e.errno == errno.EADDRINUSE:
                    return (
                        f"{ep} is in use (another program or device listens there): choose "
                        f"another port for --listen (e.g. {proto}/{host}:0 for any free port)"
                    )
                if e.errno == errno.EADDRNOTAVAIL:
                    return (
                        f"{host} (in {ep}) is not an address of this machine: listen on one of "
                        f"its addresses, or on {proto}/0.0.0.0:{port} for all of them"
                    )
    return None


def _first_line(e: BaseException) -> str:
    """The first line of an error, without the Rust source locations Zenoh appends."""
    text = _RUST_AT.sub("", str(e)).strip().splitlines()
    return text[0][:300].rstrip(". ") if text else type(e).__name__
