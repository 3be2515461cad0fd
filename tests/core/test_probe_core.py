"""The language's bad-input cases of an adversarial probe: integer overflow in ``rep`` (pinned as
documented) and a vector constant combined with an array of another shape."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from macroswarm.core import Field, FieldShapeError, NbrField, mid, mux, rep, sense, vec
from macroswarm.sim import Network

DOC = Path(__file__).resolve().parents[2] / "docs" / "language.md"
I64 = np.iinfo(np.int64)


def _backends():
    yield "numpy"
    try:
        import jax  # noqa: F401
    except ImportError:
        return
    yield "jax"


# -- case 3: integer overflow in rep -----------------------------------------------------------


@pytest.mark.parametrize("backend", list(_backends()))
def test_an_int64_rep_counter_wraps_silently_as_documented(backend):
    net = Network.grid(1, 2)
    start = I64.max - 1  # round 1 stores max - 1 + 1 = max; round 2 wraps to min
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warning either
        res = net.run(lambda: rep(start, lambda n: n + 1), rounds=2, backend=backend)
        r32 = net.run(
            lambda: rep(mid().astype(np.int32) * 0 + (2**31 - 1), lambda n: n + 1),
            rounds=1,
            backend=backend,
        )
    assert res.outputs.dtype == np.int64
    assert (res.outputs == I64.min).all()
    assert r32.outputs.dtype == np.int32 and (r32.outputs == -(2**31)).all()


def test_the_overflow_rule_is_documented():
    assert "Integer overflow" in rep.__doc__ and "-2**63" in rep.__doc__
    text = DOC.read_text(encoding="utf-8")
    assert "**Integer overflow is not detected**" in text
    assert "goes from `2**63 - 1` to `-2**63`" in text and "wraps at ±2³¹" in text


# -- case 4: vec(...) + an array of another shape ----------------------------------------------


def test_vec_plus_a_2_array_is_a_field_shape_error_naming_both_shapes():
    with pytest.raises(FieldShapeError) as e:
        vec(1, 0) + np.zeros(2)
    msg = str(e.value)
    assert msg.startswith("`+`: cannot combine vector constant of shape (3,) with array of shape")
    assert "(2,)" in msg and "Give the other side 3 components" in msg and "v[:2]" in msg
    with pytest.raises(FieldShapeError, match=r"^`-`: cannot combine array of shape \(2,\) with"):
        np.zeros(2) - vec(1, 0)
    with pytest.raises(FieldShapeError, match=r"^`\*`: .*\(3,\).*\(4, 2\)"):
        vec(1, 0) * np.ones((4, 2))


def test_vec_stays_an_ordinary_array_where_shapes_broadcast():
    v = vec(1, 2)
    out = v + np.zeros((4, 3))
    assert type(out) is np.ndarray and out.shape == (4, 3)
    np.testing.assert_array_equal(v * 2.0, [2.0, 4.0, 0.0])
    assert type(2.0 * v) is np.ndarray and float(v @ v) == 5.0
    f = Field(np.zeros((1, 2, 3)))
    for got in (v + f, f + v, f - v, v - f):
        assert type(got) is Field and type(got.data) is np.ndarray  # field data stays plain
    n = NbrField(np.zeros((1, 2, 2, 3)), np.ones((1, 2, 2), bool))
    assert type((n + v).data) is np.ndarray


def test_field_and_mux_shape_errors_name_the_operation():
    f = Field(np.zeros((1, 2, 3)))
    with pytest.raises(FieldShapeError, match=r"^`\+`: cannot combine field of value shape \(3,\)"):
        f + np.zeros(2)
    with pytest.raises(FieldShapeError, match=r"^`-`: cannot combine constant of shape \(2,\)"):
        np.zeros(2) - f
    c = Field(np.array([[True, False]]))
    with pytest.raises(FieldShapeError) as e:
        mux(c, vec(1, 0), np.zeros(2))
    assert str(e.value).startswith(
        "mux(cond, then, otherwise): cannot combine cond = field of value shape () with then = "
        "constant of shape (3,) with otherwise = constant of shape (2,)"
    )


@pytest.mark.parametrize("backend", list(_backends()))
def test_the_error_in_a_run(backend):
    net = Network.grid(1, 2)
    with pytest.raises(FieldShapeError, match=r"vector constant of shape \(3,\)"):
        net.run(lambda: sense("position") + (vec(1, 0) + np.zeros(2)), rounds=1, backend=backend)
    with pytest.raises(FieldShapeError, match=r"^mux\(cond, then, otherwise\): cannot combine"):
        net.run(lambda: mux(mid() == 0, vec(1, 0), np.zeros(2)), rounds=1, backend=backend)
