"""Real device processes over Zenoh on loopback: convergence, rogues, kill and restart.

One swarm of 9 processes (a 3 x 3 grid, unsynchronised periods) serves the tests of this module
in order; every process is stopped at the end (SIGTERM, then SIGKILL), and each also stops by
itself if the test process dies. The fixture waits (up to STARTUP s) for every device's first
round before any test's clock starts: on a loaded machine starting 9 interpreters is slow, and
that must not count against a convergence.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from swarm_helpers import dijkstra, last, wait_for

from macroswarm.runtime import LoopbackHub, SimulatedBody, SwarmKey
from macroswarm.runtime.device import Device
from macroswarm.runtime.local import device_command, endpoints, spawn, stop_all
from macroswarm.runtime.programs import load
from macroswarm.runtime.security import Header, seal, unsigned
from macroswarm.sim import Network

pytestmark = pytest.mark.zenoh

PROGRAM = "macroswarm.runtime.demo:gradient_broadcast"
KEY = "process-test-key-0123456789"
POS = Network.grid(3, 3, step=1.0).positions[0]
NEAR = [3, 5, 3, 5, 8, 5, 3, 5, 3]  # neighbours in the 3 x 3 grid, range 1.5
STARTUP = 300.0


class Swarm:
    def __init__(self, tmp: Path, n: int = 9) -> None:
        self.logs = tmp / "logs"
        self.eps = endpoints(n)
        self.procs: dict[int, subprocess.Popen] = {}
        self.tmp = tmp
        for i in range(n):
            self.start(i)

    def start(self, i: int, listen: str | None = None) -> None:
        period = 0.08 + 0.015 * (i % 4)  # unsynchronised: every device its own period
        args = [
            "--program", PROGRAM, "--position", f"{POS[i, 0]},{POS[i, 1]}", "--range", "1.5",
            "--period", str(period), "--log", str(self.logs), "--parent-pid", str(os.getpid()),
        ]  # fmt: skip
        eps = list(self.eps)
        if listen is not None:
            eps[i] = listen
        err = open(self.tmp / f"stderr-{i}-{len(self.procs)}.txt", "wb")  # noqa: SIM115
        self.procs[i] = spawn(device_command(i, eps, args), KEY, err)
        err.close()

    def records(self) -> list[dict | None]:
        return [last(self.logs, i) for i in range(len(self.eps))]

    def distances(self) -> np.ndarray:
        return np.array([r["outputs"]["distance"] if r else np.nan for r in self.records()])

    def close(self) -> None:
        stop_all(list(self.procs.values()))


@pytest.fixture(scope="module")
def swarm(tmp_path_factory):
    s = Swarm(tmp_path_factory.mktemp("swarm"))
    try:  # every device has run a round (it is up, its session open) before a test starts
        wait_for(lambda: all(r is not None for r in s.records()), "every first round", STARTUP)
        dead = {i: p.returncode for i, p in s.procs.items() if p.poll() is not None}
        assert not dead, f"devices exited during start-up: {dead}"
    except BaseException:
        s.close()
        raise
    yield s
    s.close()
    assert all(p.poll() is not None for p in s.procs.values())


def test_processes_converge_to_the_simulator_and_dijkstra(swarm):
    want = dijkstra(POS, 1.5)
    ref = Network(POS, 1.5).run(lambda: load(PROGRAM)[0](), rounds=20).outputs
    np.testing.assert_allclose(ref["distance"][0], want, atol=1e-12)
    wait_for(lambda: np.allclose(swarm.distances(), want, atol=1e-9), "the gradient")
    # on a loaded machine a round can miss a neighbour's late message: wait for a full house
    wait_for(lambda: [r and r["neighbours"] for r in swarm.records()] == NEAR, "every neighbour")
    recs = swarm.records()
    assert [r["outputs"]["value"] for r in recs] == ref["value"][0].tolist()
    assert all(r["counters"]["accepted"] > 0 for r in recs)


def test_a_rogue_process_changes_nothing_and_is_counted(swarm):
    import zenoh

    from macroswarm.runtime.transport import zenoh_config

    prog, desc = load(PROGRAM)
    hub = LoopbackHub()
    model = Device(8, SimulatedBody((2, 2)), prog, hub.transport(), SwarmKey(b"x" * 32),
                   description=desc)  # fmt: skip
    model.step()
    fake = {p: (tuple(np.zeros_like(v) for v in vals), m) for p, (vals, m) in model.export.items()}
    payload = model.layout.encode(fake)  # "I am a source": distance 0
    before = {k: sum(r["counters"][k] for r in swarm.records()) for k in model.guard.dropped}
    session = zenoh.open(zenoh_config(connect=swarm.eps))
    captured: list[tuple[str, bytes]] = []
    sub = session.declare_subscriber(
        "macroswarm/default/export/*",
        lambda s: captured.append((str(s.key_expr), s.payload.to_bytes())),
    )
    try:
        time.sleep(1.0)
        pub = session.declare_publisher("macroswarm/default/export/8")
        rng = np.random.default_rng(0)
        for r in range(30):
            now = time.time()
            h = Header(8, 1, 10**9 + r, now, model.program_hash, (2.0, 2.0, 0.0))
            pub.put(unsigned(h, payload))
            pub.put(seal(SwarmKey(b"wrong-key-wrong-key"), h, payload))
            pub.put(seal(SwarmKey(KEY.encode()), Header(8, 1, r, now, b"\1" * 16, h.position),
                         payload))  # fmt: skip
            if captured:
                session.put(*captured[0])  # a replay, on the key it came on
            pub.put(rng.bytes(int(rng.integers(0, 100))))
            pub.put(rng.bytes(4096))
            time.sleep(0.05)
        time.sleep(1.0)
    finally:
        sub.undeclare()
        session.close()
    np.testing.assert_allclose(swarm.distances(), dijkstra(POS, 1.5), atol=1e-9)
    after = {k: sum(r["counters"][k] for r in swarm.records()) for k in model.guard.dropped}
    for kind in ("unsigned", "bad_tag", "other_program", "replayed", "malformed", "oversized"):
        assert after[kind] > before[kind], (kind, before, after)


def test_one_message_can_neither_stop_nor_silence_a_device(swarm):
    """Issue 39's kill switch and silencing, by a holder of the shared key: one message with
    device 4's id and a later boot made 4 exit (status 3); one with epoch 2**64 - 1 for
    device 3 made every receiver drop 3's genuine messages for good."""
    import zenoh

    from macroswarm.runtime.transport import zenoh_config

    prog, desc = load(PROGRAM)
    model = Device(4, SimulatedBody((1, 1)), prog, LoopbackHub().transport(4),
                   SwarmKey(KEY.encode()), description=desc)  # fmt: skip
    model.step()
    payload = model.layout.encode(model.export)  # 4's true export: only the header lies
    key = SwarmKey(KEY.encode())
    before = sum(r["counters"]["stale"] for r in swarm.records())
    session = zenoh.open(zenoh_config(connect=swarm.eps))
    try:
        time.sleep(1.0)
        now = time.time()
        later = int(now * 1e6) << 12 | 1
        session.put("macroswarm/default/export/4",
                    seal(key, Header(4, later, 0, now, model.program_hash, (1.0, 1.0, 0.0)),
                         payload))  # fmt: skip
        h = Header(3, 2**64 - 1, 2**64 - 1, now, model.program_hash, (0.0, 1.0, 0.0))
        session.put("macroswarm/default/export/3", seal(key, h, payload))
        time.sleep(1.5)
    finally:
        session.close()
    assert all(p.poll() is None for p in swarm.procs.values())  # nobody stopped
    assert swarm.records()[4]["counters"]["duplicate_id"] >= 1  # counted, not obeyed
    assert sum(r["counters"]["stale"] for r in swarm.records()) > before  # the epoch refused
    wait_for(lambda: [r and r["neighbours"] for r in swarm.records()] == NEAR, "every neighbour")
    np.testing.assert_allclose(swarm.distances(), dijkstra(POS, 1.5), atol=1e-9)


