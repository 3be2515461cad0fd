"""Identity mode with real device processes on loopback Zenoh: issue 39's attacks.

Device 5's drone is captured: its credential is in the rogue's hands (this test process, a Zenoh
peer of its own), and it flies no more. Seven device processes (ids 0..4, 6, 7 of a 2 x 4 grid,
range 1.5 m) each with its own credential serve the tests of this module in order:

1. they converge to the gradient around the hole at 5;
2. holding 5's credential, the rogue cannot make any receiver accept a message as device 7,
   cannot stop 7 (a "later boot" of its id) and cannot silence it (epoch 2**64 - 1);
3. a receiver restarted with a 30 s retention refuses what a killed device sent before it
   started; the killed device, restarted, rejoins;
4. the rogue, still holding a valid credential, lies as device 5 and is believed; once 5 is
   revoked (``keys revoke``, ``keys publish`` to one device), every device drops it and the
   gradient returns.

The fixture waits for every device's first round before a test's clock starts.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
from swarm_helpers import dijkstra, last, wait_for

from macroswarm.runtime import Device, LoopbackHub, SimulatedBody, SwarmKey
from macroswarm.runtime import cli as rcli
from macroswarm.runtime.authority import AuthorityDir
from macroswarm.runtime.identity import Authority, Credential, Identity
from macroswarm.runtime.local import device_command, endpoints, spawn, stop_all
from macroswarm.runtime.programs import load
from macroswarm.runtime.security import CERT_LEN, ED25519, MAGIC, Header, seal, signed_bytes

pytestmark = pytest.mark.zenoh

PROGRAM = "macroswarm.runtime.demo:gradient"
POS = np.array([(i % 4, i // 4, 0.0) for i in range(8)], float)
IDS = [0, 1, 2, 3, 4, 6, 7]  # 5 was captured
NEAR = {0: 2, 1: 4, 2: 4, 3: 3, 4: 2, 6: 4, 7: 3}
WANT = dijkstra(POS, 1.5, removed=[5])
STARTUP = 300.0


def model() -> Device:
    """A device of the same program (same hash and layout), to write payloads with."""
    prog, desc = load(PROGRAM)
    dev = Device(0, SimulatedBody((0, 0)), prog, LoopbackHub().transport(0), SwarmKey.generate(),
                 description=desc)  # fmt: skip
    dev.step()
    return dev


def payload(dev: Device, value: float) -> bytes:
    """``dev``'s export with every value set to ``value`` (0: "I am a source")."""
    fake = {
        p: (tuple(np.full_like(v, value) for v in vals), m) for p, (vals, m) in dev.export.items()
    }
    return dev.layout.encode(fake)


class IdSwarm:
    def __init__(self, tmp: Path) -> None:
        self.tmp, self.logs = tmp, tmp / "logs"
        self.ca = AuthorityDir.init(tmp / "ca")
        self.creds = {i: self.ca.issue(i)[1] for i in range(8)}
        self.eps = endpoints(8)
        self.procs: dict = {}
        self.starts = 0
        for i in IDS:
            self.start(i)

    def start(self, i: int, *extra: str) -> None:
        args = ["--program", PROGRAM, "--position", f"{POS[i, 0]},{POS[i, 1]}", "--range", "1.5",
                "--period", str(0.08 + 0.01 * (i % 3)), "--log", str(self.logs),
                "--credential", str(self.creds[i]),
                "--authority", str(self.tmp / "ca" / "authority.json"), *extra]  # fmt: skip
        err = open(self.tmp / f"stderr-{i}-{self.starts}.txt", "wb")  # noqa: SIM115
        self.starts += 1
        self.procs[i] = spawn(device_command(i, self.eps, args), None, err)
        err.close()

    def rec(self, i: int) -> dict | None:
        return last(self.logs, i)

    def distances(self) -> np.ndarray:
        return np.array([(self.rec(i) or {}).get("outputs", {}).get("value", np.nan) for i in IDS])

    def converged(self) -> bool:
        recs = {i: self.rec(i) for i in IDS}
        return all(r and r["neighbours"] == NEAR[i] for i, r in recs.items()) and np.allclose(
            self.distances(), WANT[IDS], atol=1e-9
        )

    def total(self, reason: str) -> int:
        return sum((self.rec(i) or {"counters": {reason: 0}})["counters"][reason] for i in IDS)


@pytest.fixture(scope="module")
def swarm(tmp_path_factory):
    s = IdSwarm(tmp_path_factory.mktemp("idswarm"))
    try:
        wait_for(lambda: all(s.rec(i) for i in IDS), "every first round", STARTUP)
    except BaseException:
        stop_all(list(s.procs.values()))
        raise
    yield s
    stop_all(list(s.procs.values()))


