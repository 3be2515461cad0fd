"""Authenticated exports: the envelope, the swarm key, and the receiver's checks.

Every message is ``MAGIC (4) | flags (1) | tag (32, if signed) | header (72) | payload``:

* header (little-endian, fixed size): sender id (int64), boot epoch (uint64: the sender's
  start time in µs and 12 random bits, so a restarted device outranks its previous life),
  round counter (uint64), timestamp (float64, Unix seconds at publication), the program hash
  (16 bytes) and the sender's position (3 × float64, m, what it perceives of itself);
* tag: HMAC-SHA256 with the swarm key over everything after the tag (magic and flags included).

Why HMAC-SHA256 and not Ed25519 per device: it is in the standard library (no extra native
dependency on a drone's companion computer), a tag costs about a microsecond, and a swarm is one
trust domain with one shared key — the guarantee asked for is that a peer *without* the key
cannot change any output. The price: any key holder can impersonate any device id (no per-device
non-repudiation); a compromised drone means rotating the swarm key.

A receiver (:class:`Guard`) drops and counts, by reason: ``oversized`` (more than the limit),
``malformed`` (wrong magic, truncated, wrong payload size), ``unsigned`` (no tag),
``bad_tag``, ``other_program`` (authentic but another program hash), ``replayed`` (a round
counter not newer than the last accepted from that sender and boot), ``stale`` (a timestamp
older than the retention, or further in the future than the allowed clock skew). An authentic,
fresh message that carries the receiver's own id from a later boot means two devices share an
id: :class:`DuplicateIdError` (the older of the two stops; a message from an earlier boot — a
previous life of the receiver, replayed — is dropped as ``replayed``).

The key is read from a file or an environment variable and is never logged or recorded (its
``repr`` is masked).
"""

from __future__ import annotations

import hashlib
import hmac
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MAGIC = b"MSX1"
SIGNED = 1
HEADER = struct.Struct("<qQQd16s3d")
MAX_ID = 2**63 - 1
"""The largest device id: the header carries the sender id as a signed 64-bit integer."""
TAG_BYTES = 32
KEY_ENV = "MACROSWARM_SWARM_KEY"
MIN_KEY_BYTES = 16
REASONS = (
    "oversized",
    "malformed",
    "unsigned",
    "bad_tag",
    "other_program",
    "replayed",
    "stale",
)


class SwarmKeyError(ValueError):
    """A missing, unreadable or too short swarm key."""


class DuplicateIdError(RuntimeError):
    """Another running device uses this device's id."""


class SwarmKey:
    """The swarm's shared secret (bytes); its ``repr`` never shows it."""

    __slots__ = ("_key",)

    def __init__(self, key: bytes) -> None:
        if not isinstance(key, bytes | bytearray) or len(key) < MIN_KEY_BYTES:
            raise SwarmKeyError(
                f"the swarm key must be at least {MIN_KEY_BYTES} bytes (got "
                f"{len(key) if isinstance(key, bytes | bytearray) else type(key).__name__}); "
                "make one with: "
                "python -c 'import secrets; print(secrets.token_hex(32))' > swarm.key"
            )
        self._key = bytes(key)

    def __repr__(self) -> str:
        return "SwarmKey(***)"

    @classmethod
    def generate(cls) -> SwarmKey:
        """A fresh random 32-byte key (for a local swarm)."""
        return cls(os.urandom(32).hex().encode())

    @classmethod
    def load(cls, path: str | os.PathLike[str] | None = None) -> SwarmKey:
        """The key from ``path`` (surrounding whitespace stripped) or, without a path, from
        the environment variable ``MACROSWARM_SWARM_KEY``."""
        if path is not None:
            p = Path(path)
            if not p.is_file():
                raise SwarmKeyError(
                    f"key file {str(p)!r} does not exist; give --key-file of a file holding the "
                    f"swarm key (or set {KEY_ENV})"
                )
            data = p.read_bytes().strip()
            if not data:
                raise SwarmKeyError(
                    f"key file {str(p)!r} is empty; write the swarm key into it, e.g. "
                    "python -c 'import secrets; print(secrets.token_hex(32))' > swarm.key"
                )
            return cls(data)
        env = os.environ.get(KEY_ENV, "").strip()
        if not env:
            raise SwarmKeyError(
                f"no swarm key: give --key-file FILE or set the environment variable {KEY_ENV}"
            )
        return cls(env.encode())

    def environment(self) -> dict[str, str]:
        """``{MACROSWARM_SWARM_KEY: key}``: how a launcher hands the key to its children."""
        return {KEY_ENV: self._key.decode("latin-1")}

    def tag(self, data: bytes) -> bytes:
        """HMAC-SHA256 of ``data``."""
        return hmac.new(self._key, data, hashlib.sha256).digest()


