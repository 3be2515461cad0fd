"""The round's state and export are named pytrees (core.state): Kept per kept path, Sent per
exported path, a None ``sig`` outside every ``align``; they pass through jit, scan and grad."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import Kept, Sent, align, mid, nbr, rep
from macroswarm.core.context import EmptyInbox, RoundEnv
from macroswarm.core.round import evaluate
from macroswarm.engine.commit import tree_replace, tree_where


def _env(xp, b: int = 1, n: int = 3, k: int = 2) -> RoundEnv:
    return RoundEnv(
        xp=xp,
        ids=xp.broadcast_to(xp.arange(n, dtype=np.int64), (b, n)),
        seed=xp.zeros(b, dtype=np.int64),
        tick=0,
        time=xp.zeros((b, n)),
        dt=xp.ones((b, n)),
        sensors={},
        nbr_vector=xp.zeros((b, n, k, 3)),
        nbr_valid=xp.ones((b, n, k), bool),
        inbox=EmptyInbox(xp, k),
    )


def program():
    count = rep(0.0, lambda c: c + 1.0)
    keyed = align(mid() % 2, lambda key: rep(0.0, lambda c: c + 2.0))
    return count + keyed + nbr(count).min()


def test_a_round_returns_kept_and_sent() -> None:
    _, export, state = evaluate(program, _env(np), {})
    assert state and all(isinstance(e, Kept) for e in state.values())
    assert export and all(isinstance(e, Sent) for e in export.values())
    sigs = [e.sig for e in state.values()]
    assert any(s is None for s in sigs) and any(s is not None for s in sigs)  # root / align
    for e in state.values():
        assert e.alive.shape == (1, 3) and all(v.shape[:2] == (1, 3) for v in e.v)
    for e in export.values():
        assert e.mask.shape == (1, 3) and all(v.shape[:2] == (1, 3) for v in e.leaves)


def test_commit_keeps_the_named_tuples_and_none() -> None:
    _, _, state = evaluate(program, _env(np), {})
    fire = np.array([[True, False, True]])
    for new in (tree_where(np, fire, state, state), tree_replace(np, state, state)):
        for p, e in new.items():
            assert isinstance(e, Kept) and (e.sig is None) == (state[p].sig is None)


def test_state_is_a_jax_pytree_through_jit_scan_and_grad() -> None:
    jax = pytest.importorskip("jax")
    jnp = jax.numpy
    jax.config.update("jax_enable_x64", True)

    def loss(x0):
        _, _, st0 = evaluate(program, _env(jnp), {})

        def body(st, _):
            out, _, st2 = evaluate(program, _env(jnp), st)
            return tree_replace(jnp, st2, st), (out * x0).sum()

        st, ys = jax.lax.scan(body, st0, None, length=3)
        return ys.sum(), st

    total, st = jax.jit(loss)(2.0)
    assert all(isinstance(e, Kept) for e in st.values())
    assert any(e.sig is None for e in st.values()) and any(e.sig is not None for e in st.values())
    g = jax.grad(lambda x: loss(x)[0])(2.0)
    np.testing.assert_allclose(g, total / 2.0)
    want, _ = loss(2.0)  # unjitted: the same
    np.testing.assert_allclose(total, want)
