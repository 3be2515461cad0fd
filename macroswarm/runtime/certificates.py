"""The identity mode's signed formats: certificates, the authority's public part, revocation
lists (see :mod:`.identity` for the whole scheme and the byte layouts).
"""

from __future__ import annotations

import json
import math
import os
import struct
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

CERT_MAGIC = b"MSC1"
CRL_MAGIC = b"MSR1"
CERT_DOMAIN = b"macroswarm-certificate-v1\0"
CRL_DOMAIN = b"macroswarm-revocations-v1\0"
SIG_BYTES = 64
KEY_BYTES = 32
PROGRAM_BYTES = 16
MAX_PROGRAMS = 16
MAX_SWARM_BYTES = 255
MAX_REVOKED = 8192
"""Serials one revocation list can hold (a list of 64 KiB)."""
_CERT_HEAD = struct.Struct("<4sQq32sdd")
_CRL_HEAD = struct.Struct("<4sQd")
MAX_CERT_BYTES = _CERT_HEAD.size + 1 + MAX_SWARM_BYTES + 1 + MAX_PROGRAMS * 16 + SIG_BYTES
MAX_CRL_BYTES = _CRL_HEAD.size + 1 + MAX_SWARM_BYTES + 4 + 8 * MAX_REVOKED + SIG_BYTES
AUTHORITY_KIND = "macroswarm-authority"
CREDENTIAL_KIND = "macroswarm-credential"


class IdentityError(ValueError):
    """A credential, certificate, authority or revocation list that cannot be used (corrupt,
    foreign, expired, revoked, unreadable); the message says what to do."""


def utc_text(t: float) -> str:
    return datetime.fromtimestamp(t, UTC).strftime("%Y-%m-%d %H:%M:%S UTC")


def _swarm_bytes(swarm: str) -> bytes:
    b = swarm.encode()
    if not b or len(b) > MAX_SWARM_BYTES:
        raise IdentityError(f"swarm name {swarm!r} must be 1..{MAX_SWARM_BYTES} bytes of UTF-8")
    return b


@dataclass(frozen=True)
class Certificate:
    """A device certificate (see the module docstring); ``raw`` is its exact bytes."""

    serial: int
    device: int
    public_key: bytes
    not_before: float
    not_after: float
    swarm: str
    programs: tuple[bytes, ...]
    raw: bytes

    @staticmethod
    def body(
        serial: int,
        device: int,
        public_key: bytes,
        not_before: float,
        not_after: float,
        swarm: str,
        programs: tuple[bytes, ...] = (),
    ) -> bytes:
        """The bytes the authority signs."""
        if len(programs) > MAX_PROGRAMS or any(len(p) != PROGRAM_BYTES for p in programs):
            raise IdentityError(
                f"a certificate allows at most {MAX_PROGRAMS} program hashes of "
                f"{PROGRAM_BYTES} bytes each"
            )
        s = _swarm_bytes(swarm)
        head = _CERT_HEAD.pack(CERT_MAGIC, serial, device, public_key, not_before, not_after)
        return head + bytes([len(s)]) + s + bytes([len(programs)]) + b"".join(programs)

    @classmethod
    def parse(cls, raw: bytes) -> Certificate:
        """The certificate in ``raw`` (structure only; :meth:`verify` checks the signature).

        Raises:
            IdentityError: not a certificate (wrong magic, truncated, trailing bytes).
        """
        try:
            magic, serial, device, pub, nb, na = _CERT_HEAD.unpack_from(raw)
            if magic != CERT_MAGIC:
                raise ValueError("magic")
            o = _CERT_HEAD.size
            n = raw[o]
            swarm = raw[o + 1 : o + 1 + n].decode()
            o += 1 + n
            k = raw[o]
            o += 1
            progs = tuple(raw[o + 16 * i : o + 16 * (i + 1)] for i in range(k))
            o += 16 * k
            if k > MAX_PROGRAMS or n == 0 or len(raw) != o + SIG_BYTES:
                raise ValueError("size")
        except (struct.error, IndexError, ValueError, UnicodeDecodeError):
            raise IdentityError("not a macroswarm device certificate (corrupt)") from None
        if not (math.isfinite(nb) and math.isfinite(na)):
            raise IdentityError("a certificate's validity window is not finite (corrupt)")
        return cls(serial, device, pub, nb, na, swarm, progs, bytes(raw))

    @property
    def signature(self) -> bytes:
        return self.raw[-SIG_BYTES:]

    def verify(self, authority: Authority) -> None:
        """Raise IdentityError unless the authority's signature verifies."""
        try:
            authority.key.verify(self.signature, CERT_DOMAIN + self.raw[:-SIG_BYTES])
        except InvalidSignature:
            raise IdentityError(
                f"the certificate of device {self.device} was not issued by the authority of "
                f"swarm {authority.swarm!r} (a foreign or altered certificate)"
            ) from None

    def problem(self, now: float, skew: float = 0.0) -> str | None:
        """Why the certificate is not valid at ``now`` (± ``skew`` s), or None."""
        if now + skew < self.not_before:
            return f"not valid before {utc_text(self.not_before)}"
        if now - skew > self.not_after:
            return f"expired at {utc_text(self.not_after)}"
        return None

    def allows(self, program: bytes) -> bool:
        """Whether the certificate allows the program hash (no list: every program)."""
        return not self.programs or program in self.programs


