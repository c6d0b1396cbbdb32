"""Prescribed relative motion of the rendezvous vehicle during the maneuver.

The paper prescribes the maneuver by q(t) and ν(t) (Eqs. 16-22, Fig. 2).  Here
it is described by the path of m's docking port and by m's attitude relative to
M, both in main axes (docs/notation.md):

- the port, the point ρ (``rendezvous_point``, rendezvous axes) of m, is at
  s(t) from M's mass centre, from s(0) = ``main_point`` (the contact point) to
  s(T) = ``latch.port_position``;
- m's attitude relative to M, C(t) (rendezvous axes -> main axes), goes from
  C(0) to C(T) by a rotation about the fixed axis of C(T) C(0)^T.

Then q(t) = s(t) - C(t) ρ, and every other prescribed quantity follows exactly
by CasADi's algorithmic differentiation with respect to the time symbol:
q̇' = dq/dt and q̈' = d²q/dt² (rates as seen in main axes, Eqs. 21-22),
[ν]x = Ċ Cᵀ and ν̇ = dν/dt.  A rotation about a fixed unit axis k, C(t) =
R(k, φ(t)) C(0) (the built-in and Bézier rotations), has Ċ = φ̇ [k]x C: there
only φ(t) and s(t) are differentiated, ν = φ̇ k, ν̇ = φ̈ k, q̇' = ṡ - ν x Cρ and
q̈' = s̈ - ν̇ x Cρ - ν x (ν x Cρ): the same quantities, in a fraction of the
operations of the chain rule through the nine direction cosines (which the
integrator's right-hand side and every output sample evaluate).

Profiles (τ = t/T):

==================  ==========================  ================================
translation         rotation                    blend f(τ) of the displacement
==================  ==========================  ================================
``constant-velocity`` ``constant-rate``          f = τ
``minimum-jerk``    ``minimum-jerk``            f = 10τ³ - 15τ⁴ + 6τ⁵ (zero rate
                                                and acceleration at both ends)
``none``            ``none``                    f = 0 (port held / attitude held)
``from-contact``    ``from-contact``            minimum-jerk, plus a start-rate
                                                term that decays to rest at T
==================  ==========================  ================================

``from-contact`` starts the maneuver where the contact left it, and ends at
rest relative to M (as ``minimum-jerk``):

- translation: s(t) = s0 + (s(T) - s0) f(τ) + q̇_c T τ(1 - τ)², so ṡ(0+) = q̇_c,
  the contact's ``relative_velocity``;
- rotation: C(t) = R(a, φ f(τ)) R(n, |ν0| T τ(1 - τ)²) C(0), n = ν0/|ν0|, so
  ν(0+) = ν0: for a torque-free contact the relative rate the contact left,
  ω0 - Ω0 (appendix), for the prescribed model ``relative_angular_velocity``.

Bézier profiles (:mod:`docking.phases.bezier`) give s(t) and φ(t) by control points.

Python users may give their own s(t) and C(t) (or q(t) and ν(t)) as functions
of a CasADi time symbol; see :func:`motion`.  The contact phase's prescriptions
are those of the maneuver at t = 0+: ν0 = ν(0+) and q̇_c = ṡ(0+), which equals
q̇'(0+) - ν0 x p (Eqs. 3, 4, 21).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from docking.model import validate as v
from docking.model.rotations import (
    axis_angle,
    axis_angle_matrix,
    from_row_major,
    matrix_to_quaternion,
    quaternion_matrix,
    quaternion_product,
    relative_rotation,
    row_major,
    vee,
)
from docking.phases.bezier import Bezier, bernstein, bezier_degree

TRANSLATIONS: tuple[str, ...] = ("constant-velocity", "minimum-jerk", "none", "from-contact")
ROTATIONS: tuple[str, ...] = ("constant-rate", "minimum-jerk", "none", "from-contact")

#: Profiles that start from the contact's rates (they need start_velocity /
#: start_angular_velocity in :func:`motion`).
FROM_CONTACT = "from-contact"

#: Tolerance for "the path starts at the contact point" and similar identities.
CONSISTENCY_TOL = 1e-9

#: A user profile: a function of the CasADi time symbol (an SX scalar).
TimeFunction = Callable[[ca.SX], object]

#: The numeric parameters of every profile motion, in order: (name, size, unit,
#: description).  One layout for all profiles, so a compiled integrator serves
#: every scenario with the same profiles; :mod:`docking.engine.core` lays its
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
    # the "from-contact" profiles' start rates (zero for the other profiles)
    ("start_velocity", 3, "m/s", "qdot_c = s'(0+), from-contact translation start, main axes"),
    ("start_axis", 3, "1", "unit axis of nu0, start of the from-contact rotation, main axes"),
    ("start_rate", 1, "rad/s", "|nu0|, start rate of the from-contact rotation"),
)


def _slices() -> dict[str, slice | int]:
    out: dict[str, slice | int] = {}
    k = 0
    for name, size, _, _ in PARAMETERS:
        out[name] = k if size == 1 else slice(k, k + size)
        k += size
    return out


_SLICES = _slices()
(_P_RHO, _P_S0, _P_ST, _P_C0, _P_AXIS, _P_ANGLE, _P_T, _P_SDOT0, _P_NU0_AXIS, _P_NU0_RATE) = (
    _SLICES[name] for name, _, _, _ in PARAMETERS
)
N_PARAMS = sum(size for _, size, _, _ in PARAMETERS)


def profile_kind(profile) -> object:
    """The structure key of a profile: its name, ``bezier-<n>`` for a
    :class:`Bezier`, the callable itself for a user function."""
    return profile.kind if isinstance(profile, Bezier) else profile


def parameters(translation, rotation) -> tuple[tuple[str, int, str, str], ...]:
    """The motion parameters of a pair of profiles: :data:`PARAMETERS`, then,
    for Bézier profiles of degree n > 1, their interior control points
    (``translation_points``: P_1 ... P_{n-1}, row-major; ``rotation_points``:
    φ_1 ... φ_{n-1}); the end points are the slots s(0), s(T) and the angle."""
    out = list(PARAMETERS)
    nt, nr = bezier_degree(translation), bezier_degree(rotation)
    if nt is not None and nt > 1:
        out.append(
            (
                "translation_points",
                3 * (nt - 1),
                "m",
                f"interior control points P_1..P_{nt - 1} of the degree-{nt} Bezier "
                "port path s(t), main axes (row-major)",
            )
        )
    if nr is not None and nr > 1:
        out.append(
            (
                "rotation_points",
                nr - 1,
                "rad",
                f"interior control angles phi_1..phi_{nr - 1} of the degree-{nr} Bezier "
                "rotation about the axis",
            )
        )
    return tuple(out)


def n_params(translation, rotation) -> int:
    """Length of the motion parameter vector of a pair of profiles."""
    return sum(size for _, size, _, _ in parameters(translation, rotation))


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


def blend(kind: str, tau):
    """The displacement fraction f(τ) of a profile (works on floats and SX)."""
    if kind in ("constant-velocity", "constant-rate"):
        return tau
    if kind in ("minimum-jerk", FROM_CONTACT):
        return tau**3 * (10 - 15 * tau + 6 * tau**2)
    if kind == "none":
        return 0 * tau
    raise ValueError(f"unknown profile {kind!r}")


def _blend_rates(kind: str, tau) -> tuple:
    """f'(τ) and f''(τ) of :func:`blend` (derivatives in τ), differentiated by hand."""
    if kind in ("constant-velocity", "constant-rate"):
        return 1, 0
    if kind == "minimum-jerk":
        u = 1 - tau
        return 30 * (tau * tau) * (u * u), 60 * tau * u * (1 - 2 * tau)
    if kind == "none":
        return 0, 0
    raise ValueError(f"no closed-form rates for the profile {kind!r}")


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


