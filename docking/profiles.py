"""Prescribed relative motion of the rendezvous vehicle during the maneuver.

The paper prescribes the maneuver by q(t) and ν(t) (Eqs. 16-22, Fig. 2).  Here
it is described by the path of m's docking port and by m's attitude relative to
M, both in main axes (NOTATION.md):

- the port, the point ρ (``rendezvous_point``, rendezvous axes) of m, is at
  s(t) from M's mass centre, from s(0) = ``main_point`` (the contact point) to
  s(T) = ``latch.port_position``;
- m's attitude relative to M, C(t) (rendezvous axes -> main axes), goes from
  C(0) to C(T) by a rotation about the fixed axis of C(T) C(0)^T.

Then q(t) = s(t) - C(t) ρ, and every other prescribed quantity follows exactly
by CasADi's algorithmic differentiation with respect to the time symbol:
q̇' = dq/dt and q̈' = d²q/dt² (rates as seen in main axes, Eqs. 21-22),
[ν]x = Ċ Cᵀ and ν̇ = dν/dt.

Profiles (τ = t/T):

==================  ==========================  ================================
translation         rotation                    blend f(τ) of the displacement
==================  ==========================  ================================
``constant-velocity`` ``constant-rate``          f = τ
``minimum-jerk``    ``minimum-jerk``            f = 10τ³ - 15τ⁴ + 6τ⁵ (zero rate
                                                and acceleration at both ends)
``none``            ``none``                    f = 0 (port held / attitude held)
==================  ==========================  ================================

Python users may give their own s(t) and C(t) (or q(t) and ν(t)) as functions
of a CasADi time symbol; see :func:`motion`.  The contact phase's prescriptions
are those of the maneuver at t = 0+: ν0 = ν(0+) and q̇_c = ṡ(0+), which equals
q̇'(0+) - ν0 x p (Eqs. 3, 4, 21).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from docking import _loader
from docking import _validate as v

TRANSLATIONS: tuple[str, ...] = ("constant-velocity", "minimum-jerk", "none")
ROTATIONS: tuple[str, ...] = ("constant-rate", "minimum-jerk", "none")

#: Tolerance for "the path starts at the contact point" and similar identities.
CONSISTENCY_TOL = 1e-9

#: A user profile: a function of the CasADi time symbol (an SX scalar).
TimeFunction = Callable[[ca.SX], object]

#: The numeric parameters of every profile motion, in order: (name, size, unit,
#: description).  One layout for all profiles, so a compiled integrator serves
#: every scenario with the same profiles; :mod:`docking.engine` lays its
#: parameter vector out from this table (names shared with the contact ports
#: are the same quantity).
PARAMETERS: tuple[tuple[str, int, str, str], ...] = (
    ("rendezvous_point", 3, "m", "rho, m's port from m's mass centre, rendezvous axes"),
    ("main_point", 3, "m", "s(0), the contact point from M's mass centre, main axes"),
    ("port_position", 3, "m", "s(T), the port position at latching, main axes"),
    ("C", 9, "1", "C(0), m's attitude at contact, rendezvous -> main axes (row-major)"),
    ("axis", 3, "1", "unit axis of the rotation C(T) C(0)^T, main axes"),
    ("angle", 1, "rad", "angle of the rotation C(T) C(0)^T"),
    ("T", 1, "s", "duration of the maneuver"),
)


def _slices() -> dict[str, slice | int]:
    out: dict[str, slice | int] = {}
    k = 0
    for name, size, _, _ in PARAMETERS:
        out[name] = k if size == 1 else slice(k, k + size)
        k += size
    return out


_SLICES = _slices()
_P_RHO, _P_S0, _P_ST, _P_C0, _P_AXIS, _P_ANGLE, _P_T = (
    _SLICES[name] for name, _, _, _ in PARAMETERS
)
N_PARAMS = sum(size for _, size, _, _ in PARAMETERS)

#: Outputs of :attr:`Motion.function`, in order (matrices flattened row-major).
OUTPUTS: tuple[tuple[str, int, str], ...] = (
    ("s", 3, "port position of m from M's mass centre, main axes [m]"),
    ("sdot", 3, "port velocity relative to M, as seen in main axes [m/s]"),
    ("C", 9, "DCM rendezvous axes -> main axes (row-major)"),
    ("q", 3, "m's mass centre relative to M's, main axes [m]"),
    ("qdot_rel", 3, "q̇', rate of q as seen in main axes [m/s]"),
    ("qddot_rel", 3, "q̈', second rate of q as seen in main axes [m/s^2]"),
    ("nu", 3, "angular velocity of m relative to M, main axes [rad/s]"),
    ("nudot", 3, "rate of nu as seen in main axes [rad/s^2]"),
)


# --------------------------------------------------------------------------
# small numeric and symbolic helpers
# --------------------------------------------------------------------------


def blend(kind: str, tau):
    """The displacement fraction f(τ) of a profile (works on floats and SX)."""
    if kind in ("constant-velocity", "constant-rate"):
        return tau
    if kind == "minimum-jerk":
        return tau**3 * (10 - 15 * tau + 6 * tau**2)
    if kind == "none":
        return 0 * tau
    raise ValueError(f"unknown profile {kind!r}")


def skew(w) -> ca.SX:
    """[w]x, the cross-product matrix (SX)."""
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


def vee(W) -> ca.SX:
    """The vector of the skew part of W (inverse of :func:`skew`)."""
    return 0.5 * ca.vertcat(W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1])


def rodrigues(axis, angle) -> ca.SX:
    """Rotation by ``angle`` about the unit ``axis`` (SX); smooth in the angle."""
    K = skew(axis)
    return ca.SX.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def axis_angle_matrix(axis: ArrayLike, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` [rad] about ``axis`` (normalised here)."""
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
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
    aw, av, bw, bv = a[0], a[1:4], b[0], b[1:4]
    return ca.vertcat(aw * bw - ca.dot(av, bv), aw * bv + bw * av + ca.cross(av, bv))


