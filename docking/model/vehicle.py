"""Vehicles and inertia helpers."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from docking.model import validate as v


@dataclass(frozen=True, eq=False)
class Vehicle:
    """A rigid vehicle just before contact.

    Parameters
    ----------
    mass : kg, positive.  Shape () or (N,).
    inertia : kg m^2, 3x3 tensor about the vehicle's mass centre in its own
        axes, with off-diagonal entries equal to **minus** the products of
        inertia (the paper's convention, docs/notation.md): the ordinary
        positive-definite tensor.  Use :func:`inertia_tensor` to build one from
        moments and products.  Shape (3, 3) or (N, 3, 3).
    velocity : m/s, mass-centre velocity in main axes at contact (U0 or u0).
    angular_velocity : rad/s, in main axes at contact (Lambda0 or lambda0).
    attitude : DCM C from this vehicle's axes to main axes (default identity).
        Must be identity for the main vehicle, whose axes define the frame.
    name : used in error messages ("main", "rendezvous").
    """

    mass: ArrayLike
    inertia: ArrayLike
    velocity: ArrayLike = (0.0, 0.0, 0.0)
    angular_velocity: ArrayLike = (0.0, 0.0, 0.0)
    attitude: ArrayLike | None = None
    name: str = field(default="vehicle")

    def __post_init__(self) -> None:
        n = self.name
        set_ = object.__setattr__
        fields = (self.mass, self.inertia, self.velocity, self.angular_velocity, self.attitude)
        if v.vehicle_accepts(*fields):  # a long valid batch: one compiled pass
            if self.attitude is None:
                set_(self, "attitude", np.eye(3))
            return
        set_(self, "mass", v.indexed(v.scalar, self.mass, f"{n}.mass", 0, positive=True))
        set_(self, "inertia", v.indexed(v.inertia, self.inertia, f"{n}.inertia", 2))
        set_(self, "velocity", v.indexed(v.vector, self.velocity, f"{n}.velocity", 1))
        set_(
            self,
            "angular_velocity",
            v.indexed(v.vector, self.angular_velocity, f"{n}.angular_velocity", 1),
        )
        att = np.eye(3) if self.attitude is None else self.attitude
        set_(self, "attitude", v.indexed(v.rotation, att, f"{n}.attitude", 2))
        v.batch_size(self.batch_fields())

    def batch_fields(self) -> list[tuple[str, np.ndarray, int]]:
        """(field, array, per-case ndim) of every input (for batch-size checks)."""
        n = self.name
        return [
            (f"{n}.mass", self.mass, 0),
            (f"{n}.inertia", self.inertia, 2),
            (f"{n}.velocity", self.velocity, 1),
            (f"{n}.angular_velocity", self.angular_velocity, 1),
            (f"{n}.attitude", self.attitude, 2),
        ]

    def renamed(self, name: str) -> Vehicle:
        return Vehicle(
            self.mass, self.inertia, self.velocity, self.angular_velocity, self.attitude, name
        )


Convention = Literal["integral", "tensor"]


def inertia_tensor(
    moments: ArrayLike, products: ArrayLike = (0.0, 0.0, 0.0), *, convention: Convention
) -> np.ndarray:
    """Build the inertia tensor from moments and products of inertia.

    ``moments`` = (I11, I22, I33) and ``products`` = (P12, P13, P23), in kg m^2.
    ``convention`` says what the products are, and must be given:

    - ``"integral"``: P12 = +∫ X1 X2 dM (the conventional product of inertia).
      The tensor's off-diagonal entries are then -P12, ... (the paper's
      footnote to Eqs. 5-8).
    - ``"tensor"``: the products already are the tensor's off-diagonal entries
      (the paper's I12 = -∫ X1 X2 dM).

    The result is validated (symmetric, positive-definite, triangle inequality).
    """
    v.choice(convention, "convention", ("integral", "tensor"))
    d = v.vector(moments, "moments")
    p = v.vector(products, "products")
    s = -1.0 if convention == "integral" else 1.0
    p = s * p + 0.0  # + 0.0 turns -0.0 into 0.0
    t = np.zeros(np.broadcast_shapes(d.shape, p.shape)[:-1] + (3, 3))
    t[..., 0, 0], t[..., 1, 1], t[..., 2, 2] = d[..., 0], d[..., 1], d[..., 2]
    t[..., 0, 1] = t[..., 1, 0] = p[..., 0]
    t[..., 0, 2] = t[..., 2, 0] = p[..., 1]
    t[..., 1, 2] = t[..., 2, 1] = p[..., 2]
    # Name the argument at fault: the moments alone, or the products with them.
    v.inertia(np.einsum("...j,jk->...jk", d, np.eye(3)), "moments")
    return v.inertia(t, "products")
