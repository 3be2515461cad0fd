"""The envelope of an export, the swarm key, and how a message is sealed and opened.

Every message is ``MAGIC (4) | flags (1) | authentication | header (72) | payload``:

* header (little-endian, fixed size): sender id (int64), boot epoch (uint64: the sender's
  start time in µs and 12 random bits, so a restarted device outranks its previous life),
  round counter (uint64), timestamp (float64, Unix seconds at publication), the program hash
  (16 bytes) and the sender's position (3 × float64, m, what it perceives of itself);
* authentication, by the flags byte:

  - :data:`HMAC_SHA256` (the **shared-key** mode): a 32-byte HMAC-SHA256 tag with the swarm
    key over ``macroswarm-export-v2\\0`` + the swarm name + ``\\0`` + everything after the tag
    (magic and flags included);
  - :data:`ED25519` (the **identity** mode): the sender's 64-byte Ed25519 signature over the
    same bytes (the domain, the swarm name, then everything after the signature), then the
    certificate's length (uint16) and the sender's certificate (:mod:`.identity`);
  - 0: unsigned (never accepted; what a peer without a key could send, for tests).

The swarm name is signed, not sent: a message of another swarm fails the check even under the
same key and program. The receiver's checks are :class:`~.guard.Guard`'s.

The shared-key mode needs only the standard library and is the cheaper check, but any key
holder can act as any device; the identity mode gives each device its own key (a captured
drone is revoked, not the whole swarm re-keyed). See docs/runtime.md for what each guarantees.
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

from .identity import Identity

MAGIC = b"MSX2"
UNSIGNED, HMAC_SHA256, ED25519 = 0, 1, 2
SIGNED = HMAC_SHA256
HEADER = struct.Struct("<qQQd16s3d")
CERT_LEN = struct.Struct("<H")
DOMAIN = b"macroswarm-export-v2\0"
MAX_ID = 2**63 - 1
"""The largest device id: the header carries the sender id as a signed 64-bit integer."""
TAG_BYTES = 32
SIG_BYTES = 64
KEY_ENV = "MACROSWARM_SWARM_KEY"
MIN_KEY_BYTES = 16


class SwarmKeyError(ValueError):
    """A missing, unreadable or too short swarm key."""


class DuplicateIdError(RuntimeError):
    """Another running device uses this device's id (shared-key mode, sustained evidence)."""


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

    def pack(self) -> bytes:
        return HEADER.pack(
            self.sender, self.epoch, self.round, self.time, self.program, *self.position
        )


def signed_bytes(swarm: str, message_start: bytes, rest: bytes) -> bytes:
    """What a tag or signature covers: the domain, the swarm name, then the message's bytes
    without the tag (``message_start`` = magic + flags, ``rest`` = all after the tag)."""
    return DOMAIN + swarm.encode() + b"\0" + message_start + rest


def seal(key: SwarmKey | Identity, header: Header, payload: bytes, swarm: str = "default") -> bytes:
    """A message of ``swarm`` authenticated with the swarm key or the device's identity."""
    if isinstance(key, Identity):
        cert = key.credential.certificate.raw
        start = MAGIC + bytes([ED25519])
        rest = CERT_LEN.pack(len(cert)) + cert + header.pack() + payload
        return start + key.credential.sign(signed_bytes(swarm, start, rest)) + rest
    start = MAGIC + bytes([HMAC_SHA256])
    rest = header.pack() + payload
    return start + key.tag(signed_bytes(swarm, start, rest)) + rest


def unsigned(header: Header, payload: bytes) -> bytes:
    """A message without a tag (what a peer without the key could send; for tests)."""
    return MAGIC + bytes([UNSIGNED]) + header.pack() + payload


def program_hash(description: str, layout_signature: bytes) -> bytes:
    """The 16-byte hash of a program: what it is (module, source, parameters) + its layout."""
    h = hashlib.sha256()
    h.update(description.encode())
    h.update(layout_signature)
    return h.digest()[:16]
