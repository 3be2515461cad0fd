"""The scalable slot allocation (``tree_ranked``): distinct slots, backends, self-stabilisation,
re-forming after failures, and rank stability on a moving swarm."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from macroswarm.core import ZERO, mid, mux
from macroswarm.core.state import Sent
from macroswarm.scenarios import get
from macroswarm.sim import Network, Simulation
from macroswarm.swarm.pattern import (
    TreeRanked,
    VShape,
    formation,
    formation_potential,
    stable_ranks,
    tree_ranked,
    tree_ranks,
)

SETTLE, RECHECK = 5.0, 5.0


def ranking_program(leader_id: int = 0, keep_order: bool = False, order: str = "chain"):
    def program():
        lead = mid() == leader_id
        pot = formation_potential(lead)
        follower = ~lead & (pot < np.inf)
        live, _, _ = tree_ranks(pot, follower)
        rank, n = stable_ranks(
            pot, lead, follower, SETTLE, recheck=RECHECK, keep_order=keep_order, order=order
        )
        return {"rank": rank, "n": n, "live": live, "hops": pot}

    return program


def connected_network(n: int, seed: int, radius: float = 30.0, replicas: int = 1) -> Network:
    """A random connected unit-disk graph: device i lands within 0.9·radius of an earlier one."""
    rng = np.random.default_rng(seed)
    pos = np.zeros((n, 2))
    for i in range(1, n):
        j = rng.integers(0, i)
        a, r = rng.uniform(0, 2 * np.pi), rng.uniform(0.2, 0.9) * radius
        pos[i] = pos[j] + r * np.array([np.cos(a), np.sin(a)])
    return Network(np.broadcast_to(pos, (replicas, n, 2)), radius)


def hop_diameter(net: Network) -> float:
    """Largest finite hop distance from device 0 (BFS on the unit-disk graph); inf if split."""
    idx, valid = net.idx[0], net.valid[0]
    n = idx.shape[0]
    d = np.full(n, np.inf)
    d[0] = 0
    frontier = [0]
    while frontier:
        nxt = []
        for u in frontier:
            for v in idx[u, 1:][valid[u, 1:]]:
                if d[v] == np.inf:
                    d[v] = d[u] + 1
                    nxt.append(int(v))
        frontier = nxt
    return float(d.max())


def assert_permutation(rank: np.ndarray, n: np.ndarray, followers: np.ndarray) -> None:
    """Every follower holds a distinct rank of 0..m-1 (m = number of followers), n = m."""
    m = int(followers.sum())
    assert sorted(rank[followers].tolist()) == list(range(m))
    assert (n[followers] == m).all()
    assert (rank[~followers] == -1).all()


@settings(max_examples=12, deadline=None)
@given(n=st.integers(2, 16), seed=st.integers(0, 10_000))
def test_distinct_slots_on_random_connected_graphs(n: int, seed: int) -> None:
    net = connected_network(n, seed)
    d = hop_diameter(net)
    assert np.isfinite(d)
    rounds = int(10 * d + 10)
    out = net.run(ranking_program(0), rounds).outputs
    followers = np.arange(n) != 0
    assert_permutation(out["rank"][0], out["n"][0], followers)
    # the live pre-order ranks, before freezing, are a permutation as well
    assert sorted(out["live"][0][followers].tolist()) == list(range(n - 1))


@pytest.mark.parametrize(
    ("keep_order", "order"), [(False, "chain"), (True, "chain"), (True, "halves")]
)
def test_numpy_equals_jax(keep_order: bool, order: str) -> None:
    net = connected_network(30, 3, replicas=2)
    prog = ranking_program(5, keep_order, order)
    a = net.run(prog, 60, backend="numpy").outputs
    b = net.run(prog, 60, backend="jax").outputs
    for k in ("rank", "n", "live"):
        np.testing.assert_array_equal(a[k], b[k])


def _corrupt(state, rng: np.random.Generator, n: int):
    """``state`` (a NetworkState) with random values of the right dtype in every stored and
    exported leaf."""

    def garble(a: np.ndarray) -> np.ndarray:
        a = np.asarray(a)
        if a.dtype == bool:
            return rng.random(a.shape) < 0.5
        if np.issubdtype(a.dtype, np.integer):
            return rng.integers(-3, n + 3, size=a.shape).astype(a.dtype)
        return rng.uniform(-5.0, 60.0, size=a.shape).astype(a.dtype)

    stored = {p: e._replace(v=tuple(garble(v) for v in e.v)) for p, e in state.state.items()}
    export = {
        p: Sent(tuple(garble(v) for v in leaves), dom) for p, (leaves, dom) in state.export.items()
    }
    return dataclasses.replace(state, state=stored, export=export)


@pytest.mark.parametrize(
    ("seed", "keep_order", "order"),
    [(0, False, "chain"), (1, False, "chain"), (2, False, "chain"), (0, True, "chain"),
     (1, True, "halves")],
)  # fmt: skip
def test_converges_from_corrupted_state_within_a_diameter_bound(seed, keep_order, order) -> None:
    net = connected_network(25, seed + 20)
    d = hop_diameter(net)
    assert np.isfinite(d)
    prog = ranking_program(0, keep_order, order)
    first = net.run(prog, int(10 * d + 10))
    rng = np.random.default_rng(seed)
    state = _corrupt(first.state, rng, 25)
    # the bound: the gradient (D), sizes and live ranks (2D), the freeze check and broadcast
    # (2D), latching and the go (2D), plus the hysteresis a corrupted freeze may hold
    # (settle + recheck, at most twice: a corrupted epoch, then its redo)
    bound = int(10 * d + 2 * (SETTLE + RECHECK) + 10)
    if keep_order:  # plus the wait for compacted ranks (none come on a random graph)
        bound += int(SETTLE + 4 * d)
    out = net.run(prog, bound, state=state).outputs
    assert_permutation(out["rank"][0], out["n"][0], np.arange(25) != 0)


def _ranks_of(offsets: np.ndarray, shape, n: int) -> np.ndarray:
    """The rank of each slot offset ``(m, 3)`` in ``shape`` for ``n`` followers (a static
    leader heads north); asserts every offset is one of the shape's slots."""
    want = shape(np.arange(n), n, np.array([0.0, 1.0, 0.0]), np)
    d = np.linalg.norm(offsets[:, None, :] - want[None], axis=-1)
    assert (d.min(axis=1) < 1e-6).all()
    return d.argmin(axis=1)