def test_a_killed_device_is_dropped_and_rejoins_after_a_restart(swarm):
    swarm.procs[4].kill()
    swarm.procs[4].wait()
    hole = dijkstra(POS, 1.5, removed=[4])
    others = [i for i in range(9) if i != 4]
    t0 = time.monotonic()

    def dropped():
        recs = swarm.records()
        return [recs[i]["neighbours"] for i in others] == [2, 4, 2, 4, 4, 2, 4, 2] and np.allclose(
            swarm.distances()[others], hole[others], atol=1e-9
        )

    wait_for(dropped, "the neighbours to drop device 4")
    assert time.monotonic() - t0 > 0.3  # not before the retention (5 periods, >= 0.4 s)
    swarm.start(4, listen=endpoints(1)[0])
    full = dijkstra(POS, 1.5)

    def rejoined():
        recs = swarm.records()
        return [r["neighbours"] for r in recs] == NEAR and np.allclose(
            swarm.distances(), full, atol=1e-9
        )

    wait_for(rejoined, "device 4 to rejoin and the gradient to re-converge")


def test_two_processes_with_one_id_stop_with_a_clear_error(tmp_path):
    eps = endpoints(2)
    args = ["--program", PROGRAM, "--swarm", "twins", "--period", "0.1", "--duration", "60"]
    procs = []
    for i in range(2):
        err = open(tmp_path / f"err{i}", "wb")  # noqa: SIM115
        cmd = device_command(0, eps, args)
        cmd[cmd.index("--listen") + 1] = eps[i]
        procs.append(spawn(cmd, KEY, err))
        err.close()
    try:
        wait_for(lambda: any(p.poll() is not None for p in procs), "a twin to stop", 60)
    finally:
        stop_all(procs)
    codes = [p.returncode for p in procs]
    assert 3 in codes, codes
    text = "".join((tmp_path / f"err{i}").read_text() for i in range(2))
    assert "another device is running with id 0" in text and "unique --id" in text


