"""Tests for macroswarm.sim.world.search: every method against the all-pairs reference."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from macroswarm.sim.world import search
from macroswarm.sim.world.deployments import grid_positions, random_positions
from macroswarm.sim.world.search import SearchPlan, initial_plan, unit_disk_neighbours

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reference import brute_force_neighbours  # noqa: E402

MODULE_PATH = (
    Path(__file__).resolve().parents[2]
    / "macroswarm"
    / "sim"
    / "world"
    / "search"
    / "cells_numpy.py"
)


def assert_same(got: tuple[np.ndarray, np.ndarray], want: tuple[np.ndarray, np.ndarray]) -> None:
    gi, gv = (np.asarray(a) for a in got)
    wi, wv = want
    assert gi.shape == wi.shape
    assert gv.shape == wv.shape
    np.testing.assert_array_equal(gi, wi)
    np.testing.assert_array_equal(gv, wv)


def assert_slot_convention(idx: np.ndarray, valid: np.ndarray) -> None:
    """Self in slot 0, neighbours strictly ascending, padding idx == self and valid False."""
    n_rep, n_dev, k = idx.shape
    self_ids = np.arange(n_dev)[None, :]
    assert k >= 1
    np.testing.assert_array_equal(idx[..., 0], np.broadcast_to(self_ids, (n_rep, n_dev)))
    assert valid[..., 0].all()
    nbr, nv = idx[..., 1:], valid[..., 1:]
    # Valid slots form a prefix.
    assert not (~nv[..., :-1] & nv[..., 1:]).any()
    np.testing.assert_array_equal(np.where(nv, -1, nbr), np.where(nv, -1, self_ids[..., None]))
    both = nv[..., :-1] & nv[..., 1:]
    assert (np.diff(nbr, axis=-1)[both] > 0).all()
    assert not (nv & (nbr == self_ids[..., None])).any()


def symmetric(idx: np.ndarray, valid: np.ndarray) -> bool:
    n_rep, n_dev, _ = idx.shape
    adj = np.zeros((n_rep, n_dev, n_dev), dtype=bool)
    b, n, s = np.nonzero(valid[..., 1:])
    adj[b, n, idx[..., 1:][b, n, s]] = True
    return bool((adj == adj.transpose(0, 2, 1)).all())


# --------------------------------------------------------------------------------------------
# Position generators
# --------------------------------------------------------------------------------------------


def test_grid_positions_layout() -> None:
    pos = grid_positions(3, 4, 2.0, origin=(1.0, -1.0))
    assert pos.shape == (12, 3)
    assert pos.dtype == np.float64
    r, c = 2, 3
    np.testing.assert_array_equal(pos[r * 4 + c], [1.0 + c * 2.0, -1.0 + r * 2.0, 0.0])
    np.testing.assert_array_equal(pos[1], [3.0, -1.0, 0.0])
    assert grid_positions(0, 5, 1.0).shape == (0, 3)
    with pytest.raises(ValueError, match="step"):
        grid_positions(2, 2, 0.0)
    with pytest.raises(ValueError, match="rows"):
        grid_positions(-1, 2, 1.0)


def test_random_positions_reproducible() -> None:
    a = random_positions(50, box=(10.0, 20.0), replicas=3, seed=7)
    b = random_positions(50, box=(10.0, 20.0), replicas=3, seed=7)
    c = random_positions(50, box=(10.0, 20.0), replicas=3, seed=8)
    assert a.shape == (3, 50, 3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert (a[..., 0] >= 0).all() and (a[..., 0] <= 10).all()
    assert (a[..., 1] >= 0).all() and (a[..., 1] <= 20).all()
    assert (a[..., 2] == 0).all()


# --------------------------------------------------------------------------------------------
# Cell list vs brute force
# --------------------------------------------------------------------------------------------


@st.composite
def point_sets(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray | float, np.ndarray | None]:
    n_rep = draw(st.integers(1, 3))
    n_dev = draw(st.integers(1, 60))
    kind = draw(st.sampled_from(["lattice", "uniform", "3d", "clustered"]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if kind == "lattice":  # exact binary values: many coincident points and ties at d == radius
        pos = rng.integers(0, 8, (n_rep, n_dev, 3)) * 0.5
        if draw(st.booleans()):
            pos[..., 2] = 0.0
    elif kind == "uniform":
        pos = np.zeros((n_rep, n_dev, 3))
        pos[..., :2] = rng.uniform(-5.0, 5.0, (n_rep, n_dev, 2))
    elif kind == "3d":
        pos = rng.uniform(0.0, 4.0, (n_rep, n_dev, 3))
    else:  # a few far-apart clusters: sparse cell coordinates
        centres = rng.uniform(-1e6, 1e6, (4, 3))
        pos = centres[rng.integers(0, 4, (n_rep, n_dev))] + rng.normal(0, 1.0, (n_rep, n_dev, 3))
    # Duplicate some devices exactly.
    n_dup = draw(st.integers(0, n_dev // 3))
    src = rng.integers(0, n_dev, n_dup)
    dst = rng.integers(0, n_dev, n_dup)
    pos[:, dst] = pos[:, src]
    radius: np.ndarray | float
    if draw(st.booleans()):
        radius = draw(st.sampled_from([0.5, 1.0, 1.5, 2.5]))
    else:
        radius = rng.choice([0.5, 1.0, 1.5, 2.5], n_rep)
    active = rng.random((n_rep, n_dev)) < 0.8 if draw(st.booleans()) else None
    return pos, radius, active


@settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(point_sets())
def test_cell_list_matches_brute_force(
    case: tuple[np.ndarray, np.ndarray | float, np.ndarray | None],
) -> None:
    pos, radius, active = case
    got = unit_disk_neighbours(pos, radius, active=active)
    want = brute_force_neighbours(pos, radius, active=active)
    assert_same(got, want)
    assert got[0].dtype == np.int64
    assert_slot_convention(*got)
    assert symmetric(*got)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_sets_match_brute_force(seed: int) -> None:
    pos = random_positions(400, box=(30.0, 30.0), replicas=2, seed=seed)
    for radius in (0.7, 2.0, 5.0):
        assert_same(unit_disk_neighbours(pos, radius), brute_force_neighbours(pos, radius))


def test_inclusive_distance_and_coincident_points() -> None:
    pos = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [0.0, 0.0, 0.0], [3.0, 4.0, 1e-6]])
    idx, valid = unit_disk_neighbours(pos, 5.0)
    assert idx.shape == (1, 4, 4)
    # |p1 - p0| == 5 exactly (inclusive); p3 is just outside (d^2 = 25 + 1e-12).
    np.testing.assert_array_equal(idx[0, 0], [0, 1, 2, 0])
    np.testing.assert_array_equal(valid[0, 0], [True, True, True, False])
    np.testing.assert_array_equal(idx[0, 1], [1, 0, 2, 3])
    np.testing.assert_array_equal(valid[0, 1], [True, True, True, True])
    np.testing.assert_array_equal(idx[0, 2], [2, 0, 1, 2])  # coincident with p0
    assert_same((idx, valid), brute_force_neighbours(pos, 5.0))


def test_grid_degrees() -> None:
    pos = grid_positions(100, 100, 2.0)
    idx, valid = unit_disk_neighbours(pos, 1.5 * 2.0)
    deg = valid[0].sum(axis=1) - 1
    grid_deg = deg.reshape(100, 100)
    assert (grid_deg[1:-1, 1:-1] == 8).all()
    assert (grid_deg[[0, 0, -1, -1], [0, -1, 0, -1]] == 3).all()
    assert (grid_deg[0, 1:-1] == 5).all() and (grid_deg[1:-1, 0] == 5).all()
    assert idx.shape[-1] == 9
    n = 50 * 100 + 50
    np.testing.assert_array_equal(
        idx[0, n], [n, n - 101, n - 100, n - 99, n - 1, n + 1, n + 99, n + 100, n + 101]
    )
    # radius == step exactly: inclusive test gives the 4 orthogonal neighbours.
    idx4, valid4 = unit_disk_neighbours(pos, 2.0)
    assert ((valid4[0].sum(axis=1) - 1).reshape(100, 100)[1:-1, 1:-1] == 4).all()
    np.testing.assert_array_equal(idx4[0, n], [n, n - 100, n - 1, n + 1, n + 100])


def test_small_grid_matches_brute_force_with_ties() -> None:
    pos = grid_positions(12, 9, 0.5, origin=(-2.0, 3.0))
    for radius in (0.5, 0.5 * np.sqrt(2.0), 1.0, 1.25, 1.5):
        assert_same(unit_disk_neighbours(pos, radius), brute_force_neighbours(pos, radius))


def test_per_replica_radius() -> None:
    pos = random_positions(200, box=(20.0, 20.0), replicas=3, seed=4)
    radius = np.array([0.5, 2.0, 4.0])
    idx, valid = unit_disk_neighbours(pos, radius)
    assert_same((idx, valid), brute_force_neighbours(pos, radius))
    for b in range(3):
        ib, vb = unit_disk_neighbours(pos[b], radius[b])
        k = ib.shape[-1]
        np.testing.assert_array_equal(idx[b, :, :k], ib[0])
        np.testing.assert_array_equal(valid[b, :, :k], vb[0])
        assert not valid[b, :, k:].any()


def test_active_mask() -> None:
    pos = random_positions(150, box=(10.0, 10.0), replicas=2, seed=5)
    active = np.random.default_rng(0).random((2, 150)) < 0.6
    pos[~active] = np.nan  # positions of inactive devices are ignored
    idx, valid = unit_disk_neighbours(pos, 1.5, active=active)
    assert_same((idx, valid), brute_force_neighbours(pos, 1.5, active=active))
    assert_slot_convention(idx, valid)
    # Inactive devices: only themselves; and nobody lists them.
    assert not valid[~active][:, 1:].any()
    b, n, s = np.nonzero(valid[..., 1:])
    assert active[b, idx[..., 1:][b, n, s]].all()
    # Equal to the neighbour search on the active subset, re-indexed.
    for r in range(2):
        ids = np.flatnonzero(active[r])
        si, sv = unit_disk_neighbours(pos[r, ids], 1.5)
        k = si.shape[-1]
        np.testing.assert_array_equal(idx[r, ids, :k], np.where(sv[0], ids[si[0]], ids[:, None]))
        np.testing.assert_array_equal(valid[r, ids, :k], sv[0])


def test_three_d_positions() -> None:
    rng = np.random.default_rng(11)
    pos = rng.uniform(0.0, 6.0, (2, 300, 3))
    assert_same(unit_disk_neighbours(pos, 1.0), brute_force_neighbours(pos, 1.0))
    # Same (x, y) but different z: not neighbours when dz > radius.
    pts = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0], [0.0, 0.0, 1.0]])
    idx, valid = unit_disk_neighbours(pts, 1.0)
    np.testing.assert_array_equal(idx[0], [[0, 2, 0], [1, 2, 1], [2, 0, 1]])
    np.testing.assert_array_equal(valid[0], [[True, True, False], [True, True, False], [True] * 3])


def test_two_d_input_and_degenerate_sizes() -> None:
    pos = grid_positions(3, 3, 1.0)
    idx, valid = unit_disk_neighbours(pos, 1.0)
    assert idx.shape == (1, 9, 5)
    idx, valid = unit_disk_neighbours(np.zeros((2, 1, 3)), 1.0)
    assert idx.shape == (2, 1, 1) and valid.all()
    idx, valid = unit_disk_neighbours(np.zeros((2, 0, 3)), 1.0)
    assert idx.shape == (2, 0, 1)
    idx, valid = unit_disk_neighbours(np.zeros((0, 3)), 1.0, capacity=4)
    assert idx.shape == (1, 0, 4)
    idx, valid = unit_disk_neighbours(np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]), 1.0)
    assert idx.shape == (1, 2, 1)
    idx, valid = unit_disk_neighbours(
        np.zeros((4, 3)), 1.0, active=np.array([True, False, False, False])
    )
    assert idx.shape == (1, 4, 1)


# --------------------------------------------------------------------------------------------
# Capacity and validation
# --------------------------------------------------------------------------------------------


def test_capacity_padding_and_overflow() -> None:
    pos = grid_positions(10, 10, 1.0)
    idx, valid = unit_disk_neighbours(pos, 1.5)
    assert idx.shape == (1, 100, 9)
    idx12, valid12 = unit_disk_neighbours(pos, 1.5, capacity=12)
    assert idx12.shape == (1, 100, 12)
    np.testing.assert_array_equal(idx12[..., :9], idx)
    np.testing.assert_array_equal(valid12[..., :9], valid)
    np.testing.assert_array_equal(
        idx12[..., 9:], np.broadcast_to(np.arange(100)[:, None], (100, 3))[None]
    )
    assert not valid12[..., 9:].any()
    assert_same(unit_disk_neighbours(pos, 1.5, capacity=9), (idx, valid))
    with pytest.raises(ValueError, match=r"max degree found is 8.*capacity >= 9"):
        unit_disk_neighbours(pos, 1.5, capacity=5)
    idx1, valid1 = unit_disk_neighbours(pos, 0.5, capacity=1)
    assert idx1.shape == (1, 100, 1)
    for bad in (0, -3, 2.5, True, "4"):
        with pytest.raises(ValueError, match="capacity"):
            unit_disk_neighbours(pos, 1.5, capacity=bad)


@pytest.mark.parametrize(
    ("positions", "radius", "active", "match"),
    [
        (np.zeros((5, 2)), 1.0, None, r"\(B, N, 3\) or \(N, 3\)"),
        (np.zeros((2, 5, 3, 1)), 1.0, None, r"\(B, N, 3\) or \(N, 3\)"),
        (np.zeros(3), 1.0, None, r"\(B, N, 3\) or \(N, 3\)"),
        (np.zeros((5, 3)), 0.0, None, "radius"),
        (np.zeros((5, 3)), -1.0, None, "radius"),
        (np.zeros((5, 3)), np.nan, None, "radius"),
        (np.zeros((5, 3)), np.inf, None, "radius"),
        (np.zeros((2, 5, 3)), np.array([1.0, 1.0, 1.0]), None, "radius"),
        (np.zeros((2, 5, 3)), np.array([1.0, -1.0]), None, "radius"),
        (np.array([[0.0, np.nan, 0.0], [1.0, 1.0, 1.0]]), 1.0, None, "finite"),
        (np.array([[0.0, np.inf, 0.0], [1.0, 1.0, 1.0]]), 1.0, None, "finite"),
        (np.zeros((2, 5, 3)), 1.0, np.ones((5, 2), bool), "active"),
        (np.zeros((2, 5, 3)), 1.0, np.ones((2, 5), int), "active"),
    ],
)
def test_input_validation(
    positions: np.ndarray, radius: float, active: np.ndarray | None, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        unit_disk_neighbours(positions, radius, active=active)
    with pytest.raises(ValueError, match=match):
        brute_force_neighbours(positions, radius, active=active)


def test_module_does_not_import_jax() -> None:
    code = (
        "import importlib.util, sys\n"
        f"spec = importlib.util.spec_from_file_location('nb', {str(MODULE_PATH)!r})\n"
        "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)\n"
        "assert 'jax' not in sys.modules, 'jax imported at module import'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# --------------------------------------------------------------------------------------------
# JAX: the "dense" and "cells" methods behind the one search interface
# --------------------------------------------------------------------------------------------


@pytest.fixture(autouse=True, scope="module")
def _x64():
    """Enable float64 in JAX for the tests of this module (restored afterwards)."""
    old = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    yield
    jax.config.update("jax_enable_x64", old)


def jax_plan(
    method: str, k: int, pos: np.ndarray, radius: float, candidates: tuple = (64,)
) -> SearchPlan:
    if method == "dense":
        return SearchPlan(k)
    lo = pos.reshape(-1, 3).min(axis=0)
    return SearchPlan(k, "cells", candidates, (lo[0], lo[1]), float(radius))


def run_jax(pos, radius, plan, alive=None):
    b, n, _ = pos.shape
    alive = np.ones((b, n), bool) if alive is None else alive
    r = np.broadcast_to(np.asarray(radius, float), (b,))
    fn = jax.jit(lambda p, r, a: search.search(p, r, a, plan))
    return [np.asarray(x) for x in fn(jnp.asarray(pos), jnp.asarray(r), jnp.asarray(alive))]


@pytest.mark.parametrize("method", ["dense", "cells"])
def test_jax_matches_reference_random_3d_and_padding(method: str) -> None:
    pos = random_positions(300, box=(30.0, 30.0), replicas=2, seed=9)
    pos[1, :, 2] = np.random.default_rng(1).uniform(0.0, 2.0, 300)  # z varies in replica 1
    want = brute_force_neighbours(pos, 2.0)
    k = want[0].shape[-1]
    for cap in (k, k + 5):
        idx, valid, overflow, degree = run_jax(pos, 2.0, jax_plan(method, cap, pos, 2.0))
        assert not overflow.any() and int(degree) == k - 1
        assert_same((idx, valid), unit_disk_neighbours(pos, 2.0, capacity=cap))
    assert_same(unit_disk_neighbours(pos, 2.0), want)


@pytest.mark.parametrize("method", ["dense", "cells"])
def test_jax_per_replica_radius_alive_and_ties(method: str) -> None:
    pos = np.stack([grid_positions(12, 12, 1.0)] * 3)  # ties at distance == radius exactly
    radius = np.array([1.0, 1.5, 2.0])
    alive = np.random.default_rng(3).random((3, 144)) < 0.7
    want = brute_force_neighbours(pos, radius, active=alive)
    k = want[0].shape[-1]
    plan = jax_plan(method, k, pos, 2.0)
    idx, valid, overflow, _ = run_jax(pos, radius, plan, alive)
    assert not overflow.any()
    assert_same((idx, valid), want)
    assert_slot_convention(idx, valid)


@pytest.mark.parametrize("n", [1, 2, 63, 64, 65, 127, 128, 129])
def test_dense_words_at_word_boundaries(n: int) -> None:
    """The dense search packs each device's senders into 64-bit words: every size around a
    word's end, with dead devices (masked out as senders and as receivers), is exact."""
    pos = random_positions(n, box=(6.0, 6.0), replicas=2, seed=n)
    alive = np.random.default_rng(n).random((2, n)) < 0.8
    want = brute_force_neighbours(pos, np.array([1.5, 2.5]), active=alive)
    k = want[0].shape[-1]
    idx, valid, overflow, degree = run_jax(pos, [1.5, 2.5], SearchPlan(k), alive)
    assert not overflow.any() and int(degree) == k - 1
    assert_same((idx, valid), want)
    assert_slot_convention(idx, valid)


