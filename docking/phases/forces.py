"""Control forces during the maneuver, on M or on m (Eqs. 11, 13, 44).

Each :class:`ControlForce` acts on one body (``body``: ``"main"``, M, the
default, or ``"rendezvous"``, m) at a lever arm L from that body's mass
centre, along a direction d fixed in it, with the proportional-derivative
magnitude of the paper's Eq. (44) generalised to 3-D:

    F = -(k_attitude θ·a + k_rate Ω·a) d        (on M, main axes)
    f = -(k_attitude θ_m·a + k_rate ω·a) d      (on m, rendezvous axes)

where θ is M's rotation vector since contact (the axis-angle vector of the
attitude quaternion, :func:`docking.model.rotations.rotation_vector`), Ω M's
angular velocity, θ_m and ω the same for m (rotation since contact, the
rotation vector of A_m(0)ᵀ A_m(t), and angular velocity, rendezvous axes),
and a a feedback axis fixed in the body.  ``direction`` and ``axis`` are
normalised.  L, d and a are in the axes of the force's body; the resultants
(:func:`wrenches`) are in main axes at t, M's about M's mass centre and m's
about m's (the paper's generalisation: Eqs. 11-17 take both, see
``derive.maneuver``).

The body is structural, not a parameter: every force has the same
:data:`PARAMETERS` in the parameter vector, in the order given, and the tuple
of bodies (:func:`bodies`) fixes the graph (``engine.Structure.force_bodies``).

A Python callable ``law(t, state) -> [(lever_arm, force), ...]`` may be given
instead (:data:`ForceLaw`); ``state`` is a :class:`ManeuverState`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from docking.io import schema
from docking.model import validate as v
from docking.model.rotations import from_row_major, quaternion_product, rotation_vector

#: The parameters of one force in the integrator's parameter vector, in order:
#: (name, size, unit, description).  :meth:`ControlForce.params` and
#: :func:`expressions` follow it; :mod:`docking.engine.core` lays out p from it.
PARAMETERS: tuple[tuple[str, int, str, str], ...] = (
    ("lever_arm", 3, "m", "L, point of application from its body's mass centre, its body's axes"),
    ("direction", 3, "1", "d, unit line of action fixed in its body"),
    ("axis", 3, "1", "a, unit feedback axis fixed in its body"),
    ("k_attitude", 1, "N/rad", "attitude gain"),
    ("k_rate", 1, "N s/rad", "rate gain"),
)
#: Parameters per force in the integrator's parameter vector.
N_FORCE_PARAMS = sum(size for _, size, _, _ in PARAMETERS)
#: The bodies a force may act on: M (main axes) and m (rendezvous axes).
BODIES: tuple[str, ...] = schema.FORCE_BODIES


class ManeuverState(NamedTuple):
    """What a force law sees: M's state at time t."""

    quat: np.ndarray  #: attitude, scalar-first, main axes at t -> main axes at contact
    Omega: np.ndarray  #: angular velocity of M, main axes at t [rad/s]
    VC: np.ndarray  #: CMC velocity, main axes at contact (inertial) [m/s]
    rotation_vector: np.ndarray  #: θ, M's rotation since contact [rad]


#: ``law(t, state)`` returns the forces on M as (lever arm, force) pairs, main axes at t
#: (a force law acts on M only; forces on m are :class:`ControlForce` lists).
ForceLaw = Callable[[float, ManeuverState], Sequence[tuple[ArrayLike, ArrayLike]]]


