"""``TreeRanked(eager=True)``: re-forming after failures close to the survivors' travel time.

The counting it relies on (:func:`compact_ranks` with ``floor`` and ``monotone``), the ranks
after failures (a permutation, the same as the default's), the time it takes against the
travel-time bound and against the default, the initial formation left as it is, backends and
batches (bench: ``bench/bench_reform_bound.py``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from macroswarm.core import mid, sense
from macroswarm.scenarios import get
from macroswarm.sim import Failures, Network, Simulation
from macroswarm.swarm.pattern import TreeRanked, VShape, compact_ranks, formation


def _line(n: int, step: float) -> np.ndarray:
    return np.stack([np.arange(n) * step, np.zeros(n)], axis=-1)


def test_eager_needs_keep_order() -> None:
    with pytest.raises(ValueError, match="keep_order"):
        TreeRanked(eager=True)
    assert TreeRanked(keep_order=True, eager=True).eager


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_compact_ranks_count_two_chains_at_once_with_a_floor(backend: str) -> None:
    """Two chains in one message: the first in ranks 0.., the second from ``floor`` = 1000 on;
    each holder counts only the holders of its own chain below it, though the chains' ends
    are in range of each other."""
    n = 20
    held = np.full(n, -1)
    idx = np.arange(n)
    held[:10] = idx[:10] * 2  # chain 0: ranks 0, 2, ..., 18 along x
    held[10:] = 1000 + (19 - idx[10:]) * 3  # chain 1: counted from the far end
    held[[3, 15]] = -1  # two non-holders
    floor = np.where(held >= 1000, 1000, 0)
    net = Network(_line(n, 10.0)[None], 25.0)

    def prog():
        return {"c": compact_ranks(sense("held"), mid() >= 0, floor=sense("floor"))}

    out = net.run(
        prog, rounds=n + 4, sensors={"held": held[None], "floor": floor[None]}, backend=backend
    )
    got = np.asarray(out.outputs["c"])[0]
    want = np.full(n, -1)
    for chain in (held < 1000, held >= 1000):
        h = np.flatnonzero(chain & (held >= 0))
        want[h[np.argsort(held[h])]] = np.arange(h.size)
    np.testing.assert_array_equal(got, want)


def test_monotone_counts_stay_exact_when_a_holder_moves_out_of_range() -> None:
    """Once exact, a monotone count does not drop when the holders move apart (a holder out of
    range is only missed); the plain count does."""
    n = 8
    held = np.arange(n)[None]
    near = Network(_line(n, 10.0)[None], 25.0)
    far_pos = _line(n, 10.0)
    far_pos[4:] += [100.0, 0.0]  # the chain cut between 3 and 4
    far = Network(far_pos[None], 25.0)
    out = {}
    for monotone in (False, True):

        def prog(monotone=monotone):
            return {"c": compact_ranks(sense("held"), mid() >= 0, monotone=monotone)}

        a = near.run(prog, rounds=n + 2, sensors={"held": held})
        np.testing.assert_array_equal(np.asarray(a.outputs["c"])[0], np.arange(n))
        b = far.run(prog, rounds=n + 2, sensors={"held": held}, state=a.state)
        out[monotone] = np.asarray(b.outputs["c"])[0]
    np.testing.assert_array_equal(out[True], np.arange(n))
    assert (out[False][4:] < np.arange(4, n)).all()  # counted afresh beyond the cut


def _reform(eager: bool, n: int = 49, seed: int = 0, fail_at: float = 500.0, after: float = 400.0):
    """``v-shape-large`` of ``n`` drones, 30 % removed at ``fail_at``: (T_reform, T_bound,
    final ranks' check) from the true positions and the recorded slots."""
    sc = get("v-shape-large")
    p = sc.resolve(
        {
            "n": n,
            "record_every": 1.0,
            "eager": eager,
            "failure_fraction": 0.3,
            "failure_at": fail_at,
        }
    )
    p.update(seed=seed, replicas=1, backend="numpy")
    sim, run = sc.build(p)
    res = sim.run(fail_at + after, **run)
    t = np.asarray(res.times)
    pos = np.asarray(res.positions)[:, 0]
    off = np.asarray(res.outputs["offset"])[:, 0]
    lead = np.asarray(res.outputs["leader"])[-1, 0]
    alive = np.asarray(res.alive)[:, 0]
    li = int(np.flatnonzero(lead)[0])
    surv = alive[-1] & ~lead
    i0 = int(np.flatnonzero(t <= fail_at)[-1])
    final = pos[:, li : li + 1] + off[-1][None]
    err = np.linalg.norm(pos - final, axis=-1)[:, surv]
    worst = err.max(axis=-1)
    bad = np.flatnonzero((t > t[i0]) & (worst > p["eps"]))
    assert worst[-1] <= p["eps"], "not re-formed"
    t_reform = float(t[bad[-1] + 1] - t[i0]) if bad.size else 0.0
    t_bound = float(np.linalg.norm(pos[i0] - final[i0], axis=-1)[surv].max() / p["max_speed"])
    formed_at = float(t[np.flatnonzero(np.asarray(res.metrics["in_slot"])[:, 0] >= 0.95)[0]])
    return t_reform, t_bound, off[-1][surv], surv.sum(), formed_at


def test_eager_reforms_near_the_travel_bound_with_the_same_slots() -> None:
    """49 drones, 30 % removed once formed: with ``eager`` the survivors end in exactly the
    slots the default gives them (the shape's for their number, in their order), form as fast
    before the failures, and re-form sooner, within the travel-time bound plus two trips along
    the tree's height and the settle time (the default waits about six trips more)."""
    slow, bound, slow_slots, m, slow_formed = _reform(False)
    fast, bound_e, fast_slots, m_e, fast_formed = _reform(True)
    assert m == m_e and bound == pytest.approx(bound_e)
    assert fast_formed == slow_formed  # no failure yet: the same formation
    # the same final slots: those of the V for m followers, each once
    np.testing.assert_allclose(fast_slots, slow_slots, atol=1e-6)
    shape = VShape(30.0, math.pi / 2)
    want = shape(np.arange(m), m, np.array([0.0, 1.0, 0.0]), np)
    key = lambda a: np.lexsort((np.round(a[:, 1], 3), np.round(a[:, 0], 3)))  # noqa: E731
    np.testing.assert_allclose(fast_slots[key(fast_slots)], want[key(want)], atol=1e-6)
    assert fast < slow - 20.0, (fast, slow)
    height = 6  # hops from the leader to a tip of the 49-drone V, about
    assert fast <= bound + 10.0 + 5.0 + 2 * height + 5.0, (fast, bound)  # measured: 62, 43


def _sim(replicas: int, seed: int, fractions: list[float], backend: str = "numpy") -> Simulation:
    from macroswarm.scenarios._formation_large import lattice

    n = 25
    sc = get("v-shape-large")
    p = sc.resolve({"n": n})
    pos, leader = lattice(n, p["step"], p["jitter"], 0)
    v = VShape(30.0, math.pi / 2)
    alloc = TreeRanked(10.0, keep_order=True, eager=True)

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
        failures=Failures(fraction=fractions, at=200.0, protected=[leader]),
        backend=backend,
    )