def row_major(A) -> ca.SX:
    """A 3x3 SX matrix as the 9x1 row-major port of the generated functions."""
    return ca.reshape(A.T, 9, 1)


def from_row_major(a) -> ca.SX:
    return ca.reshape(a, 3, 3).T


# --------------------------------------------------------------------------
# the motion object
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Motion:
    """A prescribed relative motion as a CasADi function of time.

    ``function(t, p, c)`` returns :data:`OUTPUTS` at time ``t`` [s], for the
    numeric parameters ``p`` = :attr:`params` and the auxiliary state ``c``
    (empty, except for the (q, ν) form, where ``c`` is the quaternion of C,
    integrated from ``aux0`` with ``aux_rate(t, p, c)``).

    ``key`` is a hashable description of the symbolic structure (``None`` for
    user functions): motions with equal keys differ only in ``params``, so the
    integrator built for one serves the other.
    """

    function: ca.Function
    aux_rate: ca.Function | None
    params: np.ndarray
    aux0: np.ndarray
    duration: float
    key: tuple | None

    @property
    def n_aux(self) -> int:
        return int(self.aux0.size)

    def at(self, t: float) -> dict[str, np.ndarray]:
        """The prescribed quantities at time ``t`` (motions without auxiliary state).

        Matrices come back as 3x3 arrays.
        """
        if self.n_aux:
            raise ValueError("a (q, nu) motion needs its attitude integrated; use the maneuver")
        out = self.function(float(t), self.params, np.zeros(0))
        res = {}
        for (name, size, _), val in zip(OUTPUTS, out, strict=True):
            a = np.asarray(val, dtype=float).reshape(size)
            res[name] = a.reshape(3, 3) if size == 9 else a
        return res

    def at_start(self) -> dict[str, np.ndarray]:
        """Prescribed quantities at t = 0+ (valid for every form of motion)."""
        out = self.function(0.0, self.params, self.aux0)
        res = {}
        for (name, size, _), val in zip(OUTPUTS, out, strict=True):
            a = np.asarray(val, dtype=float).reshape(size)
            res[name] = a.reshape(3, 3) if size == 9 else a
        return res


