"""Output safety found by an adversarial probe: nothing replaced or left behind unasked.

``reproduce --publish`` over a file that is no report, ``--out`` at a file or a symbolic link
loop, a ``--set`` key given twice, SIGHUP during a run, and the staging folder a killed run
leaves behind.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import call

from macroswarm import cli
from macroswarm.experiments.reproduce.cli import run as reproduce
from macroswarm.experiments.reproduce.driver import check_publish, publish
from macroswarm.experiments.reproduce.report import MARKER, TITLE, is_report, render
from macroswarm.experiments.sweeps.grid import ExperimentError
from macroswarm.files import OutputError, Staging, check_target, stale_stagings

SHORT = "flocking-toy"  # a cheap scenario


# -- reproduce --publish and --out ----------------------------------------------------------


def test_publish_refuses_a_file_that_is_no_report_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    notes = tmp_path / "notes.md"
    notes.write_text("notes\n")
    out = tmp_path / "r"
    argv = ["reproduce", "lmcs2025", "--tiny", "--backend", "numpy", "--out", str(out)]
    assert reproduce([*argv, "--publish", str(notes)]) == 2
    err = capsys.readouterr().err
    assert "--publish" in err and "exists and is not a report written by macroswarm" in err
    assert "--force" in err
    assert notes.read_text() == "notes\n" and not out.exists()  # nothing ran, nothing written
    assert reproduce([*argv, "--force"]) == 2  # --force alone means nothing
    assert "--force goes with --publish" in capsys.readouterr().err
    assert reproduce([*argv, "--publish", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert reproduce([*argv, "--publish", str(tmp_path / "no" / "doc.md")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert reproduce([*argv, "--publish", str(tmp_path / "d.md"), "--img-dir", str(notes)]) == 2
    assert "--img-dir" in capsys.readouterr().err
    assert not out.exists()


def _finished(out: Path) -> Path:
    """A reproduction folder as ``publish`` reads it: report.md and one PNG figure."""
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "v.png").write_bytes(b"\x89PNG fake")
    report = render([], {"title": "preset `paper`, subset `tiny`"}, {"v": "figures/v.png"})
    (out / "report.md").write_text(report + "\n![v](figures/v.png)\n")
    return out


def test_publish_replaces_only_its_own_report_or_with_force(tmp_path: Path) -> None:
    out = _finished(tmp_path / "r")
    assert MARKER in (out / "report.md").read_text()
    doc, img = tmp_path / "doc.md", tmp_path / "img"
    doc.write_text("my notes\n")
    with pytest.raises(ExperimentError, match="not a report written by macroswarm.*--force"):
        publish(out, doc, img, "repro")
    assert doc.read_text() == "my notes\n" and not img.exists()
    written = publish(out, doc, img, "repro", force=True)
    assert written == [str(doc), str(img / "repro-v.png")]
    assert is_report(doc.read_text()) and "(img/repro-v.png)" in doc.read_text()
    publish(out, doc, img, "repro")  # its own earlier report: replaced without --force
    legacy = tmp_path / "legacy.md"  # a report published before the marker line existed
    legacy.write_text(f"{TITLE} preset `paper`, subset `quick`\n\n| # |\n")
    check_publish(legacy, img)
    binary = tmp_path / "b.md"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ExperimentError, match="not a report"):
        check_publish(binary, img)


def test_reproduce_out_that_is_a_file_or_a_loop(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "file"
    file.write_text("x")
    argv = ["reproduce", "lmcs2025", "--tiny", "--backend", "numpy", "--no-figures", "--out"]
    assert reproduce([*argv, str(file)]) == 2
    assert f"--out {file} exists and is not a folder" in capsys.readouterr().err
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    assert reproduce([*argv, str(loop)]) == 2
    assert "is a symbolic link loop" in capsys.readouterr().err
    assert file.read_text() == "x" and sorted(p.name for p in tmp_path.iterdir()) == [
        "file",
        "loop",
    ]


# -- run: --out and --set --------------------------------------------------------------------


def test_a_symlink_loop_at_out_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    for out in (loop, loop / "sub"):
        code, stdout, err = call(capsys, "run", SHORT, "--duration", "2", "--out", str(out))
        assert code == 2 and stdout == "", err
        assert f"macroswarm: error: --out '{out}': '{loop}' is a symbolic link loop" in err
        assert "choose another --out" in err
    with pytest.raises(OutputError, match="symbolic link loop"):
        check_target(loop / "sub")
    a, b = tmp_path / "a", tmp_path / "b"  # a loop of two links
    a.symlink_to(b)
    b.symlink_to(a)
    code, _, err = call(capsys, "demo", "--duration", "2", "--out", str(a))
    assert code == 2 and "symbolic link loop" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "loop"]


def test_a_set_key_given_twice_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    argv = ["run", "vicsek", "--set", "alpha=0.1", "--set", "alpha=0.2", "--out", str(out)]
    code, stdout, err = call(capsys, *argv)
    assert code == 2 and stdout == ""
    assert "--set alpha: given twice (alpha=0.1 and alpha=0.2); give each parameter once" in err
    assert not out.exists()
    with pytest.raises(cli.UsageError, match="n: given twice"):
        cli.parse_sets(["n=1", "m=2", " n =3"])
    assert cli.parse_sets(["alpha=0.1", "epsilon=0.2"]) == {"alpha": "0.1", "epsilon": "0.2"}


# -- signals and staging folders -------------------------------------------------------------


class _Signalling:
    """A stderr that sends ``signum`` to this process when the run says it started."""

    def __init__(self, signum: int, parent: Path) -> None:
        self.signum, self.parent = signum, parent
        self.sent = False
        self.staged: list[str] = []
        self.text = ""

    def isatty(self) -> bool:
        return False

    def flush(self) -> None:
        pass

    def write(self, text: str) -> int:
        self.text += text
        if not self.sent and "running" in text:
            self.sent = True
            # the command's handler must be in place: the default action would end pytest
            assert signal.getsignal(self.signum) not in (signal.SIG_DFL, signal.SIG_IGN, None)
            self.staged = sorted(p.name for p in self.parent.iterdir())
            os.kill(os.getpid(), self.signum)
        return len(text)


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGHUP, 129), (signal.SIGTERM, 143)])
def test_sighup_stops_a_run_like_sigterm_and_leaves_nothing(
    signum: int,
    status: int,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    stream = _Signalling(signum, tmp_path)
    monkeypatch.setattr(sys, "stderr", stream)
    before = signal.getsignal(signum)
    out = tmp_path / "out"
    code, stdout, _ = call(capsys, "run", SHORT, "--duration", "1000", "--out", str(out))
    name, err = signal.Signals(signum).name, stream.text
    assert code == status, err
    assert f"macroswarm: terminated ({name}); nothing written" in err and stdout == ""
    assert "terminated at t=" in err
    assert len(stream.staged) == 1 and stream.staged[0].startswith(".out.")
    assert f"-{os.getpid()}." in stream.staged[0]  # the staging folder names its owner
    assert list(tmp_path.iterdir()) == []  # neither the folder nor its staging
    assert signal.getsignal(signum) is before  # the handler is put back


_HOLD = (
    "import sys\n"
    "from macroswarm.files import Staging\n"
    "s = Staging(sys.argv[1])\n"
    "print(s.__enter__(), flush=True)\n"
    "sys.stdin.read()\n"
    "s.__exit__(None, None, None)\n"
)


def _holders(target: Path, k: int) -> list[tuple[subprocess.Popen[str], Path]]:
    """``k`` processes (started together), each holding a staging folder of ``target``."""
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _HOLD, str(target)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(k)
    ]
    return [(p, Path(p.stdout.readline().strip())) for p in procs]


def test_a_new_run_removes_the_staging_of_a_killed_one_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "run"
    (live, live_dir), (killed, killed_dir) = _holders(target, 2)
    try:
        killed.kill()  # SIGKILL: no clean-up of its own
        killed.wait(timeout=30)
        assert live_dir.is_dir() and killed_dir.is_dir()
        assert stale_stagings(target) == [killed_dir]
        other = [tmp_path / ".run.otherhost-1.abcdefgh", tmp_path / ".run.abcdefgh"]
        for d in other:  # another machine's, an unnamed owner's: never touched
            d.mkdir()
        code, _, err = call(capsys, "run", SHORT, "--duration", "2", "--out", str(target))
        assert code == 0, err
        assert not killed_dir.exists()
        assert live_dir.is_dir()  # a live process's staging is kept
        assert all(d.is_dir() for d in other)
        assert (target / "samples.parquet").is_file()
    finally:
        live.communicate("", timeout=30)  # it leaves its with-block: its staging goes
        if killed.poll() is None:
            killed.kill()
    assert live.returncode == 0 and not live_dir.exists()


def test_staging_of_this_process_is_never_stale(tmp_path: Path) -> None:
    staging = Staging(tmp_path / "x")
    with staging as tmp:
        assert tmp.name.startswith(".x.") and f"-{os.getpid()}." in tmp.name
        assert stale_stagings(tmp_path / "x") == []
        with Staging(tmp_path / "x") as second:  # a second staging of the same target
            assert tmp.is_dir() and second.is_dir()
    assert list(tmp_path.iterdir()) == []
