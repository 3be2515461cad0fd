"""Zenoh TLS / mTLS certificates from the swarm authority (``macroswarm keys tls``).

The authority's Ed25519 key also signs X.509 certificates: ``tls/ca.pem`` is the authority as a
self-signed CA (written once, reused), ``tls/device-<id>.pem`` and ``tls/device-<id>-key.pem``
(0600) a device's TLS certificate for one address or host name, with its own Ed25519 key
(separate from the key that signs the device's exports), valid for client and server
authentication; ``tls/device-<id>.json5`` a Zenoh configuration that uses them with mutual
authentication (``enable_mtls``) and TLS links only (``transport/link/protocols``: a peer that
has no certificate of this authority, or speaks plain TCP, cannot link), multicast scouting off,
to pass as ``device --zenoh-config`` with ``tls/`` endpoints. The key names are those of
Zenoh 1.x's configuration (``transport/link/tls``).
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from .authority import AuthorityDir, write_file
from .identity import IdentityError

TLS = "tls"


def _name(text: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, text)])


def _ca(authority: AuthorityDir) -> x509.Certificate:
    """The authority's CA certificate (``tls/ca.pem``: read if this authority wrote it)."""
    path = authority.folder / TLS / "ca.pem"
    if path.is_file():
        cert = x509.load_pem_x509_certificate(path.read_bytes())
        mine = authority.authority.public_key
        if cert.public_key().public_bytes_raw() != mine:  # type: ignore[union-attr]
            raise IdentityError(f"{str(path)!r} is not this authority's CA: not used")
        return cert
    now = dt.datetime.now(dt.UTC)
    name = _name(f"macroswarm authority of swarm {authority.swarm}")
    builder = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(authority.authority.key)
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=3650))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(False, False, False, False, False, True, True, False, False),
            critical=True,
        )
    )
    cert = authority.sign_x509(builder)
    write_file(path, cert.public_bytes(serialization.Encoding.PEM), 0o644)
    return cert


def issue_tls(
    authority: AuthorityDir, device: int, host: str, days: float = 365.0
) -> dict[str, Path]:
    """Write device ``device``'s TLS certificate for ``host`` (an IP address or a DNS name),
    its key and a Zenoh configuration; returns their paths (``ca``, ``cert``, ``key``,
    ``config``). Existing device files are not overwritten."""
    folder = authority.folder / TLS
    folder.mkdir(mode=0o700, exist_ok=True)
    ca = _ca(authority)
    try:
        san: x509.GeneralName = x509.IPAddress(ipaddress.ip_address(host))
    except ValueError:
        if not host or any(c in host for c in " /:"):
            raise IdentityError(f"--host {host!r}: give an IP address or a host name") from None
        san = x509.DNSName(host)
    key = Ed25519PrivateKey.generate()
    now = dt.datetime.now(dt.UTC)
    builder = (
        x509.CertificateBuilder()
        .subject_name(_name(f"macroswarm device {device} of swarm {authority.swarm}"))
        .issuer_name(ca.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.SubjectAlternativeName([san]), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.ExtendedKeyUsage(
                [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
            ),
            critical=False,
        )
    )
    cert = authority.sign_x509(builder)
    paths = {
        "ca": folder / "ca.pem",
        "cert": folder / f"device-{device}.pem",
        "key": folder / f"device-{device}-key.pem",
        "config": folder / f"device-{device}.json5",
    }
    for k in ("cert", "key", "config"):
        if paths[k].exists():
            raise IdentityError(f"{str(paths[k])!r} exists: it is not overwritten; remove it")
    pem_key = key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )
    tls = {
        "root_ca_certificate": str(paths["ca"].resolve()),
        "listen_certificate": str(paths["cert"].resolve()),
        "listen_private_key": str(paths["key"].resolve()),
        "connect_certificate": str(paths["cert"].resolve()),
        "connect_private_key": str(paths["key"].resolve()),
        "enable_mtls": True,
    }
    config = {  # TLS links only, no multicast scouting; --listen / --connect add endpoints
        "mode": "peer",
        "listen": {"endpoints": []},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"protocols": ["tls"], "tls": tls}},
    }
    write_file(paths["key"], pem_key, 0o600)
    write_file(paths["cert"], cert.public_bytes(serialization.Encoding.PEM), 0o644)
    write_file(paths["config"], (json.dumps(config, indent=2) + "\n").encode(), 0o644)
    return paths
