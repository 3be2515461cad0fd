"""The swarm authority's folder: ``macroswarm keys init / issue / revoke``.

``keys init DIR`` makes the folder (mode 0700; it must not exist or be empty) with

* ``authority.json`` (0644): the public trust anchor, swarm name and public key (every
  device's ``--authority``);
* ``authority-private.json`` (0600): the authority's Ed25519 private key (keep it off drones);
* ``issued.json`` (0600): every certificate issued: serial, id, validity, programs, file;
* ``revocations.crl`` (0644): the signed revocation list (sequence 1, empty, at first);
* ``devices/device-<id>-<serial>.cred`` (0600): a device credential (``keys issue``).

Every file is written under a temporary name and renamed into place; a file that exists is
never overwritten unless the authority wrote it (``issued.json`` and ``revocations.crl`` are
checked to be its own before they are replaced). Keys are never printed.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from .identity import (
    CERT_DOMAIN,
    CRL_DOMAIN,
    Authority,
    Certificate,
    Credential,
    IdentityError,
    RevocationList,
)

PRIVATE = "authority-private.json"
PUBLIC = "authority.json"
ISSUED = "issued.json"
REVOCATIONS = "revocations.crl"
DEVICES = "devices"
PRIVATE_KIND = "macroswarm-authority-key"
ISSUED_KIND = "macroswarm-issued"
DEFAULT_DAYS = 365.0


def write_file(path: Path, data: bytes, mode: int, *, replace: bool = False) -> None:
    """Write ``data`` to ``path`` whole or not at all (temporary name, then rename).

    Without ``replace`` an existing ``path`` is refused (IdentityError) and left alone.
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)  # the umask may have narrowed it
        if replace:
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)  # fails if path exists: never clobbers
            except FileExistsError:
                raise IdentityError(f"{str(path)!r} exists: it is not overwritten") from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def _json_bytes(obj: Any) -> bytes:
    return (json.dumps(obj, indent=1) + "\n").encode()


