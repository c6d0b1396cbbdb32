"""Stronge's energetic restitution in normal-impulse space, and the planar
closed forms of every impact mode (issue 21).

:func:`energetic_end` integrates a normal velocity that is affine in the
normal impulse: the work W(P) = int u_n dP, the end of compression u_n = 0
and the end of the impact W(P_f) = (1 - e^2) W_c, all solved by sympy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from derive.zero import zero_modulo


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


# --------------------------------------------------------------------------
# Planar impact: every mode Stronge lists, in closed form

#: The modes, in the order of the derivation document.
MODES = (
    "slide",
    "stick-compression",
    "stick-restitution",
    "reverse-compression",
    "reverse-restitution",
)


@dataclass(frozen=True)
class Segment:
    """One piece of the impulse-space path, u affine in P_n from ``start``.

    ``law`` is "slip" (in direction ``s`` = +-1 of u_t: dP_t/dP_n = -mu s) or
    "stick" (u_t = 0: dP_t/dP_n = -alpha/beta); ``rate`` is (du_t/dP_n, du_n/dP_n),
    named symbols whose values are in :attr:`PlanarMode.definitions`."""

    law: str
    s: sp.Expr
    dPt: sp.Expr
    rate: tuple[sp.Expr, sp.Expr]
    start: sp.Expr
    ut: sp.Expr  # u_t(P_n) on the segment
    un: sp.Expr  # u_n(P_n) on the segment


@dataclass(frozen=True)
class PlanarMode:
    """The closed form of one mode of the planar impact.

    ``definitions``: named intermediates (symbol, value), in order, each in
    terms of the inputs and the ones before; ``conditions``: relationals (and
    ``Or``/``And``) that together say when the impact takes this mode, under
    the documented assumption that the normal rate of each segment is
    positive (``k_1 > 0``, ``k_2 > 0`` are among them); ``P_c``/``W_c``: end of
    compression and its work; ``P_f``: the total normal impulse; ``P_t``: the
    tangential impulse on m; ``u_t``/``u_n``: the relative velocity after
    impact; ``friction_loss``: mu int |u_t| dP_n."""

    name: str
    definitions: tuple[tuple[sp.Symbol, sp.Expr], ...]
    conditions: tuple
    P_c: sp.Expr
    W_c: sp.Expr
    P_f: sp.Expr
    P_t: sp.Expr
    u_t: sp.Expr
    u_n: sp.Expr
    friction_loss: sp.Expr
    segments: tuple[Segment, ...]
    compression_segment: int  #: the segment on which compression ends
    point: dict = field(default_factory=dict, compare=False)

    def expand(self, expr):
        """``expr`` with the definitions substituted back (latest first)."""
        for sym, value in reversed(self.definitions):
            expr = expr.xreplace({sym: value})
        return expr


@dataclass
class PlanarModes:
    """The planar closed forms: K = [[beta, alpha], [alpha, kappa]] in (t, n)
    coordinates (t along the first slip, sigma = sign(u_t^-) its sign), the
    approach u_t = u_t^-, u_n = u_n^- < 0, the restitution e and friction mu."""

    beta: sp.Symbol
    alpha: sp.Symbol
    kappa: sp.Symbol
    ut: sp.Symbol
    un: sp.Symbol
    e: sp.Symbol
    mu: sp.Symbol
    sigma: sp.Symbol
    P: sp.Symbol
    modes: dict[str, PlanarMode]

    @property
    def K(self) -> sp.Matrix:
        return sp.Matrix([[self.beta, self.alpha], [self.alpha, self.kappa]])

    def holds(self, name: str, point: dict) -> bool:
        """Whether mode ``name``'s conditions hold at a numeric ``point``."""
        mo = self.modes[name]
        return all(bool(mo.expand(c).xreplace(point)) for c in mo.conditions)

    def evaluate(self, name: str, point: dict) -> dict[str, float]:
        """The mode's results at a numeric point (floats)."""
        mo = self.modes[name]
        keys = ("P_c", "W_c", "P_f", "P_t", "u_t", "u_n", "friction_loss")
        return {k: float(sp.N(mo.expand(getattr(mo, k)).xreplace(point), 30)) for k in keys}

    def verify(self, name: str) -> list[str]:
        """Independent checks of one mode (an empty list when all pass):

        - on each segment du/dP_n = K (dP_t/dP_n, 1) with its friction law, u
          continuous where a segment starts, u_t = 0 there;
        - u_n(P_c) = 0 and W(P_f) = (1 - e^2) W_c, W = int u_n dP_n;
        - u^+ = u^- + K (P_t, P_f), and the friction loss is the kinetic energy
          lost, -(u^- . P + 1/2 P . K P), less (1 - e^2)|W_c|;
        - at the mode's point its conditions hold and no other mode's do.
        """
        mo, P, sigma = self.modes[name], self.P, self.sigma
        bad: list[str] = []

        def zero(x, what: str) -> None:
            # Exactly, in the ring of the symbols and of sqrt(beta) with
            # sigma^2 = 1 and sqrt(beta)^2 = beta; simplify only if that fails.
            x = mo.expand(x)
            if zero_modulo([x], [sigma**2 - 1]):
                return
            x = _sig(sp.together(x), sigma)
            if x != 0 and _sig(sp.simplify(x), sigma) != 0:
                bad.append(f"{name}: {what}")

        segs = mo.segments
        for k, seg in enumerate(segs):
            rate = self.K * sp.Matrix([seg.dPt, 1])
            zero(sp.diff(seg.ut, P) - rate[0], f"segment {k}: du_t/dP_n")
            zero(sp.diff(seg.un, P) - rate[1], f"segment {k}: du_n/dP_n")
            if seg.law == "slip":
                zero(seg.dPt + self.mu * seg.s, f"segment {k}: Coulomb slip law")
            else:
                zero(seg.ut, f"segment {k}: sticks")
            if k:
                prev = segs[k - 1]
                zero(prev.ut.xreplace({P: seg.start}), f"segment {k}: u_t = 0 at its start")
                zero((prev.un - seg.un).xreplace({P: seg.start}), f"segment {k}: u_n continuous")
        zero(segs[0].ut.xreplace({P: 0}) - self.ut, "u_t(0) = u_t^-")
        zero(segs[0].un.xreplace({P: 0}) - self.un, "u_n(0) = u_n^-")
        kc = mo.compression_segment
        zero(segs[kc].un.xreplace({P: mo.P_c}), "u_n(P_c) = 0")
        zero(_work(segs, mo.P_c, kc, P) - mo.W_c, "W_c = W(P_c)")
        W = _work(segs, mo.P_f, len(segs) - 1, P)
        zero(W - (1 - self.e**2) * mo.W_c, "W(P_f) = (1 - e^2) W_c")
        Pv = sp.Matrix([mo.P_t, mo.P_f])
        u0 = sp.Matrix([self.ut, self.un])
        after = u0 + self.K * Pv
        zero(after[0] - mo.u_t, "u_t^+ = u_t^- + (K P)_t")
        zero(after[1] - mo.u_n, "u_n^+ = u_n^- + (K P)_n")
        zero(segs[-1].ut.xreplace({P: mo.P_f}) - mo.u_t, "u_t^+ is the path's end")
        loss = -(u0.dot(Pv) + (Pv.T * self.K * Pv)[0, 0] / 2)
        zero(loss + (1 - self.e**2) * mo.W_c - mo.friction_loss, "energy balance")
        if not mo.point or not self.holds(name, mo.point):
            bad.append(f"{name}: its conditions do not hold at its point")
        for other in self.modes:
            if other != name and mo.point and self.holds(other, mo.point):
                bad.append(f"{name}: {other}'s conditions hold at {name}'s point too")
        return bad


