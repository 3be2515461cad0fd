"""Per-device identities: Ed25519 device keys, the authority's certificates and revocations.

A swarm authority (an Ed25519 key pair kept by the operator, :mod:`.authority`) issues every
device a small binary **certificate**, and signs a **revocation list**; a device signs each of
its messages with its own key (:mod:`.security`), and a receiver accepts a message only when the
certificate verifies under the authority's public key, is within its validity window, is for
the message's sender id and the receiver's swarm, is not revoked, allows the program, and the
message's signature verifies under the certificate's key.

Formats (little-endian, fixed fields then variable ones; each signed part is prefixed by a
domain string so that a signature of one kind can never be taken for another):

* certificate: ``MSC1`` | serial (uint64) | device id (int64) | device public key (32 bytes) |
  not before, not after (2 × float64, Unix s) | swarm name length (uint8) + UTF-8 name |
  number of allowed program hashes (uint8, at most :data:`MAX_PROGRAMS`; 0 = any program) +
  16 bytes each | the authority's Ed25519 signature (64 bytes) over
  ``macroswarm-certificate-v1\\0`` + everything before it;
* revocation list: ``MSR1`` | sequence number (uint64, higher = newer) | issued (float64, Unix
  s) | swarm name length (uint8) + name | count (uint32) + revoked serials (uint64 each) | the
  authority's signature over ``macroswarm-revocations-v1\\0`` + everything before it.

Files (JSON, written by :mod:`.authority`): the authority's public file
``{"kind": "macroswarm-authority", "swarm", "public_key"}`` (what a device's ``--authority``
names) and a device credential ``{"kind": "macroswarm-credential", "id", "swarm", "serial",
"certificate", "private_key"}`` (hex; mode 0600, refused when others may read it). Private keys
are never logged: the ``repr`` of every object holding one is masked.
"""

from __future__ import annotations

import os
import stat
import time
from pathlib import Path

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from .certificates import (
    AUTHORITY_KIND,
    CERT_DOMAIN,
    CERT_MAGIC,
    CREDENTIAL_KIND,
    CRL_DOMAIN,
    CRL_MAGIC,
    MAX_CERT_BYTES,
    MAX_CRL_BYTES,
    MAX_PROGRAMS,
    MAX_REVOKED,
    Authority,
    Certificate,
    IdentityError,
    RevocationList,
    read_json,
    utc_text,
)

__all__ = [
    "AUTHORITY_KIND",
    "CERT_DOMAIN",
    "CERT_MAGIC",
    "CREDENTIAL_KIND",
    "CRL_DOMAIN",
    "CRL_MAGIC",
    "MAX_CERT_BYTES",
    "MAX_CRL_BYTES",
    "MAX_PROGRAMS",
    "MAX_REVOKED",
    "Authority",
    "Certificate",
    "Credential",
    "Identity",
    "IdentityError",
    "RevocationList",
    "check_credential",
]