@pytest.mark.parametrize("method", ["dense", "cells"])
def test_jax_overflow_flags(method: str) -> None:
    pos = np.stack([grid_positions(10, 10, 1.0), grid_positions(10, 10, 3.0)])
    # Replica 0 has degree 8 at radius 1.5, replica 1 has no neighbours at all.
    _, _, overflow, degree = run_jax(pos, 1.5, jax_plan(method, 6, pos, 1.5))
    np.testing.assert_array_equal(overflow, [True, False])
    idx, valid, overflow, degree = run_jax(pos, 1.5, jax_plan(method, 9, pos, 1.5))
    np.testing.assert_array_equal(overflow, [False, False])
    assert int(degree) == 8
    assert_same((idx, valid), brute_force_neighbours(pos, 1.5))
    if method == "cells":  # too few candidates: a window of 5 x 5 cells of 0.75 holds up to 16
        _, _, overflow, _ = run_jax(pos, 1.5, jax_plan(method, 9, pos, 1.5, candidates=(15,)))
        np.testing.assert_array_equal(overflow, [True, False])
        _, _, overflow, _ = run_jax(pos, 1.5, jax_plan(method, 9, pos, 1.5, candidates=(16,)))
        np.testing.assert_array_equal(overflow, [False, False])


def test_exact_method_pads_and_never_overflows() -> None:
    pos = random_positions(80, box=(10.0, 10.0), replicas=2, seed=4)
    idx, valid, overflow, degree = search.search(
        pos, np.array([2.0, 2.0]), None, SearchPlan(50, "exact")
    )
    assert idx.shape[2] == 50 and not overflow.any()
    assert_same((idx, valid), unit_disk_neighbours(pos, 2.0, capacity=50))
    assert degree == int(valid.sum(axis=2).max()) - 1