def _sig(expr, sigma):
    """Reduce powers of the slip sign: sigma^2 = 1."""
    expr = sp.expand(expr)
    return expr.replace(
        lambda x: x.is_Pow and x.base == sigma and x.exp.is_Integer,
        lambda x: sigma ** (x.exp % 2),
    )


def _work(segs, upto, k: int, P) -> sp.Expr:
    """W(upto) = int_0^upto u_n dP_n along the segments, ``upto`` on segment k."""
    total = sp.Integer(0)
    for j in range(k):
        total += sp.integrate(segs[j].un, (P, segs[j].start, segs[j + 1].start))
    return total + sp.integrate(segs[k].un, (P, segs[k].start, upto))


def _segment(law, s, start, ut0, un0, rate, K, mu, P) -> tuple[Segment, tuple]:
    """Integrate du/dP_n = (a, k) from ``start`` (a, k the named ``rate``), and
    the values of a, k from K and the friction law."""
    beta, alpha = K[0, 0], K[0, 1]
    dPt = -mu * s if law == "slip" else -alpha / beta
    value = K * sp.Matrix([dPt, 1])
    Q = sp.Dummy("Q")
    a, k = rate
    ut = ut0 + sp.integrate(a, (Q, start, P))
    un = un0 + sp.integrate(k, (Q, start, P))
    seg = Segment(law, s, dPt, rate, start, ut, un)
    return seg, ((a, value[0]), (k, value[1]))


