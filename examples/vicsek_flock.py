"""The paper's flocking schema (Sect. 4.4) with the Vicsek rule.

    rep(initialVelocity) { oldVelocity => flockingOperator(oldVelocity, ..) }

The previous velocity is passed in, the block returns the next one:
``rep(brownian(), v -> normalize(vicsek(v, OneHopNeighbourhood())))``. The same schema runs
``cucker_smale`` and ``reynolds``. Run: ``python examples/vicsek_flock.py``.
"""

from __future__ import annotations

import numpy as np

from macroswarm.core import normalize, rep
from macroswarm.sim import Simulation
from macroswarm.sim.world import deployments
from macroswarm.swarm.flocking import OneHopNeighbourhood, cucker_smale, vicsek
from macroswarm.swarm.movement import brownian


def vicsek_program():
    """The schema with ``vicsek`` (turning rate 0.3, noise 0.1)."""
    q = OneHopNeighbourhood()
    return rep(brownian(), lambda v: normalize(vicsek(v, q, alpha=0.3)))


def cucker_smale_program():
    """The schema with ``cucker_smale`` (strength 0.5 m)."""
    q = OneHopNeighbourhood()
    return rep(brownian(), lambda v: normalize(cucker_smale(v, q, strength=0.5)))


def _order(v: np.ndarray) -> np.ndarray:
    h = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    return np.linalg.norm(h.mean(axis=-2), axis=-1)


def main(quick: bool = False) -> dict[str, float]:
    """Fly 36 drones with each rule for 100 s (40 s when ``quick``).

    Returns:
        ``vicsek_order_start``, ``vicsek_order`` and ``cucker_smale_order``: the order
        parameter (norm of the mean heading; 1 = all aligned) at the first and last second.
    """
    duration = 40.0 if quick else 100.0
    out = {}
    for name, prog in (("vicsek", vicsek_program), ("cucker_smale", cucker_smale_program)):
        sim = Simulation(
            prog, deployments.grid((0, 0), (50, 50), step=10, jitter=3), replicas=2, radius=40.0
        )
        v = sim.run(duration, record=("velocity",)).outputs["velocity"]  # (T, B, N, 3)
        op = _order(v)
        out[f"{name}_order_start"] = float(op[0].mean())
        out[f"{name}_order"] = float(op[-1].min())
    del out["cucker_smale_order_start"]
    return out


if __name__ == "__main__":
    print(main())
