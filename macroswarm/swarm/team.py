"""Team formation (MacroSwarm ``TeamFormationLib``): split a swarm into teams around leaders.

A team gathers around a leader — elected in space with ``S`` or given (a sensor, e.g. the
healers of the paper's rescue case study) — until a ``condition`` holds; then it *freezes*:
its members keep their leader's id for good and stop moving. From then on each team is its own
sub-swarm: :meth:`Team.inside_team` runs a behaviour ``f(leader_id)`` under ``align`` on the
leader's id, so devices of other teams are not neighbours inside ``f``.

Paper / ScaFi name → Python: ``teamFormation`` → :func:`team_formation` (S-elected leaders) and
:func:`team_formation_with_leader` (given leaders), ``isTeamFormed`` → :func:`is_team_formed`,
``countIn`` → :func:`count_in` (from :mod:`macroswarm.lib`), ``Team`` → :class:`Team`,
``insideTeam`` → :meth:`Team.inside_team`.

Example — the paper's listing of Sect. 4.6::

    team = team_formation(
        target_intra=30.0, target_extra=300.0, separation_weight=1.0,
        condition=lambda leader: is_team_formed(leader, target_distance=40.0),
    )
    v = team.inside_team(lambda leader_id: align_with_leader(mid() == leader_id, heading))
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core import ZERO, Field, align, as_field, branch, mid, mux, nbr_range, normalize, rep
from ..core.backend import smallest
from ..lib import C, S, broadcast_along, count_in, gradient
from ..lib.distances import floored_range
from .flocking import separation
from .leader import sink_at
from .neighbourhood import OneHopNeighbourhoodWithinRange

__all__ = [
    "Team",
    "count_in",
    "is_team_formed",
    "team_formation",
    "team_formation_with_leader",
]

Condition = Callable[[Field], Any]


@dataclass
class Team:
    """A device's team (MacroSwarm ``Team``).

    Attributes:
        leader: ``(B, N)`` int, the id of the team's leader (while forming: of the nearest
            leader; frozen once formed).
        is_formed: ``(B, N)`` bool, the team is formed (stays true).
        velocity: ``(B, N, 3)`` m/s, the team-formation velocity (zero once formed).
    """

    leader: Field
    is_formed: Field
    velocity: Field

    def inside_team(self, f: Callable[[Field], Any]) -> Any:
        """Run ``f(leader_id)`` inside the team (MacroSwarm ``insideTeam``).

        Until the team is formed, the team-formation :attr:`velocity`; from the round after,
        ``f(leader_id)`` evaluated under ``align(leader_id)``: each team a sub-swarm, whose
        ``rep``, ``nbr``, ``G``, ``C`` ... see only the team's members.

        Args:
            f: leader id field → velocity field ``(B, N, 3)`` (e.g.
                ``lambda lid: centered_circle(mid() == lid, 50.0, 1.0)``).
        Returns:
            ``(B, N, 3)`` velocity goal, m/s.

        Example:
            >>> v = team.inside_team(lambda lid: sink_at(mid() == lid))
        """
        leader = self.leader
        vel = self.velocity

        def step(state: tuple[Field, Field]) -> tuple[Field, Field]:
            formed, _ = state
            return branch(
                ~formed,
                lambda: (self.is_formed, vel),
                lambda: align(leader, lambda k: (formed | True, f(k))),
            )

        return rep((self.is_formed, vel), step)[1]


def is_team_formed(source: Any, target_distance: float, necessary: int = 1) -> Field:
    """True when every member of the leader's area is close to its neighbours
    (MacroSwarm ``isTeamFormed``), known at every member.

    Each device averages the distances to its ``necessary`` nearest neighbours (+inf with no
    neighbour; with fewer, the sum of those it has over ``necessary``, as the reference); ``C``
    with AND collects at the leader whether every average is ``<= target_distance``; the
    leader broadcasts the verdict along the gradient.

    Args:
        source: boolean field, true at the leader(s).
        target_distance: metres.
        necessary: how many nearest neighbours count (>= 1).
    Returns:
        ``(B, N)`` bool.

    Example:
        >>> formed = is_team_formed(sense("healer"), target_distance=25.0)
    """
    k = int(necessary)
    if k < 1:
        raise ValueError(f"is_team_formed: necessary must be >= 1, got {necessary}")
    potential = gradient(source, floored_range)
    d = nbr_range()
    xp = d.xp
    ranged = xp.where(d.mask[:, :, 1:], d.data[:, :, 1:], np.inf)  # self excluded
    nearest = smallest(xp, ranged, k)
    finite = xp.isfinite(nearest)
    total = xp.where(finite, nearest, 0.0).sum(axis=2)
    average = Field(xp.where(finite.any(axis=2), total / k, np.inf))
    ok = C(potential, "and", average <= target_distance)
    return broadcast_along(potential, ok, floored_range)


def _forming(
    leader: Field, target_intra: float, separation_weight: float, condition: Condition
) -> Team:
    def step(state: tuple[Field, Field, Field]) -> tuple[Field, Field, Field]:
        leader_id, formed, velocity = state
        local_leader = broadcast_along(gradient(leader, floored_range), mid(), floored_range)
        now_formed = condition(leader)
        near = OneHopNeighbourhoodWithinRange(target_intra)
        update = normalize(sink_at(leader) + separation(velocity, near) * separation_weight)
        return (
            mux(formed, leader_id, local_leader),
            formed | now_formed,
            mux(formed, ZERO, update),
        )

    leader_id, formed, velocity = rep((mid(), False, ZERO), step)
    return Team(leader_id, formed, velocity)


def team_formation(
    target_intra: float,
    target_extra: float,
    separation_weight: float,
    condition: Condition,
) -> Team:
    """Split the swarm into teams around leaders elected with ``S`` (MacroSwarm
    ``teamFormation``).

    While its team is not formed, a device takes as leader the nearest of the leaders that
    ``S(target_extra)`` elects, heads to it (``sink_at``) while keeping ``target_intra`` from
    its neighbours (``separation``, weighted), and checks ``condition(leader)``. Once that holds
    at the device, it is frozen: leader id kept, ``is_formed`` true, velocity zero.

    Args:
        target_intra: metres kept between team members (the separation range).
        target_extra: metres, the leaders' spacing (``S`` grain): the size of a team's area.
        separation_weight: weight of separation against the pull to the leader.
        condition: leader field → bool field, e.g.
            ``lambda l: is_team_formed(l, target_intra + 10)``.
    Returns:
        A :class:`Team`.

    Example:
        >>> team = team_formation(30.0, 300.0, 1.0, lambda l: is_team_formed(l, 40.0))
    """
    return _forming(S(target_extra), target_intra, separation_weight, condition)


def team_formation_with_leader(
    leader: Any,
    target_intra: float,
    separation_weight: float,
    condition: Condition,
) -> Team:
    """Team formation around given leaders (MacroSwarm ``teamFormation(center, ...)``).

    Like :func:`team_formation` with ``leader`` in place of ``S``: each device joins its
    nearest leader along the network.

    Args:
        leader: boolean field, true at the leaders (e.g. ``sense("healer")``).
        target_intra: metres kept between team members.
        separation_weight: weight of separation against the pull to the leader.
        condition: leader field → bool field.
    Returns:
        A :class:`Team`.

    Example:
        >>> team = team_formation_with_leader(sense("healer"), 20.0, 2.0,
        ...     lambda l: is_team_formed(l, 25.0) & (count_in(l) > 3))
    """
    return _forming(as_field(leader), target_intra, separation_weight, condition)
