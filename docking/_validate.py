"""Input checking shared by the public API and the scenario loader.

Every check raises :class:`InputError` (a ``ValueError``) whose message starts
with the name of the offending argument or scenario key.  Arrays may carry one
leading batch axis; :func:`batch_size` reconciles them.
"""

from __future__ import annotations

import re
import reprlib
from collections.abc import Iterable

import numpy as np

SYMMETRY_TOL = 1e-9
ROTATION_TOL = 1e-9
#: Smallest principal moment, relative to the largest, of a positive-definite inertia.
PD_TOL = 1e-12


#: Characters of an offending value echoed in a message (the rest is elided).
ECHO_CHARS = 80


def short(value, limit: int = ECHO_CHARS) -> str:
    """``repr(value)`` cut to about ``limit`` characters, cheap for any size or depth.

    Messages echo what the user gave; a ten-million-element list or a
    5,000-deep nesting must not become a 50 MB line (or a RecursionError).
    """
    r = reprlib.Repr()
    r.maxlevel, r.maxlist, r.maxtuple, r.maxdict = 3, 8, 8, 6
    r.maxstring, r.maxother, r.maxlong = limit, limit, limit
    try:
        if isinstance(value, np.ndarray):
            with np.printoptions(threshold=12, edgeitems=3, precision=6):
                text = repr(value)
        else:
            text = r.repr(value)
    except Exception:  # noqa: BLE001 - a broken __repr__ must not hide the real error
        text = f"<{type(value).__name__}>"
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def clip(text: str, limit: int = ECHO_CHARS) -> str:
    """``text`` cut to ``limit`` characters (with "..." when cut)."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


_NUMPY_SCALAR = re.compile(r"np\.(?:float|int|uint|bool_?|complex)\d*\(([^()]*)\)")


def plain(text: str) -> str:
    """``text`` with numpy scalar reprs (``np.float64(3.0)``) shown as plain numbers."""
    return _NUMPY_SCALAR.sub(r"\1", text)


class InputError(ValueError):
    """A bad input, with the dotted name of the field it came from.

    Picklable (a sweep's worker raises it and the parent re-raises it).
    """

    def __init__(self, field: str, reason: str):
        self.field = field
        reason = plain(reason)
        self.reason = reason
        super().__init__(f"{field}: {reason}")

    def __reduce__(self):
        return (type(self), (self.field, self.reason))


#: numpy dtype kinds accepted as numbers: signed and unsigned integers, floats.
_REAL_KINDS = "iuf"


def _kind_name(a: np.ndarray, value) -> str:
    kind = a.dtype.kind
    names = {
        "b": "a boolean",
        "U": "a string",
        "S": "bytes",
        "c": "a complex number",
        "M": "a datetime",
        "m": "a time delta",
        "V": "a structured value",
    }
    if kind in names:
        return names[kind]
    return f"a {type(value).__name__}"


def _contains_bool(value) -> bool:
    """True if a (nested) Python sequence holds a bool (numpy turns [1, True] into ints)."""
    stack = [value]
    while stack:
        x = stack.pop()
        if isinstance(x, (bool, np.bool_)):
            return True
        if isinstance(x, (list, tuple)):
            stack.extend(x)
    return False


def real_array(value, field: str) -> np.ndarray:
    """``value`` as a float array, by the one coercion rule of every numeric input.

    Accepted: real numbers (int, float, numpy integer and floating scalars)
    and (nested) sequences or numpy arrays of them.  Refused with
    :class:`InputError`: bools, strings, bytes, complex numbers, datetimes,
    ragged nestings, other objects, and integers beyond the float range.
    NaN and inf pass here (the shape checks refuse them).
    """
    if isinstance(value, (str, bytes, bool, np.bool_)):
        raise InputError(
            field, f"expected a number, got {_kind_name(np.asarray(value), value)} {short(value)}"
        )
    try:
        a = np.asarray(value)
    except (TypeError, ValueError, OverflowError, RecursionError) as exc:
        raise InputError(field, f"expected numbers, got {short(value)}") from exc
    if a.dtype.kind == "O":
        # Python ints beyond int64, None, dicts, Decimals, ...: only real numbers pass.
        items = a.ravel()
        for x in items:
            if isinstance(x, (bool, np.bool_)) or not isinstance(
                x, (int, float, np.integer, np.floating)
            ):
                where = "" if x is value else f" in {short(value)}"
                raise InputError(field, f"expected numbers, got {short(x)}{where}")
        try:
            return a.astype(float)
        except OverflowError as exc:
            raise InputError(field, f"a number beyond the float range: {short(value)}") from exc
    if a.dtype.kind not in _REAL_KINDS:
        how = " in " if a.ndim else " "
        raise InputError(
            field, f"expected real numbers, got {_kind_name(a, value)}{how}{short(value)}"
        )
    if isinstance(value, (list, tuple)) and _contains_bool(value):
        raise InputError(field, f"expected numbers, got a boolean in {short(value)}")
    return a.astype(float, copy=False)


def _array(value, field: str, shape: tuple[int, ...]) -> np.ndarray:
    a = real_array(value, field)
    nd = len(shape)
    if a.shape[a.ndim - nd :] != shape or a.ndim not in (nd, nd + 1):
        want = f"{shape} or (N, {', '.join(map(str, shape))})" if shape else "a number or (N,)"
        raise InputError(field, f"expected shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(field, "contains NaN or inf")
    return a


def indexed(check, value, field: str, ndim: int, **kw) -> np.ndarray:
    """``check(value, field, **kw)``; when a batch (one more axis than ``ndim``)
    fails, the error names the first failing sample.  The search runs only on
    the failure path, so a valid batch costs nothing more."""
    try:
        return check(value, field, **kw)
    except InputError as exc:
        try:
            a = real_array(value, field)
        except InputError:
            raise exc from None
        if a.ndim != ndim + 1:
            raise
        for k in range(a.shape[0]):
            try:
                check(a[k], field, **kw)
            except InputError as one:
                raise InputError(field, f"batch sample {k}: {one.reason}") from exc
        raise


def scalar(value, field: str, positive: bool = False) -> np.ndarray:
    a = _array(value, field, ())
    if positive and np.any(a <= 0):
        raise InputError(field, f"must be positive, got {a if a.ndim == 0 else a[a <= 0][0]}")
    return a


def vector(value, field: str, size: int = 3) -> np.ndarray:
    return _array(value, field, (size,))


def matrix(value, field: str) -> np.ndarray:
    return _array(value, field, (3, 3))


def _components(a: np.ndarray) -> np.ndarray:
    """The nine entries of (..., 3, 3) matrices as nine contiguous arrays (row-major):
    elementwise arithmetic on them is far faster than on strided 3x3 stacks."""
    return np.ascontiguousarray(np.moveaxis(a.reshape(a.shape[:-2] + (9,)), -1, 0))


def _symmetric_eigenvalues(a: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Ascending eigenvalues of symmetric 3x3 tensors, shape (..., 3).

    Closed form (the trigonometric solution of the characteristic cubic),
    vectorised over the batch; it can be off by ~1e-8 of the largest moment
    near repeated eigenvalues, so the cases whose checks below are within
    1e-6 of a threshold are recomputed with LAPACK (``eigvalsh``).
    """
    with np.errstate(all="ignore"):  # 0/0 (a zero tensor) is caught below, per case
        # Scaled to entries of at most 1, so that no square over- or underflows.
        size = np.abs(c).max(axis=0)
        a00, a01, a02, _, a11, a12, _, _, a22 = c / size
        t = (a00 + a11 + a22) / 3
        b00, b11, b22 = a00 - t, a11 - t, a22 - t
        off = a01 * a01 + a02 * a02 + a12 * a12
        p = np.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2 * off) / 6)
        det = (
            b00 * (b11 * b22 - a12 * a12)
            - a01 * (a01 * b22 - a12 * a02)
            + a02 * (a01 * a12 - b11 * a02)
        )
        r = np.where(p > 0, det / (2 * p * p * p), 0.0)
        phi = np.arccos(np.clip(r, -1.0, 1.0)) / 3
        top = t + 2 * p * np.cos(phi)
        low = t + 2 * p * np.cos(phi + 2 * np.pi / 3)
        lam = np.stack([low, 3 * t - low - top, top], axis=-1) * size[..., None]
        scale = np.abs(lam).max(axis=-1)
    near = (
        (np.abs(lam[..., 0]) <= 1e-6 * scale)
        | (np.abs(lam[..., 0] + lam[..., 1] - lam[..., 2]) <= 1e-6 * scale)
        | ~np.isfinite(scale)
    )
    if np.any(near):
        if lam.ndim == 1:
            return np.linalg.eigvalsh(a)
        lam[near] = np.linalg.eigvalsh(a[near])
    return lam


