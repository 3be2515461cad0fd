"""CRF, BIS and Flex gradients: each one's defining property, on random graphs."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from libgraphs import (
    RADIUS,
    SETTINGS,
    adjacency,
    assert_backends_agree,
    distances,
    graphs,
    shortest,
)

from macroswarm.core import sense
from macroswarm.lib import gradient
from macroswarm.lib.gradients import bis_gradient, crf_gradient, flex_gradient
from macroswarm.sim import Network


def _src(n: int) -> np.ndarray:
    s = np.zeros(n, bool)
    s[0] = True
    return s


def program(kind: str, **kw):
    def p():
        s = sense("src")
        if kind == "classic":
            return gradient(s)
        if kind == "crf":
            return crf_gradient(s, **kw)
        if kind == "bis":
            return bis_gradient(s, radius=RADIUS, **kw)
        return flex_gradient(s, radius=RADIUS, **kw)

    return p


@SETTINGS
@given(graphs())
def test_crf_and_bis_converge_to_shortest_paths(pos):
    n = len(pos)
    net = Network(pos, RADIUS)
    want = shortest(pos, _src(n))
    for kind, kw in (("crf", {"raising_speed": 3.0}), ("bis", {"speed": 1e-3})):
        got = net.run(program(kind, **kw), n + 3, sensors={"src": _src(n)}).outputs[0]
        np.testing.assert_allclose(got, want, rtol=1e-12, err_msg=kind)


@SETTINGS
@given(graphs())
def test_after_the_source_vanishes_crf_and_bis_rise_fast_where_classic_crawls(pos):
    """Classic: the lowest value rises by at most the longest edge per round (never, between
    co-located devices). CRF rises at its raising speed; BIS is at least speed * t - radius."""
    n = len(pos)
    net = Network(pos, RADIUS)
    connected = adjacency(pos).any(axis=1)
    rounds = 3 * n + 10
    a = adjacency(pos)
    longest = float(distances(pos)[a].max()) if a.any() else 0.0
    fast = 10.0 * max(longest, 0.1)  # m/s, 10x the longest edge per 1 s round
    for kind, kw in (("classic", {}), ("crf", {"raising_speed": fast}), ("bis", {"speed": fast})):
        p = program(kind, **kw)
        before = net.run(p, n + 3, sensors={"src": _src(n)})
        after = net.run(p, rounds, sensors={"src": np.zeros(n, bool)}, state=before.state)
        g0, g1 = before.outputs[0], after.outputs[0]
        reached = connected & np.isfinite(g0)
        if not reached.any():
            continue
        rise = g1[reached].min() - g0[reached].min()
        if kind == "classic":
            assert rise <= rounds * longest + 1e-9
        elif kind == "crf":
            assert rise >= 0.5 * fast * rounds, (kind, rise)
        else:
            assert (g1[reached] >= fast * (rounds - 1) - RADIUS - 1e-9).all()  # t >= R - 1


@SETTINGS
@given(graphs())
def test_flex_at_rest_has_bounded_distortion(pos):
    """At rest, every reached non-source device's steepest slope to a neighbour is within
    [1 - eps, 1 + eps] and no neighbour offers a value less than half its own."""
    n = len(pos)
    eps, delta = 0.3, 0.1
    net = Network(pos, RADIUS)
    res = net.run(
        program("flex", epsilon=eps, delta=delta),
        4 * n + 20,
        sensors={"src": _src(n)},
        history=True,
    )
    h = res.history
    g = h[-1][0]
    np.testing.assert_allclose(h[-2][0], g)  # Flex comes to rest
    a = adjacency(pos)
    d = np.maximum(distances(pos), delta * RADIUS)
    want = shortest(pos, _src(n))
    for i in range(1, n):
        if not np.isfinite(g[i]) or not a[i].any():
            continue
        slopes = (g[i] - g[a[i]]) / d[i, a[i]]
        assert 1 - eps - 1e-9 <= slopes.max() <= 1 + eps + 1e-9, (i, slopes)
        assert not (g[i] > RADIUS and g[i] > 2 * (g[a[i]] + d[i, a[i]]).min() + 1e-9)
        assert np.isfinite(want[i])


def test_numpy_and_jax_agree():
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 1, 0], [2, 1, 0], [3, 2, 0]], float)
    net = Network(pos, RADIUS)
    src = _src(6)

    def p():
        s = sense("src")
        return (
            crf_gradient(s, 2.0),
            bis_gradient(s, 0.5, RADIUS),
            flex_gradient(s, 0.3, RADIUS, 0.1),
        )

    assert_backends_agree(net, p, 12, sensors={"src": src})
