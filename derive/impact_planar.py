"""Stronge's energetic restitution in normal-impulse space, and the planar
closed forms of every impact mode (issue 21).

:func:`energetic_end` integrates a normal velocity that is affine in the
normal impulse: the work W(P) = int u_n dP, the end of compression u_n = 0
and the end of the impact W(P_f) = (1 - e^2) W_c, all solved by sympy.
"""

from __future__ import annotations

import sympy as sp


def _pick(roots, above: sp.Expr, point: dict) -> sp.Expr:
    """The root of a quadratic in the impulse that lies beyond ``above`` (the
    end of compression), chosen at a numeric ``point`` of the approach."""
    good = [r for r in roots if (r - above).xreplace(point) > 0]
    if len(good) != 1:
        raise AssertionError("the impact's end is not one root beyond compression")
    return good[0]


def energetic_end(
    u0: sp.Expr, slope: sp.Expr, e: sp.Expr, point: dict
) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """``(P_c, W_c, P_f)`` for u_n(P) = u0 + slope P (u0 < 0 < slope).

    W(P) = int_0^P u_n dP; compression ends at u_n(P_c) = 0 with work W_c;
    the impact ends at P_f > P_c where W(P_f) = (1 - e^2) W_c (Stronge's
    energetic coefficient of restitution).  ``point`` gives numbers for the
    free symbols at which u0 < 0 < slope and 0 < e < 1 (to pick the root)."""
    P, Pf = sp.symbols("P P_f", real=True)
    un = u0 + slope * P
    (Pc,) = sp.solve(sp.Eq(un, 0), P)
    W = sp.integrate(un, (P, 0, Pf))
    Wc = sp.factor(W.xreplace({Pf: Pc}))
    roots = sp.solve(sp.Eq(W, (1 - e**2) * Wc), Pf)
    return Pc, Wc, sp.factor(_pick(roots, Pc, point))


def planar_modes() -> dict:
    raise NotImplementedError
