"""Bad scenarios and run configurations found by an adversarial probe: each refused up front."""

from __future__ import annotations

import json
import shlex
import textwrap
from pathlib import Path
from typing import Any

import pytest
from cli_helpers import call

from macroswarm.core import vec
from macroswarm.experiments import RunConfigError, run_scenario
from macroswarm.experiments.runs import run as runmod
from macroswarm.metrics import nearest, speed
from macroswarm.scenarios import Param, Scenario, load_errors, scenarios
from macroswarm.sim import Simulation
from macroswarm.sim.world import deployments

TINY = ["--set", "n=5", "--duration", "2"]
"""flocking-toy at 5 devices for 2 s: a run of a fraction of a second."""


def grid_build(n: int, metrics: dict[str, Any]) -> Any:
    """A build whose swarm is ``n`` devices on a line, computing ``metrics``."""

    def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
        sim = Simulation(
            lambda: vec(0.0, 0.0, 0.0),
            deployments.grid((0.0, 0.0), (float(n - 1), 0.0), 1.0),
            replicas=p["replicas"],
            seed=p["seed"],
            radius=1.5,
            backend=p["backend"],
        )
        return sim, {"record_every": 1.0, "metrics": metrics}

    return build


# -- 1. memory -------------------------------------------------------------------------------


