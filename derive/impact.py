"""Point impact with restitution and Coulomb friction (Stronge), issue 21.

The two vehicles meet at one point.  An impulse Pi acts on m at its contact
point C_m and -Pi on M at C_M (no concentrated torque).  From the body
descriptions (:mod:`derive.bodies`, the same definitions as the contact
phase, :func:`derive.contact.definitions`):

- the momentum balances of each body give the velocities after the impulse,
  and the relative velocity of the contact points u = u^- + K Pi: the
  collision matrix K is read off as the Jacobian and checked equal to the
  torque-free model's K0 and to (1/M + 1/m) 1 - [r_m]x i'^-1 [r_m]x -
  [r_M]x I^-1 [r_M]x;
- the energy change T^+ - T^- equals the work 1/2 Pi . (u^- + u^+), checked
  as an identity in the unknowns modulo the balances;
- the frictionless impact and the sticking impact (mu = inf) are integrated
  in normal-impulse space with Stronge's energetic restitution, W(P_f) =
  (1 - e^2) W_c (:func:`energetic_end`), and their defining conditions checked.

The emitted (CasADi) arrangements never form an inverse: 3x3 LDL^T solves of
the inertias (K, the frictionless impact) and the 6x6 generalised inertia of
the two rotations (the sticking impact, where K^-1 is needed), each proven
equal to the closed form it replaces.  The planar closed forms of every
mode Stronge lists are in :mod:`derive.impact_planar` (:func:`planar_modes`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import sympy as sp

from derive.bodies import RigidBody, mass_ports, rotation, scalar, skew, translation
from derive.closed_form import (
    Block,
    BlockSpec,
    ClosedForm,
    Equation,
    Port,
    ldl_solve,
    linear_parts,
    same,
)
from derive.contact import (
    ContactSymbols,
    adjugate,
    contact_symbols,
    definitions,
    inverse_blocks,
)
from derive.impact_parts import (
    Chain,
    block_symbols,
    check,
    inverse_blocks_of,
    light,
    numeric_sticking,
    opaque,
    prove_numeric,
    solves_like,
)
from derive.impact_planar import energetic_end, planar_modes  # noqa: F401 (re-exported)
from derive.registry import register

#: The emitted functions, in the order the LaTeX section shows them.
IMPACT_FUNCTIONS = (
    "impact_collision",
    "impact_response",
    "contact_impact_frictionless",
    "contact_impact_sticking",
)

HALF = sp.Rational(1, 2)


# --------------------------------------------------------------------------
# Symbols, ports, equations


class ImpactSymbols:
    """The contact phase's symbols plus the impact's own."""

    def __init__(self) -> None:
        self.s: ContactSymbols = contact_symbols("general")
        self.Pi = translation("Pi")
        self.normal = translation("normal")
        self.e = scalar("e")
        self.u_plus = translation("u_p")  # u after the impulse (an unknown of the balances)


def common_inputs(s: ContactSymbols) -> list[Port]:
    """The inputs every impact function shares (contact_torque_free's, without q̇_c)."""
    return [
        *mass_ports(s.main),
        Port("U0", s.U0, "velocity of M before contact [m/s]", r"\mathbf{U}_0"),
        Port(
            "Lambda0", s.Lambda0, "angular velocity of M before contact [rad/s]",
            r"\boldsymbol{\Lambda}_0",
        ),
        *mass_ports(s.rdv),
        Port("C", s.C, "DCM from rendezvous axes to main axes", r"\mathbf{C}"),
        Port("u0", s.u0, "velocity of m before contact [m/s]", r"\mathbf{u}_0"),
        Port(
            "lambda0", s.lambda0, "angular velocity of m before contact [rad/s]",
            r"\boldsymbol{\lambda}_0",
        ),
        Port(
            "main_point", s.main_point,
            "contact point C_M from M's mass centre, main axes [m]", r"\mathbf{c}_M",
        ),
        Port(
            "rendezvous_point", s.rendezvous_point,
            "contact point C_m from m's mass centre, rendezvous axes [m]", r"\boldsymbol{\rho}",
        ),
    ]  # fmt: skip


def balances(z: ImpactSymbols, defs: Sequence[Block]) -> list[Equation]:
    """Momentum of each body about its own mass centre, "before + impulse = after",
    and the relative velocity of the contact points after the impulse."""
    s = z.s
    M, m = s.main.mass, s.rdv.mass
    P, p = block_symbols(defs, "P"), block_symbols(defs, "p")
    Sigma0, sigma0 = block_symbols(defs, "Sigma0"), block_symbols(defs, "sigma0")
    rdv_main = RigidBody("m", m, block_symbols(defs, "iM"), s.rdv.structure)
    r_M, r_m = -P, -p  # the contact points from each mass centre (C_M = main_point)
    Pi = z.Pi
    return [
        Equation("I.1", M * s.U0 - Pi, M * s.V0, "linear momentum of M, impulse -Pi at C_M"),
        Equation(
            "I.2", Sigma0 + r_M.cross(-Pi), s.main.angular_momentum(s.Omega0),
            "angular momentum of M about its mass centre",
        ),
        Equation("I.3", m * s.u0 + Pi, m * s.v0, "linear momentum of m, impulse Pi at C_m"),
        Equation(
            "I.4", sigma0 + r_m.cross(Pi), rdv_main.angular_momentum(s.omega0),
            "angular momentum of m about its mass centre",
        ),
        Equation(
            "I.5", (s.v0 + s.omega0.cross(r_m)) - (s.V0 + s.Omega0.cross(r_M)), z.u_plus,
            "velocity of C_m relative to C_M after the impulse",
        ),
    ]  # fmt: skip


def _residuals(eqs: Sequence[Equation]) -> list[sp.Matrix]:
    return [sp.Matrix(e.rhs) - sp.Matrix(e.lhs) for e in eqs]


# --------------------------------------------------------------------------
# The collision matrix


def collision(z: ImpactSymbols, defs: list[Block], eqs: Sequence[Equation]) -> tuple[Chain, dict]:
    """Solve the balances for the velocities in terms of Pi; read off K and u^-.

    Returns the chain (I^-1, i'^-1, W_M, W_m, K) and the velocities after the
    impulse ({V0, v0, Omega0, omega0, u_plus} in terms of Pi and the blocks)."""
    s = z.s
    M, m = s.main.mass, s.rdv.mass
    P, p, iM = block_symbols(defs, "P"), block_symbols(defs, "p"), block_symbols(defs, "iM")
    mu_r = block_symbols(defs, "mu_r")[0]
    res = _residuals(eqs)
    c = Chain()
    I_inv = inverse_blocks(
        c, "I", s.main.inertia, [0, 1, 2], "inverse of M's inertia tensor", r"\mathbf{I}"
    )
    i_inv = inverse_blocks(
        c, "iM", iM, [0, 1, 2], "inverse of m's inertia in main axes", r"\mathbf{i}'"
    )
    W_M = c.add(
        BlockSpec(
            "W_M", "change of M's angular velocity per unit impulse, I^-1 [P]x^T", r"\mathbf{W}_M"
        ),
        I_inv * skew(P).T,
    ).symbols
    W_m = c.add(
        BlockSpec(
            "W_m",
            "change of m's angular velocity per unit impulse, i'^-1 [p]x",
            r"\mathbf{W}_m",
        ),
        i_inv * skew(p),
    ).symbols
    # Each balance is linear in its unknown, with the body's mass or inertia as matrix.
    sol: dict[str, sp.Matrix] = {}
    known = light([*defs, *c.blocks])
    for k, (unknown, name, matrix, inverse, mine) in enumerate(
        (
            (s.V0, "V0", M * sp.eye(3), sp.eye(3) / M, s.U0 - z.Pi / M),
            (s.Omega0, "Omega0", s.main.inertia, I_inv, s.Lambda0 - W_M * z.Pi),
            (s.v0, "v0", m * sp.eye(3), sp.eye(3) / m, s.u0 + z.Pi / m),
            (s.omega0, "omega0", iM, i_inv, s.lambda0 - W_m * z.Pi),
        )
    ):
        A, b = linear_parts(res[k], unknown)
        if not same(A, matrix):
            raise AssertionError(f"impact: balance {k + 1} is not {name}'s mass or inertia")
        check(inverse * b, mine, known, f"{name} from balance {k + 1}")
        sol[name] = mine
    sub = {
        sym: v for name, unknown in (("V0", s.V0), ("v0", s.v0), ("Omega0", s.Omega0),
                                     ("omega0", s.omega0))
        for sym, v in zip(unknown, sol[name], strict=True)
    }  # fmt: skip
    A, b = linear_parts(res[4].xreplace(sub), z.u_plus)
    u = b  # (res = u_plus - u(Pi)): u_plus = u(Pi)
    if not same(A, sp.eye(3)):
        raise AssertionError("impact: the kinematic relation is not explicit in u_plus")
    K_raw = u.jacobian(z.Pi)
    u_minus = u.xreplace(dict.fromkeys(z.Pi, 0))
    check(u_minus, block_symbols(defs, "qdot_m"), light(defs), "u^- is the torque-free qdot_c^-")
    check(u, u_minus + K_raw * z.Pi, [], "u is affine in Pi")
    K_form = sp.eye(3) / mu_r + skew(P) * W_M - skew(p) * W_m  # contact's cheap K0
    check(K_raw, K_form, light(defs), "K through W_M, W_m")
    r_M, r_m = -P, -p
    contract = (1 / M + 1 / m) * sp.eye(3) - skew(r_m) * i_inv * skew(r_m)
    contract -= skew(r_M) * I_inv * skew(r_M)
    check(K_form, contract, known, "K = (1/M + 1/m) 1 - [r_m]x i'^-1 [r_m]x - [r_M]x I^-1 [r_M]x")
    check(K_form, K_form.T, known, "K symmetric")
    K = c.add(
        BlockSpec(
            "K",
            "collision matrix, u = u^- + K Pi: inverse effective mass at the contact point",
            r"\mathbf{K}",
            symmetric=True,
        ),
        K_form,
    ).symbols
    sol["u_plus"] = block_symbols(defs, "qdot_m") + K * z.Pi
    return c, sol


def energy_work_identity(z: ImpactSymbols, defs: Sequence[Block], eqs: Sequence[Equation]) -> None:
    """T^+ - T^- = 1/2 Pi . (u^- + u^+) modulo the balances, as an identity in
    the unknowns (the certificate: each balance's residual times the mean of
    its body's velocities)."""
    s = z.s
    m = s.rdv.mass
    iM = block_symbols(defs, "iM")
    rdv_main = RigidBody("m", m, iM, s.rdv.structure)
    dT = (
        s.main.kinetic_energy(s.V0, s.Omega0)
        + rdv_main.kinetic_energy(s.v0, s.omega0)
        - s.main.kinetic_energy(s.U0, s.Lambda0)
        - rdv_main.kinetic_energy(s.u0, s.lambda0)
    )
    r = _residuals(eqs)
    work = HALF * z.Pi.dot(block_symbols(defs, "qdot_m") + z.u_plus)
    certificate = HALF * (
        r[0].dot(s.V0 + s.U0)
        + r[1].dot(s.Omega0 + s.Lambda0)
        + r[2].dot(s.v0 + s.u0)
        + r[3].dot(s.omega0 + s.lambda0)
        - z.Pi.dot(r[4])
    )
    check(dT, work + certificate, light(defs), "T^+ - T^- = 1/2 Pi.(u^- + u^+)")


# --------------------------------------------------------------------------
# Shared pieces of the four functions


def _velocity_outputs(s: ContactSymbols) -> list[Port]:
    return [
        Port("V0", s.V0, "velocity of M after impact [m/s]", r"\mathbf{V}_0"),
        Port("v0", s.v0, "velocity of m after impact [m/s]", r"\mathbf{v}_0"),
        Port(
            "Omega0", s.Omega0, "angular velocity of M after impact [rad/s]",
            r"\boldsymbol{\Omega}_0",
        ),
        Port(
            "omega0", s.omega0, "angular velocity of m after impact [rad/s]",
            r"\boldsymbol{\omega}_0",
        ),
    ]  # fmt: skip


def _after(
    z: ImpactSymbols, c: Chain, Pi: sp.Matrix, defs: Sequence[Block], u_plus: sp.Matrix
) -> None:
    """Blocks of the velocities after an impulse Pi (the paper's chain)."""
    s = z.s
    M, m = s.main.mass, s.rdv.mass
    W_M, W_m = c.sym("W_M"), c.sym("W_m")
    c.own("V0", s.V0, s.U0 - Pi / M, "V0 after the impulse, balance (I.1)")
    c.own("v0", s.v0, s.u0 + Pi / m, "v0 after the impulse, balance (I.3)")
    c.own("Omega0", s.Omega0, s.Lambda0 - W_M * Pi, "Omega0 after the impulse, balance (I.2)")
    c.own("omega0", s.omega0, s.lambda0 - W_m * Pi, "omega0 after the impulse, balance (I.4)")
    c.own(
        "u_p", z.u_plus, u_plus, "velocity of C_m relative to C_M after the impulse",
        r"\mathbf{u}^+",
    )  # fmt: skip


def _response_outputs(
    z: ImpactSymbols,
    defs: Sequence[Block],
    Pi: sp.Matrix,
    energy_loss: sp.Expr,
    middle: Sequence[Port] = (),
    last: Sequence[Port] = (),
) -> list[Port]:
    """The outputs in the contract's order: the velocities, impulse, torque,
    energy_loss, H0c, ``middle``, the three relative velocities, ``last``."""
    s = z.s
    return [
        *_velocity_outputs(s),
        Port("impulse", -Pi, "contact impulse on M, -Pi [N s]", r"\mathbf{I}_c"),
        Port(
            "torque", sp.zeros(3, 1), "concentrated contact torque on M, zero at a point [N m s]",
            r"\boldsymbol{\tau}_c",
        ),
        Port(
            "energy_loss", sp.Matrix([energy_loss]),
            "kinetic energy before minus after, minus the work of the impulse [J]", r"\Delta T",
        ),
        Port(
            "H0c", block_symbols(defs, "H0c"), "system angular momentum about the CMC [kg m^2/s]",
            r"\mathbf{H}_0^{\mathrm{c}}",
        ),
        *middle,
        Port(
            "separation_velocity", z.u_plus,
            "velocity of C_m relative to C_M after impact, u^+ [m/s]", r"\mathbf{u}^+",
        ),
        Port(
            "relative_velocity", z.u_plus,
            "velocity of C_m relative to C_M just after impact, qdot_c [m/s]",
            r"\dot{\mathbf{q}}_c",
        ),
        Port(
            "relative_angular_velocity", s.omega0 - s.Omega0,
            "angular velocity of m relative to M just after impact, nu0 [rad/s]",
            r"\boldsymbol{\nu}_0",
        ),
        *last,
    ]  # fmt: skip


def _normal_ports(z: ImpactSymbols) -> list[Port]:
    return [
        Port(
            "normal", z.normal,
            "contact normal from M into m, main axes, normalised inside [1]", r"\mathbf{N}",
        ),
        Port(
            "restitution", sp.Matrix([z.e]), "Stronge's energetic coefficient of restitution", "e"
        ),
    ]  # fmt: skip


def _contact_ports(Pn, friction_impulse, energy_loss_friction) -> tuple[list[Port], list[Port]]:
    """(middle, last) of :func:`_response_outputs` for the contact_impact functions."""
    middle = [
        Port("normal_impulse", sp.Matrix([Pn]), "normal impulse on m, P_n = Pi . n [N s]", "P_n"),
        Port(
            "friction_impulse",
            friction_impulse,
            "tangential part of the impulse on M, -(Pi - P_n n) [N s]",
            r"\mathbf{F}_t",
        ),
    ]
    last = [
        Port(
            "energy_loss_friction",
            sp.Matrix([energy_loss_friction]),
            "kinetic energy lost to friction [J]",
            r"\Delta T_f",
        )
    ]
    return middle, last  # fmt: skip


def _unit_normal(z: ImpactSymbols, c: Chain) -> sp.Matrix:
    norm = sp.sqrt(sum((x**2 for x in z.normal), sp.Integer(0)))
    return c.add(
        BlockSpec("n", "unit contact normal, normal/|normal|", r"\mathbf{n}"), z.normal / norm
    ).symbols


# --------------------------------------------------------------------------
# The four derivations


@functools.cache
def _base() -> tuple[ImpactSymbols, list[Block], list[Equation], Chain, dict]:
    z = ImpactSymbols()
    defs = definitions(z.s)
    eqs = balances(z, defs)
    chain, sol = collision(z, defs, eqs)
    energy_work_identity(z, defs, eqs)
    return z, defs, eqs, chain, sol


def _numeric_W(z: ImpactSymbols, defs: list[Block], chain: Chain) -> list[Block]:
    """W_M and W_m by LDL^T solves of I W_M = [P]x^T and i' W_m = [p]x (proven)."""
    s = z.s
    P, p, iM = block_symbols(defs, "P"), block_symbols(defs, "p"), block_symbols(defs, "iM")
    inv = inverse_blocks_of(chain)
    out: list[Block] = []
    for name, A, rhs, what in (
        ("W_M", s.main.inertia, skew(P).T, "I W_M = [P]x^T"),
        ("W_m", iM, skew(p), "i' W_m = [p]x"),
    ):
        blk = next(b for b in chain.blocks if b.name == name)
        solves_like(A, rhs, blk.value, inv, name)
        new, _ = ldl_solve(name, A, rhs, what, blk.symbols, refine=False)
        out += new
    return out


def _common_outputs_check(cf_outputs: Sequence[Port], names: Sequence[str]) -> None:
    got = [p.name for p in cf_outputs]
    if got != list(names):
        raise AssertionError(f"impact: outputs {got} are not the contract's {list(names)}")


RESPONSE_OUTPUTS = (
    "V0", "v0", "Omega0", "omega0", "impulse", "torque", "energy_loss", "H0c",
    "separation_velocity", "relative_velocity", "relative_angular_velocity",
)  # fmt: skip
CONTACT_OUTPUTS = (
    *RESPONSE_OUTPUTS[:8], "normal_impulse", "friction_impulse", *RESPONSE_OUTPUTS[8:],
    "energy_loss_friction",
)  # fmt: skip


@register("impact_collision")
def impact_collision() -> ClosedForm:
    """The collision matrix K and the approach velocity u^- of the contact points."""
    z, defs, eqs, chain, _ = _base()
    u_minus = block_symbols(defs, "qdot_m")
    outputs = [
        Port(
            "K", chain.sym("K"), "collision matrix, u = u^- + K Pi, main axes [1/kg]",
            r"\mathbf{K}",
        ),
        Port(
            "u_minus", u_minus, "velocity of C_m relative to C_M before impact, u^- [m/s]",
            r"\dot{\mathbf{q}}_c^-",
        ),
    ]  # fmt: skip
    K_blk = next(b for b in chain.blocks if b.name == "K")
    numeric = [*defs, *_numeric_W(z, defs, chain), K_blk]
    return ClosedForm(
        name="impact_collision",
        module=__name__,
        summary="Point impact: the collision matrix K from the momentum balances of the bodies",
        inputs=common_inputs(z.s),
        outputs=outputs,
        blocks=[*defs, *chain.blocks],
        equations=eqs,
        numeric_blocks=numeric,
    )


@register("impact_response")
def impact_response() -> ClosedForm:
    """The state after a given impulse Pi on m (-Pi on M) at the contact point."""
    z, defs, eqs, chain, sol = _base()
    s = z.s
    P, p, iM = block_symbols(defs, "P"), block_symbols(defs, "p"), block_symbols(defs, "iM")
    mu_r = block_symbols(defs, "mu_r")[0]
    u_minus = block_symbols(defs, "qdot_m")
    c = Chain(chain.blocks)
    _after(z, c, z.Pi, defs, sol["u_plus"])
    energy_loss = -HALF * z.Pi.dot(u_minus + z.u_plus)
    outputs = _response_outputs(z, defs, z.Pi, energy_loss)
    _common_outputs_check(outputs, RESPONSE_OUTPUTS)
    # Numeric: one LDL^T solve per body for the change of its angular velocity.
    inv = inverse_blocks_of(chain)
    dOm, dom = rotation("dOmega0"), rotation("domega0")
    n = Chain()
    paper_dOm = -next(b for b in chain.blocks if b.name == "W_M").value * z.Pi
    paper_dom = -next(b for b in chain.blocks if b.name == "W_m").value * z.Pi
    solves_like(s.main.inertia, P.cross(z.Pi), paper_dOm, inv, "change of Omega0")
    solves_like(iM, z.Pi.cross(p), paper_dom, inv, "change of omega0")
    n.blocks += ldl_solve("dOmega0", s.main.inertia, P.cross(z.Pi), "I dOmega0 = P x Pi", dOm,
                          refine=False)[0]  # fmt: skip
    n.blocks += ldl_solve("domega0", iM, z.Pi.cross(p), "i' domega0 = Pi x p", dom,
                          refine=False)[0]  # fmt: skip
    n.own("V0", s.V0, s.U0 - z.Pi / s.main.mass, "V0 after the impulse")
    n.own("v0", s.v0, s.u0 + z.Pi / s.rdv.mass, "v0 after the impulse")
    n.own("Omega0", s.Omega0, s.Lambda0 + dOm, "Omega0 after the impulse")
    n.own("omega0", s.omega0, s.lambda0 + dom, "omega0 after the impulse")
    n.own(
        "u_p", z.u_plus, u_minus + z.Pi / mu_r + p.cross(dom) - P.cross(dOm),
        "velocity of C_m relative to C_M after the impulse",
    )  # fmt: skip
    W_M, W_m = chain.sym("W_M"), chain.sym("W_m")
    solved = dict(zip(dOm, -W_M * z.Pi, strict=True)) | dict(zip(dom, -W_m * z.Pi, strict=True))
    prove_numeric(n.blocks, c.blocks, solved, opaque(defs, c), "impact_response")
    return ClosedForm(
        name="impact_response",
        module=__name__,
        summary="Point impact: the state after a given impulse at the contact point",
        inputs=[
            *common_inputs(s),
            Port(
                "Pi",
                z.Pi,
                "impulse on m at the contact point, main axes [N s]",
                r"\boldsymbol{\Pi}",
            ),
        ],  # fmt: skip
        outputs=outputs,
        blocks=[*defs, *c.blocks],
        equations=eqs,
        numeric_blocks=[*defs, *n.blocks],
    )


@register("contact_impact_frictionless")
def contact_impact_frictionless() -> ClosedForm:
    """Frictionless impact with Stronge's energetic restitution, in closed form."""
    z, defs, eqs, chain, _ = _base()
    s = z.s
    P, p, iM = block_symbols(defs, "P"), block_symbols(defs, "p"), block_symbols(defs, "iM")
    mu_r = block_symbols(defs, "mu_r")[0]
    u_minus = block_symbols(defs, "qdot_m")
    c = Chain(chain.blocks)
    nvec = _unit_normal(z, c)
    K = c.sym("K")
    un = c.add(BlockSpec("un", "normal approach velocity, u^- . n", r"u_n^-"), [u_minus.dot(nvec)])
    kn = c.add(BlockSpec("kn", "normal compliance n . K n", r"k_n"), [nvec.dot(K * nvec)])
    un, kn = un.symbols[0], kn.symbols[0]
    # Frictionless: Pi = P_n n throughout, so u_n(P_n) = u_n^- + k_n P_n.
    Pn_sym = sp.Symbol("Pn", real=True)
    Pi_of = Pn_sym * nvec
    u_of = u_minus + K * Pi_of
    check(u_of.dot(nvec), un + kn * Pn_sym, c.blocks[-2:], "u_n(P_n) = u_n^- + k_n P_n")
    point = {un: -1, kn: sp.Rational(3, 2), z.e: sp.Rational(1, 2)}
    _, Wc, Pf = energetic_end(un, kn, z.e, point)
    Pn = c.add(BlockSpec("Pn", "normal impulse at the end of the impact", "P_n"), [Pf]).symbols[0]
    Pi = c.add(BlockSpec("Pi", "impulse on m, P_n n", r"\boldsymbol{\Pi}"), Pn * nvec).symbols
    _after(z, c, Pi, defs, u_minus + K * Pi)
    # The work of the impulse, reduced to the normal velocity and compliance.
    work_loss = -HALF * Pi.dot(u_minus + z.u_plus)
    reduced = sp.factor((-HALF * Pn_sym * (2 * un + kn * Pn_sym)).xreplace({Pn_sym: Pf}))
    check(
        work_loss.xreplace(dict(c.blocks[-1].pairs())).xreplace(
            dict(zip(Pi, Pn * nvec, strict=True))
        ),
        reduced,
        [b for b in c.blocks if b.name in ("un", "kn", "Pn")],
        "frictionless energy loss as the work of the impulse",
    )
    check(reduced, -(1 - z.e**2) * Wc, [], "frictionless loss = (1 - e^2)|W_c|")
    # Defining conditions: u^+ . n = -e u^- . n; no tangential impulse.
    check(
        (u_minus + K * Pi).dot(nvec).xreplace(dict(zip(Pi, Pn * nvec, strict=True))),
        -z.e * un,
        [b for b in c.blocks if b.name in ("Pn", "un", "kn")],
        "frictionless restitution u^+.n = -e u^-.n",
    )
    friction = -(Pi - Pn * nvec)
    check(
        friction.xreplace(dict(zip(Pi, Pn * nvec, strict=True))), sp.zeros(3, 1), [], "no friction"
    )
    middle, last = _contact_ports(Pn, sp.zeros(3, 1), sp.Integer(0))
    outputs = _response_outputs(z, defs, Pi, reduced, middle, last)
    _common_outputs_check(outputs, CONTACT_OUTPUTS)
    # Numeric: K n = n/mu_r - P x x_M + p x x_m with I x_M = P x n, i' x_m = n x p.
    inv = inverse_blocks_of(chain)
    W_M = next(b for b in chain.blocks if b.name == "W_M").value
    W_m = next(b for b in chain.blocks if b.name == "W_m").value
    xM, xm = translation("xM"), translation("xm")
    num = Chain([b for b in c.blocks if b.name in ("n", "un")])
    solves_like(s.main.inertia, P.cross(nvec), -W_M * nvec, inv, "x_M")
    solves_like(iM, nvec.cross(p), -W_m * nvec, inv, "x_m")
    num.blocks += ldl_solve("xM", s.main.inertia, P.cross(nvec), "I x_M = P x n", xM,
                            refine=False)[0]  # fmt: skip
    num.blocks += ldl_solve("xm", iM, nvec.cross(p), "i' x_m = n x p", xm, refine=False)[0]
    Kn = num.add(BlockSpec("Kn", "K n"), nvec / mu_r - P.cross(xM) + p.cross(xm)).symbols
    num.own("kn", sp.Matrix([kn]), [nvec.dot(Kn)], "normal compliance n . K n")
    num.blocks += [b for b in c.blocks if b.name in ("Pn", "Pi")]
    num.own("V0", s.V0, s.U0 - Pi / s.main.mass, "V0 after the impact")
    num.own("v0", s.v0, s.u0 + Pi / s.rdv.mass, "v0 after the impact")
    num.own("Omega0", s.Omega0, s.Lambda0 + Pn * xM, "Omega0 after the impact")
    num.own("omega0", s.omega0, s.lambda0 + Pn * xm, "omega0 after the impact")
    num.own("u_p", z.u_plus, u_minus + Pn * Kn, "velocity of C_m relative to C_M after impact")
    W_M, W_m = chain.sym("W_M"), chain.sym("W_m")
    solved = dict(zip(xM, -W_M * nvec, strict=True)) | dict(zip(xm, -W_m * nvec, strict=True))
    prove_numeric(num.blocks, c.blocks, solved, opaque(defs, c), "contact_impact_frictionless")
    return ClosedForm(
        name="contact_impact_frictionless",
        module=__name__,
        summary="Frictionless point impact with Stronge's energetic restitution",
        inputs=[*common_inputs(s), *_normal_ports(z)],
        outputs=outputs,
        blocks=[*defs, *c.blocks],
        equations=eqs,
        numeric_blocks=[*defs, *num.blocks],
    )


@register("contact_impact_sticking")
def contact_impact_sticking() -> ClosedForm:
    """Sticking impact (mu = inf): u_t held at 0, energetic restitution, in closed form."""
    z, defs, eqs, chain, _ = _base()
    s = z.s
    u_minus = block_symbols(defs, "qdot_m")
    c = Chain(chain.blocks)
    nvec = _unit_normal(z, c)
    K = c.sym("K")
    adj = c.add(
        BlockSpec("adj_K", "adjugate of K (explicit cofactors)", r"\operatorname{adj} \mathbf{K}",
                  symmetric=True),
        adjugate(K),
    ).symbols  # fmt: skip
    det = c.add(
        BlockSpec("det_K", "determinant of K", r"\det \mathbf{K}"),
        [sum((K[0, k] * adj[k, 0] for k in range(3)), sp.Integer(0))],
    ).symbols[0]
    g = c.add(BlockSpec("g", "K^-1 u^-", r"\mathbf{g}"), adj * u_minus / det).symbols
    h = c.add(BlockSpec("h", "K^-1 n", r"\mathbf{h}"), adj * nvec / det).symbols
    inv_K = [b for b in c.blocks if b.name in ("adj_K", "det_K")]
    check(K * adj, det * sp.eye(3), inv_K[:1] + inv_K[1:], "K adj K = det K 1")
    # 1. A tangential impulse stops the slip at once (mu = inf): Pi_1 . n = 0 and
    #    u_1 = u_n1 n, so Pi_1 = K^-1 (u_1 - u^-) = u_n1 h - g.
    un1_s = sp.Symbol("u_n1", real=True)
    (un1_value,) = sp.solve(nvec.dot(un1_s * h - g), un1_s)
    ks = c.add(BlockSpec("ks", "normal compliance while sticking, n . K^-1 n", "k_s"),
               [nvec.dot(h)]).symbols[0]  # fmt: skip
    un1 = c.add(
        BlockSpec("un1", "normal velocity once the slip is stopped", r"u_{n1}"),
        [sp.factor(un1_value.xreplace({nvec.dot(h): ks}))],
    ).symbols[0]
    check(nvec.dot(un1 * h - g), sp.Integer(0), c.blocks[-2:], "the stopping impulse is tangential")
    # 2. Sticking: du = K dPi with u_t = 0, so dPi = h du_n and dP_n = k_s du_n.
    point = {un1: -1, ks: sp.Rational(2, 3), z.e: sp.Rational(1, 2)}
    _, Wc, Pf = energetic_end(un1, 1 / ks, z.e, point)
    u_end = un1 + Pf / ks
    u_plus = u_end * nvec
    Pi = c.add(BlockSpec("Pi", "impulse on m, K^-1 (u^+ - u^-)", r"\boldsymbol{\Pi}"),
               sp.expand(u_end) * h - g).symbols  # fmt: skip
    Pn = c.add(BlockSpec("Pn", "normal impulse, Pi . n", "P_n"), [Pi.dot(nvec)]).symbols[0]
    _after(z, c, Pi, defs, u_plus)
    # g, h, k_s, u_n1 and Pi one level down; adj K stays symbols (symmetric).
    stick = [b for b in c.blocks if b.name in ("g", "h", "ks", "un1", "Pi")]
    KA = det * sp.eye(3)  # K adj K, proven above
    K_Pi = sp.expand(u_end) * KA * nvec / det - KA * u_minus / det  # K (u_end h - g)
    check(u_minus + K_Pi, u_plus, stick, "u^+ = u^- + K Pi")
    unit = [b for b in c.blocks if b.name == "n"]
    check(u_plus - u_plus.dot(nvec) * nvec, sp.zeros(3, 1), unit, "sticking: u_t^+ = 0")
    check(u_plus.dot(nvec), -z.e * un1, unit, "sticking: u^+ . n = -e u_n1")
    check(Pf, Pi.dot(nvec), stick, "P_f = Pi . n")
    # Energy: (1 - e^2)|W_c| by the normal impulse, and the work of the stopping impulse.
    w = u_minus - un1 * nvec
    friction_loss = HALF * w.dot(g - un1 * h)
    check(
        -HALF * (un1 * h - g).dot(u_minus + un1 * nvec), friction_loss, stick,
        "friction loss as the work of the stopping impulse",
    )  # fmt: skip
    normal_loss = sp.factor(-(1 - z.e**2) * Wc)
    check(
        -HALF * Pi.dot(u_minus + u_plus), normal_loss + friction_loss, stick,
        "sticking energy loss = (1 - e^2)|W_c| + friction loss",
    )  # fmt: skip
    middle, last = _contact_ports(Pn, -(Pi - Pn * nvec), friction_loss)
    # u^- . n as well: an impact needs it < 0, and a sticking impact's P_n > 0
    # says u_n1 < 0 only (a slip stopped at once can turn separating points
    # inwards); the batched contact() checks it from this output, one pass
    last.append(
        Port(
            "approach_velocity", sp.Matrix([u_minus.dot(nvec)]),
            "normal velocity of C_m relative to C_M before impact, u^- . n [m/s]", r"u_n^-",
        )
    )  # fmt: skip
    outputs = _response_outputs(z, defs, Pi, normal_loss + friction_loss, middle, last)
    _common_outputs_check(outputs, (*CONTACT_OUTPUTS, "approach_velocity"))
    numeric = numeric_sticking(z, defs, chain, c, nvec, g, h, un1)
    return ClosedForm(
        name="contact_impact_sticking",
        module=__name__,
        summary="Sticking point impact (mu = inf) with Stronge's energetic restitution",
        inputs=[*common_inputs(s), *_normal_ports(z)],
        outputs=outputs,
        blocks=[*defs, *c.blocks],
        equations=eqs,
        numeric_blocks=numeric,
    )
