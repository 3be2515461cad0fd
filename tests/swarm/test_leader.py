"""Leader-based blocks: exact values on fixed networks, emergent following, gathering and
orbiting in moving swarms."""

from __future__ import annotations

import numpy as np
import pytest
from swarmsim import integrate, jittered_grid, pair_distances, run_example, run_scenario

from macroswarm.core import ZERO, mid, mux, norm, normalize, rep, sense, timestamp, vec
from macroswarm.lib import gradient, hops
from macroswarm.sim import Network
from macroswarm.swarm.flocking import OneHopNeighbourhoodWithinRange, separation
from macroswarm.swarm.leader import (
    align_with_leader,
    last_heading,
    leader_heading,
    sink_at,
    spin_around,
    vector_to_leader,
)
from macroswarm.swarm.movement import brownian, maintain_trajectory

L = 12  # the centre of a 5 × 5 grid
START = jittered_grid(5, 5, 15.0, 2.0, replicas=4, seed=3)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_vector_to_leader_is_exact_on_a_fixed_network(backend: str) -> None:
    net = Network(START, 40.0)

    def program():
        lead = mid() == L
        return {
            "vec": vector_to_leader(lead),
            "along": vector_to_leader(lead, hops, potential=gradient(lead, hops)),
            "sink": sink_at(lead),
            "spin": spin_around(lead),
        }

    out = net.run(program, rounds=8, backend=backend).outputs
    want = START[:, L : L + 1] - START
    np.testing.assert_allclose(out["vec"], want, atol=1e-9)
    np.testing.assert_allclose(out["along"], want, atol=1e-9)  # along a shared hop potential
    unit = want / np.maximum(np.linalg.norm(want, axis=-1, keepdims=True), 1e-300)
    np.testing.assert_allclose(out["sink"], unit, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(out["sink"][:, L], axis=-1), 0.0)
    # spin is the sink turned by -90°: perpendicular, unit length, counter-clockwise
    np.testing.assert_allclose((out["spin"] * out["sink"]).sum(-1), 0.0, atol=1e-12)
    np.testing.assert_allclose(out["spin"][..., 0], unit[..., 1], atol=1e-9)
    np.testing.assert_allclose(out["spin"][..., 1], -unit[..., 0], atol=1e-9)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_vector_to_leader_corrected_for_motion_along_a_moving_chain(backend: str) -> None:
    """A static leader and a chain of 9 followers flying sideways at 1 m/s: summed as they
    are, the hop vectors are off by what every device up the chain moved in a round (h − 1
    metres at hop h); advanced by the neighbours' velocities they are exact (against the
    positions the devices sensed in that round)."""
    from macroswarm.sim import Simulation

    n = 10
    pos = np.stack([20.0 * np.arange(n), np.zeros(n), np.zeros(n)], -1)

    def program():
        lead = mid() == 0
        pot = gradient(lead, hops)
        return {
            "velocity": mux(lead, ZERO, vec(0.0, 1.0, 0.0)),
            "raw": vector_to_leader(lead, hops, potential=pot),
            "moving": vector_to_leader(lead, hops, potential=pot, velocity=sense("velocity")),
        }

    sim = Simulation(program, pos, radius=30.0, dt=1.0, max_speed=2.0, backend=backend)
    res = sim.run(15.0, record=("raw", "moving", "position"))
    p = np.asarray(res.outputs["position"])[-1, 0]
    want = p[0] - p
    raw = np.linalg.norm(np.asarray(res.outputs["raw"])[-1, 0] - want, axis=-1)
    moving = np.linalg.norm(np.asarray(res.outputs["moving"])[-1, 0] - want, axis=-1)
    np.testing.assert_allclose(raw[1:], np.arange(n - 1), atol=1e-9)
    np.testing.assert_allclose(moving, 0.0, atol=1e-9)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_vector_to_leader_corrected_for_a_moving_leader(backend: str) -> None:
    """The leader flies too, another way than the chain: advanced by the neighbours'
    velocities only, the sum is ``leader − me`` for where the leader was h rounds ago (off by
    its velocity times h at hop h); advanced by the leader's velocity as well, it is exact."""
    from macroswarm.core import nbr, nbr_vector, timestamp
    from macroswarm.lib import G_along
    from macroswarm.sim import Simulation

    n = 10
    pos = np.stack([20.0 * np.arange(n), np.zeros(n), np.zeros(n)], -1)
    v_lead = np.array([-0.5, 1.5, 0.0])

    def program():
        lead = mid() == 0
        pot = gradient(lead, hops)
        vel = sense("velocity")
        nb_vel, nb_time = nbr((vel, timestamp()))
        own_only = G_along(  # the correction for the chain's motion alone
            pot,
            ZERO,
            lambda v, w, age, hop: v - w * age + hop,
            hops,
            slotwise=(nb_vel, timestamp() - nb_time, nbr_vector()),
        )
        return {
            "velocity": mux(lead, v_lead, vec(0.0, 1.0, 0.0)),
            "own_only": own_only,
            "moving": vector_to_leader(lead, hops, potential=pot, velocity=vel),
        }

    sim = Simulation(program, pos, radius=30.0, dt=1.0, max_speed=2.0, backend=backend)
    res = sim.run(15.0, record=("own_only", "moving", "position"))
    p = np.asarray(res.outputs["position"])[-1, 0]
    want = p[0] - p
    own = np.asarray(res.outputs["own_only"])[-1, 0] - want
    np.testing.assert_allclose(own, -np.arange(n)[:, None] * v_lead, atol=1e-9)
    np.testing.assert_allclose(np.asarray(res.outputs["moving"])[-1, 0], want, atol=1e-9)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_align_with_leader_and_heading_on_a_fixed_network(backend: str) -> None:
    net = Network(START, 40.0)
    rng = np.random.default_rng(0)
    v = rng.normal(size=(4, 25, 3))

    def program():
        lead = mid() == L
        still = mid() < 0
        return {
            "al": align_with_leader(lead, sense("v")),
            "head": leader_heading(lead, sense("v")),
            "still": leader_heading(lead, sense("v") * 0.0),
            "nolead": leader_heading(still, sense("v")),
        }

    out = net.run(program, rounds=8, sensors={"v": v}, backend=backend).outputs
    np.testing.assert_allclose(out["al"], np.broadcast_to(v[:, L : L + 1], v.shape))
    h = v[:, L] / np.linalg.norm(v[:, L], axis=-1, keepdims=True)
    np.testing.assert_allclose(out["head"], np.broadcast_to(h[:, None], v.shape), atol=1e-12)
    np.testing.assert_allclose(out["still"], np.broadcast_to([0.0, 1.0, 0.0], v.shape))
    # no leader reaches anyone: each keeps its own heading
    np.testing.assert_allclose(
        out["nolead"], v / np.linalg.norm(v, axis=-1, keepdims=True), atol=1e-12
    )


