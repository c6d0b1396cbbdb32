"""The LaTeX section of the point impact (issue 21), in the contact fragment.

:func:`impact_section` writes, after the paper's contact models, a section
with the impact's conventions, the four derivations of :mod:`derive.impact`
(printed like every other derivation: inputs, momentum balances, the chain of
intermediates, outputs) and the planar closed forms of every mode of
:func:`derive.impact_planar.planar_modes`, each row round-tripped like the rest.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import sympy as sp

from derive.closed_form import ClosedForm
from derive.emit.layout import Display, Row, Writer
from derive.impact_planar import MODES, planar_modes

INTRO = (
    "A point impact: an impulse $\\boldsymbol{\\Pi}$ acts on $m$ at its contact point "
    "$C_m$ and $-\\boldsymbol{\\Pi}$ on $M$ at $C_M$, with no concentrated torque.  The "
    "momentum balances of each body, Eqs.~(I.1)--(I.4), give the velocities after the "
    "impulse, and the relative velocity of the contact points, Eq.~(I.5), is "
    "$\\mathbf{u} = \\mathbf{u}^- + \\mathbf{K} \\boldsymbol{\\Pi}$: the collision matrix "
    "$\\mathbf{K}$ is the torque-free model's $\\mathbf{K}_0$ (checked symbolically).  The "
    "normal $\\mathbf{n}$, unit and in main axes, points from $M$ into $m$; the points "
    "approach when $\\mathbf{u}^- \\cdot \\mathbf{n} < 0$.  Restitution is Stronge's energetic "
    "coefficient $e$: with $W(P_n) = \\int u_n \\, dP_n$, compression ends where $u_n = 0$ "
    "(work $W_c \\le 0$) and the impact at $P_f$ with $W(P_f) = (1 - e^2) W_c$.  The "
    "energy lost is the work of the impulse, "
    "$\\Delta T = -\\tfrac{1}{2} \\boldsymbol{\\Pi} \\cdot (\\mathbf{u}^- + \\mathbf{u}^+)$, "
    "checked against the kinetic energies; it is $(1 - e^2)|W_c|$ plus the friction loss "
    "$\\mu \\int |u_t| \\, dP_n$.  The frictionless impact keeps "
    "$\\boldsymbol{\\Pi} = P_n \\mathbf{n}$; the sticking impact ($\\mu = \\infty$) first "
    "stops the slip with a tangential impulse, then holds $u_t = 0$.  The emitted functions "
    "solve with $\\mathbf{I}$, $\\mathbf{i}'$ (or the $6 \\times 6$ generalised inertia of "
    "the two rotations) by $LDL^T$ and never form an inverse; the arrangements are proven "
    "equal to the forms printed here."
)

PLANAR_INTRO = (
    "When $\\mathbf{n}$ and the velocities lie in a plane of symmetry of both bodies, the "
    "impact is planar.  In coordinates $(t, n)$, $t$ along the first slip, "
    "$\\mathbf{K} = \\left[\\begin{smallmatrix} \\beta & \\alpha \\\\ \\alpha & \\kappa "
    "\\end{smallmatrix}\\right]$, and with $u_{t}$, $u_{n} < 0$ the approach velocities and "
    "$\\sigma = \\operatorname{sign} u_{t}$, the relative velocity obeys "
    "$d\\mathbf{u}/dP_n = \\mathbf{K} \\, (dP_t/dP_n, 1)$, with $dP_t/dP_n = -\\mu s$ while "
    "slipping in direction $s$ ($s = \\sigma$ first, $-\\sigma$ after a reversal) and "
    "$-\\alpha/\\beta$ while sticking.  Each mode's path was integrated in sympy, "
    "$u_t = 0$ solved for the end of the first slip ($P_{s}$), $u_n = 0$ for the end of "
    "compression and $W(P_f) = (1 - e^2) W_c$ for the end of the impact; "
    "$a_{k}$, $k_{k}$ are the tangential and normal rates $du_t/dP_n$, $du_n/dP_n$ of "
    "segment $k$.  The modes assume $k_{1} > 0$ (and $k_{2} > 0$), as listed.  Results: "
    "the total normal impulse $P_f$, the tangential impulse $P_t$ on $m$, the velocity "
    "after impact $(u_t^+, u_n^+)$ and the friction loss $\\Delta T_f$."
)

TITLES = {
    "slide": "Sliding throughout",
    "stick-compression": "Slip, then stick, reached during compression",
    "stick-restitution": "Slip, then stick, reached during restitution",
    "reverse-compression": "Slip, then reversal, during compression",
    "reverse-restitution": "Slip, then reversal, during restitution",
}


def impact_section(
    w: Writer,
    forms: Sequence[ClosedForm],
    section: Callable[..., None],
    vector: bool = False,
) -> None:
    """The impact's section: conventions, the derivations (``section`` prints
    one, :func:`derive.emit.latex.closed_form_section`), the planar modes."""
    w.text("\\section{Point impact: restitution and Coulomb friction}")
    w.text(INTRO)
    for cf in forms:
        section(cf, w, vector=vector)
    planar_section(w)


def _condition_tex(w: Writer, cond) -> str:
    return "$" + w.printer.doprint(cond) + "$"


def planar_section(w: Writer) -> None:
    pm = planar_modes()
    w.text("\\subsection{Planar impact: the closed forms of every mode}")
    w.text(PLANAR_INTRO)
    for name in MODES:
        mo = pm.modes[name]
        w.text(f"\\paragraph{{{TITLES[name]}.}} When " + ", ".join(
            _condition_tex(w, c) for c in mo.conditions
        ) + ":")  # fmt: skip
        rows = [Row(w.printer.doprint(sym), value, symbol=sym) for sym, value in mo.definitions]
        w.display(Display(tuple(rows)))
        results = (
            ("P_f", mo.P_f),
            ("P_t", mo.P_t),
            ("u_t^+", mo.u_t),
            ("u_n^+", mo.u_n),
            (r"\Delta T_f", mo.friction_loss),
        )
        named = {sym for sym, _ in mo.definitions}
        # P_f is defined above when it is an intermediate of the mode
        rows = [Row(lhs, sp.sympify(v)) for lhs, v in results if v not in named]
        w.display(Display(tuple(rows)))
