"""The ``macroswarm`` command, called in-process through :func:`macroswarm.cli.main`.

Every registered scenario (including ones added later) gets a short run through the command;
every bad input gets exit status 2, a message that says what is wrong, and nothing written.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import call

from macroswarm import cli
from macroswarm.experiments.runs import progress
from macroswarm.files import Staging
from macroswarm.scenarios import Param, Scenario, load_errors, registry, scenarios
from macroswarm.viz import trace

ALL = sorted(scenarios())
SHORT = "flocking-toy"  # a cheap scenario for the error cases


def leftovers(folder: Path) -> list[str]:
    """Everything in ``folder`` (staging folders are hidden: they start with a dot)."""
    return sorted(p.name for p in folder.iterdir())


# -- list ----------------------------------------------------------------------------------


def test_every_scenario_module_loads() -> None:
    assert load_errors() == {}
    assert {"demo-vshape", "moving-gradient", "flocking-toy"} <= set(ALL)


def test_list_shows_every_registered_scenario(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = call(capsys, "list")
    assert code == 0, err
    lines = out.splitlines()
    assert len(lines) == len(ALL)
    for name, line in zip(ALL, lines, strict=True):
        assert line.split()[0] == name
        assert scenarios()[name].summary in line


def test_list_verbose_shows_everything_about_each(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = call(capsys, "list", "-v")
    assert code == 0
    for name, sc in scenarios().items():
        block = out[out.index(f"{name} ") :]
        block = block[: block.index("samples.parquet columns")]
        assert f"default duration: {sc.duration:g} s" in block
        for key in sc.params:
            assert f"      {key}=" in block
        for key, meaning in sc.metrics.items():
            assert f"      {key}: {meaning}" in block
    for sc in scenarios().values():
        for key, meaning in sc.columns.items():
            assert f"      {key}: {meaning}" in out


def test_docs_list_every_scenario_with_its_metrics_and_columns() -> None:
    doc = (Path(__file__).resolve().parents[2] / "docs" / "cli.md").read_text()
    for name, sc in scenarios().items():
        assert f"### `{name}`" in doc, name
        section = doc[doc.index(f"### `{name}`") :]
        section = section[: section.find("\n### ", 4)]
        assert f"{sc.duration:g} s" in section, name
        for key in [*sc.metrics, *sc.columns]:
            assert f"`{key}`" in section, (name, key)


# -- a short run of every scenario ---------------------------------------------------------


@pytest.mark.parametrize("name", ALL)
def test_short_run_of_every_scenario(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    every = scenarios()[name].params.get("record_every")
    duration = 2 * max(1.0, float(every.default)) if every is not None else 4.0
    out = tmp_path / "run"
    code, stdout, err = call(
        capsys, "run", name, "--duration", f"{duration:g}", "--replicas", "1",
        "--backend", "numpy", "--out", str(out), "--json",
    )  # fmt: skip
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["scenario"] == name
    assert Path(summary["out"]) == out.absolute()
    files = {p.name for p in out.iterdir()}
    assert any(f.endswith(".parquet") for f in files) or any(out.rglob("*.parquet")), files
    assert "run.json" in files
    assert "trace.png" in files
    assert (out / "trace.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    saved = json.loads((out / "run.json").read_text())
    assert saved["params"] == summary["params"]
    assert leftovers(tmp_path) == ["run"]
    # what `list -v` and docs/cli.md say the results hold is what they hold
    sc = scenarios()[name]
    assert set(summary["metrics"]) == set(sc.metrics), "declare every metric, meaning and unit"
    recorded = json.loads((out / "config.json").read_text())["recording"]["outputs"]
    assert set(recorded) == set(sc.columns), "declare every recorded column, meaning and unit"
    assert all(len(text) > 10 for text in [*sc.metrics.values(), *sc.columns.values()])


# -- the JSON summary ----------------------------------------------------------------------


def test_json_output_shape(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r"
    code, stdout, err = call(
        capsys, "run", SHORT, "--set", "n=12", "--set", "noise=0.2", "--seed", "3",
        "--replicas", "2", "--duration", "6", "--out", str(out), "--json",
    )  # fmt: skip
    assert code == 0, err
    assert stdout.count("\n") == 1  # exactly one JSON object, on one line
    s = json.loads(stdout)
    assert {"scenario", "params", "metrics", "wall_s", "out"} <= set(s)
    assert s["scenario"] == SHORT
    defaults = {k: p.default for k, p in scenarios()[SHORT].params.items()}
    assert s["params"] == {**defaults, "n": 12, "noise": 0.2}
    assert s["settings"] == {"seed": 3, "replicas": 2, "duration": 6.0, "backend": "numpy"}
    assert set(s["metrics"]) == {"order", "spread"}
    for name, value in s["metrics"].items():
        assert isinstance(value, float), name
        per = s["metrics_per_replica"][name]
        assert len(per) == 2
        assert value == pytest.approx(sum(per) / 2)
    assert 0.0 <= s["metrics"]["order"] <= 1.0
    assert isinstance(s["wall_s"], float) and s["wall_s"] >= 0
    assert Path(s["out"]).is_dir()


def test_plain_output_is_a_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r"
    code, stdout, _ = call(capsys, "run", SHORT, "--duration", "4", "--out", str(out))
    assert code == 0
    assert "order" in stdout and "spread" in stdout
    assert str(out / "trace.png") in stdout


def test_default_out_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    code, stdout, err = call(capsys, "run", SHORT, "--duration", "2", "--json")
    assert code == 0, err
    (made,) = (tmp_path / "runs").iterdir()
    assert made.name.startswith(f"{SHORT}-") and len(made.name) == len(SHORT) + 16
    assert Path(json.loads(stdout)["out"]) == made


def test_demo_says_where_the_picture_is(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    demo = scenarios()[cli.DEMO]
    monkeypatch.setitem(registry._REGISTRY, cli.DEMO, dataclasses.replace(demo, duration=5.0))
    out = tmp_path / "demo"
    code, stdout, err = call(capsys, "demo", "--out", str(out))
    assert code == 0, err
    assert f"picture: {out / 'trace.png'}" in stdout
    assert (out / "trace.png").is_file()


# -- bad input: exit 2, a clear message, nothing written ------------------------------------


def check_error(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, argv: list[str], *expected: str
) -> str:
    out = tmp_path / "out"
    code, stdout, err = call(capsys, *argv, "--out", str(out))
    assert code == 2, err
    assert stdout == ""
    for text in expected:
        assert text in err
    assert not out.exists()
    return err


def test_unknown_scenario_lists_the_known_ones(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    check_error(capsys, tmp_path, ["run", "no-such-thing"], "unknown scenario", *ALL)


def test_unknown_set_key_lists_the_valid_ones(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    keys = sorted(scenarios()[SHORT].params)
    check_error(
        capsys, tmp_path, ["run", SHORT, "--set", "bogus=1"], "unknown parameter", "bogus", *keys
    )


@pytest.mark.parametrize(
    ("setting", "expected"),
    [
        ("n=abc", "expected a value of type int"),
        ("n=2.5", "expected a value of type int"),
        ("radius=far", "expected a value of type float"),
        ("radius=nan", "expected a number"),
        ("n=0", "must be >= 1"),
        ("alpha=1.5", "must be <= 1"),
    ],
)
def test_bad_values(
    setting: str, expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    check_error(capsys, tmp_path, ["run", SHORT, "--set", setting], expected)


@pytest.mark.parametrize("item", ["n", "=3", ""])
def test_malformed_set(item: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    check_error(capsys, tmp_path, ["run", SHORT, "--set", item], "KEY=VALUE")


@pytest.mark.parametrize(
    ("option", "expected"),
    [
        (["--replicas", "0"], "--replicas"),
        (["--duration", "-1"], "--duration"),
        (["--duration", "inf"], "--duration"),
        (["--seed", "-1"], "--seed"),
        (["--seed", "x"], "invalid int value"),
        (["--backend", "torch"], "invalid choice"),
    ],
)
def test_bad_options(
    option: list[str], expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    check_error(capsys, tmp_path, ["run", SHORT, *option], expected)


def test_output_under_a_file_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    code, stdout, err = call(capsys, "run", SHORT, "--out", str(blocker / "sub" / "out"))
    assert code == 2
    assert "not a folder" in err and stdout == ""
    assert leftovers(tmp_path) == ["file.txt"]


def test_existing_non_empty_output_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    code, _, err = call(capsys, "run", SHORT, "--out", str(out))
    assert code == 2 and "not empty" in err
    assert leftovers(out) == ["keep.txt"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write anywhere")
def test_unwritable_output_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        code, _, err = call(capsys, "run", SHORT, "--out", str(locked / "out"))
        assert code == 2 and "not writable" in err
        assert leftovers(locked) == []
    finally:
        locked.chmod(0o700)


# -- a run that fails leaves nothing --------------------------------------------------------


def _failing(stage: str) -> Scenario:
    def build(p: dict) -> tuple:
        sim, run = scenarios()[SHORT].build(
            {**{k: v.default for k, v in scenarios()[SHORT].params.items()}, **p}
        )
        if stage == "build":
            raise RuntimeError("boom in build")

        class Failing:
            def __getattr__(self, name: str) -> object:
                return getattr(sim, name)

            def run(self, **kw: object) -> object:
                raise RuntimeError("boom in run")

        return Failing(), run

    return Scenario(name="test-failing", summary="fails", params={}, build=build, duration=2.0)


@pytest.mark.parametrize("stage", ["build", "run"])
def test_failing_run_leaves_nothing(
    stage: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(registry._REGISTRY, "test-failing", _failing(stage))
    out = tmp_path / "deep" / "out"
    code, stdout, err = call(capsys, "run", "test-failing", "--out", str(out))
    assert code == 1
    assert f"boom in {stage}" in err and "nothing written" in err
    assert stdout == ""
    assert leftovers(tmp_path) == []  # neither the folder, nor its staging, nor "deep"


def test_failure_while_saving_leaves_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from macroswarm.experiments.runs import run as run_module

    real = run_module.write_json

    def broken(path: Path, obj: object) -> None:
        if Path(path).name == "outcome.json":
            raise OSError("disk full")
        real(path, obj)

    monkeypatch.setattr(run_module, "write_json", broken)
    out = tmp_path / "out"
    code, _, err = call(capsys, "run", SHORT, "--duration", "2", "--out", str(out))
    assert code == 1 and "disk full" in err and "nothing written" in err
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("error", [MemoryError, OSError])
def test_a_failing_picture_keeps_the_data(
    error: type[Exception],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def broken(*args: object, **kwargs: object) -> None:
        raise error("no memory left for the picture")

    monkeypatch.setattr("macroswarm.viz.trace.save_trace", broken)
    out = tmp_path / "out"
    code, stdout, err = call(capsys, "run", SHORT, "--duration", "4", "--out", str(out))
    assert code == 0, err
    assert "warning: the picture failed, the data is kept" in err and error.__name__ in err
    files = set(leftovers(out))
    assert {"samples.parquet", "metrics.parquet", "run.json", "outcome.json"} <= files
    assert "trace.png" not in files and "picture:" not in stdout
    outcome = json.loads((out / "outcome.json").read_text())
    assert outcome["warnings"] and "picture failed" in outcome["warnings"][0]
    assert leftovers(tmp_path) == ["out"]


# -- the registry's parameters ---------------------------------------------------------------


def test_param_parsing() -> None:
    flag = Param(False, "a flag", bool)
    assert flag.parse("f", "yes") is True and flag.parse("f", "0") is False
    with pytest.raises(ValueError, match="type bool"):
        flag.parse("f", "maybe")
    choice = Param("a", "a choice", str, choices=("a", "b"))
    with pytest.raises(ValueError, match="one of a, b"):
        choice.parse("c", "z")


def test_reserved_parameter_names_are_refused() -> None:
    with pytest.raises(ValueError, match="run settings"):
        registry.register(
            Scenario(name="x-bad", summary="", params={"seed": Param(0, "")}, build=lambda p: p)
        )


def test_duration_that_is_not_whole_samples_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    every = scenarios()[SHORT].params["record_every"].default
    err = check_error(capsys, tmp_path, ["run", SHORT, "--duration", f"{every * 2.5:g}"], "try")
    assert "--duration" in err and "record_every" in err


# -- the JAX backend, the progress bar, the picture, the staging folder -----------------------


def test_jax_backend_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("jax")
    out = tmp_path / "jax"
    argv = ["run", SHORT, "--set", "n=10", "--duration", "4", "--backend", "jax"]
    code, stdout, err = call(capsys, *argv, "--out", str(out), "--json")
    assert code == 0, err
    s = json.loads(stdout)
    assert s["settings"]["backend"] == "jax"
    assert json.loads((out / "config.json").read_text())["backend"] == "jax"


def test_jax_runs_share_a_compilation_cache(tmp_path: Path) -> None:
    """With MACROSWARM_JAX_CACHE, a JAX run stores its compiled chunk there and a second
    identical run loads it instead of compiling; ``off`` keeps nothing."""
    pytest.importorskip("jax")
    import subprocess
    import sys

    cache = tmp_path / "cache"
    argv = ["run", "moving-gradient", "--duration", "5", "--backend", "jax", "--json"]

    def start(env_value: str, out: str) -> tuple[subprocess.Popen, Path]:
        env = {
            **os.environ,
            "MACROSWARM_JAX_CACHE": env_value,
            "XDG_CACHE_HOME": str(tmp_path),
            "JAX_LOG_COMPILES": "1",  # JAX then logs persistent-cache hits as warnings
        }
        log = tmp_path / f"{out}.stderr"
        with log.open("w") as err:
            proc = subprocess.Popen(
                [sys.executable, "-m", "macroswarm.cli", *argv, "--out", str(tmp_path / out)],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=err,
            )
        return proc, log

    def finish(run: tuple[subprocess.Popen, Path]) -> str:
        proc, log = run
        try:
            proc.wait(timeout=300)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        assert proc.returncode == 0, log.read_text()
        return log.read_text()

    hit = "Persistent compilation cache hit for 'jit_chunk'"
    off = start("off", "c")  # independent of the other two: it runs beside them
    try:
        assert hit not in finish(start(str(cache), "a"))
        first = sorted(p.name for p in cache.iterdir())
        assert first, "nothing was cached"
        assert hit in finish(start(str(cache), "b"))  # the second run reuses the compiled chunk
        assert sorted(p.name for p in cache.iterdir()) == first
    finally:
        off_log = finish(off)
    assert hit not in off_log
    assert not (tmp_path / "macroswarm").exists()  # the default folder was never made


def test_default_jax_cache_folder(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("MACROSWARM_JAX_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cli.jax_cache_dir() == tmp_path / "macroswarm" / "jax"
    monkeypatch.setenv("MACROSWARM_JAX_CACHE", "OFF")
    assert cli.jax_cache_dir() is None
    monkeypatch.setenv("MACROSWARM_JAX_CACHE", str(tmp_path / "x"))
    assert cli.jax_cache_dir() == tmp_path / "x"


class FakeTty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_on_a_terminal() -> None:
    sc = scenarios()[SHORT]
    params = {k: p.default for k, p in sc.params.items()}
    sim, run = sc.build({**params, "seed": 0, "replicas": 1, "duration": 8.0, "backend": "numpy"})
    stream = FakeTty()
    with pytest.MonkeyPatch.context() as mp:  # a clock that ticks 1 s per call: every redraw
        mp.setattr(progress.time, "perf_counter", iter(range(10_000)).__next__)
        result = progress.run_with_progress(sim, 8.0, run, stream=stream, label="x")
    text = stream.getvalue()
    assert "\r" in text and "100%" in text and "t=8/8 s" in text and "ETA" in text
    assert "x: done, 8 s simulated" in text
    assert result.metrics["order"].shape == (4, 1)


def test_progress_spinner_when_the_simulation_cannot_report() -> None:
    class Slow:
        def run(self, duration: float) -> str:
            import time

            time.sleep(0.5)
            return "ok"

    stream = FakeTty()
    assert progress.run_with_progress(Slow(), 1.0, {}, stream=stream, label="s") == "ok"
    assert "running" in stream.getvalue() and "s: done" in stream.getvalue()


def test_trace_draws_obstacles_points_and_survives_no_samples(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    pos = rng.uniform(0, 100, size=(30, 2, 25, 3))
    alive = np.ones((30, 2, 25), bool)
    alive[10:, 0, :5] = False
    png = trace.save_trace(
        tmp_path / "a.png",
        pos,
        alive=alive,
        times=np.arange(30.0),
        obstacles=[[50, 50], [20, 80]],
        obstacle_radius=[5.0, 8.0],
        points=np.array([[10.0, 10.0, 0.0]]),
    )
    assert Path(png).read_bytes()[:4] == b"\x89PNG"
    trace.save_trace(tmp_path / "b.png", np.zeros((0, 1, 4, 3)), obstacles=[[1.0, 1.0]])
    assert (tmp_path / "b.png").is_file()


def test_staging_commits_whole_or_not_at_all(tmp_path: Path) -> None:
    target = tmp_path / "a" / "b" / "run"
    staging = Staging(target)
    with pytest.raises(RuntimeError), staging as tmp:
        (tmp / "x.txt").write_text("half")
        raise RuntimeError("stop")
    assert leftovers(tmp_path) == []
    empty = tmp_path / "empty"
    empty.mkdir()
    staging = Staging(empty)
    with staging as tmp:
        (tmp / "x.txt").write_text("whole")
        staging.commit()
    assert leftovers(empty) == ["x.txt"]
    assert leftovers(tmp_path) == ["empty"]
    mask = os.umask(0o022)
    os.umask(mask)
    assert empty.stat().st_mode & 0o777 == 0o777 & ~mask  # not mkdtemp's private 0700


def test_a_reader_that_goes_away_is_no_failed_run() -> None:
    """``macroswarm list -v | head``: the pipe closes early; no 'the run failed' message."""
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-m", "macroswarm", "list", "-v"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    proc.stdout.close()  # the reader has gone before anything was written
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "failed" not in err and "Traceback" not in err and "BrokenPipe" not in err, err
    assert proc.returncode == 141


def test_an_unexpected_error_outside_a_run_is_not_called_a_failed_run(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from macroswarm import cli

    def broken(args: object) -> int:
        raise RuntimeError("boom in list")

    monkeypatch.setattr(cli, "cmd_list", broken)
    code, _, err = call(capsys, "list")
    assert code == 1
    assert "list failed: RuntimeError: boom in list" in err and "run failed" not in err
