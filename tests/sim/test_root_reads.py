"""Reads outside every branch skip the senders' domain masks, and nothing changes.

The simulator's inbox (``RingInbox(senders_active=True)``) gives a read at the program's root
the arrival mask alone: a device sends only in the rounds it computes, alive, so a fresh edge
implies the sender exported every root path. The test runs programs that read at the root and
inside branches under failures (with devices coming back), message loss, retention and
asynchronous schedules, with the shortcut and with the mask gathered, and wants the same bits.
"""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import Field, Sent, branch, mid, mux, nbr, rep, share, timestamp, vec
from macroswarm.engine import RingInbox
from macroswarm.lib import gradient
from macroswarm.sim import Failures, Schedule, Simulation
from macroswarm.sim.world import deployments


def program():
    src = mid() == 0
    d = gradient(src)
    low = nbr(mid()).min()
    age = rep(0, lambda a: a + 1)
    heard = share(0.0, lambda v: v.max() + 1.0)
    inner = branch(
        age % 3 == 0,
        lambda: nbr(d).max(include_self=False),
        lambda: share(1.0, lambda v: v.sum()),
    )
    v = mux(timestamp() < 20.0, vec(1.0, 0.5, 0.0), vec(-0.5, 1.0, 0.0)) * (mid() % 3)
    return {"velocity": v, "d": d, "low": low, "heard": heard, "inner": inner}


def run(schedule, loss, backend="numpy", **kw):
    sim = Simulation(
        program,
        deployments.grid((0, 0), (60, 60), step=15, jitter=3.0),
        replicas=3,
        seed=7,
        radius=[20.0, 24.0, 28.0],
        schedule=schedule,
        loss=loss,
        retention=3.0,
        max_speed=2.0,
        failures=Failures(fraction=0.3, at=8.0, back_at=[14.0, 22.0, np.inf], protected=[0]),
        backend=backend,
        **kw,
    )
    r = sim.run(40.0, record=("d", "low", "heard", "inner"))
    return {k: np.asarray(v) for k, v in r.outputs.items()}


CASES = [
    (Schedule.sync(), 0.0),
    (Schedule.sync(), 0.3),
    (Schedule.bernoulli(0.6), 0.0),
    (Schedule.poisson(1.0), 0.2),
]


@pytest.mark.parametrize(("schedule", "loss"), CASES)
def test_root_reads_equal_masked_reads(monkeypatch, schedule, loss) -> None:
    fast = run(schedule, loss)
    monkeypatch.setattr(RingInbox, "read_root", RingInbox.read)
    masked = run(schedule, loss)
    for k in fast:
        np.testing.assert_array_equal(fast[k], masked[k], err_msg=k)
    # the runs exercise what matters: devices cut off and back, and finite reads
    assert np.isfinite(fast["d"]).any() and np.isinf(fast["d"]).any()


def test_root_reads_equal_masked_reads_on_jax(monkeypatch) -> None:
    pytest.importorskip("jax")
    fast = run(Schedule.bernoulli(0.6), 0.2, backend="jax", neighbour_search="dense")
    monkeypatch.setattr(RingInbox, "read_root", RingInbox.read)
    masked = run(Schedule.bernoulli(0.6), 0.2, backend="jax", neighbour_search="dense")
    for k in fast:
        np.testing.assert_array_equal(fast[k], masked[k], err_msg=k)


def test_a_ring_whose_senders_may_be_inactive_gathers_the_mask() -> None:
    ring = {"p": Sent((np.arange(4.0).reshape(1, 1, 4),), np.array([[[True, False, True, True]]]))}
    flat = np.array([[[1, 2, 3]]])
    fresh = np.ones((1, 1, 3), bool)
    _, m = RingInbox(ring, flat, fresh).read_root("p", [np.zeros((1, 1))])
    assert m.tolist() == [[[False, True, True]]]
    _, m = RingInbox(ring, flat, fresh, senders_active=True).read_root("p", [np.zeros((1, 1))])
    assert m.tolist() == [[[True, True, True]]]


def _same_masks(a, b):
    """Whether ``a + b`` and ``b + a`` carry exactly ``a``'s mask and ``b``'s, and-ed."""
    want = a.raw_mask & b.raw_mask
    ok = ((a + b).raw_mask == want).all(axis=2) & ((b + a).raw_mask == want).all(axis=2)
    return Field(ok)


def test_neighbour_masks_combine_exactly_in_and_across_scopes() -> None:
    from macroswarm.core import nbr_range

    def masks():
        x = nbr(mid())  # read at the root: the arrival mask alone
        r = nbr_range()  # the root's whole mask
        inner = branch(
            mid() % 2 == 0,
            lambda: _same_masks(x, nbr_range()),  # root field, branch scope: a real and
            lambda: _same_masks(nbr(1.0), r),
        )
        return {"velocity": vec(1.0, 0.0, 0.0) * (mid() % 2), "root": _same_masks(x, r),
                "inner": inner, "three": _same_masks(x + r, nbr(2.0))}  # fmt: skip

    sim = Simulation(
        masks,
        deployments.grid((0, 0), (40, 40), step=10, jitter=2.0),
        replicas=2,
        radius=15.0,
        loss=0.3,
        failures=Failures(fraction=0.3, at=3.0, back_at=6.0),
    )
    r = sim.run(10.0, record=("root", "inner", "three"))
    for k in ("root", "inner", "three"):
        assert np.asarray(r.outputs[k])[r.alive].all(), k
