"""The general 3-D frictional impact in normal-impulse space, as one CasADi graph.

Stronge's energetic restitution with Coulomb friction (slip, stick and slip in
a new direction), for the collision matrix K of the two bodies at the contact
point (u = u^- + K Pi, Pi the impulse on m).  In the tangent basis T of the
unit normal n,

    K = [[B, a], [a^T, k]],   B = T^T K T,  a = T^T K n,  k = n^T K n,

and with the normal impulse P as the clock, while the contact slips
(u_hat = u_t/|u_t|):

    du_t/dP = a - mu B u_hat,   du_n/dP = k - mu a^T u_hat,   dPi_t/dP = -mu u_hat.

The work of the normal impulse is W = int u_n dP; compression ends where
u_n = 0 (W = W_c) and the impact where W = (1 - e^2) W_c.

**Initial slip.**  With the time-like variable lambda, dP/dlambda = |u_t|,
the slip equations become du_t/dlambda = |u_t| a - mu B u_t: Lipschitz, with
stick (u_t = 0) approached exponentially instead of through the 1/|u_t|
singularity.  They are integrated, together with P, W, Pi_t and the friction
work, by up to N_STEPS adaptive Dormand-Prince 5(4) steps (a ``mapaccum``: a
rejected step holds the state and shrinks the step), with the error allowed
per step TOL of the impact's scales (|u^-|, and |u_n^-|/k for impulses).
Each of the N_STEPS is a real step only while it can matter: once the slip
direction is frozen (below), the impact has ended in the steps, or the
contact sticks (u_t at STOP_TOL of its start inside the friction cone), the
rest hold the state at no cost (a ``Switch``, :func:`_slip_steps`), so a case
costs the steps it needs (about 125 on average on random impacts), not
N_STEPS.  As
the slip slows, the steps lengthen by themselves (the equations are
homogeneous in u_t), so the approach to stick costs a few dozen steps.  Once
the slip direction no longer turns (the tangential rate parallel to the
slip, to FROZEN_TOL of the rate scale rho = |a| + mu tr B) the rest of the
slip is a straight line in impulse space and the steps stop, so a slip that
starts on such a direction (every planar impact) is solved exactly, in
closed form.

**Events.**  Compression end (u_n = 0) and the end of the impact
(W = (1 - e^2) W_c) are located in the step where they occur by bisection on
the step fraction, then NEWTON_STEPS Newton steps on the same Dormand-Prince step (exact
derivatives), so that the located point depends smoothly on the inputs and
its derivative is the implicit-function one.

**After the steps.**  The slip goes on along its last direction (a straight
line: u_t shrinks at the rate u_hat . (a - mu B u_hat) until it is zero, or
grows without end), then, once u_t = 0, either sticks (|B^-1 a| <= mu; then
dPi_t/dP = -B^-1 a and du_n/dP = k - a^T B^-1 a) or slips again along the
direction u* where a - mu B u* = l u*, l > 0 (found by Newton on the secular
equation |(mu B + l E)^-1 a| = 1).  Each of these phases is linear in P, so
compression end and impact end in them are quadratics, solved in closed form.

:func:`impulse_function` is one CasADi function (MX around SX steps),
differentiable (a mode change is a kink: the derivative there is that of the
mode sequence on one side) and batches with ``Function.map``.
"""

from __future__ import annotations

import functools

import casadi as ca

#: Dormand-Prince steps of the initial slip (accepted or not), the first step
#: times the fastest rate, and the error allowed per step, relative to the
#: impact's scales (|u^-|, and |u_n^-|/k for impulses).
N_STEPS = 300
FIRST_STEP = 0.01
TOL = 1e-11
#: The slip direction counts as no longer turning below this fraction of rho.
FROZEN_TOL = 1e-12
#: u_t has reached zero in the steps below this fraction of its start.
STICK_TOL = 1e-9
#: A tangential velocity below this fraction of |u^-| is roundoff.
ROUNDOFF = 64 * 2.0**-52
#: Bisection steps locating an event in a step (to 2^-15 of the step), then
#: Newton steps (quadratic from there: the third one is at roundoff).
BISECTIONS = 15
NEWTON_STEPS = 3
#: Newton steps on the secular equation of the direction of renewed slip.
SECULAR_STEPS = 40