class Credential:
    """A device's identity: its certificate and its Ed25519 private key (``repr`` masked)."""

    __slots__ = ("_key", "certificate")

    def __init__(self, certificate: Certificate, private_key: Ed25519PrivateKey) -> None:
        if private_key.public_key().public_bytes_raw() != certificate.public_key:
            raise IdentityError(
                f"the private key does not belong to the certificate of device "
                f"{certificate.device} (a corrupt or mixed-up credential)"
            )
        self.certificate = certificate
        self._key = private_key

    def __repr__(self) -> str:
        c = self.certificate
        return f"Credential(device={c.device}, swarm={c.swarm!r}, serial={c.serial}, key=***)"

    @property
    def id(self) -> int:
        return self.certificate.device

    def sign(self, data: bytes) -> bytes:
        """The 64-byte Ed25519 signature of ``data``."""
        return self._key.sign(data)

    def to_json(self) -> dict[str, object]:
        """The credential file's content (holds the private key: write it 0600)."""
        c = self.certificate
        return {
            "kind": CREDENTIAL_KIND,
            "version": 1,
            "id": c.device,
            "swarm": c.swarm,
            "serial": c.serial,
            "not_after": utc_text(c.not_after),
            "certificate": c.raw.hex(),
            "private_key": self._key.private_bytes_raw().hex(),
        }

    @classmethod
    def load(cls, path: str | os.PathLike[str], authority: Authority) -> Credential:
        """A device credential file, checked against ``authority``.

        Raises:
            IdentityError: missing, readable by others, corrupt, or not issued by this
                authority (the validity window and revocation are checked by
                :func:`check_credential`).
        """
        p = Path(path)
        if p.is_file() and os.name == "posix":
            mode = stat.S_IMODE(p.stat().st_mode)
            if mode & 0o077:
                raise IdentityError(
                    f"--credential {str(p)!r} can be read by other users (mode {mode:04o}): "
                    f"it holds the device's private key; run chmod 600 {str(p)!r}"
                )
        data = read_json(p, CREDENTIAL_KIND, "--credential", "a file of macroswarm keys issue")
        try:
            cert = Certificate.parse(bytes.fromhex(data["certificate"]))
            key = Ed25519PrivateKey.from_private_bytes(bytes.fromhex(data["private_key"]))
        except (KeyError, ValueError, TypeError) as e:
            raise IdentityError(
                f"--credential {str(p)!r} is corrupt ({e}); issue a new one: "
                "macroswarm keys issue DIR --id N"
            ) from None
        try:
            cert.verify(authority)
            return cls(cert, key)
        except IdentityError as e:
            raise IdentityError(f"--credential {str(p)!r}: {e}") from None


def check_credential(
    credential: Credential,
    *,
    device: int,
    swarm: str,
    revocations: RevocationList | None = None,
    now: float | None = None,
) -> None:
    """Raise IdentityError unless ``credential`` may run as ``device`` in ``swarm`` now."""
    c = credential.certificate
    if c.device != device:
        raise IdentityError(
            f"the credential is for device {c.device}, not --id {device}: give --id {c.device} "
            "or the credential issued for this id"
        )
    if c.swarm != swarm:
        raise IdentityError(
            f"the credential is for swarm {c.swarm!r}, not {swarm!r}: give --swarm {c.swarm} or "
            "a credential of this swarm's authority"
        )
    problem = c.problem(time.time() if now is None else now)
    if problem:
        raise IdentityError(
            f"the credential of device {c.device} is {problem}; issue a new one: "
            f"macroswarm keys issue DIR --id {c.device}"
        )
    if revocations is not None and c.serial in revocations.serials:
        raise IdentityError(
            f"the credential of device {c.device} (serial {c.serial}) is revoked (revocation "
            f"list #{revocations.sequence}); issue a new one: macroswarm keys issue DIR "
            f"--id {c.device}"
        )


class Identity:
    """What a device with an identity needs: its credential, the authority, the revocations.

    Args:
        credential: the device's certificate and key.
        authority: the swarm's trust anchor.
        revocations: the newest revocation list known (None: none yet); replaced by newer
            ones heard from peers (:meth:`adopt`).
    """

    def __init__(
        self,
        credential: Credential,
        authority: Authority,
        revocations: RevocationList | None = None,
    ) -> None:
        credential.certificate.verify(authority)
        if revocations is not None:
            revocations.verify(authority)
        self.credential, self.authority, self.revocations = credential, authority, revocations

    def __repr__(self) -> str:
        return f"Identity({self.credential!r}, swarm={self.authority.swarm!r})"

    @property
    def swarm(self) -> str:
        return self.authority.swarm

    @property
    def revoked(self) -> frozenset[int]:
        return frozenset() if self.revocations is None else self.revocations.serials

    def adopt(self, raw: bytes) -> str:
        """Take the list in ``raw`` if it is newer and signed by the authority.

        Returns ``"adopted"``, ``"known"`` (the same or an older list: nothing to do) or
        ``"invalid"`` (corrupt, another swarm's, or not signed by the authority)."""
        if self.revocations is not None and raw == self.revocations.raw:
            return "known"  # the list every peer gossips: no signature to check
        try:
            crl = RevocationList.parse(raw)
        except IdentityError:
            return "invalid"
        if self.revocations is not None and crl.sequence <= self.revocations.sequence:
            return "known"
        try:
            crl.verify(self.authority)
        except IdentityError:
            return "invalid"
        self.revocations = crl
        return "adopted"
