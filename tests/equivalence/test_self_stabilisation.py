"""Self-stabilisation: from any corrupted state the blocks reach the same limit as from a
clean start, within a number of rounds tied to the graph.

The corrupted state is the runner state of ``Network.initial_state`` with every ``rep`` /
``share`` state alive, every export visible, and every value replaced by junk: floats uniform
in ``[0, 3 * diameter]`` with some ``0``, some huge and some ``+inf``; ints and bools random.

Bounds (synchronous rounds). Corrupted values below the truth rise by at least the shortest
edge ``w_min`` per round (values above it are replaced along the shortest paths), so the
gradient is exact after ``T_g = max(L_g, ceil(D_max / w_min)) + 2`` rounds, where ``L_g`` is
the longest shortest-path chain in hops and ``D_max`` the largest distance. The graphs keep a
minimum separation of ``0.3 * radius`` between devices, so ``T_g <= ceil(D / 0.3) + 2`` for the
hop diameter ``D`` (asserted). G (broadcast, vector to the source) follows its chains afterwards:
``T_g + L_g + 1``; C needs stable parents, then its parent chains: ``T_g + L_c + 3``.
With the random schedule (each device fires with probability p per round) the bounds are
scaled by ``2 / p`` (plus 10 rounds).

S: the elected set is not unique from a corrupted state, so the test checks that the output
settles to a fixed point (unchanged over a long tail and over further rounds) and that it has
the properties S guarantees at a fixed point: every device is within ``grain`` of a leader, and
two leaders are at least ``grain / 2`` apart (both as shortest-path distances).
"""

from __future__ import annotations

import math
from dataclasses import replace

import interpreter as itp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import macroswarm.core as mc
from macroswarm import lib
from macroswarm.core.state import Kept, Sent
from macroswarm.sim import NetworkState

B = 4  # graphs per example (replicas of one batch)
RADIUS = 2.0
MIN_SEP = 0.3 * RADIUS


