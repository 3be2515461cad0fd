"""Shared-key mode: a peer without the key changes nothing; every bad message is counted; the
issue-39 attacks (a kill switch, silencing, impersonation by channel, NaN, replay after a
restart, two swarms) fail."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from swarm_helpers import Clock, dijkstra, loopback_swarm, run_async

from macroswarm.runtime import (
    Device,
    DuplicateIdError,
    LoopbackHub,
    SimulatedBody,
    SwarmKey,
    SwarmKeyError,
    demo,
)
from macroswarm.runtime.guard import DUPLICATE_SECONDS
from macroswarm.runtime.log import RoundLog
from macroswarm.runtime.security import KEY_ENV, Header, seal, unsigned
from macroswarm.sim import Network


def lie(dev: Device) -> bytes:
    """A payload in ``dev``'s layout saying "distance 0" (a fake source) on every path."""
    fake = {p: (tuple(np.zeros_like(v) for v in vals), m) for p, (vals, m) in dev.export.items()}
    return dev.layout.encode(fake)


def test_a_rogue_without_the_key_changes_no_output_and_is_counted(tmp_path):
    pos = Network.grid(3, 3).positions[0]
    devs, hub, clock, key = loopback_swarm(demo.gradient, pos)
    run_async(devs, clock, 10)
    want = dijkstra(pos, 1.5)
    # capture genuine messages to replay them later
    spy = hub.transport()
    run_async(devs, clock, 1)
    captured = spy.drain()  # (channel, message) pairs
    payload = lie(devs[8])
    other_key = SwarmKey(b"x" * 32)
    rng = np.random.default_rng(0)
    for r in range(30):
        now = clock.t
        # claims to be device 8 and a source next to device 7, or a new device 9 by 8
        for sender in (8, 9):
            h = Header(sender, 1, 10**9 + r, now, devs[0].program_hash, (2.0, 2.0, 0.0))
            hub.broadcast(None, unsigned(h, payload), sender)  # no tag
            hub.broadcast(None, seal(other_key, h, payload), sender)  # the wrong key
            bad = Header(sender, 1, 10**9 + r, now, b"\1" * 16, (2.0, 2.0, 0.0))
            hub.broadcast(None, seal(key, bad, payload), sender)  # authentic, another program
        hub.broadcast(None, *captured[r % len(captured)][::-1])  # a replay, on its channel
        hub.broadcast(None, rng.bytes(int(rng.integers(0, 120))))  # garbage
        hub.broadcast(None, rng.bytes(5000))  # oversized garbage
        run_async(devs, clock, 1, seed=r)
        np.testing.assert_allclose([d.outputs[0, 0] for d in devs], want, atol=1e-12)
    total = {k: sum(d.guard.dropped[k] for d in devs) for k in devs[0].guard.dropped}
    for kind in ("unsigned", "bad_tag", "other_program", "replayed", "malformed", "oversized"):
        assert total[kind] > 0, kind
    assert total["unsigned"] == 30 * 2 * 9
    # past the channel check, only the devices that could have (2, 2) as a neighbour (4, 5, 7,
    # 8) check a message any further: the other five skip it unchecked, as "far"
    assert total["bad_tag"] == total["other_program"] == 30 * 2 * 4
    assert sum(d.guard.far for d in devs) >= 30 * 3 * 5
    near = [3, 5, 3, 5, 8, 5, 3, 5, 3]  # a replay is checked by the sender's neighbours
    assert total["replayed"] == sum(near[captured[r % len(captured)][0]] for r in range(30))
    assert all(d.neighbours == n for d, n in zip(devs, near, strict=True))
    # the key never reaches a log
    log = RoundLog(tmp_path, 4)
    devs[4].on_round = log
    devs[4].step()
    log.close()
    text = (tmp_path / "device-4.jsonl").read_text()
    assert "k" * 16 not in text and json.loads(text)["counters"]["bad_tag"] > 0


def test_stale_and_future_messages_are_dropped():
    devs, hub, clock, key = loopback_swarm(demo.gradient, [(0, 0), (1, 0)], period=0.1)
    run_async(devs, clock, 3)
    payload = lie(devs[1])
    for ts, rnd in ((clock.t - 10.0, 10**6), (clock.t + 10.0, 10**6 + 1)):
        h = Header(5, 1, rnd, ts, devs[0].program_hash, (0.5, 0.0, 0.0))
        hub.broadcast(None, seal(key, h, payload), 5)
    run_async(devs, clock, 1)
    assert devs[0].guard.dropped["stale"] == 2
    assert devs[0].outputs[0, 0] == 0.0 and devs[1].outputs[0, 0] == 1.0