def _root_beyond(equation, P, after, point, expand) -> sp.Expr:
    """The root of ``equation`` (quadratic in P) beyond ``after`` at ``point``."""
    roots = sp.solve(equation, P)
    good = [r for r in roots if bool(sp.N(expand(r - after).xreplace(point)) > 0)]
    if len(good) != 1:
        raise AssertionError(f"not one root beyond {after}: {roots}")
    return good[0]


def _mode(name: str, sy: dict, point: dict) -> PlanarMode:
    """Integrate the path of mode ``name`` and solve for its ends."""
    beta, alpha, kappa = sy["beta"], sy["alpha"], sy["kappa"]
    ut, un, e, mu, sigma, P = (sy[k] for k in ("ut", "un", "e", "mu", "sigma", "P"))
    K = sp.Matrix([[beta, alpha], [alpha, kappa]])
    defs: list[tuple[sp.Symbol, sp.Expr]] = []

    def name_(sym: str, value) -> sp.Symbol:
        s_ = sp.Symbol(sym, real=True)
        defs.append((s_, sp.factor(_sig(value, sigma))))
        return s_

    def expand(x):
        for s_, v in reversed(defs):
            x = x.xreplace({s_: v})
        return x

    rate1 = (sp.Symbol("a_1", real=True), sp.Symbol("k_1", real=True))
    first, values = _segment("slip", sigma, sp.Integer(0), ut, un, rate1, K, mu, P)
    for s_, v in values:
        name_(str(s_), v)
    a1, k1 = rate1
    # Sliding throughout: compression ends at u_n = 0, the impact at W = (1 - e^2) W_c.
    Pc1 = name_("P_c1", sp.solve(first.un, P)[0])
    Wc1 = sp.factor(_work([first], Pc1, 0, P).xreplace({Pc1: -un / k1}))
    Pf1 = name_(
        "P_f1", _root_beyond(_work([first], P, 0, P) - (1 - e**2) * Wc1, P, Pc1, point, expand)
    )
    reach = sigma * a1 < 0  # the slip slows down: u_t reaches zero at P_s
    rates = [k1 > 0]
    if name == "slide":
        Ps = name_("P_s", sp.solve(first.ut, P)[0])
        segs, Pc, Wc, Pf, kc = (first,), Pc1, Wc1, Pf1, 0
        conditions = (*rates, sp.Or(sp.Not(reach), Ps >= Pf1))
    else:
        Ps = name_("P_s", sp.solve(first.ut, P)[0])
        uns = name_("u_ns", first.un.xreplace({P: Ps}))
        Ws = name_("W_s", _work([first], Ps, 0, P))
        law, s2 = ("stick", sp.Integer(0)) if name.startswith("stick") else ("slip", -sigma)
        rate2 = (sp.Symbol("a_2", real=True), sp.Symbol("k_2", real=True))
        second, values = _segment(law, s2, Ps, sp.Integer(0), uns, rate2, K, mu, P)
        for s_, v in values:
            if law == "stick" and s_ == rate2[0]:
                if sp.simplify(v) != 0:
                    raise AssertionError("sticking: du_t/dP_n is not zero")
                second = Segment(law, s2, second.dPt, (0, rate2[1]), Ps, sp.Integer(0), second.un)
                continue
            name_(str(s_), v)
        segs = (first, second)
        k2 = rate2[1]
        rates.append(k2 > 0)
        friction = sp.Abs(alpha) <= mu * beta if law == "stick" else sigma * alpha + mu * beta < 0
        if name.endswith("compression"):
            Pc, kc = name_("P_c", sp.solve(second.un, P)[0]), 1
            where = Ps < Pc1
        else:
            Pc, kc = Pc1, 0
            where = sp.And(Ps >= Pc1, Ps < Pf1)
        if kc == 1:  # W_s and the work of the second segment up to P_c
            Pc_value = defs[-1][1]
            Wc = name_("W_c", Ws + sp.integrate(second.un, (P, Ps, Pc_value)))
        else:
            Wc = name_("W_c", Wc1)
        Wrest = Ws + sp.integrate(second.un, (P, Ps, P))
        beyond = Pc if kc == 1 else Ps
        Pf = name_("P_f", _root_beyond(Wrest - (1 - e**2) * Wc, P, beyond, point, expand))
        conditions = (*rates, reach, friction, where)
    last = segs[-1]
    Pt = sp.Integer(0)
    loss = sp.Integer(0)
    for k, seg in enumerate(segs):
        end = segs[k + 1].start if k + 1 < len(segs) else Pf
        Pt += sp.integrate(seg.dPt, (P, seg.start, end))
        if seg.law == "slip":  # |u_t| = s u_t while slipping in direction s
            loss += mu * sp.integrate(seg.s * seg.ut, (P, seg.start, end))
    tidy = lambda x: sp.factor(_sig(x, sigma))  # noqa: E731
    return PlanarMode(
        name=name,
        definitions=tuple(defs),
        conditions=tuple(conditions),
        P_c=Pc,
        W_c=Wc,
        P_f=Pf,
        P_t=tidy(Pt),
        u_t=tidy(last.ut.xreplace({P: Pf})),
        u_n=sp.simplify(last.un.xreplace({P: Pf}).xreplace(dict(defs[-1:]))),
        friction_loss=tidy(loss),
        segments=segs,
        compression_segment=kc,
        point=point,
    )


