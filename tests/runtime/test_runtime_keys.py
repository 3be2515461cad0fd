"""``macroswarm keys`` and ``device --credential``: files 0600, keys never shown, clear errors
(exit 2) for expired, foreign, corrupt, mis-permissioned, revoked or mismatched credentials."""

from __future__ import annotations

import json
import os
import stat
import time

import pytest

from macroswarm.runtime import LoopbackHub, transport
from macroswarm.runtime import cli as rcli
from macroswarm.runtime.authority import AuthorityDir
from macroswarm.runtime.identity import Authority, Credential
from macroswarm.runtime.security import KEY_ENV

PROGRAM = "macroswarm.runtime.demo:gradient"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = rcli.run(list(argv))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.fixture
def ca(tmp_path, capsys):
    rc, out, _ = run(capsys, "keys", "init", str(tmp_path / "ca"), "--swarm", "red")
    assert rc == 0 and "--authority" in out
    return tmp_path / "ca"


@pytest.fixture
def no_session(monkeypatch):
    """Devices get an in-memory transport; bad input must be refused before it matters."""
    monkeypatch.setattr(transport, "ZenohTransport", lambda *a, **k: LoopbackHub().transport())


def test_init_issue_revoke_write_private_files_and_never_show_a_key(ca, capsys):
    assert mode(ca) == 0o700 and mode(ca / "authority-private.json") == 0o600
    assert mode(ca / "authority.json") == 0o644
    rc, out, _ = run(capsys, "keys", "issue", str(ca), "--id", "7", "--program", PROGRAM)
    assert rc == 0
    cred = ca / "devices" / "device-7-1.cred"
    assert mode(cred) == 0o600 and str(cred) in out
    secrets = [json.loads(cred.read_text())["private_key"],
               json.loads((ca / "authority-private.json").read_text())["private_key"]]  # fmt: skip
    c = Credential.load(cred, Authority.load(ca / "authority.json"))
    assert c.certificate.programs and c.certificate.programs[0].hex() in out  # bound
    rc, out2, _ = run(capsys, "keys", "revoke", str(ca), "--id", "7")
    assert rc == 0 and "revocation list #2" in out2
    for text in (out, out2, repr(c), repr(AuthorityDir(ca))):
        assert not any(s in text for s in secrets)
    # nothing is overwritten: an existing --out, a non-empty folder, an id never issued
    (ca / "mine.txt").write_text("mine")
    rc, _, err = run(capsys, "keys", "issue", str(ca), "--id", "1", "--out", str(ca / "mine.txt"))
    assert rc == 2 and "exists: it is not overwritten" in err
    assert (ca / "mine.txt").read_text() == "mine"
    rc, _, err = run(capsys, "keys", "init", str(ca))
    assert rc == 2 and "not an empty folder" in err
    rc, _, err = run(capsys, "keys", "revoke", str(ca), "--id", "3")
    assert rc == 2 and "--id 3: no certificate was issued" in err
    rc, _, err = run(capsys, "keys", "issue", str(ca / "devices"), "--id", "1")
    assert rc == 2 and "is not an authority folder" in err and "keys init" in err
    rc, _, err = run(capsys, "keys", "issue", str(ca), "--id", "1", "--program-hash", "abc")
    assert rc == 2 and "32 hex digits" in err
    assert not list(ca.glob(".*.tmp")) and not list((ca / "devices").glob(".*.tmp"))


def device(capsys, ca, cred, *extra: str) -> tuple[int, str]:
    rc, _, err = run(capsys, "device", "--id", "7", "--program", PROGRAM, "--credential",
                     str(cred), "--authority", str(ca / "authority.json"), "--duration", "0.2",
                     *extra)  # fmt: skip
    return rc, err


def test_a_device_refuses_a_bad_credential_with_exit_2(ca, tmp_path, capsys, no_session):
    a = AuthorityDir(ca)
    good = a.issue(7)[1]
    rc, err = device(capsys, ca, good)
    assert rc == 0, err  # it runs (on the in-memory transport)
    expired = a.issue(7, days=1.0, not_before=time.time() - 3 * 86400)[1]
    rc, err = device(capsys, ca, expired)
    assert rc == 2 and "expired at" in err and "keys issue DIR --id 7" in err
    other = AuthorityDir.init(tmp_path / "other", "red")
    rc, err = device(capsys, ca, other.issue(7)[1])
    assert rc == 2 and "not issued by the authority" in err
    corrupt = tmp_path / "corrupt.cred"
    data = json.loads(good.read_text())
    data["certificate"] = data["certificate"][:-4] + "0000"
    corrupt.write_text(json.dumps(data))
    os.chmod(corrupt, 0o600)
    rc, err = device(capsys, ca, corrupt)
    assert rc == 2 and "not issued by the authority" in err
    corrupt.write_text("{not json")
    rc, err = device(capsys, ca, corrupt)
    assert rc == 2 and "is not readable JSON" in err
    os.chmod(good, 0o644)
    rc, err = device(capsys, ca, good)
    assert rc == 2 and "can be read by other users" in err and "chmod 600" in err
    os.chmod(good, 0o600)
    rc, err = run(capsys, "device", "--id", "3", "--program", PROGRAM, "--credential", str(good),
                  "--authority", str(ca / "authority.json"))[::2]  # fmt: skip
    assert rc == 2 and "is for device 7, not --id 3" in err
    rc, err = device(capsys, ca, good, "--swarm", "blue")
    assert rc == 2 and "the authority is swarm 'red'" in err
    a.revoke([7])
    rc, err = device(capsys, ca, good, "--revocations", str(ca / "revocations.crl"))
    assert rc == 2 and "is revoked" in err
    bound = a.issue(7, programs=[b"\1" * 16])[1]
    rc, err = device(capsys, ca, bound)
    assert rc == 2 and "does not allow this program" in err and "--program-hash" in err
    rc, err = device(capsys, ca, good, "--key-file", str(good))
    assert rc == 2 and "not both" in err
    rc, _, err = run(capsys, "device", "--id", "7", "--program", PROGRAM, "--credential", str(good))
    assert rc == 2 and "needs --authority" in err
    for e in (err,):
        assert "private_key" not in e


def test_the_shared_key_is_not_needed_nor_inherited_with_identities(ca, capsys, monkeypatch):
    from macroswarm.runtime import local

    monkeypatch.setenv(KEY_ENV, "inherited-key-inherited-key")
    p = local.spawn(["sh", "-c", f'test -z "${KEY_ENV}"'], None)
    assert p.wait(30) == 0  # a child with an identity gets no shared key
