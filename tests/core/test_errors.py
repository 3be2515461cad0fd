"""Every misuse raises a specific error whose message says what to do."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import (
    AlignmentError,
    ContextError,
    Field,
    FieldConversionError,
    FieldShapeError,
    FieldTruthError,
    MacroswarmError,
    NbrField,
    NestedNeighbourFieldError,
    RoundEnv,
    UnknownSensorError,
    align,
    branch,
    delta_time,
    evaluate,
    mid,
    mux,
    nbr,
    nbr_range,
    nbr_vector,
    random_uniform,
    rep,
    sense,
    share,
    timestamp,
    vec,
)
from macroswarm.core.context import EmptyInbox
from macroswarm.sim import Network


@pytest.fixture
def net():
    return Network.grid(2, 2)


def run(net, program, **kw):
    return net.run(program, 2, **kw)


# -- truth and conversion ---------------------------------------------------------------------


def _if(f):
    if f:
        return 1
    return 0


def _and(f):
    return f and True


def _or(f):
    return f or True


def _not(f):
    return not f


def _while(f):
    while f:
        break


@pytest.mark.parametrize(
    "use", [_if, _and, _or, _not, _while], ids=["if", "and", "or", "not", "while"]
)
def test_truth_of_a_field_is_an_error_pointing_to_mux_branch(net, use):
    def program():
        use(mid() > 1)
        return mid()

    with pytest.raises(FieldTruthError) as e:
        run(net, program)
    msg = str(e.value)
    for phrase in ("mux", "branch", "align", "one value per device"):
        assert phrase in msg
    assert isinstance(e.value, MacroswarmError) and isinstance(e.value, TypeError)


def test_truth_error_under_jax(net):
    def program():
        return mux(mid() > 1, 1.0, 0.0) if not (mid() > 1) else 0.0

    with pytest.raises(FieldTruthError, match="mux"):
        run(net, program, backend="jax")


def test_truth_of_a_neighbour_field_is_an_error():
    nf = NbrField(np.zeros((1, 1, 2)), np.ones((1, 1, 2), bool))
    with pytest.raises(FieldTruthError, match="branch"):
        bool(nf)


@pytest.mark.parametrize(
    "use, what",
    [
        (float, "float"),
        (int, "int"),
        (range, "integer"),
        (len, "length"),
        (list, "sequence"),
        (lambda f: [0, 1][f], "integer"),
    ],
    ids=["float", "int", "range", "len", "iter", "index"],
)
def test_conversions_of_a_field_are_errors(net, use, what):
    def program():
        use(mid())
        return mid()

    with pytest.raises(FieldConversionError) as e:
        run(net, program)
    assert f"plain Python {what}" in str(e.value)


def test_iterating_a_field_suggests_indexing():
    with pytest.raises(FieldConversionError, match=r"v\.x"):
        a, b, c = Field(np.zeros((1, 2, 3)))


# -- neighbour fields where local values belong -----------------------------------------------


def test_nbr_of_nbr_is_an_error(net):
    with pytest.raises(NestedNeighbourFieldError, match="Reduce it first"):
        run(net, lambda: nbr(nbr(mid())).min().min())


def test_returning_a_neighbour_field_is_an_error(net):
    with pytest.raises(NestedNeighbourFieldError, match="returned a neighbour field"):
        run(net, lambda: nbr(mid()))
    with pytest.raises(NestedNeighbourFieldError, match="returned a neighbour field"):
        run(net, lambda: (mid(), {"r": nbr_range()}))


def test_storing_a_neighbour_field_in_rep_or_share_is_an_error(net):
    with pytest.raises(NestedNeighbourFieldError, match="kept as state"):
        run(net, lambda: rep(0.0, lambda x: nbr(x)))
    with pytest.raises(NestedNeighbourFieldError, match="shared"):
        run(net, lambda: share(0.0, lambda x: x))
    with pytest.raises(NestedNeighbourFieldError, match="pass its .data"):
        Field(NbrField(np.zeros((1, 1, 1)), np.ones((1, 1, 1), bool)))


def test_branch_returning_a_neighbour_field_is_an_error(net):
    with pytest.raises(FieldShapeError, match="reduce it inside the side"):
        run(net, lambda: branch(mid() > 0, lambda: nbr(mid()), lambda: nbr(mid())).min())


def test_select_needs_neighbour_field_values():
    key = NbrField(np.zeros((1, 1, 2)), np.ones((1, 1, 2), bool))
    with pytest.raises(NestedNeighbourFieldError, match="pass nbr"):
        key.min_select(Field(np.zeros((1, 1))))
    with pytest.raises(FieldShapeError, match="select a component"):
        NbrField(np.zeros((1, 1, 2, 3)), key.mask).min_select(key)


# -- shapes -----------------------------------------------------------------------------------


def test_adding_a_3_vector_and_a_2_vector_is_a_shape_error():
    with pytest.raises(FieldShapeError) as e:
        Field(np.zeros((1, 2, 3))) + Field(np.zeros((1, 2, 2)))
    msg = str(e.value)
    assert "(3,)" in msg and "(2,)" in msg and "v[..., :2]" in msg
    with pytest.raises(FieldShapeError, match="value shapes must be equal or broadcast"):
        Field(np.zeros((1, 2, 3))) + np.zeros(2)


def test_shape_error_in_a_run(net):
    with pytest.raises(FieldShapeError, match="cannot combine"):
        run(net, lambda: sense("position") + sense("v2"), sensors={"v2": np.zeros((4, 2))})


def test_rep_changing_shape_is_an_error(net):
    with pytest.raises(FieldShapeError, match="must keep the shape of its init"):
        run(net, lambda: rep(0.0, lambda x: x + vec(1, 0)))
    with pytest.raises(FieldShapeError, match="same tuple structure"):
        run(net, lambda: rep((0.0, 1.0), lambda s: s[0]))
    with pytest.raises(FieldShapeError, match="0.0 instead of 0"):
        run(net, lambda: rep(0, lambda x: x + 0.5))


def test_share_changing_shape_is_an_error(net):
    with pytest.raises(FieldShapeError, match="must keep the shape of its init"):
        run(net, lambda: share(0.0, lambda x: x.local + vec()))


def test_mux_structure_and_condition_shape_errors():
    c = Field(np.array([[True, False]]))
    with pytest.raises(FieldShapeError, match="different structures"):
        mux(c, (1, 2), 3)
    with pytest.raises(FieldShapeError, match="value shape"):
        mux(Field(np.zeros((1, 2, 3), bool)), 1, 2)


# -- sensors ----------------------------------------------------------------------------------


def test_unknown_sensor_lists_the_known_ones(net):
    sensors = {"temperature": np.zeros(4), "light": np.ones(4)}
    with pytest.raises(UnknownSensorError) as e:
        run(net, lambda: sense("nope"), sensors=sensors)
    msg = str(e.value)
    assert "'nope'" in msg
    assert "light, position, temperature" in msg  # sorted list of what exists
    assert not msg.startswith('"')  # not KeyError's quoted repr
    assert isinstance(e.value, KeyError)


def test_unknown_velocity_sensor_says_who_provides_it_and_how_to_do_without(net):
    with pytest.raises(UnknownSensorError) as e:
        run(net, lambda: sense("velocity"))
    msg = str(e.value)
    assert "Simulation" in msg and "compensate=false" in msg and "sensed_velocity=None" in msg


def test_nbr_vector_without_positions_is_an_unknown_sensor():
    env = RoundEnv(
        xp=np,
        ids=np.arange(3)[None],
        seed=np.zeros(1, dtype=np.uint64),
        tick=0,
        time=np.zeros((1, 3)),
        dt=np.ones((1, 3)),
        sensors={},
        nbr_vector=None,
        nbr_valid=np.ones((1, 3, 1), dtype=bool),
        inbox=EmptyInbox(np, 1),
    )
    np.testing.assert_array_equal(evaluate(lambda: mid() + 1, env, {})[0], [[1, 2, 3]])
    with pytest.raises(UnknownSensorError, match="need device positions"):
        evaluate(nbr_range, env, {})
    with pytest.raises(UnknownSensorError, match=r"this platform provides: \(none\)"):
        evaluate(lambda: sense("x"), env, {})


# -- outside a round --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "construct",
    [
        mid,
        lambda: sense("position"),
        lambda: rep(0, lambda n: n + 1),
        lambda: share(0, lambda n: n.local),
        lambda: nbr(1),
        nbr_range,
        nbr_vector,
        delta_time,
        timestamp,
        random_uniform,
        lambda: branch(True, lambda: 1, lambda: 2),
        lambda: align(1, lambda k: k),
    ],
    ids=[
        "mid",
        "sense",
        "rep",
        "share",
        "nbr",
        "nbr_range",
        "nbr_vector",
        "delta_time",
        "timestamp",
        "random",
        "branch",
        "align",
    ],
)
def test_constructs_outside_a_round_raise_context_error(construct):
    with pytest.raises(ContextError, match="outside of a round"):
        construct()


def test_program_structure_must_not_change(net):
    calls = {"n": 0}

    def program():
        calls["n"] += 1
        if calls["n"] > 2:
            return rep(0, lambda n: n + 1) + rep(0, lambda n: n + 1)
        return rep(0, lambda n: n + 1)

    with pytest.raises(ContextError, match="structure changed"):
        net.run(program, 3)


def test_passing_a_function_instead_of_a_value(net):
    with pytest.raises(ContextError, match="call it first"):
        run(net, lambda: rep(mid, lambda n: n))


# -- branch / align keys ----------------------------------------------------------------------


def test_branch_with_a_non_bool_condition(net):
    with pytest.raises(AlignmentError, match="boolean condition"):
        run(net, lambda: branch(mid(), lambda: 1, lambda: 2))
    with pytest.raises(AlignmentError, match="boolean condition"):
        run(net, lambda: branch(mid() * 0.5, lambda: 1, lambda: 2))


def test_align_with_a_float_key(net):
    with pytest.raises(AlignmentError, match="integer"):
        run(net, lambda: align(mid() * 1.5, lambda k: k))


def test_align_with_a_vector_key(net):
    with pytest.raises(AlignmentError, match="one key per device"):
        run(net, lambda: align(sense("position").astype(int), lambda k: 0))


# -- runner arguments -------------------------------------------------------------------------


def test_bad_schedules(net):
    prog = lambda: mid()  # noqa: E731
    with pytest.raises(ValueError, match="schedule must be"):
        net.run(prog, 2, schedule="often")
    with pytest.raises(ValueError, match=r"\(rounds, B, N\)"):
        net.run(prog, 2, schedule=np.ones((3, 1, 4), bool))
    with pytest.raises(ValueError, match=r"\(rounds, B, N\)"):
        net.run(prog, 2, schedule=np.ones((2, 4), bool))
    with pytest.raises(ValueError, match="fire_probability"):
        net.run(prog, 2, schedule="random", fire_probability=0.0)
    with pytest.raises(ValueError, match="fire_probability"):
        net.run(prog, 2, schedule="random", fire_probability=1.5)


def test_bad_positions():
    with pytest.raises(ValueError, match="positions must have shape"):
        Network(np.zeros((4, 4)), 1.0)
    with pytest.raises(ValueError, match="positions must have shape"):
        Network(np.zeros(4), 1.0)
    with pytest.raises(ValueError, match="positions must have shape"):
        Network(np.zeros((1, 2, 4, 3)), 1.0)


def test_bad_seeds_rounds_backend_and_sensors(net):
    prog = lambda: mid()  # noqa: E731
    with pytest.raises(ValueError, match="seed must be a non-negative integer or 1 of them"):
        net.run(prog, 2, seed=[1, 2])
    with pytest.raises(ValueError, match="rounds must be an integer >= 1"):
        net.run(prog, -1)
    with pytest.raises(ValueError, match="rounds must be an integer >= 1"):
        net.run(prog, 2.5)
    with pytest.raises(ValueError, match="unknown backend"):
        net.run(prog, 2, backend="torch")
    with pytest.raises(ValueError, match="sensor 'x' has shape"):
        net.run(prog, 2, sensors={"x": np.zeros(3)})
