"""Symbolic body descriptions.

A body description is all that the derivations know about a vehicle: a mass,
an inertia tensor about its own mass centre in its own axes, and an optional
structure that restricts which components may be non-zero.  Every equation in
``derive`` is assembled from these objects; no final formula is typed in.

Sign convention (docs/notation.md): the inertia tensor is the ordinary
positive-definite one, off-diagonal entries equal to minus the products of
inertia, so that the angular momentum is ``H = E_j I_jk Omega_k`` (Eqs. 5-8).

Structures
----------
``general``
    Full symmetric tensor, six independent entries; vectors have three
    components; the attitude C is nine independent direction cosines.
``diagonal``
    Principal axes: only I_11, I_22, I_33; vectors and C stay general.
``planar``
    Motion in the X1-X2 plane (the paper's examples): translations have
    components (x1, x2, 0), rotations (0, 0, x3), the inertia tensor has the
    in-plane block and a scalar I_33, and C is a rotation about X3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import sympy as sp

Structure = Literal["general", "diagonal", "planar"]
STRUCTURES: tuple[str, ...] = ("general", "diagonal", "planar")


def _check_structure(structure: str) -> None:
    if structure not in STRUCTURES:
        raise ValueError(f"structure must be one of {STRUCTURES}, got {structure!r}")


def scalar(name: str, positive: bool = False) -> sp.Symbol:
    """A real scalar symbol (``positive`` for masses and lengths)."""
    return sp.Symbol(name, positive=True) if positive else sp.Symbol(name, real=True)


def translation(name: str, structure: Structure = "general") -> sp.Matrix:
    """A position or velocity vector ``[name_1, name_2, name_3]`` in main axes."""
    _check_structure(structure)
    comps = [scalar(f"{name}_{k}") for k in (1, 2, 3)]
    if structure == "planar":
        comps[2] = sp.Integer(0)
    return sp.Matrix(comps)


def rotation(name: str, structure: Structure = "general") -> sp.Matrix:
    """An angular velocity or angular momentum vector in main axes."""
    _check_structure(structure)
    comps = [scalar(f"{name}_{k}") for k in (1, 2, 3)]
    if structure == "planar":
        comps[0] = comps[1] = sp.Integer(0)
    return sp.Matrix(comps)


def direction_cosines(name: str, structure: Structure = "general") -> sp.Matrix:
    """The DCM C (rendezvous axes -> main axes).

    General: nine symbols ``C_jk``; planar: a rotation by angle ``name`` about X3.
    Orthonormality of the nine symbols is not imposed symbolically; the runtime
    checks it on every input.
    """
    _check_structure(structure)
    if structure == "planar":
        d = scalar(name)
        return sp.Matrix([[sp.cos(d), -sp.sin(d), 0], [sp.sin(d), sp.cos(d), 0], [0, 0, 1]])
    return sp.Matrix(3, 3, lambda j, k: scalar(f"{name}_{j + 1}{k + 1}"))


def inertia_tensor(name: str, structure: Structure = "general") -> sp.Matrix:
    """Symmetric inertia tensor ``name_jk`` with ``name_jk == name_kj``."""
    _check_structure(structure)

    def entry(j: int, k: int) -> sp.Expr:
        a, b = sorted((j, k))
        if structure == "diagonal" and a != b:
            return sp.Integer(0)
        if structure == "planar" and a != b and 2 in (a, b):
            return sp.Integer(0)
        return scalar(f"{name}_{a + 1}{b + 1}")

    return sp.Matrix(3, 3, entry)


def cross(a: sp.Matrix, b: sp.Matrix) -> sp.Matrix:
    return a.cross(b)


def skew(a: sp.Matrix) -> sp.Matrix:
    """``skew(a) @ b == a x b``."""
    return sp.Matrix([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


@dataclass(frozen=True)
class RigidBody:
    """A symbolic rigid body: mass and inertia about its own mass centre.

    ``label`` is the paper's name of the vehicle ("M" for the main vehicle,
    "m" for the rendezvous vehicle).
    """

    label: str
    mass: sp.Symbol
    inertia: sp.Matrix
    structure: Structure = "general"

    @classmethod
    def symbolic(
        cls, label: str, mass: str, inertia: str, structure: Structure = "general"
    ) -> RigidBody:
        return cls(
            label, scalar(mass, positive=True), inertia_tensor(inertia, structure), structure
        )

    def inertia_in_main_axes(self, attitude: sp.Matrix | None = None) -> sp.Matrix:
        """``C i C^T``: the tensor in main-axes components (docs/notation.md)."""
        if attitude is None:
            return self.inertia
        return attitude * self.inertia * attitude.T

    def angular_momentum(self, omega: sp.Matrix, attitude: sp.Matrix | None = None) -> sp.Matrix:
        """Angular momentum about the own mass centre, Eqs. (5)-(8) and (18).

        ``omega`` is in main axes; with the attitude C of the body's axes,
        ``e_j i_jk (omega . e_k)`` has main-axes components ``C i C^T omega``.
        """
        return self.inertia_in_main_axes(attitude) * omega

    def kinetic_energy(
        self, velocity: sp.Matrix, omega: sp.Matrix, attitude: sp.Matrix | None = None
    ) -> sp.Expr:
        """``1/2 m |v|^2 + 1/2 omega . (C i C^T) omega``."""
        rot = (omega.T * self.angular_momentum(omega, attitude))[0, 0]
        return sp.Rational(1, 2) * (self.mass * velocity.dot(velocity) + rot)


_INERTIA_PORT = {"M": ("I", "main axes"), "m": ("i", "rendezvous axes")}


def mass_ports(body: RigidBody):
    """The emitted inputs of a vehicle's mass properties: its mass and its
    inertia tensor (named as in docs/notation.md: M, I for the main vehicle; m, i
    for the rendezvous vehicle)."""
    from derive.closed_form import Port  # closed_form does not depend on bodies

    inertia, axes = _INERTIA_PORT[body.label]
    return [
        Port(body.label, sp.Matrix([body.mass]), f"mass of {body.label} [kg]", body.label),
        Port(
            inertia,
            body.inertia,
            f"inertia tensor of {body.label} about its mass centre, {axes} [kg m^2]",
            rf"\mathbf{{{inertia}}}",
        ),
    ]