@pytest.fixture
def rogue(swarm):
    """The rogue's Zenoh session, its Identity (device 5's credential) and what it captured."""
    import zenoh

    from macroswarm.runtime.transport import zenoh_config

    ident = Identity(Credential.load(swarm.creds[5], swarm.ca.authority), swarm.ca.authority)
    session = zenoh.open(zenoh_config(connect=swarm.eps))
    heard: dict[str, list[bytes]] = {}
    sub = session.declare_subscriber(
        "macroswarm/default/export/*",
        lambda s: heard.setdefault(str(s.key_expr), []).append(s.payload.to_bytes()),
    )
    wait_for(lambda: "macroswarm/default/export/7" in heard, "the rogue to hear device 7", 60)
    yield session, ident, heard
    sub.undeclare()
    session.close()


def listener(swarm: IdSwarm, key: str) -> tuple:
    """A new Zenoh session linked to the swarm and what it hears on ``key`` (peers do not
    forward: hearing a device means a direct link to it)."""
    import zenoh

    from macroswarm.runtime.transport import zenoh_config

    session = zenoh.open(zenoh_config(connect=swarm.eps))
    heard: list[bytes] = []
    session.declare_subscriber(key, lambda s: heard.append(s.payload.to_bytes()))
    return session, heard


def test_devices_with_identities_converge_around_the_missing_drone(swarm):
    wait_for(swarm.converged, "the gradient around the hole at 5")
    assert all(swarm.rec(i)["counters"]["accepted"] > 0 for i in IDS)
    assert swarm.total("bad_tag") == swarm.total("bad_certificate") == 0


def put(session, dev: int, msg: bytes) -> None:
    session.put(f"macroswarm/default/export/{dev}", msg)


def test_device_5s_credential_cannot_speak_as_7_stop_or_silence_it(swarm, rogue):
    session, ident, heard = rogue
    m7 = heard["macroswarm/default/export/7"][-1]
    (n,) = CERT_LEN.unpack_from(m7, 69)
    cert7 = m7[71 : 71 + n]  # device 7's genuine certificate, from the wire
    dev = model()
    prog, zero, nan = dev.program_hash, payload(dev, 0.0), payload(dev, np.nan)
    before = {k: swarm.total(k) for k in ("bad_certificate", "wrong_key", "bad_tag", "stale")}
    before["bad_value"] = swarm.total("bad_value")
    for r in range(20):
        now = time.time()
        later = int(now * 1e6) << 12 | 1  # a "later boot": the kill switch of today's runtime
        as7 = Header(7, later, r, now, prog, (3.0, 1.0, 0.0))
        put(session, 7, seal(ident, as7, zero))  # 5's certificate, as 7
        silence = Header(7, 2**64 - 1, 2**64 - 1, now, prog, (3.0, 1.0, 0.0))
        put(session, 7, seal(ident, silence, zero))  # 5's certificate, epoch 2**64 - 1
        put(session, 7, seal(ident, Header(5, later, r, now, prog, (3.0, 1.0, 0.0)), zero))
        start = MAGIC + bytes([ED25519])  # 7's genuine certificate, signed with 5's key
        rest = CERT_LEN.pack(len(cert7)) + cert7 + as7.pack() + zero
        put(session, 7, start + ident.credential.sign(signed_bytes("default", start, rest)) + rest)
        put(session, 5, seal(ident, Header(5, later, r, now, prog, (1.0, 1.0, 0.0)), nan))
        put(session, 5, seal(ident, Header(5, later, r, now, prog, (1e308, 1.0, 0.0)), zero))
        put(session, 5, seal(ident, Header(5, 2**64 - 1, r, now, prog, (1.0, 1.0, 0.0)), zero))
        time.sleep(0.05)
    time.sleep(1.0)
    assert all(swarm.procs[i].poll() is None for i in IDS)  # nobody stopped
    wait_for(swarm.converged, "the gradient, unchanged")
    after = {k: swarm.total(k) for k in before}
    for reason in before:  # every attack reached the devices and was dropped
        assert after[reason] > before[reason], (reason, before, after)
    assert swarm.rec(7)["counters"]["duplicate_id"] == 0  # 7 never heard "itself"
    n7 = swarm.rec(7)["counters"]["accepted"]
    wait_for(lambda: swarm.rec(6)["counters"]["accepted"] > n7, "7 still heard")