@pytest.mark.parametrize("scenario", ["v-shape-large", "line-large"])
def test_reforms_after_30_percent_failures_keeping_the_order(scenario: str) -> None:
    """25 drones (formed by about 160 s), 30 % removed at 250 s once formed: the survivors
    take exactly the shape's slots for their number, each arm's in its old order
    (``keep_order``: each arm compacted on its own, the longer arm's surplus at the other's
    tip), and move less than when the new tree is ranked afresh."""
    from macroswarm.swarm.pattern import Line

    n, fail_at = 25, 250.0
    k = n - 1  # followers

    def run(keep_order: bool):
        sc = get(scenario)
        p = sc.resolve({"n": n, "record_every": 10.0, "settle": 20.0, "keep_order": keep_order})
        p.update(seed=0, replicas=1, backend="numpy", failure_fraction=0.3, failure_at=fail_at)
        sim, run = sc.build(p)
        return p, sim.run(fail_at + 170.0, **run)

    p, res = run(True)
    in_slot = np.asarray(res.metrics["in_slot"])[:, 0]
    times = np.asarray(res.times)
    formed = times == fail_at - 10.0
    assert in_slot[formed][0] >= 0.95  # formed before the failures
    assert in_slot[-1] >= 0.95  # re-formed after
    # `placed`: nobody has a slot before the first go, everyone once formed, and a follower
    # in its slot has one
    placed = np.asarray(res.metrics["placed"])[:, 0]
    assert placed[0] == 0.0 and placed[formed][0] == 1.0 and placed[-1] == 1.0
    assert (in_slot <= placed).all()
    # the slots are those of the shape for the number of alive followers
    alive = np.asarray(res.alive)[-1, 0]
    lead = np.asarray(res.outputs["leader"])[-1, 0]
    survivors = alive & ~lead
    offsets = np.asarray(res.outputs["offset"])[:, 0]
    off, before = offsets[-1][survivors], offsets[formed][0][survivors]
    m = off.shape[0]
    assert abs(m - 0.7 * k) <= 1
    if scenario == "v-shape-large":
        shape = VShape(p["spacing"], math.radians(p["opening"]), p["arms"])
    else:
        shape = Line(p["spacing"])
    new, old = _ranks_of(off, shape, m), _ranks_of(before, shape, k)
    assert sorted(new.tolist()) == list(range(m))
    # in their old order along the chain from one tip through the leader to the other,
    # cut in halves again for their number: only beside the leader does anyone change arms
    from macroswarm.swarm.pattern import along_halves, halves_of

    place = along_halves(old, k)
    np.testing.assert_array_equal(new, halves_of(np.argsort(np.argsort(place)), m))
    moved = np.linalg.norm(off - before, axis=-1)
    _, fresh = run(False)
    f_off = np.asarray(fresh.outputs["offset"])[:, 0]
    f_moved = np.linalg.norm(f_off[-1][survivors] - f_off[formed][0][survivors], axis=-1)
    assert np.median(moved) < 0.7 * np.median(f_moved), (np.median(moved), np.median(f_moved))


