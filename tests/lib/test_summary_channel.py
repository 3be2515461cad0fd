"""summarize / average and channel: the aggregate of a sink's region known everywhere; the
devices near a shortest path."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from libgraphs import RADIUS, SETTINGS, assert_backends_agree, components, graphs, shortest

from macroswarm.core import mid, sense
from macroswarm.lib.channel import channel
from macroswarm.lib.summary import average, summarize
from macroswarm.sim import Network

WIDTH = 0.3


def program():
    s, t, val = sense("sink"), sense("target"), sense("val")
    return summarize(s, "sum", 1.0), summarize(s, "max", val), average(s, val), channel(s, t, WIDTH)


def _sensors(n: int) -> dict:
    val = np.cos(np.arange(n) * 1.7) * 3.0
    sink = np.arange(n) == 0
    target = np.arange(n) == n - 1
    return {"sink": sink, "target": target, "val": val}


@SETTINGS
@given(graphs())
def test_summaries_and_channel(pos):
    n = len(pos)
    sens = _sensors(n)
    count, top, mean, chan = (
        x[0] for x in Network(pos, RADIUS).run(program, 3 * n + 6, sensors=sens).outputs
    )
    region = components(pos) == components(pos)[0]
    np.testing.assert_allclose(count[region], region.sum())
    np.testing.assert_allclose(top[region], sens["val"][region].max())
    np.testing.assert_allclose(mean[region], sens["val"][region].mean(), rtol=1e-12)
    ds, dt = shortest(pos, sens["sink"]), shortest(pos, sens["target"])
    between = ds[n - 1]
    want = (ds + dt <= between + WIDTH) & np.isfinite(between)
    with np.errstate(invalid="ignore"):  # inf - inf where the regions are not connected
        near_edge = np.abs(ds + dt - between - WIDTH) < 1e-9  # float ties: either is right
    np.testing.assert_array_equal(chan[~near_edge], want[~near_edge])
    if np.isfinite(between):
        assert chan[0] and chan[n - 1]


def test_numpy_and_jax_agree():
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 1, 0], [2, 1, 0], [3, 1, 0]], float)
    assert_backends_agree(Network(pos, RADIUS), program, 12, sensors=_sensors(6))


def test_bad_width():
    import pytest

    with pytest.raises(ValueError, match="width"):
        Network(np.zeros((2, 3)), 1.0).run(lambda: channel(mid() == 0, mid() == 1, -1.0), 1)
