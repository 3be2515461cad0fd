"""rep, share, nbr, time, sensors and ids through real runs on small networks."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import (
    delta_time,
    mid,
    mux,
    nbr,
    rep,
    sense,
    share,
    timestamp,
    vec,
)
from macroswarm.sim import Network


def hop_program(source_id: int = 0):
    def program():
        src = mid() == source_id
        return share(np.inf, lambda d: mux(src, 0.0, (d + 1.0).min(include_self=False)))

    return program


# -- rep --------------------------------------------------------------------------------------


def test_rep_counts_rounds(line4):
    h = line4.run(lambda: rep(0, lambda n: n + 1), 5, history=True).history
    assert h.shape == (5, 1, 4)
    assert h.dtype == np.int64
    np.testing.assert_array_equal(h[:, 0, :], np.repeat(np.arange(1, 6)[:, None], 4, axis=1))


def test_rep_with_tuple_state(line4):
    def program():
        return rep((0.0, 1.0), lambda ab: (ab[1], ab[0] + ab[1]))  # Fibonacci

    a, b = line4.run(program, 10).outputs
    fib = [0, 1]
    for _ in range(10):
        fib.append(fib[-1] + fib[-2])
    np.testing.assert_array_equal(a, np.full((1, 4), fib[10]))
    np.testing.assert_array_equal(b, np.full((1, 4), fib[11]))


def test_rep_with_dict_and_vector_state(line4):
    def program():
        return rep(
            {"pos": vec(), "n": 0},
            lambda s: {"pos": s["pos"] + vec(1.0, -0.5), "n": s["n"] + mid()},
        )

    out = line4.run(program, 4).outputs
    np.testing.assert_allclose(out["pos"], np.broadcast_to([4.0, -2.0, 0.0], (1, 4, 3)))
    np.testing.assert_array_equal(out["n"], [4 * np.arange(4)])


def test_nested_rep(line4):
    def program():
        return rep(0, lambda total: total + rep(0, lambda n: n + 1))

    h = line4.run(program, 6, history=True).history
    tri = np.cumsum(np.arange(1, 7))  # 1, 3, 6, 10, ...
    np.testing.assert_array_equal(h[:, 0, 0], tri)


def test_nested_share_in_rep_and_nbr_in_share(ref):
    pos = ref.grid_xy(1, 4)
    deg = ref.adjacency(pos, 1.5).sum(axis=1)

    def program():
        tri = rep(0.0, lambda acc: acc + share(0.0, lambda v: v.local + 1.0))
        # inside share, nbr sees this round's values at self and last round's at neighbours
        seen = share(0, lambda v: v.local * 0 + nbr(1).count(include_self=False))
        return tri, seen

    tri, seen = Network(pos, 1.5).run(program, 5, history=True).history
    np.testing.assert_array_equal(tri[:, 0, 0], np.cumsum(np.arange(1.0, 6.0)))
    np.testing.assert_array_equal(seen[0, 0], 0)
    np.testing.assert_array_equal(seen[1:, 0], np.broadcast_to(deg, (4, 4)))


def test_rep_init_from_a_field(line4):
    h = line4.run(lambda: rep(mid() * 10, lambda n: n + 1), 3, history=True).history
    np.testing.assert_array_equal(h[:, 0], [np.arange(4) * 10 + r for r in (1, 2, 3)])


def test_run_continues_from_state(line4):
    def program():
        return rep(0, lambda n: n + 1), timestamp()

    first = line4.run(program, 3)
    more = line4.run(program, 2, state=first.state)
    once = line4.run(program, 5)
    np.testing.assert_array_equal(more.outputs[0], once.outputs[0])
    np.testing.assert_array_equal(more.outputs[1], once.outputs[1])


# -- share ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "make",
    [
        lambda r: (r.grid_xy(1, 7), 1.5),
        lambda r: (r.grid_xy(4, 5), 1.5),
        lambda r: (r.grid_xy(4, 5), 1.0),  # von Neumann: hops are Manhattan distances
    ],
    ids=["line", "grid-moore", "grid-4"],
)
def test_share_hop_count_is_bfs_distance_one_hop_per_round(ref, make):
    pos, radius = make(ref)
    hops = ref.bfs_hops(ref.adjacency(pos, radius), np.arange(len(pos)) == 0)
    rounds = int(hops.max()) + 2
    h = Network(pos, radius).run(hop_program(0), rounds, history=True).history
    for r in range(rounds):
        # share propagates one hop per round: after round r every device within r hops knows
        want = np.where(hops <= r, hops, np.inf)
        np.testing.assert_array_equal(h[r, 0], want, err_msg=f"round {r}")


def test_share_hop_count_on_random_network_with_unreachable_devices(ref):
    net = Network.random(30, 22.0, box=(100.0, 100.0), seed=5)
    pos = net.positions[0]
    adj = ref.adjacency(pos, 22.0)
    src = np.arange(30) % 11 == 0
    hops = ref.bfs_hops(adj, src)
    assert np.isinf(hops).any() and (hops > 2).any()  # the test is not vacuous

    def program():
        s = (mid() % 11) == 0
        return share(np.inf, lambda d: mux(s, 0.0, (d + 1.0).min(include_self=False)))

    out = net.run(program, 32).outputs
    np.testing.assert_array_equal(out[0], hops)


def test_rep_nbr_gradient_is_one_round_slower_per_hop(ref):
    pos = ref.grid_xy(1, 6)
    hops = ref.bfs_hops(ref.adjacency(pos, 1.5), np.arange(6) == 0)

    def program():
        src = mid() == 0
        return rep(np.inf, lambda d: mux(src, 0.0, (nbr(d) + 1.0).min(include_self=False)))

    h = Network(pos, 1.5).run(program, 12, history=True).history
    for r in range(12):
        np.testing.assert_array_equal(h[r, 0], np.where(2 * hops <= r, hops, np.inf))


def test_share_self_slot_is_previous_value_neighbours_their_last_share(line4):
    def program():
        def f(v):
            c, _, _ = v
            return (c.local + 1.0, c.local, c.max(include_self=False))

        return share((0.0, -1.0, -1.0), f)

    h = line4.run(program, 4, history=True).history
    for r in range(4):
        np.testing.assert_array_equal(h[0][r, 0], np.full(4, r + 1.0))
        np.testing.assert_array_equal(h[1][r, 0], np.full(4, float(r)))  # own previous value
        want_nbr = -np.inf if r == 0 else float(r)  # nothing received in the first round
        np.testing.assert_array_equal(h[2][r, 0], np.full(4, want_nbr))


def test_share_sums_neighbours_last_values(ref):
    pos = ref.grid_xy(2, 3)
    adj = ref.adjacency(pos, 1.5).astype(float)
    ids = np.arange(6, dtype=float)

    def program():
        return share(mid() * 1.0, lambda v: v.sum(include_self=False) + mid())

    h = Network(pos, 1.5).run(program, 4, history=True).history
    sent = None  # nothing received in the first round
    for r in range(4):
        x = (adj @ sent if sent is not None else 0.0) + ids
        sent = x
        np.testing.assert_allclose(h[r, 0], x)


# -- nbr --------------------------------------------------------------------------------------


def test_nbr_self_slot_is_current_value_neighbours_last_round(ref):
    pos = ref.grid_xy(2, 3)
    deg = ref.adjacency(pos, 1.5).sum(axis=1)

    def program():
        c = rep(0, lambda n: n + 1)
        nb = nbr(c)
        return nb.local, nb.min(include_self=False), nb.max(include_self=False), nb.count(False)

    own, lo, hi, cnt = Network(pos, 1.5).run(program, 4, history=True).history
    big = np.iinfo(np.int64)
    for r in range(4):
        np.testing.assert_array_equal(own[r, 0], np.full(6, r + 1))  # this round's value
        if r == 0:
            np.testing.assert_array_equal(cnt[r, 0], 0)  # nothing received yet
            np.testing.assert_array_equal(lo[r, 0], big.max)
            np.testing.assert_array_equal(hi[r, 0], big.min)
        else:
            np.testing.assert_array_equal(cnt[r, 0], deg)
            np.testing.assert_array_equal(lo[r, 0], np.full(6, r))  # last round's value
            np.testing.assert_array_equal(hi[r, 0], np.full(6, r))


def test_nbr_of_tuple_and_neighbour_ids(ref):
    pos = ref.grid_xy(3, 3)
    adj = ref.adjacency(pos, 1.5)

    def program():
        a, b = nbr((mid(), mid() * 2.0))
        return (a * 0 + 1).sum(include_self=False), (b - 2.0 * a).sum(), (a == mid()).count()

    cnt, zero, selfs = Network(pos, 1.5).run(program, 2).outputs
    np.testing.assert_array_equal(cnt[0], adj.sum(axis=1))
    np.testing.assert_array_equal(zero[0], 0.0)
    np.testing.assert_array_equal(selfs[0], adj.sum(axis=1) + 1)


# -- time -------------------------------------------------------------------------------------


def test_delta_time_and_timestamp_in_sync_rounds(line4):
    h = line4.run(lambda: (delta_time(), timestamp()), 5, history=True, dt=0.25).history
    np.testing.assert_array_equal(h[0][:, 0], np.full((5, 4), 0.25))
    np.testing.assert_allclose(h[1][:, 0], np.repeat(0.25 * np.arange(5)[:, None], 4, axis=1))


def firing_from_counts(counts: np.ndarray) -> np.ndarray:
    """Which devices fired each round, read off a rep counter's history (R, B, N)."""
    prev = np.concatenate([np.zeros_like(counts[:1]), counts[:-1]])
    return counts != prev


