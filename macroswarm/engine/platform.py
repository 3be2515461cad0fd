"""The platform round: what every runner does around one evaluation of a program.

One :func:`aggregate` serves :class:`~macroswarm.sim.Network` (a fixed topology), the
moving-swarm tick of :class:`~macroswarm.sim.Simulation` and the real-device runtime
(``B = N = 1``), as Collektive's ``aggregate`` serves its simulator and its devices alike:

1. evaluate the program for every device (:func:`macroswarm.core.round.evaluate`);
2. check the structure: the round's state (and, if given, its export) has the paths of the
   first round (:func:`~.commit.check_structure`);
3. split the outputs: the velocity goal, the named actuators and the other outputs
   (:func:`split_outputs`);
4. commit where fired: the devices in ``fire`` take the new state, the others keep theirs;
   ``fire=None`` means that every device fired, and the state is replaced without a selection
   (the all-fire shortcut; :func:`~.commit.commit`).

What a runner then does with the export (a gather table, a ring with loss, a radio) and with
the goals (kinematics, a body) is its own.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from ..core.context import RoundEnv
from ..core.round import evaluate
from ..core.state import Export, State
from ..core.types import Array, Program
from .commit import check_structure, commit


class Round(NamedTuple):
    """What one platform round produced, for ``B`` replicas × ``N`` devices.

    Attributes:
        state: the program's state after the round, committed where fired: path →
            :class:`~macroswarm.core.state.Kept`, leaves ``(B, N, ...)``.
        export: this round's export of every device, path →
            :class:`~macroswarm.core.state.Sent` (value leaves ``(B, N, ...)``, domain mask
            ``(B, N)``); not committed: the runner sends or keeps it.
        outputs: the program's result, every leaf ``(B, N, ...)``.
        velocity: the velocity goal, m/s (``(B, N, 3)`` in a swarm), or None.
        actuators: name → actuator goal ``(B, N, ...)``.
        others: the other named outputs, name → leaves ``(B, N, ...)``.
    """

    state: State
    export: Export
    outputs: Any
    velocity: Array | None
    actuators: dict[str, Array]
    others: dict[str, Any]


def aggregate(
    program: Program,
    env: RoundEnv,
    state: State,
    *,
    fire: Array | None = None,
    export: Export | None = None,
) -> Round:
    """One platform round of ``program`` in ``env``, from ``state``.

    Args:
        program: the aggregate program (a function of no arguments).
        env: what the round reads (:func:`~.env.round_env`).
        state: the program's committed state before the round (path →
            :class:`~macroswarm.core.state.Kept`, leaves ``(B, N, ...)``).
        fire: ``(B, N)`` bool, the devices that fire and commit; None: every device fires.
        export: the previous committed export, whose paths this round's must have (None: the
            runner checks the export where it stores it).
    Returns:
        The :class:`Round`: the state committed where fired, the export, the outputs and
        their split.
    """
    out, new_export, new_state = evaluate(program, env, state)
    check_structure(new_state, state)
    if export is not None:
        check_structure(new_export, export)
    velocity, actuators, others = split_outputs(out)
    return Round(
        state=commit(env.xp, fire, new_state, state),
        export=new_export,
        outputs=out,
        velocity=velocity,
        actuators=actuators,
        others=others,
    )


def split_outputs(out: Any) -> tuple[Any, dict[str, Any], dict[str, Any]]:
    """``(velocity or None, actuators, other outputs)`` of a program's result.

    A program returns a velocity field ``(B, N, 3)``, or a dict with ``"velocity"``, optionally
    ``"actuators"`` (a dict of fields) and any other named outputs.
    """
    if isinstance(out, dict):
        acts = out.get("actuators", {})
        if not isinstance(acts, dict):
            raise ValueError(
                "the program's 'actuators' output must be a dict of named fields, e.g. "
                "{'heal': field}; got " + type(acts).__name__
            )
        others = {k: v for k, v in out.items() if k not in ("velocity", "actuators")}
        return out.get("velocity"), dict(acts), others
    return out, {}, {}


__all__ = ["Round", "aggregate", "split_outputs"]
