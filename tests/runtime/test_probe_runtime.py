"""The device runtime's command line under an adversarial probe: bad logs, ids and endpoints
are refused at once with one clear message; swarm-local shows its progress, its summary, and
records what its folder is and how to repeat it."""

from __future__ import annotations

import argparse
import io
import json
import os
import re
import shlex
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from macroswarm.runtime import LoopbackHub, SimulatedBody, SwarmKey, demo, local, transport
from macroswarm.runtime import cli as rcli
from macroswarm.runtime.device import Device
from macroswarm.runtime.log import LogError, RoundLog, read
from macroswarm.runtime.security import KEY_ENV, MAX_ID

PROGRAM = "macroswarm.runtime.demo:gradient"
RUST = ".rs:"


@pytest.fixture(autouse=True)
def _key(monkeypatch):
    monkeypatch.setenv(KEY_ENV, "a-test-key-a-test-key")


def run(capsys, *argv: str) -> tuple[int, str]:
    rc = rcli.run(list(argv))
    return rc, capsys.readouterr().err


@pytest.fixture
def no_session(monkeypatch):
    """Fail the test if a Zenoh session is opened (bad input must be refused before)."""

    class Refuse:
        def __init__(self, *a, **k):
            raise AssertionError("a Zenoh session was opened for bad input")

    monkeypatch.setattr(transport, "ZenohTransport", Refuse)


# -- 1. --log -------------------------------------------------------------------------------


def test_a_log_folder_that_cannot_be_made_is_refused_before_the_session(capsys, no_session):
    rc, err = run(capsys, "device", "--id", "0", "--program", PROGRAM, "--log", "/proc/nope")
    assert rc == 2
    assert "macroswarm device: error: --log /proc/nope: cannot create the folder" in err
    assert "writable" in err and err.count("\n") == 1


def test_a_log_that_is_a_file_or_a_foreign_file_is_refused_and_left_alone(
    capsys, tmp_path, no_session
):
    f = tmp_path / "notes.txt"
    f.write_text("mine\n")
    rc, err = run(capsys, "device", "--id", "0", "--program", PROGRAM, "--log", str(f))
    assert rc == 2 and "is a file, not a folder" in err and "device-0.jsonl" in err
    assert f.read_text() == "mine\n"

    (tmp_path / "logs").mkdir()
    foreign = tmp_path / "logs" / "device-0.jsonl"
    foreign.write_text('{"something": "else"}\n')
    rc, err = run(capsys, "device", "--id", "0", "--program", PROGRAM, "--log", str(foreign.parent))
    assert rc == 2 and "is not a round log" in err and "not overwritten" in err
    assert foreign.read_text() == '{"something": "else"}\n'

    (tmp_path / "logs" / "device-1.jsonl").mkdir()
    rc, err = run(capsys, "device", "--id", "1", "--program", PROGRAM, "--log", str(foreign.parent))
    assert rc == 2 and "is a folder, not a log file" in err


def test_a_bad_log_ends_the_process_at_once(tmp_path):
    """The probe's symptom: the process printed the error and never exited."""
    env = {**os.environ, KEY_ENV: "a-test-key-a-test-key"}
    cmd = [sys.executable, "-m", "macroswarm.runtime", "device", "--id", "0", "--program", PROGRAM,
           "--listen", "tcp/127.0.0.1:0", "--log", "/proc/nope"]  # fmt: skip
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=env)
    assert p.returncode == 2 and "--log /proc/nope" in p.stderr


@pytest.mark.zenoh
def test_the_session_and_the_log_are_closed_when_the_run_fails(capsys, tmp_path, monkeypatch):
    closed = []
    real_close = transport.ZenohTransport.close

    def close(self):
        closed.append(True)
        real_close(self)

    def boom(self, *a, **k):
        raise RuntimeError("the body broke")

    monkeypatch.setattr(transport.ZenohTransport, "close", close)
    monkeypatch.setattr(Device, "run", boom)
    logs = tmp_path / "new" / "logs"
    rc, err = run(capsys, "device", "--id", "0", "--program", PROGRAM,
                  "--listen", "tcp/127.0.0.1:0", "--log", str(logs))  # fmt: skip
    assert rc == 1 and "the body broke" in err and closed
    assert not (tmp_path / "new").exists()  # no round: the log and its folders are removed


