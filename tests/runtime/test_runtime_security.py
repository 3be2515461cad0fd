"""Authentication: a peer without the key changes nothing; every bad message is counted."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from swarm_helpers import dijkstra, loopback_swarm, run_async

from macroswarm.runtime import (
    Device,
    DuplicateIdError,
    SimulatedBody,
    SwarmKey,
    SwarmKeyError,
    demo,
)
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
    captured = spy.drain()
    payload = lie(devs[8])
    other_key = SwarmKey(b"x" * 32)
    rng = np.random.default_rng(0)
    for r in range(30):
        now = clock.t
        # claims to be device 8 and a source next to device 7, or a new device 9 by 8
        for sender in (8, 9):
            h = Header(sender, 1, 10**9 + r, now, devs[0].program_hash, (2.0, 2.0, 0.0))
            hub.broadcast(None, unsigned(h, payload))  # no tag
            hub.broadcast(None, seal(other_key, h, payload))  # the wrong key
            bad = Header(sender, 1, 10**9 + r, now, b"\1" * 16, (2.0, 2.0, 0.0))
            hub.broadcast(None, seal(key, bad, payload))  # authentic, another program
        hub.broadcast(None, captured[r % len(captured)])  # a replay
        hub.broadcast(None, rng.bytes(int(rng.integers(0, 120))))  # garbage
        hub.broadcast(None, rng.bytes(5000))  # oversized garbage
        run_async(devs, clock, 1, seed=r)
        np.testing.assert_allclose([d.outputs[0, 0] for d in devs], want, atol=1e-12)
    total = {k: sum(d.guard.dropped[k] for d in devs) for k in devs[0].guard.dropped}
    for kind in ("unsigned", "bad_tag", "other_program", "replayed", "malformed", "oversized"):
        assert total[kind] > 0, kind
    assert total["unsigned"] == total["bad_tag"] == total["other_program"] == 30 * 2 * 9
    assert total["replayed"] == 30 * 9 - 30  # everyone but the replayed device itself
    assert all(d.neighbours == n for d, n in zip(devs, [3, 5, 3, 5, 8, 5, 3, 5, 3], strict=True))
    # the key never reaches a log
    log = RoundLog(tmp_path, 0)
    devs[0].on_round = log
    devs[0].step()
    log.close()
    text = (tmp_path / "device-0.jsonl").read_text()
    assert "k" * 16 not in text and json.loads(text)["counters"]["bad_tag"] > 0


def test_stale_and_future_messages_are_dropped():
    devs, hub, clock, key = loopback_swarm(demo.gradient, [(0, 0), (1, 0)], period=0.1)
    run_async(devs, clock, 3)
    payload = lie(devs[1])
    for ts, rnd in ((clock.t - 10.0, 10**6), (clock.t + 10.0, 10**6 + 1)):
        h = Header(5, 1, rnd, ts, devs[0].program_hash, (0.5, 0.0, 0.0))
        hub.broadcast(None, seal(key, h, payload))
    run_async(devs, clock, 1)
    assert devs[0].guard.dropped["stale"] == 2
    assert devs[0].outputs[0, 0] == 0.0 and devs[1].outputs[0, 0] == 1.0


def test_two_devices_with_the_same_id_are_detected():
    devs, hub, clock, key = loopback_swarm(demo.gradient, [(0, 0), (1, 0)])
    twin = Device(
        1,
        SimulatedBody((2, 0), clock=clock),
        demo.gradient,
        hub.transport(),
        key,
        radius=1.5,
        clock=clock,
    )  # fmt: skip  (a later boot)
    devs[1].step()
    twin.step()  # hears the older device 1: an earlier boot, dropped
    assert twin.guard.dropped["replayed"] == 1
    with pytest.raises(DuplicateIdError, match="another device is running with id 1"):
        devs[1].step()  # the older one hears a later boot of its own id: it stops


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
    msg = genuine.drain()[0]
    rng = np.random.default_rng(1)
    for _ in range(300):  # random bytes, and genuine messages with random bytes flipped
        hub.broadcast(None, rng.bytes(int(rng.integers(0, 200))))
        m = bytearray(msg)
        m[int(rng.integers(0, len(m)))] ^= 1 + int(rng.integers(0, 255))
        hub.broadcast(None, bytes(m))
        hub.broadcast(None, msg[: int(rng.integers(0, len(msg)))])
    t0 = time.perf_counter()
    run_async(devs, clock, 1)
    assert time.perf_counter() - t0 < 5.0
    assert devs[1].outputs["distance"][0, 0] == 1.0
    dropped = devs[0].guard.dropped
    assert sum(dropped.values()) == 900 and dropped["bad_tag"] > 0 and dropped["oversized"] > 0