def test_one_forged_message_with_my_id_stops_nobody_but_a_sustained_twin_does():
    """The kill switch: one authentic message with the victim's id and a later boot made the
    victim exit. Now it is counted; only a twin heard for DUPLICATE_SECONDS stops the older."""
    devs, hub, clock, key = loopback_swarm(demo.gradient, [(0, 0), (1, 0)])
    run_async(devs, clock, 2)
    payload = lie(devs[1])
    forged = Header(
        1, int(clock.t * 1e6) << 12 | 5, 0, clock.t, devs[1].program_hash, (1.0, 0.0, 0.0)
    )  # fmt: skip  (a "later boot" of device 1)
    hub.broadcast(None, seal(key, forged, payload), 1)
    run_async(devs, clock, 3)  # no DuplicateIdError
    assert devs[1].guard.dropped["duplicate_id"] == 1 and devs[1].outputs[0, 0] == 1.0
    twin = Device(
        1,
        SimulatedBody((2, 0), clock=clock),
        demo.gradient,
        hub.transport(1),
        key,
        radius=1.5,
        clock=clock,
    )  # fmt: skip  (a real later boot of id 1)
    twin.step()
    devs[1].step()  # hears the twin once: counted, keeps running
    assert devs[1].guard.dropped["duplicate_id"] == 2
    with pytest.raises(DuplicateIdError, match="another device is running with id 1"):
        for _ in range(30):  # 0.1 s a round: sustained for 2 s
            clock.t += 0.1
            twin.step()
            devs[1].step()
    assert clock.t - 1000.0 >= DUPLICATE_SECONDS
    assert twin.guard.dropped["replayed"] > 0  # the twin drops the older boot's messages


def test_an_epoch_from_the_future_cannot_silence_a_device():
    """The silencing: epoch 2**64 - 1 for an id made every receiver drop that device's genuine
    messages as replayed, for good. Now an epoch beyond the receiver's clock is stale."""
    devs, hub, clock, key = loopback_swarm(demo.gradient, [(0, 0), (1, 0), (2, 0)])
    run_async(devs, clock, 3)
    h = Header(1, 2**64 - 1, 2**64 - 1, clock.t, devs[0].program_hash, (1.0, 0.0, 0.0))
    hub.broadcast(None, seal(key, h, lie(devs[1])), 1)
    # and a key holder's "later boot" of device 1 (an epoch at the receivers' clock): it joins
    # device 1's live boots, it does not end the genuine one
    later = Header(1, int(clock.t * 1e6) << 12 | 9, 0, clock.t, devs[0].program_hash,
                   (1.0, 0.0, 0.0))  # fmt: skip
    hub.broadcast(None, seal(key, later, lie(devs[1])), 1)
    run_async(devs, clock, 10)  # 0.3 s: less than the retention, the forged boot lingers
    assert devs[0].guard.dropped["stale"] == 1 and devs[2].guard.dropped["stale"] == 1
    assert devs[0].guard.dropped["replayed"] == devs[2].guard.dropped["replayed"] == 0
    assert [d.outputs[0, 0] for d in devs] == [0.0, 1.0, 2.0]
    assert devs[2].neighbours == 1  # still hears device 1


def test_the_channel_must_name_the_signed_sender():
    """Impersonation: ``export/<id>`` was never compared with the header's sender."""
    devs, hub, clock, key = loopback_swarm(demo.gradient, [(0, 0), (1, 0)])
    run_async(devs, clock, 2)
    h = Header(0, 1, 10**6, clock.t, devs[1].program_hash, (0.0, 0.0, 0.0))
    hub.broadcast(None, seal(key, h, lie(devs[1])), 7)  # device 0's header on export/7
    run_async(devs, clock, 1)
    assert devs[1].guard.dropped["wrong_key"] == 1 and devs[1].guard.accepted > 0


@pytest.mark.parametrize(
    ("position", "value"),
    [((0.5, 0.0, 0.0), np.nan), ((1e308, 0.0, 0.0), 0.0), ((0.5, np.inf, 0.0), 0.0)],
)
def test_nan_values_and_absurd_positions_never_reach_a_program(position, value):
    devs, hub, clock, key = loopback_swarm(demo.gradient, [(0, 0), (1, 0)], radius=None)
    run_async(devs, clock, 2)
    fake = {p: (tuple(np.full_like(v, value) for v in vals), m)
            for p, (vals, m) in devs[1].export.items()}  # fmt: skip
    h = Header(9, 1, 1, clock.t, devs[1].program_hash, position)
    hub.broadcast(None, seal(key, h, devs[1].layout.encode(fake)), 9)
    run_async(devs, clock, 1)
    assert devs[1].guard.dropped["bad_value"] == 1
    assert devs[1].outputs[0, 0] == 1.0 and devs[1].neighbours == 1


