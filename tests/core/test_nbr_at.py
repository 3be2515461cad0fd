"""``NbrField.at``: the value at one slot per device, read from the inbox for received fields
(``nbr``, ``share``) and from the data for computed ones — both equal to the data there."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import Field, mid, nbr, share, vec
from macroswarm.sim import Simulation


def _program():
    me = mid()
    ids = nbr(me)
    xp = me.xp
    k = Field((me.data * 7 + 3) % ids.count().data)  # a valid slot per device, 0 = itself
    v = nbr(vec(1.0, 2.0, 0.0) * me)

    def direct(f):
        idx = k.data.reshape(k.data.shape + (1,) * (f.data.ndim - 2))
        return Field(xp.take_along_axis(f.data, idx, axis=2)[:, :, 0])

    computed = ids * 2 + 1  # no inbox reader: read from the data
    # a shared value read at the slot: the neighbour's last share (slot 0: my previous one)
    _, got = share((-1.0, -1.0), lambda s: (me * 1.0, s[0].at(k)))
    return {
        "ids_at": ids.at(k),
        "ids_direct": direct(ids),
        "v_at": v.at(k),
        "v_direct": direct(v),
        "c_at": computed.at(k),
        "c_direct": direct(computed),
        "shared_at": got,
    }


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_at_reads_the_slot_it_is_given(backend: str) -> None:
    rng = np.random.default_rng(4)
    pos = np.zeros((20, 3))
    pos[:, :2] = rng.uniform(0, 60, (20, 2))
    sim = Simulation(_program, pos, radius=25.0, backend=backend, seed=1)
    names = ("ids_at", "ids_direct", "v_at", "v_direct", "c_at", "c_direct", "shared_at")
    out = {k: np.asarray(x) for k, x in sim.run(5.0, record=names).outputs.items()}
    for a in ("ids", "v", "c"):
        np.testing.assert_array_equal(out[f"{a}_at"], out[f"{a}_direct"])
    ids = out["ids_at"][-1, 0]
    assert (ids != np.arange(20)).sum() >= 10  # mostly neighbours' slots, not the device's own
    # from the second round on, a share read at slot k is that neighbour's id
    np.testing.assert_array_equal(out["shared_at"][1:], out["ids_at"][1:] * 1.0)