def inertia(value, field: str) -> np.ndarray:
    """A symmetric positive-definite tensor obeying the triangle inequality."""
    a = matrix(value, field)
    c = _components(a)
    scale = np.abs(c).max(axis=0)
    asym = np.maximum(np.maximum(np.abs(c[1] - c[3]), np.abs(c[2] - c[6])), np.abs(c[5] - c[7]))
    if np.any(asym > SYMMETRY_TOL * np.maximum(scale, 1e-300)):
        raise InputError(field, "inertia tensor is not symmetric")
    moments = _symmetric_eigenvalues(a, c)  # ascending, per case
    # A zero moment (a rod about its axis) rotated into other axes comes back
    # as +-1e-17 or so: count moments below 1e-12 of the largest as zero.
    low = moments[..., 0] <= PD_TOL * moments[..., 2]
    if np.any(low):
        worst = np.flatnonzero(np.atleast_1d(low))[0]
        exact = np.linalg.eigvalsh(a.reshape(-1, 3, 3)[worst])  # for the message only
        raise InputError(
            field,
            f"inertia tensor is not positive-definite (principal moments {exact.tolist()})",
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
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = _components(a)
    err = np.abs(c00 * c00 + c01 * c01 + c02 * c02 - 1)
    for gram in (
        c10 * c10 + c11 * c11 + c12 * c12 - 1,
        c20 * c20 + c21 * c21 + c22 * c22 - 1,
        c00 * c10 + c01 * c11 + c02 * c12,
        c00 * c20 + c01 * c21 + c02 * c22,
        c10 * c20 + c11 * c21 + c12 * c22,
    ):
        err = np.maximum(err, np.abs(gram))
    if np.any(err > ROTATION_TOL):
        raise InputError(field, f"not orthonormal (|C C^T - 1| = {np.max(err):.3g} > 1e-9)")
    det = (
        c00 * (c11 * c22 - c12 * c21)
        - c01 * (c10 * c22 - c12 * c20)
        + c02 * (c10 * c21 - c11 * c20)
    )
    if np.any(det < 0):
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