def test_a_restarted_receiver_refuses_replays_and_a_killed_device_rejoins(swarm, rogue):
    session, _, heard = rogue
    wait_for(swarm.converged, "the gradient")
    for i in (3, 2):  # 3 dies for good (for now); 2, its neighbour, restarts
        swarm.procs[i].kill()
        swarm.procs[i].wait()
    recorded = list(heard["macroswarm/default/export/3"][-5:])  # 3's last messages
    t0 = time.time()
    swarm.start(2, "--retention", "30")  # a long retention: the replays are well within it
    wait_for(lambda: (swarm.rec(2) or {}).get("wall", 0) > t0, "device 2 to restart", STARTUP)
    stale = swarm.rec(2)["counters"]["stale"]
    fresh, heard2 = listener(swarm, "macroswarm/default/export/2")  # a session linked to 2
    try:
        wait_for(lambda: heard2, "a link to the restarted device 2", 60)
        for _ in range(5):
            for m in recorded:
                put(fresh, 3, m)  # verbatim replays of what 3 sent before 2 restarted
            time.sleep(0.2)
    finally:
        fresh.close()
    wait_for(lambda: swarm.rec(2)["neighbours"] == NEAR[2] - 1, "device 2 to hear 1, 6, 7")
    after = [r for r in _all(swarm.logs, 2) if r["wall"] > t0]
    assert max(r["neighbours"] for r in after) == NEAR[2] - 1  # 3's replays never accepted
    assert after[-1]["counters"]["stale"] >= stale + len(recorded), str(after[-1]["counters"])
    swarm.start(3)
    wait_for(swarm.converged, "device 3 to rejoin and the gradient to re-converge")


def test_a_revoked_device_is_dropped_everywhere_within_the_documented_time(swarm, rogue):
    session, ident, heard = rogue
    dev = model()
    prog, zero = dev.program_hash, payload(dev, 0.0)
    stop = threading.Event()
    epoch = int(time.time() * 1e6) << 12

    def lie() -> None:  # the captured drone's credential is valid: it is believed, at first
        r = 0
        while not stop.is_set():
            h = Header(5, epoch, r, time.time(), prog, (1.0, 1.0, 0.0))
            put(session, 5, seal(ident, h, zero))  # "I am a source"
            r += 1
            time.sleep(0.05)

    liar = threading.Thread(target=lie, daemon=True)
    liar.start()
    try:
        fooled = dijkstra(POS, 1.5, source=0)
        fooled = np.minimum(fooled, dijkstra(POS, 1.5, source=5))
        wait_for(lambda: np.allclose(swarm.distances(), fooled[IDS], atol=1e-9), "the lie")
        assert rcli.run(["keys", "revoke", str(swarm.tmp / "ca"), "--id", "5"]) == 0
        t0 = time.time()
        argv = [
            "keys",
            "publish",
            str(swarm.tmp / "ca"),
            "--connect",
            swarm.eps[0],
            "--seconds",
            "0.5",
        ]  # fmt: skip  (to device 0 only; the devices gossip it on)
        assert rcli.run(argv) == 0
        wait_for(lambda: all(swarm.rec(i)["counters"]["revocations"] == 2 for i in IDS), "the list")
        took = {}
        for i in IDS:
            recs = [r for r in _all(swarm.logs, i) if r["counters"]["revocations"] == 2]
            took[i] = recs[0]["wall"] - t0
        assert max(took.values()) < 5.0, took  # docs/runtime.md: one round per hop
        wait_for(swarm.converged, "the gradient without the revoked liar")
        assert swarm.total("revoked") > 0
    finally:
        stop.set()
        liar.join()


def _all(logs: Path, i: int) -> list[dict]:
    from macroswarm.runtime.log import read

    return read(logs / f"device-{i}.jsonl")


def test_credentials_are_never_in_the_logs(swarm):
    text = "".join(p.read_text() for p in swarm.logs.glob("*.jsonl"))
    text += "".join(p.read_text(errors="replace") for p in swarm.tmp.glob("stderr-*.txt"))
    for f in swarm.creds.values():
        import json

        assert json.loads(f.read_text())["private_key"] not in text
    assert Authority.load(swarm.tmp / "ca" / "authority.json").public_key.hex() not in text


def test_swarm_local_identities_issues_and_uses_a_credential_per_device(tmp_path):
    import json
    import tempfile

    from macroswarm.runtime.local import swarm_local
    from macroswarm.runtime.log import read_all

    keys = lambda: set(Path(tempfile.gettempdir()).glob("macroswarm-keys-*"))  # noqa: E731
    before = keys()
    out = tmp_path / "run"
    sets = {"rows": "1", "cols": "2"}
    rc = swarm_local(2, "constant-movement", sets, duration=1.5, period=0.2, out=out,
                     identities=True, stream=None)  # fmt: skip
    assert rc == 0
    assert keys() == before  # the authority and the credentials are gone
    logs = read_all(out / "devices")
    for recs in logs.values():
        assert recs[-1]["counters"]["accepted"] > 0 and recs[-1]["bytes"] > 250  # signed + cert
        assert recs[-1]["counters"]["bad_tag"] == recs[-1]["counters"]["bad_certificate"] == 0
    rec = json.loads((out / "run.json").read_text())
    assert rec["swarm_local"]["identities"] is True and rec["command"].endswith("--identities")
    assert not list(out.rglob("*.cred")) and not list(out.rglob("authority*"))