class Authority:
    """The swarm authority's public part: the trust anchor every device holds.

    Args:
        swarm: the swarm's name.
        public_key: the authority's Ed25519 public key (32 bytes).
    """

    __slots__ = ("key", "public_key", "swarm")

    def __init__(self, swarm: str, public_key: bytes) -> None:
        _swarm_bytes(swarm)
        self.swarm, self.public_key = swarm, bytes(public_key)
        self.key = Ed25519PublicKey.from_public_bytes(self.public_key)

    def __repr__(self) -> str:
        return f"Authority(swarm={self.swarm!r}, public_key={self.public_key.hex()[:16]}...)"

    def to_json(self) -> dict[str, object]:
        return {
            "kind": AUTHORITY_KIND,
            "version": 1,
            "swarm": self.swarm,
            "public_key": self.public_key.hex(),
        }

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Authority:
        """The authority file written by ``macroswarm keys init`` (``authority.json``).

        Raises:
            IdentityError: missing, unreadable or not an authority file.
        """
        data = read_json(path, AUTHORITY_KIND, "--authority", "authority.json of keys init")
        try:
            pub = bytes.fromhex(data["public_key"])
            return cls(str(data["swarm"]), pub)
        except (KeyError, ValueError, TypeError):
            raise IdentityError(
                f"--authority {str(path)!r} is corrupt (no valid public_key / swarm); copy "
                "authority.json again from the folder of macroswarm keys init"
            ) from None


@dataclass(frozen=True)
class RevocationList:
    """A signed list of revoked certificate serials; a higher ``sequence`` replaces a lower."""

    sequence: int
    issued: float
    swarm: str
    serials: frozenset[int]
    raw: bytes

    @staticmethod
    def body(sequence: int, issued: float, swarm: str, serials: frozenset[int]) -> bytes:
        if len(serials) > MAX_REVOKED:
            raise IdentityError(f"a revocation list holds at most {MAX_REVOKED} serials")
        s = _swarm_bytes(swarm)
        out = _CRL_HEAD.pack(CRL_MAGIC, sequence, issued) + bytes([len(s)]) + s
        return out + struct.pack(f"<I{len(serials)}Q", len(serials), *sorted(serials))

    @classmethod
    def parse(cls, raw: bytes) -> RevocationList:
        """The list in ``raw`` (structure only). Raises IdentityError when corrupt."""
        try:
            magic, seq, issued = _CRL_HEAD.unpack_from(raw)
            if magic != CRL_MAGIC:
                raise ValueError("magic")
            o = _CRL_HEAD.size
            n = raw[o]
            swarm = raw[o + 1 : o + 1 + n].decode()
            o += 1 + n
            (count,) = struct.unpack_from("<I", raw, o)
            o += 4
            if count > MAX_REVOKED or len(raw) != o + 8 * count + SIG_BYTES or n == 0:
                raise ValueError("size")
            serials = struct.unpack_from(f"<{count}Q", raw, o)
        except (struct.error, IndexError, ValueError, UnicodeDecodeError):
            raise IdentityError("not a macroswarm revocation list (corrupt)") from None
        return cls(seq, issued, swarm, frozenset(serials), bytes(raw))

    def verify(self, authority: Authority) -> None:
        """Raise IdentityError unless it is signed by ``authority`` for its swarm."""
        if self.swarm != authority.swarm:
            raise IdentityError(
                f"a revocation list of swarm {self.swarm!r}, not {authority.swarm!r}"
            )
        try:
            authority.key.verify(self.raw[-SIG_BYTES:], CRL_DOMAIN + self.raw[:-SIG_BYTES])
        except InvalidSignature:
            raise IdentityError(
                f"the revocation list is not signed by the authority of swarm {authority.swarm!r}"
            ) from None

    @classmethod
    def load(cls, path: str | os.PathLike[str], authority: Authority) -> RevocationList:
        """A verified list from a file (``revocations.crl`` of the authority's folder)."""
        p = Path(path)
        try:
            raw = p.read_bytes()
        except OSError as e:
            raise IdentityError(
                f"--revocations {str(p)!r}: cannot read it ({e.strerror or e}); give the "
                "revocations.crl of the authority's folder"
            ) from None
        try:
            crl = cls.parse(raw)
            crl.verify(authority)
        except IdentityError as e:
            raise IdentityError(f"--revocations {str(p)!r}: {e}") from None
        return crl


def read_json(path: str | os.PathLike[str], kind: str, flag: str, what: str) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise IdentityError(f"{flag} {str(p)!r} does not exist; give {what}")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise IdentityError(f"{flag} {str(p)!r} is not readable JSON ({e}); give {what}") from None
    if not isinstance(data, dict) or data.get("kind") != kind:
        found = data.get("kind") if isinstance(data, dict) else type(data).__name__
        raise IdentityError(f"{flag} {str(p)!r} is not a {kind} file (kind {found!r}); give {what}")
    return data
