"""Movement blocks: values on fixed networks, and moving swarms that go, explore, wander and
avoid obstacles."""

from __future__ import annotations

import numpy as np
import pytest
from swarmsim import integrate, integrate_explicit, jittered_grid, run_example, run_scenario

from macroswarm.core import mid, normalize, sense, timestamp, vec
from macroswarm.sim import Network
from macroswarm.swarm.movement import (
    as_point,
    brownian,
    explore,
    go_to,
    is_close,
    maintain_trajectory,
    maintain_until,
    obstacle_avoidance,
    stand_still,
)

NET = Network.random(20, 30.0, box=(100.0, 100.0), replicas=3, seed=0)
POS = NET.positions


def test_as_point() -> None:
    np.testing.assert_array_equal(as_point((1, 2)), [1.0, 2.0, 0.0])
    np.testing.assert_array_equal(as_point([1, 2, 3]), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="2 or 3 coordinates"):
        as_point((1, 2, 3, 4))


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_instant_blocks(backend: str) -> None:
    goal = (50.0, 20.0)

    def program():
        close = is_close(goal, 30.0)
        return {
            "still": stand_still(),
            "go": go_to(goal, 2.5),
            "close": close,
            "until": maintain_until(go_to(goal), close),
            "b1": brownian(),
            "b3": brownian(3.0),
        }

    out = NET.run(program, rounds=3, backend=backend).outputs
    np.testing.assert_array_equal(out["still"], 0.0)
    d = np.array([50.0, 20.0, 0.0]) - POS
    np.testing.assert_allclose(out["go"], 2.5 * d / np.linalg.norm(d, axis=-1, keepdims=True))
    close = np.linalg.norm(d, axis=-1) <= 30.0
    np.testing.assert_array_equal(out["close"], close)
    assert close.any() and (~close).any()
    np.testing.assert_array_equal(out["until"][close], 0.0)
    np.testing.assert_allclose(np.linalg.norm(out["until"][~close], axis=-1), 1.0)
    np.testing.assert_allclose(np.linalg.norm(out["b1"], axis=-1), 1.0)
    np.testing.assert_allclose(np.linalg.norm(out["b3"], axis=-1), 3.0)
    np.testing.assert_array_equal(out["b3"][..., 2], 0.0)


def test_brownian_is_fresh_each_round_and_uniform() -> None:
    r = NET.run(brownian, rounds=200, history=True)
    h = r.history  # (R, B, N, 3)
    assert (np.abs(np.diff(h, axis=0)).sum(-1) > 0).all()
    mean = h.reshape(-1, 3).mean(0)
    assert np.linalg.norm(mean) < 0.05  # no preferred direction (12000 draws)


def test_go_to_per_device_destinations() -> None:
    dest = POS + np.array([3.0, -4.0, 0.0])
    out = NET.run(lambda: go_to(sense("dest")), rounds=1, sensors={"dest": dest}).outputs
    np.testing.assert_allclose(out, np.broadcast_to([0.6, -0.8, 0.0], POS.shape))


def test_maintain_trajectory_renews_every_period() -> None:
    r = NET.run(lambda: maintain_trajectory(brownian, 5.0), rounds=30, history=True)
    h = r.history
    changed = (np.abs(np.diff(h, axis=0)).sum(-1) > 0).all(axis=(1, 2))  # (R-1,)
    # new velocities at t = 5, 10, 15, ... (the first round draws one too)
    want = np.zeros(29, dtype=bool)
    want[4::5] = True
    np.testing.assert_array_equal(changed, want)
    np.testing.assert_allclose(np.linalg.norm(h, axis=-1), 1.0)


def test_maintain_trajectory_accepts_a_value() -> None:
    out = NET.run(
        lambda: maintain_trajectory(go_to((0.0, 0.0)) * 2.0, 3.0), rounds=2, history=True
    ).history
    np.testing.assert_allclose(out[0], out[1])
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 2.0)