def test_followers_match_the_leader_velocity() -> None:
    """The leader wanders (a new random heading every 20 s); followers take its velocity
    within a few rounds (the hops to the leader) of every change."""

    def program():
        lead = mid() == L
        return align_with_leader(lead, maintain_trajectory(brownian, 20.0))

    tr = integrate(program, START, 40.0, 100)
    err = np.linalg.norm(tr.velocity - tr.velocity[:, :, L : L + 1], axis=-1)  # (T, B, N)
    assert (err < 1e-9).mean() > 0.9  # measured 0.94
    settled = np.concatenate([np.arange(t0 + 5, t0 + 20) for t0 in range(0, 100, 20)])
    assert err[settled].max() < 1e-9  # 5 rounds after each change, all match exactly
    # and the swarm moves as one body: the spread does not grow
    spread = pair_distances(tr.positions).max(axis=(-1, -2))
    np.testing.assert_allclose(spread[-1], spread[0], rtol=0.05)


def test_followers_close_in_on_the_leader() -> None:
    def program():
        return sink_at(mid() == L)

    tr = integrate(program, START, 40.0, 40)
    d = np.linalg.norm(tr.positions - tr.positions[:, :, L : L + 1], axis=-1)
    assert d[0].mean() > 25.0
    assert d[35].mean() < 5.0  # measured 3.5 m after 35 s (from 28 m)
    # distances shrink round after round until the followers arrive
    far = d[:-1] > 2.0
    assert ((d[1:] <= d[:-1] + 1e-9) | ~far).mean() > 0.98


