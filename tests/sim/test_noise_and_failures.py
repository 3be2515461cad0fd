"""Perception noise (σ on sensed positions and neighbour vectors, true positions untouched) and
node failures (exact count, removal from the graph, fresh state on return, re-stabilisation)."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import mid, nbr_vector, normalize, rep, sense, vec
from macroswarm.lib import gradient
from macroswarm.sim import Failures, Simulation
from macroswarm.sim.world import deployments


def test_sensed_positions_have_the_requested_sigma_true_positions_untouched() -> None:
    def program():
        return {"velocity": vec(0.5, 0.25), "seen": nbr_vector().sum(include_self=False)}

    pos = np.array([[0.0, 0, 0], [3.0, 4.0, 0]])
    kw = dict(replicas=4, radius=10.0, max_speed=1.0)
    noisy = Simulation(program, pos, noise=[0.0, 1.0, 5.0, 10.0], **kw)
    r = noisy.run(400.0, record=("position", "seen"))
    # the position sensed in the round of a tick is read before that tick's move
    before = np.concatenate([r.initial_positions[None], r.positions[:-1]])
    err = r.outputs["position"] - before
    assert np.all(err[:, 0] == 0) and np.all(err[..., 2] == 0)  # σ = 0; planar: no z noise
    for b, sigma in enumerate([1.0, 5.0, 10.0], start=1):
        s = err[:, b, :, :2].std()
        assert abs(s / sigma - 1) < 0.05, (sigma, s)
        assert abs(err[:, b, :, :2].mean()) < 0.1 * sigma
    # nbr_vector: the true vector (3, 4) from 0 to 1 plus σ per axis
    seen = r.outputs["seen"][:, :, 0, :2] - np.array([3.0, 4.0])
    assert np.allclose(seen[:, 0], 0.0, atol=1e-12)
    for b, sigma in enumerate([1.0, 5.0, 10.0], start=1):
        assert abs(seen[:, b].std() / sigma - 1) < 0.07
    # true positions follow the velocity exactly, whatever the noise
    clean = Simulation(program, pos, noise=0.0, **kw).run(400.0)
    assert np.array_equal(r.positions, clean.positions)


def _shortest_paths(pos: np.ndarray, alive: np.ndarray, radius: float, src: int) -> np.ndarray:
    """Bellman-Ford on the unit-disk graph of the alive devices (independent reference)."""
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    w = np.where((d <= radius) & alive[:, None] & alive[None, :], d, np.inf)
    np.fill_diagonal(w, np.inf)
    dist = np.full(len(pos), np.inf)
    dist[src] = 0.0
    for _ in range(len(pos)):
        dist = np.minimum(dist, (dist[:, None] + w).min(axis=0))
    return np.where(alive, dist, np.inf)


def test_exactly_round_k_n_fail_and_the_survivors_gradient_restabilises() -> None:
    def program():
        return {"velocity": vec(), "d": gradient(mid() == 0), "n": rep(0, lambda c: c + 1)}

    fracs = [0.1, 0.2, 0.3, 0.25]
    sim = Simulation(
        program,
        deployments.grid((0, 0), (900, 900), step=150, jitter=12.5),
        replicas=4,
        radius=200.0,
        failures=Failures(
            fraction=fracs, at=30.0, back_at=[np.inf, np.inf, np.inf, 60.0], protected=[0]
        ),
    )
    r = sim.run(90.0, record=("d", "neighbours", "n"))
    alive = r.alive
    assert np.all(alive[r.times <= 30.0])
    after = (r.times > 30.0) & (r.times <= 60.0)
    removed = (~alive[after]).sum(axis=2)
    assert np.all(removed == np.array([5, 10, 15, 12]))  # round(K · 49); 0.25 · 49 = 12.25
    assert np.all(alive[:, :, 0])  # the protected source never fails
    nb = r.outputs["neighbours"]
    assert np.all(nb[after][~alive[after]] == 0)  # removed: nobody's neighbour
    assert np.all(alive[r.times > 60.0, 3])  # replica 3 came back at 60 s ...
    came_back = ~alive[after][0, 3]
    n_back = r.outputs["n"][r.times == 62.0][0, 3]
    assert np.all(n_back[came_back] == 2)  # ... with fresh state: 2 rounds since 60 s
    # survivors' gradient: shortest paths on the survivors' graph, 30 s after the failure
    t = np.flatnonzero(r.times == 60.0)[0]
    for b in range(3):
        want = _shortest_paths(r.positions[t, b], alive[t, b], 200.0, 0)
        got = r.outputs["d"][t, b]
        ok = np.isfinite(want)
        assert np.allclose(got[ok], want[ok])
        # cut off from the source: the distance keeps rising (count to infinity), far above
        assert np.all(got[alive[t, b] & ~ok] > 2 * want[ok].max())


def test_failure_parameters_are_checked() -> None:
    pos = np.zeros((4, 3))
    with pytest.raises(ValueError, match="fraction must be <= 1"):
        Simulation(lambda: vec(), pos, radius=1.0, failures=Failures(1.5, 1.0))
    with pytest.raises(ValueError, match="back_at must be after"):
        Simulation(lambda: vec(), pos, radius=1.0, failures=Failures(0.5, 2.0, back_at=1.0))
    with pytest.raises(ValueError, match="cannot remove 4 of 4"):
        Simulation(lambda: vec(), pos, radius=1.0, failures=Failures(1.0, 1.0, protected=[0]))


def test_noise_moves_nothing_but_perception() -> None:
    # a program that steers on its noisy perception: trajectories differ, yet σ never enters
    # the integration of positions directly (same goals → same motion)
    def program():
        return normalize(vec(1.0) - sense("position") * 0.0)

    pos = deployments.grid((0, 0), (20, 20), step=10).positions(np.zeros(1, np.uint64))[0]
    a = Simulation(program, pos, radius=15.0, noise=3.0).run(10.0)
    b = Simulation(program, pos, radius=15.0, noise=0.0).run(10.0)
    assert np.array_equal(a.positions, b.positions)