def test_obstacle_avoidance_formula() -> None:
    obs = np.zeros((3, 20, 3, 3))
    obs[..., 0, :] = [4.0, 0.0, 0.0]  # near: pushes (10 - 4) / 2 = 3 m/s to -x
    obs[..., 1, :] = [0.0, 20.0, 0.0]  # beyond min_distance: ignored
    obs[..., 2, :] = [0.0, -5.0, 0.0]  # near but masked out
    mask = np.ones((3, 20, 3), dtype=bool)
    mask[..., 2] = False

    def program():
        return {
            "masked": obstacle_avoidance(sense("obs"), 10.0, 2.0, sense("mask")),
            "all": obstacle_avoidance(sense("obs"), 10.0, 2.0),
            "one": obstacle_avoidance(sense("obs")[0], 10.0),
        }

    out = NET.run(program, rounds=1, sensors={"obs": obs, "mask": mask}).outputs
    np.testing.assert_allclose(out["masked"], np.broadcast_to([-3.0, 0.0, 0.0], POS.shape))
    np.testing.assert_allclose(out["all"], np.broadcast_to([-3.0, 2.5, 0.0], POS.shape))
    np.testing.assert_allclose(out["one"], np.broadcast_to([-0.06, 0.0, 0.0], POS.shape))


def test_constant_movement_moves_the_swarm_rigidly() -> None:
    start = jittered_grid(4, 4, 10.0, 2.0, replicas=2)
    tr = integrate(lambda: vec(2.5, 0.0), start, 30.0, 20, max_speed=3.0)  # the paper's Vector
    np.testing.assert_allclose(tr.positions[-1] - start, np.broadcast_to([50.0, 0, 0], start.shape))


def test_go_to_gathers_the_swarm_at_the_destination() -> None:
    start = jittered_grid(4, 4, 10.0, 2.0, replicas=2)
    goal = (100.0, 60.0)
    tr = integrate(lambda: maintain_until(go_to(goal), is_close(goal, 2.0)), start, 30.0, 150)
    d = np.linalg.norm(tr.positions[-1] - np.array([100.0, 60.0, 0.0]), axis=-1)
    assert d.max() <= 2.0