def test_a_restarted_device_continues_its_own_log(tmp_path):
    hub, key = LoopbackHub(), SwarmKey(b"k" * 32)
    first = RoundLog(tmp_path, 0)
    dev = Device(0, SimulatedBody([0, 0, 0]), demo.gradient, hub.transport(), key, on_round=first)
    dev.step()
    first.close()
    with open(tmp_path / "device-0.jsonl", "a") as f:
        f.write('{"wall": 1, "ti')  # killed in the middle of a record
    again = RoundLog(tmp_path, 0)
    dev.on_round = again
    dev.step()
    again.close()
    assert [r["round"] for r in read(tmp_path / "device-0.jsonl")] == [0, 1]
    with pytest.raises(LogError, match="is a file, not a folder"):
        RoundLog(tmp_path / "device-0.jsonl", 0)


# -- 2. --id --------------------------------------------------------------------------------


@pytest.mark.parametrize("text", ["1e20", "100000000000000000000", str(2**63), "-1", "x"])
def test_an_id_out_of_range_blames_id_with_the_range(capsys, text, no_session):
    rc, err = run(capsys, "device", "--id", text, "--program", PROGRAM)
    assert rc == 2 and "--id" in err and f"from 0 to {MAX_ID}" in err
    assert "--program" not in err.splitlines()[-1]


def test_a_device_refuses_an_id_beyond_the_header():
    with pytest.raises(ValueError, match=f"from 0 to {MAX_ID}"):
        Device(2**63, SimulatedBody([0, 0, 0]), demo.gradient, LoopbackHub().transport(),
               SwarmKey(b"k" * 32))  # fmt: skip


# -- 3. endpoints ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("endpoint", "listen", "problem"),
    [
        ("tcp/999.1.1.1:7447", True, "'999.1.1.1' is not a valid IPv4 address"),
        ("tcp/1.2.3:7447", False, "not a valid IPv4 address"),
        ("tcp/127.0.0.1:99999", True, "port 99999 is out of range: give 1..65535 (or 0"),
        ("tcp/127.0.0.1:0", False, "port 0 is out of range: give 1..65535,"),
        ("tcp/127.0.0.1:x", True, "'x' is not a port number"),
        ("tcp/127.0.0.1", True, "no port"),
        ("tcp/::1:7447", True, "goes in brackets, e.g. tcp/[::1]:7447"),
        ("tcp/[::g]:7447", True, "not a valid IPv6 address"),
        ("tcp/bad_host:7447", False, "not a valid host name or IP address"),
        ("localhost", True, "not a Zenoh endpoint"),
        ("tcp/127.0.0.1:0", True, None),
        ("tcp/[::1]:7447?iface=lo", False, None),
        ("udp/drone-3.local:7447", False, None),
        ("unixsock-stream//tmp/zenoh.sock", True, None),
    ],
)
def test_endpoints_are_checked_before_zenoh(endpoint, listen, problem):
    got = transport.endpoint_problem(endpoint, listen=listen)
    if problem is None:
        assert got is None
    else:
        assert got is not None and problem in got


@pytest.mark.parametrize("flag", ["--listen", "--connect"])
def test_an_invalid_ip_is_said_without_rust_or_a_port_hint(capsys, flag, no_session):
    rc, err = run(capsys, "device", "--id", "0", "--program", PROGRAM, flag, "tcp/999.1.1.1:7447")
    assert rc == 2
    assert f"{flag} 'tcp/999.1.1.1:7447': '999.1.1.1' is not a valid IPv4 address" in err
    assert RUST not in err and "in use" not in err and "another port" not in err


def test_rust_source_locations_are_stripped():
    e = RuntimeError(
        "Can not create a new TCP listener bound to tcp/127.0.0.1:1: [127.0.0.1:1: Address "
        "already in use (os error 98) at /root/.cargo/git/checkouts/zenoh-1/io/zenoh-link-commons"
        "/src/tcp.rs:61.] at /root/.cargo/git/checkouts/zenoh-1/io/zenoh-links/src/unicast.rs:338."
    )
    text = transport._first_line(e)
    assert RUST not in text and "/root/.cargo" not in text
    assert text.endswith("Address already in use (os error 98)]")