@dataclass(frozen=True)
class Header:
    """What a message says about itself (see the module docstring)."""

    sender: int
    epoch: int
    round: int
    time: float
    program: bytes
    position: tuple[float, float, float]


def seal(key: SwarmKey, header: Header, payload: bytes) -> bytes:
    """A signed message."""
    body = HEADER.pack(
        header.sender, header.epoch, header.round, header.time, header.program, *header.position
    )
    signed = MAGIC + bytes([SIGNED])
    rest = body + payload
    return signed + key.tag(signed + rest) + rest


def unsigned(header: Header, payload: bytes) -> bytes:
    """A message without a tag (what a peer without the key could send; for tests)."""
    body = HEADER.pack(
        header.sender, header.epoch, header.round, header.time, header.program, *header.position
    )
    return MAGIC + bytes([0]) + body + payload


class Guard:
    """A receiver's checks, with a counter per reason for dropping.

    Args:
        key: the swarm key.
        program: the receiver's program hash (16 bytes).
        own_id, own_epoch: the receiver's id and boot epoch (to detect a duplicate id).
        payload_size: the program's payload bytes (exact).
        retention: seconds; an older timestamp is stale.
        max_skew: seconds a timestamp may be in the future (clock skew between devices).
    """

    def __init__(
        self,
        key: SwarmKey,
        program: bytes,
        own_id: int,
        own_epoch: int,
        payload_size: int,
        retention: float,
        max_skew: float | None = None,
    ) -> None:
        self.key = key
        self.program = program
        self.own_id, self.own_epoch = own_id, own_epoch
        self.payload_size = payload_size
        self.max_bytes = 5 + TAG_BYTES + HEADER.size + payload_size
        self.retention = retention
        self.max_skew = retention if max_skew is None else max_skew
        self.dropped = dict.fromkeys(REASONS, 0)
        self.accepted = 0
        self.echoes = 0  # the device's own messages heard back (not counted as drops)
        self.last: dict[int, tuple[int, int]] = {}  # sender -> (epoch, round) last accepted

    def check(self, msg: bytes, now: float) -> tuple[Header, bytes] | None:
        """``(header, payload)`` of an acceptable message, else None (and a count)."""
        reason = self._reason(msg, now)
        if reason == "own":
            self.echoes += 1
            return None
        if isinstance(reason, str):
            self.dropped[reason] += 1
            return None
        self.accepted += 1
        return reason

    def _reason(self, msg: bytes, now: float) -> str | tuple[Header, bytes]:
        if len(msg) > self.max_bytes:
            return "oversized"
        if len(msg) < 5 or msg[:4] != MAGIC:
            return "malformed"
        if msg[4] != SIGNED:
            return "unsigned" if msg[4] == 0 else "malformed"
        if len(msg) < 5 + TAG_BYTES + HEADER.size:
            return "malformed"
        tag = msg[5 : 5 + TAG_BYTES]
        rest = msg[5 + TAG_BYTES :]
        if not hmac.compare_digest(tag, self.key.tag(msg[:5] + rest)):
            return "bad_tag"
        sender, epoch, rnd, ts, prog, x, y, z = HEADER.unpack_from(rest)
        if prog != self.program:
            return "other_program"
        payload = rest[HEADER.size :]
        if len(payload) != self.payload_size:
            return "malformed"
        if not (np.isfinite(ts) and np.isfinite(x) and np.isfinite(y) and np.isfinite(z)):
            return "malformed"
        if sender == self.own_id:
            if epoch == self.own_epoch:
                return "own"  # my own message, delivered back to me
            if epoch < self.own_epoch:
                return "replayed"  # a previous life of this device (or an older twin)
            if now - self.retention <= ts <= now + self.max_skew:
                raise DuplicateIdError(
                    f"another device is running with id {sender} (a different boot, heard at "
                    f"{ts:.3f}); give every device a unique --id"
                )
        last = self.last.get(sender)
        if last is not None and (epoch, rnd) <= last:
            return "replayed"
        if ts < now - self.retention or ts > now + self.max_skew:
            return "stale"
        self.last[sender] = (epoch, rnd)
        return Header(sender, epoch, rnd, ts, prog, (x, y, z)), payload

    def counters(self) -> dict[str, int]:
        """``accepted`` and the dropped messages by reason."""
        return {"accepted": self.accepted, **self.dropped}


def program_hash(description: str, layout_signature: bytes) -> bytes:
    """The 16-byte hash of a program: what it is (module, source, parameters) + its layout."""
    h = hashlib.sha256()
    h.update(description.encode())
    h.update(layout_signature)
    return h.digest()[:16]
