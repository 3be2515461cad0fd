"""Pattern formation (line, circle, V): slot allocation on a fixed network, and the emergent
shape in a moving swarm — the paper's error metric and shape metrics, at 1 m/s and 5.5 m/s,
with a moving leader, and after 20 % of the followers fail.

The swarm is the paper's 7×7 jittered lattice with the leader in the centre (id 24), scaled
down 5× (30 m step, ±2.5 m jitter, 70 m range) so that the 1 m/s runs form in a few hundred
rounds; at 5.5 m/s this is *harsher* than the paper's setup (range / speed 12.7 instead of 36).
One run of the paper's own scale (150 m, 200 m range, 5.5 m/s) checks the reference's
measured failure against ours. A follower stops once its own estimate is within
``confidence``, so the error metric uses ε = 2 × confidence.

Expected slots are computed here from the geometry (not with the library's shape classes).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from macroswarm.core import ZERO, mid, mux, rep, sense, timestamp, vec
from macroswarm.sim import Failures, Network, Simulation
from macroswarm.sim.world import deployments
from macroswarm.swarm.pattern import (
    DEFAULT_ARMS,
    Circle,
    Line,
    VShape,
    centered_circle,
    distance_based,
    formation,
    id_based,
    is_circle_formed,
    line,
    v_shape,
)

N, LEADER = 49, 24
FOLLOWERS = np.arange(N) != LEADER
STEP, JITTER, RADIUS = 30.0, 2.5, 70.0
CONF = 1.0
EPS = 2.0 * CONF
SPACING, OPENING, CIRCLE_R = 6.0, math.pi / 2, 40.0
SEEDS = [0, 1, 0, 1]
SPEEDS = [1.0, 1.0, 5.5, 5.5]


# -- expected slots, from the geometry ---------------------------------------------------------


def ranks_by_id(alive_followers: np.ndarray) -> np.ndarray:
    """Rank of each follower among the given ones, in id order (-1 elsewhere)."""
    r = np.cumsum(alive_followers) - 1
    return np.where(alive_followers, r, -1)


def expected_offsets(
    kind: str,
    alive_followers: np.ndarray,
    heading=(0.0, 1.0),
    opening: float = OPENING,
    arms: str = DEFAULT_ARMS,
) -> np.ndarray:
    """``(N, 3)`` slot offsets from the leader for the followers by id (zero elsewhere)."""
    rank = ranks_by_id(alive_followers)
    n = int(alive_followers.sum())
    half = (n + 1) // 2
    h = np.array([heading[0], heading[1], 0.0])
    back = -h
    out = np.zeros((N, 3))
    for i in np.flatnonzero(alive_followers):
        r = rank[i]
        if kind == "circle":
            a = 2 * math.pi * r / n
            out[i] = [math.sin(a) * CIRCLE_R, math.cos(a) * CIRCLE_R, 0.0]
        elif kind == "line":
            k = r + 1 if r < half else r - half + 1
            out[i] = [(-k if r < half else k) * SPACING, 0.0, 0.0]
        else:  # V: first arm at `back` turned by +opening/2 (counter-clockwise)
            if arms == "halves":  # first half of the ranks on the first arm
                first, depth = r < half, (r if r < half else r - half)
            else:  # even ranks on the first arm
                first, depth = r % 2 == 0, r // 2
            k = (depth + 1) * SPACING
            a = opening / 2 if first else -opening / 2
            c, s = math.cos(a), math.sin(a)
            arm = np.array([c * back[0] - s * back[1], s * back[0] + c * back[1], 0.0])
            out[i] = k * arm
    return out


SHAPES = {
    "v": VShape(SPACING, OPENING),
    "line": Line(SPACING),
    "circle": Circle(CIRCLE_R),
}


# -- fixed network: allocation and relative positions -------------------------------------------


def lattice(step: float = STEP, jitter: float = JITTER, replicas: int = 1, seed: int = 0):
    d = deployments.grid((0.0, 0.0), (6 * step, 6 * step), step=step, jitter=jitter)
    return d.positions(np.arange(seed, seed + replicas, dtype=np.uint64))


@pytest.mark.parametrize("kind", ["v", "line", "circle"])
def test_id_based_slots_on_a_fixed_network(kind):
    net = Network(lattice(replicas=2), RADIUS)

    def program():
        st = formation(mid() == LEADER, SHAPES[kind], CONF)
        return {"offset": st.offset, "rank": st.rank, "size": st.size, "rel": st.relative}

    out = net.run(program, rounds=25).outputs
    want = expected_offsets(kind, FOLLOWERS)
    np.testing.assert_allclose(out["offset"], np.broadcast_to(want, out["offset"].shape), atol=1e-9)
    np.testing.assert_array_equal(out["rank"], np.broadcast_to(ranks_by_id(FOLLOWERS), (2, N)))
    assert (out["size"] == 48).all()
    p = net.positions
    np.testing.assert_allclose(out["rel"], p[:, LEADER : LEADER + 1] - p, atol=1e-9)


def test_distance_based_allocation_is_a_fixed_point_at_the_slots():
    # put the followers exactly on V slots in a shuffled order: nearest-first greedy must give
    # every follower the slot it already occupies
    rng = np.random.default_rng(3)
    slots = expected_offsets("v", FOLLOWERS)[FOLLOWERS]
    perm = rng.permutation(48)
    pos = np.zeros((N, 3))
    pos[FOLLOWERS] = slots[perm]
    net = Network(pos + np.array([500.0, 500.0, 0.0]), 40.0)

    def program():
        st = formation(mid() == LEADER, SHAPES["v"], CONF, allocation=distance_based)
        return {"offset": st.offset, "direction": st.direction, "rank": st.rank}

    out = net.run(program, rounds=60).outputs
    assert sorted(out["rank"][0][FOLLOWERS]) == list(range(48))
    np.testing.assert_allclose(out["offset"][0], pos, atol=1e-6)
    assert np.abs(out["direction"][0]).max() < 1e-6


def test_distance_based_gives_the_nearest_follower_its_nearest_slot():
    present = np.ones((1, 1, 3), dtype=bool)
    positions = np.array([[[[0.0, 9.0, 0], [0.0, 1.0, 0], [5.0, 0.0, 0]]]])
    slots = np.array([[[[0.0, 2.0, 0], [0.0, 8.0, 0], [4.0, 0.0, 0]]]])
    rank = distance_based(present, positions, slots, np)[0, 0]
    assert list(rank) == [1, 0, 2]
    assert list(id_based(present, None, None, np)[0, 0]) == [0, 1, 2]


def test_is_circle_formed():
    n = 12
    ang = 2 * np.pi * np.arange(n) / n
    pos = np.zeros((n + 1, 3))
    pos[1:, 0], pos[1:, 1] = 50 * np.cos(ang), 50 * np.sin(ang)
    bad = pos.copy()
    bad[3, :2] *= 1.2
    net = Network(np.stack([pos, bad]), 60.0)
    out = net.run(lambda: is_circle_formed(mid() == 0, 50.0, 2.0), rounds=10).outputs
    assert out[0].all() and not out[1].any()


def test_backends_agree_on_a_fixed_network():
    net = Network(lattice(), RADIUS)

    def program():
        lv = mux(mid() == LEADER, vec(0.5, 0.2), ZERO)
        st = formation(mid() == LEADER, SHAPES["v"], CONF, lv, allocation=distance_based)
        return {"velocity": st.velocity, "offset": st.offset, "rank": st.rank}

    a = net.run(program, rounds=15, backend="numpy").outputs
    b = net.run(program, rounds=15, backend="jax").outputs
    for k in a:
        np.testing.assert_allclose(a[k], b[k], atol=1e-9)


# -- moving swarm -----------------------------------------------------------------------------


def simulate(
    program,
    duration,
    *,
    seeds=SEEDS,
    speeds=SPEEDS,
    step=STEP,
    radius=RADIUS,
    failures=None,
    record=("offset",),
    sensors=None,
):
    sim = Simulation(
        program,
        deployments.grid((0.0, 0.0), (6 * step, 6 * step), step=step, jitter=step / 12),
        replicas=len(seeds),
        seed=list(seeds),
        radius=radius,
        dt=1.0,
        max_speed=np.asarray(speeds, dtype=float),
        failures=failures,
        sensors=sensors,
    )
    return sim.run(duration=duration, record_every=1.0, record=record)


def slot_errors(res, offsets: np.ndarray) -> np.ndarray:
    """``(T, B, N)`` distance of each device from leader position + its expected offset."""
    p = res.positions
    return np.linalg.norm(p - (p[:, :, LEADER : LEADER + 1] + offsets), axis=-1)


def shape_metric(kind: str, res, heading=(0.0, 1.0)) -> np.ndarray:
    """``(T, B)`` the paper's shape metric over the followers."""
    r = res.positions - res.positions[:, :, LEADER : LEADER + 1]
    r = r[:, :, FOLLOWERS]
    if kind == "line":
        return np.abs(r[..., 1]).mean(-1)  # mean |y - y_leader| -> 0
    if kind == "circle":
        return np.linalg.norm(r, axis=-1).mean(-1)  # mean distance to the leader -> radius
    back = -np.array([heading[0], heading[1], 0.0])
    c = (r @ back) / np.maximum(np.linalg.norm(r, axis=-1), 1e-9)
    return np.degrees(np.arccos(np.clip(c, -1, 1))).mean(-1)  # arm angle -> opening / 2


