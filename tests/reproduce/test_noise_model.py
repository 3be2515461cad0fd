"""The paper's position-noise model (MacroSwarm Sect. 6.1) beside the per-pair one."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import foldhood_plus, sense
from macroswarm.core.constructs import nbr_vector
from macroswarm.sim import Simulation

P = 5.0
TRUE = np.array([[0.0, 0.0, 0.0], [30.0, 40.0, 0.0]])


def _program():
    v = foldhood_plus(np.zeros(3), lambda a, b: a + b, nbr_vector())
    return {"velocity": np.zeros(3), "nv": v, "pos": sense("position")}


def _run(model: str, ticks: int = 1500) -> object:
    sim = Simulation(_program, TRUE, radius=100.0, noise=P, noise_model=model, seed=3)
    return sim.run(duration=float(ticks), record=("nv", "pos"))


def test_perceived_positions_have_mean_x_and_sigma_p_per_axis():
    res = _run("position")
    err = res.outputs["pos"][:, 0] - TRUE  # (T, N, 3)
    for axis in (0, 1):
        z = err[..., axis].ravel()
        assert abs(z.mean()) < 4 * P / np.sqrt(z.size)
        assert z.std() == pytest.approx(P, rel=0.05)
    assert np.all(err[..., 2] == 0.0)  # planar world: z is exact


def test_neighbour_vectors_follow_from_perceived_positions():
    res = _run("position", ticks=200)
    nv, pos = res.outputs["nv"][:, 0], res.outputs["pos"][:, 0]  # (T, 2, 3)
    # the vector device 0 sees to device 1 is p~1 - p~0, the same tick's perceived positions
    np.testing.assert_allclose(nv[:, 0], pos[:, 1] - pos[:, 0], atol=1e-9)
    np.testing.assert_allclose(nv[:, 0], -nv[:, 1], atol=1e-9)  # shared errors: antisymmetric


def test_pair_model_draws_per_pair():
    res = _run("pair", ticks=1500)
    nv = res.outputs["nv"][:, 0]
    asym = (nv[:, 0] + nv[:, 1])[:, :2].ravel()  # two independent draws: σ·√2 per axis
    assert asym.std() == pytest.approx(P * np.sqrt(2), rel=0.08)
    rel = nv[:, 0, :2] - (TRUE[1] - TRUE[0])[:2]
    assert rel.std() == pytest.approx(P, rel=0.08)


def test_unknown_noise_model_is_refused():
    with pytest.raises(ValueError, match="noise_model must be 'pair'"):
        Simulation(_program, TRUE, radius=100.0, noise_model="gauss")
