"""The same aggregate program on real devices: one process per device, exports over Zenoh.

A :class:`Device` runs a program on a :class:`Body` with its own round clock, exchanging
signed exports (a shared swarm key, or each device's own :class:`Identity`) with its
neighbours through a :class:`Transport` (:class:`ZenohTransport`
peer-to-peer, or :class:`LoopbackHub` in memory). See docs/runtime.md.
"""

from .body import Body, SimulatedBody
from .codec import FORMAT_VERSION, CodecError, Layout
from .device import Device
from .guard import Guard
from .identity import Authority, Credential, Identity, IdentityError, RevocationList
from .security import DuplicateIdError, SwarmKey, SwarmKeyError
from .transport import LoopbackHub, LoopbackTransport, Transport, TransportError, ZenohTransport

__all__ = [
    "FORMAT_VERSION",
    "Authority",
    "Credential",
    "Body",
    "CodecError",
    "Device",
    "DuplicateIdError",
    "Guard",
    "Identity",
    "IdentityError",
    "Layout",
    "LoopbackHub",
    "LoopbackTransport",
    "RevocationList",
    "SimulatedBody",
    "SwarmKey",
    "SwarmKeyError",
    "Transport",
    "TransportError",
    "ZenohTransport",
]
