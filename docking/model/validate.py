"""Input checking shared by the public API and the scenario loader.

Every check raises :class:`InputError` (a ``ValueError``) whose message starts
with the name of the offending argument or scenario key.  Arrays may carry one
leading batch axis; :func:`batch_size` reconciles them.
"""

from __future__ import annotations

import functools
import re
import reprlib
from collections.abc import Iterable

import casadi as ca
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
        if isinstance(x, np.ndarray) and x.dtype.kind == "b":  # np.array(True) in a list
            return True
        if isinstance(x, (bytes, bytearray, memoryview)):  # numpy reads a buffer as numbers
            return True
        if isinstance(x, (list, tuple)):
            stack.extend(x)
    return False


def choice(value, field: str, options) -> str:
    """``value`` if it is one of the strings ``options``, else an InputError
    naming ``field`` (a numpy array or a list is refused, not compared)."""
    if not isinstance(value, str) or value not in options:
        allowed = ", ".join(repr(o) for o in options)
        raise InputError(field, f"must be one of {allowed}, got {short(value)}")
    return value


def compiled_flag(value, field: str = "compiled"):
    """A ``compiled`` argument: True, False or "cached" (nothing else)."""
    if value is True or value is False or (isinstance(value, str) and value == "cached"):
        return value
    raise InputError(field, f"must be True, False or 'cached', got {short(value)}")


def real_array(value, field: str) -> np.ndarray:
    """``value`` as a float array, by the one coercion rule of every numeric input.

    Accepted: real numbers (int, float, numpy integer and floating scalars)
    and (nested) sequences or numpy arrays of them.  Refused with
    :class:`InputError`: bools (also numpy bool arrays inside a list), strings,
    bytes and other buffers (bytearray, memoryview), complex numbers, datetimes,
    ragged nestings, other objects, and integers beyond the float range.
    NaN and inf pass here (the shape checks refuse them).
    """
    # buffers (bytearray, memoryview) are bytes to numpy: b"abc" is not [97, 98, 99]
    if isinstance(value, (str, bytes, bytearray, memoryview, bool, np.bool_)):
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
        raise InputError(field, f"expected numbers, got a boolean or a buffer in {short(value)}")
    return a.astype(float, copy=False)


def _array(value, field: str, shape: tuple[int, ...], finite: bool = True) -> np.ndarray:
    a = real_array(value, field)
    nd = len(shape)
    if a.shape[a.ndim - nd :] != shape or a.ndim not in (nd, nd + 1):
        want = f"{shape} or (N, {', '.join(map(str, shape))})" if shape else "a number or (N,)"
        raise InputError(field, f"expected shape {want}, got {a.shape}")
    if finite and not _all_finite(a):
        raise InputError(field, "contains NaN or inf")
    return a


def _all_finite(a: np.ndarray) -> bool:
    """No NaN or inf in ``a``.  A long array is summed first (no temporary: a
    NaN or an inf makes the sum NaN or inf, so a finite sum settles it; only
    a sum that overflows needs the elementwise test)."""
    if a.size > 4096:
        with np.errstate(all="ignore"):
            if np.isfinite(np.add.reduce(a, axis=None)):
                return True
    return bool(np.all(np.isfinite(a)))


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


def vector(value, field: str, size: int = 3, finite: bool = True) -> np.ndarray:
    """A (size,) or (N, size) float array; ``finite=False`` leaves the NaN/inf
    test to the caller (who must make it before trusting a result)."""
    return _array(value, field, (size,), finite)


def matrix(value, field: str) -> np.ndarray:
    return _array(value, field, (3, 3))


def _components(a: np.ndarray) -> np.ndarray:
    """The nine entries of (..., 3, 3) matrices as nine contiguous arrays (row-major):
    one transposing copy, then every elementwise operation reads contiguous
    memory (on strided rows each one would read all nine entries' cache lines)."""
    return np.ascontiguousarray(np.moveaxis(a.reshape(a.shape[:-2] + (9,)), -1, 0))


class _NumpyOps:
    abs = staticmethod(np.abs)
    max = staticmethod(np.maximum)
    where = staticmethod(np.where)
    both = staticmethod(np.logical_and)