#: Mode codes of the ``modes`` output.
NONE, SLIP, STICK, REVERSAL = 0.0, 1.0, 2.0, 3.0
MODE_NAMES = {1: "slip", 2: "stick", 3: "reversal"}


def _norm(v):
    """|v| with a finite derivative at 0 (sqrt's is infinite there)."""
    s2 = ca.sumsqr(v)
    return ca.if_else(s2 > 0, ca.sqrt(ca.if_else(s2 > 0, s2, 1)), 0)


def _sqrt(x):
    """sqrt(max(x, 0)) with a finite derivative where x <= 0 (an unused branch's
    infinite derivative would turn the whole sensitivity into NaN)."""
    return ca.if_else(x > 0, ca.sqrt(ca.if_else(x > 0, x, 1)), 0)


def tangent_basis(n):
    """Two unit tangents t1, t2 with (t1, t2, n) right-handed: t1 from the axis
    least aligned with n (the outputs do not depend on the choice)."""
    ax = ca.fabs(n)
    e0 = ca.if_else(ax[0] <= ax[1], ca.if_else(ax[0] <= ax[2], 1, 0), 0)
    e1 = ca.if_else(e0 == 0, ca.if_else(ax[1] <= ax[2], 1, 0), 0)
    e = ca.vertcat(e0, e1, 1 - e0 - e1)
    t1 = e - ca.dot(e, n) * n
    t1 = t1 / ca.norm_2(t1)
    t2 = ca.cross(n, t1)
    return t1, t2


def _rhs(y, a, B, k, mu):
    """d/dlambda of (u_t1, u_t2, u_n, P, W, Pi_t1, Pi_t2, E_f) while slipping."""
    ut, un = y[0:2], y[2]
    s = _norm(ut)
    return ca.vertcat(
        s * a - mu * (B @ ut),
        s * k - mu * ca.dot(a, ut),
        s,
        s * un,
        -mu * ut,
        mu * s * s,
    )


_DP_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)
_DP_B = (35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0)
_DP_B4 = (5179 / 57600, 0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40)


def _dp5(y, h, f):
    """One Dormand-Prince 5(4) step: the fifth-order state and the error estimate."""
    ks = []
    for row in _DP_A:
        yi = y
        for c, kj in zip(row, ks, strict=False):
            if c:
                yi = yi + h * c * kj
        ks.append(f(yi))
    y5 = y + h * sum((b * kj for b, kj in zip(_DP_B, ks, strict=True) if b), ca.SX.zeros(8))
    err = h * sum(
        ((b - b4) * kj for b, b4, kj in zip(_DP_B, _DP_B4, ks, strict=True) if b != b4),
        ca.SX.zeros(8),
    )
    return y5, err


def _turn_rate(ut, a, B, mu):
    """The component of the tangential rate normal to the slip (|u_hat x du_t/dP|)."""
    s = _norm(ut)
    uh = ut / ca.if_else(s > 0, s, 1)
    r = a - mu * (B @ uh)
    return ca.fabs(uh[0] * r[1] - uh[1] * r[0])


