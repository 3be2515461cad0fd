"""The dense search keeps its slots only while the topology is the one they were picked for.

A device flies out of its neighbours' range and back within one compiled chunk (``chunk=30``:
the whole run is one scan): the topology changes and then returns to the chunk's first one.
Comparing the bitmasks with anything other than the previous tick's would keep the wrong slots
on the way back.
"""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import mid, mux, nbr, timestamp, vec
from macroswarm.sim import Simulation

pytest.importorskip("jax")


def program():
    t = timestamp()
    # device 0 flies +x for 10 s, back for 10 s, then hovers; the others hover
    out = mux(t < 10.0, 1.0, mux(t < 20.0, -1.0, 0.0))
    v = mux(mid() == 0, out, 0.0) * vec(1.5, 0.0, 0.0)
    return {"velocity": v, "degree": nbr(1.0).count(include_self=False)}


def run(backend: str, **kw) -> np.ndarray:
    pos = np.array([[0.0, 0, 0], [-4, 0, 0], [-4, 4, 0], [4, 4, 0], [-8, 0, 0]])
    sim = Simulation(program, pos, radius=5.0, dt=1.0, backend=backend, **kw)
    res = sim.run(30.0, record_every=1.0, record=("degree",), chunk=30)
    return np.asarray(res.outputs["degree"])


def test_degrees_follow_a_device_that_leaves_and_comes_back() -> None:
    want = run("numpy")
    got = run("jax", neighbour_search="dense")
    d = want[1:, 0, 0]  # device 0's degree after its first round
    assert d[0] > 0 and d.min() == 0 and d[-1] == d[0]  # it left, and came back
    np.testing.assert_array_equal(got, want)
