"""``permutation_check``: at the root, whether the valid ranks collected along the tree are
exactly ``0 .. n−1`` — against the exact answer (sort the ranks), for permutations and for the
ways an allocation goes wrong, including a multiset that fools power sums up to the cube."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import Field, mid, sense
from macroswarm.lib import gradient, hops
from macroswarm.sim import Simulation
from macroswarm.swarm import permutation_check
from macroswarm.swarm.pattern.ranking import sticky_parent

N = 13  # the leader (id 0) and 12 followers


def _check(ranks: np.ndarray, valid: np.ndarray, n: int, backend: str) -> bool:
    """The root's verdict after the tree and the sums have settled."""
    rng = np.random.default_rng(7)
    pos = np.zeros((N, 3))
    pos[:, :2] = rng.uniform(0.0, 90.0, (N, 2))

    def program():
        pot = gradient(mid() == 0, hops)
        parent = sticky_parent(pot)
        r, ok = sense("rank"), sense("valid")
        count = Field(r.data * 0 + n)
        return {"ok": permutation_check(parent, ok, r, count), "pot": pot}

    sim = Simulation(
        program, pos, radius=40.0, backend=backend, seed=0,
        sensors={"rank": ranks.astype(np.int64), "valid": valid},
    )  # fmt: skip
    out = sim.run(20.0, record=("ok", "pot")).outputs
    assert np.isfinite(np.asarray(out["pot"])[-1]).all()  # connected: every rank reaches
    return bool(np.asarray(out["ok"])[-1, 0, 0])


def _exact(ranks: np.ndarray, valid: np.ndarray, n: int) -> bool:
    return np.array_equal(np.sort(ranks[valid]), np.arange(n))


PERM = np.concatenate([[0], (np.arange(12) * 5) % 12])  # the leader's entry is not valid
FOLLOWERS = np.arange(N) > 0


def _cases() -> list[tuple[str, np.ndarray, np.ndarray, int]]:
    dup = PERM.copy()
    dup[3] = dup[4]
    gone = FOLLOWERS.copy()
    gone[6] = False
    last = FOLLOWERS & (PERM != 11)  # the follower ranked 11 gone: 0 .. 10 are left
    wide = PERM.copy()
    wide[2] = 40
    # {0, 4, 7, 11} and {1, 2, 9, 10} have the same sums of r, r², r³ (Prouhet–Tarry–Escott):
    # ranks 1, 2, 9, 10 twice and 0, 4, 7, 11 never, which power sums up to the cube pass
    pte = PERM.copy()
    swap = {0: 1, 4: 2, 7: 9, 11: 10}
    for i in range(1, N):
        pte[i] = swap.get(int(PERM[i]), PERM[i])
    return [
        ("permutation", PERM, FOLLOWERS, 12),
        ("a rank twice", dup, FOLLOWERS, 12),
        ("a follower not valid", PERM, gone, 12),
        ("the count too small", PERM, FOLLOWERS, 11),
        ("the count too large", PERM, FOLLOWERS, 13),
        ("a count beyond the swarm", PERM, FOLLOWERS, 10**6),
        ("a negative count", PERM, FOLLOWERS, -1),
        ("a rank out of range", wide, FOLLOWERS, 12),
        ("equal power sums", pte, FOLLOWERS, 12),
        ("one missing, counted right", PERM, last, 11),
    ]


@pytest.mark.parametrize("backend", ["numpy", "jax"])
@pytest.mark.parametrize("case", _cases(), ids=lambda c: c[0])
def test_the_check_is_the_exact_answer(case, backend: str) -> None:
    name, ranks, valid, n = case
    assert _exact(ranks, valid, n) == (name in ("permutation", "one missing, counted right"))
    assert _check(ranks, valid, n, backend) == _exact(ranks, valid, n)


def test_the_power_sums_would_have_passed_the_tricky_multiset() -> None:
    _, ranks, valid, n = _cases()[8]
    r = ranks[valid].astype(float)
    e = np.arange(n, dtype=float)
    assert all((r**p).sum() == (e**p).sum() for p in (0, 1, 2, 3))  # the old fingerprint
    assert not _exact(ranks, valid, n)
