"""The apparent restitution of the clipped Kelvin-Voigt contact (issue 22).

One compliant contact, reduced to its normal direction: the penetration
delta of a body of effective mass m_eff = 1/(n^T K n) (K the collision
matrix at the contact point, the impact's Eq. (I.5)) obeys

    m_eff delta'' + c delta' + k delta = 0,   delta(0) = 0,  delta'(0) = v0 > 0,

while the contact force F = k delta + c delta' is positive.  The law is
*clipped*, F_n = max(0, F): the bodies separate when F returns to zero, which
happens while delta is still positive (the dashpot would pull otherwise).
With omega_n = sqrt(k/m_eff) and zeta = c/(2 sqrt(k m_eff)), F = -m_eff delta'',
so separation is where the acceleration vanishes; the apparent coefficient of
restitution is e = -delta'(t_s)/v0, after which the bodies move apart freely
(F stays negative until delta = 0: d F/dt = k delta' < 0 in free flight).

:func:`restitution_derivation` derives, for each regime, the motion, the
separation instant and e, and proves what the runtime relies on:

- under-damped (zeta = cos beta < 1): delta = v0 exp(-zeta omega_n t)
  sin(omega_d t)/omega_d, F proportional to sin(2 beta - omega_d t), so
  omega_d t_s = 2 beta (the first zero: 0 < 2 beta < pi);
- over-damped (zeta = cosh u > 1): the roots are -omega_n exp(-+u) and
  log F-ratio is linear in t: one zero, omega_n t_s = 2 u/sinh u;
- critically damped: the limit u -> 0, delta = v0 t exp(-omega_n t),
  omega_n t_s = 2.

In every regime omega_n t_s = 2 G(zeta) and e = exp(-zeta omega_n t_s) =
exp(-2 zeta G(zeta)) with G = arccos(zeta)/sqrt(1 - zeta^2), 1,
arccosh(zeta)/sqrt(zeta^2 - 1).  G is continuous (and differentiable) at
zeta = 1, e(0) = 1, e ~ 1/(4 zeta^2) -> 0 as zeta -> oo, and e decreases
strictly (d(-log e)/d zeta = (2 beta - sin 2 beta)/sin^3 beta and
(sinh 2u - 2u)/sinh^3 u, both positive).

The emitted functions (``compliant_restitution``: zeta -> e, de/dzeta;
``compliant_contact_duration``: zeta, omega_n -> t_s) evaluate G by a
numerically stable arrangement: arccos over sqrt((1 - zeta)(1 + zeta)) below
1, log1p over sqrt((zeta - 1)(zeta + 1)) above, and within |zeta - 1| < 1/50
the Taylor polynomial of G at 1 (coefficients from the linear ODE
(1 - zeta^2) G' = zeta G - 1 that both pieces satisfy), whose truncation
error is bounded below 1e-20.  The inverse zeta(e) has no closed form: the
runtime solves e(zeta) = e (docking.phases.compliant_restitution).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import sympy as sp
from sympy.codegen.cfunctions import log1p

from derive.closed_form import Block, ClosedForm, Port
from derive.registry import register

#: The derivation's symbols (time, natural frequency, approach speed).
t = sp.Symbol("t", positive=True)
omega_n = sp.Symbol("omega_n", positive=True)
v0 = sp.Symbol("v0", positive=True)
#: The damping ratio as the emitted functions take it (any real; the runtime checks >= 0).
zeta = sp.Symbol("zeta", real=True)
#: Parameters of the two regimes: zeta = cos(beta), zeta = cosh(u).
beta = sp.Symbol("beta", positive=True)
u = sp.Symbol("u", positive=True)

#: Half-width of the interval around zeta = 1 where G is its Taylor polynomial.
SERIES_RADIUS = sp.Rational(1, 50)
#: Degree of that polynomial (its truncation error is bounded in :func:`series_coefficients`).
SERIES_DEGREE = 12


@dataclass(frozen=True)
class Regime:
    """One damping regime: the motion, the separation and the restitution.

    ``delta`` is the penetration (in t, omega_n, v0 and zeta), ``tau`` =
    omega_n t_s and ``e`` the apparent restitution, both in zeta; ``domain``
    is the interval of zeta the expressions hold on (None: zeta = 1)."""

    name: str
    delta: sp.Expr
    tau: sp.Expr
    e: sp.Expr
    domain: sp.Interval | None


@dataclass(frozen=True)
class RestitutionDerivation:
    """The three regimes, G(zeta) in each, and the proven limits."""

    under: Regime
    critical: Regime
    over: Regime
    #: G in each regime (omega_n t_s = 2 G, e = exp(-2 zeta G)).
    G_under: sp.Expr
    G_over: sp.Expr
    #: d(-log e)/d zeta in each regime's parameter (beta, u): positive.
    slope_under: sp.Expr
    slope_over: sp.Expr
    #: lim_{zeta -> 1} of d(-log e)/dzeta, equal from both sides.
    slope_at_one: sp.Expr

    @property
    def regimes(self) -> tuple[Regime, Regime, Regime]:
        return (self.under, self.critical, self.over)


def _zero(expr: sp.Expr) -> bool:
    return sp.simplify(expr) == 0


def _check(ok: bool, what: str) -> None:
    if not ok:
        raise AssertionError(f"compliant restitution: {what}")


def ode_residual(delta: sp.Expr, z: sp.Expr) -> sp.Expr:
    """delta'' + 2 zeta omega_n delta' + omega_n^2 delta (the equation of motion
    divided by m_eff: c/m_eff = 2 zeta omega_n, k/m_eff = omega_n^2)."""
    return delta.diff(t, 2) + 2 * z * omega_n * delta.diff(t) + omega_n**2 * delta


def force_per_mass(delta: sp.Expr, z: sp.Expr) -> sp.Expr:
    """(k delta + c delta')/m_eff, the unclipped contact force over m_eff."""
    return omega_n**2 * delta + 2 * z * omega_n * delta.diff(t)


def _two_root_motion(l1: sp.Expr, l2: sp.Expr) -> sp.Expr:
    """C1 exp(l1 t) + C2 exp(l2 t) with delta(0) = 0, delta'(0) = v0."""
    C1, C2 = sp.symbols("C1 C2")
    sol = sp.solve([C1 + C2, l1 * C1 + l2 * C2 - v0], [C1, C2], dict=True)[0]
    return sol[C1] * sp.exp(l1 * t) + sol[C2] * sp.exp(l2 * t)


def _characteristic_roots() -> list[sp.Expr]:
    lam = sp.Symbol("lambda")
    return sp.solve(lam**2 + 2 * zeta * omega_n * lam + omega_n**2, lam)


def _under_damped() -> tuple[Regime, sp.Expr, sp.Expr]:
    """zeta = cos(beta), 0 < beta < pi/2: complex roots omega_n(-zeta +- i s)."""
    z, s = sp.cos(beta), sp.sin(beta)
    wd = omega_n * s
    roots = [omega_n * (-z + sp.I * s), omega_n * (-z - sp.I * s)]
    for r in roots:  # they solve the characteristic equation at zeta = cos(beta)
        _check(_zero(sp.expand(r**2 + 2 * z * omega_n * r + omega_n**2)), "under-damped roots")
    # exp(l t) with Euler's formula, e^{-zeta omega_n t} (cos + i sin)(omega_d t)
    decay = sp.exp(-z * omega_n * t)
    euler = {
        sp.exp(roots[0] * t): decay * (sp.cos(wd * t) + sp.I * sp.sin(wd * t)),
        sp.exp(roots[1] * t): decay * (sp.cos(wd * t) - sp.I * sp.sin(wd * t)),
    }
    for k, v in euler.items():
        _check(_zero(sp.expand(k, complex=True) - v), "Euler's formula")
    general = _two_root_motion(*roots).xreplace(euler)
    delta = v0 * decay * sp.sin(wd * t) / wd
    _check(_zero(sp.expand(general - delta)), "under-damped motion")
    _check(_zero(sp.expand(ode_residual(delta, z) / decay)), "under-damped ODE")
    # F/m_eff = v0 omega_n e^{-zeta omega_n t} sin(2 beta - omega_d t) / sin(beta):
    # positive from t = 0 until omega_d t = 2 beta < pi, its first zero.
    theta = sp.Symbol("theta", positive=True)
    shape = sp.expand(force_per_mass(delta, z) * s / (v0 * omega_n * decay)).xreplace(
        {t: theta / wd}
    )
    _check(_zero(sp.expand(sp.expand_trig(shape - sp.sin(2 * beta - theta)))), "under-damped force")
    ts = 2 * beta / wd
    e = sp.simplify(-delta.diff(t).xreplace({t: ts}) / v0)
    _check(_zero(sp.expand_trig(e - sp.exp(-z * omega_n * ts))), "under-damped e")
    _check(sp.sin(2 * beta).xreplace({beta: sp.pi / 5}) > 0, "delta > 0 at separation")
    # In zeta: beta = arccos(zeta), sin(beta) = sqrt(1 - zeta^2).
    G = sp.acos(zeta) / sp.sqrt(1 - zeta**2)
    _check(_zero((ts * omega_n / 2 - G.xreplace({zeta: z})).xreplace({beta: sp.pi / 7})), "G")
    back = {sp.cos(beta): zeta, sp.sin(beta): sp.sqrt(1 - zeta**2), beta: sp.acos(zeta)}
    regime = Regime(
        "under-damped",
        delta.xreplace(back),
        2 * G,
        sp.exp(-2 * zeta * G),
        sp.Interval.open(0, 1),
    )
    # d(-log e)/d zeta = (d/dbeta 2 beta cot beta)/(d zeta/d beta)
    g = 2 * beta * z / s
    slope = sp.simplify(g.diff(beta) / z.diff(beta))
    _check(
        _zero(sp.expand_trig(slope - (2 * beta - sp.sin(2 * beta)) / s**3)), "under-damped slope"
    )
    return regime, G, slope


def _over_damped() -> tuple[Regime, sp.Expr, sp.Expr, sp.Expr]:
    """zeta = cosh(u), u > 0: real roots -omega_n e^{-u}, -omega_n e^{u}."""
    z, q = sp.cosh(u), sp.sinh(u)
    a, b = sp.exp(-u), sp.exp(u)
    roots = [-omega_n * a, -omega_n * b]
    for r in roots:
        residual = (r**2 + 2 * z * omega_n * r + omega_n**2).rewrite(sp.exp)
        _check(_zero(sp.expand(residual)), "over-damped roots")
    delta = _two_root_motion(*roots)
    _check(_zero(sp.expand(ode_residual(delta, z).rewrite(sp.exp))), "over-damped ODE")
    # F/m_eff = -delta'' is positive while b^2 e^{-omega_n b t} > a^2 e^{-omega_n a t}:
    # the log of their ratio is linear in t (slope omega_n (a - b) < 0), one zero.
    F = sp.expand(force_per_mass(delta, z).rewrite(sp.exp))
    _check(_zero(F + delta.diff(t, 2)), "F = -m_eff delta''")
    log_ratio = 2 * sp.log(b / a) - omega_n * (b - a) * t
    pair = b**2 * sp.exp(-omega_n * b * t) - a**2 * sp.exp(-omega_n * a * t)
    _check(_zero(sp.expand(F - v0 * omega_n * pair / (b - a))), "over-damped force")
    (ts,) = sp.solve(log_ratio, t)
    ts = sp.simplify(ts.rewrite(sp.sinh))
    _check(_zero(ts - 2 * u / (omega_n * q)), "over-damped separation")
    # At t_s, e^{-omega_n b t} = (a/b)^2 e^{-omega_n a t} (F = 0): e = (a/b) e^{-omega_n a t_s}.
    Ea, Eb = sp.symbols("E_a E_b", positive=True)
    rate = delta.diff(t).xreplace({sp.exp(-omega_n * a * t): Ea, sp.exp(-omega_n * b * t): Eb})
    _check(not rate.has(t), "delta' in E_a, E_b")
    e = -rate.xreplace({Eb: (a / b) ** 2 * Ea}) / v0
    _check(_zero(e - a / b * Ea), "over-damped e")
    _check(_zero((sp.log(b**2 / a**2) - omega_n * (b - a) * ts).rewrite(sp.exp)), "F(t_s) = 0")
    gap = -2 * u - omega_n * a * ts + z * omega_n * ts
    _check(_zero(gap.rewrite(sp.exp)), "over-damped e = exp(-zeta omega_n t_s)")
    G = sp.acosh(zeta) / sp.sqrt(zeta**2 - 1)
    _check(_zero((ts * omega_n / 2 - G.xreplace({zeta: z})).xreplace({u: sp.Rational(3, 2)})), "G")
    # delta in zeta: a, b = zeta -+ sqrt(zeta^2 - 1)
    Q = sp.Symbol("Q", positive=True)
    delta_q = (
        v0
        * (sp.exp(-omega_n * (zeta - Q) * t) - sp.exp(-omega_n * (zeta + Q) * t))
        / (2 * omega_n * Q)
    )
    _check(_zero(delta_q.xreplace({Q: q, zeta: z}).rewrite(sp.exp) - delta), "delta in zeta")
    qz = sp.sqrt(zeta**2 - 1)
    delta_z = delta_q.xreplace({Q: qz})
    regime = Regime(
        "over-damped",
        delta_z,
        2 * sp.log(zeta + qz) / qz,
        sp.exp(-2 * zeta * sp.log(zeta + qz) / qz),
        sp.Interval.open(1, sp.oo),
    )
    g = 2 * u * z / q
    slope = sp.simplify(g.diff(u) / z.diff(u))
    _check(_zero((slope - (sp.sinh(2 * u) - 2 * u) / q**3).rewrite(sp.exp)), "over-damped slope")
    return regime, G, slope, delta


def _critical(over_delta: sp.Expr) -> Regime:
    """zeta = 1: the limit u -> 0 of the over-damped motion."""
    delta = sp.limit(over_delta, u, 0)
    _check(_zero(delta - v0 * t * sp.exp(-omega_n * t)), "critical motion")
    _check(_zero(ode_residual(delta, 1)), "critical ODE")
    F = sp.factor(force_per_mass(delta, 1))
    _check(_zero(F - v0 * omega_n * sp.exp(-omega_n * t) * (2 - omega_n * t)), "critical force")
    (ts,) = sp.solve(F, t)
    e = sp.simplify(-delta.diff(t).xreplace({t: ts}) / v0)
    _check(_zero(e - sp.exp(-omega_n * ts)), "critical e")
    return Regime("critically damped", delta, sp.simplify(omega_n * ts), e, None)


@functools.cache
def restitution_derivation() -> RestitutionDerivation:
    """The three regimes, each derived and checked (see the module docstring)."""
    roots = _characteristic_roots()
    _check(len(roots) == 2, "two characteristic roots")
    under, G_u, slope_u = _under_damped()
    over, G_o, slope_o, over_delta = _over_damped()
    critical = _critical(over_delta)
    one = sp.Integer(1)
    # Continuity at zeta = 1 of G (so of t_s and e) and of d(-log e)/dzeta.
    _check(sp.limit(G_u, zeta, 1, "-") == one, "G continuous at 1 (below)")
    _check(sp.limit(G_o, zeta, 1, "+") == one, "G continuous at 1 (above)")
    _check(critical.tau == 2 and critical.e == sp.exp(-2), "critical tau, e")
    s_u = sp.limit(slope_u, beta, 0, "+")
    s_o = sp.limit(slope_o, u, 0, "+")
    _check(s_u == s_o == sp.Rational(4, 3), "d(-log e)/dzeta continuous at 1")
    # e(0) = 1 (no damping: tau = pi, the half period) and e -> 0, e ~ 1/(4 zeta^2).
    _check(under.e.xreplace({zeta: 0}) == 1 and under.tau.xreplace({zeta: 0}) == sp.pi, "e(0)")
    _check(sp.limit(over.e, zeta, sp.oo) == 0, "e -> 0")
    _check(sp.limit(over.e * 4 * zeta**2, zeta, sp.oo) == 1, "e ~ 1/(4 zeta^2)")
    # Monotone: 2 beta - sin 2 beta and sinh 2u - 2u vanish at 0 and grow
    # (derivatives 2 - 2 cos 2 beta >= 0, 2 cosh 2u - 2 >= 0, zero only at 0).
    x = sp.Symbol("x", positive=True)
    for h, dh in ((x - sp.sin(x), 1 - sp.cos(x)), (sp.sinh(x) - x, sp.cosh(x) - 1)):
        _check(h.xreplace({x: 0}) == 0 and _zero(h.diff(x) - dh), "monotonicity lemma")
    _check(sp.minimum(1 - sp.cos(x), x, sp.Interval(0, 2 * sp.pi)) == 0, "1 - cos x >= 0")
    _check(sp.minimum(sp.cosh(x) - 1, x, sp.Interval(0, sp.oo)) == 0, "cosh x - 1 >= 0")
    # Both pieces of G solve (1 - zeta^2) G' = zeta G - 1 (the series below).
    y = sp.Symbol("y", positive=True)  # zeta = 1 + y > 1 for the over-damped piece
    for G, at in ((G_u, {}), (G_o, {zeta: 1 + y})):
        ode = (1 - zeta**2) * G.diff(zeta) - zeta * G + 1
        _check(_zero(ode.xreplace(at)), "the ODE of G")
    return RestitutionDerivation(under, critical, over, G_u, G_o, slope_u, slope_o, s_u)


@functools.cache
def series_coefficients(degree: int = SERIES_DEGREE) -> tuple[sp.Rational, ...]:
    """a_k of G(zeta) = sum a_k (zeta - 1)^k, k = 0..degree.

    Substituting the series into (1 - zeta^2) G' = zeta G - 1, with
    1 - zeta^2 = -x (2 + x), zeta = 1 + x, x = zeta - 1: the x^0 term gives
    a_0 = 1 and the x^k term -(2k + 1) a_k = k a_{k-1}.  So
    |a_k| <= |a_{k-1}|/2 and the truncation error after ``degree`` is at most
    |a_{degree+1}| r^{degree+1}/(1 - r/2) for |x| <= r (checked below 1e-20
    at r = :data:`SERIES_RADIUS`; that of the derivative likewise)."""
    x = sp.Symbol("x")
    a = [sp.Integer(1)]
    for k in range(1, degree + 2):
        a.append(-sp.Rational(k, 2 * k + 1) * a[-1])
    poly = sum((c * x**k for k, c in enumerate(a)), sp.Integer(0))
    ode = sp.expand(-x * (2 + x) * poly.diff(x) - (1 + x) * poly + 1)
    # Only the truncation remains: terms of degree >= degree + 2.
    _check(all(ode.coeff(x, k) == 0 for k in range(degree + 2)), "series recurrence")
    r = SERIES_RADIUS
    bound = abs(a[degree + 1]) * r ** (degree + 1) / (1 - r / 2)
    dbound = (degree + 1) * abs(a[degree + 1]) * r**degree / (1 - r) ** 2
    _check(bound < sp.Rational(1, 10**20) and dbound < sp.Rational(1, 10**17), "truncation")
    return tuple(a[: degree + 1])


def _horner(coeffs, x: sp.Expr) -> sp.Expr:
    out = coeffs[-1]
    for c in reversed(coeffs[:-1]):
        out = c + sp.Mul(x, out, evaluate=False)  # not distributed: Horner in x
    return out


def _stable_G() -> tuple[sp.Expr, sp.Expr]:
    """G and H = -G' for floating point: no cancellation anywhere.

    Below 1, 1 - zeta^2 = (1 - zeta)(1 + zeta) is exact where it is small;
    above, arccosh(zeta) = log1p(zeta - 1 + sqrt((zeta - 1)(zeta + 1))) keeps
    its relative accuracy as zeta -> 1, and (1 - zeta G)/(1 - zeta^2), which
    cancels there, is the derivative of the Taylor polynomial near 1."""
    d = restitution_derivation()
    x = zeta - 1
    a = series_coefficients()
    poly = _horner(list(a), x)
    dpoly = _horner([k * c for k, c in enumerate(a)][1:], x)
    below = sp.acos(zeta) / sp.sqrt((1 - zeta) * (1 + zeta))
    root = sp.sqrt((zeta - 1) * (zeta + 1))
    above = log1p(zeta - 1 + root) / root
    # The stable pieces equal the derived ones (log1p(y) = log(1 + y), arccosh = log).
    for point in (sp.Rational(1, 3), sp.Rational(5, 2)):
        exact = (d.G_under if point < 1 else d.G_over).xreplace({zeta: point})
        stable = (below if point < 1 else above).xreplace({zeta: point})
        _check(abs(sp.N(stable.rewrite(sp.log) - exact, 40)) < 1e-35, "stable G")
    _check(_zero(sp.expand(log1p(x).rewrite(sp.log) - sp.log(1 + x))), "log1p")
    as_log = sp.log(zeta + sp.sqrt(zeta - 1) * sp.sqrt(zeta + 1))
    _check(_zero(sp.acosh(zeta).rewrite(sp.log) - as_log), "acosh")
    near = sp.Abs(x) < SERIES_RADIUS
    G = sp.Piecewise((poly, near), (below, zeta < 1), (above, True))
    return G, sp.Piecewise((-dpoly, near), ((1 - zeta * _G) / ((1 - zeta) * (1 + zeta)), True))


_G = sp.Symbol("G", real=True)
_H = sp.Symbol("H", real=True)
_ZETA = Port("zeta", sp.Matrix([zeta]), "damping ratio c/(2 sqrt(k m_eff)), >= 0 [1]", r"\zeta")


def _blocks(paper: bool) -> list[Block]:
    if paper:
        d = restitution_derivation()
        G = sp.Piecewise((d.G_under, zeta < 1), (d.G_over, zeta > 1), (1, True))
        H = sp.Piecewise(
            ((1 - zeta * _G) / (1 - zeta**2), sp.Ne(zeta, 1)), (sp.Rational(1, 3), True)
        )
    else:
        G, H = _stable_G()
    return [
        Block("G", sp.Matrix([_G]), sp.Matrix([G]), "half the contact duration times omega_n"),
        Block("H", sp.Matrix([_H]), sp.Matrix([H]), "minus the derivative of G in zeta"),
    ]


@register("compliant_restitution")
def compliant_restitution() -> ClosedForm:
    """e(zeta) = exp(-2 zeta G(zeta)) and its derivative (for the inverse's Newton steps)."""
    e = sp.exp(-2 * zeta * _G)
    return ClosedForm(
        name="compliant_restitution",
        module=__name__,
        summary=(
            "Apparent coefficient of restitution of the clipped Kelvin-Voigt contact "
            "from its damping ratio"
        ),
        inputs=[_ZETA],
        outputs=[
            Port("e", sp.Matrix([e]), "apparent coefficient of restitution [1]", "e"),
            Port(
                "de_dzeta",
                sp.Matrix([-2 * e * (_G - zeta * _H)]),
                "derivative of e in zeta [1]",
                r"\frac{de}{d\zeta}",
            ),
        ],
        blocks=_blocks(paper=True),
        numeric_blocks=_blocks(paper=False),
    )


@register("compliant_contact_duration")
def compliant_contact_duration() -> ClosedForm:
    """t_s = 2 G(zeta)/omega_n, the duration of the clipped contact."""
    return ClosedForm(
        name="compliant_contact_duration",
        module=__name__,
        summary=(
            "Duration of the clipped Kelvin-Voigt contact, first touch to force-zero separation"
        ),
        inputs=[
            _ZETA,
            Port(
                "omega_n",
                sp.Matrix([omega_n]),
                "natural frequency sqrt(k/m_eff) [1/s]",
                r"\omega_{n}",
            ),
        ],
        outputs=[Port("t_s", sp.Matrix([2 * _G / omega_n]), "contact duration [s]", "t_{s}")],
        blocks=_blocks(paper=True)[:1],
        numeric_blocks=_blocks(paper=False)[:1],
    )