@pytest.mark.zenoh
def test_the_port_hint_only_when_the_port_is_in_use(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        rc, err = run(capsys, "device", "--id", "0", "--program", PROGRAM, "--listen",
                      f"tcp/127.0.0.1:{port}")  # fmt: skip
    assert rc == 2 and f"tcp/127.0.0.1:{port} is in use" in err and RUST not in err
    # 192.0.2.1 (TEST-NET-1) is nobody's address: said so, and no port-in-use hint
    rc, err = run(capsys, "device", "--id", "0", "--program", PROGRAM, "--listen",
                  "tcp/192.0.2.1:7447")  # fmt: skip
    assert rc == 2 and "is not an address of this machine" in err
    assert "in use" not in err and RUST not in err


# -- 4. swarm-local's progress and summary --------------------------------------------------


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_lines_off_a_terminal_and_a_bar_on_one(monkeypatch):
    monkeypatch.setattr(local, "PLAIN_EVERY", 0.0)
    plain = io.StringIO()
    p = local.SwarmProgress(plain, "cm", 3, 20.0)
    p.begin()
    p.starting(1)
    p.running()
    p.update(10.0)
    p.close("done")
    lines = plain.getvalue().splitlines()
    assert lines[0] == "cm: starting 3 device processes on loopback"
    assert lines[1].startswith("cm: 3 devices running after ") and "running for 20 s" in lines[1]
    assert lines[2] == "cm: 50%, 10/20 s, 10 s left"
    assert lines[3].startswith("cm: done, 20 s on 3 devices in ")
    assert "\r" not in plain.getvalue()

    tty = _Tty()
    p = local.SwarmProgress(tty, "cm", 3, 20.0)
    p.running()
    p.update(5.0)
    p.close("interrupted")
    assert "[########......................]  25%  5/20 s" in tty.getvalue()
    assert re.search(r"\r\033\[Kcm: interrupted at 5.0 of 20 s, after [0-9.]+ s\n$", tty.getvalue())


@pytest.mark.zenoh
def test_swarm_local_shows_progress_then_the_summary_and_records_its_kind(
    capsys, tmp_path, monkeypatch
):
    from macroswarm.experiments.runs.run import RunConfigError, read_run

    monkeypatch.setattr(local, "PLAIN_EVERY", 0.2)
    out = tmp_path / "one"
    argv = ["swarm-local", "1", "constant-movement", "--set", "rows=1", "--set", "cols=1",
            "--duration", "0.6", "--period", "0.1", "--record-every", "0.2",
            "--out", str(out)]  # fmt: skip
    assert rcli.run(argv) == 0
    cap = capsys.readouterr()
    err = cap.err.splitlines()
    assert err[0] == "constant-movement: starting 1 device process on loopback"
    assert any(x.startswith("constant-movement: 1 device running after") for x in err)
    assert any(re.fullmatch(r"constant-movement: \d+%, .*/0.6 s, .* s left", x) for x in err)
    assert err[-1].startswith("constant-movement: done, 0.6 s on 1 device in ")
    summary = cap.out.splitlines()
    assert summary[0].startswith("constant-movement: 0.6 s on 1 device process (Zenoh")
    assert summary[1].startswith("  speed") and summary[1].endswith("  (final)")
    assert f"results: {out}" in summary and f"picture: {out / 'trace.png'}" in summary

    # -- 5. its run.json says what it is and how to repeat it
    rec = json.loads((out / "run.json").read_text())
    assert rec["kind"] == local.KIND == "swarm-local"
    assert rec["scenario"] == "constant-movement" and rec["params"]["rows"] == 1
    assert rec["swarm_local"] == {
        "devices": 1, "duration": 0.6, "seed": 0, "period": 0.1, "record_every": 0.2,
        "identities": False,
    }  # fmt: skip
    words = shlex.split(rec["command"])
    assert words[:2] == ["macroswarm", "swarm-local"] and "--out" not in words
    parser = argparse.ArgumentParser()
    rcli.add_parser(parser.add_subparsers(dest="command"))
    again = parser.parse_args([*words[1:], "--out", "x"])
    assert (again.n, again.scenario, again.sets) == (1, "constant-movement", ["rows=1", "cols=1"])
    assert (again.duration, again.period, again.record_every, again.seed) == (0.6, 0.1, 0.2, 0)
    with pytest.raises(RunConfigError):  # not a simulation that rerun would repeat
        read_run(out)


def test_the_docs_show_the_command_a_swarm_local_folder_records():
    settings = {"devices": 9, "duration": 20.0, "seed": 0, "period": 1.0, "record_every": 1.0}
    cmd = local.command_line(9, "constant-movement", {"rows": "3", "cols": "3"}, settings)
    doc = (Path(__file__).resolve().parents[2] / "docs" / "runtime.md").read_text()
    assert cmd + " --out runs/cm-again" in " ".join(doc.replace("\\\n", " ").split())
    assert '`kind: "swarm-local"`' in doc
