"""The compliant contact's step-level helpers, per structure: the DOP853 dense
output of a step (Hairer's 7th-order interpolant), the event functions on it,
a compiled Illinois root search along it, and the loads of the time histories
(:mod:`docking.phases.compliant_integration` calls them; the equations are
:mod:`docking.phases.compliant_equations`'s).
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import casadi as ca

from docking.engine import compiled as _compiled
from docking.phases import compliant_equations as ce
from docking.phases import compliant_tableau as tab
from docking.phases.compliant_equations import Structure


def dense_function(st: Structure) -> ca.Function:
    """(y, h, p, mode) -> the DOP853 dense output of the step of length h from
    y: F (7 x n_state, row-major), y(t0 + x h) = y + the nested polynomial of
    :func:`docking.phases.compliant_integration.sample` (Hairer's 7th-order
    interpolant; three more stages and f at the step's end)."""
    y = ca.SX.sym("y", st.n_state)
    h = ca.SX.sym("h")
    p = ca.SX.sym("p", st.n_param)
    mode = ca.SX.sym("mode", 2 * st.pairs)
    ys = ca.SX.sym("ys", st.n_state)
    f = ca.Function("f", [ys, p, mode], [ce.rhs(st, ys, p, mode)], ce.CALLED)
    ks = [f(y, p, mode)]
    for row in tab.A:
        if not row:
            continue
        yi = y
        for a_, kj in zip(row, ks, strict=False):
            if a_:
                yi = yi + h * a_ * kj
        ks.append(f(yi, p, mode))
    y1 = y
    for b_, kj in zip(tab.B, ks, strict=True):
        if b_:
            y1 = y1 + h * b_ * kj
    F = [ce.dense_coefficients(y, y1, h, ks, lambda z: f(z, p, mode))]
    return ca.Function(
        f"compliant_dense_{st.tag}",
        [y, h, p, mode],
        F,
        ["y", "h", "p", "mode"],
        ["F"],
        {"cse": True},
    )


def _nested(st: Structure, Fs, y0, x):
    y = ca.SX.zeros(st.n_state)
    for i in range(6, -1, -1):
        y = y + Fs[i * st.n_state : (i + 1) * st.n_state]
        y = y * (x if (6 - i) % 2 == 0 else 1 - x)
    return y + y0


@functools.cache
def _interpolant_state(st: Structure) -> ca.Function:
    Fs = ca.SX.sym("F", 7 * st.n_state)
    y0 = ca.SX.sym("y0", st.n_state)
    x = ca.SX.sym("x")
    return ca.Function("state_at", [Fs, y0, x], [_nested(st, Fs, y0, x)], ce.CALLED)


def _at_interpolant(st: Structure, Fs, y0, x):
    """The state at the fraction x of a step (Hairer's nested form, as scipy's
    Dop853DenseOutput; one call in the caller's graph, see
    :data:`docking.phases.compliant_equations.CALLED`)."""
    return _interpolant_state(st)(Fs, y0, x)


def mode_events_function(st: Structure, called: bool = False) -> ca.Function:
    """(y, p, mode) -> the event functions with the force rates set to 0: the
    mode-changing ones (gaps, extents, unclipped normal forces, slips) and the
    capture, which need the geometry only, not the right-hand side and its
    derivatives (the root search of a mode change evaluates them a dozen times)."""
    y = ca.SX.sym("y", st.n_state)
    p = ca.SX.sym("p", st.n_param)
    mode = ca.SX.sym("mode", 2 * st.pairs)
    ev, _ = ce.events(st, y, p, mode)
    n = len(ce.PAIR_EVENTS) * st.pairs + st.probes
    return ca.Function(
        f"compliant_mode_events_{st.tag}",
        [y, p, mode],
        [ca.vertcat(ev[:n], ca.SX.zeros(st.n_events - n))],
        ["y", "p", "mode"],
        ["events"],
        ce.CALLED if called else {"cse": True},
    )


def interpolant_function(st: Structure, called: bool = False) -> ca.Function:
    """(F, y0, x, p, mode) -> the outputs (:func:`outputs_function`) at the
    DOP853 interpolant of a step at the fraction x (Hairer's nested form, as
    scipy's Dop853DenseOutput): the event trials inside a step."""
    Fs = ca.SX.sym("F", 7 * st.n_state)
    y0 = ca.SX.sym("y0", st.n_state)
    x = ca.SX.sym("x")
    p = ca.SX.sym("p", st.n_param)
    mode = ca.SX.sym("mode", 2 * st.pairs)
    out = ce.outputs_function(st, called=True)(y=_at_interpolant(st, Fs, y0, x), p=p, mode=mode)
    names = ["events", "normal_force", "force"]
    return ca.Function(
        f"compliant_interpolant_{st.tag}",
        [Fs, y0, x, p, mode],
        [out[k] for k in names],
        ["F", "y0", "x", "p", "mode"],
        names,
        ce.CALLED if called else {"cse": True},
    )


#: Illinois iterations of :func:`locate_function` (each an evaluation of the
#: event functions on the interpolant; the bracket stops shrinking at tol).
#: Enough for most roots; the caller goes on from the bracket if not.
LOCATE_ITERATIONS = 12


def locate_function(st: Structure, rates: bool = True) -> ca.Function:
    """(F, y0, h, lo, hi, sel, f0, f1, zero_side, tol, p, mode) -> (a, b, fa, fb):
    the bracket (b - a <= tol, in step length; the function's values at its
    ends) of the sign change on (lo, hi] (f0, f1 the values there) of the
    event function ``sel . events`` along the step's interpolant, by Illinois
    steps (as :func:`docking.phases.compliant_integration._illinois`: once an
    estimate moves less than tol, a trial tol/2 inside the moving end closes
    the bracket).  ``zero_side`` (+1 or -1) is the side an exact zero counts on.
    ``rates=False``: for the mode-changing functions and the capture only
    (:func:`mode_events_function`), which do not need the right-hand side."""
    Fs = ca.SX.sym("F", 7 * st.n_state)
    y0 = ca.SX.sym("y0", st.n_state)
    h = ca.SX.sym("h")
    lo = ca.SX.sym("lo")
    hi = ca.SX.sym("hi")
    sel = ca.SX.sym("sel", st.n_events)
    f0, f1 = ca.SX.sym("f0"), ca.SX.sym("f1")
    zs = ca.SX.sym("zero_side")
    tol = ca.SX.sym("tol")
    p = ca.SX.sym("p", st.n_param)
    mode = ca.SX.sym("mode", 2 * st.pairs)
    if rates:
        ev_fn = interpolant_function(st, called=True)

        def g(x):
            return ca.dot(sel, ev_fn(Fs, y0, x, p, mode)[0])

    else:
        ev_fn = mode_events_function(st, called=True)

        def g(x):
            return ca.dot(sel, ev_fn(_at_interpolant(st, Fs, y0, x), p, mode))

    def side(v):
        return ca.logic_or(v > 0, ca.logic_and(v == 0, zs > 0))

    p0 = side(f0)
    a, fa, b, fb = lo, f0, hi, f1
    last, sd = ca.SX(-1.0), ca.SX(0)
    for _ in range(LOCATE_ITERATIONS):
        active = b - a > tol
        x = ca.if_else(fb != fa, (a * fb - b * fa) / ca.if_else(fb != fa, fb - fa, 1), (a + b) / 2)
        x = ca.if_else(ca.logic_and(a < x, x < b), x, (a + b) / 2)
        near = ca.logic_and(last >= 0, ca.fabs(x - last) < tol)
        x = ca.if_else(near, ca.if_else(sd < 0, b - tol / 2, a + tol / 2), x)
        fx = g(x / h)
        same = side(fx) == p0
        a_new = ca.if_else(same, x, a)
        fa_new = ca.if_else(same, fx, ca.if_else(sd < 0, fa / 2, fa))
        b_new = ca.if_else(same, b, x)
        fb_new = ca.if_else(same, ca.if_else(sd > 0, fb / 2, fb), fx)
        sd_new = ca.if_else(same, 1, -1)
        a, fa = ca.if_else(active, a_new, a), ca.if_else(active, fa_new, fa)
        b, fb = ca.if_else(active, b_new, b), ca.if_else(active, fb_new, fb)
        last, sd = ca.if_else(active, x, last), ca.if_else(active, sd_new, sd)
    return ca.Function(
        f"compliant_locate{'' if rates else '_events'}_{st.tag}",
        [Fs, y0, h, lo, hi, sel, f0, f1, zs, tol, p, mode],
        [a, b, fa, fb],
        ["F", "y0", "h", "lo", "hi", "sel", "f0", "f1", "zero_side", "tol", "p", "mode"],
        ["a", "b", "fa", "fb"],
        {"cse": True},
    )


def loads_function(st: Structure) -> ca.Function:
    """(y, p, mode) -> the probe centres and the contact force and moment on M
    (main axes): the time histories at a sample."""
    y = ca.SX.sym("y", st.n_state)
    p = ca.SX.sym("p", st.n_param)
    mode = ca.SX.sym("mode", 2 * st.pairs)
    terms, _, F_M, T_M, _ = ce.wrench(st, y, p, mode)
    CM = terms[0]["CM"]
    centers = ca.vertcat(*[terms[j * len(st.shapes)]["center"] for j in range(st.probes)])
    return ca.Function(
        f"compliant_loads_{st.tag}",
        [y, p, mode],
        [centers, CM.T @ F_M, CM.T @ T_M],
        ["y", "p", "mode"],
        ["centers", "force", "moment"],
        {"cse": True},
    )


@functools.cache
def _own_source() -> str:
    """This module's source hash (its functions are compiled too)."""
    return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()


@functools.lru_cache(maxsize=128)
def mapped(kind: str, st: Structure, n: int, compiled: bool = True) -> ca.Function:
    """``dense``, ``loads``, ``interpolant`` or ``geometry`` over n columns
    (compiled like the step function)."""
    make = {
        "dense": dense_function,
        "loads": loads_function,
        "interpolant": interpolant_function,
        "geometry": ce.geometry_function,
        "locate": locate_function,
        "locate_events": functools.partial(locate_function, rates=False),
    }[kind]
    fn = None
    if compiled:
        fn, ok = _compiled.compile_keyed(
            f"compliant_{kind}_{st.tag}",
            [ce.source_key(), _own_source(), repr(st)],
            lambda: make(st),
            flags=_compiled.ENGINE_FLAGS,
            announce="",  # (the step function's build announced the structure)
        )
        fn = fn if ok else None
    return (fn or make(st)).map(n, "serial")