def test_cells_plan_grows_what_overflowed() -> None:
    """A degree past the slots grows the slots only; otherwise every group's candidates grow."""
    plan = SearchPlan(10, "cells", (8, 12), (0.0, 0.0), 10.0)
    slots = plan.grown(1000, 14)  # a degree of 13 > 9 slots
    assert (slots.capacity, slots.candidates) == (22, (8, 12))
    runs = plan.grown(1000, 7)  # the degree fits: a group's candidates overflowed
    assert (runs.capacity, runs.candidates) == (10, (12, 18))
    assert plan.grown(16, 14).capacity == 16  # capped at the devices
    dense = SearchPlan(10).grown(1000, 7)  # dense: the slots always grow
    assert dense.capacity == 19  # at least one more than before, with headroom


def _group_needs(pos, alive, radius, plan):
    """What each group of ``plan`` must hold at ``pos`` (ascending, without headroom)."""
    from macroswarm.sim.world.search.cells_grid import candidate_counts, capacities_for

    counts = candidate_counts(pos, alive, radius, plan)
    return capacities_for(counts, len(plan.candidates), pos.shape[1])


def test_cells_plan_grows_for_the_crowd_at_the_end_of_the_chunk() -> None:
    """Given the end of the overflowing chunk, both capacities fit it (with headroom): a swarm
    that crowds does not overflow again at once; the groups of sparse devices stay small."""
    rng = np.random.default_rng(3)
    spread = rng.uniform(0.0, 100.0, (1, 200, 3)) * [1, 1, 0]
    crowd = spread.copy()
    crowd[0, :60, :2] = rng.uniform(40.0, 45.0, (60, 2))  # 60 devices in a 5 m square
    radius = np.array([10.0])
    alive = np.ones((1, 200), bool)
    plan = SearchPlan(12, "cells", (16, 16, 16, 16), (-20.0, -20.0), 10.0)
    grown = plan.grown(200, 12, (crowd, alive, radius))
    idx, valid = unit_disk_neighbours(crowd, radius)
    assert grown.capacity >= int(valid.sum(axis=2).max()) >= 60
    need = _group_needs(crowd, alive, radius, grown)
    assert all(c >= t for c, t in zip(grown.candidates, need, strict=True)) and need[-1] >= 60
    assert grown.candidates[0] == 16  # the sparse devices' group did not grow
    assert list(grown.candidates) == sorted(grown.candidates)
    # nothing larger needed at the end (the overflow was mid-chunk): every group grows
    roomy = SearchPlan(40, "cells", (30, 40), (-20.0, -20.0), 10.0)
    calm = roomy.grown(200, 5, (spread, alive, radius))
    assert calm.capacity == 40 and calm.candidates == (45, 60)


