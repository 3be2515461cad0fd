"""A receiver's checks: what a device accepts from the network, and why it drops the rest.

:meth:`Guard.check` takes one message (and the sender id its transport channel names, the
Zenoh key expression ``export/<id>``) and returns its header and payload, or drops and counts
it by the first reason that applies, in this order:

* ``oversized``: longer than this program's largest possible message;
* ``malformed``: wrong magic, truncated, wrong payload size, another flags byte;
* ``unsigned``: no tag or signature;
* ``wrong_key``: the channel's id is not the header's sender id;
* ``bad_tag``: the tag / signature does not verify (another key or swarm name, altered, or
  authenticated in the other mode);
* ``bad_certificate`` (identity mode): the certificate is corrupt, not the authority's, for
  another id or swarm, outside its validity window, or does not allow the program;
* ``revoked`` (identity mode): the certificate's serial is on the revocation list;
* ``other_program``: authentic, but another program hash;
* ``bad_value``: a position not finite or beyond :data:`MAX_POSITION` m, a non-finite
  timestamp, a NaN payload value, a boolean byte other than 0 / 1;
* ``replayed``: a round not newer than the last accepted from that sender's boot (or an
  earlier boot of this receiver's own id);
* ``stale``: timestamp older than the retention, more than the skew in the future, older than
  this receiver's boot, or a boot epoch in the future (beyond the skew) or after the timestamp;
* ``duplicate_id``: authentic and fresh, this receiver's own id from a later boot.

A message whose sender could not be a neighbour (``near``, given by the device: it reports a
position beyond the range and is not in the neighbour table) is skipped before its tag or
signature is checked, and counted as ``far``: each device checks only its neighbourhood's
messages, not the whole swarm's.

Payload values may be ±inf (the language's "no value": an unreachable gradient), never NaN.

A duplicate id is reported and counted, never a reason to stop on one message. In the identity
mode nothing else happens (a second holder of an id means a copied credential: revoke it). In
the shared-key mode, :class:`~.security.DuplicateIdError` is raised (the older device stops)
only on sustained evidence: at least :data:`DUPLICATE_MESSAGES` messages of one later boot, with
increasing rounds, over at least :data:`DUPLICATE_SECONDS` s of the receiver's clock.

Revocation lists (``MSR1`` messages, :mod:`.identity`) travel on the same channel; a newer one
signed by the authority replaces the receiver's, and the senders it revokes are reported by
:meth:`Guard.take_revoked`.
"""

from __future__ import annotations

import hmac
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from .codec import Layout
from .identity import CRL_MAGIC, MAX_CERT_BYTES, MAX_CRL_BYTES, Certificate, Identity, IdentityError
from .security import (
    CERT_LEN,
    ED25519,
    HEADER,
    HMAC_SHA256,
    MAGIC,
    SIG_BYTES,
    TAG_BYTES,
    UNSIGNED,
    DuplicateIdError,
    Header,
    SwarmKey,
    signed_bytes,
)

REASONS = (
    "oversized",
    "malformed",
    "unsigned",
    "wrong_key",
    "bad_tag",
    "bad_certificate",
    "revoked",
    "other_program",
    "bad_value",
    "replayed",
    "stale",
    "duplicate_id",
)
MAX_POSITION = 1.0e7
"""The largest |coordinate| accepted in a sender's position, m (10 000 km)."""
DUPLICATE_MESSAGES = 10
DUPLICATE_SECONDS = 2.0
MAX_LIVES = 4
"""Boots of one sender tracked at once: a message of a new boot epoch does not end the others
(one forged "later boot" cannot silence the genuine device); a boot unheard for the retention
is forgotten, and a fresh boot of a restarted device simply joins."""
CERT_CACHE = 4096
"""Verified certificates remembered (by their bytes); the cache is emptied when full."""
_ID_START = 5 + SIG_BYTES  # identity mode: where the certificate length is


