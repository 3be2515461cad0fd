"""Swarm planning (MacroSwarm ``PlanMovementLib``): a sequence of behaviours with goals.

A *plan* is a behaviour (what velocity to produce) and a goal (a boolean condition that ends
it). A *mission* runs plans one after the other, once or over and over; a leader decides when
the current plan is done and everyone follows its plan index::

    goal_one, goal_two = (100.0, 0.0), (100.0, 100.0)
    v = execute.once(
        plan(go_to(goal_one)).end_when(is_close(goal_one)),
        plan(go_to(goal_two)).end_when(is_close(goal_two)),
    ).run()

As in the reference, *every* plan's behaviour and condition is evaluated in every round (the
program's structure does not depend on data) and the current plan's velocity is output.
Behaviours and conditions may be given as values or as zero-argument functions (called every
round).

A led mission spreads the leader's plan index with :func:`~macroswarm.lib.broadcast`; keep the
devices apart while they travel (compose the behaviours with
:func:`~macroswarm.swarm.flocking.separation`): devices collapsed on one point give each other
zero-length hops, keep passing an old index around and miss the leader's switch.

Paper / ScaFi name → Python: ``plan(behaviour).endWhen(condition)`` →
``plan(behaviour).end_when(condition)``, ``execute.once`` / ``execute.repeat`` →
:meth:`execute.once` / :meth:`execute.repeat`, ``.run()`` → :meth:`Mission.run`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core import Field, mid, mux, rep
from ..core.vector import ZERO
from ..lib import broadcast


def _eval(x: Any) -> Any:
    return x() if callable(x) else x


@dataclass(frozen=True)
class Plan:
    """One step of a mission: a behaviour (velocity field) and the condition that ends it.

    Build with :func:`plan` and :meth:`end_when`.

    Attributes:
        behaviour: velocity field ``(B, N, 3)`` m/s, or a zero-argument function giving one.
        condition: boolean field ``(B, N)``, a bool, or a zero-argument function giving one;
            ``False`` (the default) never ends the plan.
    """

    behaviour: Any
    condition: Any = False

    def end_when(self, condition: Any) -> Plan:
        """The same plan, ending when ``condition`` holds (at the leader).

        Args:
            condition: boolean field ``(B, N)``, a bool, or a zero-argument function.
        Returns:
            A new :class:`Plan`.
        """
        return Plan(self.behaviour, condition)


def plan(behaviour: Any) -> Plan:
    """A plan that performs ``behaviour`` (MacroSwarm ``plan``); end it with ``.end_when``.

    Args:
        behaviour: velocity field ``(B, N, 3)``, m/s, or a zero-argument function giving one.
    Returns:
        A :class:`Plan` that never ends until :meth:`Plan.end_when` gives it a condition.

    Example:
        >>> goal = (100.0, 0.0)
        >>> p = plan(go_to(goal)).end_when(is_close(goal))
    """
    return Plan(behaviour)


@dataclass(frozen=True)
class Mission:
    """A sequence of plans run once or repeatedly; :meth:`run` evaluates it.

    Attributes:
        plans: the plans, in order.
        repeat: restart from the first plan after the last (else stand still at the end).
    """

    plans: tuple[Plan, ...]
    repeat: bool = False

    def run_with_index(self, lead: Any = True) -> tuple[Field, Field]:
        """Like :meth:`run`, also returning the index of the plan being executed.

        Returns:
            ``(index, velocity)``: int field ``(B, N)`` (``len(plans)`` once a ``once``
            mission is over) and velocity field ``(B, N, 3)``, m/s.
        """
        n = len(self.plans)
        ids = mid()
        behaviours = [_eval(p.behaviour) for p in self.plans]
        conditions = [_eval(p.condition) for p in self.plans]
        xp = ids.xp
        zero_i = Field(xp.zeros(ids.data.shape, dtype=np.int64))
        out: dict[str, Any] = {}

        def step(index: Any) -> Any:
            current = broadcast(lead, index)
            velocity: Any = ZERO
            done: Any = False
            for i in range(n):
                here = current == i
                velocity = mux(here, behaviours[i], velocity)
                done = mux(here, conditions[i], done)
            advance = (ids == ids) & lead & done & (current < n)
            nxt = mux(advance, current + 1, current)
            if self.repeat:
                nxt = mux(nxt >= n, 0, nxt)
            out["current"], out["velocity"] = current, velocity
            return nxt

        rep(zero_i, step)
        velocity = mux(out["current"] < n, out["velocity"], ZERO)
        if not isinstance(velocity, Field):
            velocity = Field(xp.zeros(ids.data.shape + (3,)) + velocity)
        return out["current"], velocity

    def run(self, lead: Any = True) -> Field:
        """Execute the mission (MacroSwarm ``.run()``).

        A ``rep`` holds the plan index. The index used is the one the nearest ``lead`` device
        holds (:func:`~macroswarm.lib.broadcast`); the leader advances it when the current
        plan's condition holds *at the leader*. After the last plan, ``once`` stands still and
        ``repeat`` restarts from the first.

        Args:
            lead: boolean field ``(B, N)`` of the devices that decide; ``True`` (the default)
                makes every device its own leader, following the plans on its own.
        Returns:
            Velocity field ``(B, N, 3)``, m/s: the current plan's behaviour.

        Example:
            >>> m = execute.repeat(plan(go_to(a)).end_when(is_close(a)),
            ...                    plan(go_to(b)).end_when(is_close(b)))
            >>> v = m.run(mid() == 0)      # device 0 leads, everyone does its plan
        """
        return self.run_with_index(lead)[1]


class execute:  # noqa: N801 - the paper's spelling: execute.once(...).run()
    """Build missions (MacroSwarm ``execute``): ``execute.once(p1, p2, ...)`` or
    ``execute.repeat(p1, p2, ...)``.

    Example:
        >>> mission = execute.once(plan(go_to(a)).end_when(is_close(a)), plan(stand_still()))
        >>> v = mission.run()
    """

    @staticmethod
    def once(*plans: Plan) -> Mission:
        """Run the plans in order, then stand still."""
        return Mission(_check(plans), repeat=False)

    @staticmethod
    def repeat(*plans: Plan) -> Mission:
        """Run the plans in order, over and over."""
        return Mission(_check(plans), repeat=True)


def _check(plans: tuple[Any, ...]) -> tuple[Plan, ...]:
    if len(plans) == 1 and isinstance(plans[0], list | tuple):
        plans = tuple(plans[0])
    if not plans:
        raise ValueError("a mission needs at least one plan: execute.once(plan(...), ...)")
    for i, p in enumerate(plans):
        if not isinstance(p, Plan):
            raise TypeError(
                f"plan {i} is a {type(p).__name__}; build plans with plan(behaviour)"
                ".end_when(condition)"
            )
    return tuple(plans)


__all__ = ["Mission", "Plan", "execute", "plan"]