TARGET = {"v": math.degrees(OPENING / 2), "line": 0.0, "circle": CIRCLE_R}
TOLERANCE = {"v": 2.0, "line": CONF, "circle": CONF}


@pytest.mark.parametrize("kind", ["v", "line", "circle"])
def test_shapes_form_at_1_and_5_5_m_per_s(kind, record_property):
    def program():
        st = formation(mid() == LEADER, SHAPES[kind], CONF, max_speed=5.5)
        return {"velocity": st.velocity, "offset": st.offset}

    res = simulate(program, 320.0)
    err = slot_errors(res, expected_offsets(kind, FOLLOWERS))[:, :, FOLLOWERS]
    late = res.times >= 290.0  # after the transient
    frac = (err[late] <= EPS).mean(axis=-1).min(axis=0)  # worst sample, per replica
    metric = shape_metric(kind, res)[late].mean(axis=0)
    record_property("fraction_within_eps", frac.tolist())
    record_property("mean_slot_error", err[late].mean(axis=(0, 2)).tolist())
    record_property("shape_metric", metric.tolist())
    assert (frac >= 0.95).all(), (kind, frac, SPEEDS)
    assert np.abs(metric - TARGET[kind]).max() <= TOLERANCE[kind], (kind, metric)
    # the block's own allocation is the one expected
    np.testing.assert_allclose(
        res.outputs["offset"][-1][:, FOLLOWERS],
        np.broadcast_to(expected_offsets(kind, FOLLOWERS)[FOLLOWERS], (4, 48, 3)),
        atol=1e-9,
    )