def _large_run(scenario: str, duration: float, **over):
    sc = get(scenario)
    p = sc.resolve({"n": 49, "record_every": 10.0, **over})
    p.update(seed=0, replicas=1, backend="numpy")
    sim, run = sc.build(p)
    return p, sim.run(duration, **run)


def test_ring_wider_than_the_range_stays_in_reach_and_reforms_after_failures() -> None:
    """``circle-large`` at 49 drones (the fewest whose 30-m-spaced ring, 234 m in radius, is
    wider than the 200 m range; formed by about 220 s): with the leader on the ring (the
    default) nobody is cut off, and after 30 % of the drones fail (at 300 s; re-formed within
    about 50 s) the survivors take exactly the ring's slots for their number; with the leader
    at the centre the formed circle is out of its reach and every follower ends ``lost``."""
    from macroswarm.swarm.pattern import Circle

    fail_at = 300.0
    p, res = _large_run("circle-large", fail_at + 120.0, failure_fraction=0.3, failure_at=fail_at)
    assert p["n"] * p["spacing"] / (2 * math.pi) > 200.0
    times = np.asarray(res.times)
    formed = times == fail_at - 10.0
    in_slot = np.asarray(res.metrics["in_slot"])[:, 0]
    lost = np.asarray(res.metrics["lost"])[:, 0]
    assert in_slot[formed][0] >= 0.95 and lost[formed][0] == 0
    assert in_slot[-1] >= 0.95 and lost[-1] == 0
    alive = np.asarray(res.alive)[-1, 0]
    lead = np.asarray(res.outputs["leader"])[-1, 0]
    off = np.asarray(res.outputs["offset"])[-1, 0][alive & ~lead]
    m = off.shape[0]
    assert abs(m - 0.7 * 48) <= 1
    ring = Circle(p["n"] * p["spacing"] / (2 * math.pi), anchor="rim")
    want = ring(np.arange(m), m, np.array([0.0, 1.0, 0.0]), np)
    key = lambda a: np.lexsort((np.round(a[:, 1], 3), np.round(a[:, 0], 3)))  # noqa: E731
    np.testing.assert_allclose(off[key(off)], want[key(want)], atol=1e-6)
    # the survivors kept their order around the ring (TreeRanked(keep_order=True)): each
    # moved at most a few slots, not across the 468-m-wide ring (fresh tree ranks: up to 434 m)
    before = np.asarray(res.outputs["offset"])[formed][0, 0][alive & ~lead]
    moved = np.linalg.norm(off - before, axis=-1)
    assert moved.max() < 100.0, moved.max()

    _, centred = _large_run("circle-large", 300.0, anchor="centre")
    alive = np.asarray(centred.alive)[-1, 0]
    assert np.asarray(centred.metrics["lost"])[-1, 0] == alive.sum() - 1  # every follower


