"""Bézier (Bernstein) profiles of the maneuver (Eqs. 16-22 prescribed by control points).

A Bézier profile of degree n (:class:`Bezier`, scenario syntax
``translation = { kind = "bezier", points = [[x, y, z], ...] }`` and
``rotation = { kind = "bezier", points = [phi0, ..., phin], axis = [..] }``):
the port path is s(t) = Σ_k B_k^n(τ) P_k with B_k^n(τ) = C(n, k) τ^k (1-τ)^(n-k)
and control points P_k in main axes (P_0 = s(0), P_n = s(T)); the attitude is
C(t) = R(a, φ(τ)) C(0), φ(τ) = Σ_k B_k^n(τ) φ_k, a rotation by the Bézier
angle φ about a fixed axis a (φ_0 = 0).  Only the interior points travel in the
parameter vector (:func:`docking.phases.profiles.parameters`): the end points
are s(0), s(T) and the angle of C(T) C(0)^T, so a Bézier motion meets the
contact and latch by construction.  Degree 5 with blend points
(0, 0, 0, 1, 1, 1) is minimum jerk, degree 1 is constant velocity
(:func:`bezier_blend_points`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from docking.model import validate as v

#: Scenario ``kind`` of a Bézier profile table; its structure key is ``bezier-<degree>``.
BEZIER = "bezier"
#: Highest Bézier degree accepted (the Bernstein basis is evaluated directly).
MAX_BEZIER_DEGREE = 20


@dataclass(frozen=True, eq=False)
class Bezier:
    """A Bézier (Bernstein polynomial) profile of degree n = ``len(points) - 1``.

    As a translation: ``points`` (n+1, 3) are the control points P_k of the
    port path s(t) = Σ B_k^n(t/T) P_k [m], main axes; P_0 must be the contact
    point (``contact.main_point``) and P_n the port position at latch.

    As a rotation: ``points`` (n+1,) are the control angles φ_k [rad] of m's
    rotation about the fixed unit ``axis`` (main axes): C(t) = R(axis, φ(t)) C(0),
    φ(t) = Σ B_k^n(t/T) φ_k; φ_0 must be 0.  Without ``axis`` it is the axis
    of C(T) C(0)^T (``latch.relative_attitude``), φ_n then its angle in [0, π].
    """

    points: np.ndarray
    axis: np.ndarray | None = None

    def __post_init__(self) -> None:
        try:
            a = np.array(self.points, dtype=float)
        except (TypeError, ValueError) as exc:
            raise v.InputError("points", f"expected an array of numbers: {exc}") from exc
        if a.ndim not in (1, 2) or (a.ndim == 2 and a.shape[1] != 3):
            raise v.InputError(
                "points", f"expected (n+1,) angles or (n+1, 3) points, got shape {a.shape}"
            )
        if not 2 <= a.shape[0] <= MAX_BEZIER_DEGREE + 1:
            raise v.InputError(
                "points",
                f"a Bezier profile of degree 1 to {MAX_BEZIER_DEGREE} needs 2 to "
                f"{MAX_BEZIER_DEGREE + 1} points, got {a.shape[0]}",
            )
        if not np.all(np.isfinite(a)):
            raise v.InputError("points", "contains NaN or inf")
        a.setflags(write=False)
        object.__setattr__(self, "points", a)
        if self.axis is not None:
            k = v.vector(self.axis, "axis")
            n = float(np.linalg.norm(k))
            if k.ndim != 1 or not n > 0:
                raise v.InputError("axis", "must be one non-zero 3-vector")
            k = k / n
            k.setflags(write=False)
            object.__setattr__(self, "axis", k)

    @property
    def degree(self) -> int:
        return int(self.points.shape[0]) - 1

    @property
    def kind(self) -> str:
        """The structure key, ``bezier-<degree>``."""
        return bezier_kind(self.degree)

    def to_dict(self) -> dict:
        """The scenario-file form, ``{kind = "bezier", points = [...], axis = [...]}``."""
        d: dict = {"kind": BEZIER, "points": self.points.tolist()}
        if self.axis is not None:
            d["axis"] = self.axis.tolist()
        return d


def bezier_kind(degree: int) -> str:
    """The profile key of a Bézier profile of ``degree``."""
    return f"{BEZIER}-{int(degree)}"


def bezier_degree(kind) -> int | None:
    """The degree of a Bézier profile key (``"bezier-7"`` -> 7), else None."""
    if isinstance(kind, Bezier):
        return kind.degree
    if isinstance(kind, str) and kind.startswith(BEZIER + "-"):
        tail = kind[len(BEZIER) + 1 :]
        if tail.isdigit() and 1 <= int(tail) <= MAX_BEZIER_DEGREE:
            return int(tail)
    return None


def bernstein(n: int, tau) -> list:
    """The Bernstein basis B_k^n(τ), k = 0..n (floats, numpy arrays or SX)."""
    return [math.comb(n, k) * tau**k * (1 - tau) ** (n - k) for k in range(n + 1)]


def elevate(points: ArrayLike, degree: int) -> np.ndarray:
    """Control points of the same Bézier curve at a higher ``degree`` (exact)."""
    P = np.asarray(points, dtype=float)
    n = P.shape[0] - 1
    if degree < n:
        raise ValueError(f"cannot lower a degree-{n} Bezier curve to degree {degree}")
    for m in range(n + 1, degree + 1):
        w = (np.arange(m + 1) / m).reshape((-1,) + (1,) * (P.ndim - 1))
        Pm = np.concatenate([P[:1], P])  # P_{i-1}, with P_{-1} unused (w_0 = 0)
        Pp = np.concatenate([P, P[-1:]])  # P_i, with P_{m} unused (1 - w_m = 0)
        P = w * Pm + (1 - w) * Pp
    return P


#: Each built-in blend f(τ) as Bernstein coefficients of its own (lowest) degree.
_BLEND_POINTS = {
    "constant-velocity": (0.0, 1.0),
    "constant-rate": (0.0, 1.0),
    "minimum-jerk": (0.0, 0.0, 0.0, 1.0, 1.0, 1.0),
    "none": (0.0, 0.0),
}


def bezier_blend_points(kind: str, degree: int) -> np.ndarray:
    """The Bernstein coefficients of the blend f(τ) of built-in profile ``kind``
    at ``degree`` (exact: f is a polynomial of degree 1 or 5, raised by degree
    elevation).  Raises ValueError if ``degree`` is below the blend's own."""
    if kind not in _BLEND_POINTS:
        raise ValueError(f"no Bezier form of profile {kind!r}")
    return elevate(np.array(_BLEND_POINTS[kind]), degree)


__all__ = [
    "BEZIER",
    "MAX_BEZIER_DEGREE",
    "Bezier",
    "bernstein",
    "bezier_blend_points",
    "bezier_degree",
    "bezier_kind",
    "elevate",
]
