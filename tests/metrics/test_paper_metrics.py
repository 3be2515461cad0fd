"""The paper's metrics (Sect. 6.1) as the scenarios record them, against independent
computations on hand-made frames (the slots written out by trigonometry, not by the shapes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from macroswarm.metrics import Frame, formation_metrics, paper
from macroswarm.swarm.pattern import Circle, Line, VShape

EPS = 5.0
"""ε of the paper preset, m."""


def frame(pos, vel=None, alive=None, outputs=None, env=None, t=0.0) -> Frame:
    """A one-replica frame from ``(N, 2|3)`` positions (m) and optional velocities (m/s)."""
    p = np.asarray(pos, float)[None]
    if p.shape[-1] == 2:
        p = np.concatenate([p, np.zeros(p.shape[:-1] + (1,))], axis=-1)
    n = p.shape[1]
    v = np.zeros_like(p) if vel is None else np.asarray(vel, float)[None]
    a = np.ones((1, n), bool) if alive is None else np.asarray(alive, bool)[None]
    return Frame(p, v, a, outputs or {}, env or {}, t)


def v_slots(leader, heading_deg, spacing, sweep_deg, n):
    """The V's slots by hand: ``n`` followers, the first ceil(n/2) on the arm at
    heading + 180° + (90° − sweep/2) ... written as the angle from the heading: each arm lies
    ``sweep / 2`` behind the line perpendicular to the heading; ``(n, 2)`` m."""
    h = math.radians(heading_deg)
    back = math.pi / 2 + math.radians(sweep_deg) / 2  # from the heading, on either side
    half = (n + 1) // 2
    out = []
    for r in range(n):
        first, i = (r < half), (r if r < half else r - half)
        a = h - back if first else h + back
        k = (i + 1) * spacing
        out.append([leader[0] + k * math.cos(a), leader[1] + k * math.sin(a)])
    return np.array(out)


def test_a_perfect_v_has_no_error_and_alpha_half_the_sweep():
    sweep, spacing = 60.0, 30.0
    lead = (100.0, 200.0)
    pos = np.vstack([[lead], v_slots(lead, 90.0, spacing, sweep, 6)])  # leader 0, north
    f = frame(pos)
    v = VShape.from_sweep(spacing, math.radians(sweep))
    assert paper.make_formation_error(v, 0, EPS)(f, np).tolist() == [0.0]
    assert paper.make_error_fraction(v, 0, EPS)(f, np).tolist() == [0.0]
    # alpha: the followers' angle from the perpendicular to the heading, both arms alike
    np.testing.assert_allclose(paper.make_v_angle(0)(f, np), [sweep / 2], atol=1e-9)


def test_the_v_turns_with_the_leaders_true_velocity():
    sweep, spacing = 120.0, 30.0
    lead = (0.0, 0.0)
    east = np.vstack([[lead], v_slots(lead, 0.0, spacing, sweep, 5)])
    vel = np.zeros((6, 3))
    vel[0] = [5.5, 0.0, 0.0]  # the leader flies east
    v = VShape.from_sweep(spacing, math.radians(sweep))
    assert paper.make_formation_error(v, 0, EPS)(frame(east, vel), np).tolist() == [0.0]
    np.testing.assert_allclose(paper.make_v_angle(0)(frame(east, vel), np), [sweep / 2])
    # the same positions with the leader standing still are a V for the wrong heading (north)
    assert paper.make_formation_error(v, 0, EPS)(frame(east), np).tolist() == [5.0]
    # ... unless the heading of a still leader is given (the scenario's constant heading)
    still = paper.make_formation_error(v, 0, EPS, default_heading=(1.0, 0.0, 0.0))
    assert still(frame(east), np).tolist() == [0.0]


def test_one_follower_moved_by_two_eps_is_one_error():
    lead = (0.0, 0.0)
    slots = v_slots(lead, 90.0, 30.0, 60.0, 6)
    slots[4] += [2 * EPS / math.sqrt(2), 2 * EPS / math.sqrt(2)]  # |shift| = 2 eps
    slots[1] += [0.9 * EPS, 0.0]  # within eps: not an error
    f = frame(np.vstack([[lead], slots]))
    v = VShape.from_sweep(30.0, math.radians(60.0))
    assert paper.make_formation_error(v, 0, EPS)(f, np).tolist() == [1.0]
    np.testing.assert_allclose(paper.make_error_fraction(v, 0, EPS)(f, np), [1 / 6])


def test_a_follower_steering_to_a_stale_slot_counts_as_an_error():
    # Line(10) around leader 0 at the origin: followers 1..4 -> ranks 0..3 -> x = -10, -20, 10, 20.
    # Follower 1 fails: with perfect communication the ranks of 2, 3, 4 are 0, 1, 2 of 3 ->
    # x = -10, -20, +10. Every survivor still sits on (and holds, as its recorded offset) its
    # old slot: the held-slot diagnostic reads all in slot, the paper's error counts those
    # whose perfect slot moved.
    old = {2: -20.0, 3: 10.0, 4: 20.0}
    pos = [[0, 0], [500, 500], [old[2], 0], [old[3], 0], [old[4], 0]]
    offset = np.zeros((1, 5, 3))
    for i, x in old.items():
        offset[0, i, 0] = x
    f = frame(pos, alive=[True, False, True, True, True], outputs={"offset": offset})
    perfect = {2: -10.0, 3: -20.0, 4: 10.0}
    want = sum(abs(old[i] - perfect[i]) > EPS for i in old)  # 3: every survivor moved slot
    diag = formation_metrics(0, EPS)
    assert diag["in_slot"](f, np).tolist() == [1.0]
    assert paper.make_formation_error(Line(10.0), 0, EPS)(f, np).tolist() == [float(want)]
    np.testing.assert_allclose(paper.make_error_fraction(Line(10.0), 0, EPS)(f, np), [want / 3])


def test_circle_and_line_shape_metrics_equal_their_formulas():
    rng = np.random.default_rng(11)
    pos = rng.uniform(-100, 100, (9, 2))
    alive = np.ones(9, bool)
    alive[[3, 7]] = False
    f = frame(pos, alive=alive)
    lead = 4
    fol = [i for i in range(9) if alive[i] and i != lead]
    v_bar = np.mean([abs(pos[i, 1] - pos[lead, 1]) for i in fol])
    rho_bar = np.mean([math.dist(pos[i], pos[lead]) for i in fol])
    np.testing.assert_allclose(paper.make_vertical_variation(lead)(f, np), [v_bar])
    np.testing.assert_allclose(paper.make_leader_distance(lead)(f, np), [rho_bar])
    # a perfect circle of radius 60 (slots at 2 pi i / n clockwise from north): no error
    c = [[0, 0]] + [
        [60 * math.sin(2 * math.pi * i / 8), 60 * math.cos(2 * math.pi * i / 8)] for i in range(8)
    ]
    fc = frame(c)
    assert paper.make_formation_error(Circle(60.0), 0, EPS)(fc, np).tolist() == [0.0]
    np.testing.assert_allclose(paper.make_leader_distance(0)(fc, np), [60.0])


def test_delta_is_the_mean_distance_to_the_four_nearest_others():
    rng = np.random.default_rng(5)
    pos = rng.uniform(0, 50, (10, 2))
    alive = np.ones(10, bool)
    alive[2] = False
    live = np.flatnonzero(alive)
    per = [np.mean(sorted(math.dist(pos[i], pos[j]) for j in live if j != i)[:4]) for i in live]
    f = frame(pos, alive=alive)
    np.testing.assert_allclose(paper.make_nearest_distance(4)(f, np), [np.mean(per)])


def test_danger_nodes_counts_every_active_alarm_found_or_not():
    env = {
        "alarms_position": np.array([[[0, 0, 0], [900, 900, 0], [5, 0, 0]]], float),
        "alarms_active": np.array([[True, True, False]]),
        "alarms_healed_at": np.array([[np.inf, np.inf, 3.0]]),
    }
    f = frame([[1, 0], [2, 0]], env=env, t=10.0)  # nobody near the alarm at (900, 900)
    assert paper.danger_nodes(f, np).tolist() == [2.0]
    assert paper.make_nodes_in_danger(50.0)(f, np).tolist() == [2.0]  # 2 drones near alarm 0
    quiet = frame([[400, 400], [410, 400]], env=env, t=10.0)
    assert paper.danger_nodes(quiet, np).tolist() == [2.0]
    assert paper.make_nodes_in_danger(50.0)(quiet, np).tolist() == [0.0]


def test_on_leader_is_the_fraction_of_alive_drones_holding_the_leaders_choice():
    choice = np.array([[3, 1, 3, 3, 7, 3]])
    f = frame(
        np.zeros((6, 2)), alive=[True, True, True, True, True, False], outputs={"choice": choice}
    )
    # leader 2 holds 3; alive: 3, 1, 3, 3, 7 -> 3 of 5 (device 5, dead, does not count)
    np.testing.assert_allclose(paper.make_on_leader(2)(f, np), [3 / 5])
    np.testing.assert_allclose(paper.make_on_leader(4)(f, np), [1 / 5])


def _by_hand(scenario: str, lead: np.ndarray, fol: list[int]) -> dict[int, np.ndarray]:
    """Each follower's perfect slot (x, y), m, for the 3 × 3 scenarios below (leader still,
    heading north; followers ranked in id order)."""
    if scenario == "line":  # the first half at x = -(i+1)·20, the rest at +(i+1)·20
        xs = [(-(r + 1) if r < 4 else r - 3) * 20.0 for r in range(8)]
        return {i: lead[:2] + [xs[r], 0.0] for r, i in enumerate(fol)}
    if scenario == "circle":  # rank r of 8 at 2πr/8 clockwise from north, radius 30
        a = [2 * math.pi * r / 8 for r in range(8)]
        return {i: lead[:2] + [30 * math.sin(a[r]), 30 * math.cos(a[r])] for r, i in enumerate(fol)}
    slots = v_slots(lead[:2], 90.0, 30.0, 60.0, 8)
    return {i: slots[r] for r, i in enumerate(fol)}


@pytest.mark.parametrize(
    ("scenario", "shape_metric", "params"),
    [
        ("v-shape", "alpha", {"sweep": 60.0, "spacing": 30.0}),
        ("line", "v_bar", {"spacing": 20.0}),
        ("circle", "rho_bar", {"circle_radius": 30.0}),
    ],
)
def test_formation_scenarios_record_the_contracts_metrics(scenario, shape_metric, params):
    from macroswarm.scenarios import get

    sc = get(scenario)
    for k in ("errors", "error_fraction", shape_metric, "in_slot", "slot_error"):
        assert k in sc.metrics
    p = sc.resolve(
        {
            "size": 3,
            "step": 40.0,
            "jitter": 2.0,
            "radius": 60.0,
            "eps": EPS,
            "record_every": 1.0,
            **params,
        }
    )
    sim, run = sc.build({**p, "seed": 0, "replicas": 1, "duration": 40.0, "backend": "numpy"})
    res = sim.run(duration=40.0, **run)
    pos = np.asarray(res.positions)[:, 0]  # (T, 9, 3), m
    fol = [i for i in range(9) if i != 4]  # leader 4: the centre of 3 x 3; no failures
    for t in range(pos.shape[0]):
        lead, rel = pos[t, 4], pos[t, fol, :2] - pos[t, 4, :2]
        slot = _by_hand(scenario, lead, fol)
        err = sum(math.dist(pos[t, i, :2], slot[i]) > EPS for i in fol)
        assert res.metrics["errors"][t, 0] == err
        np.testing.assert_allclose(res.metrics["error_fraction"][t, 0], err / 8)
        if scenario == "v-shape":  # |atan(dy/dx)| for a leader heading north
            want = np.mean(np.degrees(np.arctan(np.abs(rel[:, 1]) / np.abs(rel[:, 0]))))
        elif scenario == "line":
            want = np.mean(np.abs(rel[:, 1]))
        else:
            want = np.mean(np.hypot(rel[:, 0], rel[:, 1]))
        np.testing.assert_allclose(res.metrics[shape_metric][t, 0], want, rtol=1e-12)


def test_new_metrics_are_traceable_on_jax():
    jnp = pytest.importorskip("jax.numpy")
    import jax

    jax.config.update("jax_enable_x64", True)
    env = {
        "alarms_position": np.array([[[0, 0, 0], [9, 9, 0]]], float),
        "alarms_active": np.array([[True, False]]),
    }
    f = frame([[0, 0], [-10.5, 0], [13, 0]], outputs={"choice": np.array([[1, 1, 2]])}, env=env)
    for fn in (
        paper.make_error_fraction(Line(10.0), 0, 1.0),
        paper.make_on_leader(0),
        paper.danger_nodes,
    ):

        def run(p, fn=fn):
            jf = Frame(
                p,
                jnp.asarray(f.velocity),
                jnp.asarray(f.alive),
                {k: jnp.asarray(v) for k, v in f.outputs.items()},
                {k: jnp.asarray(v) for k, v in f.env.items()},
                0.0,
            )
            return fn(jf, jnp)

        np.testing.assert_allclose(np.asarray(jax.jit(run)(jnp.asarray(f.positions))), fn(f, np))