def test_an_infinite_distance_is_a_value_and_is_accepted():
    """±inf is the language's "no value" (an unreachable gradient): accepted, unlike NaN."""
    from macroswarm.core import mid
    from macroswarm.lib import gradient

    def no_source():
        return gradient(mid() == 99)

    devs, hub, clock, key = loopback_swarm(no_source, [(5, 0), (6, 0)])
    run_async(devs, clock, 3)
    assert [d.outputs[0, 0] for d in devs] == [np.inf, np.inf]
    assert all(d.guard.accepted > 0 and d.guard.dropped["bad_value"] == 0 for d in devs)


def test_a_restarted_receiver_refuses_what_was_sent_before_it_started():
    """A receiver that had just restarted accepted a replay up to the retention old."""
    devs, hub, clock, key = loopback_swarm(demo.gradient, [(0, 0), (1, 0)], retention=30.0)
    run_async(devs, clock, 3)
    spy = hub.transport()
    devs[0].step()
    recorded = spy.drain()  # device 0's last message
    devs[0].transport.close()  # device 0 stops for good
    clock.t += 1.0
    devs[1].transport.close()  # device 1 restarts, 1 s later (well within the retention)
    devs[1] = Device(1, SimulatedBody((1, 0), clock=clock), demo.gradient, hub.transport(1),
                     key, radius=1.5, retention=30.0, clock=clock)  # fmt: skip
    for channel, m in recorded:
        hub.broadcast(None, m, channel)
    clock.t += 0.1
    devs[1].step()
    assert devs[1].guard.dropped["stale"] == 1 and devs[1].guard.accepted == 0
    assert devs[1].neighbours == 0 and devs[1].outputs[0, 0] == np.inf


def test_two_swarms_sharing_a_key_and_a_program_do_not_mix():
    """The swarm name was not covered by the tag."""
    clock, hub, key = Clock(), LoopbackHub(), SwarmKey(b"k" * 32)
    devs = [Device(i, SimulatedBody((i, 0), clock=clock), demo.gradient, hub.transport(i), key,
                   radius=1.5, clock=clock, swarm=s)
            for i, s in enumerate(["red", "red", "blue"])]  # fmt: skip
    run_async(devs, clock, 5)
    assert [d.outputs[0, 0] for d in devs] == [0.0, 1.0, np.inf]
    assert devs[2].guard.accepted == 0 and devs[2].guard.dropped["bad_tag"] > 0
    assert devs[1].neighbours == 1  # only device 0: blue's device 2 is not heard


def test_the_swarm_key_from_a_file_or_the_environment(tmp_path, monkeypatch):
    f = tmp_path / "swarm.key"
    f.write_text("  s3cret-s3cret-s3cret  \n")
    k = SwarmKey.load(f)
    assert repr(k) == "SwarmKey(***)" and "s3cret" not in repr(k)
    assert k.tag(b"x") == SwarmKey(b"s3cret-s3cret-s3cret").tag(b"x")
    with pytest.raises(SwarmKeyError, match="does not exist"):
        SwarmKey.load(tmp_path / "missing.key")
    (tmp_path / "empty.key").write_text("\n")
    with pytest.raises(SwarmKeyError, match="is empty"):
        SwarmKey.load(tmp_path / "empty.key")
    (tmp_path / "short.key").write_text("abc")
    with pytest.raises(SwarmKeyError, match="at least 16 bytes"):
        SwarmKey.load(tmp_path / "short.key")
    monkeypatch.delenv(KEY_ENV, raising=False)
    with pytest.raises(SwarmKeyError, match=KEY_ENV):
        SwarmKey.load()
    monkeypatch.setenv(KEY_ENV, "from-the-environment")
    assert SwarmKey.load().tag(b"y") == SwarmKey(b"from-the-environment").tag(b"y")


def test_garbage_never_crashes_a_device():
    devs, hub, clock, key = loopback_swarm(demo.gradient_broadcast, [(0, 0), (1, 0)])
    run_async(devs, clock, 2)
    genuine = hub.transport()
    run_async(devs, clock, 1)
    channel, msg = genuine.drain()[0]
    rng = np.random.default_rng(1)
    for _ in range(300):  # random bytes, and genuine messages with random bytes flipped
        hub.broadcast(None, rng.bytes(int(rng.integers(0, 200))))
        m = bytearray(msg)
        m[int(rng.integers(0, len(m)))] ^= 1 + int(rng.integers(0, 255))
        hub.broadcast(None, bytes(m), channel)
        hub.broadcast(None, msg[: int(rng.integers(0, len(msg)))], channel)
    t0 = time.perf_counter()
    run_async(devs, clock, 1)
    assert time.perf_counter() - t0 < 5.0
    assert devs[1].outputs["distance"][0, 0] == 1.0
    dropped = devs[0].guard.dropped
    assert sum(dropped.values()) == 900 and dropped["bad_tag"] > 0 and dropped["oversized"] > 0