def _derived(t: ca.SX, s: ca.SX, C: ca.SX, rho: ca.SX) -> list[ca.SX]:
    """All outputs from s(t) and C(t) by AD in t (Eqs. 21-22 need q̇', q̈')."""
    sdot = ca.jacobian(s, t)
    Cdot = ca.reshape(ca.jacobian(ca.reshape(C, 9, 1), t), 3, 3)
    nu = vee(Cdot @ C.T)  # Ċ = [ν]x C
    nudot = ca.jacobian(nu, t)
    q = s - C @ rho
    qdot = ca.jacobian(q, t)
    qddot = ca.jacobian(qdot, t)
    return [s, sdot, row_major(C), q, qdot, qddot, nu, nudot]


def _sx_vector(value, name: str, t: ca.SX) -> ca.SX:
    try:
        e = ca.SX(value)
    except Exception as exc:  # noqa: BLE001 -- any user-side failure is an input error
        raise v.InputError(name, f"must return a CasADi expression, got {value!r}") from exc
    if e.shape not in ((3, 1), (1, 3)):
        raise v.InputError(name, f"must return a 3-vector, got shape {e.shape}")
    e = ca.reshape(e, 3, 1)
    _check_only_t(e, name, t)
    return e


def _sx_matrix(value, name: str, t: ca.SX) -> ca.SX:
    try:
        e = ca.SX(value)
    except Exception as exc:  # noqa: BLE001
        raise v.InputError(name, f"must return a CasADi expression, got {value!r}") from exc
    if e.shape != (3, 3):
        raise v.InputError(name, f"must return a 3x3 matrix, got shape {e.shape}")
    _check_only_t(e, name, t)
    return e


def _check_only_t(e: ca.SX, name: str, t: ca.SX) -> None:
    free = [str(s) for s in ca.symvar(e) if not ca.is_equal(s, t)]
    if free:
        raise v.InputError(name, f"depends on symbols other than the time symbol: {free}")


def _call_user(fn: TimeFunction, t: ca.SX, name: str):
    if not callable(fn):
        raise v.InputError(name, f"expected a profile name or a function of time, got {fn!r}")
    try:
        return fn(t)
    except Exception as exc:  # noqa: BLE001
        raise v.InputError(name, f"calling the user function failed: {exc}") from exc


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.max(np.abs(a - b)) <= CONSISTENCY_TOL * max(1.0, np.max(np.abs(b))))


