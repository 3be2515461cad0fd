"""The network model: message loss, retention, and edge state carried across topology changes."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import mid, mux, nbr, sense, vec
from macroswarm.lib import C, gradient
from macroswarm.sim import Network, Schedule, Simulation
from macroswarm.sim.world import deployments


def heard() -> dict:
    """How many neighbours a device has heard from (within retention), and the sum of their ids."""
    ids = nbr(mid())
    return {"velocity": vec(), "count": ids.count(include_self=False), "ids": ids.sum(False)}


def grid_sim(**kw) -> Simulation:
    return Simulation(
        kw.pop("program", heard),
        deployments.grid((0, 0), (40, 40), step=10, jitter=1.0),
        radius=15.0,
        **kw,
    )


def test_with_full_loss_nothing_ever_arrives() -> None:
    r = grid_sim(loss=1.0, replicas=2).run(20.0, record=("count", "neighbours"))
    assert np.all(r.outputs["count"] == 0)
    assert np.all(r.outputs["neighbours"][:, :, 12] >= 4)  # the centre has neighbours in range
    assert sum(r.stats["delivered"]) == 0 and sum(r.stats["sent"]) > 0


def test_without_loss_it_equals_the_loss_free_fixed_network_bit_for_bit() -> None:
    def program():
        src = mid() == 0
        d = gradient(src)
        size = C(d, "sum", 1.0)
        return {"velocity": vec(), "d": d, "size": size}

    sim = grid_sim(program=program, loss=0.0, replicas=3, seed=4, capacity=9)
    r = sim.run(12.0, record=("d", "size"))
    net = Network(sim.initial_positions, 15.0, capacity=9)
    ref = net.run(lambda: {k: v for k, v in program().items() if k != "velocity"}, 12, history=True)
    assert np.array_equal(r.outputs["d"], ref.history["d"])
    assert np.array_equal(r.outputs["size"], ref.history["size"])
    assert np.array_equal(r.outputs["size"][-1, :, 0], [25.0] * 3)  # the whole swarm


def test_delivery_rate_is_one_minus_loss() -> None:
    r = grid_sim(loss=[0.0, 0.3, 0.7], replicas=3).run(200.0, record_every=200.0)
    sent, got = np.array(r.stats["sent"]), np.array(r.stats["delivered"])
    assert np.all(sent > 15_000)
    rate = got / sent
    assert np.allclose(rate, [1.0, 0.7, 0.3], atol=0.015)


def test_a_silent_neighbour_disappears_after_the_retention_not_before() -> None:
    # device 1 stops its rounds at 10 s; retention 5 s; device 0 keeps hearing it until 15 s
    pos = np.array([[0.0, 0, 0], [5.0, 0, 0], [0.0, 5, 0]])
    until = np.array([np.inf, 9.5, np.inf])  # device 1's last round: 9 s
    sim = Simulation(
        heard, pos, radius=10.0, schedule=Schedule.sync(1.0, until=until), retention=5.0
    )
    r = sim.run(20.0, record=("ids",))
    ids0 = r.outputs["ids"][:, 0, 0]  # sum of the ids device 0 hears: 1 + 2 while both
    t = r.times - 1.0  # the round of each sample
    # a message sent at 9 s is 5 s old at 14 s (kept) and 6 s old at 15 s (expired)
    assert np.all(ids0[(t >= 1) & (t <= 14)] == 3) and np.all(ids0[t >= 15] == 2)


def test_retention_with_loss_keeps_the_last_export_received() -> None:
    # with heavy loss a neighbour is still heard as long as one message in the last 5 s arrived
    r = grid_sim(loss=0.6, retention=5.0, replicas=4).run(100.0, record=("count", "neighbours"))
    c, nb = r.outputs["count"][5:], r.outputs["neighbours"][5:]
    p_seen = 1 - 0.6**5  # at least one of the last 5 messages arrived
    assert abs((c / np.maximum(nb, 1)).mean() - p_seen) < 0.02
    r1 = grid_sim(loss=0.6, retention=1.0, replicas=4).run(100.0, record=("count", "neighbours"))
    c1, nb1 = r1.outputs["count"][5:], r1.outputs["neighbours"][5:]
    assert abs((c1 / np.maximum(nb1, 1)).mean() - 0.4) < 0.02


def test_edge_state_is_carried_over_when_the_slots_shift() -> None:
    # 0 hears 5 (slot 1); device 1 then moves in range of 0 and takes slot 1, shifting 5 to
    # slot 2; 5 stopped sending at 3 s: 0 must keep its last message until it expires at 8 s
    pos = np.zeros((6, 3))
    pos[:, 0] = [0.0, 30.0, 100.0, 200.0, 300.0, 5.0]

    def program():
        ids = nbr(mid())
        v = mux((mid() == 1) & (sense("position")[0] > 8.0), vec(-5.0), vec())  # stops at x = 5
        return {"velocity": v, "ids": ids.sum(False), "count": ids.count(False)}

    until = np.array([np.inf, np.inf, np.inf, np.inf, np.inf, 3.5])
    sim = Simulation(
        program, pos, radius=12.0, schedule=Schedule.sync(1.0, until=until), max_speed=5.0
    )
    r = sim.run(12.0, record=("ids", "count", "neighbours"))
    t = r.times - 1.0
    ids0 = r.outputs["ids"][:, 0, 0]
    nb0 = r.outputs["neighbours"][:, 0, 0]
    assert nb0[t == 2] == 1 and nb0[t == 5] == 2  # 1 arrived in range at 4 s (x = 10)
    assert np.all(ids0[(t >= 1) & (t <= 4)] == 5)  # only 5, sent at 0..3 s
    assert np.all(ids0[(t >= 5) & (t <= 8)] == 6)  # 1 (heard from 5 s) and 5 (until 8 s)
    assert np.all(ids0[t >= 9] == 1)  # 5's last message expired


def test_network_parameters_are_checked() -> None:
    with pytest.raises(ValueError, match="loss must be <= 1"):
        grid_sim(loss=1.5)
    with pytest.raises(ValueError, match="retention must be >="):
        grid_sim(retention=0.5)
    with pytest.raises(ValueError, match="radius must be > 0"):
        grid_sim(program=heard) if False else Simulation(heard, np.zeros((2, 3)), radius=0.0)


def test_sensor_and_param_inputs() -> None:
    def program():
        return {"velocity": vec(), "x": sense("gain") + sense("leader") * 1.0}

    sim = grid_sim(
        program=program,
        replicas=2,
        sensors={"leader": np.arange(25) == 3},
        params={"gain": [1.0, 2.0]},
    )
    x = sim.run(1.0, record=("x",)).outputs["x"][0]
    assert np.array_equal(x[:, 3], [2.0, 3.0]) and np.array_equal(x[:, 0], [1.0, 2.0])
    with pytest.raises(ValueError, match="one value per device"):
        grid_sim(sensors={"bad": np.zeros(7)})
    with pytest.raises(ValueError, match="provided by the simulator"):
        grid_sim(sensors={"position": np.zeros(25)})
    with pytest.raises(ValueError, match="cannot record 'nope'"):
        grid_sim().run(1.0, record=("nope",))


@pytest.mark.parametrize("backend", ["numpy", "jax"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_edge_ticks_follow_each_receiver_sender_pair(backend: str, seed: int) -> None:
    """``carry_edges`` gives every new slot the arrival tick its (receiver, sender) pair had in
    the old slots, NEVER for new pairs — checked against a dict of pairs, across moves that
    change the topology, removed devices, and a capacity change."""
    from macroswarm.core.backend import get as backend_get
    from macroswarm.engine import inbox
    from macroswarm.sim.world import search as topology

    if backend == "jax":
        pytest.importorskip("jax")
    xp = backend_get(backend)
    rng = np.random.default_rng(seed)
    b, n = 3, 40
    p0 = rng.uniform(0, 50, (b, n, 3)) * [1, 1, 0]
    p1 = p0 + rng.normal(0, 4.0, p0.shape) * [1, 1, 0]
    alive = rng.random((b, n)) > 0.15
    old_idx, old_valid = topology.unit_disk_neighbours(p0, 12.0)
    new_idx, new_valid = topology.unit_disk_neighbours(p1, 12.0, active=alive)
    old_idx, old_valid = topology.pad_slots(np, old_idx, old_valid, old_idx.shape[2] + 2)
    old_tick = rng.integers(0, 1000, old_idx[:, :, 1:].shape)
    got = np.asarray(
        inbox.carry_edges(
            xp, *(xp.asarray(a) for a in (old_idx, old_valid, old_tick, new_idx, new_valid))
        )
    )
    pairs = {
        (r, i, int(old_idx[r, i, s])): int(old_tick[r, i, s - 1])
        for r in range(b)
        for i in range(n)
        for s in range(1, old_idx.shape[2])
        if old_valid[r, i, s]
    }
    want = np.full(new_idx[:, :, 1:].shape, inbox.NEVER)
    for r in range(b):
        for i in range(n):
            for s in range(1, new_idx.shape[2]):
                if new_valid[r, i, s]:
                    want[r, i, s - 1] = pairs.get((r, i, int(new_idx[r, i, s])), inbox.NEVER)
    kept = (want != inbox.NEVER).sum()
    assert kept > 0 and (new_valid[:, :, 1:] & (want == inbox.NEVER)).any()  # both cases occur
    np.testing.assert_array_equal(got, want)
