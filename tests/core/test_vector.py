"""Vector helpers on local fields, neighbour fields and raw arrays."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.core import (
    ZERO,
    Field,
    NbrField,
    angle,
    cross,
    dot,
    from_angle,
    nbr_vector,
    norm,
    normalize,
    rotate,
    vec,
)
from macroswarm.core.errors import FieldShapeError
from macroswarm.sim import Network

RNG = np.random.default_rng(7)


def vectors(*shape):
    v = RNG.normal(size=shape + (3,))
    return v


def np_rotate(v, a):
    c, s = np.cos(a), np.sin(a)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1], v[..., 2]], -1)


def wrap(kind, v):
    """``v`` as a raw array, a local field (B, N, 3) or a neighbour field (B, N, K, 3)."""
    if kind == "array":
        return v
    if kind == "field":
        return Field(v)
    return NbrField(v, np.ones(v.shape[:3], dtype=bool))


def unwrap(x):
    return x.data if isinstance(x, Field | NbrField) else np.asarray(x)


SHAPES = {"array": (2, 3), "field": (2, 3), "nbr": (2, 3, 4)}
KINDS = list(SHAPES)


def test_vec_and_zero():
    np.testing.assert_array_equal(vec(1, 2), [1.0, 2.0, 0.0])
    np.testing.assert_array_equal(vec(1, 2, 3), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(ZERO, [0.0, 0.0, 0.0])


@pytest.mark.parametrize("kind", KINDS)
def test_norm(kind):
    v = vectors(*SHAPES[kind])
    got = norm(wrap(kind, v))
    assert type(got) is type(wrap(kind, v)) or kind == "array"
    want = np.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2 + v[..., 2] ** 2)
    np.testing.assert_allclose(unwrap(got), want, rtol=1e-14)
    assert norm(vec(3, 4)) == pytest.approx(5.0)


@pytest.mark.parametrize("kind", KINDS)
def test_normalize_gives_unit_vectors_and_keeps_zero(kind):
    v = vectors(*SHAPES[kind])
    v[0, 0] = 0.0  # one zero vector (a whole neighbour row for the nbr field)
    got = unwrap(normalize(wrap(kind, v)))
    lengths = np.linalg.norm(v, axis=-1)
    want = np.where(lengths[..., None] > 0, v / np.where(lengths > 0, lengths, 1)[..., None], 0)
    np.testing.assert_allclose(got, want, rtol=1e-14)
    np.testing.assert_array_equal(got[0, 0], 0.0)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(np.linalg.norm(got[1], axis=-1), 1.0, rtol=1e-14)
    np.testing.assert_array_equal(normalize(vec()), ZERO)


@pytest.mark.parametrize("kind", KINDS)
def test_rotate_by_constant_angle(kind):
    v = vectors(*SHAPES[kind])
    got = unwrap(rotate(wrap(kind, v), 0.7))
    np.testing.assert_allclose(got, np_rotate(v, 0.7), rtol=1e-12, atol=1e-14)
    # a rotation keeps lengths and z
    np.testing.assert_allclose(np.linalg.norm(got, axis=-1), np.linalg.norm(v, axis=-1))
    np.testing.assert_array_equal(got[..., 2], v[..., 2])


def test_rotate_quarter_turn_maps_x_to_y():
    np.testing.assert_allclose(rotate(vec(1, 0), np.pi / 2), vec(0, 1), atol=1e-15)
    np.testing.assert_allclose(rotate(vec(0, 1), np.pi / 2), vec(-1, 0), atol=1e-15)
    f = Field(np.broadcast_to(vec(1, 0), (1, 2, 3)))
    np.testing.assert_allclose(rotate(f, np.pi / 2).data, [[[0, 1, 0], [0, 1, 0]]], atol=1e-15)


def test_rotate_by_field_angle_per_device():
    theta = RNG.uniform(-np.pi, np.pi, size=(2, 3))
    v = vectors(2, 3)
    got = rotate(Field(v), Field(theta))
    assert got.value_shape == (3,)
    np.testing.assert_allclose(got.data, np_rotate(v, theta), rtol=1e-12, atol=1e-14)
    # a neighbour field rotated by each device's own angle
    nv = vectors(2, 3, 4)
    gn = rotate(NbrField(nv, np.ones((2, 3, 4), bool)), Field(theta))
    assert isinstance(gn, NbrField)
    np.testing.assert_allclose(gn.data, np_rotate(nv, theta[..., None]), rtol=1e-12, atol=1e-14)


def test_rotate_constant_vector_by_field_angle():
    # a constant heading turned by each device's angle: one vector per device
    theta = np.array([[0.0, np.pi / 2, np.pi]])
    got = rotate(vec(1, 0), Field(theta))
    assert isinstance(got, Field)
    assert got.data.shape == (1, 3, 3)
    np.testing.assert_allclose(got.data[0], [[1, 0, 0], [0, 1, 0], [-1, 0, 0]], atol=1e-15)


@pytest.mark.parametrize("kind", KINDS)
def test_cross(kind):
    a = vectors(*SHAPES[kind])
    b = vectors(*SHAPES[kind])
    got = unwrap(cross(wrap(kind, a), wrap(kind, b)))
    np.testing.assert_allclose(got, np.cross(a, b), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(cross(vec(1, 0), vec(0, 1)), vec(0, 0, 1))


def test_cross_field_with_constant():
    a = vectors(1, 3)
    got = cross(Field(a), vec(0, 0, 1))
    np.testing.assert_allclose(got.data, np.cross(a, [0.0, 0.0, 1.0]), rtol=1e-12, atol=1e-14)
    got2 = cross(vec(0, 0, 1), Field(a))
    np.testing.assert_allclose(got2.data, np.cross([0.0, 0.0, 1.0], a), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("kind", KINDS)
def test_angle(kind):
    v = vectors(*SHAPES[kind])
    got = unwrap(angle(wrap(kind, v)))
    np.testing.assert_allclose(got, np.arctan2(v[..., 1], v[..., 0]), rtol=1e-14)
    assert angle(vec(0, 1)) == pytest.approx(np.pi / 2)
    assert angle(vec(-1, 0)) == pytest.approx(np.pi)


@pytest.mark.parametrize("kind", KINDS)
def test_dot(kind):
    a = vectors(*SHAPES[kind])
    b = vectors(*SHAPES[kind])
    got = unwrap(dot(wrap(kind, a), wrap(kind, b)))
    np.testing.assert_allclose(got, np.einsum("...i,...i->...", a, b), rtol=1e-12, atol=1e-14)
    assert dot(vec(1, 2, 3), vec(4, 5, 6)) == pytest.approx(32.0)
    gc = dot(Field(a if kind != "nbr" else a[:, :, 0]), vec(1, 0))
    np.testing.assert_allclose(gc.data, (a if kind != "nbr" else a[:, :, 0])[..., 0])


def test_from_angle():
    theta = RNG.uniform(-np.pi, np.pi, size=(2, 3))
    got = from_angle(Field(theta))
    assert got.value_shape == (3,)
    want = np.stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)], axis=-1)
    np.testing.assert_allclose(got.data, want, rtol=1e-14)
    got2 = from_angle(Field(theta), Field(np.full((2, 3), 2.5)))
    np.testing.assert_allclose(got2.data, 2.5 * want, rtol=1e-14)
    np.testing.assert_allclose(from_angle(np.pi / 2, 2.0), vec(0, 2), atol=1e-15)
    # round trip through angle() and norm()
    np.testing.assert_allclose(angle(got).data, theta, rtol=1e-12)
    np.testing.assert_allclose(norm(got2).data, 2.5)


def test_vector_helpers_reject_non_vectors():
    f = Field(np.zeros((1, 2)))
    for fn in (norm, normalize, angle):
        with pytest.raises(FieldShapeError, match="trailing axis of size 3"):
            fn(f)
    with pytest.raises(FieldShapeError, match="trailing axis of size 3"):
        dot(Field(np.zeros((1, 2, 2))), Field(np.zeros((1, 2, 2))))
    with pytest.raises(FieldShapeError, match="trailing axis of size 3"):
        rotate(np.zeros(2), 1.0)


def test_nbr_vector_and_range_in_a_run(ref):
    pos = ref.grid_xy(2, 3) * np.array([1.0, 0.8, 1.0])
    net = Network(pos, 1.5)
    adj = ref.adjacency(pos, 1.5)

    def program():
        v = nbr_vector()
        return v.sum(), norm(v).sum(), normalize(v).sum(include_self=False)

    vs, rs, us = net.run(program, 1).outputs
    diff = pos[None, :, :] - pos[:, None, :]  # diff[i, j] = p_j - p_i
    dist = np.linalg.norm(diff, axis=-1)
    np.testing.assert_allclose(vs[0], (diff * adj[..., None]).sum(axis=1), atol=1e-12)
    np.testing.assert_allclose(rs[0], (dist * adj).sum(axis=1), rtol=1e-12)
    unit = np.where(adj[..., None], diff / np.where(dist > 0, dist, 1)[..., None], 0.0)
    np.testing.assert_allclose(us[0], unit.sum(axis=1), atol=1e-12)