def _segment(st, seg, target_fn):
    """Advance a linear phase of the impact (u_n, W, E_f polynomial in P).

    ``st``: dict of un, P, W, Pit (2), Ef, comp (compression over: 0/1), Wc,
    ended (0/1); ``seg``: g = du_n/dP, dPit (2) per unit P, s0 and fs (the slip
    speed |u_t| = s0 + fs x along the phase, for the friction work), mu, L
    (length; ``bounded`` 0/1).  Returns the new state and whether the phase
    ran to its end without the impact ending (``through``).
    """
    un, W = st["un"], st["W"]
    g, L, bounded = seg["g"], seg["L"], seg["bounded"]
    active = 1 - st["ended"]
    # compression end inside this phase
    xc_raw = -un / ca.if_else(g > 0, g, 1)
    comp_here = (1 - st["comp"]) * (un < 0) * (g > 0) * ca.if_else(bounded, xc_raw <= L, 1)
    xc = ca.if_else(comp_here, xc_raw, 0)
    Wc = ca.if_else(comp_here, W + un * xc + g * xc * xc / 2, st["Wc"])
    comp = ca.fmax(st["comp"], comp_here)
    # after compression: W(x0 + y) = target, from x0 (0, or the compression end)
    un0 = ca.if_else(comp_here, 0, un)  # exactly zero at the compression end
    W0 = W + un * xc + g * xc * xc / 2
    target = target_fn(Wc)
    dw = ca.fmax(target - W0, 0)
    disc = _sqrt(un0 * un0 + 2 * g * dw)
    den = un0 + disc
    y = ca.if_else(den > 0, 2 * dw / ca.if_else(den > 0, den, 1), 0)
    x_end = xc + y
    # (u_n may be negative again after compression: friction can turn it back)
    solvable = (un0 * un0 + 2 * g * dw >= 0) * ca.logic_or(den > 0, dw == 0)
    ends = active * comp * solvable * ca.if_else(bounded, x_end <= L, 1)
    x = ca.if_else(ends, x_end, ca.if_else(bounded, L, 0))
    x = x * active
    s0, fs, mu = seg["s0"], seg["fs"], seg["mu"]
    new = {
        "un": un + g * x,
        "P": st["P"] + x,
        "W": W + un * x + g * x * x / 2,
        "Pit": st["Pit"] + seg["dPit"] * x,
        "Ef": st["Ef"] + mu * (s0 * x + fs * x * x / 2),
        "comp": ca.if_else(active, comp, st["comp"]),
        "Wc": ca.if_else(active, Wc, st["Wc"]),
        "ended": ca.fmax(st["ended"], ends),
        # an unbounded phase that does not end the impact: it never ends
        "stuck": st["stuck"] + active * (1 - ends) * (1 - bounded),
    }
    through = active * (1 - ends) * bounded
    return new, through


def _renewed_slip(a, B, mu):
    """u* (unit) and l > 0 with a - mu B u* = l u*, when |B^-1 a| > mu:
    u* = (mu B + l E)^-1 a, l the root of 1 - 1/|u*(l)| (concave, increasing:
    Newton from a lower bound converges monotonically)."""
    tr = B[0, 0] + B[1, 1]
    det = B[0, 0] * B[1, 1] - B[0, 1] * B[1, 0]
    bmax = tr / 2 + _sqrt(tr * tr / 4 - det)
    na = _norm(a)
    lam = ca.fmax(na - mu * bmax, 1e-3 * na)

    def x_of(lam_):
        A = mu * B + lam_ * ca.SX.eye(2)
        dA = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
        inv = ca.vertcat(ca.horzcat(A[1, 1], -A[0, 1]), ca.horzcat(-A[1, 0], A[0, 0])) / ca.if_else(
            dA != 0, dA, 1
        )
        return inv @ a, inv

    for _ in range(SECULAR_STEPS):
        x, inv = x_of(lam)
        nx = _norm(x)
        nx = ca.if_else(nx > 0, nx, 1)
        phi = 1 - 1 / nx
        dphi = -ca.dot(x, inv @ x) / nx**3
        lam = lam - phi / ca.if_else(dphi != 0, dphi, -1)
        lam = ca.fmax(lam, 1e-300)
    x, _ = x_of(lam)
    return x / ca.if_else(_norm(x) > 0, _norm(x), 1), lam


