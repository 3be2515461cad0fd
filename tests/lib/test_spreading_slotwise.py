"""``G`` / ``G_along`` with a slot-wise ``acc`` (``slotwise=``): the chosen neighbour's values
only, with the same results as ``acc`` over every slot."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import mid, mux, nbr, nbr_vector, sense, timestamp, vec
from macroswarm.lib import G, G_along, gradient, hops
from macroswarm.sim import Schedule, Simulation


def _program():
    lead = mid() == 0
    pot = gradient(lead, hops)
    now = timestamp()
    vel, t = nbr((sense("velocity"), now))
    age = now - t
    hop = nbr_vector()

    def per_slot(v):
        return v - vel * age + hop

    def chosen(v, vel_, age_, hop_):
        return v - vel_ * age_ + hop_

    zero = vec(0.0, 0.0, 0.0)
    # a structured value (vector, number) through G, a vector through G_along
    g_slots = G(lead, (zero, 0.0), lambda v: (per_slot(v[0]), v[1] + age))
    g_chosen = G(
        lead, (zero, 0.0), lambda v, a, b, c: (chosen(v[0], a, b, c), v[1] + b),
        slotwise=(vel, age, hop),
    )  # fmt: skip
    return {
        # drift sideways so that the neighbours' ages and velocities matter
        "velocity": mux(lead, zero, vec(0.3, 0.7, 0.0)),
        "g_slots": g_slots[0],
        "g_chosen": g_chosen[0],
        "g_age_slots": g_slots[1],
        "g_age_chosen": g_chosen[1],
        "along_slots": G_along(pot, zero, per_slot, hops),
        "along_chosen": G_along(pot, zero, chosen, hops, slotwise=(vel, age, hop)),
    }


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_slotwise_acc_equals_acc_over_every_slot(backend: str) -> None:
    rng = np.random.default_rng(5)
    pos = np.zeros((2, 30, 3))
    pos[..., :2] = rng.uniform(0.0, 120.0, (2, 30, 2))
    sim = Simulation(
        _program, pos, replicas=2, radius=40.0, dt=0.5, max_speed=1.0, backend=backend, seed=2,
        schedule=Schedule.bernoulli(0.6), noise=0.3,
    )  # fmt: skip
    names = ("g_slots", "g_chosen", "g_age_slots", "g_age_chosen", "along_slots", "along_chosen")
    out = {k: np.asarray(v) for k, v in sim.run(20.0, record=names).outputs.items()}
    assert np.isfinite(out["along_slots"]).all()
    assert np.abs(out["along_slots"]).max() > 10.0  # the vectors travel: not all zero
    for a in ("g", "g_age", "along"):
        np.testing.assert_array_equal(out[f"{a}_chosen"], out[f"{a}_slots"])
