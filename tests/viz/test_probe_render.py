"""``view --html`` and ``render`` found by an adversarial probe: existing files, names, numbers.

An existing file is replaced only with ``--force`` (and then whole, through a temporary name);
a name whose extension is not the option's format, and an option's value outside its range,
are refused with exit status 2 before anything is drawn; the progress is plain lines when
stderr is not a terminal.
"""

from __future__ import annotations

import argparse
import io
import signal
from pathlib import Path

import pytest

pytest.importorskip("pyarrow")
pytest.importorskip("matplotlib")

from macroswarm import cli  # noqa: E402
from macroswarm.experiments.runs.progress import Terminated
from macroswarm.viz.viewer import cli as view_cli  # noqa: E402
from macroswarm.viz.viewer import render as render_mod  # noqa: E402
from macroswarm.viz.viewer.render import render  # noqa: E402


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """flocking-toy, 10 s sampled every 2 s: 6 frames."""
    out = tmp_path_factory.mktemp("runs") / "toy"
    assert cli.main(["run", "flocking-toy", "--duration", "10", "--out", str(out)]) == 0
    return out


def _args(configure, *argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    configure(p)
    return p.parse_args(list(argv))


def view(*argv: str) -> int:
    return view_cli.main(_args(view_cli.configure, *argv))


def render_cmd(*argv: str) -> int:
    return render_mod.main(_args(render_mod.configure, *argv))


def _partials(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if "partial" in p.name]


def test_view_html_replaces_an_existing_file_only_with_force(
    small_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    page = tmp_path / "v.html"
    page.write_text("mine")
    assert view(str(small_run), "--html", str(page)) == 2
    err = capsys.readouterr().err
    assert f"macroswarm view: error: --html '{page}' already exists" in err
    assert "--force to replace it" in err
    assert page.read_text() == "mine"
    assert view(str(small_run), "--html", str(page), "--force") == 0
    assert page.read_text().lower().startswith("<!doctype html>") and not _partials(tmp_path)
    assert view(str(small_run), "--force") == 2  # --force goes with --html
    assert "--force goes with --html" in capsys.readouterr().err
    for bad in (["--max-mb", "inf"], ["--max-mb", "nan"], ["--port", "70000"]):
        assert view(str(small_run), "--html", str(tmp_path / "w.html"), *bad) == 2
        assert f"{bad[0]} " in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.html"]


def test_render_replaces_an_existing_file_only_with_force(
    small_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gif = tmp_path / "a.gif"
    gif.write_bytes(b"mine")
    small = ["--size", "64", "--max-frames", "2"]
    assert render_cmd(str(small_run), "--gif", str(gif), *small) == 2
    err = capsys.readouterr().err
    assert f"macroswarm render: error: --gif '{gif}' already exists" in err
    assert "--force to replace it" in err and gif.read_bytes() == b"mine"
    assert render_cmd(str(small_run), "--gif", str(gif), *small, "--force") == 0
    assert gif.read_bytes()[:6] == b"GIF89a" and not _partials(tmp_path)


def test_the_extension_must_match_the_format(
    small_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert render_cmd(str(small_run), "--mp4", str(tmp_path / "x.gif")) == 2
    err = capsys.readouterr().err
    assert "the extension .gif does not match the format MP4; name it 'x.mp4'" in err
    assert f"or use --gif '{tmp_path / 'x.gif'}' for a GIF" in err
    assert render_cmd(str(small_run), "--gif", str(tmp_path / "x.mp4")) == 2
    err = capsys.readouterr().err
    assert "the extension .mp4 does not match the format GIF; name it 'x.gif'" in err
    assert "for an MP4" in err
    assert render_cmd(str(small_run), "--gif", "") == 2
    assert "give a file name" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("option", "value", "says"),
    [
        ("--fps", "0", "--fps 0: must be a number of frames per second from 0.01 to 1000"),
        ("--fps", "-5", "--fps -5: must be"),
        ("--fps", "nan", "--fps nan: must be"),
        ("--fps", "inf", "--fps inf: must be"),
        ("--size", "10", "--size 10: must be a whole number of pixels from 64 to 4096"),
        ("--size", "100000", "--size 100000: must be"),
        ("--max-frames", "0", "--max-frames 0: must be a whole number >= 1"),
        ("--trail", "-1", "--trail -1: must be a number of seconds >= 0"),
        ("--trail", "nan", "--trail nan: must be"),
    ],
)
def test_bad_numbers_name_the_option_its_value_and_the_range(
    small_run: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    option: str,
    value: str,
    says: str,
) -> None:
    assert render_cmd(str(small_run), "--gif", str(tmp_path / "a.gif"), option, value) == 2
    assert f"macroswarm render: error: {says}" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


class _Clock:
    """A stand-in for the ``time`` module of render: each reading ``step`` s after the last."""

    def __init__(self, step: float) -> None:
        self.now, self.step = 0.0, step

    def monotonic(self) -> float:
        self.now += self.step
        return self.now


def test_progress_is_plain_lines_off_a_terminal(
    small_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(render_mod, "time", _Clock(0.05))  # a quick render: 0.3 s
    stream = io.StringIO()
    r = render(small_run, tmp_path / "a.gif", size=64, progress=stream)
    assert r["frames"] == 6
    text = stream.getvalue()
    assert "\r" not in text
    assert text.splitlines() == [
        f"render: 6 frames to {tmp_path / 'a.gif'}",
        "render: done, 6/6 frames in 0 s",
    ]
    monkeypatch.setattr(render_mod, "time", _Clock(4.0))  # a slow one: a line every 10 s
    stream = io.StringIO()
    render(small_run, tmp_path / "b.gif", size=64, progress=stream)
    lines = stream.getvalue().splitlines()
    assert lines[1:] == ["render: 3/6 frames in 12 s", "render: done, 6/6 frames in 24 s"]


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_is_a_bar_on_a_terminal(small_run: Path, tmp_path: Path) -> None:
    stream = _Tty()
    render(small_run, tmp_path / "a.gif", size=64, progress=stream)
    text = stream.getvalue()
    assert text.startswith("\rrender: [") and text.endswith("6/6 frames\n")


def test_sighup_and_sigterm_give_their_exit_status(
    small_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch
) -> None:
    for signum, status in ((signal.SIGHUP, 129), (signal.SIGTERM, 143)):

        def stop(*a, signum=signum, **k):
            raise Terminated(signum)

        monkeypatch.setattr(render_mod, "_write_gif", stop)
        assert render_cmd(str(small_run), "--gif", str(tmp_path / "a.gif"), "--size", "64") == (
            status
        )
        name = signal.Signals(signum).name
        assert f"macroswarm render: terminated ({name}); nothing written" in (
            capsys.readouterr().err
        )
        assert list(tmp_path.iterdir()) == []
