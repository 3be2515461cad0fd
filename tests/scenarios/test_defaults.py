"""Every scenario below shows its summary's claim at its DEFAULT settings (numpy, seed 0).

Each test runs the registered scenario exactly as ``macroswarm run NAME`` would (its defaults,
its default duration, two replicas = seeds 0 and 1) and asserts the headline metric the summary
promises, from the scenario's own metrics.
"""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.scenarios import get


def run_defaults(name: str, replicas: int = 2, duration: float | None = None, **overrides):
    """(times (T,), metrics {name: (T, B)}, outputs) of scenario ``name`` at its defaults."""
    sc = get(name)
    p = sc.resolve(overrides)
    dur = sc.duration if duration is None else duration
    sim, run = sc.build({**p, "seed": 0, "replicas": replicas, "duration": dur, "backend": "numpy"})
    res = sim.run(duration=dur, **run)
    metrics = {k: np.asarray(v) for k, v in res.metrics.items()}
    return np.asarray(res.times), metrics, res


def test_reynolds_flocks_at_defaults():
    sc = get("reynolds")
    t, m, _ = run_defaults("reynolds")
    assert t[-1] == sc.duration
    sep = sc.params["separation"].default
    assert (m["order"][0] < 0.3).all()  # random headings at the start
    late = t >= t[-1] - 30.0
    assert (m["order"][late] > 0.9).all(), m["order"][late].min()  # one aligned flock
    assert (m["min_distance"][late] > 0.8 * sep).all()  # separation holds
    assert (m["spread"][late] < m["spread"][0]).all()  # cohesion: the flock stays together


def test_towards_leader_gathers_at_defaults():
    sc = get("towards-leader")
    t, m, _ = run_defaults("towards-leader")
    dist = sc.params["distance"].default
    d = m["leader_distance"]
    assert (d[-1] < 0.6 * d[0]).all(), (d[0], d[-1])  # the followers gathered
    late = t >= t[-1] - 50.0
    assert (np.abs(m["nearest"][late] - dist) < 0.1 * dist).all()  # at the separation distance
    assert (m["min_distance"][late] > 0.85 * dist).all()


def test_moving_gradient_wanders_in_the_square_and_keeps_the_gradient():
    t, m, _ = run_defaults("moving-gradient")
    assert (m["in_square"] == 1.0).all()  # the walk stays in the square ...
    # ... and fills it, corners included (uniform: 1 - pi/4 = 0.21 outside the inscribed disc;
    # a walk held in the disc has none there)
    assert m["corners"].mean() > 0.15, m["corners"].mean()
    settled = t >= 50.0
    # the gradient reaches the swarm (a device can wander out of range for a while)
    assert (m["reached"][settled] >= 0.97).all() and m["reached"][settled].mean() > 0.99
    assert m["rel_error"][settled].mean() < 0.05, m["rel_error"][settled].mean()


def test_demo_forms_the_v_behind_the_flying_leader_at_defaults():
    t, m, res = run_defaults("demo-vshape", replicas=1)
    late = t >= t[-1] - 50.0
    assert (m["in_slot"][late] >= 0.95).all(), m["in_slot"][late].min()
    assert (np.abs(m["arm_angle"][late] - 45.0) < 1.5).all()
    leader = np.asarray(res.outputs["leader"])[-1, 0]
    assert leader.sum() == 1 and leader[24]  # the samples say which device leads
    travelled = np.linalg.norm(res.positions[-1, 0, 24] - res.positions[0, 0, 24])
    assert travelled > 0.9 * t[-1] * 1.0  # the leader flew at its 1 m/s


@pytest.mark.parametrize(
    ("key", "value", "half_angle"), [("opening", 60.0, 30.0), ("sweep", 60.0, 60.0)]
)
def test_vshape_opening_is_the_angle_between_the_arms(key, value, half_angle):
    # opening=60: arms 60 degrees apart, each 30 from the backward heading; the paper's
    # sweep=60 (its "60 degree V"): arms 120 apart, each 60 from the backward heading
    t, m, _ = run_defaults("v-shape", replicas=1, duration=400.0, **{key: value})
    late = t >= 350.0
    assert (m["in_slot"][late] >= 0.95).all(), m["in_slot"][late].min()
    assert (np.abs(m["arm_angle"][late] - half_angle) < 1.5).all(), m["arm_angle"][late]


def test_flocking_toy_aligns_at_defaults_and_melts_at_high_noise():
    t, m, _ = run_defaults("flocking-toy")
    assert (m["order"][t >= 100.0] > 0.95).all()
    t, m, _ = run_defaults("flocking-toy", duration=100.0, noise=2.0)
    assert m["order"][t >= 50.0].mean() < 0.35
