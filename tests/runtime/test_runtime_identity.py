"""Identity mode on the in-memory loopback: a rogue holding one device's credential cannot act
as another device, stop or silence anyone; revocations spread by gossip; twins never stop."""

from __future__ import annotations

import numpy as np
import pytest
from swarm_helpers import Clock, dijkstra, identities, identity_swarm, run_async

from macroswarm.runtime import Device, LoopbackHub, SimulatedBody, demo
from macroswarm.runtime.authority import AuthorityDir
from macroswarm.runtime.identity import Identity, IdentityError
from macroswarm.runtime.security import CERT_LEN, ED25519, MAGIC, Header, seal, signed_bytes
from macroswarm.runtime.transport import NO_ID
from macroswarm.sim import Network

POS = Network.grid(3, 3).positions[0]
NEAR = [3, 5, 3, 5, 8, 5, 3, 5, 3]


def lie(dev: Device) -> bytes:
    """A payload in ``dev``'s layout saying "distance 0" (a fake source)."""
    fake = {p: (tuple(np.zeros_like(v) for v in vals), m) for p, (vals, m) in dev.export.items()}
    return dev.layout.encode(fake)


def forged(signer: Identity, cert: bytes, head: Header, payload: bytes) -> bytes:
    """A message carrying ``cert`` (any bytes), signed with ``signer``'s key."""
    start = MAGIC + bytes([ED25519])
    rest = CERT_LEN.pack(len(cert)) + cert + head.pack() + payload
    return start + signer.credential.sign(signed_bytes("default", start, rest)) + rest


def total(devs, reason: str) -> int:
    return sum(d.guard.dropped[reason] for d in devs)


def test_an_identity_swarm_matches_dijkstra_and_the_simulator(tmp_path):
    ref = Network(POS, 1.5).run(demo.gradient_broadcast, rounds=30).outputs
    devs, _, clock, _ = identity_swarm(demo.gradient_broadcast, POS, tmp_path / "ca")
    run_async(devs, clock, 25, seed=3)
    d = np.array([dv.outputs["distance"][0, 0] for dv in devs])
    np.testing.assert_allclose(d, dijkstra(POS, 1.5), atol=1e-12)
    np.testing.assert_array_equal([dv.outputs["value"][0, 0] for dv in devs], ref["value"][0])
    assert [dv.neighbours for dv in devs] == NEAR
    assert sum(sum(dv.guard.dropped.values()) for dv in devs) == 0


def test_a_rogue_with_device_5s_credential_cannot_act_as_7_stop_or_silence(tmp_path):
    devs, hub, clock, authority = identity_swarm(demo.gradient, POS, tmp_path / "ca")
    run_async(devs, clock, 10)
    want = dijkstra(POS, 1.5)
    spy = hub.transport()
    run_async(devs, clock, 1)
    cert7 = devs[7].identity.credential.certificate.raw
    rogue = devs[5].identity  # the rogue holds device 5's credential (its key and certificate)
    cert5 = rogue.credential.certificate.raw
    other = identities(tmp_path / "foreign", 8, clock)[1][7]  # another authority's device 7
    fake_id = bytearray(cert5)
    fake_id[12:20] = (7).to_bytes(8, "little", signed=True)  # 5's certificate, edited to say 7
    payload, prog = lie(devs[7]), devs[0].program_hash
    spy.drain()
    for r in range(5):
        now = clock.t
        late = int(now * 1e6) << 12 | 7  # a "later boot", at the receiver's clock
        here = (1.0, 1.0, 0.0)  # the centre: every device could hear it
        as7 = Header(7, late, 10**6 + r, now, prog, here)
        as5 = Header(5, late, 10**6 + r, now, prog, here)
        hub.broadcast(None, seal(rogue, as7, payload), 7)  # 5's certificate, header says 7
        hub.broadcast(None, seal(rogue, as5, payload), 7)  # as 5, on 7's channel
        hub.broadcast(None, forged(rogue, bytes(fake_id), as7, payload), 7)  # edited cert
        hub.broadcast(None, forged(rogue, cert7, as7, payload), 7)  # 7's cert, 5's signature
        hub.broadcast(None, seal(other, as7, payload), 7)  # a foreign authority's 7
        silence7 = Header(7, 2**64 - 1, 2**64 - 1, now, prog, here)
        hub.broadcast(None, seal(rogue, silence7, payload), 7)
        silence5 = Header(5, 2**64 - 1, 2**64 - 1, now, prog, here)
        hub.broadcast(None, seal(rogue, silence5, payload), 5)  # 5's own id, epoch from the future
        nan = {p: (tuple(np.full_like(v, np.nan) for v in vals), m)
               for p, (vals, m) in devs[5].export.items()}  # fmt: skip
        hub.broadcast(None, seal(rogue, as5, devs[5].layout.encode(nan)), 5)  # NaN values
        far = Header(5, late, 10**6 + r, now, prog, (1e308, 1.0, 0.0))
        hub.broadcast(None, seal(rogue, far, payload), 5)  # an absurd position
        # the kill switch, aimed at device 5 itself: its own id from a "later boot"
        devs[5].transport.inbox.put((5, seal(rogue, as5, payload)))
        run_async(devs, clock, 1, seed=r)  # no exception: nobody stops
        np.testing.assert_allclose([d.outputs[0, 0] for d in devs], want, atol=1e-12)
    run_async(devs, clock, 5)
    np.testing.assert_allclose([d.outputs[0, 0] for d in devs], want, atol=1e-12)
    assert [d.neighbours for d in devs] == NEAR  # 5 and 7 still heard by all their neighbours
    others = [d for i, d in enumerate(devs) if i != 5]
    # 5 sweeps x 9 receivers: as 7 with 5's certificate (twice), an edited and a foreign one
    assert total(devs, "bad_certificate") == 5 * 9 * 4
    assert total(devs, "wrong_key") == 5 * 9 and total(devs, "bad_tag") == 5 * 9
    assert total(devs, "stale") == 5 * 9
    # NaN values: 9 receivers; 1e308: 5's neighbours (a row for 5: 1, 2, 4, 7, 8) and 5 itself,
    # the others (0, 3, 6) skip it unchecked, as "far"
    assert total(devs, "bad_value") == 5 * 9 + 5 * 6
    assert [devs[i].guard.far >= 5 for i in (0, 3, 6)] == [True] * 3
    assert devs[5].guard.dropped["duplicate_id"] == 5  # counted; it kept running
    assert all(d.guard.dropped["duplicate_id"] == 0 for d in others)