def _derived_fixed_axis(
    t: ca.SX,
    s: ca.SX,
    C: ca.SX,
    rho: ca.SX,
    axis: ca.SX,
    phi: ca.SX,
    s_rates: tuple | None = None,
    phi_rates: tuple | None = None,
) -> list[ca.SX]:
    """:func:`_derived` of a rotation about a fixed unit axis k, C(t) = R(k, φ(t)) C(0):
    Ċ = φ̇ [k]x C, so ν = φ̇ k and ν̇ = φ̈ k, and with p = C ρ (constant in
    rendezvous axes) q = s - p, q̇' = ṡ - ν x p, q̈' = s̈ - ν̇ x p - ν x (ν x p).
    The same quantities as the chain rule through the nine direction cosines
    gives, at a fraction of its operations: only s(t) and the scalar φ(t) are
    differentiated, by AD, or given by ``s_rates`` = (ṡ, s̈) and ``phi_rates`` =
    (φ̇, φ̈) (the built-in blends, differentiated by hand: AD through τ = t/T
    divides by T at every step)."""
    if s_rates is None:
        sdot = ca.jacobian(s, t)
        s_rates = (sdot, ca.jacobian(sdot, t))
    if phi_rates is None:
        phidot = ca.jacobian(phi, t)
        phi_rates = (phidot, ca.jacobian(phidot, t))
    sdot, sddot = s_rates
    nu = phi_rates[0] * axis
    nudot = phi_rates[1] * axis
    arm = C @ rho
    w = ca.cross(nu, arm)
    q = s - arm
    qdot = sdot - w
    qddot = sddot - ca.cross(nudot, arm) - ca.cross(nu, w)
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
    translation: str | Bezier | TimeFunction = "none",
    rotation: str | Bezier | TimeFunction = "none",
    port_position: ArrayLike | None = None,
    relative_attitude: ArrayLike | None = None,
    start_velocity: ArrayLike | None = None,
    start_angular_velocity: ArrayLike | None = None,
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
        A :class:`Bezier` of (n+1, 3) points is the port path's control
        polygon (from ``main_point`` to ``port_position``).
        A :class:`Bezier` of (n+1,) angles turns m about a fixed axis.
    port_position : s(T) for a profile (default s(0)).  With a user s(t) it may
        be given as a check.
    relative_attitude : C(T) for a profile (default C(0)); with a user C(t),
        optional check.
    start_velocity : ṡ(0+) = q̇_c [m/s, main axes], for the ``from-contact``
        translation (required by it, not used otherwise).
    start_angular_velocity : ν(0+) = ν0 [rad/s, main axes], for the
        ``from-contact`` rotation (required by it, not used otherwise).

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
    extra: list[np.ndarray] = []
    if isinstance(translation, Bezier):
        sT = _bezier_translation(translation, s0, port_position)
        extra.append(translation.points[1:-1].reshape(-1))
    if isinstance(rotation, Bezier):
        axis, angle = _bezier_rotation(rotation, C0, relative_attitude, axis, angle)
        extra.append(rotation.points[1:-1])
    kt, kr = profile_kind(translation), profile_kind(rotation)
    params = np.zeros(n_params(kt, kr))
    params[_P_RHO], params[_P_S0], params[_P_ST] = rho, s0, sT
    params[_P_C0] = C0.reshape(9)
    params[_P_AXIS], params[_P_ANGLE], params[_P_T] = axis, angle, T
    params[_P_NU0_AXIS] = (0.0, 0.0, 1.0)
    for kind, value, key, name in (
        (translation, start_velocity, "contact.relative_velocity", "translation"),
        (rotation, start_angular_velocity, "contact.relative_angular_velocity", "rotation"),
    ):
        if not (isinstance(kind, str) and kind == FROM_CONTACT):
            continue
        if value is None:
            raise v.InputError(key, f"required by maneuver.{name} = 'from-contact'")
        w = v.vector(value, key)
        if w.ndim != 1:
            raise v.InputError(key, "a maneuver takes one case, not a batch")
        if name == "translation":
            params[_P_SDOT0] = w
        elif np.linalg.norm(w) > 0:
            params[_P_NU0_AXIS] = w / np.linalg.norm(w)
            params[_P_NU0_RATE] = np.linalg.norm(w)
    params[N_PARAMS:] = np.concatenate(extra) if extra else np.zeros(0)

    key = None
    if isinstance(kt, str) and isinstance(kr, str):
        key = ("profiles", kt, kr)
        fn = profile_function(kt, kr)
    else:
        fn = _motion_function(kt, kr)
    m = Motion(fn, None, params, np.zeros(0), T, key)

    # User functions: the path must start at the contact point and end where
    # the latch says (when it says).
    if not isinstance(kt, str) or not isinstance(kr, str):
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
    p = ca.SX.sym("p", n_params(translation, rotation))
    tau = t / p[_P_T]
    rate = 1 / p[_P_T]  # dτ/dt
    # Start-rate term of "from-contact": h(0) = h(T) = h'(T) = 0, h'(0) = 1.
    h = t * (1 - tau) ** 2
    s_rates = phi_rates = None  # (first, second) time derivatives, when closed-form
    extra = {}
    k = N_PARAMS
    for name, size, _, _ in parameters(translation, rotation)[len(PARAMETERS) :]:
        extra[name] = p[k : k + size]
        k += size
    nt, nr = bezier_degree(translation), bezier_degree(rotation)
    if nt is not None:
        inner = ca.reshape(extra.get("translation_points", ca.SX(0, 1)), 3, nt - 1)
        pts = [p[_P_S0]] + [inner[:, j] for j in range(nt - 1)] + [p[_P_ST]]
        s = sum(b * P for b, P in zip(bernstein(nt, tau), pts, strict=True))
    elif isinstance(translation, str):
        s = p[_P_S0] + (p[_P_ST] - p[_P_S0]) * blend(translation, tau)
        if translation == FROM_CONTACT:
            s = s + p[_P_SDOT0] * h
        else:
            d1, d2 = _blend_rates(translation, tau)
            span = p[_P_ST] - p[_P_S0]
            s_rates = (span * (d1 * rate), span * (d2 * (rate * rate)))
    else:
        s = _sx_vector(
            _call_user(translation, t, "maneuver.translation"), "maneuver.translation", t
        )
    phi = None  # the angle about the fixed axis, when the rotation is one
    if nr is not None:
        inner = extra.get("rotation_points", ca.SX(0, 1))
        phis = [0] + [inner[j] for j in range(nr - 1)] + [p[_P_ANGLE]]
        phi = sum(b * f for b, f in zip(bernstein(nr, tau), phis, strict=True))
        C = axis_angle_matrix(p[_P_AXIS], phi) @ from_row_major(p[_P_C0])
    elif isinstance(rotation, str):
        angle = p[_P_ANGLE] * blend(rotation, tau)
        R1 = axis_angle_matrix(p[_P_AXIS], angle)
        if rotation == FROM_CONTACT:
            R2 = axis_angle_matrix(p[_P_NU0_AXIS], p[_P_NU0_RATE] * h)
            C = R1 @ R2 @ from_row_major(p[_P_C0])
        else:
            C = R1 @ from_row_major(p[_P_C0])
            phi = angle
            d1, d2 = _blend_rates(rotation, tau)
            phi_rates = (p[_P_ANGLE] * (d1 * rate), p[_P_ANGLE] * (d2 * (rate * rate)))
    else:
        C = _sx_matrix(_call_user(rotation, t, "maneuver.rotation"), "maneuver.rotation", t)
    if phi is None:
        outs = _derived(t, s, C, p[_P_RHO])
    else:
        outs = _derived_fixed_axis(t, s, C, p[_P_RHO], p[_P_AXIS], phi, s_rates, phi_rates)
    c = ca.SX.sym("c", 0)
    return ca.Function("motion", [t, p, c], outs, ["t", "p", "c"], [o[0] for o in OUTPUTS])


