"""value_and_grad against central finite differences (float64), per the issue's three checks:
the separation weight (mean nearest distance), Vicsek alpha (order), the formation gain (slot
error); forward mode for the first and the last, reverse mode through checkpointed chunks
(several chunks and a remainder) for Vicsek.

The runs are built so that the neighbour set stays the same over the run (everyone in range):
a change of the neighbour set is a jump of the run that no gradient sees (docs/learn.md), and
a finite difference across one would measure the jump.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("jax")

from macroswarm.core import normalize, rep  # noqa: E402
from macroswarm.learn import GradientError, value_and_grad  # noqa: E402
from macroswarm.learn import objectives as obj  # noqa: E402
from macroswarm.metrics import Frame, min_distance, nearest, order  # noqa: E402
from macroswarm.scenarios import find  # noqa: E402
from macroswarm.sim import Simulation, deployments  # noqa: E402
from macroswarm.swarm.flocking import (  # noqa: E402
    cohesion,
    separation,
    vicsek,
)
from macroswarm.swarm.movement import brownian  # noqa: E402

H = 1e-5
TOL = 1e-3


def _check_fd(vg, name, points):
    errors = []
    for x in points:
        _, g = vg({name: x})
        up, _ = vg({name: x + H})
        down, _ = vg({name: x - H})
        fd = (float(up) - float(down)) / (2 * H)
        assert abs(fd) > 1e-6, f"{name}={x}: the objective does not depend on it (fd {fd})"
        errors.append(abs(float(g[name]) - fd) / abs(fd))
    assert max(errors) <= TOL, f"{name}: relative errors {errors}"
    return errors


def vicsek_make(th):
    def program():
        return rep(brownian(), lambda v: normalize(vicsek(v, None, th["alpha"], 0.1))) * 1.0

    return Simulation(
        program,
        deployments.grid((0, 0), (30, 30), step=10, jitter=2.0),
        replicas=2,
        seed=1,
        radius=100.0,  # everyone in range all run long: the neighbour set never changes
        backend="jax",
    )


def separation_make(th):
    def program():
        def step(v):
            return normalize(cohesion(v) * 0.3 + separation(v) * th["w"])

        return rep(brownian(), step) * 1.0

    return Simulation(
        program,
        deployments.grid((0, 0), (18, 18), step=6, jitter=1.5),
        replicas=2,
        seed=3,
        radius=100.0,
        backend="jax",
    )


LINE = find("line")
LINE_P = LINE.resolve({"size": 3, "step": 20.0, "jitter": 3.0, "radius": 200.0, "max_speed": 2.0})


def line_make(th):
    p = dict(LINE_P, **th, seed=0, replicas=2, backend="jax", duration=20.0)
    return LINE.build(p)[0]


def test_vicsek_alpha_reverse_mode_through_chunks():
    vg = value_and_grad(
        vicsek_make,
        lambda r: r.metrics["order"][-4:].mean(),
        20.0,
        metrics={"order": obj.order},
        mode="reverse",
        chunk=3,  # 6 checkpointed chunks and a remainder of 2 samples
    )
    _check_fd(vg, "alpha", [0.2, 0.5, 0.8])


def test_separation_weight_forward_mode():
    vg = value_and_grad(
        separation_make,
        lambda r: r.metrics["nearest"][-1].mean(),
        15.0,
        metrics={"nearest": obj.nearest},
        mode="forward",
    )
    _check_fd(vg, "w", [0.3, 0.8, 1.5])


def test_formation_gain_forward_mode():
    vg = value_and_grad(
        line_make,
        lambda r: r.metrics["e"][-5:].mean(),
        20.0,
        metrics={"e": obj.slot_error(4)},
        every=2,
    )
    _check_fd(vg, "gain", [0.15, 0.3, 0.6])


def test_theta_in_a_host_setting_is_refused():
    def make(th):
        return Simulation(
            lambda: normalize(brownian()),
            deployments.grid((0, 0), (10, 10), step=10),
            radius=th["r"],
            backend="jax",
        )

    vg = value_and_grad(make, lambda r: r.final.motion.pos.sum(), 2.0)
    with pytest.raises(GradientError, match="theta reached a Simulation setting"):
        vg({"r": 15.0})


def test_numpy_simulation_and_bad_settings_are_refused():
    def make(th):
        return Simulation(
            lambda: brownian() * th["a"], deployments.grid((0, 0), (10, 10), step=10), radius=15.0
        )

    with pytest.raises(GradientError, match="backend='jax'"):
        value_and_grad(make, lambda r: r.final.motion.pos.sum(), 2.0)({"a": 1.0})
    with pytest.raises(GradientError, match="mode must be"):
        value_and_grad(make, lambda r: 0.0, 2.0, mode="sideways")
    with pytest.raises(GradientError, match="multiple of dt"):
        value_and_grad(vicsek_make, lambda r: 0.0, 2.5)({"alpha": 0.3})


def test_differentiable_metrics_equal_the_metrics():
    rng = np.random.default_rng(5)
    pos = rng.uniform(0, 20, (2, 7, 3))
    vel = rng.normal(size=(2, 7, 3))
    vel[0, 3] = 0.0  # a standing device
    alive = np.ones((2, 7), bool)
    alive[1, 2] = False
    f = Frame(pos, vel, alive, {}, {}, 0.0)
    for mine, theirs in ((obj.nearest, nearest), (obj.min_distance, min_distance)):
        np.testing.assert_allclose(mine(f, np), theirs(f, np), rtol=1e-12)
    np.testing.assert_allclose(obj.order(f, np), order(f, np), rtol=1e-12)
    # the soft minimum is a lower bound within tau * log(pairs)
    soft = obj.soft_min_distance(0.5)(f, np)
    hard = min_distance(f, np)
    assert np.all(soft <= hard + 1e-12) and np.all(hard - soft <= 0.5 * np.log(21) + 1e-12)


def test_differentiable_metrics_have_finite_gradients_where_the_metrics_do_not():
    import jax
    import jax.numpy as jnp

    pos = jnp.asarray(np.random.default_rng(1).uniform(0, 10, (1, 5, 3)))
    alive = jnp.ones((1, 5), bool)

    def value(metric, p):
        return metric(Frame(p, p * 0 + 1.0, alive, {}, {}, 0.0), jnp).sum()

    assert not np.all(np.isfinite(jax.grad(lambda p: value(nearest, p))(pos)))
    g = jax.grad(lambda p: value(obj.nearest, p))(pos)
    assert np.all(np.isfinite(g)) and np.any(g != 0)
