"""Run folders: run_scenario, rerun, user scenario files, entry points, --out edge cases."""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from cli_helpers import call

from macroswarm import cli
from macroswarm.experiments import RunConfigError, run_scenario
from macroswarm.scenarios import find, registry, scenarios

SHORT = "flocking-toy"

USER_FILE = """
from macroswarm.core import vec
from macroswarm.metrics import centroid_axis, speed
from macroswarm.scenarios import Param, Scenario
from macroswarm.sim import Simulation, deployments


def build(p):
    sim = Simulation(
        lambda: vec(p["vx"], 0.0, 0.0),
        deployments.grid((0.0, 0.0), (20.0, 20.0), 10.0, 1.0),
        replicas=p["replicas"],
        seed=p["seed"],
        radius=15.0,
        max_speed=5.0,
        backend=p["backend"],
    )
    return sim, {"record_every": 1.0, "metrics": {"speed": speed, "cx": centroid_axis(0)}}


patrol = Scenario(
    name="patrol",
    summary="a user's scenario: everyone moves along +x",
    params={"vx": Param(1.0, "speed along x, m/s", float, min=0.0, max=5.0)},
    build=build,
    duration=5.0,
    metrics={"speed": "mean speed, m/s", "cx": "centroid x, m"},
)
drift = Scenario(name="drift", summary="another", params=patrol.params, build=build)
"""


def tables(folder: Path) -> dict[str, object]:
    return {
        f: pq.read_table(folder / f)
        for f in ("samples.parquet", "metrics.parquet", "initial.parquet")
    }


def test_run_scenario_separates_configuration_from_outcome(tmp_path: Path) -> None:
    s = run_scenario(SHORT, {"n": "12"}, {"duration": 6.0, "replicas": 2}, tmp_path / "r")
    cfg = json.loads((tmp_path / "r" / "run.json").read_text())
    assert set(cfg) == {"scenario", "source", "params", "settings", "macroswarm"}
    assert cfg["params"] == scenarios()[SHORT].resolve({"n": 12})
    assert cfg["settings"] == {"seed": 0, "replicas": 2, "duration": 6.0, "backend": "numpy"}
    outcome = json.loads((tmp_path / "r" / "outcome.json").read_text())
    assert {"metrics", "metrics_per_replica", "stats", "neighbours", "wall_s", "warnings"} <= set(
        outcome
    )
    assert outcome["stats"]["rounds"] == [6 * 12, 6 * 12]
    assert outcome["neighbours"]["capacity"] >= 2  # the slots the run ended with
    assert s["metrics"] == outcome["metrics"]


