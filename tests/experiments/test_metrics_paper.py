"""The paper's metrics against frames computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from macroswarm.metrics import Frame, paper
from macroswarm.swarm.pattern import Line, VShape


def frame(pos, vel=None, alive=None, outputs=None, env=None, t=0.0):
    p = np.asarray(pos, float)[None]
    if p.shape[-1] == 2:
        p = np.concatenate([p, np.zeros(p.shape[:-1] + (1,))], axis=-1)
    n = p.shape[1]
    v = np.zeros_like(p) if vel is None else np.asarray(vel, float)[None]
    a = np.ones((1, n), bool) if alive is None else np.asarray(alive, bool)[None]
    return Frame(p, v, a, outputs or {}, env or {}, t)


def test_formation_error_counts_followers_beyond_eps_of_their_perfect_slot():
    # leader 0 at the origin heading north (standing still); Line(10): ranks 0,1 -> x = -10, +10
    f = frame([[0, 0], [-10.5, 0], [13, 0]])
    err = paper.make_formation_error(Line(10.0), leader=0, eps=1.0)
    assert err(f, np).tolist() == [1.0]  # |(-10.5) - (-10)| = 0.5 <= 1; |13 - 10| = 3 > 1
    assert paper.make_formation_error(Line(10.0), 0, eps=5.0)(f, np).tolist() == [0.0]
    assert paper.make_formation_error(Line(10.0), 0, eps=0.1, artifact=True)(f, np).tolist() == [
        0.0
    ]  # the artifact's eps is 5 m whatever is asked
    np.testing.assert_allclose(paper.make_slot_distance(Line(10.0), 0)(f, np), [1.75])


def test_formation_error_reallocates_slots_among_the_alive_followers():
    # device 1 removed: device 2 is now the only follower, rank 0 of 1 -> the left slot x = -10
    f = frame([[0, 0], [50, 50], [-10, 0]], alive=[True, False, True])
    assert paper.make_formation_error(Line(10.0), 0, eps=0.5)(f, np).tolist() == [0.0]


def test_desired_positions_follow_the_leaders_true_position_and_heading():
    # leader at (100, 0) moving east: the V turns with it (tip ahead, arms behind = west)
    v = VShape(10.0, math.pi / 2)
    f = frame([[100, 0], [0, 0], [0, 0]], vel=[[2, 0, 0], [0, 0, 0], [0, 0, 0]])
    p = paper.desired_positions(f, v, 0, np)[0]
    assert np.all(p[1:, 0] < 100)  # both slots behind the leader
    np.testing.assert_allclose(np.linalg.norm(p[1:] - [100, 0, 0], axis=-1), [10, 10])
    np.testing.assert_allclose(p[1, 1], -p[2, 1])  # one on each side


def test_v_angle_reads_the_arms_elevation_and_the_artifacts_split():
    d = 10.0
    s, c = math.sin(math.radians(30)), math.cos(math.radians(30))
    # leader 0 heading north; two followers 30 deg below the perpendicular, one per side
    pos = [[0, 0], [-d * c, -d * s], [d * c, -d * s]]
    np.testing.assert_allclose(paper.make_v_angle(0)(frame(pos), np), [30.0])
    # artifact: a = -atan2(dy, dx): 150 deg for device 1, 30 for device 2; ids >= ceil(3/2) = 2
    # are folded: device 2 -> 180 - 30 = 150; mean (150 + 150) / 2
    np.testing.assert_allclose(paper.make_v_angle(0, artifact=True)(frame(pos), np), [150.0])


def test_nearest_distance_with_and_without_the_artifacts_self_count():
    # four devices on a line at 0, 1, 3, 6: the 2 nearest others of each
    f = frame([[0, 0], [1, 0], [3, 0], [6, 0]])
    per = [(1 + 3) / 2, (1 + 2) / 2, (2 + 3) / 2, (3 + 5) / 2]
    np.testing.assert_allclose(paper.make_nearest_distance(2)(f, np), [np.mean(per)])
    art = [(0 + 1) / 2, (0 + 1) / 2, (0 + 2) / 2, (0 + 3) / 2]  # self counted among the 2
    np.testing.assert_allclose(paper.make_nearest_distance(2, artifact=True)(f, np), [np.mean(art)])
    dead = frame([[0, 0], [1, 0], [3, 0], [6, 0]], alive=[True, True, False, True])
    np.testing.assert_allclose(paper.make_nearest_distance(1)(dead, np), [(1 + 1 + 5) / 3])


def test_vertical_variation_and_leader_distance():
    f = frame([[0, 5], [3, 9], [4, 2]], alive=[True, True, True])
    np.testing.assert_allclose(paper.make_vertical_variation(0)(f, np), [(4 + 3) / 2])
    np.testing.assert_allclose(paper.make_leader_distance(0)(f, np), [(5 + 5) / 2])


def test_time_to_formation_is_the_first_time_after_which_error_stays_low():
    t = np.array([10.0, 20, 30, 40, 50])
    e = np.array([[5, 5, 9], [1, 5, 0], [3, 0, 0], [0, 0, 0], [0, 1, 0]], float)
    np.testing.assert_array_equal(paper.time_to_formation(t, e, 0.0), [40.0, np.nan, 20.0])
    np.testing.assert_array_equal(paper.time_to_formation(t, e, 1.0), [40.0, 30.0, 20.0])


def test_consensus_distinct_choices_and_leader_won():
    ch = {"choice": np.array([[2, 2, 7, 2, 9]])}
    f = frame(np.zeros((5, 2)), outputs=ch, alive=[True, True, True, True, False])
    assert paper.make_distinct_choices()(f, np).tolist() == [2.0]  # 2 and 7 (9 is dead)
    assert paper.make_leader_choice_won(0)(f, np).tolist() == [0.0]
    agree = frame(
        np.zeros((5, 2)),
        outputs={"choice": np.array([[2, 2, 7, 2, 2]])},
        alive=[True, True, False, True, True],
    )
    assert paper.make_leader_choice_won(1)(agree, np).tolist() == [1.0]
    assert paper.make_distinct_choices()(agree, np).tolist() == [1.0]


def test_rescue_metrics():
    # team leaders 0 and 3; members 1, 2 (team 0) and 4 (team 3); device 5 in no team
    pos = [[0, 0], [3, 4], [0, 10], [100, 0], [100, 6], [50, 50]]
    team = np.array([[0, 0, 0, 3, 3, -1]])
    f = frame(pos, outputs={"team": team})
    np.testing.assert_allclose(paper.make_intra_team_distance()(f, np), [(5 + 10 + 6) / 3])
    np.testing.assert_allclose(paper.min_distance(f, np), [5.0])
    env = {
        "alarms_position": np.array([[[0, 0, 0], [100, 0, 0]]], float),
        "alarms_active": np.array([[True, False]]),
        "alarms_healed_at": np.array([[np.inf, 12.0]]),
    }
    f = frame(pos, env=env, t=20.0)
    assert paper.make_nodes_in_danger(6.0)(f, np).tolist() == [2.0]  # devices 0, 1
    assert paper.alarms_healed(f, np).tolist() == [1.0]
    assert paper.alarms_active(f, np).tolist() == [1.0]
    np.testing.assert_array_equal(
        paper.time_to_heal([[3.0, 5.0]], [[np.inf, 12.0]]), [[np.nan, 7.0]]
    )


def test_team_fewest_healers_and_explorers():
    # teams 0 (healer 0, explorers 1, 2) and 3 (healer 3, explorer 4); 5 in no team; 6 dead
    pos = [[0, 0], [3, 4], [0, 10], [100, 0], [100, 6], [50, 50], [1, 1]]
    outputs = {
        "team": np.array([[0, 0, 0, 3, 3, -1, 3]]),
        "healer": np.array([[True, False, False, True, False, False, False]]),
    }
    f = frame(pos, outputs=outputs, alive=[True] * 6 + [False])
    assert paper.make_team_fewest(healers=True)(f, np).tolist() == [1.0]
    assert paper.make_team_fewest(healers=False)(f, np).tolist() == [1.0]  # team 3: one
    outputs["team"] = np.full((1, 7), -1)
    assert np.isnan(paper.make_team_fewest(healers=False)(frame(pos, outputs=outputs), np)).all()


@pytest.mark.parametrize("artifact", [False, True])
def test_metrics_are_traceable_on_jax(artifact):
    jnp = pytest.importorskip("jax.numpy")
    import jax

    jax.config.update("jax_enable_x64", True)
    f = frame([[0, 0], [-10.5, 0], [13, 0]])
    jf = Frame(*(jnp.asarray(x) for x in (f.positions, f.velocity, f.alive)), {}, {}, 0.0)
    for fn in (
        paper.make_formation_error(Line(10.0), 0, 1.0, artifact=artifact),
        paper.make_v_angle(0, artifact=artifact),
        paper.make_nearest_distance(2, artifact=artifact),
    ):
        np.testing.assert_allclose(
            np.asarray(
                jax.jit(lambda p, fn=fn: fn(Frame(p, jf.velocity, jf.alive, {}, {}, 0.0), jnp))(
                    jf.positions
                )
            ),
            fn(f, np),
        )


@pytest.mark.parametrize("scenario", ["v-shape", "circle"])
def test_perfect_slots_are_the_slots_the_block_allocates(scenario):
    # the block (id-based allocation, perfect communication) and desired_positions agree on
    # every follower's slot, failures included: the held offset a follower steers to is p*
    import tempfile

    from macroswarm.metrics import Frame
    from macroswarm.scenarios import get
    from macroswarm.scenarios._formation import centre_id
    from macroswarm.swarm.pattern import Circle

    sc = get(scenario)
    over = {"size": 4, "step": 40.0, "jitter": 2.0, "radius": 60.0, "record_every": 2.0}
    over.update(failure_fraction=0.25, failure_at=10.0)
    p = sc.resolve(over)
    sim, kw = sc.build({**p, "seed": 0, "replicas": 1, "duration": 30.0, "backend": "numpy"})
    kw = {k: v for k, v in dict(kw).items() if k not in ("seed", "replicas", "duration", "out")}
    with tempfile.TemporaryDirectory() as tmp:
        r = sim.run(duration=30.0, **kw, out=f"{tmp}/r")
        pos, alive = np.asarray(r.positions), np.asarray(r.alive)  # (T, B, N, 3), (T, B, N)
        offset = np.asarray(r.outputs["offset"])
    lead = centre_id(p)
    if scenario == "v-shape":
        from macroswarm.scenarios.swarm_vshape import v_of

        shape = v_of(p)
    else:
        shape = Circle(p["circle_radius"])
    last = -1  # 20 s after the failures: the membership has settled
    f = Frame(pos[last], np.zeros_like(pos[last]), alive[last], {}, {}, 0.0)
    want = paper.desired_positions(f, shape, lead, np) - pos[last][:, lead : lead + 1]
    followers = alive[last] & (np.arange(pos.shape[2]) != lead)[None]
    assert followers.sum() < pos.shape[2] - 1  # some removed
    np.testing.assert_allclose(offset[last][followers], want[followers], atol=1e-9)
