"""C_multipath: every device's contribution reaches the source, split over all its parents."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from libgraphs import RADIUS, SETTINGS, assert_backends_agree, components, graphs

from macroswarm.core import mid, sense
from macroswarm.lib import C, C_multipath, gradient, hops
from macroswarm.sim import Network


def program():
    d = gradient(mid() == 0, hops)
    val = sense("val")
    return C_multipath(d, 1.0), C_multipath(d, val), C(d, "sum", val)


@SETTINGS
@given(graphs())
def test_multipath_sums_reach_the_source(pos):
    n = len(pos)
    val = np.sin(np.arange(n) + 0.5) * 2.0
    count, total, single = (
        x[0] for x in Network(pos, RADIUS).run(program, 2 * n + 4, sensors={"val": val}).outputs
    )
    region = components(pos) == components(pos)[0]
    np.testing.assert_allclose(count[0], region.sum(), rtol=1e-9)
    np.testing.assert_allclose(total[0], val[region].sum(), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(total[0], single[0], rtol=1e-9, atol=1e-9)  # = single-path C
    assert (count[region] >= 1.0 - 1e-12).all()  # every device holds at least its own share


def test_numpy_and_jax_agree():
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 1, 0], [2, 1, 0], [3, 1, 0]], float)
    assert_backends_agree(Network(pos, RADIUS), program, 12, sensors={"val": np.arange(6.0)})