def _bezier_translation(b: Bezier, s0: np.ndarray, port_position) -> np.ndarray:
    """Check a Bézier port path against the contact and latch; its end s(T)."""
    name = "maneuver.translation.points"
    if b.points.ndim != 2:
        raise v.InputError(name, f"a translation takes (n+1, 3) points, got shape {b.points.shape}")
    if b.axis is not None:
        raise v.InputError("maneuver.translation.axis", "only a rotation has an axis")
    if not _close(b.points[0], s0):
        raise v.InputError(
            name,
            f"the first point {b.points[0].tolist()} must be the contact point "
            f"contact.main_point = {s0.tolist()}",
        )
    end = b.points[-1].copy()
    if port_position is not None and not _close(end, np.asarray(port_position, dtype=float)):
        raise v.InputError(
            "latch.port_position",
            f"differs from the last Bezier point of the port path {end.tolist()}",
        )
    return end


def _bezier_rotation(b: Bezier, C0, relative_attitude, axis0, angle0):
    """Check a Bézier rotation against the contact and latch; its (axis, end angle)."""
    name = "maneuver.rotation.points"
    phi = b.points
    if phi.ndim != 1:
        raise v.InputError(name, f"a rotation takes n+1 angles [rad], got shape {phi.shape}")
    if abs(phi[0]) > CONSISTENCY_TOL:
        raise v.InputError(
            name, f"the first angle must be 0 (C(0) is the contact attitude), got {phi[0]!r}"
        )
    if b.axis is None:
        if relative_attitude is None and np.any(phi != 0):
            raise v.InputError(
                "maneuver.rotation.axis", "required unless latch.relative_attitude gives the axis"
            )
        axis = axis0
        if abs(phi[-1] - angle0) > CONSISTENCY_TOL * max(1.0, abs(angle0)):
            raise v.InputError(
                name,
                f"the last angle {phi[-1]!r} must be the angle of C(T) C(0)^T, {angle0!r} rad "
                "(or give the axis)",
            )
    else:
        axis = b.axis.copy()
        if relative_attitude is not None:
            CT = np.asarray(relative_attitude, dtype=float)
            end = axis_angle_matrix(axis, float(phi[-1])) @ C0
            if not _close(end, CT):
                raise v.InputError(
                    "latch.relative_attitude",
                    f"differs from the end of the Bezier rotation, R(axis, {phi[-1]!r}) C(0) = "
                    f"{end.tolist()}",
                )
    return axis, float(phi[-1])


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
