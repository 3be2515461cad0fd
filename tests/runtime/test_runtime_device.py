"""Devices on the in-memory loopback: the same values as the simulator, liveness, bodies."""

from __future__ import annotations

import numpy as np
import pytest
from swarm_helpers import Clock, dijkstra, loopback_swarm, run_async

from macroswarm.core import mid, vec
from macroswarm.runtime import Device, LoopbackHub, SimulatedBody, SwarmKey, demo
from macroswarm.runtime.programs import ProgramError, load
from macroswarm.sim import Network


def test_unsynchronised_devices_match_network_run():
    net = Network.grid(3, 3, step=1.0)
    ref = net.run(demo.gradient_broadcast, rounds=30).outputs
    devs, _, clock, _ = loopback_swarm(demo.gradient_broadcast, net.positions[0])
    run_async(devs, clock, 25, seed=3)
    d = np.array([dv.outputs["distance"][0, 0] for dv in devs])
    v = np.array([dv.outputs["value"][0, 0] for dv in devs])
    np.testing.assert_allclose(d, ref["distance"][0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(d, dijkstra(net.positions[0], 1.5), atol=1e-12)
    np.testing.assert_array_equal(v, ref["value"][0])
    assert all(dv.counters()["accepted"] > 0 for dv in devs)
    assert sum(sum(dv.guard.dropped.values()) for dv in devs) == 0


def test_lossy_medium_still_converges():
    pos = Network.grid(3, 3).positions[0]
    hub = LoopbackHub(loss=0.3, seed=1)
    devs, _, clock, _ = loopback_swarm(demo.gradient, pos, hub=hub)
    run_async(devs, clock, 40, seed=1)
    d = np.array([dv.outputs[0, 0] for dv in devs])
    np.testing.assert_allclose(d, dijkstra(pos, 1.5), atol=1e-12)


def test_range_or_everyone_heard():
    pos = Network.grid(3, 3).positions[0]
    near, _, c1, _ = loopback_swarm(demo.gradient, pos, radius=1.5)
    heard, _, c2, _ = loopback_swarm(demo.gradient, pos, radius=None)
    run_async(near, c1, 3)
    run_async(heard, c2, 3)
    assert [d.neighbours for d in near] == [3, 5, 3, 5, 8, 5, 3, 5, 3]
    assert [d.neighbours for d in heard] == [8] * 9
    # with everyone heard, the gradient is the straight-line distance
    np.testing.assert_allclose(
        [d.outputs[0, 0] for d in heard], np.sqrt((pos**2).sum(-1)), atol=1e-12
    )


def test_a_silent_device_leaves_and_a_restarted_one_rejoins():
    pos = Network.grid(3, 3).positions[0]
    devs, hub, clock, key = loopback_swarm(demo.gradient, pos, period=0.1)  # retention 0.5 s
    run_async(devs, clock, 10)
    full = dijkstra(pos, 1.5)
    np.testing.assert_allclose([d.outputs[0, 0] for d in devs], full, atol=1e-12)
    # device 4 (the centre) stops: after the retention its neighbours drop it
    devs[4].transport.close()
    run_async(devs, clock, 8, skip={4})  # 8 sweeps x 9 x 0.01 s = 0.72 s > retention
    others = [i for i in range(9) if i != 4]
    assert [devs[i].neighbours for i in others] == [2, 4, 2, 4, 4, 2, 4, 2]
    run_async(devs, clock, 10, skip={4})
    np.testing.assert_allclose(
        [devs[i].outputs[0, 0] for i in others], dijkstra(pos, 1.5, removed=[4])[others]
    )
    assert devs[8].outputs[0, 0] == pytest.approx(2 + np.sqrt(2))  # around the hole
    assert full[8] == pytest.approx(2 * np.sqrt(2))  # through the centre
    # it restarts with fresh state (a new boot epoch, round counter from 0) and rejoins
    devs[4] = Device(
        4,
        SimulatedBody(pos[4], clock=clock),
        demo.gradient,
        hub.transport(4),
        key,
        radius=1.5,
        period=0.1,
        clock=clock,
    )
    run_async(devs, clock, 10)
    np.testing.assert_allclose([d.outputs[0, 0] for d in devs], full, atol=1e-12)
    assert devs[4].neighbours == 8
    assert sum(d.guard.dropped["replayed"] for d in devs) == 0


def test_simulated_bodies_move_with_the_program():
    clock = Clock()
    hub, key = LoopbackHub(), SwarmKey(b"k" * 32)
    v = vec(3.0, 4.0)  # 5 m/s, clamped to 2 m/s
    devs = [
        Device(
            i,
            SimulatedBody((i * 2.0, 0.0), max_speed=2.0, clock=clock),
            lambda: v,
            hub.transport(i),
            key,
            period=0.1,
            clock=clock,
        )
        for i in range(3)
    ]
    for _ in range(50):  # 5 s of rounds every 0.1 s
        for d in devs:
            d.step()
        clock.t += 0.1
    for i, d in enumerate(devs):
        np.testing.assert_allclose(d.body.true_position(), [i * 2.0 + 6.0, 8.0, 0.0], atol=1e-9)
    # a goal holds one period: a device whose rounds stop, stops
    clock.t += 1.0
    np.testing.assert_allclose(devs[0].body.velocity(), 0.0)


def test_simulated_body_noise_and_checks():
    body = SimulatedBody((1.0, 2.0, 0.0), noise=0.5, seed=3)
    draws = np.array([body.position() for _ in range(4000)])
    assert np.all(draws[:, 2] == 0.0)  # planar: no noise on z
    np.testing.assert_allclose(draws[:, :2].mean(0), [1.0, 2.0], atol=0.05)
    np.testing.assert_allclose(draws[:, :2].std(0), [0.5, 0.5], rtol=0.06)
    with pytest.raises(ValueError, match="position must be 2 or 3"):
        SimulatedBody((1.0,))
    with pytest.raises(ValueError, match="max_speed"):
        SimulatedBody((0, 0), max_speed=-1)


def test_sensors_and_ids_reach_the_program():
    from macroswarm.core import sense

    clock = Clock()
    hub, key = LoopbackHub(), SwarmKey(b"k" * 32)
    d = Device(
        7,
        SimulatedBody((1.0, 2.0), sensors={"temp": 21.5}, clock=clock),
        lambda: {"id": mid(), "t": sense("temp"), "p": sense("position")},
        hub.transport(),
        key,
        clock=clock,
    )
    out = d.step()
    assert out["id"][0, 0] == 7 and out["t"][0, 0] == 21.5
    np.testing.assert_allclose(out["p"][0, 0], [1.0, 2.0, 0.0])


def test_bad_programs_are_refused_clearly():
    with pytest.raises(ProgramError, match="cannot import module 'no_such_mod'"):
        load("no_such_mod:f")
    with pytest.raises(ProgramError, match="has no attribute 'nope'"):
        load("macroswarm.runtime.demo:nope")
    with pytest.raises(ProgramError, match="not an aggregate program"):
        load("macroswarm.runtime.demo:SOURCE")
    with pytest.raises(ProgramError, match="takes arguments"):
        load("macroswarm.runtime.demo:line_program")
    with pytest.raises(ProgramError, match="MODULE:FUNCTION"):
        load("macroswarm.runtime.demo")
    hub = LoopbackHub()

    def broken():
        raise RuntimeError("boom")

    with pytest.raises(ValueError, match="could not run one round.*boom"):
        Device(0, SimulatedBody((0, 0)), broken, hub.transport(), SwarmKey(b"k" * 32))


@pytest.mark.parametrize("name", ["line", "v-shape"])
def test_a_formation_scenario_runs_on_devices_with_the_swarms_id_universe(name):
    """On a device N = 1: the scenario passes the swarm's ids (``size²``) to its id map, so each
    device computes the same slots as the simulator's network of still devices."""
    from macroswarm.runtime.programs import scenario

    _, sim, _, params, _ = scenario(name, {"size": "3", "step": "150", "jitter": "0"})
    pos = sim.initial_positions[0]
    ref = Network(pos, radius=params["radius"]).run(sim.program, rounds=40).outputs["offset"][0]
    devs, _, clock, _ = loopback_swarm(sim.program, pos, radius=params["radius"])
    run_async(devs, clock, 40, seed=2)
    got = np.array([dv.outputs["offset"][0, 0] for dv in devs])
    np.testing.assert_allclose(got, ref, atol=1e-9)
    slots = {tuple(np.round(o, 6)) for o in got}
    assert len(slots) == 9  # eight distinct follower slots and the leader's zero