def motion(
    *,
    duration: float,
    rendezvous_point: ArrayLike,
    main_point: ArrayLike,
    attitude: ArrayLike,
    translation: str | TimeFunction = "none",
    rotation: str | TimeFunction = "none",
    port_position: ArrayLike | None = None,
    relative_attitude: ArrayLike | None = None,
) -> Motion:
    """Build the prescribed relative motion from profiles or user functions.

    Parameters
    ----------
    duration : T [s], positive.
    rendezvous_point : ρ, m's port from its mass centre, rendezvous axes [m].
    main_point : the contact point on M from M's mass centre, main axes [m]:
        s(0).
    attitude : C(0), m's attitude at contact (rendezvous -> main axes).
    translation : a profile name from :data:`TRANSLATIONS`, or s(t): a function
        of the CasADi time symbol returning the port position (a 3-vector
        expression, main axes).  It must start at ``main_point``.
    rotation : a profile name from :data:`ROTATIONS`, or C(t): a function of the
        time symbol returning a 3x3 DCM expression.  It must start at
        ``attitude`` (and stay orthonormal: that is the user's responsibility;
        it is checked at t = 0 and t = T).
    port_position : s(T) for a profile (default s(0)).  With a user s(t) it may
        be given as a check.
    relative_attitude : C(T) for a profile (default C(0)); with a user C(t),
        optional check.

    Field names in errors follow the scenario schema (``maneuver.translation``,
    ``latch.port_position``, ...).
    """
    T = float(v.scalar(duration, "maneuver.duration", positive=True))
    rho = v.vector(rendezvous_point, "contact.rendezvous_point")
    s0 = v.vector(main_point, "contact.main_point")
    C0 = v.rotation(attitude, "rendezvous.attitude")
    sT = s0 if port_position is None else v.vector(port_position, "latch.port_position")
    CT = (
        C0
        if relative_attitude is None
        else v.rotation(relative_attitude, "latch.relative_attitude")
    )
    for a, name in (
        (rho, "contact.rendezvous_point"),
        (s0, "contact.main_point"),
        (C0, "rendezvous.attitude"),
        (sT, "latch.port_position"),
        (CT, "latch.relative_attitude"),
    ):
        if a.ndim != (2 if name.endswith("attitude") else 1):
            raise v.InputError(name, "a maneuver takes one case, not a batch")

    if isinstance(translation, str):
        if translation not in TRANSLATIONS:
            raise v.InputError(
                "maneuver.translation",
                f"must be one of {', '.join(TRANSLATIONS)} or a function of time, "
                f"got {translation!r}",
            )
        if translation == "none" and not _close(sT, s0):
            raise v.InputError(
                "latch.port_position",
                f"translation 'none' holds the port at the contact point {s0.tolist()}, but the "
                f"port position at latch is {sT.tolist()}",
            )
    if isinstance(rotation, str):
        if rotation not in ROTATIONS:
            raise v.InputError(
                "maneuver.rotation",
                f"must be one of {', '.join(ROTATIONS)} or a function of time, got {rotation!r}",
            )
        if rotation == "none" and not _close(CT, C0):
            raise v.InputError(
                "latch.relative_attitude",
                "rotation 'none' holds m's attitude at its contact value C(0), but the relative "
                f"attitude at latch differs from it (C(T) = {CT.tolist()})",
            )

    axis, angle = axis_angle(relative_rotation(CT, C0))
    params = np.zeros(N_PARAMS)
    params[_P_RHO], params[_P_S0], params[_P_ST] = rho, s0, sT
    params[_P_C0] = C0.reshape(9)
    params[_P_AXIS], params[_P_ANGLE], params[_P_T] = axis, angle, T

    key = None
    if isinstance(translation, str) and isinstance(rotation, str):
        key = ("profiles", translation, rotation)
        fn = profile_function(translation, rotation)
    else:
        fn = _motion_function(translation, rotation)
    m = Motion(fn, None, params, np.zeros(0), T, key)

    # User functions: the path must start at the contact point and end where
    # the latch says (when it says).
    if not isinstance(translation, str) or not isinstance(rotation, str):
        start, end = m.at(0.0), m.at(T)
        _check_user_ends(
            start, end, s0, C0, port_position, relative_attitude, translation, rotation
        )
    return m


@functools.cache
def profile_function(translation: str, rotation: str) -> ca.Function:
    """The :attr:`Motion.function` of a pair of built-in profiles, (t, p, c) ->
    :data:`OUTPUTS`, with p laid out as :data:`PARAMETERS`."""
    # Built-in profiles differ only in the numeric parameters: one function each.
    return _motion_function(translation, rotation)


def _motion_function(translation, rotation) -> ca.Function:
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", N_PARAMS)
    tau = t / p[_P_T]
    if isinstance(translation, str):
        s = p[_P_S0] + (p[_P_ST] - p[_P_S0]) * blend(translation, tau)
    else:
        s = _sx_vector(
            _call_user(translation, t, "maneuver.translation"), "maneuver.translation", t
        )
    if isinstance(rotation, str):
        C = rodrigues(p[_P_AXIS], p[_P_ANGLE] * blend(rotation, tau)) @ from_row_major(p[_P_C0])
    else:
        C = _sx_matrix(_call_user(rotation, t, "maneuver.rotation"), "maneuver.rotation", t)
    outs = _derived(t, s, C, p[_P_RHO])
    c = ca.SX.sym("c", 0)
    return ca.Function("motion", [t, p, c], outs, ["t", "p", "c"], [o[0] for o in OUTPUTS])