def connected_positions(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` points, each within ``RADIUS`` of an earlier one (so the graph is connected) and
    at least ``MIN_SEP`` from every other."""
    pts = [rng.uniform(0.0, RADIUS, 2)]
    while len(pts) < n:
        base = pts[rng.integers(len(pts))]
        ang = rng.uniform(0.0, 2.0 * math.pi)
        q = base + rng.uniform(MIN_SEP * 1.01, RADIUS * 0.99) * np.array(
            [math.cos(ang), math.sin(ang)]
        )
        if all(np.hypot(*(q - p)) >= MIN_SEP for p in pts):
            pts.append(q)
    return np.array(pts)


def make_program(grain: float):
    def program():
        src, val = mc.sense("src"), mc.sense("val")
        d = lib.gradient(src)
        return (
            d,
            lib.broadcast(src, val),
            lib.G(src, mc.vec(0.0, 0.0, 0.0), lambda v: v + mc.nbr_vector()),
            lib.C(d, "sum", 1.0),
            lib.C(d, "max", mc.mid().astype(np.float64)),
            lib.S(grain, uid=mc.sense("uid")),
        )

    return program


NAMES = ["gradient", "broadcast", "G vector", "C sum", "C max", "S"]


def corrupt(carry: NetworkState, rng: np.random.Generator, scale: float, n: int) -> NetworkState:
    """Everything alive and visible, every value junk."""
    state, export = carry.state, carry.export

    def junk(a):
        a = np.asarray(a)
        if a.dtype.kind == "f":
            v = rng.uniform(0.0, scale, a.shape)
            u = rng.random(a.shape)
            v[u < 0.1] = np.inf
            v[(u >= 0.1) & (u < 0.2)] = 0.0
            v[(u >= 0.2) & (u < 0.25)] = 1e12
            return v
        if a.dtype.kind == "b":
            return rng.random(a.shape) < 0.5
        if a.dtype.kind == "u":
            return rng.integers(0, 2**62, a.shape).astype(a.dtype)
        return rng.integers(-1, n, a.shape).astype(a.dtype)

    st2 = {}
    for p, e in state.items():
        st2[p] = Kept(
            alive=np.ones_like(np.asarray(e.alive)),
            v=tuple(junk(x) for x in e.v),
            sig=None if e.sig is None else junk(e.sig),
        )
    ex2 = {
        p: Sent(tuple(junk(x) for x in vals), np.ones_like(np.asarray(m)))
        for p, (vals, m) in export.items()
    }
    return replace(carry, state=st2, export=ex2)


def graph_facts(positions: np.ndarray, src: np.ndarray) -> dict:
    g = itp.Interpreter(positions.tolist(), RADIUS)
    dist, _ = itp.nearest_sources(g, [int(i) for i in np.flatnonzero(src)])
    _, l_g = itp.chain_roots(g, dist, "path")
    _, l_c = itp.chain_roots(g, dist, "parent")
    w_min = min(w for row in g.ranges for w in row.values())
    t_g = max(l_g, math.ceil(max(dist) / w_min)) + 2
    diameter = itp.hop_diameter(g)
    # tied to the hop diameter D: D_max <= D * RADIUS and every hop is >= MIN_SEP
    assert t_g <= math.ceil(diameter * RADIUS / MIN_SEP) + 2
    return {
        "graph": g,
        "diameter": diameter,
        "bounds": [t_g, t_g + l_g + 1, t_g + l_g + 1, t_g + l_c + 3, t_g + l_c + 3],
    }


def settle_time(hist: np.ndarray, limit: np.ndarray) -> int:
    """First round (1-based) from which ``hist`` (R, ...) equals ``limit`` to the end."""
    same = np.array([np.array_equal(h, limit) for h in hist])
    if not same[-1]:
        return len(hist) + 1
    bad = np.flatnonzero(~same)
    return int(bad[-1]) + 2 if bad.size else 1


def check_s(leaders: np.ndarray, g: itp.Interpreter, grain: float, label: str) -> None:
    lead = [int(i) for i in np.flatnonzero(leaders)]
    assert lead, f"S elected nobody, {label}"
    to_leader = itp.dijkstra(g, lead)
    assert max(to_leader) <= grain, f"a device farther than grain from every leader, {label}"
    for a in lead:
        da = itp.dijkstra(g, [a])
        for b in lead:
            if b != a:
                assert da[b] >= 0.5 * grain, f"leaders {a}, {b} closer than grain/2, {label}"


def run_case(seed: int, n: int, grain_factor: float, schedule: str, backend: str = "numpy"):
    rng = np.random.default_rng(seed)
    pos = np.stack([connected_positions(rng, n) for _ in range(B)])
    sens = itp.random_sensors(rng, B, n)
    src = sens["src"]
    src[np.arange(B), rng.integers(0, n, B)] = True  # at least one source
    grain = grain_factor * RADIUS
    program = make_program(grain)
    facts = [graph_facts(pos[b], src[b]) for b in range(B)]
    p = 0.5
    # random schedule: a device fires every 1/p rounds on average; 2/p leaves room for chains
    # of unlucky devices (the measured settling times are within 1/p of the synchronous bound)
    scale = 1.0 if schedule == "sync" else 2.0 / p
    bounds = [
        [math.ceil(scale * t) + (0 if schedule == "sync" else 10) for t in f["bounds"]]
        for f in facts
    ]
    diam = max(f["diameter"] for f in facts)
    s_time = math.ceil(scale * (grain / MIN_SEP + 2 * diam + 10))  # room for S to settle
    rounds = max(max(b) for b in bounds) + s_time
    tail = rounds if backend == "jax" else max(10, rounds // 4)  # jax: one compiled scan
    net = itp.make_network(pos, np.full(B, RADIUS))
    kw = {"sensors": sens, "schedule": schedule, "backend": backend, "fire_probability": p}

    clean = net.run(program, rounds, history=backend == "jax", **kw)
    bad = corrupt(net.initial_state(program, sensors=sens), rng, 3.0 * diam * RADIUS, n)
    res = net.run(program, rounds, history=True, state=bad, **kw)

    for k, name in enumerate(NAMES[:-1]):
        for b in range(B):
            label = f"{name}, replica {b}, seed {seed}, {schedule}, {backend}"
            limit = np.asarray(clean.outputs[k])[b]
            hist = np.asarray(res.history[k])[:, b]
            t = settle_time(hist, limit)
            assert t <= bounds[b][k], f"{label}: settled after {t} rounds, bound {bounds[b][k]}"

    # S: a fixed point with the S properties, from the corrupted and from the clean start
    s_hist = np.asarray(res.history[5])
    more = net.run(program, tail, history=True, state=res.state, **kw)
    s_more = np.asarray(more.history[5])
    settled = s_time // 2
    for b in range(B):
        label = f"S, replica {b}, seed {seed}, {schedule}, {backend}, grain {grain}"
        final = s_hist[-1, b]
        assert (s_hist[-settled:, b] == final).all(), (
            f"{label}: still changing {settled} rounds before the end"
        )
        assert (s_more[:, b] == final).all(), f"{label}: changed when run further"
        check_s(final, facts[b]["graph"], grain, label)
        check_s(np.asarray(clean.outputs[5])[b], facts[b]["graph"], grain, label + " (clean)")


@settings(max_examples=6, deadline=None, derandomize=True, database=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 20), st.sampled_from([1.5, 3.0, 5.0]))
def test_sync(seed: int, n: int, grain_factor: float) -> None:
    run_case(seed, n, grain_factor, "sync")


@settings(max_examples=3, deadline=None, derandomize=True, database=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 14), st.sampled_from([1.5, 3.0]))
def test_random_schedule(seed: int, n: int, grain_factor: float) -> None:
    run_case(seed, n, grain_factor, "random")


def test_jax() -> None:
    pytest.importorskip("jax")
    run_case(3, 12, 2.5, "random", "jax")


def test_s_recovers_from_a_dead_leader() -> None:
    """Everyone follows a leader that does not exist and no G distance is known (all +inf):
    devices must stop believing in it (they are infinitely far from it) and elect new ones."""
    rng = np.random.default_rng(5)
    n = 12
    pos = connected_positions(rng, n)[None]
    sens = {"uid": rng.random((1, n))}
    grain = 2.5 * RADIUS
    program = lambda: lib.S(grain, uid=mc.sense("uid"))  # noqa: E731
    net = itp.make_network(pos, [RADIUS])
    s0 = net.initial_state(program, sensors=sens)
    state, export = s0.state, s0.export
    (rep_path,) = [p for p in state if p.startswith("rep")]
    st2 = {}
    for p, e in state.items():
        vals = tuple(np.full_like(np.asarray(x), np.inf if p != rep_path else 0.0) for x in e.v)
        st2[p] = Kept(alive=np.ones_like(np.asarray(e.alive)), v=vals)
    ex2 = {
        p: Sent(tuple(np.full_like(np.asarray(x), np.inf) for x in v), np.ones_like(np.asarray(m)))
        for p, (v, m) in export.items()
    }
    res = net.run(program, 80, sensors=sens, state=replace(s0, state=st2, export=ex2))
    check_s(res.outputs[0], itp.Interpreter(pos[0].tolist(), RADIUS), grain, "dead leader")