def test_eager_ranks_are_a_permutation_after_failures_and_a_batch_is_bit_identical() -> None:
    """25 drones, eager: the survivors of 30 % failures hold exactly the ranks 0..m−1 for m;
    a replica re-ranking beside a resting one gives what it gives alone (the monotone
    counts' memory does not depend on the batch)."""
    fractions = [0.3, 0.0]
    batch = _sim(2, 100, fractions).run(300.0, record=("rank", "size"))
    rank, size = batch.outputs["rank"][-1], batch.outputs["size"][-1]
    for b in (0, 1):
        placed = batch.alive[-1, b] & (rank[b] >= 0)
        m = int(placed.sum())
        assert sorted(rank[b][placed].tolist()) == list(range(m))
        assert set(size[b][placed].tolist()) == {m}
    assert placed.sum() == 24  # the resting replica keeps all its followers
    alone = _sim(1, 100, fractions[:1]).run(300.0, record=("rank", "size"))
    assert np.array_equal(batch.positions[:, 0], alone.positions[:, 0])
    for k in ("rank", "size"):
        assert np.array_equal(batch.outputs[k][:, 0], alone.outputs[k][:, 0]), k


def test_eager_numpy_equals_jax() -> None:
    """The eager path (two-armed counting, the steady count, the early aims) gives the same
    ranks and positions on both backends through a re-formation."""
    runs = [
        _sim(1, 7, [0.3], backend).run(260.0, record=("rank", "size"))
        for backend in ("numpy", "jax")
    ]
    for k in ("rank", "size"):
        np.testing.assert_array_equal(runs[0].outputs[k], runs[1].outputs[k])
    np.testing.assert_allclose(runs[0].positions, runs[1].positions, atol=1e-9)
