"""The blocks compute the exact answers of graph algorithms on the unit-disk graph.

* ``gradient`` = shortest-path (Dijkstra) distance to the nearest source, +inf where no source
  is reachable; with the hop metric, the breadth-first hop count.
* ``C(gradient(src), "sum", 1)`` at a single source = the size of its connected component; with
  several sources, at each source the number of devices whose nearest source it is.
* ``broadcast(src, value)`` = the value of the nearest source (the device's own value where no
  source is reachable); ``count_in`` = the size of the nearest source's catchment area.

On random graphs, disconnected ones included, after enough rounds (synchronous, and the
engine's random schedule), on numpy and JAX.
"""

from __future__ import annotations

import interpreter as itp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import macroswarm.core as mc
from macroswarm import lib

B = 3


def e_exact():
    src, val = mc.sense("src"), mc.sense("val")
    d = lib.gradient(src)
    return (
        d,
        lib.gradient(src, metric=itp.e_hops),
        lib.C(d, "sum", 1.0),
        lib.broadcast(src, val),
        lib.count_in(src),
    )


def expected(positions: np.ndarray, radius: float, src: np.ndarray, val: np.ndarray) -> dict:
    g = itp.Interpreter(positions.tolist(), radius, program=None)
    sources = [int(i) for i in np.flatnonzero(src)]
    dist, owner = itp.nearest_sources(g, sources)
    # C collects along parents (the neighbour of least potential), which need not be the
    # shortest-path predecessor: with several sources a device may be collected by a source
    # other than its nearest one. G_along / broadcast follow the shortest paths.
    c_root, c_len = itp.chain_roots(g, dist, "parent")
    g_root, g_len = itp.chain_roots(g, dist, "path")
    area = {s: c_root.count(s) for s in sources}
    return {
        "graph": g,
        "dist": np.array(dist),
        "hops": np.array(itp.hop_distances(g, sources)),
        "bcast": np.array([val[o] if o >= 0 else val[v] for v, o in enumerate(g_root)]),
        "area": area,
        "count_in": np.array([float(area[o]) if o >= 0 else 1.0 for o in g_root]),
        # rounds to converge: gradient (its paths' hops), then C (parent chains), then G_along
        "rounds": 2 * g_len + c_len + 4,
    }


def check(sw: dict, schedule: str, backend: str = "numpy") -> None:
    exs = [
        expected(sw["positions"][b], float(sw["radii"][b]), sw["sensors"]["src"][b], val)
        for b, val in enumerate(sw["sensors"]["val"])
    ]
    rounds = max(ex["rounds"] for ex in exs)
    if schedule == "random":
        rounds = 6 * rounds + 10  # each device fires with probability 0.5 per round
    res = itp.engine_run(
        e_exact, sw["positions"], sw["radii"], sw["sensors"], rounds, schedule, backend, False
    )
    d, dh, c, bc, ci = (np.asarray(x) for x in res.outputs)
    for b in range(B):
        src, ex = sw["sensors"]["src"][b], exs[b]
        label = f"replica {b} ({schedule}, {backend})"
        itp.assert_close(d[b], ex["dist"], f"gradient = Dijkstra, {label}", tol=1e-12)
        np.testing.assert_array_equal(dh[b], ex["hops"], err_msg=f"hop gradient = BFS, {label}")
        itp.assert_close(bc[b], ex["bcast"], f"broadcast = nearest source's value, {label}")
        for s, size in ex["area"].items():
            assert c[b, s] == size, f"C sum at source {s}: {c[b, s]} != {size}, {label}"
        np.testing.assert_array_equal(ci[b], ex["count_in"], err_msg=f"count_in, {label}")
        if src.sum() == 1:  # a single source: C counts its connected component
            s = int(np.flatnonzero(src)[0])
            comp = itp.components(ex["graph"])
            assert c[b, s] == comp.count(comp[s]), f"C = component size, {label}"


@st.composite
def graphs(draw: st.DrawFn) -> dict:
    n = draw(st.integers(2, 25) | st.integers(12, 25))
    seed = draw(st.integers(0, 2**31 - 1))
    radii = draw(st.lists(st.floats(1.0, 6.0), min_size=B, max_size=B))
    single = draw(st.booleans())
    rng = np.random.default_rng(seed)
    sens = itp.random_sensors(rng, B, n)
    if single:
        src = np.zeros((B, n), dtype=bool)
        src[np.arange(B), rng.integers(0, n, B)] = True
        sens["src"] = src
    return {
        "n": n,
        "positions": itp.random_positions(rng, B, n),
        "radii": np.asarray(radii),
        "sensors": sens,
    }


@settings(max_examples=25, deadline=None, derandomize=True, database=None)
@given(graphs())
def test_exact_sync(sw: dict) -> None:
    check(sw, "sync")


@settings(max_examples=8, deadline=None, derandomize=True, database=None)
@given(graphs())
def test_exact_random_schedule(sw: dict) -> None:
    check(sw, "random")


def test_exact_jax() -> None:
    pytest.importorskip("jax")
    n = 18
    rng = np.random.default_rng(11)
    sens = itp.random_sensors(rng, B, n)
    sens["src"][0] = np.arange(n) == 3  # replica 0: a single source
    sw = {
        "n": n,
        "positions": itp.random_positions(rng, B, n),
        "radii": np.array([2.0, 3.0, 4.5]),
        "sensors": sens,
    }
    check(sw, "random", "jax")
