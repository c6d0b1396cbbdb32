"""The paper's two examples as planar specialisations of the derivations.

Nothing here re-derives a phase: each example takes the *same* machinery as
the 3-D emitted functions, built from planar body descriptions
(``contact_symbols("planar")``: translations in the X1-X2 plane, rotations
about X3, a scalar I_33), substitutes the example's data, and simplifies.  The
tests compare the results with the formulas the paper prints
(``tests/test_contact_symbolic.py``); the LaTeX export prints them in the
paper's form.

Paper data (docs/notation.md; P = -main_point, p = -C rendezvous_point):

Example 1, Eqs. (35a,b)
    U0 = u0 = [U_0, 0], Lambda0 = [0], lambda0 = [lambda_0], P = [-a, b],
    p = [-a, -b], q̇_c = [0, nu], nu0 = [0]; both vehicles have mass M and
    moment of inertia I (I_33), and parallel axes (C = 1).
Example 2, Eq. (49)
    U0 = [U_0, 0], P = [a, 0], u0 = [u_0 cos delta_0, u_0 sin delta_0],
    p = [-b cos delta_0, -b sin delta_0], Lambda0 = lambda0 = [0], q̇_c = [0, 0],
    nu0 = [-mu_0]; C is the rotation by delta_0 about X3, so the rendezvous
    point is [b, 0, 0] in rendezvous axes.

Layout: the example symbols (:data:`EX1`, :data:`EX2`), :class:`PaperResult`,
the generic :class:`Specialisation`, then one section per phase.  Later
phases append their own ``example_<n>_<phase>()`` functions the same way.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field

import sympy as sp

from derive.closed_form import Block, ClosedForm, expand_blocks
from derive.contact import ContactSymbols, contact_symbols, solve

# --------------------------------------------------------------------------
# The paper's scalars


def _pos(name: str) -> sp.Symbol:
    return sp.Symbol(name, positive=True)


def _real(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


@dataclass(frozen=True)
class Example1Symbols:
    """Example 1 (Figs. 4-5): two identical vehicles side by side."""

    M: sp.Symbol = _pos("M")  #: mass of each vehicle
    I: sp.Symbol = _pos("I")  #: moment of inertia of each vehicle about X3
    a: sp.Symbol = _pos("a")  #: contact point from each mass centre along X1
    b: sp.Symbol = _pos("b")  #: contact point from each mass centre along X2
    U_0: sp.Symbol = _real("U_0")  #: common velocity along E1 before contact
    lambda_0: sp.Symbol = _real("lambda_0")  #: rate of the lower vehicle m before contact
    nu: sp.Symbol = _real("nu")  #: closing (docking) rate, Eq. (35b)
    D: sp.Symbol = _pos("D")  #: transverse dimension of each vehicle, Eq. (42)


@dataclass(frozen=True)
class Example2Symbols:
    """Example 2 (Figs. 6-7): front-to-back, m misaligned by delta_0."""

    M: sp.Symbol = _pos("M")  #: mass of the main vehicle
    I: sp.Symbol = _pos("I")  #: moment of inertia of M about X3
    m: sp.Symbol = _pos("m")  #: mass of the rendezvous vehicle
    i: sp.Symbol = _pos("i")  #: moment of inertia of m about x3
    a: sp.Symbol = _pos("a")  #: M's mass centre to the contact point, along E1
    b: sp.Symbol = _pos("b")  #: m's mass centre to its tip (the contact point)
    delta_0: sp.Symbol = _real("delta_0")  #: attitude error of m at contact
    U_0: sp.Symbol = _real("U_0")  #: speed of M along its axis before contact
    u_0: sp.Symbol = _real("u_0")  #: speed of m along its axis before contact
    mu_0: sp.Symbol = _real("mu_0")  #: prescribed relative rotation rate, nu0 = [-mu_0]


EX1 = Example1Symbols()
EX2 = Example2Symbols()


@dataclass(frozen=True)
class Quadrature:
    """How a result integrates the maneuver's angular velocity (Eqs. 41, 55).

    ``general`` is the integral as a function of one end of its range,
    ``variable`` (the other end fixed), with the constants of the integrand in
    ``held`` kept as symbols.  At ``variable = start`` the range is empty and
    ``general`` vanishes; ``d general / d variable == rate``, the integrand in
    that variable.  Both were checked when the result was derived (for
    Example 2 on the integral in its generic coefficients, before they were
    substituted).

    ``held`` pairs each held symbol with the name of the example result whose
    value it stands for (``"H0c"``) and that value: the result's ``derived``
    is ``general`` at those values.  Holding them matters when a value depends
    on ``variable`` (H_0^c of Example 2 on delta_0): the integrand does not.

    ``domain`` is the interval of ``variable`` on which the integrand and
    ``general`` are continuous, so that any other expression with the same
    derivative there and the same (zero) value at ``start`` is the same
    function on it (the test of :func:`derive.emit.latex.equal_by_derivative`).
    """

    general: sp.Expr
    variable: sp.Symbol
    start: sp.Expr
    rate: sp.Expr
    held: tuple[tuple[sp.Symbol, str, sp.Expr], ...]
    domain: sp.Interval


@dataclass(frozen=True)
class PaperResult:
    """One of the paper's printed results, as derived here.

    ``tag`` is the paper's equation number ("37", "51a"); results the paper
    prints without a number have ``tag == ""``.  A planar vector is a 2x1
    Matrix [A_1, A_2] and a rotation the scalar A_3 (the paper's Eq. 34).
    ``integral`` is set for a result obtained by integrating over the maneuver
    (theta_T, Eqs. 43 and 56).
    """

    tag: str
    name: str
    derived: sp.Expr | sp.Matrix
    description: str
    integral: Quadrature | None = None


# --------------------------------------------------------------------------
# Specialisation of a closed form to an example's data


@dataclass
class Specialisation:
    """A planar ClosedForm with an example's data substituted into every input.

    ``value`` expands the named intermediates of an expression (after the
    substitution, so the expansion stays small) and simplifies it.
    """

    form: ClosedForm
    data: Mapping[sp.Symbol, sp.Expr]
    allowed: frozenset[sp.Symbol]
    blocks: list[Block] = field(init=False)

    def __post_init__(self) -> None:
        self.blocks = [
            Block(
                b.name, b.symbols, b.value.xreplace(dict(self.data)), b.description, b.latex, b.tag
            )
            for b in self.form.blocks
        ]

    def raw(self, expr: sp.Expr | sp.Matrix) -> sp.Expr | sp.Matrix:
        out = expand_blocks(sp.sympify(expr).xreplace(dict(self.data)), self.blocks)
        stray = out.free_symbols - self.allowed
        if stray:
            raise AssertionError(f"example data leaves inputs unset: {sorted(map(str, stray))}")
        return out

    def value(self, expr: sp.Expr | sp.Matrix) -> sp.Expr | sp.Matrix:
        out = self.raw(expr)
        if isinstance(out, sp.MatrixBase):
            return out.applyfunc(tidy)
        return tidy(out)

    def output(self, name: str) -> sp.Matrix:
        return self.form.output(name).value

    def block(self, name: str) -> sp.Matrix:
        return self.form.block(name).symbols


def tidy(expr: sp.Expr) -> sp.Expr:
    """A canonical, factored form of a rational function of the example's
    scalars and of sines and cosines of its angles.

    Faster and more predictable than ``sp.simplify``: cancel, reduce each
    angle's sin^2 with sin^2 + cos^2 = 1 (a polynomial remainder), cancel, and
    factor.
    """
    expr = sp.cancel(sp.together(expr))
    angles = sorted({f.args[0] for f in expr.atoms(sp.sin, sp.cos)}, key=str)
    if angles:
        to_poly: dict[sp.Expr, sp.Symbol] = {}
        back: dict[sp.Symbol, sp.Expr] = {}
        relations, gens = [], []
        for k, d in enumerate(angles):
            s_, c_ = sp.Dummy(f"s{k}"), sp.Dummy(f"c{k}")
            to_poly |= {sp.sin(d): s_, sp.cos(d): c_}
            back |= {s_: sp.sin(d), c_: sp.cos(d)}
            relations.append(s_**2 + c_**2 - 1)
            gens += [s_, c_]
        num, den = sp.fraction(expr.xreplace(to_poly))
        num, den = (sp.reduced(sp.expand(x), relations, *gens)[1] for x in (num, den))
        expr = sp.cancel((num / den).xreplace(back))
    return sp.factor(expr)


def _planar(vec: sp.Matrix) -> sp.Matrix:
    """[A_1, A_2] of a translation (Eq. 34a)."""
    return sp.Matrix([vec[0], vec[1]])


def _assign(pairs) -> dict[sp.Symbol, sp.Expr]:
    """Map the non-zero symbols of each (symbolic port, value) pair."""
    out: dict[sp.Symbol, sp.Expr] = {}
    for port, value in pairs:
        ports = list(port) if isinstance(port, sp.MatrixBase) else [port]
        values = list(value) if isinstance(value, (list, tuple, sp.MatrixBase)) else [value]
        for sym, val in zip(ports, values, strict=True):
            if isinstance(sym, sp.Symbol):
                out[sym] = sp.sympify(val)
    return out


@functools.cache
def planar_contact(model: str = "prescribed") -> tuple[ContactSymbols, ClosedForm]:
    """The contact phase derived for planar bodies (cached)."""
    s = contact_symbols("planar")
    return s, solve(s, model)


def _delta0(s: ContactSymbols) -> sp.Symbol:
    (angle,) = s.C.free_symbols
    return angle


# --------------------------------------------------------------------------
# Initial contact


def example_1_contact_data(s: ContactSymbols) -> dict[sp.Symbol, sp.Expr]:
    """Eqs. (35a,b) on the planar contact inputs (identical vehicles, C = 1)."""
    e = EX1
    z = sp.Integer(0)
    data = _assign(
        [
            (s.main.mass, e.M),
            (s.rdv.mass, e.M),
            (s.main.inertia[2, 2], e.I),
            (s.rdv.inertia[2, 2], e.I),
            (s.U0, [e.U_0, z, z]),
            (s.u0, [e.U_0, z, z]),
            (s.Lambda0, [z, z, z]),
            (s.lambda0, [z, z, e.lambda_0]),
            (s.main_point, [e.a, -e.b, z]),  # P = [-a, b]
            (s.rendezvous_point, [e.a, e.b, z]),  # p = -C rho = [-a, -b]
            (s.qdot_c, [z, e.nu, z]),
            (s.nu0, [z, z, z]),
        ]
    )
    data[_delta0(s)] = z
    return data


def example_2_contact_data(s: ContactSymbols) -> dict[sp.Symbol, sp.Expr]:
    """Eq. (49) on the planar contact inputs (m rotated by delta_0 about X3)."""
    e = EX2
    z = sp.Integer(0)
    d = e.delta_0
    data = _assign(
        [
            (s.main.mass, e.M),
            (s.rdv.mass, e.m),
            (s.main.inertia[2, 2], e.I),
            (s.rdv.inertia[2, 2], e.i),
            (s.U0, [e.U_0, z, z]),
            (s.u0, [e.u_0 * sp.cos(d), e.u_0 * sp.sin(d), z]),
            (s.Lambda0, [z, z, z]),
            (s.lambda0, [z, z, z]),
            (s.main_point, [-e.a, z, z]),  # P = [a, 0]
            (s.rendezvous_point, [e.b, z, z]),  # p = -C rho = [-b cos d0, -b sin d0]
            (s.qdot_c, [z, z, z]),
            (s.nu0, [z, z, -e.mu_0]),
        ]
    )
    data[_delta0(s)] = d
    return data


def _fields(ns) -> frozenset[sp.Symbol]:
    return frozenset(getattr(ns, f) for f in ns.__dataclass_fields__)


@functools.cache
def example_1_contact_form() -> Specialisation:
    s, cf = planar_contact("prescribed")
    return Specialisation(cf, example_1_contact_data(s), _fields(EX1))


@functools.cache
def example_2_contact_form() -> Specialisation:
    s, cf = planar_contact("prescribed")
    return Specialisation(cf, example_2_contact_data(s), _fields(EX2))


@functools.cache
def _example_1_contact() -> tuple[PaperResult, ...]:
    sp_ = example_1_contact_form()
    V0, v0 = sp_.value(sp_.output("V0")), sp_.value(sp_.output("v0"))
    Om = sp_.value(sp_.output("Omega0")[2])
    return (
        PaperResult("37", "V1", V0[0], "Example 1: M's velocity after contact along E1"),
        PaperResult("37", "V2", V0[1], "Example 1: M's velocity after contact along E2"),
        PaperResult("37", "v1", v0[0], "Example 1: m's velocity after contact along E1"),
        PaperResult("37", "v2", v0[1], "Example 1: m's velocity after contact along E2"),
        PaperResult(
            "37",
            "Omega0",
            Om,
            "Example 1: angular velocity of both vehicles after contact (Omega0 = omega0)",
        ),
        PaperResult(
            "",
            "impulse",
            _planar(sp_.value(sp_.output("impulse"))),
            "Example 1: contact impulse on M, Eq. (9) (printed below Eq. 37)",
        ),
        PaperResult(
            "",
            "torque",
            sp_.value(sp_.output("torque")[2]),
            "Example 1: concentrated contact torque on M, Eq. (10) (printed below Eq. 37)",
        ),
    )


def example_1_contact() -> list[PaperResult]:
    """Example 1, initial contact: Eq. (37) and the impulse and torque below it."""
    return list(_example_1_contact())


@functools.cache
def _example_2_contact() -> tuple[PaperResult, ...]:
    sp_ = example_2_contact_form()
    V0, v0 = sp_.value(sp_.output("V0")), sp_.value(sp_.output("v0"))
    # Eq. (51b): I_0^c Omega0 = i_0 mu_0 + H_0^c, from the named system J0 Omega0 = b0.
    J0 = sp_.value(sp_.block("J0")[2, 2])
    b0 = sp_.raw(sp_.block("b0")[2])
    H0c = sp_.value(sp_.block("H0c")[2])
    i0 = tidy(sp.diff(b0, EX2.mu_0))
    if tidy(b0 - i0 * EX2.mu_0 - H0c) != 0:
        raise AssertionError("b0 of Example 2 is not i0 mu0 + H0c")
    return (
        PaperResult("51a", "V1", V0[0], "Example 2: M's velocity after contact along E1"),
        PaperResult("51a", "V2", V0[1], "Example 2: M's velocity after contact along E2"),
        PaperResult("51a", "v1", v0[0], "Example 2: m's velocity after contact along E1"),
        PaperResult("51a", "v2", v0[1], "Example 2: m's velocity after contact along E2"),
        PaperResult(
            "51b",
            "Omega0",
            sp_.value(sp_.output("Omega0")[2]),
            "Example 2: M's angular velocity after contact, from I0c Omega0 = i0 mu0 + H0c",
        ),
        PaperResult(
            "51b",
            "I0c",
            J0,
            "Example 2: moment of inertia of both vehicles about the CMC at t = 0 (J0)",
        ),
        PaperResult("51b", "i0", i0, "Example 2: coefficient of mu0 in b0"),
        PaperResult(
            "51b", "H0c", H0c, "Example 2: angular momentum of the system about the CMC at t = 0"
        ),
        PaperResult("51b", "b0", tidy(b0), "Example 2: right-hand side i0 mu0 + H0c"),
        PaperResult(
            "",
            "impulse",
            _planar(sp_.value(sp_.output("impulse"))),
            "Example 2: contact impulse on M, Eq. (9) (printed below Eq. 51)",
        ),
        PaperResult(
            "",
            "torque",
            sp_.value(sp_.output("torque")[2]),
            "Example 2: concentrated contact torque on M, Eq. (10) (printed below Eq. 51)",
        ),
    )


def example_2_contact() -> list[PaperResult]:
    """Example 2, initial contact: Eqs. (51a), (51b) and the impulse and torque."""
    return list(_example_2_contact())


# --------------------------------------------------------------------------
# Continuous maneuver and latching (derive.maneuver, derive.latch)
#
# These phases are derived for general 3-D bodies only; each example takes the
# general closed form and substitutes the example's planar data forward
# through the chain of named intermediates (each simplified on the way, so
# structural zeros vanish early).  Inertia entries that planar motion never
# touches (the in-plane moments I_11, I_12, I_22 and i_jk alike) stay symbols
# and must cancel: a result that still holds one is an error.
#
# Prescribed motion and data (docs/notation.md):
# Example 1, Eq. (38): q(t) = [0, -(2b - nu t)], nu(t) = [0], C = 1, M = m,
#     I = i; the docking time T has nu T = 2b - D (Eq. 42); H0c from the
#     contact phase.  Eq. (44)-(46): the two control forces are taken as a
#     couple, F E1 at lever arm -L E2 and -F E1 at +L E2 with
#     F = -(k_theta theta + k_Omega Omega): parallel to M's longitudinal axis
#     E1, zero resultant (so no R x F term about the CMC, as Eq. 45 has none)
#     and a torque 2 L F about X3.  Latch at t = T: q_T = [0, -D],
#     P_L = [-a, D/2] (latch_point = [a, -D/2]).
# Example 2, Eq. (52): q = [-(a + b cos delta), -b sin delta], nu = [-mu_0],
#     C = rotation by delta about X3, delta = delta_0 - mu_0 t; H0c from the
#     contact phase.  Latch at delta_T = 0 (Eq. 54): C_T = 1, P_L = [a, 0]
#     (latch_point = [-a, 0]).


@dataclass(frozen=True)
class MotionSymbols:
    """Scalars of the maneuver and latch phases beyond the contact data."""

    t: sp.Symbol = _real("t")  #: time since contact
    theta: sp.Symbol = _real("theta")  #: attitude angle of M since contact, Eq. (41)
    thetadot: sp.Symbol = _real("thetadot")  #: its rate, Omega (Eq. 46)
    L: sp.Symbol = _pos("L")  #: lever arm of each control force, Eq. (44)
    k_theta: sp.Symbol = _real("k_theta")  #: attitude gain, Eq. (44)
    k_Omega: sp.Symbol = _real("k_Omega")  #: rate gain, Eq. (44)
    delta: sp.Symbol = _real("delta")  #: attitude error of m during the maneuver, Eq. (52b)
    #: H^c about X3 held as a constant of the first integral (Eq. 17); the
    #: examples substitute H_0^c from the contact phase for it.
    Hc: sp.Symbol = _real("H_c")


MOTION = MotionSymbols()


@dataclass
class ForwardSpecialisation:
    """A general ClosedForm with example data substituted forward through its
    named intermediates.

    Each block symbol maps to its simplified value when that value depends on
    the example's scalars only.  A block that depends on inputs the example
    leaves unset (in-plane inertia entries) stays an opaque symbol; later
    blocks that combine opaque ones keep them unsimplified.  A result must not
    hold an opaque symbol: if it does not, it holds for every value of them.
    """

    form: ClosedForm
    data: Mapping[sp.Symbol, sp.Expr]
    allowed: frozenset[sp.Symbol]
    env: dict[sp.Symbol, sp.Expr] = field(init=False)

    def __post_init__(self) -> None:
        env = dict(self.data)
        opaque: set[sp.Symbol] = set()
        for blk in self.form.blocks:
            for sym, val in blk.pairs():
                val = val.xreplace(env)
                free = val.free_symbols
                if free <= self.allowed:
                    env[sym] = tidy(val)
                elif free <= self.allowed | opaque:
                    env[sym] = val
                else:
                    opaque.add(sym)
                    env[sym] = sym
        self.env = env

    def value(self, expr: sp.Expr | sp.Matrix) -> sp.Expr | sp.Matrix:
        out = sp.sympify(expr).xreplace(self.env)
        out = out.applyfunc(tidy) if isinstance(out, sp.MatrixBase) else tidy(out)
        stray = out.free_symbols - self.allowed
        if stray:
            raise AssertionError(
                f"example result depends on unset inputs: {sorted(map(str, stray))}"
            )
        return out

    def output(self, name: str) -> sp.Matrix:
        return self.value(self.form.output(name).value)


def _planar_inertia(inertia: sp.Matrix, moment: sp.Expr) -> dict[sp.Symbol, sp.Expr]:
    """Products with X3 vanish; the moment about X3 is the example's."""
    return {inertia[0, 2]: sp.Integer(0), inertia[1, 2]: sp.Integer(0), inertia[2, 2]: moment}


def _rz(angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _z_quaternion(angle: sp.Expr) -> list[sp.Expr]:
    return [sp.cos(angle / 2), 0, 0, sp.sin(angle / 2)]


@functools.cache
def _maneuver_forms() -> tuple:
    from derive.maneuver import maneuver_symbols, solve_first_integral, solve_rates

    s = maneuver_symbols()
    return s, solve_rates(s), solve_first_integral(s)


@functools.cache
def _latch_form() -> tuple:
    from derive.latch import latch_symbols
    from derive.latch import solve as solve_latch

    s = latch_symbols()
    return s, solve_latch(s)


def _example_1_motion() -> dict[str, sp.Expr]:
    """Eq. (38) with its rates (C = 1, nu = 0)."""
    e, t = EX1, MOTION.t
    z = sp.Integer(0)
    q = sp.Matrix([z, -(2 * e.b - e.nu * t), z])
    return {
        "q": q,
        "qdot_rel": q.diff(t),
        "qddot_rel": q.diff(t, 2),
        "C": sp.eye(3),
        "nu": sp.zeros(3, 1),
        "nudot": sp.zeros(3, 1),
    }


def _example_2_motion(delta: sp.Expr) -> dict[str, sp.Expr]:
    """Eq. (52) with its rates: d/dt = -mu_0 d/d delta (Eq. 52b)."""
    e = EX2
    z = sp.Integer(0)
    d = MOTION.delta
    q = sp.Matrix([-(e.a + e.b * sp.cos(d)), -e.b * sp.sin(d), z])
    qd = -e.mu_0 * q.diff(d)
    qdd = -e.mu_0 * qd.diff(d)
    out = {
        "q": q,
        "qdot_rel": qd,
        "qddot_rel": qdd,
        "C": _rz(d),
        "nu": sp.Matrix([z, z, -e.mu_0]),
        "nudot": sp.zeros(3, 1),
    }
    return {k: sp.Matrix(v).xreplace({d: delta}) for k, v in out.items()}


def _maneuver_data(s, M, I, m, i, motion, extra) -> dict[sp.Symbol, sp.Expr]:
    r = s.rel
    data = _assign(
        [
            (r.main.mass, M),
            (r.rdv.mass, m),
            (r.q, motion["q"]),
            (r.qdot_rel, motion["qdot_rel"]),
            (s.qddot_rel, motion["qddot_rel"]),
            (r.C, motion["C"]),
            (r.nu, motion["nu"]),
            (s.nudot, motion["nudot"]),
            (s.f_m, sp.zeros(3, 1)),  # the paper's examples: no control force on m
            (s.n_m, sp.zeros(3, 1)),
            *extra,
        ]
    )
    data.update(_planar_inertia(r.main.inertia, I))
    data.update(_planar_inertia(r.rdv.inertia, i))
    return data


@functools.cache
def _example_1_maneuver() -> tuple[PaperResult, ...]:
    e, mo = EX1, MOTION
    z = sp.Integer(0)
    s, rates, first = _maneuver_forms()
    H0c = example_1_contact_form().value(example_1_contact_form().block("H0c")[2])
    allowed = _fields(EX1) | _fields(MOTION)
    motion = _example_1_motion()
    # Eq. (17) with the attitude theta about X3.
    fi = ForwardSpecialisation(
        first,
        _maneuver_data(
            s,
            e.M,
            e.I,
            e.M,
            e.I,
            motion,
            [(s.quat, _z_quaternion(mo.theta)), (s.Hc, [z, z, mo.Hc])],
        ),
        allowed,
    )
    Omega_H = fi.output("Omega")[2]  # for any H^c: the integrand of Eq. (41)
    Omega = tidy(Omega_H.xreplace({mo.Hc: H0c}))
    # Eq. (16) with the two control forces of Eq. (44), a couple (see above).
    force = -(mo.k_theta * mo.theta + mo.k_Omega * mo.thetadot)
    E1, E2 = sp.Matrix([1, 0, 0]), sp.Matrix([0, 1, 0])
    forces = [(-mo.L * E2, force * E1), (mo.L * E2, -force * E1)]
    F = sum((f for _, f in forces), sp.zeros(3, 1))
    N = sum((lk.cross(fk) for lk, fk in forces), sp.zeros(3, 1))
    dyn = ForwardSpecialisation(
        rates,
        _maneuver_data(
            s,
            e.M,
            e.I,
            e.M,
            e.I,
            motion,
            [
                (s.quat, _z_quaternion(mo.theta)),
                (s.rel.Omega, [z, z, mo.thetadot]),
                (s.F, F),
                (s.N, N),
                (s.g, [z, z, z]),
            ],
        ),
        allowed,
    )
    hc = dyn.output("hc")[2]
    Ic = tidy(sp.diff(hc, mo.thetadot))
    theta_dd = dyn.output("Omega_dot")[2]
    return (
        PaperResult(
            "40",
            "Omega",
            Omega,
            "Example 1: angular velocity of both vehicles during "
            "the maneuver, from the first integral (17)",
        ),
        PaperResult(
            "40",
            "hc",
            hc,
            "Example 1: system angular momentum about the CMC, "
            "Eq. (16)'s bracket, with Omega = Omega(t)",
        ),
        *_example_1_attitude(Omega_H, H0c),
        PaperResult(
            "45",
            "Ic",
            Ic,
            "Example 1: moment of inertia of both vehicles about the "
            "CMC, the coefficient of Omega in h^c",
        ),
        PaperResult(
            "45",
            "torque_c",
            tidy(N[2]),
            "Example 1: torque of the two control forces about the CMC (a couple)",
        ),
        PaperResult(
            "46",
            "thetaddot",
            theta_dd,
            "Example 1: attitude acceleration with the "
            "control forces of Eq. (44), from Eq. (16) solved for Omega_dot",
        ),
    )


def example_1_maneuver() -> list[PaperResult]:
    """Example 1, continuous maneuver: Eqs. (40), (43), (45), (46)."""
    return list(_example_1_maneuver())


def _example_1_attitude(Omega_H: sp.Expr, H0c: sp.Expr) -> list[PaperResult]:
    """Eqs. (41)-(43): theta_T = int_0^T Omega dt with nu T = 2b - D.

    ``Omega_H`` is the first integral's Omega(t) for a held H^c.  sympy
    integrates the rational function of t directly; the result is a function
    of the final separation D (through T), zero at D = 2b (T = 0), with
    d theta_T/dD = -Omega(T)/nu.  The integrand's denominator 2I + (M/2)(2b -
    nu t)^2 never vanishes, so theta_T is continuous in D, and the paper's
    arctangent form is certified against it on 0 < D <= 2b.
    """
    e, mo = EX1, MOTION
    T = (2 * e.b - e.D) / e.nu  # Eq. (42)
    general = sp.integrate(Omega_H, (mo.t, 0, T))
    if general.has(sp.Integral, sp.Piecewise):
        raise AssertionError("Eq. (41) of Example 1 did not integrate in closed form")
    rate = -Omega_H.xreplace({mo.t: T}) / e.nu
    if sp.simplify(sp.diff(general, e.D) - rate) != 0 or general.xreplace({e.D: 2 * e.b}) != 0:
        raise AssertionError("theta_T of Example 1 is not the integral of Omega")
    quad = Quadrature(
        general, e.D, 2 * e.b, rate, ((mo.Hc, "H0c", H0c),), sp.Interval.Lopen(0, 2 * e.b)
    )
    return [
        PaperResult(
            "43",
            "theta_T",
            general.xreplace({mo.Hc: H0c}),
            "Example 1: total attitude change of both vehicles over the maneuver, the "
            "integral (41) of Omega with T from Eq. (42)",
            quad,
        ),
        PaperResult(
            "43", "r_g", sp.sqrt(e.I / e.M), "Example 1: radius of gyration of each vehicle"
        ),
        PaperResult(
            "43",
            "H0c",
            H0c,
            "Example 1: angular momentum of the system about the CMC, from the contact phase",
        ),
    ]


@functools.cache
def _example_2_maneuver() -> tuple[PaperResult, ...]:
    e, mo = EX2, MOTION
    z = sp.Integer(0)
    s, _, first = _maneuver_forms()
    H0c = example_2_contact_form().value(example_2_contact_form().block("H0c")[2])
    fi = ForwardSpecialisation(
        first,
        _maneuver_data(
            s,
            e.M,
            e.I,
            e.m,
            e.i,
            _example_2_motion(mo.delta),
            [(s.quat, _z_quaternion(mo.theta)), (s.Hc, [z, z, mo.Hc])],
        ),
        _fields(EX2) | _fields(MOTION),
    )
    Omega_H = fi.output("Omega")[2]  # for any H^c: the integrand of Eq. (55)
    Omega = tidy(Omega_H.xreplace({mo.Hc: H0c}))
    # Eq. (53) reads I^c(t) Omega = i(t) mu_0 + H0c: J_33 and the mu_0 part of b_3.
    Ic = fi.value(first.block("J").symbols[2, 2])
    b_H = fi.value(first.block("b").symbols[2])
    i_t = tidy(sp.diff(b_H, e.mu_0))
    if tidy(b_H - i_t * e.mu_0 - mo.Hc) != 0:
        raise AssertionError("b of Example 2 is not i(t) mu0 + H0c")
    b = tidy(b_H.xreplace({mo.Hc: H0c}))
    return (
        PaperResult(
            "53",
            "Omega",
            Omega,
            "Example 2: angular velocity of M during the maneuver, from the first integral (17)",
        ),
        PaperResult(
            "53",
            "Ic",
            Ic,
            "Example 2: instantaneous moment of inertia of the system about the CMC (J_33)",
        ),
        PaperResult("53", "i_t", i_t, "Example 2: coefficient of mu0 in the right-hand side"),
        PaperResult("53", "b", b, "Example 2: right-hand side i(t) mu0 + H0c"),
        *_example_2_attitude(Omega_H, Ic, i_t, H0c),
    )


def example_2_maneuver() -> list[PaperResult]:
    """Example 2, continuous maneuver: Eqs. (53), (56)."""
    return list(_example_2_maneuver())


def _example_2_attitude(
    Omega_H: sp.Expr, Ic: sp.Expr, i_t: sp.Expr, H0c: sp.Expr
) -> list[PaperResult]:
    """Eqs. (54)-(56): theta_T = int_0^T Omega dt = (1/mu_0) int_0^delta_0 Omega d delta.

    delta = delta_0 - mu_0 t (Eq. 52b) runs from delta_0 to 0 (Eq. 54), so
    dt = -d delta / mu_0.  ``Omega_H``, the first integral's Omega for a held
    H^c, is (P + Q cos delta)/(A + B cos delta), where A + B and A - B are
    positive multiples of I^c(0) and I^c(pi), moments of inertia about the CMC.
    With u = tan(delta/2) (so |delta_0| < pi) the integrand is rational in u;
    sympy integrates its partial fractions with A + B, A - B as positive symbols
    and P, Q as real ones (so that it writes arctangents, not complex
    logarithms), which are substituted afterwards.  The result is continuous on
    |delta_0| < pi and vanishes at delta_0 = 0.  I_1 and I_2 are the paper's
    abbreviations under Eq. (56): I_1^2 = I^c(0) I^c(pi) and I_2 = 2 i(t) - I^c(t)
    (constant).
    """
    e, mo = EX2, MOTION
    c = sp.Dummy("c")
    num, den = sp.fraction(sp.cancel(Omega_H.xreplace({sp.cos(mo.delta): c})))
    if num.has(mo.delta) or den.has(mo.delta):
        raise AssertionError("Omega of Example 2 is not rational in cos(delta)")
    pn, pd = sp.Poly(num, c), sp.Poly(den, c)
    if pn.degree() > 1 or pd.degree() != 1:
        raise AssertionError("Omega of Example 2 is not (P + Q cos)/(A + B cos)")
    Ic_0, Ic_pi = Ic.xreplace({mo.delta: 0}), Ic.xreplace({mo.delta: sp.pi})
    if not all(tidy(pd.eval(k) / x).is_positive for k, x in ((1, Ic_0), (-1, Ic_pi))):
        raise AssertionError("A +- B of Example 2 are not multiples of I^c(0), I^c(pi)")
    u, U = sp.Dummy("u", real=True), sp.Dummy("U", real=True)
    S, Dm = sp.Dummy("S", positive=True), sp.Dummy("Dm", positive=True)
    P, Q = sp.Dummy("P", real=True), sp.Dummy("Q", real=True)
    cos_u = (1 - u**2) / (1 + u**2)
    rate_u = sp.cancel(
        (P + Q * cos_u) / ((S + Dm) / 2 + (S - Dm) / 2 * cos_u) * 2 / (1 + u**2) / e.mu_0
    )
    F = sp.Add(
        *[sp.simplify(sp.integrate(t, (u, 0, U))) for t in sp.Add.make_args(sp.apart(rate_u, u))]
    )
    if F.has(sp.Integral, sp.log) or F.xreplace({U: 0}) != 0:
        raise AssertionError("Eq. (55) of Example 2 did not integrate to arctangents")
    if sp.simplify(sp.diff(F, U) - rate_u.xreplace({u: U})) != 0:
        raise AssertionError("theta_T of Example 2 is not the integral of Omega")
    values = {
        S: pd.eval(1),
        Dm: pd.eval(-1),
        P: pn.as_expr().xreplace({c: 0}),
        Q: pn.as_expr().diff(c),
        U: sp.tan(e.delta_0 / 2),
    }
    atans = sorted(F.atoms(sp.atan), key=sp.default_sort_key)
    parts = sp.collect(sp.expand(F), atans, evaluate=False)
    if set(parts) != set(atans):
        raise AssertionError("theta_T of Example 2 is not a sum of arctangents")
    general = sp.Add(*[tidy(parts[a].xreplace(values)) * a.xreplace(values) for a in atans])
    rate = Omega_H.xreplace({mo.delta: e.delta_0}) / e.mu_0
    quad = Quadrature(
        general,
        e.delta_0,
        sp.Integer(0),
        rate,
        ((mo.Hc, "H0c", H0c),),
        sp.Interval.open(-sp.pi, sp.pi),
    )
    I_2 = tidy(2 * i_t - Ic)
    if I_2.has(mo.delta):
        raise AssertionError("2 i(t) - I^c(t) of Example 2 is not constant")
    return [
        PaperResult(
            "56",
            "theta_T",
            general.xreplace({mo.Hc: H0c}),
            "Example 2: total attitude change of M over the maneuver, the integral (55) of "
            "Omega with T from Eq. (54)",
            quad,
        ),
        PaperResult(
            "56",
            "I_1",
            sp.sqrt(tidy(Ic_0 * Ic_pi)),
            "Example 2: positive square root of Ic(0) Ic(pi), the moments of inertia about "
            "the CMC at delta = 0 and delta = pi",
        ),
        PaperResult("56", "I_2", I_2, "Example 2: constant 2 i(t) - Ic(t)"),
    ]


def _latch_data(s, M, I, m, i, C_T, q_T, qdot_rel_T, nu_T, Omega_T, latch_point):
    data = _assign(
        [
            (s.main.mass, M),
            (s.rdv.mass, m),
            (s.C_T, C_T),
            (s.q_T, q_T),
            (s.qdot_rel_T, qdot_rel_T),
            (s.nu_T, nu_T),
            (s.Omega_T, Omega_T),
            (s.latch_point, latch_point),
        ]
    )
    data.update(_planar_inertia(s.main.inertia, I))
    data.update(_planar_inertia(s.rdv.inertia, i))
    return data


def _latch_results(n: int, form: ForwardSpecialisation) -> list[PaperResult]:
    ex = f"Example {n}: "
    return [
        PaperResult(
            "",
            "qdot_T",
            _planar(form.output("qdot_T")),
            ex + "velocity of m relative to M before latching, Eq. (25)",
        ),
        PaperResult(
            "", "R_T", _planar(form.output("R_T")), ex + "CMC to M's mass centre, Eq. (15)"
        ),
        PaperResult(
            "", "impulse", _planar(form.output("impulse")), ex + "latch impulse on M, Eq. (31)"
        ),
        PaperResult(
            "",
            "torque",
            form.output("torque")[2],
            ex + "concentrated latch torque on M, Eqs. (32)-(33)",
        ),
    ]


@functools.cache
def _example_1_latch() -> tuple[PaperResult, ...]:
    e, mo = EX1, MOTION
    z = sp.Integer(0)
    s, form = _latch_form()
    # Omega_T from Eq. (40) at t = T, nu T = 2b - D (Eq. 42).
    Omega_t = next(r for r in example_1_maneuver() if r.name == "Omega").derived
    Omega_T = tidy(Omega_t.xreplace({mo.t: (2 * e.b - e.D) / e.nu}))
    motion = {
        k: sp.Matrix(v).xreplace({mo.t: (2 * e.b - e.D) / e.nu})
        for k, v in _example_1_motion().items()
    }
    data = _latch_data(
        s,
        e.M,
        e.I,
        e.M,
        e.I,
        sp.eye(3),
        motion["q"],
        motion["qdot_rel"],
        motion["nu"],
        [z, z, Omega_T],
        [e.a, -e.D / 2, z],
    )
    latch = ForwardSpecialisation(form, data, _fields(EX1) | _fields(MOTION) | set(s.VC_T[:2]))
    results = [
        PaperResult(
            "47",
            "OmegaC_T",
            latch.output("OmegaC_T")[2],
            "Example 1: angular velocity after latching, Eq. (29)",
        ),
        PaperResult(
            "47",
            "Omega_T",
            Omega_T,
            "Example 1: angular velocity before latching, Eq. (40) at t = T",
        ),
        *_latch_results(1, latch),
    ]
    return tuple(
        r if r.tag else PaperResult("48", r.name, r.derived, r.description) for r in results
    )


def example_1_latch() -> list[PaperResult]:
    """Example 1, latching: Eqs. (47), (48) and the impulse and torque below them."""
    return list(_example_1_latch())


@functools.cache
def _example_2_latch() -> tuple[PaperResult, ...]:
    e, mo = EX2, MOTION
    z = sp.Integer(0)
    s, form = _latch_form()
    Omega_T = tidy(
        next(r for r in example_2_maneuver() if r.name == "Omega").derived.xreplace({mo.delta: 0})
    )
    motion = _example_2_motion(sp.Integer(0))
    data = _latch_data(
        s,
        e.M,
        e.I,
        e.m,
        e.i,
        motion["C"],
        motion["q"],
        motion["qdot_rel"],
        motion["nu"],
        [z, z, Omega_T],
        [-e.a, z, z],
    )
    latch = ForwardSpecialisation(form, data, _fields(EX2) | _fields(MOTION) | set(s.VC_T[:2]))
    results = [
        PaperResult(
            "57",
            "OmegaC_T",
            latch.output("OmegaC_T")[2],
            "Example 2: angular velocity after latching, Eq. (29)",
        ),
        PaperResult(
            "59",
            "Omega_T",
            Omega_T,
            "Example 2: angular velocity before latching, Eq. (53) at delta = 0",
        ),
        *_latch_results(2, latch),
    ]
    tags = {"qdot_T": "58", "R_T": "58", "impulse": "60", "torque": "60"}
    return tuple(
        r if r.tag else PaperResult(tags[r.name], r.name, r.derived, r.description) for r in results
    )


def example_2_latch() -> list[PaperResult]:
    """Example 2, latching: Eqs. (57)-(60)."""
    return list(_example_2_latch())
