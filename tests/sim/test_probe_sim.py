"""Bad input to the simulator and the large formations is refused with a message that says
what is wrong and what would be right (cases of an adversarial probe)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from macroswarm.cli import main
from macroswarm.scenarios import get
from macroswarm.scenarios._formation_large import MAX_N, lattice_links
from macroswarm.sim import Network
from macroswarm.sim.world import deployments

LARGE = ("line-large", "v-shape-large", "circle-large")
SETTINGS = {"seed": 0, "replicas": 1, "backend": "numpy", "duration": 40.0}


def _built(name: str, **over):
    sc = get(name)
    p = sc.resolve({"n": 12, "record_every": 10.0, **over})
    return sc.build({**p, **SETTINGS})


def _placed(name: str, **over) -> np.ndarray:
    sim, run = _built(name, **over)
    return np.asarray(sim.run(SETTINGS["duration"], **run).metrics["placed"])[:, 0]


# -- case 1: a neighbour capacity too small for the allocation --------------------------------


@pytest.mark.parametrize("m", [1, 2, 3])
def test_adaptive_range_below_the_lattice_links_is_refused_by_the_cli(m, tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["run", "line-large", "--set", "n=30", "--set", f"adaptive_range={m}"]
              + ["--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2
    assert f"macroswarm: error: --set adaptive_range={m} is below the 4 neighbours" in err
    assert "placed stays near 0" in err and "Use adaptive_range=0 (the unit disk) or >= 4" in err
    assert not out.exists()


@pytest.mark.parametrize("name", LARGE)
def test_adaptive_range_edges(name):
    sc = get(name)
    for ok in (0, 4, 20, 10**9):  # the unit disk, the lattice's links, the default, the max
        assert sc.resolve({"adaptive_range": ok})["adaptive_range"] == ok
    with pytest.raises(ValueError, match=r"adaptive_range=3 is below the 4 neighbours"):
        sc.resolve({"adaptive_range": 3})
    # a lattice of two devices has one link each: 1 keeps it; four (2 x 2) have two each
    assert sc.resolve({"n": 2, "adaptive_range": 1})["adaptive_range"] == 1
    with pytest.raises(ValueError, match=r"adaptive_range=1 is below the 2 neighbours"):
        sc.resolve({"n": 4, "adaptive_range": 1})
    # the check is not the registry's alone: build refuses it too
    with pytest.raises(ValueError, match="adaptive_range=2 is below"):
        sc.build({**sc.resolve({}), "adaptive_range": 2, **SETTINGS})


def test_lattice_links_counts_the_neighbours_one_step_away():
    assert [lattice_links(n) for n in (2, 3, 4, 5, 8, 9, 1000, MAX_N)] == [1, 2, 2, 3, 4, 4, 4, 4]


def test_the_smallest_accepted_adaptive_range_places_everybody():
    assert _placed("line-large", adaptive_range=4)[-1] == 1.0


@pytest.mark.parametrize("capacity", [1, 10**9])
def test_capacity_edges_run_and_place_everybody(capacity):
    # the slots grow as needed from the smallest; the largest is at most n (it asked numpy
    # for a (1, 12, 10**9) neighbour table before)
    sim, _ = _built("line-large", capacity=capacity)
    assert sim.capacity == min(capacity, 12)
    assert _placed("line-large", capacity=capacity)[-1] == 1.0


# -- case 2: Network and deployment constructors ----------------------------------------------


@pytest.mark.parametrize(
    ("args", "kwargs", "message"),
    [
        ((0, 0), {}, r"rows and cols integers >= 1 .*got rows=0"),
        ((-1, 2), {}, r"rows and cols integers >= 1 .*got rows=-1"),
        ((2, 0), {}, r"rows and cols integers >= 1 .*got cols=0"),
        ((2.5, 2), {}, r"rows and cols integers >= 1 .*got rows=2.5"),
        ((2, 2), {"step": 0.0}, r"step must be finite and > 0, got 0.0"),
        ((2, 2), {"step": -1.0}, r"step must be finite and > 0, got -1.0"),
        ((2, 2), {"step": math.nan}, r"step must be finite and > 0, got nan"),
        ((2, 2), {"step": math.inf}, r"step must be finite and > 0, got inf"),
        ((2, 2), {"radius": 0.0}, r"radius must be finite and > 0"),
        ((2, 2), {"replicas": 0}, r"replicas must be an integer >= 1, got 0"),
        ((10**5, 10**5), {}, r"1e\+10 devices, more than the 100,000,000"),
    ],
)
def test_network_grid_refuses_bad_sizes(args, kwargs, message):
    with pytest.raises(ValueError, match=message):
        Network.grid(*args, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n": 0}, r"n must be an integer >= 1, got 0"),
        ({"n": 3, "box": (0.0, 0.0)}, r"box must be > 0 \(a number or a pair \(x, y\), each > 0\)"),
        ({"n": 3, "box": (-1.0, 5.0)}, r"box must be > 0"),
        ({"n": 3, "box": 0.0}, r"box must be > 0"),
        ({"n": 3, "box": (math.nan, 1.0)}, r"box must be finite, got nan"),
        ({"n": 3, "replicas": 0}, r"replicas must be an integer >= 1"),
    ],
)
def test_network_random_refuses_bad_sizes(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Network.random(radius=1.0, **kwargs)


@pytest.mark.parametrize("shape", [(0, 3), (0, 2), (0, 4, 3), (1, 0, 3)])
def test_network_needs_a_device_and_a_replica(shape):
    with pytest.raises(ValueError, match=r"at least one replica and one device.*B, N >= 1"):
        Network(np.zeros(shape), 1.0)


def test_deployments_refuse_no_replica_and_too_many_devices():
    with pytest.raises(ValueError, match=r"at least one replica \(B >= 1\)"):
        deployments.explicit(np.zeros((0, 4, 3)))
    with pytest.raises(ValueError, match=r"1e\+24 devices.*make the step larger"):
        deployments.grid((0, 0), (1e6, 1e6), 1e-6)  # a MemoryError (7 TiB) before
    with pytest.raises(ValueError, match=r"step must be a finite number > 0, got 'a'"):
        deployments.grid_positions(2, 2, "a")
    with pytest.raises(ValueError, match=r"box must be > 0"):
        deployments.random_positions(3, box=(0.0, 1.0))
    # what is valid still is
    assert Network.grid(1, 1).shape == (1, 1)
    assert Network.random(3, 1.0, box=50.0).shape == (1, 3)
    assert deployments.grid_positions(0, 5, 1.0).shape == (0, 3)  # positions may be none


# -- case 5: the declared ranges are what build accepts ---------------------------------------


def _edges(name: str):
    sc = get(name)
    for key, param in sc.params.items():
        lo, hi = param.bounds()
        if lo is not None:
            yield sc, key, param, lo, hi


@pytest.mark.parametrize("name", LARGE)
def test_every_declared_edge_builds_and_a_value_just_outside_is_refused(name):
    for sc, key, param, lo, hi in _edges(name):
        for edge, outside, word in (
            (lo, lo - 1 if param.type is int else np.nextafter(lo, -np.inf), ">="),
            (hi, hi + 1 if param.type is int else np.nextafter(hi, np.inf), "<="),
        ):
            value = param.type(edge)
            over = {key: value} if key == "n" else {"n": 20, key: value}
            sim, run = sc.build({**sc.resolve(over), **SETTINGS})
            assert sim is not None and "metrics" in run, (key, value)
            with pytest.raises(ValueError, match=rf"^{key}=.*: must be {word} "):
                sc.resolve({**over, key: param.type(outside)})


@pytest.mark.parametrize("name", LARGE)
def test_settle_radius_and_record_every_ranges_match_what_runs(name):
    sc = get(name)
    # TreeRanked refuses a negative settle, Simulation a radius of 0, the run a sampling
    # period that is not whole ticks of 1 s: each is now the Param's own bound
    assert sc.params["settle"].bounds()[0] == 0.0
    assert sc.params["radius"].bounds()[0] > 0.0
    assert sc.params["record_every"].bounds()[0] == 1.0
    assert sc.params["n"].bounds()[1] == MAX_N
    for bad, msg in (
        ({"settle": -1.0}, r"settle=-1.0: must be >= 0"),
        ({"radius": 0.0}, r"radius=0.0: must be >= 0.01"),
        ({"record_every": 0.5}, r"record_every=0.5: must be >= 1"),
        ({"n": 10**9}, r"n=1000000000: must be <= 1e\+06"),
    ):
        with pytest.raises(ValueError, match=msg):
            sc.resolve(bad)


def test_list_shows_the_ranges_build_accepts(capsys):
    assert main(["list", "-v"]) == 0
    out = capsys.readouterr().out
    block = out[out.index("line-large") :]
    assert "settle=10.0  (float [0..1e+09])" in block
    assert "capacity=32  (int [1..1e+09])" in block
    assert "record_every=10.0  (float [1..1e+09])" in block