#: Layout of the constants vector c of the step functions.
_C = {
    "a": slice(0, 2),
    "B": slice(2, 6),
    "k": 6,
    "mu": 7,
    "rho": 8,
    "scale": slice(9, 17),
    "e": 17,
    "stop": 18,
    "cone": 19,
}
_NC = 20
#: Size of the step state x: y (8), h, frozen, comp, W_up.
_NX = 12
#: The slip steps stop this far (times W's scale) past the end of the impact.
END_MARGIN = 1e-7
#: ... or once the contact sticks: |u_t| below this fraction of its start (the
#: threshold at which the modes count a stick reached) and the cone holding.
STOP_TOL = 1e-9


def _unpack(c):
    B = ca.reshape(c[_C["B"]], 2, 2)
    return c[_C["a"]], B, c[_C["k"]], c[_C["mu"]], c[_C["rho"]], c[_C["scale"]]


@functools.cache
def _step_function() -> ca.Function:
    """x = (y (8), h, frozen, comp, W_up) -> the next x and the accepted step
    (0 if none): one adaptive Dormand-Prince step (a rejected step holds y and
    shrinks h).  ``comp`` turns 1 at the first step across u_n = 0 and
    ``W_up`` is W at that step's end (>= the located W_c, to the step's
    error: W decreases up to the compression end), for :func:`_slip_steps`."""
    x = ca.SX.sym("x", _NX)
    c = ca.SX.sym("c", _NC)
    a, B, k, mu, rho, scale = _unpack(c)
    y, h, frozen, comp, w_up = x[0:8], x[8], x[9], x[10], x[11]

    def f(z):
        return _rhs(z, a, B, k, mu)

    y5, err = _dp5(y, h, f)
    ratio = ca.mmax(ca.fabs(err) / scale) / TOL
    accept = (ratio <= 1) * (1 - frozen)
    y_next = ca.if_else(accept, y5, y)
    grow = ca.fmin(5, ca.fmax(0.2, 0.9 * ca.if_else(ratio > 0, ratio, 1e-30) ** (-0.2)))
    frozen_next = ca.logic_or(frozen, _turn_rate(y_next[0:2], a, B, mu) <= FROZEN_TOL * rho)
    crossing = (1 - comp) * (y[2] < 0) * (y_next[2] >= 0)
    return ca.Function(
        "impact_slip_step",
        [x, c],
        [
            ca.vertcat(
                y_next,
                h * grow,
                frozen_next,
                ca.fmax(comp, crossing),
                ca.if_else(crossing, y_next[4], w_up),
            ),
            ca.if_else(accept, h, 0),
        ],
        ["x", "c"],
        ["x_next", "h_accepted"],
    )


@functools.cache
def _hold_function() -> ca.Function:
    """The step of a finished slip: x held, no step accepted."""
    x = ca.SX.sym("x", _NX)
    c = ca.SX.sym("c", _NC)
    return ca.Function(
        "impact_slip_hold", [x, c], [x, ca.SX(0)], ["x", "c"], ["x_next", "h_accepted"]
    )


@functools.cache
def _slip_steps() -> ca.Function:
    """N_STEPS steps of :func:`_step_function` (a ``mapaccum``), each one a real
    step only while the slip is unfinished, else a held state at no cost (a
    ``Switch``: branches in the compiled C, not both evaluated as in SX).

    Finished means frozen (no step is accepted any more, as in the step
    itself), or past the end of the impact: after the first compression
    crossing, W >= (1 - e^2) W_up + END_MARGIN * (the scale of W).  W_up is
    an upper bound of the located W_c to the step error, far below the
    margin, so the end's step (the first with W >= (1 - e^2) W_c after the
    crossing) is among the real steps; the steps after it, which the
    outputs never read, are the ones skipped.  The outputs are those of
    N_STEPS real steps, number for number."""
    x = ca.MX.sym("x", _NX)
    c = ca.MX.sym("c", _NC)
    e = c[_C["e"]]
    w_scale = c[_C["scale"]][4]
    ended = x[10] * (x[4] >= (1 - e * e) * x[11] + END_MARGIN * w_scale)
    # stopped: u_t has reached zero (|u_t| <= STOP_TOL |u_t^-|), still shrinking,
    # and the friction cone holds, so the contact sticks next; the steps after
    # would only integrate roundoff
    a, B, _, mu, _, _ = _unpack(c)
    ut = x[0:2]
    s2 = ut[0] * ut[0] + ut[1] * ut[1]
    shrinking = ca.dot(ut, _norm(ut) * a - mu * (B @ ut)) < 0
    stopped = c[_C["cone"]] * (s2 <= c[_C["stop"]]) * shrinking
    finished = ca.logic_or(ca.logic_or(x[9], ended), stopped)
    switch = ca.Function.conditional(
        "impact_slip_step_or_hold", [_step_function()], _hold_function()
    )
    x_next, h_acc = switch(finished, x, c)
    body = ca.Function(
        "impact_slip_body", [x, c], [x_next, h_acc], ["x", "c"], ["x_next", "h_accepted"]
    )
    return body.mapaccum("impact_slip_steps", N_STEPS)


