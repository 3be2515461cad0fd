"""The round: ``(state, inbox, sensors) -> (outputs, export, state')``, a pure function.

:func:`evaluate` runs a program once for every device of every replica. The state and the
export are dicts ``path ->`` :class:`~.state.Kept` / :class:`~.state.Sent` (pytrees), so a round
can be jitted and a run scanned with JAX. :func:`discover` (and :func:`initial`, for a ready
environment) learns the structure from one evaluation and returns a state and an export in
which nothing is alive yet (every ``rep`` starts from its init; no neighbour has sent anything).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .context import Context, EmptyInbox, RoundEnv, pop, push
from .errors import NestedNeighbourFieldError
from .purity import discover as checked_discovery
from .state import Export, Sent, State
from .tree import flatten, unflatten
from .values import Field, NbrField

Program = Callable[[], Any]


def evaluate(program: Program, env: RoundEnv, state: State) -> tuple[Any, Export, State]:
    """Evaluate one round of ``program`` for all devices.

    Args:
        program: a function of no arguments written with the constructs.
        env: the platform's inputs for this round (sensors, neighbours, inbox, time...).
        state: the state after the previous round (``{}`` for none).
    Returns:
        ``(outputs, export, new_state)``: outputs is the program's result with every leaf an
        array of leading axes ``(B, N)``; export maps path → :class:`~.state.Sent` (value
        leaves, domain mask); new_state maps path → :class:`~.state.Kept`.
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


def silence(xp: Any, export: Export, state: State) -> tuple[Export, State]:
    """The same structure with nothing alive: masks false, state not alive."""
    ex = {p: Sent(e.leaves, xp.zeros_like(e.mask)) for p, e in export.items()}
    st = {p: e._replace(alive=xp.zeros_like(e.alive)) for p, e in state.items()}
    return ex, st


def discover(
    program: Program, xp: Any, make_env: Callable[..., tuple[RoundEnv, Any]], *args: Any
) -> tuple[State, Export, Any, Any]:
    """The program's structure, from one round on an empty state: the one discovery of every
    runner.

    Args:
        program: the aggregate program.
        xp: numpy or jax.numpy.
        make_env: ``make_env(xp, *args) -> (env, extras)`` builds the first round's environment
            (an :class:`EmptyInbox`: nothing received) and anything else the runner wants the
            structure of (e.g. the sensors it records).
        args: arrays (pytrees) passed to ``make_env``.
    Returns:
        ``(state0, export0, outputs, extras)`` as numpy arrays: the state with nothing alive,
        the export with every mask false, the outputs of the first round and ``extras`` (zeros
        on JAX: there the round is evaluated abstractly with ``jax.eval_shape``, nothing is
        computed).

    The first time a program object is run on a backend it is evaluated (numpy) or traced
    (JAX) twice and refused with :class:`~macroswarm.core.purity.ImpureProgramError` if the
    two differ (Python randomness inside the program).
    """
    import numpy as np

    def first(xp_: Any, *a: Any) -> Any:
        env, extras = make_env(xp_, *a)
        out, ex, st = evaluate(program, env, {})
        return out, ex, st, extras

    if xp is np:
        out, ex, st, extras = checked_discovery(
            lambda *a: first(np, *a), *args, xp=np, program=program
        )
        ex, st = silence(np, ex, st)
        return st, ex, out, extras
    import jax
    import jax.numpy as jnp

    shapes = checked_discovery(lambda *a: first(jnp, *a), *args, xp=jnp, program=program)
    out, ex, st, extras = jax.tree_util.tree_map(lambda s: np.zeros(s.shape, s.dtype), shapes)
    return st, ex, out, extras


def initial(program: Program, env: RoundEnv) -> tuple[State, Export, Any]:
    """Discover the program's structure in ``env``; return ``(state0, export0, outputs)``.

    :func:`discover` for a ready environment (its inbox is replaced by an empty one).
    """
    k = env.nbr_valid.shape[2]
    fields = {k2: v for k2, v in env.__dict__.items() if k2 not in ("xp", "inbox")}

    def make(xp: Any, arrays: dict) -> tuple[RoundEnv, None]:
        return RoundEnv(**{**arrays, "xp": xp, "inbox": EmptyInbox(xp, k)}), None

    st, ex, out, _ = discover(program, env.xp, make, fields)
    return st, ex, out