@pytest.mark.parametrize("backend", ["numpy"])
def test_rerun_gives_identical_parquet_data(
    backend: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    first, again = tmp_path / "first", tmp_path / "again"
    argv = ["run", "moving-gradient", "--set", "n=30", "--set", "turn=0.7", "--seed", "5"]
    code, _, err = call(capsys, *argv, "--replicas", "2", "--duration", "20", "--out", str(first))
    assert code == 0, err
    code, stdout, err = call(capsys, "rerun", str(first), "--out", str(again), "--json")
    assert code == 0, err
    assert json.loads(stdout)["params"]["turn"] == 0.7
    a, b = tables(first), tables(again)
    for name in a:
        assert a[name].equals(b[name]), name
    assert json.loads((first / "run.json").read_text()) == json.loads(
        (again / "run.json").read_text()
    )
    # and a run with another parameter is told apart by its configuration and its data
    other = tmp_path / "other"
    code, _, _ = call(capsys, *argv[:4], "--set", "turn=0.1", "--seed", "5", "--replicas", "2",
                      "--duration", "20", "--out", str(other))  # fmt: skip
    assert code == 0
    assert not tables(other)["samples.parquet"].equals(a["samples.parquet"])


def test_rerun_of_a_folder_that_is_no_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = call(capsys, "rerun", str(tmp_path), "--out", str(tmp_path / "x"))
    assert code == 2 and "holds no run.json" in err
    (tmp_path / "run.json").write_text("{trunc")
    code, _, err = call(capsys, "rerun", str(tmp_path), "--out", str(tmp_path / "x"))
    assert code == 2 and "run.json" in err and "cannot be read" in err


def test_a_user_scenario_file_runs_and_reruns(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "my_scenarios.py"
    path.write_text(textwrap.dedent(USER_FILE))
    code, _, err = call(capsys, "run", str(path), "--out", str(tmp_path / "x"))
    assert code == 2 and "several scenarios" in err and f"{path}:NAME" in err
    code, _, err = call(capsys, "run", f"{path}:nobody", "--out", str(tmp_path / "x"))
    assert code == 2 and "no scenario 'nobody'" in err and "patrol" in err
    out = tmp_path / "p"
    code, stdout, err = call(
        capsys, "run", f"{path}:patrol", "--set", "vx=2", "--out", str(out), "--json"
    )
    assert code == 0, err
    s = json.loads(stdout)
    assert s["scenario"] == "patrol" and s["source"] == f"{path.resolve()}:patrol"
    # every device moved 2 m/s for the scenario's default 5 s: the centroid moved 10 m
    cx = pq.read_table(out / "metrics.parquet").column("cx").to_numpy()
    assert cx[-1] - cx[0] == pytest.approx(2.0 * 4.0)
    assert s["metrics"]["speed"] == pytest.approx(2.0)
    code, _, err = call(capsys, "rerun", str(out), "--out", str(tmp_path / "p2"))
    assert code == 0, err
    assert tables(out)["samples.parquet"].equals(tables(tmp_path / "p2")["samples.parquet"])
    assert find(f"{path}:patrol") is find(f"{path}:patrol")  # loaded once


def test_a_broken_or_missing_scenario_file_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = tmp_path / "broken.py"
    broken.write_text("def oops(:\n")
    code, _, err = call(capsys, "run", str(broken), "--out", str(tmp_path / "o"))
    assert code == 2 and "failed to import: SyntaxError" in err
    code, _, err = call(capsys, "run", str(tmp_path / "nope.py"), "--out", str(tmp_path / "o"))
    assert code == 2 and "does not exist" in err
    empty = tmp_path / "empty.py"
    empty.write_text("x = 1\n")
    code, _, err = call(capsys, "run", str(empty), "--out", str(tmp_path / "o"))
    assert code == 2 and "defines no Scenario" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.py", "empty.py"]


def test_a_scenario_object_runs(tmp_path: Path) -> None:
    sc = scenarios()[SHORT]
    s = run_scenario(sc, {}, {"duration": 4.0}, tmp_path / "o", picture=False)
    assert s["source"] == SHORT and "trace.png" not in s["files"]


def test_an_installed_package_adds_scenarios_by_entry_point(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    site = tmp_path / "site"
    (site / "patrol_pkg-0.1.dist-info").mkdir(parents=True)
    (site / "patrol_pkg-0.1.dist-info" / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: patrol-pkg\nVersion: 0.1\n"
    )
    (site / "patrol_pkg-0.1.dist-info" / "entry_points.txt").write_text(
        f"[{registry.ENTRY_POINTS}]\npatrol = patrol_pkg:patrol\n"
    )
    (site / "patrol_pkg.py").write_text(textwrap.dedent(USER_FILE))
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    monkeypatch.setattr(registry, "_FAILED", {})
    monkeypatch.setattr(registry, "_LOADED", False)
    monkeypatch.delitem(sys.modules, "patrol_pkg", raising=False)
    assert "patrol" in scenarios() and registry.load_errors() == {}
    code, out, _ = call(capsys, "list")
    assert code == 0 and "a user's scenario" in out
    code, _, err = call(capsys, "run", "patrol", "--out", str(tmp_path / "r"))
    assert code == 0, err


def test_out_symlink_to_an_empty_folder_is_resolved(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    code, stdout, err = call(capsys, "run", SHORT, "--duration", "2", "--out", str(link), "--json")
    assert code == 0, err
    assert Path(json.loads(stdout)["out"]) == real.resolve()
    assert link.is_symlink() and (link / "samples.parquet").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere")
    code, _, err = call(capsys, "run", SHORT, "--out", str(dangling))
    assert code == 2 and "symbolic link" in err
    (real / "x").write_text("")
    code, _, err = call(capsys, "run", SHORT, "--out", str(tmp_path / "link2"))
    assert code == 0 or "not empty" in err


def test_empty_out_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = call(capsys, "run", SHORT, "--out", "")
    assert code == 2 and "--out ''" in err
    with pytest.raises(RunConfigError, match="give a folder name"):
        run_scenario(SHORT, {}, {}, " ")
    assert list(tmp_path.iterdir()) == []


def test_non_finite_parameters_are_refused_everywhere(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Every number parameter of every scenario: inf, -inf and 1e300 exit 2 before anything runs."""
    out = tmp_path / "out"
    tried = 0
    for name, sc in scenarios().items():
        for key, p in sc.params.items():
            if p.type not in (int, float) or p.choices:
                continue
            values = ["inf", "-inf", "1e300"] if p.type is float else ["10000000000"]
            for value in values:
                code, stdout, err = call(
                    capsys, "run", name, "--set", f"{key}={value}", "--out", str(out)
                )
                assert code == 2, (name, key, value, err)
                assert f"{key}=" in err and stdout == ""
                tried += 1
    assert tried > 300
    assert not out.exists()


def test_consensus_favourite_must_be_a_choice(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = call(
        capsys, "run", "consensus", "--set", "favourite=99", "--out", str(tmp_path / "o")
    )
    assert code == 2 and "favourite=99" in err and "choices=10" in err
    code, _, err = call(capsys, "run", "consensus", "--set", "choices=3", "--set", "favourite=3",
                        "--out", str(tmp_path / "o"))  # fmt: skip
    assert code == 2 and "0..2" in err


def test_mistyped_scenario_gets_a_suggestion(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = call(capsys, "run", "vshape", "--out", str(tmp_path / "o"))
    assert code == 2 and "did you mean 'v-shape'" in err


def test_help_and_bare_command(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = call(capsys)
    assert code == 0
    for command in ("list", "run", "rerun", "demo"):
        assert f"    {command} " in out
    code, out, _ = call(capsys, "run", "--help")
    assert code == 0 and "(default: auto" in out and "64-bit" in out and "default: 0" in out
    code, out, _ = call(capsys, "demo", "--help")
    for option in ("--set", "--duration", "--backend", "--seed", "--replicas"):
        assert option in out


def test_demo_takes_the_run_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d"
    code, stdout, err = call(
        capsys, "demo", "--duration", "10", "--set", "record_every=5", "--seed", "2",
        "--replicas", "2", "--backend", "numpy", "--out", str(out), "--json",
    )  # fmt: skip
    assert code == 0, err
    s = json.loads(stdout)
    assert s["scenario"] == cli.DEMO and s["settings"]["seed"] == 2
    assert s["settings"]["replicas"] == 2 and s["params"]["record_every"] == 5.0


def test_python_dash_m_macroswarm(tmp_path: Path) -> None:
    import subprocess

    done = subprocess.run(
        [sys.executable, "-m", "macroswarm", "list"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0 and SHORT in done.stdout


def test_picture_reads_only_replica_zero_decimated(tmp_path: Path) -> None:
    from macroswarm.viz import trace

    run_scenario(SHORT, {"n": 7}, {"duration": 400.0, "replicas": 3}, tmp_path / "r", picture=False)
    times, pos, alive = trace.read_replica(tmp_path / "r", replica=1, max_samples=50)
    assert pos.shape == (51, 7, 3) and alive.shape == (51, 7) and times[0] == 0.0
    assert times[-1] == 400.0
    full = pq.read_table(tmp_path / "r" / "samples.parquet")
    rows = {k: full.column(k).to_numpy() for k in ("time", "replica", "device", "x")}
    pick = (rows["replica"] == 1) & (rows["time"] == times[10])
    np.testing.assert_array_equal(pos[10, rows["device"][pick], 0], rows["x"][pick])


def test_the_picture_gets_obstacles_and_spawned_alarms_from_public_attributes() -> None:
    from macroswarm.sim import Alarms, Environment, Obstacles
    from macroswarm.viz import trace

    env = Environment(
        obstacles=Obstacles([(10.0, 10.0), (30.0, 5.0)], radii=[2.0, 3.0]),
        alarms=Alarms(times=[5.0, 50.0], positions=[(1.0, 2.0), (3.0, 4.0)]),
    )
    world = trace.world_of(env, [7], 4, duration=20.0)
    np.testing.assert_array_equal(world["obstacles"][:, :2], [[10.0, 10.0], [30.0, 5.0]])
    np.testing.assert_array_equal(world["obstacle_radius"], [2.0, 3.0])
    np.testing.assert_array_equal(world["points"], [[1.0, 2.0, 0.0]])  # the second is later
    assert trace.world_of(None, [0], 4, 20.0) == {}
