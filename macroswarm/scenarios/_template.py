"""The scenario template: the platform's parameters, declared once, and the one builder.

Every ready scenario takes its platform parameters (deployment, radio, motion, faults,
recording) from :data:`PLATFORM` with :func:`platform`, which picks them by name with the
scenario's defaults, adds its own, and builds its run with :func:`build_run`::

    params = platform(*LATTICE, rows=5, cols=5, radius=40.0)
    params["pull"] = Param(0.1, "weight of sink_at, keeps the radius", float, min=0.0)

    def build(p):
        leader = centre_id(p)
        return build_run(p, program_of(leader, p["pull"]), lattice(p), leader=leader,
                         metrics={"leader_distance": leader_distance(leader)})

A scenario whose platform parameter differs on purpose (a narrower range, a different default
rule) says so where it declares it, with :func:`dataclasses.replace` on the entry.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from .registry import Param

DT = 1.0
"""The tick of every ready scenario, s."""

NOISE_MODEL_HELP = (
    "'pair' (a draw per neighbour vector) or 'position' (the paper's: perceived positions)"
)

PLATFORM: dict[str, Param] = {
    # deployment: n devices, uniform in a box x box square; or a rows x cols (or size x size)
    # jittered lattice, corner at the origin
    "n": Param(100, "devices", int, min=1),
    "box": Param(50.0, "side of the starting square, m", float, min=1.0),
    "rows": Param(6, "lattice rows", int, min=1, max=200),
    "cols": Param(6, "lattice columns", int, min=1, max=200),
    "size": Param(7, "the lattice is size x size drones (paper: 7, 8, 9)", int, min=2),
    "step": Param(10.0, "lattice step, m", float, min=0.01),
    "jitter": Param(2.0, "lattice jitter, ± m", float, min=0.0),
    # radio and motion
    "radius": Param(40.0, "communication range, m", float, min=0.01),
    "max_speed": Param(1.0, "devices' top speed, m/s", float, min=0.0),
    "loss": Param(0.0, "probability that a message is lost", float, min=0.0, max=1.0),
    "noise": Param(0.0, "position perception noise sigma, m", float, min=0.0),
    "noise_model": Param("pair", NOISE_MODEL_HELP, str, choices=("pair", "position")),
    "capacity": Param(
        32,
        "neighbour slots per device at the start, self included (grown as needed; at most n)",
        int,
        min=1,
    ),
    "adaptive_range": Param(
        20,
        "transmit power control: a drone with more than this many in range lowers its "
        "range toward that many (0: everyone in range, the unit disk; else at least the "
        "lattice's neighbours one step away, 4)",
        int,
        min=0,
    ),
    # faults
    "failure_fraction": Param(
        0.0, "fraction of the devices removed (the leader never)", float, min=0.0, max=0.9
    ),
    "failure_at": Param(300.0, "when they are removed, s", float, min=0.0),
    # recording
    "record_every": Param(1.0, "seconds between recorded samples", float, min=0.01),
}
"""Every platform parameter: its default, help, type and range, declared once."""

LATTICE = (
    "rows", "cols", "step", "jitter", "radius", "max_speed", "loss", "noise", "noise_model",
    "record_every",
)  # fmt: skip
"""The platform parameters of a scenario on a rows × cols lattice, in the order shown."""

SIMULATION_KEYS = ("radius", "max_speed", "loss", "noise", "noise_model")
"""The platform parameters :func:`build_run` passes to the Simulation as they are."""


def platform(*names: str, **defaults: Any) -> dict[str, Param]:
    """The platform parameters ``names`` (in that order), ``defaults`` replacing some defaults.

    Raises:
        KeyError: a name (or a default's name) that is not in :data:`PLATFORM`, or a default
            for a parameter not picked.
    """
    unknown = sorted(set(names) - set(PLATFORM))
    if unknown:
        raise KeyError(f"platform: no parameter(s) {unknown}; known: {sorted(PLATFORM)}")
    unpicked = sorted(set(defaults) - set(names))
    if unpicked:
        raise KeyError(f"platform: default(s) for {unpicked}, which are not picked")
    return {
        k: replace(PLATFORM[k], default=defaults[k]) if k in defaults else PLATFORM[k]
        for k in names
    }


def lattice_shape(p: Mapping[str, Any]) -> tuple[int, int]:
    """``(rows, cols)`` of the lattice of ``p``: ``rows`` and ``cols``, else ``size`` twice."""
    if "rows" in p:
        return int(p["rows"]), int(p["cols"])
    return int(p["size"]), int(p["size"])


def n_devices(p: Mapping[str, Any]) -> int:
    """Devices of the lattice of ``p``."""
    rows, cols = lattice_shape(p)
    return rows * cols


def centre_id(p: Mapping[str, Any]) -> int:
    """The id of the device at the centre of the lattice of ``p`` (row ``rows // 2``, column
    ``cols // 2``: id 24 of a 7 × 7 lattice, 36 of 8 × 8, 40 of 9 × 9)."""
    rows, cols = lattice_shape(p)
    return (rows // 2) * cols + cols // 2


def lattice(p: Mapping[str, Any]) -> Any:
    """The jittered lattice of ``p`` (:func:`lattice_shape`; ``step`` and ``jitter``, m),
    corner at the origin, rows along y: a :func:`macroswarm.sim.world.deployments.grid`."""
    from ..sim.world import deployments

    rows, cols = lattice_shape(p)
    end = ((cols - 1) * p["step"], (rows - 1) * p["step"])
    return deployments.grid((0.0, 0.0), end, p["step"], p["jitter"])


def uniform(n: int, side: float) -> Any:
    """``n`` devices uniform in a ``side`` × ``side`` m square, corner at the origin (a fresh
    draw per seed): a :func:`macroswarm.sim.world.deployments.uniform_box`."""
    from ..sim.world import deployments

    return deployments.uniform_box(n, (0.0, 0.0), (side, side))


def build_run(
    p: Mapping[str, Any],
    program: Callable[[], Any],
    deployment: Any,
    *,
    metrics: Mapping[str, Callable[[Any, Any], Any]],
    record: Sequence[str] = (),
    sensors: dict[str, Any] | None = None,
    environment: Any = None,
    leader: int | None = None,
    spare: Sequence[int] = (),
    **simulation: Any,
) -> tuple[Any, dict[str, Any]]:
    """The :class:`~macroswarm.sim.Simulation` of a scenario and its run options.

    The Simulation gets the run settings (``seed``, ``replicas``, ``backend``), the tick
    :data:`DT` and the platform parameters the scenario declared: :data:`SIMULATION_KEYS` as
    they are, ``capacity`` (at most the devices), ``adaptive_range`` (0: none) and, when
    ``failure_fraction`` > 0, a :class:`~macroswarm.sim.Failures` at ``failure_at`` sparing
    ``spare``. The run options are ``record_every``, ``record`` and ``metrics``.

    Args:
        p: the resolved parameters and the run settings.
        program: the aggregate program.
        deployment: the initial positions (a Deployment or ``(N, 3)`` positions, m).
        metrics: name → ``fn(frame, xp) -> (B,)``.
        record: the per-device outputs to record.
        sensors, environment: passed on.
        leader: the leader's id, given as the per-device constant ``leader`` (true at that
            device; the program need not sense it) so that pictures and the viewer mark it.
        spare: the ids failures never remove.
        **simulation: Simulation keywords that replace what ``p`` gives (a value computed from
            the parameters, or a parameter of the scenario's that shares a platform name).
    """
    from ..sim import Failures, Simulation
    from ..sim.world import deployments

    deployment = deployments.resolve(deployment)
    n = deployment.n
    options: dict[str, Any] = {k: p[k] for k in SIMULATION_KEYS if k in p}
    if "capacity" in p:
        options["capacity"] = min(p["capacity"], n)  # no device has more than n slots
    if "adaptive_range" in p:
        options["adaptive_range"] = p["adaptive_range"] or None
    if p.get("failure_fraction", 0.0) > 0:
        options["failures"] = Failures(
            fraction=p["failure_fraction"], at=p["failure_at"], protected=list(spare)
        )
    if leader is not None:
        sensors = {**(sensors or {}), "leader": np.arange(n) == leader}
    options.update(simulation)
    sim = Simulation(
        program,
        deployment,
        replicas=p["replicas"],
        seed=p["seed"],
        dt=DT,
        sensors=sensors,
        environment=environment,
        backend=p["backend"],
        **options,
    )
    run = {"record_every": p["record_every"], "record": tuple(record), "metrics": dict(metrics)}
    return sim, run