def test_explore_covers_the_box_and_stays_inside() -> None:
    """20 devices exploring a 200 m square for 600 s: nobody leaves it, and together they visit
    every cell of a 4 × 4 partition of it."""
    lo, hi = (0.0, 0.0), (200.0, 200.0)
    start = jittered_grid(4, 5, 10.0, 2.0, replicas=2, seed=4) + [50.0, 50.0, 0.0]
    tr = integrate(lambda: explore(lo, hi, 2.0), start, 60.0, 300, max_speed=2.0)
    p = tr.positions
    assert (p[..., :2] >= -1e-9).all() and (p[..., :2] <= 200.0 + 1e-9).all()
    cells = np.clip((p[..., :2] // 50.0).astype(int), 0, 3)
    for b in range(2):
        visited = {tuple(c) for c in cells[:, b].reshape(-1, 2)}
        assert len(visited) == 16, len(visited)
    # goals are reached and replaced: headings change over time for every device
    heading = np.arctan2(tr.velocity[..., 1], tr.velocity[..., 0])
    turns = (np.abs(np.diff(heading, axis=0)) > 0.1).sum(axis=0)
    assert turns.min() >= 2


def test_brownian_with_maintain_trajectory_wanders() -> None:
    """A random heading kept 10 s at a time: straight legs of 10 m, a random walk overall."""
    start = jittered_grid(4, 4, 10.0, 2.0, replicas=3)
    tr = integrate(lambda: maintain_trajectory(brownian, 10.0), start, 30.0, 100)
    step = tr.positions[1:] - tr.positions[:-1]
    legs = step.reshape(10, 10, *step.shape[1:])  # 10 legs of 10 s
    np.testing.assert_allclose(legs, np.broadcast_to(legs[:, :1], legs.shape), atol=1e-12)
    disp = np.linalg.norm(tr.positions[-1] - start, axis=-1)
    assert disp.max() < 100.0 - 1e-6  # not a straight line
    assert disp.mean() > 10.0  # but it goes somewhere (a 10-leg walk of 10 m: ≈ 28 m rms)


def test_obstacle_avoidance_goes_round_an_obstacle() -> None:
    """20 devices cross a 20 m disc in their way to a point 120 m ahead: none enters it,
    everyone gets past; without avoidance, 29 % run through it."""
    centre, radius = np.array([[60.0, 15.0, 0.0]]), np.array([10.0])
    rng = np.random.default_rng(0)
    start = np.zeros((4, 20, 3))
    start[..., 0] = rng.uniform(-5.0, 5.0, (4, 20))
    start[..., 1] = rng.uniform(-10.0, 40.0, (4, 20))
    target = start + [120.0, 0.0, 0.0]

    def run(avoid: bool):
        def program():
            push = obstacle_avoidance(sense("obstacles"), 15.0, 5.0, sense("obstacles_mask"))
            return normalize(go_to(sense("target")) + (push if avoid else push * 0.0))

        tr = integrate(
            program,
            start,
            30.0,
            150,
            sensors={"target": target},
            obstacles=(centre, radius),
        )
        clearance = np.linalg.norm(tr.positions - centre[0], axis=-1) - radius[0]
        return tr, clearance

    tr, clearance = run(True)
    assert clearance.min() > 2.0  # measured 9.3 m
    assert (tr.positions[-1, ..., 0] > 110.0).all()
    _, blind = run(False)
    assert (blind.min(axis=0) < 0).mean() > 0.25  # measured 0.29


def test_movement_same_on_both_backends() -> None:
    rng = np.random.default_rng(3)
    obs = rng.normal(0.0, 10.0, (3, 20, 4, 3))
    mask = rng.uniform(size=(3, 20, 4)) < 0.7

    def program():
        v = explore((0, 0), (100, 100)) + maintain_trajectory(brownian, 3.0)
        push = obstacle_avoidance(sense("obs"), 12.0, 4.0, sense("mask"))
        near = is_close((50.0, 50.0), 30.0)
        v = maintain_until(v + push, near) + stand_still()
        return normalize(v + go_to((10, 10)) * (timestamp() > 2.0)) + mid() * 0.0

    sensors = {"obs": obs, "mask": mask}
    a = NET.run(program, rounds=8, backend="numpy", sensors=sensors).outputs
    b = NET.run(program, rounds=8, backend="jax", sensors=sensors).outputs
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_simulator_and_explicit_integrator_agree() -> None:
    """The simulator moves the swarm as the explicit integrator does (deterministic program)."""
    start = jittered_grid(4, 4, 10.0, 2.0, replicas=2)

    def program():
        return normalize(go_to((60.0, 30.0)) + obstacle_avoidance(sense("position") * 0.0, 5.0))

    a = integrate(program, start, 30.0, 40)
    b = integrate_explicit(program, start, 30.0, 40)
    np.testing.assert_allclose(a.positions, b.positions, atol=1e-9)
    np.testing.assert_allclose(a.velocity, b.velocity, atol=1e-9)


# -- the scenarios and examples of the family ------------------------------------------------


def test_movement_scenarios_report_their_behaviour() -> None:
    m = run_scenario("constant-movement", 20.0)
    np.testing.assert_allclose(m["speed"], 2.5)
    np.testing.assert_allclose(m["spread"], np.broadcast_to(m["spread"][:1], m["spread"].shape))
    np.testing.assert_allclose(np.diff(m["centroid_x"], axis=0), 2.5)
    m = run_scenario("explore", 300.0)
    assert (m["inside"] == 1.0).all()
    assert m["occupied"][-10:].mean() > 0.4  # measured 0.69 at 600 s with 20 devices
    m = run_scenario("brownian", 100.0)
    assert (m["displacement"][-1] > 10.0).all() and (m["speed"] == 1.0).all()
    m = run_scenario("obstacle-avoidance", 250.0)
    assert (m["entered"][-1] == 0).all() and (m["closest"][-1] > 2.0).all()  # measured 9.4 m
    assert (m["arrived"][-1] == 1.0).all()
    m = run_scenario("obstacle-avoidance", 250.0, avoid=False)
    assert (m["entered"][-1] > 0).all()  # measured 8.5 devices of 12


def test_movement_examples() -> None:
    m = run_example("constant_movement")
    assert m["displacement_x"] == pytest.approx(25.0) and m["shape_change"] < 1e-9
    m = run_example("explore_avoiding_obstacles")
    assert m["min_clearance"] > 0.0 and m["mean_displacement"] > 10.0
