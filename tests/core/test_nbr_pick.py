"""``NbrField.at`` on computed neighbour fields (``nbr(a) + nbr(b)``, ``mux``, ``map``, a sensor
plus a received field) and on the platform's ``nbr_vector`` / ``nbr_range`` — the vector computed
at that slot alone where there is no per-pair noise: always the values of the data at the slot,
bit for bit, whatever the noise model."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import Field, mid, mux, nbr, nbr_range, nbr_vector, vec
from macroswarm.sim import Simulation


def _program():
    me = mid()
    ids = nbr(me)
    xp = me.xp
    k = Field((me.data * 5 + 2) % ids.count().data)  # a valid slot per device, 0 = itself

    def direct(f):
        idx = k.data.reshape(k.data.shape + (1,) * (f.data.ndim - 2))
        return Field(xp.take_along_axis(f.data, idx, axis=2)[:, :, 0])

    v = nbr(vec(1.0, -2.0, 0.5) * me)
    fields = {
        "sum": ids * 2 + nbr(me * me),  # elementwise of received fields: read slot by slot
        "mux": mux(ids > me, v, v * -1.0),
        "mapped": ids.map(lambda a: a * 3),  # map: from the data
        "mixed": nbr_range() + ids * 1.0,  # a sensor and a received field
        "vector": nbr_vector(),
        "range": nbr_range(),
    }
    out = {}
    for name, f in fields.items():
        out[f"{name}_at"] = f.at(k)
        out[f"{name}_direct"] = direct(f)
    return out


NAMES = ("sum", "mux", "mapped", "mixed", "vector", "range")


@pytest.mark.parametrize("backend", ["numpy", "jax"])
@pytest.mark.parametrize("noise", [(0.0, "pair"), (2.0, "pair"), (2.0, "position")])
def test_at_equals_the_data_at_the_slot(backend: str, noise: tuple) -> None:
    rng = np.random.default_rng(9)
    pos = np.zeros((2, 24, 3))
    pos[..., :2] = rng.uniform(0, 70, (2, 24, 2))
    sigma, model = noise
    sim = Simulation(
        _program, pos, replicas=2, radius=30.0, backend=backend, seed=2, noise=sigma,
        noise_model=model, loss=0.3,
    )  # fmt: skip
    record = [f"{n}_{w}" for n in NAMES for w in ("at", "direct")]
    out = {k: np.asarray(x) for k, x in sim.run(4.0, record=record).outputs.items()}
    for n in NAMES:
        np.testing.assert_array_equal(out[f"{n}_at"], out[f"{n}_direct"], err_msg=n)
    assert (out["range_at"] > 0).mean() > 0.5  # mostly real neighbours, not the device itself