def _ours(marker: str) -> list[int]:
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if marker in (d / "cmdline").read_bytes().decode(errors="replace"):
                    pids.append(int(d.name))
            except OSError:
                continue
    return pids


def test_swarm_local_forms_a_line_and_records_it(tmp_path):
    from macroswarm.runtime.local import swarm_local
    from macroswarm.sim import SimulationResult

    out = tmp_path / "line"
    rc = swarm_local(6, "macroswarm.runtime.demo:LINE", {}, duration=7.0, period=0.2, out=out)
    assert rc == 0
    assert _ours(str(tmp_path)) == []  # no process left behind
    r = SimulationResult.load(out)
    assert r.config["devices"] == 6 and r.positions.shape[1:] == (1, 6, 3)
    final = r.positions[-1, 0]
    np.testing.assert_allclose(final[:, 1], final[0, 1], atol=0.15)  # one line along x
    xs = np.sort(final[:, 0])
    np.testing.assert_allclose(np.diff(xs), 1.5, atol=0.15)  # 1.5 m apart
    assert np.ptp(r.initial_positions[0, :, 1]) == 2.0  # two rows of three at the start
    assert r.metrics["line"][-1, 0] < 0.1 < r.metrics["line"].max()
    assert np.all(r.alive[-1])
    assert "offset" in r.outputs and r.outputs["velocity"].shape[-1] == 3
    assert (out / "trace.png").stat().st_size > 1000
    assert len(list((out / "devices").glob("device-*.jsonl"))) == 6
    outcome = json.loads((out / "outcome.json").read_text())  # what the run came to
    assert outcome["alive_at_end"] == 6 and outcome["stats"]["devices_logged"] == 6
    assert outcome["metrics"]["line"] == pytest.approx(float(r.metrics["line"][-1, 0]))
    # 7 s at 0.2 s a round: about 35 rounds each, after the start-up
    assert 20 <= outcome["stats"]["rounds_per_device"]["min"] <= outcome["stats"]["rounds"] / 6


def test_swarm_local_stops_every_device_on_ctrl_c(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "macroswarm.runtime", "swarm-local", "3", "constant-movement",
           "--set", "rows=1", "--set", "cols=3", "--duration", "120", "--period", "0.2",
           "--out", str(out)]  # fmt: skip
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        wait_for(lambda: len(list(tmp_path.glob(".run.*/devices/*.jsonl"))) == 3, "3 devices", 60)
        assert len(_ours(str(tmp_path))) == 4
        p.send_signal(signal.SIGINT)
        p.wait(30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 130, p.stderr.read().decode()
    wait_for(lambda: _ours(str(tmp_path)) == [], "the devices to stop", 15)
    assert not out.exists() and not list(tmp_path.glob(".run.*"))