@functools.cache
def _locate_function(end: bool) -> ca.Function:
    """(y0, h, c, lo, Wc, target) -> (theta, y): the fraction theta in [lo, 1]
    of the step of length h from y0 where the event function crosses zero
    upwards, by bisection and then NEWTON_STEPS Newton steps (exact derivatives, so the
    located point has the implicit-function derivative), and the state there.
    The event: compression end, u_n = 0; or (``end``) the end of the impact,
    W = target, as sqrt(W - Wc) = sqrt(target - Wc) (nearly linear in theta
    near the compression end, where W itself is quadratic)."""
    y0 = ca.SX.sym("y0", 8)
    h = ca.SX.sym("h")
    c = ca.SX.sym("c", _NC)
    lo = ca.SX.sym("lo")
    Wc = ca.SX.sym("Wc")
    target = ca.SX.sym("target")
    a, B, k, mu, _, _ = _unpack(c)

    def at(theta):
        return _dp5(y0, theta * h, lambda z: _rhs(z, a, B, k, mu))[0]

    def g(z):
        if end:
            return _sqrt(z[4] - Wc) - _sqrt(target - Wc)
        return z[2]

    low, high = lo, 1.0
    for _ in range(BISECTIONS):
        mid = (low + high) / 2
        below = g(at(mid)) < 0
        low = ca.if_else(below, mid, low)
        high = ca.if_else(below, high, mid)
    theta = (low + high) / 2
    th = ca.SX.sym("th")
    gt = g(at(th))
    slope = ca.jacobian(gt, th)
    newton = th - gt / ca.if_else(slope != 0, slope, 1)
    for _ in range(NEWTON_STEPS):
        step = ca.substitute(newton, th, theta)
        theta = ca.if_else(ca.fabs(step - theta) < 0.5, step, theta)
    return ca.Function(
        "impact_locate_end" if end else "impact_locate_compression",
        [y0, h, c, lo, Wc, target],
        [theta, at(theta)],
        ["y0", "h", "c", "lo", "Wc", "target"],
        ["theta", "y"],
    )