class Guard:
    """A receiver's checks, with a counter per reason for dropping.

    Args:
        key: the swarm key (shared-key mode) or the device's identity (identity mode).
        program: the receiver's program hash (16 bytes).
        own_id, own_epoch: the receiver's id and boot epoch (to detect a duplicate id).
        payload_size: the program's payload bytes (exact).
        retention: seconds; an older timestamp is stale.
        max_skew: seconds a timestamp may be in the future (clock skew between devices;
            default: the retention).
        swarm: the swarm's name (covered by every tag and signature).
        boot: this receiver's start time (Unix s): an older message is stale, so a restarted
            receiver accepts no replay of what was sent before it started (None: no bound).
        layout: the program's wire layout, to check payload values (None: not checked).
    """

    def __init__(
        self,
        key: SwarmKey | Identity,
        program: bytes,
        own_id: int,
        own_epoch: int,
        payload_size: int,
        retention: float,
        max_skew: float | None = None,
        *,
        swarm: str = "default",
        boot: float | None = None,
        layout: Layout | None = None,
    ) -> None:
        self.identity = key if isinstance(key, Identity) else None
        self.key = None if self.identity is not None else key
        if self.identity is not None and self.identity.swarm != swarm:
            raise ValueError(f"the identity is for swarm {self.identity.swarm!r}, not {swarm!r}")
        self.mode = ED25519 if self.identity is not None else HMAC_SHA256
        self.program, self.swarm = program, swarm
        self.own_id, self.own_epoch = own_id, own_epoch
        self.payload_size = payload_size
        auth = 2 + SIG_BYTES + MAX_CERT_BYTES if self.identity is not None else TAG_BYTES
        self.max_bytes = 5 + auth + HEADER.size + payload_size
        self.retention = retention
        self.max_skew = retention if max_skew is None else max_skew
        self.boot = boot
        self.dropped = dict.fromkeys(REASONS, 0)
        self.accepted = 0
        self.echoes = 0  # the device's own messages heard back (not counted as drops)
        self.lists_adopted = 0
        self.far = 0  # messages skipped unchecked: from beyond the range, not a neighbour
        # sender -> {boot epoch: (last round accepted, receiver time of it)}: the live boots
        self.last: dict[int, dict[int, tuple[int, float]]] = {}
        self.serial_of: dict[int, int] = {}  # sender -> serial of its accepted certificate
        self._certs: dict[bytes, tuple[Certificate, Ed25519PublicKey]] = {}
        self._twin: list | None = None  # shared-key duplicate evidence: epoch, t0, n, round
        self._revoked: list[int] = []
        self._floats: list[str] = []
        self._bools: list[str] = []
        self._dtype = None
        if layout is not None and layout.size:
            self._dtype = layout.dtype
            fields: Any = layout.dtype.fields or {}
            for name in layout.dtype.names or ():
                kind = fields[name][0].base.kind
                (self._floats if kind == "f" else self._bools if kind == "b" else []).append(name)

    def check(
        self,
        msg: bytes,
        now: float,
        key_id: int | None = None,
        near: Callable[[int, float, float, float], bool] | None = None,
    ) -> tuple[Header, bytes] | None:
        """``(header, payload)`` of an acceptable message, else None (and a count).

        Args:
            msg: the message's bytes.
            now: the receiver's clock, Unix s.
            key_id: the sender id the channel names (None: the transport cannot tell).
            near: ``near(sender, x, y, z)``, whether a sender reporting that position could be
                a neighbour; a message that could not is skipped before its authentication
                (counted as ``far``, not as dropped). None: every message is checked.
        Raises:
            DuplicateIdError: shared-key mode, sustained evidence of a second device with
                this receiver's id (see the module docstring).
        """
        reason = self._reason(msg, now, key_id, near)
        if reason == "far":
            self.far += 1
            return None
        if reason in ("own", "list"):
            self.echoes += reason == "own"
            return None
        if isinstance(reason, str):
            self.dropped[reason] += 1
            return None
        self.accepted += 1
        return reason

    def take_revoked(self) -> list[int]:
        """The senders revoked by lists adopted since the last call (to forget them now)."""
        out, self._revoked = self._revoked, []
        return out

    # -- the checks --------------------------------------------------------------------------------
    def _reason(
        self, msg: bytes, now: float, key_id: int | None, near: Any = None
    ) -> str | tuple[Header, bytes]:
        if msg[:4] == CRL_MAGIC:
            return self._revocations(msg)
        if len(msg) > self.max_bytes:
            return "oversized"
        if len(msg) < 5 or msg[:4] != MAGIC:
            return "malformed"
        flags = msg[4]
        if flags == UNSIGNED:
            return "unsigned"
        if flags not in (HMAC_SHA256, ED25519):
            return "malformed"
        if flags == HMAC_SHA256:
            off = 5 + TAG_BYTES
        else:
            if len(msg) < _ID_START + CERT_LEN.size:
                return "malformed"
            off = _ID_START + CERT_LEN.size + CERT_LEN.unpack_from(msg, _ID_START)[0]
        if len(msg) < off + HEADER.size:
            return "malformed"
        sender, epoch, rnd, ts, prog, x, y, z = HEADER.unpack_from(msg, off)
        payload = msg[off + HEADER.size :]
        if len(payload) != self.payload_size:
            return "malformed"
        if key_id is not None and key_id != sender:
            return "wrong_key"
        if near is not None and sender != self.own_id and not near(sender, x, y, z):
            return "far"  # it could not be a neighbour: not worth a signature check
        if flags != self.mode:
            return "bad_tag"
        cert = None
        if flags == HMAC_SHA256:
            tag = msg[5:off]
            want = self.key.tag(signed_bytes(self.swarm, msg[:5], msg[off:]))  # type: ignore[union-attr]
            if not hmac.compare_digest(tag, want):
                return "bad_tag"
        else:
            got = self._certificate(msg[_ID_START + CERT_LEN.size : off], sender, now)
            if isinstance(got, str):
                return got
            cert, pub = got
            try:
                pub.verify(msg[5:_ID_START], signed_bytes(self.swarm, msg[:5], msg[_ID_START:]))
            except InvalidSignature:
                return "bad_tag"
        if prog != self.program:
            return "other_program"
        if cert is not None and not cert.allows(prog):
            return "bad_certificate"
        if not (
            math.isfinite(ts)
            and all(math.isfinite(v) and abs(v) <= MAX_POSITION for v in (x, y, z))
            and self._values_ok(payload)
        ):
            return "bad_value"
        if sender == self.own_id:
            if epoch == self.own_epoch:
                return "own"  # my own message, delivered back to me
            if epoch < self.own_epoch:
                return "replayed"  # a previous life of this device (or an older twin)
        lives = self.last.get(sender)
        if lives:  # boots not heard for the retention are over: their messages are stale
            for e in [e for e, (_, t) in lives.items() if now - t > self.retention]:
                del lives[e]
            seen = lives.get(epoch)
            if seen is not None and rnd <= seen[0]:
                return "replayed"
        if ts < now - self.retention or ts > now + self.max_skew:
            return "stale"
        if self.boot is not None and ts < self.boot:
            return "stale"  # sent before this receiver started: a replay after a restart
        started = (epoch >> 12) / 1e6  # the sender's boot time, s
        if started > now + self.max_skew or ts < started - self.max_skew:
            return "stale"  # a boot epoch from the future (or after its own message)
        if sender == self.own_id:
            self._duplicate(sender, epoch, rnd, ts, now)
            return "duplicate_id"
        lives = self.last.setdefault(sender, {})
        if epoch not in lives and len(lives) >= MAX_LIVES:
            del lives[min(lives, key=lambda e: lives[e][1])]
        lives[epoch] = (rnd, now)
        if cert is not None:
            self.serial_of[sender] = cert.serial
        return Header(sender, epoch, rnd, ts, prog, (x, y, z)), payload

    def _certificate(
        self, raw: bytes, sender: int, now: float
    ) -> str | tuple[Certificate, Ed25519PublicKey]:
        """The verified certificate of a message (cached by its bytes), or a reason."""
        assert self.identity is not None
        entry = self._certs.get(raw)
        if entry is None:
            try:
                c = Certificate.parse(raw)
                if c.device != sender or c.swarm != self.swarm:
                    return "bad_certificate"
                c.verify(self.identity.authority)
            except IdentityError:
                return "bad_certificate"
            if len(self._certs) >= CERT_CACHE:
                self._certs.clear()
            entry = self._certs[raw] = (c, Ed25519PublicKey.from_public_bytes(c.public_key))
        c = entry[0]
        if c.device != sender:
            return "bad_certificate"
        if c.serial in self.identity.revoked:
            return "revoked"
        if c.problem(now, self.max_skew):
            return "bad_certificate"
        return entry

    def _values_ok(self, payload: bytes) -> bool:
        if self._dtype is None:
            return True
        rec = np.frombuffer(payload, self._dtype, count=1)
        if any(np.isnan(rec[f]).any() for f in self._floats):
            return False
        return not any((rec[f].view(np.uint8) > 1).any() for f in self._bools)

    def _duplicate(self, sender: int, epoch: int, rnd: int, ts: float, now: float) -> None:
        if self.identity is not None:
            return  # reported and counted only: nobody else can sign as this id
        t = self._twin
        if t is None or t[0] != epoch:
            self._twin = [epoch, now, 1, rnd]
            return
        if rnd <= t[3]:
            return
        t[2] += 1
        t[3] = rnd
        if t[2] >= DUPLICATE_MESSAGES and now - t[1] >= DUPLICATE_SECONDS:
            raise DuplicateIdError(
                f"another device is running with id {sender} (a later boot, heard "
                f"{t[2]} times over {now - t[1]:.1f} s, last at {ts:.3f}); give every device a "
                "unique --id"
            )

    def _revocations(self, msg: bytes) -> str:
        if self.identity is None or len(msg) > MAX_CRL_BYTES:
            return "malformed" if self.identity is None else "oversized"
        status = self.identity.adopt(msg)
        if status == "invalid":
            return "bad_tag"
        if status == "adopted":
            self.lists_adopted += 1
            revoked = self.identity.revoked
            gone = [s for s, serial in self.serial_of.items() if serial in revoked]
            for s in gone:
                del self.serial_of[s]
            self._revoked += gone
        return "list"

    def counters(self) -> dict[str, int]:
        """``accepted``, the dropped messages by reason, ``far`` (skipped: from beyond the
        range) and ``revocations``: the sequence number of the revocation list held (0: none)."""
        crl = self.identity.revocations if self.identity is not None else None
        seq = 0 if crl is None else crl.sequence
        return {"accepted": self.accepted, **self.dropped, "far": self.far, "revocations": seq}
