"""Why a large V crowds: a kinematic model of the followers' flight (no aggregate program).

The 10 000-drone V at the paper's geometry (150 m lattice, 200 m range, 30 m slots, 90°,
5.5 m/s, the leader at the lattice's centre): each follower flies to its slot at top speed
(the formation's proportional controller, gain 0.5), with the slots allocated

* ``tree``: pre-order ranks along the hop-gradient tree (what the ``tree`` allocation converges
  to on the initial lattice: parent = the lowest-id neighbour with the fewest hops, children
  in id order);
* ``id``: id order (the reference's allocation);
* ``tree`` with the ``lanes`` path: along the slot's ray first, then straight (an alternative
  controller that keeps the swarm at its density).

Every ``--every`` simulated seconds it reports the largest and mean degree within 200 m and the
followers cut off from the leader's component. Usage: ``python bench/bench_formation_crowding.py
[--n 10000] [--every 2000]`` (a few minutes at 10 000; prints a table, touches no file).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from macroswarm.scenarios._formation_large import lattice  # noqa: E402
from macroswarm.sim.world.search import unit_disk_neighbours
from macroswarm.swarm.pattern import VShape  # noqa: E402

RANGE, SPEED, GAIN = 200.0, 5.5, 0.5


def hops_tree_ranks(pos: np.ndarray, leader: int) -> np.ndarray:
    """Pre-order ranks along the hop-gradient tree (−1 at the leader), ``(N,)``."""
    idx, valid = unit_disk_neighbours(pos[None], RANGE)
    idx, valid = idx[0, :, 1:], valid[0, :, 1:]
    n = len(pos)
    hops = np.full(n, np.inf)
    hops[leader] = 0.0
    for h in range(1, n):  # one hop a step, whole-array
        reach = np.where(valid, hops[idx], np.inf).min(axis=1) + 1
        new = (hops == np.inf) & (reach == h)
        if not new.any():
            break
        hops[new] = h
    nb_hops = np.where(valid, hops[idx], np.inf)
    first = np.argmax(nb_hops == nb_hops.min(axis=1, keepdims=True), axis=1)  # lowest id
    parent = np.where(np.arange(n) == leader, -1, idx[np.arange(n), first])
    children: list[list[int]] = [[] for _ in range(n)]
    for i in range(n):  # ids ascending: children in id order
        if parent[i] >= 0:
            children[parent[i]].append(int(i))
    rank = np.full(n, -1)
    stack, r = [leader], 0
    while stack:  # pre-order, children in id order
        i = stack.pop()
        if i != leader:
            rank[i], r = r, r + 1
        stack.extend(reversed(children[i]))
    return rank


def components(pos: np.ndarray, leader: int) -> tuple[np.ndarray, int]:
    """Degrees ``(N,)`` and the number of devices outside the leader's component."""
    idx, valid = unit_disk_neighbours(pos[None], RANGE)
    idx, valid = idx[0], valid[0]
    label = np.arange(len(pos))
    while True:
        new = np.where(valid, label[idx], len(pos)).min(axis=1)
        if (new == label).all():
            break
        label = new
    return valid.sum(axis=1) - 1, int((label != label[leader]).sum())


def positions_at(n: int, times: list[int], order: str = "tree") -> dict[int, np.ndarray]:
    """The model's ``(n, 3)`` positions at each of ``times`` (s), straight flight."""
    out: dict[int, np.ndarray] = {}

    def keep(t: int, p: np.ndarray) -> bool:
        if t in times:
            out[t] = p.copy()
        return t >= max(times)

    fly(n, order, False, 1.0, float(max(times)), keep)
    return out


def fly(
    n: int,
    order: str,
    lanes: bool,
    every: float,
    duration: float,
    visit: Any = None,
) -> list[tuple]:
    """Fly the model; a row ``(t, max degree, mean degree, cut off, in slot)`` every ``every``
    s (none with ``visit``: ``visit(t, positions)`` each second instead, True to stop)."""
    pos, leader = lattice(n, 150.0, 12.5, 0)
    follower = np.arange(n) != leader
    if order == "tree":
        rank = hops_tree_ranks(pos, leader)
    else:
        rank = np.where(follower, np.cumsum(follower) - 1, -1)
    off = VShape(30.0, math.pi / 2)(rank, n - 1, np.array([0.0, 1.0, 0.0]), np)
    target = np.where(follower[:, None], pos[leader] + off, pos)
    ray = off / np.maximum(np.linalg.norm(off, axis=1, keepdims=True), 1e-12)
    p = pos.copy()
    rows = []
    for t in range(int(duration) + 1):
        if visit is not None:
            if visit(t, p):
                break
        elif t % int(every) == 0:
            deg, cut = components(p, leader)
            err = np.linalg.norm(target - p, axis=1)[follower]
            rows.append((t, int(deg.max()), float(deg.mean()), cut, float((err <= 2.0).mean())))
            if rows[-1][-1] >= 0.999:
                break
        d = target - p
        if lanes:  # along the slot's ray until within 50 m of the slot along it
            along = (d * ray).sum(axis=1, keepdims=True)
            d = np.where(np.abs(along) > 50.0, along * ray, d)
        dist = np.linalg.norm(d, axis=1, keepdims=True)
        step = np.minimum(SPEED, GAIN * dist) / np.maximum(dist, 1e-12)
        p = p + np.where(np.linalg.norm(target - p, axis=1, keepdims=True) > 1.0, d * step, 0.0)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--every", type=float, default=2000.0)
    ap.add_argument("--duration", type=float, default=32000.0)
    args = ap.parse_args()
    for order, lanes in (("tree", False), ("id", False), ("tree", True)):
        rows = fly(args.n, order, lanes, args.every, args.duration)
        name = f"{order}{', lanes' if lanes else ''}"
        print(f"\n{name} (N = {args.n})\n| t (s) | max degree | mean degree | cut off | in slot |")
        print("|---|---|---|---|---|")
        for t, mx, mean, cut, ins in rows:
            print(f"| {t} | {mx} | {mean:.1f} | {cut} | {ins:.3f} |")


if __name__ == "__main__":
    main()