@functools.cache
def _setup_function() -> ca.Function:
    """(K, u_minus, n, mu, e) -> the tangent basis T, the constants c, and the
    initial state x0 of the slip steps."""
    K = ca.SX.sym("K", 3, 3)
    um = ca.SX.sym("u_minus", 3)
    n = ca.SX.sym("n", 3)
    mu = ca.SX.sym("mu")
    e = ca.SX.sym("e")
    Ks = (K + K.T) / 2
    t1, t2 = tangent_basis(n)
    T = ca.horzcat(t1, t2)
    B = T.T @ Ks @ T
    a = T.T @ Ks @ n
    k = ca.dot(n, Ks @ n)
    ut0 = T.T @ um
    un0 = ca.dot(n, um)
    rho = _norm(a) + mu * (B[0, 0] + B[1, 1])
    rho = ca.if_else(rho > 0, rho, 1)
    U = _norm(um)
    # a tangential velocity at roundoff of |u^-| is none: the contact starts stuck
    ut0 = ca.if_else(_norm(ut0) <= ROUNDOFF * U, ca.DM.zeros(2), ut0)
    s0 = _norm(ut0)
    Psc = ca.fabs(un0) / k
    scale = ca.vertcat(U, U, U, Psc, U * Psc, Psc, Psc, U * Psc)
    detB = B[0, 0] * B[1, 1] - B[0, 1] * B[1, 0]
    Binv = ca.vertcat(ca.horzcat(B[1, 1], -B[0, 1]), ca.horzcat(-B[1, 0], B[0, 0])) / detB
    cone = _norm(Binv @ a) <= mu
    c = ca.vertcat(a, ca.reshape(B, 4, 1), k, mu, rho, scale, e, (STOP_TOL * s0) ** 2, cone)
    h0 = FIRST_STEP / (rho + k * s0 / ca.fabs(un0))
    frozen = ca.logic_or(s0 == 0, _turn_rate(ut0, a, B, mu) <= FROZEN_TOL * rho)
    x0 = ca.vertcat(ut0, un0, 0, 0, 0, 0, 0, h0, frozen, 0, 0)
    return ca.Function(
        "impact_setup",
        [K, um, n, mu, e],
        [T, c, x0],
        ["K", "u_minus", "n", "mu", "e"],
        ["T", "c", "x0"],
    )


@functools.cache
def _finish_function() -> ca.Function:
    """The phases after the steps, linear in P (see the module docstring):
    (y_A, comp, Wc, ended, c, e) -> (Pit, P, Ef, Wc, stuck, reached, cone)."""
    y_A = ca.SX.sym("y_A", 8)
    comp = ca.SX.sym("comp")
    Wc = ca.SX.sym("Wc")
    ended = ca.SX.sym("ended")
    c = ca.SX.sym("c", _NC)
    e = ca.SX.sym("e")
    a, B, k, mu, _, _ = _unpack(c)

    def target_fn(w):
        return (1 - e * e) * w

    st = {
        "un": y_A[2],
        "P": y_A[3],
        "W": y_A[4],
        "Pit": y_A[5:7],
        "Ef": y_A[7],
        "comp": comp,
        "Wc": Wc,
        "ended": ended,
        "stuck": 0,
    }
    # the slip goes on along its last direction, straight, until u_t = 0
    utN = y_A[0:2]
    sN = _norm(utN)
    uh = utN / ca.if_else(sN > 0, sN, 1)
    fs = ca.dot(uh, a - mu * (B @ uh))
    shrinking = fs < 0
    LB = ca.if_else(shrinking, sN / ca.if_else(shrinking, -fs, 1), 0)
    st, reached = _segment(
        st,
        {
            "g": k - mu * ca.dot(a, uh),
            "dPit": -mu * uh,
            "s0": sN,
            "fs": fs,
            "mu": mu,
            "L": ca.if_else(sN == 0, 0, LB),
            "bounded": ca.logic_or(shrinking, sN == 0),
        },
        target_fn,
    )
    # u_t = 0: stick if the friction cone holds, else slip along u*
    detB = B[0, 0] * B[1, 1] - B[0, 1] * B[1, 0]
    Binv = ca.vertcat(ca.horzcat(B[1, 1], -B[0, 1]), ca.horzcat(-B[1, 0], B[0, 0])) / detB
    w = Binv @ a
    cone = _norm(w) <= mu
    ustar, lam = _renewed_slip(a, B, mu)
    st, _ = _segment(
        st,
        {
            "g": ca.if_else(cone, k - ca.dot(a, w), k - mu * ca.dot(a, ustar)),
            "dPit": ca.if_else(cone, -w, -mu * ustar),
            "s0": 0,
            "fs": ca.if_else(cone, 0, lam),
            "mu": mu,
            "L": 0,
            "bounded": 0,
        },
        target_fn,
    )
    return ca.Function(
        "impact_finish",
        [y_A, comp, Wc, ended, c, e],
        [st["Pit"], st["P"], st["Ef"], st["Wc"], st["stuck"], reached, cone],
        ["y_A", "comp", "Wc", "ended", "c", "e"],
        ["Pit", "P", "Ef", "Wc_final", "stuck", "reached", "cone"],
    )


