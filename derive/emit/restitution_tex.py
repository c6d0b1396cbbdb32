"""The LaTeX subsection of the compliant contact's apparent restitution (issue 22).

:func:`restitution_section` writes, in the contact fragment, the clipped
Kelvin-Voigt contact reduced to its normal direction, the motion, the
separation instant and the apparent restitution of each damping regime of
:func:`derive.compliant_restitution.restitution_derivation`, the proven
limits and monotonicity, and how the emitted functions evaluate G.  Every
display row is round-tripped like the rest of the fragment (each regime's rows
at damping ratios inside the regime).
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from derive.closed_form import ClosedForm
from derive.compliant_restitution import (
    SERIES_DEGREE,
    SERIES_RADIUS,
    beta,
    restitution_derivation,
    u,
    zeta,
)
from derive.emit.layout import Display, Row, Writer

#: The derivations this section prints (instead of the generic section).
RESTITUTION_FUNCTIONS = ("compliant_restitution", "compliant_contact_duration")


class _Exp(sp.Function):
    """exp printed as ``\\exp(...)``: the parser of the round trip reads
    ``\\exp`` but not ``e^{...}``."""

    nargs = 1

    def _latex(self, printer) -> str:
        return r"\exp{\left(" + printer._print(self.args[0]) + r" \right)}"


def _shown(expr: sp.Expr) -> sp.Expr:
    return expr.replace(sp.exp, _Exp)


INTRO = (
    "A compliant contact pushes the bodies apart "
    "with the normal force $F_n = \\max(0, k \\delta + c \\dot{\\delta})$, $\\delta$ the "
    "penetration.  Reduced to its normal direction, with the effective mass "
    "$m_{\\mathrm{eff}} = 1/(\\mathbf{n}^{T} \\mathbf{K} \\mathbf{n})$ ($\\mathbf{K}$ the "
    "collision matrix at the contact point, Eq.~(I.5)), an impact at the approach speed "
    "$v_{0} > 0$ is $m_{\\mathrm{eff}} \\ddot{\\delta} + c \\dot{\\delta} + k \\delta = 0$, "
    "$\\delta(0) = 0$, $\\dot{\\delta}(0) = v_{0}$, while $k \\delta + c \\dot{\\delta} > 0$.  "
    "With $\\omega_{n} = \\sqrt{k / m_{\\mathrm{eff}}}$ and the damping ratio "
    "$\\zeta = c / (2 \\sqrt{k m_{\\mathrm{eff}}})$, "
    "$\\ddot{\\delta} + 2 \\zeta \\omega_{n} \\dot{\\delta} + \\omega_{n}^{2} \\delta = 0$.  "
    "The law is clipped: the bodies separate at the first $t_{s} > 0$ where "
    "$k \\delta + c \\dot{\\delta} = -m_{\\mathrm{eff}} \\ddot{\\delta}$ returns to zero, "
    "while $\\delta$ is still positive, and then move apart freely "
    "($\\frac{d}{dt}(k \\delta + c \\dot{\\delta}) = k \\dot{\\delta} < 0$ until $\\delta = 0$).  "
    "The apparent coefficient of restitution is $e = -\\dot{\\delta}(t_{s}) / v_{0}$: for a "
    "frictionless central impact it is the impact model's $e$ (Newton's and Stronge's "
    "coefficients coincide there).  Each regime below was solved by \\texttt{derive} "
    "(module \\texttt{derive.compliant\\_restitution}): the motion from the characteristic "
    "roots and the initial conditions, checked against the equation of motion, and the "
    "separation from the force."
)

UNDER = (
    "\\paragraph{Under-damped, $0 \\le \\zeta < 1$.}  With $\\zeta = \\cos \\beta$, "
    "$0 < \\beta \\le \\pi/2$, and $\\omega_{d} = \\omega_{n} \\sin \\beta$, the force is "
    "$m_{\\mathrm{eff}} v_{0} \\omega_{n} e^{-\\zeta \\omega_{n} t} \\sin(2 \\beta - \\omega_{d} t)"
    " / \\sin \\beta$: positive until $\\omega_{d} t_{s} = 2 \\beta < \\pi$, before "
    "$\\delta$ returns to zero at $\\omega_{d} t = \\pi$."
)
CRITICAL = (
    "\\paragraph{Critically damped, $\\zeta = 1$,} the limit of either side: the force is "
    "$m_{\\mathrm{eff}} v_{0} \\omega_{n} e^{-\\omega_{n} t} (2 - \\omega_{n} t)$."
)
OVER = (
    "\\paragraph{Over-damped, $\\zeta > 1$.}  With $\\zeta = \\cosh u$, the roots are "
    "$-\\omega_{n} e^{\\mp u}$; the force is positive while "
    "$e^{2u} e^{-\\omega_{n} e^{u} t} > e^{-2u} e^{-\\omega_{n} e^{-u} t}$, and the logarithm "
    "of their ratio is linear in $t$: one zero, $\\omega_{n} t_{s} = 2 u / \\sinh u$, with "
    "$\\delta > 0$ throughout."
)
PROPERTIES = (
    "\\paragraph{Properties,} each proven by \\texttt{derive}.  In every regime "
    "$e = \\exp(-\\zeta \\omega_{n} t_{s})$ and $\\omega_{n} t_{s} = 2 G(\\zeta)$ with "
    "$G = \\arccos(\\zeta)/\\sqrt{1 - \\zeta^{2}}$, $1$, "
    "$\\operatorname{arccosh}(\\zeta)/\\sqrt{\\zeta^{2} - 1}$; the one-sided limits of $G$ "
    "at $\\zeta = 1$ are $1$, so $e$ and $t_{s}$ are continuous there, and so is "
    "$d(-\\log e)/d\\zeta$ (both limits $4/3$).  $e(0) = 1$ ($\\omega_{n} t_{s} = \\pi$, the "
    "half period), and $e \\to 0$ as $\\zeta \\to \\infty$, with "
    "$4 \\zeta^{2} e \\to 1$.  The slope of $-\\log e$ is positive in both regimes, since "
    "$x - \\sin x$ and $\\sinh x - x$ vanish at $0$ and have the non-negative derivatives "
    "$1 - \\cos x$ and $\\cosh x - 1$; so $e$ decreases strictly from $1$ to $0$ and "
    "$\\zeta(e)$ is defined on $0 < e \\le 1$ ($e = 0$ only as $\\zeta \\to \\infty$):"
)
NUMERIC = (
    "\\paragraph{Emitted functions.}  Two functions are emitted: one returns $e$ and its "
    "derivative $de/d\\zeta = -2 e (G + \\zeta G')$, the other the contact duration "
    "$t_{s} = 2 G / \\omega_{n}$.  Both evaluate $G$ without cancellation: below $1$ as "
    "$\\arccos(\\zeta)/\\sqrt{(1 - \\zeta)(1 + \\zeta)}$, above $1$ as "
    "$\\operatorname{log1p}(\\zeta - 1 + r)/r$ with $r = \\sqrt{(\\zeta - 1)(\\zeta + 1)}$, "
    f"and within $|\\zeta - 1| < {sp.latex(SERIES_RADIUS)}$ as the Taylor polynomial of "
    f"degree {SERIES_DEGREE} of $G$ at $1$.  Both pieces solve "
    "$(1 - \\zeta^{2}) G' = \\zeta G - 1$, which gives $G = \\sum_k a_k (\\zeta - 1)^k$ with "
    "$a_0 = 1$ and $a_k = -\\frac{k}{2k + 1} a_{k-1}$; the truncation error is below "
    "$10^{-20}$ ($10^{-17}$ for $G'$, which is $(\\zeta G - 1)/(1 - \\zeta^{2})$ elsewhere).  "
    "The inverse $\\zeta(e)$ has no closed form; the runtime solves $e(\\zeta) = e$ by "
    "safeguarded Newton steps (\\texttt{docking.\\allowbreak phases.\\allowbreak "
    "compliant\\_\\allowbreak restitution})."
)


def _regime_rows(regime, domain) -> tuple[Row, ...]:
    def row(lhs: str, expr: sp.Expr) -> Row:
        return Row(lhs, _shown(expr), source=expr, domain=domain)

    return (
        row(r"\delta(t)", regime.delta),
        row(r"\omega_{n} t_{s}", regime.tau),
        row("e", regime.e),
    )


def restitution_section(w: Writer, forms: Sequence[ClosedForm]) -> None:
    """The subsection: conventions, the three regimes, the properties, the
    emitted functions (``forms``: those of :data:`RESTITUTION_FUNCTIONS`)."""
    d = restitution_derivation()
    root = sp.sqrt(zeta**2 - 1)
    w.text("\\subsection{Apparent restitution of the clipped Kelvin--Voigt contact}")
    w.text(INTRO)
    w.text(UNDER)
    w.display(Display(_regime_rows(d.under, (zeta, sp.Interval(0, 1)))))
    w.text(CRITICAL)
    w.display(Display(_regime_rows(d.critical, None)))
    w.text(OVER)
    w.display(Display(_regime_rows(d.over, (zeta, sp.Interval(1, 4)))))
    w.text(PROPERTIES)
    w.display(
        Display(
            (
                Row(
                    r"\frac{d(-\log e)}{d\zeta}",
                    (2 * beta - sp.sin(2 * beta)) / sp.sin(beta) ** 3,
                    source=d.slope_under,
                    domain=(beta, sp.Interval(0, sp.pi / 2)),
                ),
                Row(
                    r"\frac{d(-\log e)}{d\zeta}",
                    2 * (zeta * root - sp.log(zeta + root)) / root**3,
                    source=d.slope_over.xreplace({u: sp.acosh(zeta)}),
                    domain=(zeta, sp.Interval(1, 4)),
                ),
            ),
            outro=(
                "for $\\zeta = \\cos \\beta < 1$ and $\\zeta > 1$ (there "
                "$(\\sinh 2u - 2u)/\\sinh^{3} u$ with $\\zeta = \\cosh u$)."
            ),
        )
    )
    names = ", ".join("\\texttt{" + cf.name.replace("_", "\\_\\allowbreak ") + "}" for cf in forms)
    w.text(NUMERIC + f"  (The derivations: {names}.)")
