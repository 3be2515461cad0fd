"""How many messages one device can check per second: shared key (HMAC-SHA256) vs identities
(Ed25519), issue 39's item 5.

One thread, one core: the raw primitives (an HMAC-SHA256 tag and compare; an Ed25519
signature verification and signing, with the ``cryptography`` library) and the receiver's whole
check (:class:`macroswarm.runtime.Guard`, every message fresh and accepted) on the messages of
``macroswarm.runtime.demo:gradient_broadcast``, in both modes; the identity mode with the
sender's certificate already verified (the cache) and without (a new certificate each time:
two verifications). Each figure is the best of ``--repeat`` timed passes over ``--messages``
messages.

Usage: ``nice python bench/bench_identity.py [--messages 4000] [--repeat 5]`` (prints a table;
``bench/bench_runtime.py`` runs it and writes it into ``bench/results/runtime.md``).
"""

from __future__ import annotations

import argparse
import hashlib
import hmac
import time
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from macroswarm.runtime import Device, Guard, Identity, LoopbackHub, SimulatedBody, SwarmKey
from macroswarm.runtime.authority import AuthorityDir
from macroswarm.runtime.programs import load
from macroswarm.runtime.security import Header, seal

PROGRAM = "macroswarm.runtime.demo:gradient_broadcast"


def _best(fn: Any, items: Any, repeat: int) -> float:
    """Items per CPU second of ``fn`` over ``items`` (this thread's CPU time, so that other
    jobs on a shared machine do not count), the best of ``repeat`` passes."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.thread_time()
        for x in items:
            fn(x)
        best = min(best, time.thread_time() - t0)
    return len(items) / best


def verify_rates(messages: int = 4000, repeat: int = 5) -> dict[str, Any]:
    """Messages per second of each check (see the module docstring), and the message sizes."""
    prog, desc = load(PROGRAM)
    model = Device(1, SimulatedBody((1, 0)), prog, LoopbackHub().transport(1),
                   SwarmKey.generate(), description=desc)  # fmt: skip
    model.step()
    payload = model.layout.encode(model.export)
    key = SwarmKey(b"k" * 32)
    now = time.time()
    epoch = int(now * 1e6) << 12
    with TemporaryDirectory() as tmp:
        ca = AuthorityDir.init(Path(tmp) / "ca")
        ident = Identity(ca.issue(1)[0], ca.authority)
        mine = Identity(ca.issue(0)[0], ca.authority)
        fresh_certs = [ca.issue(1, out=Path(tmp) / f"c{i}.cred")[0] for i in range(200)]
    heads = [Header(1, epoch, r, now, model.program_hash, (1.0, 0.0, 0.0)) for r in range(messages)]
    shared = [seal(key, h, payload) for h in heads]
    signed = [seal(ident, h, payload) for h in heads]
    # a new certificate on each message: the receiver verifies it too (no cache hit)
    uncached = [
        seal(Identity(c, ca.authority), h, payload)
        for c, h in zip(fresh_certs, heads, strict=False)
    ]  # fmt: skip  (200 messages)

    def guard(k: Any) -> Guard:
        return Guard(k, model.program_hash, 0, 1, model.layout.size, 60.0, layout=model.layout)

    tag_key = b"k" * 32
    data = shared[0][37:]
    out = {
        "hmac_sha256_tag_and_compare": _best(
            lambda m: hmac.compare_digest(
                m[5:37], hmac.new(tag_key, m[:5] + m[37:], hashlib.sha256).digest()
            ),
            shared,
            repeat,
        ),
        "ed25519_sign": _best(ident.credential.sign, [data] * min(messages, 2000), repeat),
    }
    private = Ed25519PrivateKey.generate()
    sig, pub = private.sign(data), private.public_key()
    out["ed25519_verify"] = _best(
        lambda _: pub.verify(sig, data), range(min(messages, 2000)), repeat
    )
    for name, msgs, k in (
        ("guard_shared_key", shared, key),
        ("guard_identity_cached_certificate", signed, mine),
        ("guard_identity_new_certificate", uncached, mine),
    ):
        rates = []
        for _ in range(repeat):
            g = guard(k)
            t0 = time.thread_time()
            for m in msgs:
                g.check(m, now, 1)
            rates.append(len(msgs) / (time.thread_time() - t0))
            assert g.accepted == len(msgs), g.counters()
        out[name] = max(rates)
    out["bytes_shared_key"] = len(shared[0])
    out["bytes_identity"] = len(signed[0])
    return out


def table(r: dict[str, Any]) -> str:
    """The results as a markdown table."""
    rows = [
        ("HMAC-SHA256 tag + compare (shared-key primitive)", "hmac_sha256_tag_and_compare"),
        ("Ed25519 verify (the identity check's primitive)", "ed25519_verify"),
        ("Ed25519 sign (the sender, once per round)", "ed25519_sign"),
        ("Guard.check, shared key (whole check, accepted)", "guard_shared_key"),
        ("Guard.check, identity, certificate cached", "guard_identity_cached_certificate"),
        ("Guard.check, identity, a new certificate each message", "guard_identity_new_certificate"),
    ]  # fmt: skip
    lines = ["| check, one thread | messages per CPU s | CPU µs each |", "|---|---|---|"]
    lines += [f"| {label} | {r[k]:,.0f} | {1e6 / r[k]:.1f} |" for label, k in rows]
    lines.append(
        f"| message bytes: shared key / identity | {r['bytes_shared_key']} / "
        f"{r['bytes_identity']} | |"
    )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=4000)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    print(table(verify_rates(a.messages, a.repeat)))


if __name__ == "__main__":
    main()