def _ring(n: int, spacing: float = 30.0, start: int = 0):
    """``n`` devices ``spacing`` m apart on a circle, device ``(start + i) % n`` at step ``i``."""
    a = 2 * np.pi * ((np.arange(n) - start) % n) / n
    r = n * spacing / (2 * np.pi)
    return np.stack([r * np.sin(a), r * np.cos(a), 0 * a], axis=1)


def _held(n: int, seed: int, start: int = 0) -> np.ndarray:
    """Increasing ranks with gaps along the ring from device ``start``; about a fifth hold
    none, never three in a row (every holder's predecessor within 90 m)."""
    rng = np.random.default_rng(seed)
    along = np.cumsum(rng.integers(1, 3, n)) - 1
    drop = rng.random(n) < 0.2
    for i in range(2, n):
        drop[i] &= not (drop[i - 1] and drop[i - 2])
    held = np.where(drop, -1, along)
    out = np.empty(n, np.int64)
    out[(np.arange(n) + start) % n] = held
    return out


def _order_statistic(held: np.ndarray) -> np.ndarray:
    """The exact answer: each holder's place among the holders (−1 elsewhere)."""
    out = np.full(held.shape, -1)
    h = np.flatnonzero(held >= 0)
    out[h[np.argsort(held[h], kind="stable")]] = np.arange(h.size)
    return out