def expected_clock(fire: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Independent reference: (delta_time, timestamp) outputs, held while a device sleeps."""
    r_, b_, n_ = fire.shape
    dts = np.zeros(fire.shape)
    ts = np.zeros(fire.shape)
    for b in range(b_):
        for n in range(n_):
            last = None
            out_dt, out_t = 0.0, 0.0
            for r in range(r_):
                if fire[r, b, n]:
                    out_dt = dt if last is None else (r - last) * dt
                    out_t = r * dt
                    last = r
                dts[r, b, n], ts[r, b, n] = out_dt, out_t
    return dts, ts


def test_delta_time_under_random_schedule_is_time_since_own_last_firing(grid34):
    def program():
        return rep(0, lambda n: n + 1), delta_time(), timestamp()

    cnt, dts, ts = grid34.run(
        program, 30, schedule="random", seed=11, history=True, dt=0.5, fire_probability=0.4
    ).history
    fire = firing_from_counts(cnt)
    assert 0.2 < fire.mean() < 0.6
    assert (~fire).any(axis=0).all()  # every device skipped some round
    want_dt, want_t = expected_clock(fire, 0.5)
    np.testing.assert_allclose(dts, want_dt)
    np.testing.assert_allclose(ts, want_t)
    assert (want_dt > 0.5).any()  # some gaps longer than one round were measured


def test_explicit_schedule_commits_only_firing_devices(line4):
    rng = np.random.default_rng(3)
    mask = rng.random((8, 1, 4)) < 0.5
    mask[0] = True

    def program():
        return rep(0, lambda n: n + 1), delta_time()

    cnt, dts = line4.run(program, 8, schedule=mask, history=True).history
    np.testing.assert_array_equal(cnt, np.cumsum(mask, axis=0))
    want_dt, _ = expected_clock(mask, 1.0)
    np.testing.assert_allclose(dts, want_dt)


def test_neighbour_values_are_held_while_neighbour_sleeps(line4):
    # device 1 sleeps in rounds 2..4: its neighbours keep reading its last export
    mask = np.ones((7, 1, 4), dtype=bool)
    mask[2:5, 0, 1] = False

    def program():
        c = rep(0, lambda n: n + 1)
        return nbr(c).max(include_self=False)

    h = line4.run(program, 7, schedule=mask, history=True).history
    # device 0's only neighbour is device 1; device 1 exported count 2 in round 1 and, after
    # sleeping, count 3 in round 5 (read by device 0 in round 6)
    np.testing.assert_array_equal(h[:, 0, 0], [np.iinfo(np.int64).min, 1, 2, 2, 2, 2, 3])


# -- sensors and ids ---------------------------------------------------------------------------


def test_sense_with_per_device_and_per_replica_sensors(ref):
    pos = ref.grid_xy(1, 3)
    net = Network(np.broadcast_to(pos, (2, 3, 3)), 1.5)
    temp = np.array([1.0, 2.0, 3.0], dtype=np.float32)
    wind = np.arange(2 * 3 * 3, dtype=float).reshape(2, 3, 3)
    flag = np.array([[True, False, True], [False, False, True]])

    def program():
        return sense("temp") * 2.0, sense("wind"), sense("flag"), sense("position")

    t, w, f, p = net.run(program, 1, sensors={"temp": temp, "wind": wind, "flag": flag}).outputs
    assert t.dtype == np.float64
    np.testing.assert_array_equal(t, np.broadcast_to(2.0 * temp.astype(float), (2, 3)))
    np.testing.assert_array_equal(w, wind)
    np.testing.assert_array_equal(f, flag)
    np.testing.assert_array_equal(p, np.broadcast_to(pos, (2, 3, 3)))


def test_sense_drives_a_computation(ref):
    pos = ref.grid_xy(2, 3)
    src = np.array([False, False, False, False, False, True])
    hops = ref.bfs_hops(ref.adjacency(pos, 1.5), src)

    def program():
        s = sense("source")
        return share(np.inf, lambda d: mux(s, 0.0, (d + 1.0).min(include_self=False)))

    out = Network(pos, 1.5).run(program, 5, sensors={"source": src}).outputs
    np.testing.assert_array_equal(out[0], hops)


def test_mid_is_the_device_index_in_every_replica():
    net = Network.grid(2, 3, replicas=3)
    out = net.run(lambda: mid(), 1).outputs
    assert out.dtype == np.int64
    np.testing.assert_array_equal(out, np.broadcast_to(np.arange(6), (3, 6)))


def test_replicas_run_independently():
    pos = np.zeros((2, 4, 3))
    pos[0, :, 0] = [0, 1, 2, 3]  # replica 0: a connected line
    pos[1, :, 0] = [0, 5, 10, 15]  # replica 1: nobody in range
    out = Network(pos, 1.5).run(hop_program(0), 6).outputs
    np.testing.assert_array_equal(out, [[0, 1, 2, 3], [0, np.inf, np.inf, np.inf]])