@pytest.mark.parametrize("adapt", [None, 6])
def test_cells_search_has_no_box_to_leave(adapt) -> None:
    """The cells tile the plane: a swarm far from where its plan was made (200 km away, on
    either side of the origin, and spread 10 times wider) is searched exactly with the same
    candidates, with and without adaptive ranges."""
    from macroswarm.sim.world.search.ranges import settled_ranges

    rng = np.random.default_rng(4)
    start = rng.uniform(0.0, 300.0, (2, 400, 3)) * [1, 1, 0.1]
    radius = np.array([20.0, 16.0])
    plan, _ = initial_plan(start, radius, 40, "cells")
    away = start * [10, 10, 1] + [[[2e5, -2e5, 0.0]], [[-2e5, 3e5, 5.0]]]
    away[:, :100] = start[:, :100] + [[[2e5, -2e5, 0.0]], [[-2e5, 3e5, 5.0]]]  # a dense part
    ranges = settled_ranges(away, radius, adapt) if adapt else None
    plan = replace(plan, adapt=adapt or 0)
    fn = jax.jit(lambda p, r, a, g: search.search(p, r, a, plan, g))
    args = (jnp.asarray(away), jnp.asarray(radius), jnp.ones((2, 400), bool))
    out = fn(*args, None if ranges is None else jnp.asarray(ranges))
    idx, valid, overflow, _ = (np.asarray(x) for x in out)
    assert not overflow.any()
    want = unit_disk_neighbours(away, radius, capacity=plan.capacity, ranges=ranges)
    assert_same((idx, valid), want)


