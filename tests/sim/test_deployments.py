"""Deployments: lattice geometry and jitter, random boxes, circles, explicit and CSV positions."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.sim.world import deployments

SEEDS = np.arange(5, dtype=np.uint64)


def test_grid_is_the_papers_lattice_with_bounded_jitter() -> None:
    d = deployments.grid((0, 0), (900, 900), step=150, jitter=12.5)
    assert (d.rows, d.cols, d.n) == (7, 7, 49)
    p = d.positions(SEEDS)
    assert p.shape == (5, 49, 3)
    base = deployments.grid((0, 0), (900, 900), step=150).positions(SEEDS[:1])[0]
    # id = row * cols + col, rows along y; the centre device 24 is the leader's lattice point
    assert np.allclose(base[24], (450, 450, 0)) and np.allclose(base[7], (0, 150, 0))
    off = p - base
    assert np.all(np.abs(off[..., :2]) <= 12.5) and np.all(off[..., 2] == 0)
    # jitter really is spread over [-12.5, 12.5] and differs between replicas
    assert off[..., :2].min() < -10 and off[..., :2].max() > 10
    assert not np.allclose(p[0], p[1])


def test_grid_uneven_bounds_and_steps() -> None:
    d = deployments.grid((0, 0), (95, 40), step=(10, 20))
    assert (d.cols, d.rows) == (10, 3)
    p = d.positions(SEEDS[:1])[0]
    assert p[:, 0].max() == 90 and p[:, 1].max() == 40


def test_uniform_box_and_circle() -> None:
    u = deployments.uniform_box(500, (10, 20), (30, 60)).positions(SEEDS)
    assert u.shape == (5, 500, 3)
    assert u[..., 0].min() >= 10 and u[..., 0].max() <= 30
    assert u[..., 1].min() >= 20 and u[..., 1].max() <= 60 and np.all(u[..., 2] == 0)
    assert abs(u[..., 0].mean() - 20) < 0.5  # uniform: the mean is the centre
    c = deployments.circle(400, (5, 5), 10.0).positions(SEEDS)
    r = np.hypot(c[..., 0] - 5, c[..., 1] - 5)
    assert r.max() <= 10.0 + 1e-9
    assert abs((r <= 10 / np.sqrt(2)).mean() - 0.5) < 0.05  # uniform in the disc (area)
    e = deployments.circle(8, (0, 0), 3.0, on_edge=True).positions(SEEDS[:2])
    assert np.allclose(np.hypot(e[..., 0], e[..., 1]), 3.0) and np.allclose(e[0], e[1])


def test_replica_positions_do_not_depend_on_the_batch() -> None:
    for d in (
        deployments.grid((0, 0), (90, 90), step=10, jitter=2.0),
        deployments.uniform_box(30, (0, 0), (1, 1)),
        deployments.circle(30, (0, 0), 1.0),
    ):
        batch = d.positions(np.arange(10, 18, dtype=np.uint64))
        alone = d.positions(np.array([13], dtype=np.uint64))
        assert np.array_equal(batch[3], alone[0])


def test_explicit_positions_and_csv(tmp_path) -> None:
    e = deployments.explicit([[0, 0], [1, 2]])
    assert e.n == 2 and np.array_equal(e.positions(SEEDS[:3])[2], [[0, 0, 0], [1, 2, 0]])
    f = tmp_path / "pos.csv"
    f.write_text("id,x,y,z\n0,1.5,2,3\n1,4,5,6\n")
    c = deployments.from_csv(f)
    assert np.array_equal(c.positions(SEEDS[:1])[0], [[1.5, 2, 3], [4, 5, 6]])
    assert deployments.resolve(str(f)).n == 2
    per = deployments.explicit(np.zeros((3, 4, 3)))
    with pytest.raises(ValueError, match="3 replicas"):
        per.positions(SEEDS[:2])


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: deployments.grid((0, 0), (10, 10), step=0), "step must be > 0"),
        (lambda: deployments.grid((0, 0), (-10, 10), step=1), "end must be >= start"),
        (lambda: deployments.grid((0, 0), (10, 10), step=1, jitter=-1), "jitter must be >= 0"),
        (lambda: deployments.uniform_box(0, (0, 0), (1, 1)), "n must be an integer >= 1"),
        (lambda: deployments.uniform_box(3, (0, 0), (1,)), "corners"),
        (lambda: deployments.circle(3, (0, 0), -1.0), "radius must be >= 0"),
        (lambda: deployments.explicit(np.zeros((4, 4))), "shape"),
        (lambda: deployments.explicit([[0, np.nan]]), "finite"),
        (lambda: deployments.from_csv("/nonexistent.csv"), "does not exist"),
        (lambda: deployments.resolve(object()), "deployment must be"),
    ],
)
def test_bad_deployments_say_what_is_wrong(make, match) -> None:
    with pytest.raises(ValueError, match=match):
        make()


def test_csv_without_xy_columns(tmp_path) -> None:
    f = tmp_path / "bad.csv"
    f.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="must name columns x and y"):
        deployments.from_csv(f)
    g = tmp_path / "bad2.csv"
    g.write_text("x,y\n1,oops\n")
    with pytest.raises(ValueError, match="line 2"):
        deployments.from_csv(g)