#: A point (numbers for every symbol) where each mode applies; K is positive definite.
_POINTS = {
    "slide": dict(beta=2, alpha=1, kappa=3, ut=3, un=-1, e="1/2", mu="1/10", sigma=1),
    "stick-compression": dict(beta=2, alpha=1, kappa=3, ut="1/10", un=-1, e="1/2", mu=1, sigma=1),
    "stick-restitution": dict(beta=2, alpha=1, kappa=3, ut="3/5", un=-1, e="1/2", mu=1, sigma=1),
    "reverse-compression": dict(
        beta=2, alpha=-3, kappa=6, ut="1/10", un=-1, e="1/2", mu="1/5", sigma=1
    ),
    "reverse-restitution": dict(
        beta=2, alpha=-3, kappa=6, ut="2/3", un=-1, e="1/2", mu="1/5", sigma=1
    ),
}


def planar_modes() -> PlanarModes:
    """The planar impact's closed forms for every mode Stronge lists: sliding
    throughout; slip then stick (reached in compression, or in restitution);
    slip then reversal (in compression, or in restitution).

    In (t, n) coordinates du/dP_n = K (dP_t/dP_n, 1), K = [[beta, alpha],
    [alpha, kappa]], with dP_t/dP_n = -mu s while slipping in direction s
    (s = sigma = sign(u_t^-) first, -sigma after a reversal) and -alpha/beta
    while sticking.  Each mode's path is integrated in sympy, u_t = 0 solved
    for the end of the first slip, u_n = 0 for the end of compression, and
    W(P_f) = (1 - e^2) W_c for the end of the impact (the root beyond the
    last transition, chosen at the mode's point)."""
    sy = {
        "beta": sp.Symbol("beta", positive=True),
        "alpha": sp.Symbol("alpha", real=True),
        "kappa": sp.Symbol("kappa", positive=True),
        "ut": sp.Symbol("u_t", real=True),
        "un": sp.Symbol("u_n", real=True),
        "e": sp.Symbol("e", real=True),
        "mu": sp.Symbol("mu", real=True),
        "sigma": sp.Symbol("sigma", real=True),
        "P": sp.Symbol("P_n", real=True),
    }
    modes = {}
    for name in MODES:
        point = {sy[k]: sp.Rational(v) for k, v in _POINTS[name].items()}
        modes[name] = _mode(name, sy, point)
    return PlanarModes(
        *(sy[k] for k in ("beta", "alpha", "kappa", "ut", "un", "e", "mu", "sigma", "P")),
        modes=modes,
    )