def test_a_billion_devices_is_refused_before_anything_is_built(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "o"
    code, _, err = call(capsys, "run", "rescue", "--set", "explorers=1000000000", "--out", str(out))
    assert code == 2, err
    assert "scenario 'rescue' with 1,000,000,005 devices x 1 replica(s) needs about" in err
    assert "more than this machine's" in err and "GB" in err
    assert "reduce the devices (at most about" in err
    # circle-large builds its lattice of n drones first thing: 100 000 of them need ~2 GB
    monkeypatch.setattr(runmod, "machine_memory", lambda: 1_000_000_000)
    monkeypatch.setattr(
        runmod, "_build", lambda *a: pytest.fail("built although the memory check refuses")
    )
    code, _, err = call(capsys, "run", "circle-large", "--set", "n=100000", "--out", str(out))
    assert code == 2
    assert "'circle-large' with 100,000 devices x 1 replica(s) needs about" in err
    assert "this machine's 1.0 GB" in err
    assert not out.exists()


def test_a_million_replicas_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = call(
        capsys, "run", "flocking-toy", "--replicas", "1000000", "--out", str(tmp_path / "o")
    )
    assert code == 2, err
    assert "50 devices x 1,000,000 replica(s) needs about" in err
    assert "--replicas (at most" in err and not (tmp_path / "o").exists()


def test_pairwise_metrics_count_n_squared(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # vicsek's nearest / min_distance make (B, N, N) arrays: 40 000 devices need ~100 GB
    code, _, err = call(
        capsys, "run", "vicsek", "--set", "rows=200", "--set", "cols=200", "--out", str(tmp_path)
    )
    assert code == 2 and "metrics over every pair of devices" in err, err


def test_the_built_simulation_is_checked_too(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a scenario that neither declares its pair metric nor has an ``n``: only the built
    # simulation shows 3000 devices and nearest's (N, N) arrays (about 0.6 GB)
    sc = Scenario(
        name="pairs",
        summary="",
        params={},
        build=grid_build(3000, {"nearest": nearest}),
        duration=2.0,
        metrics={"nearest": "m"},
    )
    assert sc.device_count({}) is None
    monkeypatch.setattr(runmod, "machine_memory", lambda: 500_000_000)
    with pytest.raises(RunConfigError, match="metrics over every pair of devices") as e:
        run_scenario(sc, {}, {}, tmp_path / "o")
    assert "scenario 'pairs' with 3,000 devices" in str(e.value)
    assert "this machine's 0.5 GB" in str(e.value) and not (tmp_path / "o").exists()
    # flocking-toy's 1000 devices in its 50 m box all hear each other: K ~ N (~0.6 GB), which
    # only the initial positions tell (before the build, 32 slots a device are assumed)
    monkeypatch.setattr(runmod, "machine_memory", lambda: 400_000_000)
    with pytest.raises(RunConfigError, match="1,000 devices x 1 replica"):
        run_scenario("flocking-toy", {"n": 1000}, {"duration": 2.0}, tmp_path / "o")


def test_little_memory_available_now_is_a_warning(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(runmod, "available_memory", lambda: 1_000_000)
    code, _, err = call(capsys, "run", "flocking-toy", *TINY, "--out", str(tmp_path / "o"))
    assert code == 0, err
    assert "macroswarm: warning: this run needs about" in err and "1 MB is available now" in err


def test_the_estimate_of_every_ready_scenario_at_its_defaults_is_modest() -> None:
    # never refuse what the suite or the README runs: every default run, as the command
    # estimates it before building, is well below any machine's memory
    for name, sc in scenarios().items():
        p = sc.resolve({})
        n = sc.device_count(p)
        assert n is not None, name
        parts = runmod.estimate_memory(
            n,
            sc.replicas,
            capacity=min(n, runmod.DEFAULT_CAPACITY),
            samples=runmod._samples(sc.duration, p.get("record_every")),
            columns=7 + 3 * len(sc.columns),
            pair_metrics=sc.pair_metrics,
        )
        assert 0.1e9 < sum(parts.values()) < 0.5e9, (name, parts)
    # the README's large run: a 10 000-drone V for an hour and a half, on JAX
    big = runmod.estimate_memory(
        10_000, 1, capacity=32, samples=541, columns=16, backend="jax", picture=True
    )
    assert sum(big.values()) < 2e9, big


def test_the_estimate_grows_with_each_size() -> None:
    base = {"capacity": 16, "samples": 11, "columns": 10}
    one = sum(runmod.estimate_memory(100, 1, **base).values())
    assert sum(runmod.estimate_memory(1000, 1, **base).values()) > one
    assert sum(runmod.estimate_memory(100, 10, **base).values()) > one
    assert sum(runmod.estimate_memory(100, 1, **{**base, "capacity": 64}).values()) > one
    assert sum(runmod.estimate_memory(100, 1, pair_metrics=True, **base).values()) > one
    assert sum(runmod.estimate_memory(100, 1, backend="jax", **base).values()) > one


# -- 2. defaults outside their own range -----------------------------------------------------


@pytest.mark.parametrize(
    ("param", "shown"),
    [
        (Param(2.0, "a weight", float, min=0.0, max=1.0), "[0..1]"),
        (Param(0, "devices", int, min=1), "[1..1e+09]"),
        (Param("c", "a mode", str, choices=("a", "b")), "{a, b}"),
        (Param("fast", "a speed", float), "[-1e+09..1e+09]"),
        (Param(2e9, "unbounded", float), "[-1e+09..1e+09]"),
    ],
)
def test_a_default_outside_its_range_is_refused_when_defined(param: Param, shown: str) -> None:
    with pytest.raises(ValueError) as e:
        Scenario(name="bad-default", summary="", params={"w": param}, build=grid_build(3, {}))
    msg = str(e.value)
    assert msg.startswith(
        f"scenario 'bad-default': parameter 'w' has the default {param.default!r}"
    )
    assert f"outside its own range {shown}" in msg


def test_an_unset_default_and_a_failing_joint_check() -> None:
    Scenario(name="ok", summary="", params={"r": Param(None, "m", float, min=0)}, build=print)

    def check(p: dict[str, Any]) -> None:
        if p["lo"] > p["hi"]:
            raise ValueError("lo must be <= hi")

    with pytest.raises(ValueError, match="'bad': its defaults fail its own check: lo must be"):
        Scenario(
            name="bad",
            summary="",
            params={"lo": Param(2.0, "", float), "hi": Param(1.0, "", float)},
            build=print,
            check=check,
        )


def test_every_ready_scenario_has_defaults_in_range() -> None:
    assert load_errors() == {}
    for name, sc in scenarios().items():
        for k, p in sc.params.items():
            if p.default is not None:
                assert p.check(k, p.default) == p.default, (name, k)


def test_a_user_file_with_a_bad_default_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.py"
    path.write_text(
        textwrap.dedent(
            """
            from macroswarm.scenarios import Param, Scenario

            SCENARIO = Scenario(
                name="bad", summary="", build=print,
                params={"alpha": Param(1.5, "a weight", float, min=0.0, max=1.0)},
            )
            """
        )
    )
    code, _, err = call(capsys, "run", str(path), "--out", str(tmp_path / "o"))
    assert code == 2
    assert "scenario 'bad': parameter 'alpha' has the default 1.5, outside its own range" in err


# -- 3. failures that would never happen -----------------------------------------------------


def test_explicit_failures_after_the_end_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = call(
        capsys, "run", "v-shape", "--set", "failure_fraction=0.2", "--duration", "100",
        "--out", str(tmp_path / "o"),
    )  # fmt: skip
    assert code == 2
    assert (
        "macroswarm: error: --set failure_fraction=0.2: the devices fail at failure_at = 300 s "
        "(on the first tick after it), but the run ends at 100 s: the failures would never "
        "happen; set failure_at below the duration (e.g. --set failure_at=50)"
    ) in err
    code, _, err = call(
        capsys, "run", "towards-leader", "--set", "failure_fraction=0.1", "--set",
        "failure_at=300", "--duration", "300", "--out", str(tmp_path / "o"),
    )  # fmt: skip
    assert code == 2 and "--set failure_at=300 --set failure_fraction=0.1: " in err
    assert not (tmp_path / "o").exists()


def test_failures_from_the_defaults_after_the_end_are_a_warning() -> None:
    p = {"failure_fraction": 0.2, "failure_at": 300.0}
    warn = runmod.check_failures(p, 100.0, explicit=())
    assert warn is not None and warn.startswith("failure_fraction = 0.2: the devices fail at")
    assert runmod.check_failures(p, 301.0, explicit={"failure_fraction"}) is None
    assert runmod.check_failures({**p, "failure_fraction": 0.0}, 10.0, {"failure_at"}) is None
    assert runmod.check_failures({"x": 1}, 10.0, {"x"}) is None

    sc = Scenario(
        name="late-failures",
        summary="",
        params={
            "failure_fraction": Param(0.5, "", float, min=0.0, max=0.9),
            "failure_at": Param(60.0, "", float, min=0.0),
        },
        build=grid_build(3, {}),
        duration=4.0,
    )
    with pytest.raises(RunConfigError, match="failures would never happen"):
        runmod.check_failures(sc.resolve({}), 4.0, explicit={"failure_at"})
    assert "would never happen" in (runmod.check_failures(sc.resolve({}), 4.0) or "")


# -- 4. and 5. what build returns --------------------------------------------------------------


def test_metrics_other_than_declared_are_refused(tmp_path: Path) -> None:
    sc = Scenario(
        name="mismatch",
        summary="",
        params={},
        build=grid_build(3, {"speed": speed, "extra": speed}),
        duration=2.0,
        metrics={"speed": "m/s", "gone": "m"},
    )
    with pytest.raises(RunConfigError) as e:
        run_scenario(sc, {}, {}, tmp_path / "o")
    assert str(e.value) == (
        "scenario 'mismatch': its build computes other metrics than its Scenario(metrics=...) "
        "declares (computed but not declared: extra; declared but not computed: gone); make "
        "the two name the same metrics"
    )
    assert not (tmp_path / "o").exists()


def test_every_ready_scenario_computes_the_metrics_it_declares() -> None:
    for name, sc in scenarios().items():
        st = runmod.check_settings(sc, {})
        _, run = runmod._build(sc, {**sc.resolve({}), **st})
        assert set(run["metrics"]) == set(sc.metrics), name


@pytest.mark.parametrize(
    ("returned", "got"),
    [
        (3, "int"),
        (None, "NoneType"),
        ((1, {}), "a tuple of 2: (int, dict)"),
        (("sim",), "a tuple of 1: (str)"),
    ],
)
def test_a_build_returning_the_wrong_type_is_refused(
    returned: Any, got: str, tmp_path: Path
) -> None:
    sc = Scenario(name="wrong", summary="", params={}, build=lambda p: returned, duration=2.0)
    with pytest.raises(RunConfigError) as e:
        run_scenario(sc, {}, {}, tmp_path / "o")
    assert str(e.value) == (
        f"scenario 'wrong': build() must return (Simulation, run options), got {got}"
    )


def test_a_user_file_whose_build_returns_an_int_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "three.py"
    path.write_text(
        "from macroswarm.scenarios import Scenario\n"
        "SCENARIO = Scenario(name='three', summary='', params={}, build=lambda p: 3)\n"
    )
    code, _, err = call(capsys, "run", str(path), "--out", str(tmp_path / "o"))
    assert code == 2
    assert err == (
        "macroswarm: error: scenario 'three': build() must return (Simulation, run options), "
        "got int\n"
    )
    assert not (tmp_path / "o").exists()


# -- 6. a scenario that is no Python file ------------------------------------------------------


def test_a_toml_or_text_file_is_no_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = call(capsys, "run", "exp.toml", "--out", "o")
    assert code == 2
    assert err == (
        "macroswarm: error: 'exp.toml': scenario files are Python (.py); sweeps take .toml: "
        "macroswarm sweep exp.toml\n"
    )
    (tmp_path / "notes").write_text("hello\n")
    for spec in ("notes.txt", "notes", "sub/dir/thing"):
        code, _, err = call(capsys, "run", spec, "--out", "o")
        assert code == 2
        assert f"'{spec}' is not a scenario: scenario files are Python (.py)" in err, err
    code, _, err = call(capsys, "run", "vicsk", "--out", "o")  # a name, mistyped
    assert code == 2 and "did you mean 'vicsek'" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes"]


# -- 7. and 8. rerun ---------------------------------------------------------------------------


def test_a_bad_value_in_run_json_is_named_as_coming_from_there(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "r"
    code, _, err = call(capsys, "run", "flocking-toy", *TINY, "--out", str(run))
    assert code == 0, err
    good = (run / "run.json").read_text()
    where = f"macroswarm: error: {run / 'run.json'}: "
    for part, key, value, expected in (
        ("params", "n", 0, "params: n=0: must be >= 1 (devices)"),
        ("params", "n", 2.5, "params: n=2.5: expected a whole number (devices)"),
        ("params", "nope", 1, "unknown parameter(s) nope for scenario 'flocking-toy'"),
        ("settings", "replicas", 0, "settings.replicas = 0: must be a whole number >= 1"),
        ("settings", "duration", 3.0, "settings.duration = 3: must be a whole number of samples"),
    ):
        cfg = json.loads(good)
        cfg[part][key] = value
        (run / "run.json").write_text(json.dumps(cfg))
        code, _, err = call(capsys, "rerun", str(run), "--out", str(tmp_path / "again"))
        assert code == 2
        assert err.startswith(where + expected), err
        assert "--set" not in err
    assert not (tmp_path / "again").exists()
    (run / "run.json").write_text(good)
    code, _, err = call(capsys, "rerun", str(run), "--out", str(tmp_path / "again"))
    assert code == 0, err


def test_rerun_of_failures_edited_after_the_end_names_run_json(tmp_path: Path) -> None:
    folder = tmp_path / "r"
    folder.mkdir()
    (folder / "run.json").write_text(
        json.dumps(
            {
                "scenario": "v-shape",
                "source": "v-shape",
                "params": {"failure_fraction": 0.2, "failure_at": 900.0},
                "settings": {"duration": 600.0},
            }
        )
    )
    with pytest.raises(RunConfigError) as e:
        runmod.rerun(folder, tmp_path / "again")
    assert str(e.value).startswith(f"{folder / 'run.json'}: params.failure_fraction = 0.2: ")
    assert "edit params.failure_at below 600 or settings.duration above 900" in str(e.value)


SWARM_LOCAL_COMMAND = (
    "macroswarm swarm-local 4 constant-movement --set rows=2 --set cols=2 --duration 10.0 "
    "--seed 0 --period 1.0 --record-every 1.0"
)


def test_rerun_of_a_swarm_local_folder_says_how_to_repeat_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # what `macroswarm swarm-local` writes: kind, the command that repeats it, no settings
    folder = tmp_path / "sl"
    folder.mkdir()
    record = {
        "kind": "swarm-local",
        "command": SWARM_LOCAL_COMMAND,
        "scenario": "constant-movement",
        "params": {**scenarios()["constant-movement"].resolve({"rows": 2, "cols": 2})},
        "swarm_local": {
            "devices": 4, "duration": 10.0, "seed": 0, "period": 1.0, "record_every": 1.0,
        },
        "macroswarm": "0",
    }  # fmt: skip
    (folder / "run.json").write_text(json.dumps(record))
    code, _, err = call(capsys, "rerun", str(folder), "--out", str(tmp_path / "x"))
    assert code == 2
    assert err == (
        f"macroswarm: error: '{folder}' was written by `macroswarm swarm-local` (the device "
        f"runtime), not by `macroswarm run`; repeat it with `{SWARM_LOCAL_COMMAND} --out "
        "NEW_DIR`\n"
    )
    # without the command line, it is rebuilt from the parameters and the device settings
    (folder / "run.json").write_text(
        json.dumps({k: v for k, v in record.items() if k != "command"})
    )
    code, _, err = call(capsys, "rerun", str(folder), "--out", str(tmp_path / "x"))
    assert code == 2 and f"repeat it with `{SWARM_LOCAL_COMMAND} --out NEW_DIR`" in err
    # an older folder holds runtime.json only
    (folder / "run.json").unlink()
    runtime = {"devices": 4, "transport": "zenoh (peer, loopback)", "period": 1.0}
    runtime.update(scenario="constant-movement", params=record["params"])
    (folder / "runtime.json").write_text(json.dumps(runtime))
    code, _, err = call(capsys, "rerun", str(folder), "--out", str(tmp_path / "x"))
    assert code == 2 and "was written by `macroswarm swarm-local` (the device runtime)" in err
    command = err.split("repeat it with `")[1].split("`")[0]
    assert shlex.split(command) == [
        *shlex.split("macroswarm swarm-local 4 constant-movement --set rows=2 --set cols=2"),
        *("--period", "1.0", "--out", "NEW_DIR"),
    ]
    assert not (tmp_path / "x").exists()