class _CasadiOps:
    abs = staticmethod(ca.fabs)
    max = staticmethod(ca.fmax)
    where = staticmethod(ca.if_else)
    both = staticmethod(ca.logic_and)


def _positive_definite(c, shift, o=_NumpyOps):
    """Whether the symmetric tensors with row-major components ``c`` (nine
    arrays), plus ``shift`` times the identity, are positive-definite: the
    leading principal minors (Sylvester's criterion), closed form."""
    a00, a01, a02, _, a11, a12, _, _, a22 = c
    a00, a11, a22 = a00 + shift, a11 + shift, a22 + shift
    m2 = a00 * a11 - a01 * a01
    det = (
        a00 * (a11 * a22 - a12 * a12)
        - a01 * (a01 * a22 - a12 * a02)
        + a02 * (a01 * a12 - a11 * a02)
    )
    return o.both(o.both(a00 > 0, m2 > 0), det > 0)


def _inertia_flags(c, o=_NumpyOps):
    """(symmetric, positive-definite, triangle inequality) per case, from the
    nine components: one formula for numpy and for the compiled kernel."""
    scale = o.abs(c[0])
    for k in range(1, 9):
        scale = o.max(scale, o.abs(c[k]))
    asym = o.max(o.max(o.abs(c[1] - c[3]), o.abs(c[2] - c[6])), o.abs(c[5] - c[7]))
    symmetric = asym <= SYMMETRY_TOL * o.max(scale, 1e-300)
    tr = c[0] + c[4] + c[8]
    d = o.where(tr > 0, tr, np.nan)
    # One division (a multiply per entry is much cheaper than nine divides); a
    # tiny trace is first scaled by an exact power of two, so that its
    # reciprocal does not overflow (a 1e-320 body is still a body).
    s = o.where(d < 2.0**-900, 2.0**600, 1.0)
    r = 1.0 / (d * s)
    u = [(ck * s) * r for ck in c]  # scaled by the trace: no square over- or underflows
    pd = o.both(tr > 0, _positive_definite(u, -PD_TOL, o))
    # (t/2)(1 + 1e-9) E - I, scaled by t
    triangle = _positive_definite([-x for x in u], 0.5 * (1 + 1e-9), o)
    return symmetric, pd, triangle


def _gram_and_det(c):
    """The six independent entries of C C^T - 1 and det C, from the nine
    components of C (row-major): the orthonormality and handedness test of a
    rotation, one formula for the numpy check and for the compiled kernel."""
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = c
    gram = (
        c00 * c00 + c01 * c01 + c02 * c02 - 1,
        c10 * c10 + c11 * c11 + c12 * c12 - 1,
        c20 * c20 + c21 * c21 + c22 * c22 - 1,
        c00 * c10 + c01 * c11 + c02 * c12,
        c00 * c20 + c01 * c21 + c02 * c22,
        c10 * c20 + c11 * c21 + c12 * c22,
    )
    det = (
        c00 * (c11 * c22 - c12 * c21)
        - c01 * (c10 * c22 - c12 * c20)
        + c02 * (c10 * c21 - c11 * c20)
    )
    return gram, det


def _rotation_flags(c, o=_NumpyOps):
    """(max |C C^T - 1| entry, det) per case, from the nine components."""
    gram, det = _gram_and_det(c)
    err = o.abs(gram[0])
    for g in gram[1:]:
        err = o.max(err, o.abs(g))
    return err, det


#: Batches at least this long are checked by a compiled kernel first (the same
#: formulas, four cases at a time in C, one pass over the batch: the lane
#: kernels of :func:`kernel_functions` that derive emits into ``generated/c/``);
#: only a batch it flags, or any batch without a C compiler, goes through the
#: numpy checks, which name the problem and the case.  A kernel call costs
#: microseconds at any length, the numpy checks about 0.2 ms per vehicle even
#: for a few dozen cases; below this length (and for one case) the numpy
#: checks run, so that building a vehicle or two never waits for a first compile.
KERNEL_BATCH = 32