def test_distance_based_allocation_forms_the_v_in_a_moving_swarm(record_property):
    def program():
        st = formation(mid() == LEADER, SHAPES["v"], CONF, max_speed=5.5, allocation=distance_based)
        return {"velocity": st.velocity, "offset": st.offset}

    res = simulate(program, 320.0, seeds=[0, 1], speeds=[1.0, 5.5])
    off = res.outputs["offset"]  # the slots the leader gave, (T, B, N, 3)
    slots = expected_offsets("v", FOLLOWERS)[FOLLOWERS]
    for b in range(2):  # a permutation of the 48 V slots
        got = off[-1, b][FOLLOWERS]
        match = np.linalg.norm(got[:, None] - slots[None], axis=-1) < 1e-6
        assert (match.sum(0) == 1).all() and (match.sum(1) == 1).all()
    p = res.positions
    err = np.linalg.norm(p - p[:, :, LEADER : LEADER + 1] - off, axis=-1)[:, :, FOLLOWERS]
    late = res.times >= 290
    frac = (err[late] <= EPS).mean(-1).min(axis=0)
    record_property("distance_based_fraction_within_eps", frac.tolist())
    record_property("distance_based_mean_slot_error", err[late].mean(axis=(0, 2)).tolist())
    assert (frac >= 0.95).all(), frac


