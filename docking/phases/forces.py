"""Control forces on the main vehicle during the maneuver (Eqs. 11, 13, 44).

Each :class:`ControlForce` acts on M at a lever arm L from M's mass centre,
along a direction d fixed in M, with the proportional-derivative magnitude of
the paper's Eq. (44) generalised to 3-D:

    F = -(k_attitude θ·a + k_rate Ω·a) d

where θ is M's rotation vector since contact (the axis-angle vector of the
attitude quaternion, :func:`docking.model.rotations.rotation_vector`), Ω M's
angular velocity and a a feedback axis fixed in M.
``direction`` and ``axis`` are normalised.  Everything is in main axes at t.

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

from docking.model import validate as v
from docking.model.rotations import rotation_vector

#: The parameters of one force in the integrator's parameter vector, in order:
#: (name, size, unit, description).  :meth:`ControlForce.params` and
#: :func:`expressions` follow it; :mod:`docking.engine.core` lays out p from it.
PARAMETERS: tuple[tuple[str, int, str, str], ...] = (
    ("lever_arm", 3, "m", "L, point of application from M's mass centre, main axes"),
    ("direction", 3, "1", "d, unit line of action fixed in M"),
    ("axis", 3, "1", "a, unit feedback axis fixed in M"),
    ("k_attitude", 1, "N/rad", "attitude gain"),
    ("k_rate", 1, "N s/rad", "rate gain"),
)
#: Parameters per force in the integrator's parameter vector.
N_FORCE_PARAMS = sum(size for _, size, _, _ in PARAMETERS)


class ManeuverState(NamedTuple):
    """What a force law sees: M's state at time t."""

    quat: np.ndarray  #: attitude, scalar-first, main axes at t -> main axes at contact
    Omega: np.ndarray  #: angular velocity of M, main axes at t [rad/s]
    VC: np.ndarray  #: CMC velocity, main axes at contact (inertial) [m/s]
    rotation_vector: np.ndarray  #: θ, M's rotation since contact [rad]


#: ``law(t, state)`` returns the forces on M as (lever arm, force) pairs, main axes at t.
ForceLaw = Callable[[float, ManeuverState], Sequence[tuple[ArrayLike, ArrayLike]]]


@dataclass(frozen=True, eq=False)
class ControlForce:
    """A proportional control force on M, Eq. (44) in 3-D.

    Parameters
    ----------
    lever_arm : L, point of application from M's mass centre, main axes [m].
    direction : d, line of action fixed in M (normalised).
    axis : a, feedback axis fixed in M (normalised).
    k_attitude : attitude gain [N/rad].
    k_rate : rate gain [N s/rad].
    name : prefix of error messages (the scenario key).
    """

    lever_arm: ArrayLike
    direction: ArrayLike
    axis: ArrayLike
    k_attitude: float = 0.0
    k_rate: float = 0.0
    name: str = "force"

    def __post_init__(self) -> None:
        n = self.name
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


def expressions(quat, Omega, p, count: int) -> tuple[list[ca.SX], ca.SX, ca.SX]:
    """Per-force vectors, resultant F and moment N = Σ L_k x F_k (SX), from the
    parameter vector ``p`` of ``count`` forces."""
    theta = rotation_vector(quat)
    each: list[ca.SX] = []
    levers: list[ca.SX] = []
    for k in range(count):
        b = k * N_FORCE_PARAMS
        L, d, a = p[b : b + 3], p[b + 3 : b + 6], p[b + 6 : b + 9]
        k_att, k_rate = p[b + 9], p[b + 10]
        each.append(-(k_att * ca.dot(theta, a) + k_rate * ca.dot(Omega, a)) * d)
        levers.append(L)
    if not count:
        return each, ca.SX.zeros(3), ca.SX.zeros(3)
    F, N = resultant_function(count)(ca.horzcat(*levers), ca.horzcat(*each))
    return each, F, N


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