def _kernel_ok(c, kind: str):
    """The compiled check's decision on one case (nine casadi scalars): a case
    it passes passes the numpy checks of :func:`inertia` / :func:`rotation`.

    The same formulas, written for fewer operations per case: the rotation
    test compares each entry of C C^T - 1 with the tolerance (the same
    decision as their maximum); the inertia test is :func:`_inertia_flags`
    with the symmetry bound taken from the trace (the largest entry of a
    positive-definite tensor lies in [t/3, t], so ``asym <= tol * 0.33 t``
    implies the numpy ``asym <= tol * max|entry|``: stricter, never looser;
    a case it refuses goes through the numpy checks, which decide).  NaN and
    inf fail through the lane kernel's own input test."""
    o = _CasadiOps
    if kind == "rotation":
        gram, det = _gram_and_det(c)
        ok = o.abs(gram[0]) <= ROTATION_TOL
        for g in gram[1:]:
            ok = o.both(ok, o.abs(g) <= ROTATION_TOL)
        return o.both(ok, det >= 0)
    tr = c[0] + c[4] + c[8]
    d = o.where(tr > 0, tr, np.nan)
    s = o.where(d < 2.0**-900, 2.0**600, 1.0)  # as in _inertia_flags
    # 1 / (d s), spelled so that casadi keeps one division and nine multiplies
    # (it rewrites x * (1 / y) as x / y): 2 (d s) is exact, so the quotient is
    # the same number, and u is bit for bit the numpy check's (an overflow of
    # 2 (d s) gives r = 0, which fails the test: the numpy check then decides)
    r = 2.0 / ((d * s) * 2.0)
    u = [(ck * s) * r for ck in c]
    pd = o.both(tr > 0, _positive_definite(u, -PD_TOL, o))
    triangle = _positive_definite([-x for x in u], 0.5 * (1 + 1e-9), o)
    bound = SYMMETRY_TOL * 0.33  # relative to t: u is scaled by 1/t
    symmetric = o.both(
        o.both(o.abs(u[1] - u[3]) <= bound, o.abs(u[2] - u[6]) <= bound),
        o.abs(u[5] - u[7]) <= bound,
    )
    return o.both(o.both(pd, triangle), symmetric)


def check_function(kind: str) -> ca.Function:
    """The compiled check of one case as an SX function (nine components,
    row-major): its output is 0 when the case passes :func:`_kernel_ok` and NaN
    when it does not (a lane kernel returns the first case with a non-finite
    input or output).  derive emits its lane kernel into ``generated/c/``."""
    x = ca.SX.sym("x", 9)
    ok = _kernel_ok([x[k] for k in range(9)], kind)
    return ca.Function(f"check_{kind}", [x], [ca.if_else(ok, 0.0, np.nan)], ["x"], ["nan_if_bad"])


def vehicle_check_function(with_attitude: bool) -> ca.Function:
    """The compiled check of one vehicle's case, every field in one pass: mass
    (1), inertia (9), velocity (3), angular velocity (3) and, ``with_attitude``,
    attitude (9); 0 when the case passes (mass > 0, :func:`_kernel_ok` of the
    tensor and of the rotation, every number finite), else NaN."""
    ports = [ca.SX.sym(name, size) for name, size in _VEHICLE_PORTS[: 5 if with_attitude else 4]]
    ok = ca.logic_and(ports[0][0] > 0, _kernel_ok([ports[1][k] for k in range(9)], "inertia"))
    if with_attitude:
        ok = ca.logic_and(ok, _kernel_ok([ports[4][k] for k in range(9)], "rotation"))
    for vec in ports[2:4]:  # read, so that the kernel's input test covers them
        for k in range(3):
            ok = ca.logic_and(ok, ca.fabs(vec[k]) < np.inf)
    names = [name for name, _ in _VEHICLE_PORTS[: len(ports)]]
    return ca.Function("check_vehicle", ports, [ca.if_else(ok, 0.0, np.nan)], names, ["nan_if_bad"])