def test_moving_leader_keeps_and_turns_the_v(record_property):
    east = vec(1.0, 0.0)

    def program():
        lead = mid() == LEADER
        lv = mux(lead & (timestamp() >= 150.0), east, ZERO)
        st = formation(lead, SHAPES["v"], CONF, lv, max_speed=5.5)
        return {"velocity": st.velocity, "offset": st.offset}

    res = simulate(program, 450.0, seeds=[0, 1], speeds=[5.5, 5.5])
    travelled = res.positions[-1, :, LEADER, 0] - res.positions[0, :, LEADER, 0]
    assert (travelled >= 290.0).all()  # the leader flew 300 s east
    before = (res.times >= 130) & (res.times < 150)
    err_n = slot_errors(res, expected_offsets("v", FOLLOWERS, (0.0, 1.0)))[:, :, FOLLOWERS]
    assert ((err_n[before] <= EPS).mean(-1) >= 0.95).all()  # formed facing north
    late = res.times >= 400
    err_e = slot_errors(res, expected_offsets("v", FOLLOWERS, (1.0, 0.0)))[:, :, FOLLOWERS]
    frac = (err_e[late] <= EPS).mean(-1).min(axis=0)
    angle = shape_metric("v", res, (1.0, 0.0))[late].mean(axis=0)
    record_property("fraction_within_eps_moving", frac.tolist())
    record_property("arm_angle_moving", angle.tolist())
    assert (frac >= 0.95).all(), frac  # turned east, and keeps its shape while moving
    assert np.abs(angle - TARGET["v"]).max() <= TOLERANCE["v"]


@pytest.mark.parametrize("kind", ["v", "circle"])
def test_self_healing_after_20_percent_of_the_followers_fail(kind, record_property):
    def program():
        st = formation(mid() == LEADER, SHAPES[kind], CONF, max_speed=5.5)
        return {"velocity": st.velocity, "offset": st.offset}

    fail = Failures(fraction=0.2, at=150.0, protected=[LEADER])
    res = simulate(program, 400.0, seeds=[0, 1], speeds=[5.5, 5.5], failures=fail)
    alive = res.alive[-1]  # (B, N)
    assert ((~alive).sum(-1) == 10).all() and alive[:, LEADER].all()
    before = (res.times >= 130) & (res.times < 150)
    err0 = slot_errors(res, expected_offsets(kind, FOLLOWERS))[:, :, FOLLOWERS]
    assert ((err0[before] <= EPS).mean(-1) >= 0.95).all()
    late = res.times >= 370
    fracs, moved = [], []
    old = expected_offsets(kind, FOLLOWERS)
    for b in range(2):
        survivors = alive[b] & FOLLOWERS
        new = expected_offsets(kind, survivors)  # the shape of the 38 survivors
        e = np.linalg.norm(
            res.positions[:, b] - (res.positions[:, b, LEADER : LEADER + 1] + new), axis=-1
        )[:, survivors]
        fracs.append(float((e[late] <= EPS).mean(-1).min()))  # (plain floats: a report
        moved.append(float(np.linalg.norm(new - old, axis=-1)[survivors].mean()))  # property)
        np.testing.assert_allclose(res.outputs["offset"][-1, b][survivors], new[survivors])
    record_property("healed_fraction_within_eps", fracs)
    record_property("mean_slot_change_of_survivors", moved)
    assert min(fracs) >= 0.95, fracs  # re-formed with the 38 survivors
    assert min(moved) > EPS, moved  # and that is a different shape: it healed


# -- what the reference falls short of, at the paper's own scale --------------------------------


