"""The ``"verlet"`` search inside the simulator's tick: a list kept over the ticks of a
compiled chunk gives the run of the cell search bit for bit — moving, failing and coming
back, losing messages, with an adaptive range, and through a list that outgrows its
capacity."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("jax")

from macroswarm.core import nbr, normalize, random_direction, rep, sense  # noqa: E402
from macroswarm.lib import gradient  # noqa: E402
from macroswarm.sim import Failures, Simulation  # noqa: E402
from macroswarm.sim.world import deployments  # noqa: E402
from macroswarm.swarm import vicsek  # noqa: E402

RECORD = ("velocity", "neighbours", "d")


def program():
    heading = rep(random_direction(), lambda v: normalize(vicsek(v, None, 0.3, 0.1)))
    return {"velocity": heading * 2.0, "d": gradient(sense("source"))}


def swarm(method: str, **kw) -> Simulation:
    dep = deployments.grid((0.0, 0.0), (230.0, 230.0), 10.0, 2.0)  # 576 devices
    n = 576
    return Simulation(
        program,
        dep,
        replicas=2,
        seed=3,
        radius=20.0,
        max_speed=2.0,
        backend="jax",
        neighbour_search=method,
        sensors={"source": np.arange(n) == 0},
        **kw,
    )


def same(a, b) -> None:
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.alive, b.alive)
    for k in RECORD:
        assert np.array_equal(a.outputs[k], b.outputs[k]), k
    assert a.stats["sent"] == b.stats["sent"]
    assert a.stats["delivered"] == b.stats["delivered"]


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"loss": 0.3, "retention": 3.0},
        {"failures": Failures(0.3, at=6.0, back_at=12.0)},
        {"adaptive_range": 6},
    ],
    ids=["moving", "loss", "failures", "adaptive"],
)
def test_kept_list_runs_the_cells_run_bit_for_bit(kw) -> None:
    cells = swarm("cells", **kw).run(20.0, record=RECORD)
    sim = swarm("verlet", **kw)
    assert sim._first_plan().method == "verlet"
    assert sim._first_plan().skin > 0
    kept = sim.run(20.0, record=RECORD)
    assert kept.outcome["neighbours"]["method"] == "verlet"
    # the devices moved many skins in 20 s: the list was rebuilt, not only read
    moved = np.linalg.norm(kept.positions[-1] - kept.positions[0], axis=-1)
    assert np.median(moved) > 4 * sim._first_plan().skin
    same(cells, kept)


def test_a_list_that_outgrows_its_capacity_is_regrown_and_stays_exact() -> None:
    """A swarm pulled together: the lists (and the slots) overflow inside the scan, the
    chunk is redone with larger ones, and the run is still the cells run."""

    def gather():
        pull = normalize(nbr(sense("position")).mean(include_self=False) - sense("position"))
        return {"velocity": pull * 2.0, "d": gradient(sense("source")), "neighbours": 0}

    def sim(method: str) -> Simulation:
        return Simulation(
            gather,
            deployments.grid((0.0, 0.0), (230.0, 230.0), 10.0, 2.0),
            replicas=1,
            radius=20.0,
            max_speed=2.0,
            backend="jax",
            neighbour_search=method,
            sensors={"source": np.arange(576) == 0},
        )

    rec = ("velocity", "d")
    ref = sim("cells").run(30.0, record=rec)
    s = sim("verlet")
    got = s.run(30.0, record=rec)
    grown = [r for r in got.stats["reallocations"] if r["to"]["listed"] > r["from"]["listed"]]
    assert grown, got.stats["reallocations"]
    assert np.array_equal(ref.positions, got.positions)
    for k in rec:
        assert np.array_equal(ref.outputs[k], got.outputs[k]), k


def test_default_method_follows_how_long_a_list_lasts() -> None:
    """Above the dense limit the default is a kept list where one lasts a few ticks at the top
    speed, the cell search where a device could cross half the range in a tick."""
    dep = deployments.grid((0.0, 0.0), (230.0, 230.0), 10.0, 2.0)
    slow = Simulation(program, dep, radius=20.0, max_speed=1.0, backend="jax",
                      sensors={"source": np.arange(576) == 0})  # fmt: skip
    fast = slow.replace(max_speed=30.0)
    assert slow._first_plan().method == "verlet"
    assert fast._first_plan().method == "cells"
    assert slow.replace(neighbour_search="cells")._first_plan().method == "cells"
