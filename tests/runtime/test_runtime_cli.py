"""The ``device`` and ``swarm-local`` commands refuse bad input with a clear message."""

from __future__ import annotations

import argparse
import socket

import pytest

from macroswarm.runtime import cli
from macroswarm.runtime.security import KEY_ENV

PROGRAM = "macroswarm.runtime.demo:gradient"


@pytest.fixture(autouse=True)
def _key(monkeypatch):
    monkeypatch.setenv(KEY_ENV, "a-test-key-a-test-key")


def run(capsys, *argv: str) -> tuple[int, str]:
    rc = cli.run(list(argv))
    return rc, capsys.readouterr().err


@pytest.mark.parametrize(
    ("program", "message"),
    [
        ("no_such_module:f", "cannot import module 'no_such_module'"),
        ("macroswarm.runtime.demo:missing", "has no attribute 'missing'"),
        ("macroswarm.runtime.demo:SOURCE", "not an aggregate program"),
        ("macroswarm.runtime.demo", "expected MODULE:FUNCTION"),
        ("os:getcwd", "not an aggregate program: it returned values of dtype <U"),
        ("builtins:print", "not an aggregate program: it returned values of dtype object"),
    ],
)
def test_a_program_that_is_not_one(capsys, program, message):
    rc, err = run(capsys, "device", "--id", "0", "--program", program)
    assert rc == 2 and message in err


def test_missing_empty_or_absent_keys(capsys, tmp_path, monkeypatch):
    rc, err = run(capsys, "device", "--id", "0", "--program", PROGRAM, "--key-file",
                  str(tmp_path / "nope.key"))  # fmt: skip
    assert rc == 2 and "does not exist" in err
    (tmp_path / "empty.key").write_text("")
    rc, err = run(capsys, "device", "--id", "0", "--program", PROGRAM, "--key-file",
                  str(tmp_path / "empty.key"))  # fmt: skip
    assert rc == 2 and "is empty" in err
    monkeypatch.delenv(KEY_ENV)
    rc, err = run(capsys, "device", "--id", "0", "--program", PROGRAM)
    assert rc == 2 and KEY_ENV in err and "--key-file" in err


def test_bad_numbers_and_endpoints(capsys):
    rc, err = run(capsys, "device", "--id", "-1", "--program", PROGRAM)
    assert rc == 2 and "--id -1" in err
    rc, err = run(capsys, "device", "--id", "0", "--program", PROGRAM, "--period", "0")
    assert rc == 2 and "--period" in err
    rc, err = run(capsys, "device", "--id", "0", "--program", PROGRAM, "--listen", "localhost")
    assert rc == 2 and "not a Zenoh endpoint" in err and "tcp/127.0.0.1:7447" in err


@pytest.mark.zenoh
def test_an_endpoint_that_cannot_be_bound(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        rc, err = run(capsys, "device", "--id", "0", "--program", PROGRAM, "--listen",
                      f"tcp/127.0.0.1:{port}")  # fmt: skip
    assert rc == 2 and "cannot open a Zenoh session" in err and "another port" in err


def test_swarm_local_refuses_a_size_that_does_not_match(capsys, tmp_path):
    rc, err = run(capsys, "swarm-local", "8", "constant-movement", "--set", "rows=3", "--set",
                  "cols=3", "--out", str(tmp_path / "x"))  # fmt: skip
    assert rc == 2 and "deploys 9 devices, not 8" in err and "--set" in err
    rc, err = run(capsys, "swarm-local", "3", "no-such-scenario")
    assert rc == 2 and "unknown scenario" in err
    rc, err = run(capsys, "swarm-local", "3", "constant-movement", "--set", "bogus=1")
    assert rc == 2 and "bogus" in err
    assert not (tmp_path / "x").exists()


def test_the_parser_plugs_into_a_parent_command():
    parser = argparse.ArgumentParser(prog="macroswarm")
    sub = parser.add_subparsers(dest="command")
    cli.add_parser(sub)
    args = parser.parse_args(["swarm-local", "4", "constant-movement", "--set", "rows=2"])
    assert args.command == "swarm-local" and args.n == 4 and args.sets == ["rows=2"]
    args = parser.parse_args(["device", "--id", "3", "--program", PROGRAM, "--connect", "tcp/a:1"])
    assert args.id == 3 and args.connect == ["tcp/a:1"]