def kernel_functions() -> dict[str, ca.Function]:
    """Every compiled check, by the name of its lane kernel in ``generated/c/``."""
    return {
        "check_inertia_lanes": check_function("inertia"),
        "check_rotation_lanes": check_function("rotation"),
        "check_vehicle_lanes": vehicle_check_function(False),
        "check_vehicle_attitude_lanes": vehicle_check_function(True),
    }


#: C compiler flags of the check kernels: no FMA contraction, so that the
#: compiled decisions are the VM's IEEE arithmetic.
KERNEL_FLAGS = ("-O3", "-ffp-contract=off")


@functools.cache
def _kernel(name: str):
    """The compiled lane kernel ``name`` of :func:`kernel_functions`; None
    without a compiler."""
    from docking.engine import compiled as cc

    return cc.lane_kernel(name, flags=KERNEL_FLAGS)


def _kernel_accepts(kind: str, value) -> np.ndarray | None:
    """``value`` as a float array when it is a long batch of 3x3 matrices the
    compiled kernel passes (finite, and the ``kind`` check), else None."""
    if not isinstance(value, np.ndarray) or value.ndim != 3 or value.shape[1:] != (3, 3):
        return None
    n = value.shape[0]
    if n < KERNEL_BATCH or value.dtype.kind not in _REAL_KINDS:
        return None
    fn = _kernel(f"check_{kind}_lanes")
    if fn is None:
        return None
    a = np.ascontiguousarray(value, dtype=float)
    return a if fn(n, [a], [np.empty(1)]) == -1 else None


_VEHICLE_PORTS = (
    ("mass", 1),
    ("inertia", 9),
    ("velocity", 3),
    ("angular_velocity", 3),
    ("attitude", 9),
)
_VEHICLE_SHAPES = ((), (3, 3), (3,), (3,), (3, 3))


def vehicle_accepts(mass, inertia, velocity, angular_velocity, attitude) -> bool:
    """Whether a vehicle's fields, as given, are a long batch that the compiled
    check passes as a whole (one pass over every field's memory): each a
    C-contiguous float64 array of one case or of the inertia's N cases, the
    attitude possibly None.  False means "not decided here": the caller runs
    the field-by-field checks, which name the field and the case."""
    if not isinstance(inertia, np.ndarray) or inertia.ndim != 3:
        return False
    n = inertia.shape[0]
    if n < KERNEL_BATCH:
        return False
    fields = [mass, inertia, velocity, angular_velocity]
    if attitude is not None:
        fields.append(attitude)
    for a, shape in zip(fields, _VEHICLE_SHAPES, strict=False):
        if not (
            isinstance(a, np.ndarray)
            and a.dtype == np.float64
            and a.flags.c_contiguous
            and a.shape in (shape, (n, *shape))
        ):
            return False
    fn = _kernel("check_vehicle_attitude_lanes" if attitude is not None else "check_vehicle_lanes")
    return fn is not None and fn(n, fields, [np.empty(1)]) == -1


def inertia(value, field: str) -> np.ndarray:
    """A symmetric positive-definite tensor obeying the triangle inequality.

    No eigen-decomposition: with t = tr I, the smallest principal moment
    exceeds ``PD_TOL`` times the largest when I - PD_TOL t E is
    positive-definite (the largest moment lies in [t/3, t], so the tolerance
    is the relative one up to that factor), and the triangle inequality
    I1 + I2 >= I3, i.e. I3 <= t/2, holds exactly when (t/2) E - I is
    positive semi-definite, tested with a relative slack of 1e-9 as
    (t/2)(1 + 1e-9) E - I positive-definite.  Both tests are Sylvester's
    criterion on the entries scaled by t, vectorised over the batch (long
    batches in a compiled kernel of the same formulas).
    """
    fast = _kernel_accepts("inertia", value)
    if fast is not None:
        return fast
    a = matrix(value, field)
    with np.errstate(all="ignore"):  # a zero tensor gives 0/0, caught as not PD
        symmetric, pd, triangle = _inertia_flags(_components(a))
    if not np.all(symmetric):
        raise InputError(field, "inertia tensor is not symmetric")
    if not np.all(pd):
        worst = np.flatnonzero(~np.atleast_1d(pd))[0]
        exact = np.linalg.eigvalsh(a.reshape(-1, 3, 3)[worst])  # for the message only
        raise InputError(
            field,
            f"inertia tensor is not positive-definite (principal moments {exact.tolist()})",
        )
    if not np.all(triangle):
        raise InputError(
            field,
            "principal moments break the triangle inequality (I1 + I2 >= I3): no rigid body "
            "has this inertia",
        )
    return a