@dataclass(frozen=True, eq=False)
class ControlForce:
    """A proportional control force on M or on m, Eq. (44) in 3-D.

    Parameters
    ----------
    lever_arm : L, point of application from its body's mass centre, in its
        body's axes (main axes for M, rendezvous axes for m) [m].
    direction : d, line of action fixed in its body (normalised).
    axis : a, feedback axis fixed in its body (normalised).
    k_attitude : attitude gain [N/rad].
    k_rate : rate gain [N s/rad].
    name : prefix of error messages (the scenario key).
    body : ``"main"`` (M, the default) or ``"rendezvous"`` (m).
    """

    lever_arm: ArrayLike
    direction: ArrayLike
    axis: ArrayLike
    k_attitude: float = 0.0
    k_rate: float = 0.0
    name: str = "force"
    body: str = "main"

    def __post_init__(self) -> None:
        n = self.name
        if not (isinstance(self.body, str) and self.body in BODIES):
            raise v.InputError(
                f"{n}.body", f"must be one of {', '.join(map(repr, BODIES))}, got {self.body!r}"
            )
        set_ = object.__setattr__
        set_(
            self, "lever_arm", _single(v.vector(self.lever_arm, f"{n}.lever_arm"), f"{n}.lever_arm")
        )
        set_(self, "direction", _unit(self.direction, f"{n}.direction"))
        set_(self, "axis", _unit(self.axis, f"{n}.axis"))
        set_(
            self,
            "k_attitude",
            float(_single(v.scalar(self.k_attitude, f"{n}.k_attitude"), f"{n}.k_attitude")),
        )
        set_(self, "k_rate", float(_single(v.scalar(self.k_rate, f"{n}.k_rate"), f"{n}.k_rate")))

    def params(self) -> np.ndarray:
        return np.concatenate(
            [self.lever_arm, self.direction, self.axis, [self.k_attitude, self.k_rate]]
        )


def _single(a: np.ndarray, field: str) -> np.ndarray:
    if a.ndim not in (0, 1):
        raise v.InputError(field, "a maneuver takes one case, not a batch")
    return a


def _unit(value, field: str) -> np.ndarray:
    a = _single(v.vector(value, field), field)
    n = float(np.linalg.norm(a))
    if not n > 0:
        raise v.InputError(field, "must be a non-zero vector")
    return a / n


def params(forces: Sequence[ControlForce]) -> np.ndarray:
    """Numeric parameter vector of a list of forces."""
    if not forces:
        return np.zeros(0)
    return np.concatenate([f.params() for f in forces])


@functools.cache
def resultant_function(count: int) -> ca.Function:
    """(L, F_k) of ``count`` forces (each 3 x count, one column per force) ->
    resultant F = Σ F_k and moment N = Σ L_k x F_k about M's mass centre
    (Eqs. 11, 13): the one place the moment of the control forces is formed."""
    L, F = ca.SX.sym("L", 3, count), ca.SX.sym("F", 3, count)
    Fs, Ns = ca.SX.zeros(3), ca.SX.zeros(3)
    for k in range(count):
        Fs += F[:, k]
        Ns += ca.cross(L[:, k], F[:, k])
    return ca.Function("force_resultant", [L, F], [Fs, Ns], ["L", "F_k"], ["F", "N"])