def test_towards_leader_with_separation_holds_a_compact_group() -> None:
    """sink_at composed with separation: everyone near the leader, nobody on top of anyone
    with the inverse-distance separation; the reference weighting lets devices collide."""
    q = OneHopNeighbourhoodWithinRange(10.0)
    closest = {}
    for weighting in ("inverse_distance", "reference"):

        def program(weighting=weighting):
            lead = mid() == L

            def step(v):
                return normalize(sink_at(lead) + separation(v, q, weighting=weighting))

            return rep(ZERO, step)

        tr = integrate(program, START, 40.0, 120)
        d = np.linalg.norm(tr.positions - tr.positions[:, :, L : L + 1], axis=-1)
        assert d[-1].mean() < 0.6 * d[0].mean()  # measured 28 → 14 m
        closest[weighting] = pair_distances(tr.positions[60:]).min(axis=-1)
    nn = closest["inverse_distance"]
    assert nn.min() > 2.0  # measured 2.8 m
    assert np.quantile(nn, 0.01) > 3.0  # measured 3.7 m
    assert closest["reference"].min() < 1.0  # measured 0.02 m: the reference's weakness


def test_spin_around_orbits_the_leader_counter_clockwise() -> None:
    def program():
        lead = mid() == L
        return normalize(spin_around(lead) + sink_at(lead) * 0.1)

    tr = integrate(program, START, 40.0, 100)
    rel = tr.positions - tr.positions[:, :, L : L + 1]
    theta = np.unwrap(np.arctan2(rel[..., 1], rel[..., 0]), axis=0)
    omega = np.diff(theta, axis=0)  # rad/s, (T, B, N)
    r = np.linalg.norm(rel, axis=-1)[:-1]
    followers = np.arange(25) != L
    w, rr = omega[5:, :, followers], r[5:, :, followers]  # once the gradient has spread
    assert (w > 0).all()  # every follower, every second: counter-clockwise
    # tangential speed |ω|·r ≈ the 1 m/s of the block (minus the small radial part)
    np.testing.assert_allclose((w * rr).mean(), 1.0, atol=0.05)
    assert rr[-1].max() < 2 * rr[0].max()  # the orbit stays bounded


def test_norm_of_spin_is_unit_at_followers() -> None:
    net = Network(START, 40.0)
    out = net.run(lambda: norm(spin_around(mid() == L)), rounds=8).outputs
    followers = np.arange(25) != L
    np.testing.assert_allclose(out[:, followers], 1.0)
    np.testing.assert_allclose(out[:, L], 0.0)


# -- the scenarios and examples of the family ------------------------------------------------


def test_leader_scenarios_report_their_behaviour() -> None:
    m = run_scenario("towards-leader", 250.0)
    assert (np.abs(m["nearest"][-1] - 20.0) < 2.0).all()  # measured 19.25 m at 300 s
    assert (m["min_distance"][-1] > 12.0).all()
    m = run_scenario("spin-around", 60.0)
    assert (m["angular_velocity"][5:] > 0).all()
    assert (np.abs(m["tangential_speed"][5:] - 1.0) < 0.05).all()  # measured 0.99 m/s
    m = run_scenario("follow-leader", 100.0)
    assert (m["velocity_error"][-1] < 1e-9).all() and (m["order"][-1] > 0.999).all()
    m = run_scenario("branching", 60.0)
    assert (m["velocity_error"][-1] < 1e-9).all()
    # the two groups fly apart at their leaders' relative velocity: the gap changes
    assert (np.ptp(m["group_distance"], axis=0) > 10.0).all()


def test_two_groups_example() -> None:
    m = run_example("two_groups")
    assert m["velocity_error"] < 1e-9 and m["group_distance"] > 20.0


def test_last_heading_keeps_the_last_direction_of_motion() -> None:
    net = Network(START, 40.0)

    def program():
        t = timestamp()
        v = mux(t < 3.0, ZERO, mux(t < 6.0, vec(3.0, 4.0), ZERO))  # still, moves, stops
        return last_heading(v)

    out = net.run(program, rounds=8).outputs  # at t = 7: stopped since t = 6
    np.testing.assert_allclose(out, np.broadcast_to([0.6, 0.8, 0.0], out.shape), atol=1e-12)
    first = net.run(program, rounds=2).outputs  # not moved yet: north
    np.testing.assert_allclose(first, np.broadcast_to([0.0, 1.0, 0.0], first.shape))