def _check_user_ends(start, end, s0, C0, port_position, relative_attitude, translation, rotation):
    for when, vals in (("t = 0", start), ("t = T", end)):
        if not np.all(np.isfinite(np.concatenate([np.ravel(x) for x in vals.values()]))):
            raise v.InputError("maneuver", f"the prescribed motion is not finite at {when}")
    if not isinstance(translation, str) and not _close(start["s"], s0):
        raise v.InputError(
            "maneuver.translation",
            f"the port path does not start at the contact point: s(0) = {start['s'].tolist()}, "
            f"contact.main_point = {s0.tolist()}",
        )
    if not isinstance(rotation, str):
        for when, vals in (("0", start), ("T", end)):
            C = vals["C"]
            if np.max(np.abs(C @ C.T - np.eye(3))) > v.ROTATION_TOL or np.linalg.det(C) < 0:
                raise v.InputError("maneuver.rotation", f"C({when}) is not a rotation matrix")
        if not _close(start["C"], C0):
            raise v.InputError(
                "maneuver.rotation",
                f"the attitude does not start at the contact attitude: C(0) = "
                f"{start['C'].tolist()}, rendezvous.attitude = {C0.tolist()}",
            )
    if port_position is not None and not isinstance(translation, str):
        if not _close(end["s"], np.asarray(port_position, dtype=float)):
            raise v.InputError(
                "latch.port_position",
                f"differs from the end of the port path: s(T) = {end['s'].tolist()}, "
                f"latch.port_position = {np.asarray(port_position).tolist()}",
            )
    if relative_attitude is not None and not isinstance(rotation, str):
        if not _close(end["C"], np.asarray(relative_attitude, dtype=float)):
            raise v.InputError(
                "latch.relative_attitude",
                f"differs from the end of the attitude path: C(T) = {end['C'].tolist()}",
            )


def relative_motion(
    *,
    duration: float,
    rendezvous_point: ArrayLike,
    main_point: ArrayLike,
    attitude: ArrayLike,
    relative_position: TimeFunction,
    relative_angular_velocity: TimeFunction,
) -> Motion:
    """The paper's form of the prescription: q(t) and ν(t) (Eqs. 16, 38, 52).

    ``relative_position(t)`` returns q (m's mass centre from M's, main axes)
    and ``relative_angular_velocity(t)`` returns ν (main axes), both as CasADi
    expressions of the time symbol.  C(t) is then integrated from C(0) =
    ``attitude`` along with the maneuver (as a quaternion, Ċ = [ν]x C).  q(0)
    must equal ``main_point`` - C(0) ρ (the port starts at the contact point).
    """
    T = float(v.scalar(duration, "maneuver.duration", positive=True))
    rho = v.vector(rendezvous_point, "contact.rendezvous_point")
    s0 = v.vector(main_point, "contact.main_point")
    C0 = v.rotation(attitude, "rendezvous.attitude")
    params = np.zeros(N_PARAMS)
    params[_P_RHO], params[_P_S0], params[_P_T] = rho, s0, T
    params[_P_C0] = C0.reshape(9)

    t = ca.SX.sym("t")
    p = ca.SX.sym("p", N_PARAMS)
    c = ca.SX.sym("c", 4)
    name_q, name_nu = "maneuver.relative_position", "maneuver.relative_angular_velocity"
    q = _sx_vector(_call_user(relative_position, t, name_q), name_q, t)
    nu = _sx_vector(_call_user(relative_angular_velocity, t, name_nu), name_nu, t)
    cn = c / ca.norm_2(c)
    C = quaternion_matrix(cn)
    qdot = ca.jacobian(q, t)
    qddot = ca.jacobian(qdot, t)
    nudot = ca.jacobian(nu, t)
    s = q + C @ p[_P_RHO]
    sdot = qdot + ca.cross(nu, C @ p[_P_RHO])  # ṡ = q̇' - ν x p, p = -C ρ
    outs = [s, sdot, row_major(C), q, qdot, qddot, nu, nudot]
    fn = ca.Function("motion", [t, p, c], outs, ["t", "p", "c"], [o[0] for o in OUTPUTS])
    # Ċ = [ν]x C: the quaternion of C obeys ċ = ½ (0, ν) ⊗ c.
    rate = 0.5 * quaternion_product(ca.vertcat(0, nu), c)
    aux = ca.Function("motion_aux", [t, p, c], [rate], ["t", "p", "c"], ["c_dot"])
    m = Motion(fn, aux, params, matrix_to_quaternion(C0), T, None)
    start = m.at_start()
    if not _close(start["s"], s0):
        raise v.InputError(
            name_q,
            f"the port path does not start at the contact point: q(0) + C(0) rho = "
            f"{start['s'].tolist()}, contact.main_point = {s0.tolist()}",
        )
    return m
