"""CPU seconds of two numpy scenario runs, to compare two checkouts of the package (A/B).

Runs the 49-drone ``v-shape`` (200 s) and ``vicsek`` (100 s) on numpy, one replica, three times
each, and prints the least CPU time of each. To compare a commit with the working tree::

    git worktree add /tmp/before <commit>
    PYTHONPATH=/tmp/before python bench/bench_numpy_ab.py   # before
    python bench/bench_numpy_ab.py                           # after

Alternate the two a few times on a shared machine; the results go to bench/results/.
"""

from __future__ import annotations

import time

import macroswarm
from macroswarm.scenarios import get

try:
    from macroswarm.experiments.sweeps.batching import build_cell
except ImportError:  # (a checkout from before the experiments/ folders)
    from macroswarm.experiments.batching import build_cell  # type: ignore[no-redef]


def once(name: str, duration: float) -> float:
    """CPU seconds of one run of scenario ``name`` for ``duration`` simulated seconds."""
    p = get(name).resolve({})
    sim, run, _ = build_cell(name, p, [0], "numpy", duration)
    t = time.process_time()
    sim.run(duration=duration, **run)
    return time.process_time() - t


def main() -> None:
    v = min(once("v-shape", 200.0) for _ in range(3))
    f = min(once("vicsek", 100.0) for _ in range(3))
    print(f"{macroswarm.__file__}: v-shape 200 s {v:.3f} CPU s, vicsek 100 s {f:.3f} CPU s")


if __name__ == "__main__":
    main()