def _first(mask):
    """The first nonzero entry of a 0/1 row, as a 0/1 row."""
    return mask * (ca.cumsum(mask) == 1)


@functools.cache
def impulse_function() -> ca.Function:
    """``frictional_impulse(K, u_minus, n, e, mu) -> (Pi, Ef, Wc, modes, stuck)``.

    ``Pi``: the impulse on m at the contact point (3, main axes); ``Ef`` the
    energy dissipated by friction; ``Wc`` the work of the normal impulse in
    compression (<= 0); ``modes``: three mode codes (1 slip, 2 stick, 3 slip
    in a new direction, 0 none); ``stuck`` > 0 when the impact does not end
    (u_n does not return to zero: a jam).  ``n`` must be a unit vector and
    u_minus . n < 0 (the caller checks both).
    """
    K = ca.MX.sym("K", 3, 3)
    um = ca.MX.sym("u_minus", 3)
    n = ca.MX.sym("n", 3)
    e = ca.MX.sym("e")
    mu = ca.MX.sym("mu")
    T, c, x0 = _setup_function()(K, um, n, mu, e)
    xs, hs = _slip_steps()(x0, ca.repmat(c, 1, N_STEPS))
    Y = ca.horzcat(x0[0:8], xs[0:8, :])
    before, after = Y[:, 0:N_STEPS], Y[:, 1 : N_STEPS + 1]
    # the first compression end in the steps, then the first end after it
    cross_c = (before[2, :] < 0) * (after[2, :] >= 0)
    first_c = _first(cross_c)
    found_c = ca.sum2(first_c)
    theta_c, y_ce = _locate_function(False)(before @ first_c.T, hs @ first_c.T, c, 0, 0, 0)
    Wc = y_ce[4]
    target = (1 - e * e) * Wc
    started = ca.cumsum(cross_c) >= 1
    first_f = _first(started * (after[4, :] >= target))
    found_f = ca.sum2(first_f)
    lo_f = ca.sum2(first_f * first_c) * theta_c
    _, y_fe = _locate_function(True)(before @ first_f.T, hs @ first_f.T, c, lo_f, Wc, target)
    y_fe = ca.if_else(e * e > 0, y_fe, y_ce)  # e = 0: the impact ends where compression does
    y_A = ca.if_else(found_f, y_fe, Y[:, N_STEPS])
    Pit, P, Ef, Wc_all, stuck, reached, cone = _finish_function()(
        y_A, found_c, ca.if_else(found_c, Wc, 0), found_f, c, e
    )
    Pi = T @ Pit + n * P
    s0 = _norm(x0[0:2])
    # u_t reaches zero in the steps (where the slip then resumes by itself, or
    # stays at roundoff) or at the end of the straight slip after them
    speeds2 = Y[0, :] ** 2 + Y[1, :] ** 2
    before_end = 1 - ca.horzcat(0, ca.cumsum(first_f))  # the states up to the end's step
    speeds2 = ca.if_else(before_end, speeds2, ca.inf)
    reached = ca.logic_or(reached, ca.mmin(speeds2) <= (STICK_TOL * s0) ** 2)
    first = ca.if_else(s0 > 0, SLIP, ca.if_else(cone, STICK, SLIP))
    second = ca.if_else((s0 > 0) * reached, ca.if_else(cone, STICK, REVERSAL), NONE)
    modes = ca.vertcat(first, second, NONE)
    return ca.Function(
        "frictional_impulse",
        [K, um, n, e, mu],
        [Pi, Ef, Wc_all, modes, stuck],
        ["K", "u_minus", "n", "e", "mu"],
        ["Pi", "Ef", "Wc", "modes", "stuck"],
    )