def test_cells_groups_follow_the_density_and_stay_exact() -> None:
    """A sparse swarm with a dense core: the devices are grouped by their candidates, so the
    sparse groups scan far fewer than the core's; the result is the unit disk all the same, and
    a last group one candidate short of the core's largest count overflows."""
    from macroswarm.sim.world.search.cells_grid import candidate_counts

    rng = np.random.default_rng(11)
    pos = rng.uniform(0.0, 400.0, (2, 600, 3)) * [1, 1, 0]
    pos[:, :120, :2] = rng.uniform(190.0, 210.0, (2, 120, 2))  # 120 devices in a 20 m square
    radius = np.array([15.0, 12.0])
    plan, _ = initial_plan(pos, radius, None, "cells")
    assert len(plan.candidates) == 4 and plan.candidates[0] * 4 < plan.candidates[-1]
    idx, valid, overflow, degree = run_jax(pos, radius, plan)
    assert not overflow.any()
    assert_same((idx, valid), unit_disk_neighbours(pos, radius, capacity=plan.capacity))
    most = int(candidate_counts(pos, None, radius, plan).max())
    tight = replace(plan, candidates=(*plan.candidates[:-1], most - 1))
    assert run_jax(pos, radius, tight)[2].any()
    exact = replace(plan, candidates=(*plan.candidates[:-1], most))
    assert not run_jax(pos, radius, exact)[2].any()
