"""Input checking shared by the public API and the scenario loader.

Every check raises :class:`InputError` (a ``ValueError``) whose message starts
with the name of the offending argument or scenario key.  Arrays may carry one
leading batch axis; :func:`batch_size` reconciles them.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

SYMMETRY_TOL = 1e-9
ROTATION_TOL = 1e-9


class InputError(ValueError):
    """A bad input, with the dotted name of the field it came from."""

    def __init__(self, field: str, reason: str):
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


def _array(value, field: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(field, f"expected numbers of shape {shape}, got {value!r}") from exc
    nd = len(shape)
    if a.shape[a.ndim - nd :] != shape or a.ndim not in (nd, nd + 1):
        want = f"{shape} or (N, {', '.join(map(str, shape))})" if shape else "a number or (N,)"
        raise InputError(field, f"expected shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(field, "contains NaN or inf")
    return a


def scalar(value, field: str, positive: bool = False) -> np.ndarray:
    a = _array(value, field, ())
    if positive and np.any(a <= 0):
        raise InputError(field, f"must be positive, got {a if a.ndim == 0 else a[a <= 0][0]}")
    return a


def vector(value, field: str, size: int = 3) -> np.ndarray:
    return _array(value, field, (size,))


def matrix(value, field: str) -> np.ndarray:
    return _array(value, field, (3, 3))


def inertia(value, field: str) -> np.ndarray:
    """A symmetric positive-definite tensor obeying the triangle inequality."""
    a = matrix(value, field)
    scale = np.max(np.abs(a), axis=(-2, -1), keepdims=True)
    asym = np.abs(a - np.swapaxes(a, -1, -2)) > SYMMETRY_TOL * np.maximum(scale, 1e-300)
    if np.any(asym):
        raise InputError(field, "inertia tensor is not symmetric")
    moments = np.linalg.eigvalsh(a)  # ascending, per case
    if np.any(moments[..., 0] <= 0):
        raise InputError(
            field,
            "inertia tensor is not positive-definite (principal moments "
            f"{np.atleast_2d(moments)[np.argmin(np.atleast_2d(moments)[:, 0])].tolist()})",
        )
    gap = moments[..., 0] + moments[..., 1] - moments[..., 2]
    if np.any(gap < -1e-9 * moments[..., 2]):
        raise InputError(
            field,
            "principal moments break the triangle inequality (I1 + I2 >= I3): no rigid body "
            "has this inertia",
        )
    return a


def rotation(value, field: str) -> np.ndarray:
    """A proper rotation matrix: orthonormal and det +1 within 1e-9."""
    a = matrix(value, field)
    err = np.abs(a @ np.swapaxes(a, -1, -2) - np.eye(3)).max(axis=(-2, -1))
    if np.any(err > ROTATION_TOL):
        raise InputError(field, f"not orthonormal (|C C^T - 1| = {np.max(err):.3g} > 1e-9)")
    if np.any(np.linalg.det(a) < 0):
        raise InputError(field, "det = -1: a reflection, not a rotation")
    return a


def batch_size(arrays: Iterable[tuple[str, np.ndarray, int]]) -> int | None:
    """Common leading batch length of ``(field, array, per-case ndim)`` triples."""
    size: int | None = None
    owner = ""
    for field, a, nd in arrays:
        if a.ndim == nd + 1:
            if size is None:
                size, owner = a.shape[0], field
            elif a.shape[0] != size:
                raise InputError(
                    field, f"batch length {a.shape[0]} differs from {owner}'s batch length {size}"
                )
    if size == 0:
        raise InputError(owner, "empty batch")
    return size