def test_at_paper_scale_5_5_m_per_s_ours_forms_the_unit_rule_does_not(record_property):
    def program():
        lead = mid() == LEADER
        ours = formation(lead, VShape(30.0, OPENING), CONF, max_speed=5.5)
        ref = {"approach": "unit", "metric": None, "max_speed": 5.5}  # the reference's rules
        unit = formation(lead, VShape(30.0, OPENING), CONF, **ref)
        own = rep(ZERO, lambda v: v_shape(lead, 30.0, OPENING, CONF, old_velocity=v, **ref))
        sel = sense("variant")  # replica b runs variant b
        v = mux(sel == 0, ours.velocity, mux(sel == 1, unit.velocity, own))
        return {"velocity": v, "offset": ours.offset}

    variant = np.broadcast_to(np.arange(3)[:, None], (3, N))
    res = simulate(
        program,
        330.0,
        seeds=[0, 0, 0],
        speeds=[5.5, 5.5, 5.5],
        step=150.0,
        radius=200.0,
        sensors={"variant": variant},
    )
    late = res.times >= 300
    err = slot_errors(res, expected_offsets("v", FOLLOWERS) * 5.0)[:, :, FOLLOWERS]
    frac = (err[late] <= EPS).mean(-1).min(axis=0)
    mean = err[late].mean(axis=(0, 2))
    record_property("paper_scale_fraction_ours_unit_own", frac.tolist())
    record_property("paper_scale_mean_error_ours_unit_own", mean.tolist())
    assert frac[0] >= 0.95 and mean[0] < CONF
    assert frac[1] < 0.5 and mean[1] > 2 * CONF  # unit speed overshoots: it never settles
    assert frac[2] < 0.2 and mean[2] > 50 * CONF  # own heading: the V never forms


def test_named_blocks_are_formation_velocities():
    net = Network(lattice(), RADIUS)

    def program():
        lead = mid() == LEADER
        return {
            "line": line(lead, SPACING, CONF) - formation(lead, Line(SPACING), CONF).velocity,
            "circle": centered_circle(lead, CIRCLE_R, CONF)
            - formation(lead, Circle(CIRCLE_R), CONF).velocity,
            "v": v_shape(lead, SPACING, OPENING, CONF)
            - formation(lead, VShape(SPACING, OPENING), CONF).velocity,
        }

    out = net.run(program, rounds=20).outputs
    for k, d in out.items():
        assert np.abs(d).max() == 0.0, k


# -- the V's angle: opening is the angle between the arms, measured on the formed V ------------


def measured_opening(res, heading=(0.0, 1.0)) -> np.ndarray:
    """``(T, B)`` degrees between the two arms of the V the followers really form.

    Each follower is on the side of the leader's backward axis its position says (the sign of
    ``back × r``); an arm's direction is the sum of its followers' vectors from the leader.
    """
    r = res.positions - res.positions[:, :, LEADER : LEADER + 1]
    r = r[:, :, FOLLOWERS, :2]
    back = -np.array(heading)
    side = (back[0] * r[..., 1] - back[1] * r[..., 0]) > 0  # (T, B, 48)
    a = np.where(side[..., None], r, 0.0).sum(-2)
    b = np.where(side[..., None], 0.0, r).sum(-2)
    cos = (a * b).sum(-1) / np.maximum(
        np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1), 1e-9
    )
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


@pytest.mark.parametrize(
    ("opening_deg", "sweep_deg"), [(30, None), (60, None), (90, None), (120, None), (None, 120)]
)
def test_opening_is_the_measured_angle_between_the_arms(opening_deg, sweep_deg, record_property):
    # sweep is the reference's parameter (the paper's "120 degree V"): arms 180 - 120 apart
    want = opening_deg if sweep_deg is None else 180 - sweep_deg
    o = None if opening_deg is None else math.radians(opening_deg)
    s = None if sweep_deg is None else math.radians(sweep_deg)

    def program():
        v = v_shape(mid() == LEADER, SPACING, o, CONF, sweep=s, max_speed=5.5)
        return {"velocity": v}

    res = simulate(program, 260.0, seeds=[0], speeds=[5.5], record=())
    late = res.times >= 240.0
    got = measured_opening(res)[late]
    record_property("measured_opening_deg", float(got.mean()))
    assert np.abs(got - want).max() < 1.5, (want, got.min(), got.max())
    # and the followers stand on the slots of that V (not only on two rays)
    err = slot_errors(res, expected_offsets("v", FOLLOWERS, opening=math.radians(want)))
    assert (err[late][:, :, FOLLOWERS] <= EPS).mean() >= 0.95


