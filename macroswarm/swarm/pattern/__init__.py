"""Pattern formation (MacroSwarm ``PatternFormationLib``, built on ``formShape``).

A leader collects who its followers are (and, for the distance-based allocation, where they are)
with ``C``, assigns each one a *slot* — an offset from the leader — and sends the assignment
back with ``G``. Every follower moves toward ``leader position + offset``, knowing where the
leader is from the hop-by-hop sum of neighbour vectors along the gradient. The shapes are
self-stabilising and self-healing: remove followers and the survivors re-form the shape.

Modules: :mod:`.shapes` (where the slots are: :class:`Line`, :class:`Circle`, :class:`VShape`),
:mod:`.allocation` (who takes which slot: :data:`id_based`, :data:`distance_based`),
:mod:`.formation` (``formShape`` as sub-blocks, composed by :func:`formation`),
:mod:`.ranking` (:func:`tree_ranked`: slots by a tree over the swarm, kept stable), its state
:mod:`.ranking_state` (:class:`RankingState`) and order rules :mod:`.ranking_order`, and
:mod:`.blocks` (the paper's named blocks).

Paper / ScaFi name → Python:

============================  ==========================================================
``formShape``                 :func:`form_shape` (velocity) / :func:`formation` (all state)
``line``                      :func:`line` (slots: :class:`Line`)
``centeredCircle``            :func:`centered_circle` (slots: :class:`Circle`)
``vShape``                    :func:`v_shape` (slots: :class:`VShape`; the reference's
                              ``radius`` is :meth:`VShape.from_sweep`'s ``sweep``)
``isCircleFormed``            :func:`is_circle_formed`
id-based / distance-based     :data:`id_based`, :data:`distance_based` (:class:`Allocation`)
(new) tree-ranked             :data:`tree_ranked` (:class:`TreeRanked`, O(K) per device)
============================  ==========================================================

Where this differs from the reference, measured on the reference (ScaFi simulator, 7×7
lattice, 150 m step, leader in the centre; see ``docs/blocks.md``):

* **Orientation by the leader.** The reference ``vShape`` orients the V by the ``oldVelocity``
  each device passes in — in the paper's listing, its *own* previous velocity — so slots rotate
  with every follower and the V never forms (mean slot error 720 m). Here every slot is computed
  in the frame of the *leader's* heading (its last non-zero velocity, broadcast), so all
  followers agree. Pass ``old_velocity=`` to :func:`v_shape` to get the reference behaviour.
* **Fresh positions and a proportional approach.** The reference leader computes every
  follower's *displacement* from the relative positions it collected (several rounds old by the
  time they arrive) and sends it back (older still); followers then move at a constant unit
  speed. At the paper's 20 km/h (5.5 m/s) followers overshoot, and the network splits (mean
  error 1013 m). Here the leader sends only the *assignment* (follower → slot offset); each
  follower adds its own leader-relative vector, recomputed every round, and approaches with a
  speed proportional to the remaining distance (a P-controller, ``min(max_speed, gain·|d|)``)
  plus the leader's broadcast velocity (feed-forward), so a moving leader keeps its shape.
  ``approach="unit"`` restores the reference rule (unit direction times ``max_speed``).
* **The V's angle.** ``opening`` is the angle between the arms; the reference's parameter (arms
  ``π − r`` apart) is ``sweep`` (:meth:`VShape.from_sweep`, ``v_shape(..., sweep=r)``).
* **Arms.** The V puts the first half of the ranks on one arm, the rest on the other, as the
  reference does (``arms="halves"``, measured to re-form faster after failures);
  ``arms="alternating"`` alternates ranks between the arms (see :class:`VShape`).

A follower stops once its *own estimate* of its displacement is within ``confidence``, so the
paper's error metric (drones farther than ε from their slot) should use ε ≥ 2 × confidence.
"""

from ...lib.distances import hops
from .allocation import Allocation, DistanceBased, IdBased, distance_based, id_based
from .blocks import centered_circle, form_shape, is_circle_formed, line, v_shape
from .formation import (
    APPROACHES,
    FormationState,
    LeaderNews,
    allocate_slots,
    approach_velocity,
    broadcast_slots,
    collect_members,
    dead_reckoning,
    formation,
    formation_potential,
    slot_of,
)
from .ranking import (
    TreeRanked,
    permutation_check,
    stable_ranks,
    tree_ranked,
    tree_ranks,
)
from .ranking_order import ORDERS, along_halves, compact_ranks, halves_of
from .ranking_state import RankingState
from .shapes import ANCHORS, ARMS, DEFAULT_ARMS, Circle, Line, Shape, VShape

__all__ = [
    "APPROACHES",
    "RankingState",
    "ANCHORS",
    "ARMS",
    "DEFAULT_ARMS",
    "Allocation",
    "Circle",
    "DistanceBased",
    "FormationState",
    "IdBased",
    "LeaderNews",
    "Line",
    "ORDERS",
    "Shape",
    "TreeRanked",
    "VShape",
    "allocate_slots",
    "approach_velocity",
    "broadcast_slots",
    "centered_circle",
    "collect_members",
    "dead_reckoning",
    "distance_based",
    "form_shape",
    "formation",
    "formation_potential",
    "hops",
    "id_based",
    "is_circle_formed",
    "line",
    "permutation_check",
    "slot_of",
    "stable_ranks",
    "tree_ranked",
    "tree_ranks",
    "v_shape",
    "compact_ranks",
    "along_halves",
    "halves_of",
]