def resultant(levers: np.ndarray, forces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Numeric :func:`resultant_function`: levers and forces (K, 3) -> F, N."""
    levers, forces = np.asarray(levers, dtype=float), np.asarray(forces, dtype=float)
    F, N = resultant_function(len(forces))(levers.T, forces.T)
    return np.asarray(F, dtype=float).ravel(), np.asarray(N, dtype=float).ravel()


def bodies(forces: Sequence[ControlForce]) -> tuple[str, ...]:
    """The body of each force, in order: the structural part of a force list."""
    return tuple(f.body for f in forces)


def relative_quaternion(q0, q):
    """conj(q0) ⊗ q (scalar first, SX): with q0, q a body's attitude at
    contact and at t (body axes -> N), its rotation since contact, body axes
    at t -> body axes at contact (θ_m = rotation_vector of it)."""
    conj = ca.vertcat(q0[0], -q0[1], -q0[2], -q0[3])
    return quaternion_product(conj, q)


class Wrenches(NamedTuple):
    """The control forces of :func:`wrenches`, everything in main axes at t."""

    each: list  #: every force (SX 3x1), in the given order
    levers: list  #: its lever arm from its own body's mass centre (L on M, C L on m)
    F: ca.SX  #: resultant of the forces on M
    N: ca.SX  #: their moment about M's mass centre, Σ L_k x F_k (Eqs. 11, 13)
    f: ca.SX  #: resultant of the forces on m
    n: ca.SX  #: their moment about m's mass centre, Σ (C L_k) x (C f_k)


def _magnitude(p, b: int, theta, rate):
    d, a = p[b + 3 : b + 6], p[b + 6 : b + 9]
    return -(p[b + 9] * ca.dot(theta, a) + p[b + 10] * ca.dot(rate, a)) * d


def wrenches(quat, Omega, quat_m, omega, C, p, bodies: Sequence[str]) -> Wrenches:
    """The forces of ``bodies`` (one body name per force, :func:`bodies`) with
    the parameters ``p`` (:data:`PARAMETERS` per force, in order), Eq. (44)
    on each body (SX).

    ``quat``, ``Omega``: M's attitude (main axes at t -> at contact) and
    angular velocity (main axes); ``quat_m``: m's rotation since contact,
    rendezvous axes at t -> at contact (:func:`relative_quaternion`, of a
    continuous q_m(t); θ_m is its rotation vector, 2 atan2(|v|, w) v/|v|, the
    angle in [0, 2π) as for M's θ), and
    ``omega``: m's angular velocity (rendezvous axes); ``C``: rendezvous ->
    main axes at t (3x3).  m's state is used only by forces on m (give
    anything of the right shape when there are none).
    """
    bodies = tuple(bodies)
    for body in bodies:
        if body not in BODIES:
            raise ValueError(f"unknown force body {body!r}")
    each, levers = [], []
    on_main = [k for k, body in enumerate(bodies) if body == "main"]
    on_rdv = [k for k, body in enumerate(bodies) if body == "rendezvous"]
    theta = rotation_vector(quat) if on_main else None
    # θ_m follows the sign of quat_m, as M's θ follows its integrated quaternion:
    # the angle runs on continuously past π (a jump there would stall the integrator)
    theta_m = rotation_vector(quat_m) if on_rdv else None
    for k, body in enumerate(bodies):
        b = k * N_FORCE_PARAMS
        L = p[b : b + 3]
        if body == "main":
            each.append(_magnitude(p, b, theta, Omega))
            levers.append(L)
        else:
            # fixed in m: magnitude from m's own state, then into main axes
            each.append(C @ _magnitude(p, b, theta_m, omega))
            levers.append(C @ L)

    def resultant_of(ks: list[int]):
        if not ks:
            return ca.SX.zeros(3), ca.SX.zeros(3)
        fn = resultant_function(len(ks))
        return fn(ca.horzcat(*[levers[k] for k in ks]), ca.horzcat(*[each[k] for k in ks]))

    F, N = resultant_of(on_main)
    f, n = resultant_of(on_rdv)
    return Wrenches(each, levers, F, N, f, n)


def _dcm_quaternion(R):
    """The unit quaternion (scalar first, w >= 0) of a rotation matrix (SX),
    Shepperd's choice of the largest of 1 + tr R and the diagonal: every
    branch divides by a component >= 1/2, so it is accurate at any angle."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    cands = []
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        x = 0.5 * ca.sqrt(ca.fmax(1 + 2 * R[i, i] - tr, 0.25))
        q = [None] * 4
        q[0] = (R[k, j] - R[j, k]) / (4 * x)
        q[1 + i] = x
        q[1 + j] = (R[j, i] + R[i, j]) / (4 * x)
        q[1 + k] = (R[k, i] + R[i, k]) / (4 * x)
        cands.append(ca.vertcat(*q))
    w = 0.5 * ca.sqrt(ca.fmax(1 + tr, 0.25))
    q = ca.vertcat(w, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]) / ca.vertcat(
        1, 4 * w, 4 * w, 4 * w
    )
    diag = [R[0, 0], R[1, 1], R[2, 2]]
    for i in (2, 1, 0):  # the largest of tr, R_ii decides (ties: the trace)
        best = ca.logic_and(diag[i] > tr, diag[i] >= ca.fmax(diag[(i + 1) % 3], diag[(i + 2) % 3]))
        q = ca.if_else(best, cands[i], q)
    return ca.if_else(q[0] < 0, -q, q)