class AuthorityDir:
    """An authority folder made by :meth:`init` (the private key held in memory)."""

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)
        priv = self.folder / PRIVATE
        if not priv.is_file():
            raise IdentityError(
                f"{str(self.folder)!r} is not an authority folder (no {PRIVATE}); make one with "
                "macroswarm keys init DIR"
            )
        try:
            data = json.loads(priv.read_text(encoding="utf-8"))
            if data.get("kind") != PRIVATE_KIND:
                raise ValueError("kind")
            self._key = Ed25519PrivateKey.from_private_bytes(bytes.fromhex(data["private_key"]))
            self.swarm = str(data["swarm"])
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            raise IdentityError(f"{str(priv)!r} is corrupt: not an authority key") from None
        self.authority = Authority(self.swarm, self._key.public_key().public_bytes_raw())

    def __repr__(self) -> str:
        return f"AuthorityDir({str(self.folder)!r}, swarm={self.swarm!r}, key=***)"

    # -- making one ------------------------------------------------------------------------------
    @classmethod
    def init(cls, folder: str | os.PathLike[str], swarm: str = "default") -> AuthorityDir:
        """Make a new authority for ``swarm`` in ``folder`` (missing or empty)."""
        f = Path(folder)
        if f.exists() and (not f.is_dir() or any(f.iterdir())):
            raise IdentityError(
                f"{str(f)!r} exists and is not an empty folder: give a new folder for the "
                "authority (nothing there is overwritten)"
            )
        Authority(swarm, bytes(32))  # checks the name
        try:
            f.mkdir(mode=0o700, parents=True, exist_ok=True)
            (f / DEVICES).mkdir(mode=0o700)
        except OSError as e:
            raise IdentityError(f"cannot create {str(f)!r} ({e.strerror or e})") from None
        key = Ed25519PrivateKey.generate()
        private = {"kind": PRIVATE_KIND, "version": 1, "swarm": swarm,
                   "private_key": key.private_bytes_raw().hex()}  # fmt: skip
        write_file(f / PRIVATE, _json_bytes(private), 0o600)
        public = Authority(swarm, key.public_key().public_bytes_raw())
        write_file(f / PUBLIC, _json_bytes(public.to_json()), 0o644)
        issued = {"kind": ISSUED_KIND, "swarm": swarm, "next_serial": 1, "issued": []}
        write_file(f / ISSUED, _json_bytes(issued), 0o600)
        a = cls(f)
        write_file(f / REVOCATIONS, a.sign_revocations(1, frozenset()).raw, 0o644)
        return a

    # -- signing ---------------------------------------------------------------------------------
    def certificate(
        self,
        device: int,
        public_key: bytes,
        *,
        serial: int,
        not_before: float,
        not_after: float,
        programs: Sequence[bytes] = (),
    ) -> Certificate:
        """A certificate signed by this authority (no file written)."""
        body = Certificate.body(
            serial, device, public_key, not_before, not_after, self.swarm, tuple(programs)
        )
        return Certificate.parse(body + self._key.sign(CERT_DOMAIN + body))

    def sign_revocations(self, sequence: int, serials: frozenset[int]) -> RevocationList:
        """A revocation list signed by this authority (no file written)."""
        body = RevocationList.body(sequence, time.time(), self.swarm, serials)
        return RevocationList.parse(body + self._key.sign(CRL_DOMAIN + body))

    def sign_x509(self, builder: Any) -> Any:
        """An X.509 certificate from a ``cryptography`` ``CertificateBuilder``, signed with
        the authority's key (for Zenoh TLS, :mod:`.tls`)."""
        return builder.sign(self._key, None)

    # -- the folder's records --------------------------------------------------------------------
    def issued(self) -> dict[str, Any]:
        """``issued.json`` (checked to be this authority's)."""
        p = self.folder / ISSUED
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            data = None
        if not isinstance(data, dict) or data.get("kind") != ISSUED_KIND:
            raise IdentityError(f"{str(p)!r} is missing or not the authority's record: not used")
        return data

    def revocations(self) -> RevocationList:
        """The folder's current revocation list."""
        return RevocationList.load(self.folder / REVOCATIONS, self.authority)

    def issue(
        self,
        device: int,
        *,
        days: float = DEFAULT_DAYS,
        programs: Sequence[bytes] = (),
        out: str | os.PathLike[str] | None = None,
        not_before: float | None = None,
    ) -> tuple[Credential, Path]:
        """Issue device ``device`` a new key and certificate; write its credential file.

        Args:
            days: validity from now (or from ``not_before``), days.
            programs: the program hashes it may run (none: any).
            out: the credential file (default ``devices/device-<id>-<serial>.cred``; must not
                exist).
        Returns:
            The credential and the file written (mode 0600).
        """
        if not 0 <= device <= 2**63 - 1:
            raise IdentityError(f"--id {device}: a device id is a whole number 0 .. 2**63 - 1")
        if not days > 0:
            raise IdentityError(f"--days {days}: a validity of more than 0 days")
        record = self.issued()
        serial = int(record["next_serial"])
        start = time.time() if not_before is None else float(not_before)
        key = Ed25519PrivateKey.generate()
        cert = self.certificate(
            device, key.public_key().public_bytes_raw(), serial=serial, not_before=start,
            not_after=start + days * 86400.0, programs=programs,
        )  # fmt: skip
        cred = Credential(cert, key)
        path = Path(out) if out else self.folder / DEVICES / f"device-{device}-{serial}.cred"
        if path.exists():
            raise IdentityError(f"{str(path)!r} exists: it is not overwritten; give another --out")
        record["next_serial"] = serial + 1
        record["issued"].append(
            {
                "serial": serial,
                "id": device,
                "not_before": cert.not_before,
                "not_after": cert.not_after,
                "programs": [p.hex() for p in programs],
                "file": str(path),
            }  # fmt: skip
        )
        write_file(self.folder / ISSUED, _json_bytes(record), 0o600, replace=True)
        write_file(path, _json_bytes(cred.to_json()), 0o600)
        return cred, path

    def revoke(self, devices: Iterable[int]) -> tuple[RevocationList, list[int]]:
        """Revoke every certificate issued so far to ``devices``; write the new list.

        Returns the new list (sequence + 1) and the serials it added. A device issued again
        afterwards gets a new serial, which is not revoked."""
        ids = set(devices)
        record = self.issued()
        known = {int(r["id"]) for r in record["issued"]}
        missing = sorted(ids - known)
        if missing:
            raise IdentityError(
                f"--id {missing[0]}: no certificate was issued to this device by this authority"
            )
        old = self.revocations()
        new = {int(r["serial"]) for r in record["issued"] if int(r["id"]) in ids}
        crl = self.sign_revocations(old.sequence + 1, old.serials | new)
        write_file(self.folder / REVOCATIONS, crl.raw, 0o644, replace=True)
        return crl, sorted(new - old.serials)
