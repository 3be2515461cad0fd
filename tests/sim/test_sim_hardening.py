"""Bad inputs refused clearly, numerics that do not silently break, files that name themselves."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from macroswarm.core import mid, vec
from macroswarm.lib import gradient
from macroswarm.sim import Network, ResultError, Schedule, Simulation, SimulationResult
from macroswarm.sim.world import deployments


def line(n: int, step: float = 10.0) -> np.ndarray:
    return np.stack([np.arange(n) * step, np.zeros(n), np.zeros(n)], axis=1)


# -- velocity clamp (issue 8 item 6) -------------------------------------------------------------


@pytest.mark.parametrize("backend", ["numpy", "jax"])
@pytest.mark.parametrize("scale", [1e160, 1e300])
def test_a_huge_goal_moves_at_max_speed_in_its_direction(backend: str, scale: float) -> None:
    if backend == "jax":
        pytest.importorskip("jax")
    sim = Simulation(
        lambda: vec(1.0, 1.0, 0.0) * scale, line(3), radius=15.0, max_speed=2.0, backend=backend
    )
    r = sim.run(5.0, record_every=5.0)
    moved = r.positions[-1] - r.initial_positions
    np.testing.assert_allclose(moved, np.full((1, 3, 3), 10.0 / np.sqrt(2)) * [1, 1, 0], rtol=1e-12)
    assert r.stats["nonfinite_velocities"] == [0]


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_nan_goals_are_counted_and_reported_once_with_devices_and_tick(backend: str) -> None:
    if backend == "jax":
        pytest.importorskip("jax")

    def program():  # devices 1 and 3 divide by zero: an infinite, then NaN, goal
        bad = (mid() == 1) | (mid() == 3)
        return vec(1.0, 0.0, 0.0) * (1.0 / (1.0 - bad * 1.0))

    sim = Simulation(program, line(4), replicas=2, radius=15.0, backend=backend)
    with pytest.warns(RuntimeWarning) as caught:
        r = sim.run(4.0)
    msgs = [str(w.message) for w in caught if "NaN or infinite" in str(w.message)]
    assert len(msgs) == 1
    assert "device(s) 1, 3" in msgs[0] and "tick 0" in msgs[0] and "replica 0" in msgs[0]
    assert r.stats["nonfinite_velocities"] == [8, 8]  # 2 devices x 4 rounds, per replica
    still = r.positions[:, :, [1, 3]] == r.initial_positions[None][:, :, [1, 3]]
    assert still.all()  # their goals were not applied


# -- metric shapes (item 8) ----------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_a_metric_of_the_wrong_shape_is_named(backend: str, tmp_path) -> None:
    if backend == "jax":
        pytest.importorskip("jax")
    sim = Simulation(lambda: vec(), line(4), replicas=2, radius=15.0, backend=backend)
    bad = {"per_device": lambda f, xp: f.positions[..., 0]}
    with pytest.raises(
        ValueError, match=r"metric 'per_device' returned shape \(2, 4\).*\(B,\) = \(2,\)"
    ):
        sim.run(2.0, metrics=bad)
    with pytest.raises(ValueError, match="metric 'per_device'"):
        sim.run(2.0, metrics=bad, out=tmp_path / "run")


# -- one validation for both runners (item 11) ---------------------------------------------


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"dt": float("nan")}, "dt must be finite"),
        ({"dt": -1.0}, "dt must be > 0"),
        ({"seed": -1}, "seed must be a non-negative integer"),
        ({"seed": 2**63 - 1}, r"seed \+ replicas <= 2\*\*63"),
        ({"seed": [0, -3]}, "seed must be a non-negative integer"),
    ],
)
def test_network_and_simulation_refuse_the_same_bad_inputs(kw: dict, match: str) -> None:
    net = Network(np.stack([line(4)] * 2), 15.0)
    with pytest.raises(ValueError, match=match):
        net.run(lambda: gradient(mid() == 0), 3, **kw)
    with pytest.raises(ValueError, match=match):
        Simulation(lambda: vec(), line(4), replicas=2, radius=15.0, **kw)


def test_network_refuses_zero_rounds() -> None:
    with pytest.raises(ValueError, match="rounds must be an integer >= 1.*initial_state"):
        Network.grid(3, 3).run(lambda: gradient(mid() == 0), 0)


def test_positions_too_large_for_the_step_warn() -> None:
    far = line(3) + [1e17, 0.0, 0.0]
    sim = Simulation(lambda: vec(1.0, 0.0, 0.0), far, radius=15.0, max_speed=1.0)
    with pytest.warns(RuntimeWarning, match=r"\|x\| = 1e\+17 m.*not representable"):
        sim.run(2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Simulation(lambda: vec(1.0, 0.0, 0.0), line(3), radius=15.0).run(2.0)


# -- schedules shared by both runners -------------------------------------------------------------


def test_network_runs_every_schedule_kind_and_bernoulli_is_random() -> None:
    net = Network.grid(4, 4)
    prog = lambda: gradient(mid() == 0)  # noqa: E731
    a = net.run(prog, 30, schedule="random", fire_probability=0.4, seed=3).outputs
    b = net.run(prog, 30, schedule=Schedule.bernoulli(0.4), seed=3).outputs
    np.testing.assert_array_equal(a, b)
    sync = net.run(prog, 30).outputs
    for s in (Schedule.periodic(0.5), Schedule.poisson(0.5)):
        np.testing.assert_allclose(net.run(prog, 60, schedule=s).outputs, sync)
    half = net.run(prog, 4, schedule=Schedule.sync(0.5), history=True).history
    assert (half[1] == half[0]).all() and not (half[2] == half[1]).all()  # every other tick


# -- result folders (items 5, 12, 13) --------------------------------------------------------------


def small_result():
    sim = Simulation(lambda: {"velocity": vec(1.0, 0.0, 0.0), "d": gradient(mid() == 0)},
                     line(4), radius=15.0)  # fmt: skip
    return sim.run(4.0, record=("d",))


def test_save_refuses_a_non_empty_folder_and_overwrites_atomically(tmp_path) -> None:
    r = small_result()
    target = tmp_path / "res"
    target.mkdir()
    (target / "old.txt").write_text("from another run")
    with pytest.raises(ValueError, match="not empty.*overwrite=True"):
        r.save(target)
    assert (target / "old.txt").exists()
    r.save(target, overwrite=True)
    assert sorted(p.name for p in target.iterdir()) == [
        "config.json",
        "initial.parquet",
        "metrics.parquet",
        "outcome.json",
        "samples.parquet",
    ]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left
    np.testing.assert_array_equal(SimulationResult.load(target).outputs["d"], r.outputs["d"])


def test_load_names_the_file_in_every_error(tmp_path) -> None:
    r = small_result()
    good = r.save(tmp_path / "good")

    def copy(name: str):
        import shutil

        return shutil.copytree(good, tmp_path / name)

    f = copy("corrupt")
    (f / "samples.parquet").write_bytes(b"PAR1" + b"\x00" * 64 + b"PAR1")
    with pytest.raises(ResultError, match="samples.parquet"):
        SimulationResult.load(f)
    f = copy("empty-config")
    (f / "config.json").write_text("")
    with pytest.raises(ResultError, match="config.json.*empty"):
        SimulationResult.load(f)
    f = copy("truncated-config")
    (f / "config.json").write_text((good / "config.json").read_text()[:50])
    with pytest.raises(ResultError, match="config.json.*not valid JSON"):
        SimulationResult.load(f)
    f = copy("mismatch")
    cfg = json.loads((good / "config.json").read_text())
    cfg["devices"] = 5
    (f / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ResultError, match="samples.parquet.*do not belong together"):
        SimulationResult.load(f)
    f = copy("missing")
    (f / "samples.parquet").unlink()
    with pytest.raises(ResultError, match="samples.parquet.*missing"):
        SimulationResult.load(f)


def test_config_is_configuration_and_names_the_program(tmp_path) -> None:
    turn = 0.25

    def build():
        def program():
            return vec(turn, 0.0, 0.0)

        return program

    r = Simulation(build(), line(3), radius=15.0).run(2.0, out=tmp_path / "run")
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert "stats" not in cfg and "neighbours" not in cfg and "<locals>" not in cfg["program"]
    assert cfg["program"].endswith(
        ":test_config_is_configuration_and_names_the_program.build.program"
    )
    assert cfg["program_values"] == {"turn": 0.25}
    assert r.outcome["stats"]["rounds"] == [6]
    with pytest.raises(ValueError, match="not empty"):
        Simulation(build(), line(3), radius=15.0).run(2.0, out=tmp_path / "run")


def test_csv_deployments_accept_a_bom_and_refuse_duplicates_and_bad_encodings(tmp_path) -> None:
    p = tmp_path / "excel.csv"
    p.write_bytes("x,y\n1,2\n3,4\n".encode("utf-8-sig"))
    np.testing.assert_array_equal(deployments.from_csv(p).array[:, :2], [[1, 2], [3, 4]])
    d = tmp_path / "dup.csv"
    d.write_text("x,y,X\n1,2,3\n")
    with pytest.raises(ValueError, match=r"dup.csv.*duplicate column names \['x'\]"):
        deployments.from_csv(d)
    b = tmp_path / "latin1.csv"
    b.write_bytes("x,y,name\n1,2,caf\xe9\n".encode("latin-1"))
    with pytest.raises(ValueError, match="latin1.csv.*not UTF-8"):
        deployments.from_csv(b)


def test_random_positions_are_counter_based() -> None:
    batch = deployments.random_positions(20, box=(10.0, 5.0), replicas=3, seed=4)
    alone = deployments.random_positions(20, box=(10.0, 5.0), replicas=1, seed=6)
    np.testing.assert_array_equal(batch[2], alone[0])
    assert (batch[..., 0] <= 10).all() and (batch[..., 1] <= 5).all() and (batch[..., 2] == 0).all()