def rendezvous_state(quat, Omega, C, nu, C0):
    """m's state from M's and the prescribed relative attitude (SX): its
    rotation since contact as a quaternion, rendezvous axes at t -> at contact,
    and its angular velocity ω = Cᵀ(Ω + ν), rendezvous axes.

    A_m = A_M C = A_M Δ C(0) with Δ = C C(0)ᵀ, so A_m(0)ᵀ A_m = C(0)ᵀ (A_M Δ)
    C(0): the quaternion of A_M Δ, q_M ⊗ q_Δ, with its vector part turned by
    C(0)ᵀ (a similarity keeps the angle).  q_Δ is the identity at t = 0 and
    taken with w >= 0 (Δ's angle in [0, π]); q_M is the integrated attitude,
    continuous: past π of M's turn the angle of θ_m runs on (w < 0), as θ's.
    """
    X = quaternion_product(quat, _dcm_quaternion(C @ C0.T))
    return ca.vertcat(X[0], C0.T @ X[1:4]), C.T @ (Omega + nu)


def prescribed_wrenches(quat, Omega, motion: dict, C0, p, bodies: Sequence[str]):
    """:func:`wrenches` with m's state from M's and the prescribed motion
    (``motion``: the outputs of a :class:`~docking.phases.profiles.Motion` at t;
    ``C0``: C(0), row-major), and the point of application of each force from
    M's mass centre, main axes at t (L on M, q + C L on m)."""
    bodies = tuple(bodies)
    C = from_row_major(motion["C"])
    quat_m, omega = (
        rendezvous_state(quat, Omega, C, motion["nu"], from_row_major(C0))
        if "rendezvous" in bodies
        else (None, None)
    )
    w = wrenches(quat, Omega, quat_m, omega, C, p, bodies)
    points = [
        lever if body == "main" else motion["q"] + lever
        for lever, body in zip(w.levers, bodies, strict=True)
    ]
    return w, points


def expressions(quat, Omega, p, count: int) -> tuple[list[ca.SX], ca.SX, ca.SX]:
    """Per-force vectors, resultant F and moment N = Σ L_k x F_k (SX), from the
    parameter vector ``p`` of ``count`` forces, all on M (:func:`wrenches`)."""
    w = wrenches(quat, Omega, None, None, None, p, ("main",) * count)
    return w.each, w.F, w.N


def evaluate_law(law: ForceLaw, t: float, state: ManeuverState, field: str = "forces"):
    """Call a user force law; returns (levers (K, 3), forces (K, 3))."""
    try:
        pairs = list(law(t, state))
    except Exception as exc:  # noqa: BLE001 -- report the user's failure with the field
        raise v.InputError(field, f"the force law raised {type(exc).__name__}: {exc}") from exc
    levers = np.zeros((len(pairs), 3))
    forces = np.zeros((len(pairs), 3))
    for k, pair in enumerate(pairs):
        try:
            L, F = pair
        except (TypeError, ValueError) as exc:
            raise v.InputError(field, f"item {k} must be a (lever_arm, force) pair") from exc
        levers[k] = _single(v.vector(L, f"{field}[{k}].lever_arm"), f"{field}[{k}].lever_arm")
        forces[k] = _single(v.vector(F, f"{field}[{k}].force"), f"{field}[{k}].force")
    return levers, forces
