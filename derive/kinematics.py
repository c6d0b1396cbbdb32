"""Kinematic helpers shared by the maneuver and latch derivations.

- :func:`time_derivative`: the chain rule, d/dt of an expression given the
  rates of its symbols.  Derivatives are *as seen in main axes*; the rate of
  a vector in an inertial frame then follows from the transport theorem
  (:func:`inertial_rate`), which is how Eqs. (19)-(22) arise.
- :func:`dcm_rates`: the rate of the direction cosines C, Ċ = [ν]x C (the
  columns of C are m's axes e_j in main-axes components, and they turn with
  the angular velocity ν of m relative to M).
- Quaternions, scalar-first, mapping main axes at t to main axes at contact:
  the Hamilton product, the kinematics q̇ = ½ q ⊗ [0, Ω], and the DCM.
"""

from __future__ import annotations

from collections.abc import Mapping

import sympy as sp

from derive.bodies import skew


def time_derivative(
    expr: sp.Matrix | sp.Expr, rates: Mapping[sp.Symbol, sp.Expr]
) -> sp.Matrix | sp.Expr:
    """d/dt of ``expr`` by the chain rule: sum over s of (d expr/d s) * rates[s].

    Symbols absent from ``rates`` are constants (masses, inertia tensors in
    their own axes).  Nothing is expanded, so named intermediates survive.
    """
    present = sorted(
        (s for s in sp.sympify(expr).free_symbols if s in rates and rates[s] != 0), key=str
    )
    if isinstance(expr, sp.MatrixBase):
        out = sp.zeros(*expr.shape)
        for s in present:
            out += expr.diff(s) * rates[s]
        return out
    return sum((sp.diff(expr, s) * rates[s] for s in present), sp.Integer(0))


def rates_of(symbols: sp.Matrix, values: sp.Matrix) -> dict[sp.Symbol, sp.Expr]:
    """``{symbol: rate}`` for matching entries (zeros and repeats are skipped)."""
    out: dict[sp.Symbol, sp.Expr] = {}
    for s, v in zip(symbols, values, strict=True):
        if isinstance(s, sp.Symbol) and s not in out:
            out[s] = v
    return out


def dcm_rates(C: sp.Matrix, nu: sp.Matrix) -> dict[sp.Symbol, sp.Expr]:
    """Rates of the nine direction cosines: Ċ = [ν]x C, ν in main axes."""
    return rates_of(C, skew(nu) * C)


def inertial_rate(
    vector: sp.Matrix, rates: Mapping[sp.Symbol, sp.Expr], Omega: sp.Matrix
) -> sp.Matrix:
    """Transport theorem: the inertial rate of a vector given in main axes is
    its rate as seen in main axes plus Ω x (vector)."""
    return time_derivative(vector, rates) + Omega.cross(vector)


# --------------------------------------------------------------------------
# Quaternions (scalar-first)


def quat_product(a: sp.Matrix, b: sp.Matrix) -> sp.Matrix:
    """Hamilton product a ⊗ b of 4x1 quaternions [w, x, y, z]."""
    wa, va = a[0], sp.Matrix(a[1:4])
    wb, vb = b[0], sp.Matrix(b[1:4])
    w = wa * wb - va.dot(vb)
    v = wa * vb + wb * va + va.cross(vb)
    return sp.Matrix([w, *v])


def quat_conjugate(a: sp.Matrix) -> sp.Matrix:
    return sp.Matrix([a[0], -a[1], -a[2], -a[3]])


def quat_rate(quat: sp.Matrix, Omega: sp.Matrix) -> sp.Matrix:
    """q̇ = ½ q ⊗ [0, Ω], with Ω in the rotating (main) axes."""
    return quat_product(quat, sp.Matrix([0, *Omega])) / 2


def quat_dcm(quat: sp.Matrix) -> sp.Matrix:
    """DCM of a unit quaternion: ``quat_dcm(q) @ v_t`` = v in main axes at contact.

    Read off the sandwich q ⊗ [0, v] ⊗ q*, whose diagonal carries w² + x² + y²
    + z²; the unit norm is then used to write the diagonal as 1 - 2(..), the
    usual form (the runtime keeps the quaternion normalised).
    """
    w, x, y, z = quat
    v = sp.Matrix(sp.symbols("_v1:4", real=True))
    rotated = quat_product(quat_product(quat, sp.Matrix([0, *v])), quat_conjugate(quat))
    R = sp.Matrix(3, 3, lambda j, k: sp.expand(rotated[j + 1]).coeff(v[k]))
    norm = w**2 + x**2 + y**2 + z**2
    for j in range(3):
        R[j, j] = sp.expand(R[j, j] - norm + 1)
    return R
