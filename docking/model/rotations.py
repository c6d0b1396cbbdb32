"""Rotations: every conversion and helper, written once, for numpy and CasADi.

Conventions (docs/notation.md): a DCM C maps components in one frame to another
(rendezvous axes -> main axes for m's attitude C); quaternions are scalar
first, (w, v); [w]x is the cross-product matrix, [w]x u = w x u, and vee is its
inverse on the skew part.  A rotation by the angle φ about the unit axis k is
R(k, φ) = E + sin φ [k]x + (1 - cos φ) [k]x² (Rodrigues), the form of the
prescribed attitude C(t) = R(k, φ(t)) C(0) (Eqs. 18-22).

The helpers that feed the integrator's right-hand side take CasADi
expressions (SX, DM) as well as numbers: one formula serves the symbolic
model and the numeric checks, so the two cannot drift apart.  The rotation
vector θ of M (Eq. 44) is defined once, symbolically; its numeric form
evaluates that expression.
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from docking.engine import loader as _loader

# Below this squared sine of half the rotation angle, θ uses its series: the
# closed form's derivative is 0/0 at θ = 0, where the integration starts.
_SERIES_S2 = 1e-10

_CASADI = (ca.SX, ca.MX, ca.DM)


def _symbolic(*xs) -> bool:
    return any(isinstance(x, _CASADI) for x in xs)


def skew(w):
    """[w]x, the cross-product matrix: SX/DM for a CasADi vector, else a numpy
    array, (..., 3) -> (..., 3, 3)."""
    if _symbolic(w):
        return ca.vertcat(
            ca.horzcat(0, -w[2], w[1]),
            ca.horzcat(w[2], 0, -w[0]),
            ca.horzcat(-w[1], w[0], 0),
        )
    w = np.asarray(w, dtype=float)
    z = np.zeros(w.shape[:-1])
    x, y, s = w[..., 0], w[..., 1], w[..., 2]
    return np.stack(
        [np.stack([z, -s, y], -1), np.stack([s, z, -x], -1), np.stack([-y, x, z], -1)], -2
    )


def vee(W):
    """The vector of the skew part of W, the inverse of :func:`skew`: SX for a
    CasADi matrix, else numpy over the last two axes, (..., 3, 3) -> (..., 3)."""
    if _symbolic(W):
        return 0.5 * ca.vertcat(W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1])
    W = np.asarray(W, dtype=float)
    return 0.5 * np.stack(
        [W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]],
        -1,
    )


def axis_angle_matrix(axis, angle):
    """R(k, φ), the rotation by ``angle`` φ [rad] about ``axis`` k (Rodrigues).

    With a CasADi axis or angle the result is an expression, smooth in the
    angle, and the axis must already be a unit vector (it is a parameter of
    the model); a numeric axis is normalised here."""
    if _symbolic(axis, angle):
        K = skew(axis)
        return ca.SX.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)
    k = np.asarray(axis, dtype=float)
    K = skew(k / np.linalg.norm(k))
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (scalar first, w >= 0) of a rotation matrix (Shepperd);
    R of shape (3, 3) or (N, 3, 3), vectorised."""
    R = np.asarray(R, dtype=float)
    one = R.ndim == 2
    R = R.reshape(-1, 3, 3)
    n = R.shape[0]
    tr = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    cands = np.stack([tr, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    best = np.argmax(cands, axis=1)
    q = np.empty((n, 4))
    with np.errstate(all="ignore"):  # each case uses only its own branch
        w = np.sqrt(np.maximum(1.0 + tr, 0.0)) / 2
        b0 = best == 0
        q[b0, 0] = w[b0]
        q[b0, 1] = (R[b0, 2, 1] - R[b0, 1, 2]) / (4 * w[b0])
        q[b0, 2] = (R[b0, 0, 2] - R[b0, 2, 0]) / (4 * w[b0])
        q[b0, 3] = (R[b0, 1, 0] - R[b0, 0, 1]) / (4 * w[b0])
        for i in range(3):
            sel = best == i + 1
            if not np.any(sel):
                continue
            j, l = (i + 1) % 3, (i + 2) % 3
            Rs = R[sel]
            x = np.sqrt(np.maximum(1.0 + 2 * Rs[:, i, i] - tr[sel], 0.0)) / 2
            q[sel, 0] = (Rs[:, l, j] - Rs[:, j, l]) / (4 * x)
            q[sel, 1 + i] = x
            q[sel, 1 + j] = (Rs[:, j, i] + Rs[:, i, j]) / (4 * x)
            q[sel, 1 + l] = (Rs[:, l, i] + Rs[:, i, l]) / (4 * x)
    norm = np.sqrt(q[:, 0] * q[:, 0] + q[:, 1] * q[:, 1] + q[:, 2] * q[:, 2] + q[:, 3] * q[:, 3])
    q /= norm[:, None]
    q[q[:, 0] < 0] *= -1
    return q[0] if one else q


def relative_rotation(CT: np.ndarray, C0: np.ndarray) -> np.ndarray:
    """C(T) C(0)^T for (3, 3) or (N, 3, 3) stacks, elementwise in a fixed order
    (so one case and a batch give the same bits; BLAS may use FMA)."""
    CT, C0 = np.asarray(CT, dtype=float), np.asarray(C0, dtype=float)
    return (
        CT[..., :, 0, None] * C0[..., None, :, 0]
        + CT[..., :, 1, None] * C0[..., None, :, 1]
        + CT[..., :, 2, None] * C0[..., None, :, 2]
    )


def axis_angle(R: np.ndarray) -> tuple[np.ndarray, float]:
    """Axis (unit) and angle in [0, π] of a rotation matrix; R (3, 3) or
    (N, 3, 3) (then arrays (N, 3) and (N,)), vectorised.

    A null rotation returns the axis E3 (any axis would do).
    """
    R = np.asarray(R, dtype=float)
    q = np.atleast_2d(matrix_to_quaternion(R))
    s = np.sqrt(q[:, 1] * q[:, 1] + q[:, 2] * q[:, 2] + q[:, 3] * q[:, 3])
    null = s < 1e-300
    with np.errstate(all="ignore"):
        axis = np.where(null[:, None], [0.0, 0.0, 1.0], q[:, 1:] / s[:, None])
    angle = np.where(null, 0.0, 2.0 * np.arctan2(s, q[:, 0]))
    if R.ndim == 2:
        return axis[0], float(angle[0])
    return axis, angle


def quaternion_matrix(quat) -> ca.SX:
    """Rotation matrix of a unit quaternion (scalar first), SX: the generated
    ``quaternion_dcm`` (the one quaternion -> DCM conversion)."""
    return from_row_major(_loader.load("quaternion_dcm").function(quat))


def quaternion_matrix_np(quat: ArrayLike) -> np.ndarray:
    """Numeric :func:`quaternion_matrix`: (..., 4) -> (..., 3, 3)."""
    q = np.asarray(quat, dtype=float)
    fn = _loader.load("quaternion_dcm").function
    flat = q.reshape(-1, 4)
    R = np.asarray(fn.map(flat.shape[0])(flat.T), dtype=float).T
    return R.reshape(q.shape[:-1] + (3, 3))


def quaternion_product(a, b) -> ca.SX:
    """a ⊗ b of two quaternions, scalar first (SX)."""
    aw, av, bw, bv = a[0], a[1:4], b[0], b[1:4]
    return ca.vertcat(aw * bw - ca.dot(av, bv), aw * bv + bw * av + ca.cross(av, bv))


def row_major(A) -> ca.SX:
    """A 3x3 SX matrix as the 9x1 row-major port of the generated functions."""
    return ca.reshape(A.T, 9, 1)


def from_row_major(a) -> ca.SX:
    """The 3x3 matrix of a 9x1 row-major port (inverse of :func:`row_major`)."""
    return ca.reshape(a, 3, 3).T


def rotation_vector(quat) -> ca.SX:
    """θ = 2 atan2(|v|, w) v/|v| for quat = (w, v), M's rotation vector in
    Eq. (44), differentiable at θ = 0.

    Invariant to the quaternion's scale.  The angle runs continuously in
    [0, 2π) as w changes sign (the trajectory starts at the identity).
    """
    w, vec = quat[0], quat[1:4]
    s2 = ca.dot(vec, vec)
    small = ca.logic_and(s2 < _SERIES_S2 * (w * w), w > 0)
    # atan(x)/x = 1 - x²/3 + x⁴/5 - ..., x = |v|/w: the series never divides by |v|.
    x2 = s2 / (w * w + (1 - small))  # guarded denominator in the unused branch
    series = 2 / (w + (1 - small)) * (1 - x2 / 3 + x2 * x2 / 5)
    s_safe = ca.sqrt(ca.if_else(small, 1, s2))
    exact = 2 * ca.atan2(s_safe, w) / s_safe
    return ca.if_else(small, series, exact) * vec


@functools.cache
def _rotation_vector_function() -> ca.Function:
    quat = ca.SX.sym("quat", 4)
    return ca.Function("rotation_vector", [quat], [rotation_vector(quat)], ["quat"], ["theta"])


def rotation_vector_np(quat: ArrayLike) -> np.ndarray:
    """:func:`rotation_vector` evaluated on numbers, for arrays of shape (..., 4)."""
    q = np.asarray(quat, dtype=float)
    fn = _rotation_vector_function()
    if q.shape == (4,):  # a force law's state, at every step: no mapped function
        return np.asarray(fn(q), dtype=float).reshape(3)
    flat = q.reshape(-1, 4)
    theta = np.asarray(fn.map(flat.shape[0])(flat.T), dtype=float).T
    return theta.reshape(q.shape[:-1] + (3,))


__all__ = [
    "axis_angle",
    "axis_angle_matrix",
    "from_row_major",
    "matrix_to_quaternion",
    "quaternion_matrix",
    "quaternion_matrix_np",
    "quaternion_product",
    "relative_rotation",
    "rotation_vector",
    "rotation_vector_np",
    "row_major",
    "skew",
    "vee",
]