def test_revocation_spreads_by_gossip_and_drops_the_device_everywhere(tmp_path):
    devs, hub, clock, authority = identity_swarm(demo.gradient, POS, tmp_path / "ca")
    said = []
    devs[5].report = said.append
    run_async(devs, clock, 10)
    first = authority.revocations()  # sequence 1, empty: what keys init wrote
    crl, serials = authority.revoke([5])
    assert crl.sequence == 2 and serials == [devs[5].identity.credential.certificate.serial]
    # a forged newer list (another authority's, sequence 99): not taken, counted
    foreign = AuthorityDir.init(tmp_path / "foreign").sign_revocations(99, frozenset({1, 2}))
    devs[0].transport.inbox.put((NO_ID, foreign.raw))
    run_async(devs, clock, 1)
    assert devs[0].counters()["revocations"] == 0 and devs[0].guard.dropped["bad_tag"] == 1
    devs[0].transport.inbox.put((NO_ID, crl.raw))  # the new list reaches device 0 only
    t0, sweeps = clock.t, 0
    while any(d.counters()["revocations"] != 2 or 5 in d.table.row_of for d in devs[:5] + devs[6:]):
        run_async(devs, clock, 1)
        sweeps += 1
        assert sweeps < 20
    assert clock.t - t0 <= 3 * 9 * 0.01 + 1e-9  # within 3 sweeps: one round per hop
    devs[0].transport.inbox.put((NO_ID, first.raw))  # an older list never replaces a newer one
    run_async(devs, clock, 10)
    assert all(d.counters()["revocations"] == 2 for d in devs)
    others = [i for i in range(9) if i != 5]
    np.testing.assert_allclose(
        [devs[i].outputs[0, 0] for i in others], dijkstra(POS, 1.5, removed=[5])[others]
    )
    assert sum(devs[i].guard.dropped["revoked"] for i in (1, 2, 4, 7, 8)) > 0
    assert [devs[i].neighbours for i in others] == [3, 4, 2, 5, 7, 3, 4, 2]
    assert said and "its own credential is revoked" in said[0]


def test_with_identities_a_twin_is_counted_and_nobody_stops(tmp_path):
    clock = Clock()
    hub = LoopbackHub()
    _, (ident,) = identities(tmp_path / "ca", 1, clock)
    a = Device(0, SimulatedBody((0, 0), clock=clock), demo.gradient, hub.transport(0), ident,
               clock=clock)  # fmt: skip
    clock.t += 0.5
    b = Device(
        0, SimulatedBody((1, 0), clock=clock), demo.gradient, hub.transport(0), ident, clock=clock
    )  # fmt: skip  (the same credential copied onto a second drone)
    for _ in range(40):  # 4 s: in shared-key mode the older one would stop after 2 s
        clock.t += 0.1
        a.step()
        b.step()
    assert a.guard.dropped["duplicate_id"] >= 30 and b.guard.dropped["replayed"] >= 30


def test_receivers_refuse_expired_foreign_and_program_bound_certificates(tmp_path):
    clock = Clock(t=100_000.0)
    hub = LoopbackHub()
    authority, (i0,) = identities(tmp_path / "ca", 1, clock)
    expired, _ = authority.issue(1, days=1.0, not_before=clock.t - 3 * 86400)
    _, foreign = identities(tmp_path / "other", 3, clock)
    a = Device(0, SimulatedBody((0, 0), clock=clock), demo.gradient, hub.transport(0), i0,
               clock=clock)  # fmt: skip
    b = Device(1, SimulatedBody((1, 0), clock=clock), demo.gradient, hub.transport(1),
               Identity(expired, authority.authority), clock=clock)  # fmt: skip
    c = Device(2, SimulatedBody((1, 1), clock=clock), demo.gradient, hub.transport(2),
               foreign[2], clock=clock)  # fmt: skip
    for _ in range(5):
        clock.t += 0.1
        b.step(), c.step(), a.step()
    assert a.neighbours == 0 and a.guard.dropped["bad_certificate"] == 10
    bound, _ = authority.issue(3, programs=[b"\1" * 16], not_before=clock.t - 1)
    with pytest.raises(IdentityError, match="does not allow this program.*--program-hash"):
        Device(3, SimulatedBody((0, 0)), demo.gradient, hub.transport(3),
               Identity(bound, authority.authority), clock=clock)  # fmt: skip
    with pytest.raises(IdentityError, match="is for device 0"):
        Device(4, SimulatedBody((0, 0)), demo.gradient, hub.transport(4), i0, clock=clock)
