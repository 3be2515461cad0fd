"""The wire codec: every value type the language has round-trips; bad payloads are refused."""

from __future__ import annotations

import numpy as np
import pytest
from swarm_helpers import loopback_swarm, run_async

from macroswarm.core import ZERO, mid, mux, nbr, rep, share, vec
from macroswarm.lib import C, gradient
from macroswarm.lib.idmap import IdMap
from macroswarm.runtime import CodecError, Layout
from macroswarm.sim import Network

N = 4


def all_kinds():
    """Neighbours exchange floats, ints, bools, vectors, tuples, dicts and id-maps."""
    me = mid()
    f = nbr(me * 1.5).max()
    i = nbr(me).min()
    b = nbr(me == 3).any()
    v = nbr(vec(1.0, 2.0, 3.0) * (me + 1.0)).sum()
    src = me == 0
    t = share(
        (np.inf, ZERO),
        lambda n: (
            mux(src, 0.0, n[0].min(include_self=False) + 1.0),
            mux(src, vec(1.0, 2.0), n[0].min_select(n[1], include_self=False)),
        ),
    )
    d = share(
        {"hops": 0, "seen": False},
        lambda n: {"hops": n["hops"].min() + 1, "seen": n["seen"].any() | (me == 2)},
    )
    ids = C(gradient(me == 0), "union", IdMap.single(N, me * 2.0))
    count = rep(0, lambda c: c + 1)
    return {
        "f": f,
        "i": i,
        "b": b,
        "v": v,
        "t0": t[0],
        "t1": t[1],
        "hops": d["hops"],
        "seen": d["seen"],
        "present": ids.present,
        "ids": ids.values,
        "count": count,
    }


def test_every_value_type_round_trips_and_matches_the_simulator():
    net = Network.grid(2, 2, step=1.0)
    rounds = 12
    ref = net.run(all_kinds, rounds=rounds).outputs
    devs, _, clock, _ = loopback_swarm(all_kinds, net.positions[0])
    run_async(devs, clock, rounds)
    lay = devs[0].layout
    kinds = {np.dtype(d).kind for leaves in lay.leaves for d, _ in leaves}
    assert kinds == {"b", "i", "f"}
    assert any(s == (N,) for leaves in lay.leaves for _, s in leaves)  # the id-map
    assert any(s == (3,) for leaves in lay.leaves for _, s in leaves)  # vectors
    for dv in devs:
        back = lay.decode(lay.encode(dv.export))
        assert back.keys() == dv.export.keys()
        for p, (vals, mask) in dv.export.items():
            np.testing.assert_array_equal(back[p][1], mask)
            for a, b in zip(vals, back[p][0], strict=True):
                assert a.dtype.newbyteorder("<") == b.dtype and a.shape == b.shape
                np.testing.assert_array_equal(a, b)
    for name in ref:
        if name == "count":
            continue  # rounds run differ (asynchronous)
        got, want = np.stack([dv.outputs[name][0, 0] for dv in devs]), ref[name][0]
        if name == "ids":  # a map's values mean something only where an id is present
            got, want = got[ref["present"][0]], want[ref["present"][0]]
        np.testing.assert_allclose(got, want, atol=1e-12, err_msg=name)
    assert np.all(np.stack([dv.outputs["present"][0, 0] for dv in devs])[0])  # id-map at 0


def test_a_payload_is_small_and_its_size_is_checked():
    ex = {"share0": ((np.zeros((1, 1)),), np.ones((1, 1), bool))}
    lay = Layout.of(ex)
    assert lay.size == 9  # one float64 and one mask byte
    with pytest.raises(CodecError, match="payload of 8 bytes"):
        lay.decode(b"\0" * 8)
    with pytest.raises(CodecError, match="paths changed"):
        lay.encode({"nbr1": ex["share0"]})
    with pytest.raises(CodecError, match="only bool, integer and float"):
        Layout.of({"nbr0": ((np.array([["a"]]),), np.ones((1, 1), bool))})
    other = Layout.of({"share0": ((np.zeros((1, 1, 3)),), np.ones((1, 1), bool))})
    assert other.signature() != lay.signature()