def test_both_arm_allocations_give_their_slots_on_a_fixed_network():
    net = Network(lattice(), RADIUS)
    for arms in ("halves", "alternating"):

        def program():
            return formation(mid() == LEADER, VShape(SPACING, OPENING, arms), CONF).offset

        out = net.run(program, rounds=25).outputs
        want = expected_offsets("v", FOLLOWERS, arms=arms)
        np.testing.assert_allclose(out[0], want, atol=1e-9)


def test_vshape_angle_arguments_are_checked():
    with pytest.raises(ValueError, match="angle between the arms"):
        VShape(SPACING, 200.0)  # degrees passed as radians
    with pytest.raises(ValueError, match="arms"):
        VShape(SPACING, OPENING, "left-right")
    assert VShape.from_sweep(SPACING, math.radians(30)).opening == pytest.approx(math.radians(150))
    net = Network(lattice(), RADIUS)
    with pytest.raises(ValueError, match="exactly one of opening"):
        net.run(lambda: v_shape(mid() == LEADER, SPACING, OPENING, CONF, sweep=0.5), rounds=1)


@pytest.mark.parametrize("n", [1, 2, 7, 48])
@pytest.mark.parametrize("heading", [(0.0, 1.0), (0.6, -0.8)])
def test_rim_circle_puts_leader_and_followers_evenly_on_one_circle(n, heading):
    """``anchor="rim"``: the leader (the origin) and the ``n`` slots are the ``n + 1`` corners
    of a regular polygon inscribed in a circle of the given radius, the ring trailing an
    oriented leader; checked against the corners computed independently."""
    r = 70.0
    h = np.array([heading[0], heading[1], 0.0])
    for oriented in (False, True):
        off = Circle(r, oriented=oriented, anchor="rim")(np.arange(n), n, h, np)
        back = -h if oriented else np.array([0.0, -1.0, 0.0])
        centre = r * back
        pts = np.concatenate([np.zeros((1, 3)), off])  # leader first
        np.testing.assert_allclose(np.linalg.norm(pts - centre, axis=-1), r, atol=1e-9)
        # walking the ranks, each step turns by the same angle around the centre: the corners
        # of the regular (n+1)-gon, rank 0 and rank n-1 either side of the leader
        rel = pts - centre
        ang = np.arctan2(rel[:, 1], rel[:, 0])
        step = np.mod(np.diff(np.concatenate([ang, ang[:1]])), 2 * math.pi)
        np.testing.assert_allclose(step, step[0], atol=1e-9)
        chord = 2 * r * math.sin(math.pi / (n + 1))
        np.testing.assert_allclose(
            np.linalg.norm(np.diff(np.concatenate([pts, pts[:1]]), axis=0), axis=-1),
            chord,
            atol=1e-9,
        )
        assert np.all(pts[:, 2] == 0.0)


def test_circle_arguments_are_checked():
    with pytest.raises(ValueError, match="anchor must be one of"):
        Circle(50.0, anchor="edge")
    with pytest.raises(ValueError, match="finite distance"):
        Circle(float("inf"))
    with pytest.raises(ValueError, match="finite distance"):
        Circle(-1.0)


def test_allocation_is_an_object_with_needs_positions():
    from macroswarm.swarm.pattern import Allocation

    class ReverseIds:
        """Ranks in reverse id order (a user allocation)."""

        needs_positions = False

        def __call__(self, present, positions, slots, xp):
            n = present.sum(axis=-1, keepdims=True)
            r = xp.cumsum(present.astype(np.int64), axis=-1) - 1
            return xp.where(present, n - 1 - r, -1)

    assert isinstance(ReverseIds(), Allocation) and isinstance(id_based, Allocation)
    assert not id_based.needs_positions and distance_based.needs_positions
    net = Network(lattice(), RADIUS)
    out = net.run(
        lambda: formation(mid() == LEADER, Line(SPACING), CONF, allocation=ReverseIds()).rank,
        rounds=25,
    ).outputs
    np.testing.assert_array_equal(out[0][FOLLOWERS], 47 - ranks_by_id(FOLLOWERS)[FOLLOWERS])
    with pytest.raises(TypeError, match="Allocation"):
        net.run(lambda: formation(mid() == LEADER, Line(SPACING), CONF, allocation=len), rounds=1)