def rotation(value, field: str) -> np.ndarray:
    """A proper rotation matrix: orthonormal and det +1 within 1e-9."""
    fast = _kernel_accepts("rotation", value)
    if fast is not None:
        return fast
    a = matrix(value, field)
    err, det = _rotation_flags(_components(a))
    if np.any(err > ROTATION_TOL):
        raise InputError(field, f"not orthonormal (|C C^T - 1| = {np.max(err):.3g} > 1e-9)")
    if np.any(det < 0):
        raise InputError(field, "det = -1: a reflection, not a rotation")
    return a


#: Magnitudes beyond which a square over- or underflows (about 1e154 and
#: 1e-154): an input there can drive a closed form out of range.
HUGE, TINY = 1e150, 1e-150


def extreme_inputs(inputs: Iterable[tuple[str, np.ndarray, int]], case: int | None) -> list[str]:
    """``field: why`` for the inputs of one case whose magnitude is out of range
    (``(field, array, per-case ndim)`` as :func:`batch_size` takes them); an
    inertia tensor also by its smallest principal moment."""
    out = []
    for field, a, nd in inputs:
        a = np.asarray(a, dtype=float)
        x = a[case] if case is not None and a.ndim == nd + 1 else a
        mag = np.abs(x)
        if x.shape == (3, 3) and field.endswith("inertia"):
            lam = np.linalg.eigvalsh(0.5 * (x + x.T)) if np.all(np.isfinite(x)) else mag.ravel()
            low = float(np.min(np.abs(lam)))
            if 0 < low < TINY:
                out.append(f"{field}: principal moment {low:.3g}")
                continue
        if x.ndim == 1 and x.size == 3:
            norm = float(np.sqrt(np.sum(np.square(mag / max(float(mag.max()), 1e-300)))))
            norm *= float(mag.max())
            if norm > HUGE:
                out.append(f"{field}: |{field.rsplit('.', 1)[-1]}| = {norm:.3g}")
                continue
        big = float(mag.max()) if mag.size else 0.0
        small = mag[mag > 0]
        if big > HUGE:
            out.append(f"{field}: magnitude {big:.3g}")
        elif small.size and float(small.min()) < TINY:
            out.append(f"{field}: magnitude {float(small.min()):.3g}")
    return out


def check_finite(
    phase: str,
    outputs: dict[str, np.ndarray],
    inputs: Iterable[tuple[str, np.ndarray, int]],
    batch: int | None,
) -> None:
    """Raise :class:`InputError` when an output of ``phase`` is not finite, naming
    the inputs of the first such case that are out of range (or all of them as
    numerically degenerate when none is)."""
    if all(np.isfinite(np.asarray(val, dtype=float)).all() for val in outputs.values()):
        return
    bad = None
    for key, val in outputs.items():
        a = np.asarray(val, dtype=float)
        if batch is None:
            if not np.all(np.isfinite(a)):
                bad = (key, None)
                break
        else:
            ok = np.isfinite(a.reshape(batch, -1)).all(axis=1)
            if not ok.all():
                bad = (key, int(np.flatnonzero(~ok)[0]))
                break
    if bad is None:
        return
    key, case = bad
    inputs = list(inputs)
    where = "" if case is None else f" (case {case})"
    named = extreme_inputs(inputs, case)
    if named:
        raise InputError(
            named[0].split(":", 1)[0],
            f"drives the {phase} result {key!r} out of floating-point range{where}: "
            + "; ".join(named),
        )
    raise InputError(
        ", ".join(f for f, _, _ in inputs),
        f"the {phase} result {key!r} is not finite{where}: the inputs are numerically degenerate",
    )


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