@pytest.mark.parametrize("backend", ["numpy", "jax"])
@pytest.mark.parametrize(("seed", "start"), [(1, 0), (2, 17), (3, 41)])
def test_compact_ranks_are_the_holders_order_on_a_ring(backend, seed, start) -> None:
    """Across the ring's closure too (the highest ranks are in range of the lowest): within
    one round per hop of a range's length along the ring (range 100 m: ~3 devices a hop)."""
    from macroswarm.core import sense
    from macroswarm.swarm.pattern import compact_ranks

    n = 60
    held = _held(n, seed, start)
    net = Network(_ring(n, start=start)[None], 100.0)
    prog = lambda: {"c": compact_ranks(sense("held"), mid() >= 0)}  # noqa: E731
    out = net.run(prog, rounds=n // 3 + 4, sensors={"held": held[None]}, backend=backend)
    np.testing.assert_array_equal(np.asarray(out.outputs["c"])[0], _order_statistic(held))


@pytest.mark.parametrize("opening", [0.0, math.pi / 3, math.pi / 2, math.pi])
@pytest.mark.parametrize("n", [1, 2, 7, 12])
def test_halves_lie_along_one_chain_through_the_leader(opening: float, n: int) -> None:
    """``along_halves`` numbers a two-armed shape's slots along one chain (first arm's tip,
    ..., its front, the second's front, ..., its tip): consecutive places are one spacing
    apart, or the two fronts flanking the leader; ``halves_of`` is its inverse."""
    from macroswarm.swarm.pattern import Line, along_halves, halves_of

    rank = np.arange(n)
    place = along_halves(rank, n)
    assert sorted(place.tolist()) == list(range(n))
    np.testing.assert_array_equal(halves_of(place, n), rank)
    assert (along_halves(np.array([-1]), n) == -1).all()
    for shape in (VShape(30.0, opening), Line(30.0)):
        slots = shape(rank, n, np.array([0.0, 1.0, 0.0]), np)[np.argsort(place)]
        gaps = np.linalg.norm(np.diff(slots, axis=0), axis=-1)
        fronts = 60.0 * math.sin(opening / 2) if isinstance(shape, VShape) else 60.0
        assert (gaps <= max(30.0, fronts) + 1e-9).all(), gaps
        # it starts at the first arm's tip: the farthest of that arm from the leader
        d = np.linalg.norm(slots, axis=-1)
        assert d[0] == d[: (n + 1) // 2].max()


def test_keep_order_refuses_a_v_with_alternating_arms() -> None:
    """Its consecutive ranks lie on opposite arms: no order to keep, said at once."""
    v = VShape(30.0, math.pi / 2, arms="alternating")
    assert v.rank_order == "alternating"
    assert VShape(30.0, math.pi / 2).rank_order == "halves"

    def prog():
        return formation(mid() == 0, v, 1.0, allocation=TreeRanked(keep_order=True)).velocity

    with pytest.raises(ValueError, match="arms='halves'"):
        Network(np.zeros((1, 3, 3)), 1.0).run(prog, 1)
    with pytest.raises(ValueError, match="order must be one of"):
        Network(np.zeros((1, 3, 3)), 1.0).run(
            lambda: stable_ranks(mid() * 0.0, mid() == 0, mid() > 0, order="spiral")[0], 1
        )
    # without keep_order the alternating V is ranked afresh, as before
    Network(np.zeros((1, 3, 3)), 1.0).run(
        lambda: formation(mid() == 0, v, 1.0, allocation=tree_ranked).velocity, 1
    )


def test_compact_ranks_start_afresh_for_a_new_tag() -> None:
    """Counts left from other ranks (or garbage) under the old tag are not read under a new
    one: the same bound as from scratch. Under the old tag, stale counts above the truth linger
    (the largest candidate wins), which is what the tag is for."""
    from macroswarm.core import sense
    from macroswarm.swarm.pattern import compact_ranks

    n = 60
    held = _held(n, 5)
    net = Network(_ring(n)[None], 100.0)
    prog = lambda: {"c": compact_ranks(sense("held"), mid() >= 0, sense("tag"))}  # noqa: E731
    full = np.arange(n)[None]  # everyone held a rank before: counts up to n-1
    zero, one = np.zeros((1, n), np.int64), np.ones((1, n), np.int64)
    first = net.run(prog, rounds=40, sensors={"held": full, "tag": zero})
    want = _order_statistic(held)
    stale = net.run(
        prog, rounds=n // 3 + 4, state=first.state, sensors={"held": held[None], "tag": zero}
    )
    assert not np.array_equal(np.asarray(stale.outputs["c"])[0], want)
    fresh = net.run(
        prog, rounds=n // 3 + 4, state=first.state, sensors={"held": held[None], "tag": one}
    )
    np.testing.assert_array_equal(np.asarray(fresh.outputs["c"])[0], want)


def test_compact_ranks_are_not_a_permutation_where_the_order_leaves_the_range() -> None:
    """A line whose rank ``k`` sits at place ``7k mod 20``: consecutive ranks are 90 m or more
    apart, beyond the 80 m range, the counts miss holders, and the result is not ``0 .. m-1``
    (the allocation's permutation check then falls back to fresh tree ranks)."""
    from macroswarm.core import sense
    from macroswarm.swarm.pattern import compact_ranks

    n = 20
    pos = np.stack([np.arange(n) * 30.0, np.zeros(n), np.zeros(n)], axis=1)
    held = np.empty(n, np.int64)
    held[(7 * np.arange(n)) % n] = np.arange(n)
    net = Network(pos[None], 80.0)
    prog = lambda: {"c": compact_ranks(sense("held"), mid() >= 0)}  # noqa: E731
    c = np.asarray(net.run(prog, rounds=40, sensors={"held": held[None]}).outputs["c"])[0]
    assert sorted(c.tolist()) != list(range(n))
    assert (c <= _order_statistic(held)).all()  # never above the truth


def test_large_v_keeps_up_with_a_moving_leader() -> None:
    """``v-shape-large`` with its leader flying at 2 m/s: every follower within ε of its slot
    over the last 200 s (``leader − me`` advanced by the leader's velocity too; without it the
    followers lagged a round's flight a hop behind: in_slot 0.04, slot error 5.2 m at 49
    drones). 25 drones, formed by about 180 s: arms of 360 m, two hops of the 200 m range."""
    p, res = _large_run("v-shape-large", 450.0, n=25, leader_speed=2.0)
    in_slot = np.asarray(res.metrics["in_slot"])[:, 0]
    assert in_slot[-20:].min() >= 0.95
    assert np.asarray(res.metrics["slot_error"])[-1, 0] < 1.0


def _slot_changes(rank: np.ndarray) -> np.ndarray:
    """``(N,)`` how often each device's rank changed once it had one (``rank``: ``(T, N)``;
    99 for a device that never had one)."""
    out = []
    for j in range(rank.shape[1]):
        got = rank[:, j][rank[:, j] >= 0]
        out.append(int((np.diff(got) != 0).sum()) if got.size else 99)
    return np.array(out)


def test_ranks_settle_on_a_moving_swarm() -> None:
    """The leader flies at 2 m/s while the V forms (by about 275 s; then it flies formed):
    count every follower's slot changes once it has its first slot."""
    from macroswarm.scenarios._formation_large import lattice

    pos, lid = lattice(49, 150.0, 12.5, 0)

    def program():
        lead = mid() == lid
        vel = mux(lead, np.array([0.0, 2.0, 0.0]), ZERO)
        s = formation(
            lead, VShape(30.0, math.pi / 2), 1.0, vel, allocation=tree_ranked, max_speed=5.5
        )
        return {"velocity": s.velocity, "rank": s.rank, "offset": s.offset, "leader": lead}

    sim = Simulation(program, pos, radius=200.0, max_speed=5.5)
    res = sim.run(450.0, record_every=1.0, record=("rank", "offset", "leader"))
    rank = np.asarray(res.outputs["rank"])[:, 0]  # (T, N)
    followers = np.arange(49) != lid
    r = rank[:, followers]
    changes = _slot_changes(r)
    assert (rank[-1, followers] >= 0).all()
    assert sorted(rank[-1, followers].tolist()) == list(range(48))
    assert changes.max() <= 1, changes
    # and the V formed around the moving leader
    p = np.asarray(res.positions)[-1, 0]
    off = np.asarray(res.outputs["offset"])[-1, 0]
    err = np.linalg.norm(p - p[lid] - off, axis=-1)[followers]
    assert (err <= 2.0).mean() >= 0.95


def _run_phases(layout_at, rounds: int, replicas: int) -> np.ndarray:
    """Ranks ``(rounds, B, N)`` of :func:`ranking_program` when replica ``b`` sits at
    ``layout_at(t, b)`` (``(N, 2)`` metres) in round ``t``, radius 30 m."""
    prog, state, ranks = ranking_program(0), None, []
    for t in range(rounds):
        pos = np.stack([layout_at(t, b) for b in range(replicas)])
        r = Network(pos, 30.0, capacity=6).run(prog, 1, state=state)
        state = r.state
        ranks.append(r.outputs["rank"])
    return np.array(ranks)


def test_a_follower_cut_off_while_the_go_spreads_still_takes_its_slot() -> None:
    """Leader 0; followers 1, 2 (the first branch: ranks 0, 1) and a path 3..12. The pair
    {1, 2} is cut off for settle + 6 s, starting at round k, around the time the leader's go
    spreads; the epoch expires meanwhile (its count is short), and the pair comes back under
    device 4, where the tree's live ranks differ from the frozen ones. Whenever the cut
    falls, nobody may change slot and the final slots are a permutation (measured before
    the fix: for k = 47, 48 the pair had missed the go, held no slot, and the next freeze
    re-ranked every follower)."""
    a = np.zeros((13, 2))
    a[1], a[2] = [-20.0, 0.0], [-40.0, 0.0]
    a[3:, 0] = 20.0 * np.arange(1, 11)
    gone, back = a.copy(), a.copy()
    gone[1], gone[2] = [-1000.0, 0.0], [-1020.0, 0.0]  # a connected pair, far away
    back[1], back[2] = [40.0, 25.0], [40.0, 50.0]  # under device 4
    ks = np.arange(30, 60)
    cut = int(SETTLE) + 6

    def layout(t: int, b: int) -> np.ndarray:
        k = ks[b]
        return a if t < k else gone if t < k + cut else back

    ranks = _run_phases(layout, 200, len(ks))
    followers = np.arange(13) != 0
    for b, k in enumerate(ks):
        final = ranks[-1, b]
        assert sorted(final[followers].tolist()) == list(range(12)), (k, final)
        assert _slot_changes(ranks[:, b, followers]).max() == 0, k


def test_a_round_without_neighbours_does_not_unlatch() -> None:
    """Follower 3 (a leaf) has no neighbour for 2 rounds, then comes back elsewhere in the
    tree (its live rank is then another's slot): it keeps its slot and nobody changes slot
    (before the fix it re-latched its new live rank, a collision, and the swarm re-ranked)."""
    base = np.array([[0, 0], [20, 0], [40, 0], [60, 0], [-20, 0], [-40, 0], [-60, 0]], float)
    alone, moved = base.copy(), base.copy()
    alone[3] = [1000.0, 0.0]
    moved[3] = [-40.0, 25.0]  # under device 5

    def layout(t: int, b: int) -> np.ndarray:
        return base if t < 80 else alone if t < 82 else moved

    ranks = _run_phases(layout, 150, 1)[:, 0]
    assert sorted(ranks[-1, 1:].tolist()) == list(range(6))
    assert (ranks[-1] == ranks[79]).all()
    assert _slot_changes(ranks[:, 1:]).max() == 0


def test_tree_ranked_validates_its_arguments() -> None:
    with pytest.raises(ValueError, match="settle"):
        TreeRanked(settle=-1.0)
    with pytest.raises(ValueError, match="width"):
        TreeRanked(width=0)
    with pytest.raises(TypeError, match="ranks"):
        tree_ranked(None, None, None, np)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_tree_allocation_runs_on_a_lone_leader_without_neighbour_slots(backend: str) -> None:
    """One device: the neighbour capacity is 1 (no slot besides itself); the leader has no
    follower and no rank (reading the parent's message must not need a neighbour slot)."""
    net = Network(np.zeros((1, 3)), 10.0)

    def program():
        st = formation(mid() == 0, VShape(30.0, math.pi / 2), 1.0, allocation=tree_ranked)
        return st.rank, st.velocity

    rank, vel = net.run(program, rounds=3, backend=backend).outputs
    np.testing.assert_array_equal(np.asarray(rank), [[-1]])
    np.testing.assert_array_equal(np.asarray(vel), np.zeros((1, 1, 3)))


KEEP_N, KEEP_FAIL_AT = 25, 200.0
"""The re-ranking tests' swarm: 25 drones, ranked by about 35 s and formed by about 180 s;
failures at 200 s, re-ranked within about 45 s."""


def _keep_order_sim(replicas: int, seed: int, fractions: list[float]) -> Simulation:
    from macroswarm.scenarios._formation_large import lattice
    from macroswarm.sim import Failures

    sc = get("v-shape-large")
    p = sc.resolve({"n": KEEP_N})
    pos, leader = lattice(KEEP_N, p["step"], p["jitter"], 0)
    v = VShape(30.0, math.pi / 2)
    alloc = TreeRanked(10.0, keep_order=True)

    def program():
        st = formation(mid() == leader, v, 1.0, allocation=alloc, max_speed=5.5)
        return {"velocity": st.velocity, "rank": st.rank, "size": st.size}

    return Simulation(
        program,
        pos,
        replicas=replicas,
        seed=seed,
        radius=200.0,
        dt=1.0,
        max_speed=5.5,
        failures=Failures(fraction=fractions, at=KEEP_FAIL_AT, protected=[leader]),
    )


def test_a_replica_re_ranking_alone_or_beside_others_is_bit_identical() -> None:
    """The compaction's O(K²) work is skipped in rounds where no device of the batch reads it
    (a batch-wide branch): a replica whose V stays formed (no failures) computes it only
    while a replica beside it re-ranks, and a replica re-ranking while the others rest; each
    must give what it gives alone."""
    fractions = [0.3, 0.0, 0.3]
    duration = KEEP_FAIL_AT + 100.0
    batch = _keep_order_sim(3, 100, fractions).run(duration, record=("rank", "size"))
    # the failing replicas re-ranked for their survivors, the other kept all its followers
    placed = batch.alive[-1] & (batch.outputs["rank"][-1] >= 0)
    size = batch.outputs["size"][-1]
    followers = KEEP_N - 1
    assert set(size[0][placed[0]]) == {placed[0].sum()} and placed[0].sum() < 0.8 * followers
    assert set(size[1][placed[1]]) == {followers}
    for b in (0, 1):
        alone = _keep_order_sim(1, 100 + b, fractions[b : b + 1]).run(
            duration, record=("rank", "size")
        )
        assert np.array_equal(batch.positions[:, b], alone.positions[:, 0])
        for k in ("rank", "size"):
            assert np.array_equal(batch.outputs[k][:, b], alone.outputs[k][:, 0]), k
