"""The round: ``(state, inbox, sensors) -> (outputs, export, state')``, a pure function.

:func:`evaluate` runs a program once for every device of every replica. The state and the
export are plain dicts ``path -> arrays`` (pytrees), so a round can be jitted and a run scanned
with JAX. :func:`initial` discovers the structure from one evaluation and returns a state and an
export in which nothing is alive yet (every ``rep`` starts from its init; no neighbour has sent
anything).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .context import Context, EmptyInbox, RoundEnv, pop, push
from .errors import NestedNeighbourFieldError
from .purity import discover
from .tree import flatten, unflatten
from .values import Field, NbrField

Program = Callable[[], Any]


def evaluate(program: Program, env: RoundEnv, state: dict[str, Any]) -> tuple[Any, dict, dict]:
    """Evaluate one round of ``program`` for all devices.

    Args:
        program: a function of no arguments written with the constructs.
        env: the platform's inputs for this round (sensors, neighbours, inbox, time...).
        state: the state after the previous round (``{}`` for none).
    Returns:
        ``(outputs, export, new_state)``: outputs is the program's result with every leaf an
        array of leading axes ``(B, N)``; export maps path → (value leaves, domain mask);
        new_state maps path → ``{"alive", "v"[, "sig"]}``.
    """
    ctx = Context(env, state)
    push(ctx)
    try:
        result = program()
    finally:
        pop()
    leaves, struct = flatten(result)
    out = []
    for leaf in leaves:
        if isinstance(leaf, NbrField):
            raise NestedNeighbourFieldError(
                "the program returned a neighbour field; a program's outputs are local values. "
                "Reduce it first, e.g. nbr(x).min() or nbr_range().mean()."
            )
        if isinstance(leaf, Field):
            out.append(leaf.data)
        else:
            a = env.xp.asarray(leaf)
            out.append(env.xp.broadcast_to(a, ctx.shape + a.shape))
    return unflatten(struct, out), ctx.exports, ctx.state_out


def silence(xp: Any, export: dict, state: dict) -> tuple[dict, dict]:
    """The same structure with nothing alive: masks false, state not alive."""
    ex = {p: (vals, xp.zeros_like(m)) for p, (vals, m) in export.items()}
    st = {}
    for p, e in state.items():
        e2 = dict(e)
        e2["alive"] = xp.zeros_like(e["alive"])
        st[p] = e2
    return ex, st


def initial(program: Program, env: RoundEnv) -> tuple[dict, dict, Any]:
    """Discover the program's structure; return ``(state0, export0, outputs_example)``.

    With JAX the discovery is abstract (traced, nothing is computed). The program is evaluated
    (numpy) or traced (JAX) twice — the first time a program object is run on a backend — and
    refused with
    :class:`~macroswarm.core.purity.ImpureProgramError` if the two differ (Python randomness).
    """
    k = env.nbr_valid.shape[2]
    xp = env.xp
    import numpy as np

    env0 = RoundEnv(**{**env.__dict__, "inbox": EmptyInbox(xp, k)})
    if xp is np:
        out, ex, st = discover(lambda: evaluate(program, env0, {}), program=program)
        ex, st = silence(np, ex, st)
        return st, ex, out
    import jax
    import jax.numpy as jnp

    def f(env_arrays: Any) -> Any:
        e = RoundEnv(**{**env0.__dict__, **env_arrays})
        return evaluate(program, e, {})

    arrays = {k2: v for k2, v in env0.__dict__.items() if k2 not in ("xp", "inbox", "extra")}
    out, ex, st = discover(f, arrays, xp=xp, program=program)
    zeros = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), (ex, st))
    return zeros[1], zeros[0], out
