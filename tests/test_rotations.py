"""docking.model.rotations: each helper once, the same on numpy and CasADi,
against independent formulations (cross products, the axis-angle definition,
a scipy-free quaternion rotation)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from docking.model import rotations as rot


def _quaternion_rotate(quat, x):
    """x rotated by the unit quaternion (w, v): x + 2w (v × x) + 2 v × (v × x)."""
    w, v = quat[0], np.asarray(quat[1:])
    return x + 2 * w * np.cross(v, x) + 2 * np.cross(v, np.cross(v, x))


def test_skew_is_the_cross_product_on_numpy_batches_and_casadi():
    rng = np.random.default_rng(1)
    w, x = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    K = rot.skew(w)
    assert K.shape == (5, 3, 3)
    assert np.abs(np.einsum("nij,nj->ni", K, x) - np.cross(w, x)).max() < 1e-15
    Ks = np.array(ca.DM(rot.skew(ca.DM(w[0]))))
    assert np.array_equal(Ks, K[0])
    assert np.array_equal(rot.vee(K), w)  # the skew part of [w]x is [w]x
    assert np.array_equal(np.array(ca.DM(rot.vee(ca.DM(K[0])))).ravel(), w[0])
    # vee keeps only the skew part: a symmetric addition does not change it
    S = rng.normal(size=(3, 3))
    assert np.allclose(rot.vee(K[0] + S + S.T), w[0], rtol=0, atol=1e-15)


def test_the_generators_are_the_skew_matrices_of_the_axes():
    E = rot.skew(np.eye(3))
    by_hand = np.array(
        [
            [[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
            [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],
            [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
        ]
    )
    assert np.array_equal(E, by_hand)


@pytest.mark.parametrize("angle", [0.0, 1e-8, 0.4, 2.5, math.pi])
def test_axis_angle_matrix_rotates_by_the_quaternion_of_the_axis_and_angle(angle):
    rng = np.random.default_rng(2)
    k = rng.normal(size=3)
    k /= np.linalg.norm(k)
    R = rot.axis_angle_matrix(3.0 * k, angle)  # a numeric axis is normalised
    quat = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * k])
    for x in np.eye(3):
        assert np.abs(R @ x - _quaternion_rotate(quat, x)).max() < 1e-15
    # the same expression on CasADi (the axis a unit parameter)
    a, phi = ca.SX.sym("a", 3), ca.SX.sym("phi")
    f = ca.Function("R", [a, phi], [rot.axis_angle_matrix(a, phi)])
    assert np.abs(np.array(f(k, angle)) - R).max() < 1e-15
    assert np.abs(rot.quaternion_matrix_np(quat) - R).max() < 1e-15


def test_rotation_vector_numeric_is_the_symbolic_one_evaluated():
    """θ = 2 atan2(|v|, w) v/|v|: one formulation, numbers and SX alike."""
    rng = np.random.default_rng(3)
    quats = rng.normal(size=(40, 4))
    quats[:5, 1:] *= 1e-7  # the series branch near the identity
    quats[:5, 0] = np.abs(quats[:5, 0])
    got = rot.rotation_vector_np(quats)
    assert got.shape == (40, 3)
    s = np.linalg.norm(quats[:, 1:], axis=1)
    ref = (2 * np.arctan2(s, quats[:, 0]) / s)[:, None] * quats[:, 1:]
    assert np.max(np.abs(got - ref) / np.linalg.norm(ref, axis=1)[:, None]) < 1e-13
    q = ca.SX.sym("q", 4)
    f = ca.Function("theta", [q], [rot.rotation_vector(q)])
    for k in range(40):
        assert np.array_equal(np.array(f(quats[k])).ravel(), got[k])
    assert rot.rotation_vector_np(quats[0]).shape == (3,)
