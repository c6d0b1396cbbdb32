"""Initial contact, impulsive: Eqs. (1)-(10), and the appendix variant.

Two models are assembled from the body descriptions:

``prescribed``
    Linear momentum (1), angular momentum about the contact point (2), and the
    kinematic conditions (3)-(4) with q̇_c and ν0 given.
``torque-free`` (appendix)
    (1) and (3) hold; (2) and (4) are replaced by conservation of each
    vehicle's angular momentum about the contact point (zero contact torque).

Both are linear in (V0, v0, Ω0, ω0) and are solved by block elimination down
to one 3x3 system for Ω0, written with explicit cofactors of a named matrix.
The impulse I_c follows from (9) and the torque τ_c on M from (10).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derive.bodies import RigidBody, Structure, direction_cosines, rotation, scalar, translation
from derive.closed_form import (
    Block,
    BlockSpec,
    ClosedForm,
    Equation,
    Port,
    Step,
    block_eliminate,
    make_block,
    recognise,
)
from derive.registry import register

MODELS = ("prescribed", "torque-free")
MOMENTUM_TAGS = ("1", "2", "2'", "4'")


@dataclass(frozen=True)
class ContactSymbols:
    """Inputs and unknowns of the contact phase, in main axes at contact."""

    main: RigidBody
    rdv: RigidBody
    U0: sp.Matrix
    Lambda0: sp.Matrix
    u0: sp.Matrix
    lambda0: sp.Matrix
    C: sp.Matrix
    main_point: sp.Matrix  # C_M from M's mass centre, main axes: P = -main_point
    rendezvous_point: sp.Matrix  # C_m from m's mass centre, rendezvous axes: p = -C rho
    qdot_c: sp.Matrix
    nu0: sp.Matrix
    V0: sp.Matrix
    v0: sp.Matrix
    Omega0: sp.Matrix
    omega0: sp.Matrix


def contact_symbols(structure: Structure = "general") -> ContactSymbols:
    return ContactSymbols(
        main=RigidBody.symbolic("M", "M", "I", structure),
        rdv=RigidBody.symbolic("m", "m", "i", structure),
        U0=translation("U0", structure),
        Lambda0=rotation("Lambda0", structure),
        u0=translation("u0", structure),
        lambda0=rotation("lambda0", structure),
        C=direction_cosines("delta0" if structure == "planar" else "C", structure),
        main_point=translation("cM", structure),
        rendezvous_point=translation("rho", structure),
        qdot_c=translation("qdot_c", structure),
        nu0=rotation("nu0", structure),
        V0=translation("V0", structure),
        v0=translation("v0", structure),
        Omega0=rotation("Omega0", structure),
        omega0=rotation("omega0", structure),
    )


def definitions(s: ContactSymbols) -> list[Block]:
    """Named intermediates that only re-express the inputs (Fig. 1, Eqs. 7, 8, 15, 16)."""
    M, m = s.main.mass, s.rdv.mass
    blocks: list[Block] = []

    def add(spec: BlockSpec, value: sp.Matrix) -> Block:
        blk = make_block(spec, value)
        blocks.append(blk)
        return blk

    e = add(BlockSpec("eps", "mass ratio m/M", r"\epsilon", "15"), sp.Matrix([m / M])).symbols[0]
    add(
        BlockSpec("mu_r", "reduced mass M m/(M+m) = m/(1+eps)", r"\mu_r", "16"),
        sp.Matrix([m / (1 + e)]),
    )
    P = add(BlockSpec("P", "contact point to M's mass centre", r"\mathbf{P}"), -s.main_point)
    p = add(BlockSpec("p", "contact point to m's mass centre", r"\mathbf{p}"), -s.C * s.rendezvous_point)
    q = add(BlockSpec("q", "m's mass centre relative to M's", r"\mathbf{q}"), p.symbols - P.symbols)
    iM = add(
        BlockSpec("iM", "inertia of m in main axes, C i C^T", r"\mathbf{i}'", symmetric=True),
        s.rdv.inertia_in_main_axes(s.C),
    )
    Sigma0 = add(
        BlockSpec("Sigma0", "angular momentum of M before contact", r"\boldsymbol{\Sigma}_0", "7"),
        s.main.angular_momentum(s.Lambda0),
    )
    rdv_main = RigidBody("m", m, iM.symbols, s.rdv.structure)
    sigma0 = add(
        BlockSpec("sigma0", "angular momentum of m before contact", r"\boldsymbol{\sigma}_0", "8"),
        rdv_main.angular_momentum(s.lambda0),
    )
    # CMC positions, Eq. (15); H0^c is the angular momentum about the CMC.
    R = -e / (1 + e) * q.symbols
    r = q.symbols / (1 + e)
    H0c = Sigma0.symbols + M * R.cross(s.U0) + sigma0.symbols + m * r.cross(s.u0)
    # Since M R + m r = 0 this is Sigma0 + sigma0 + mu_r q x (u0 - U0): recognised, checked.
    mu_r = blocks[1].symbols[0]
    H0c = recognise(
        H0c, Sigma0.symbols + sigma0.symbols + mu_r * q.symbols.cross(s.u0 - s.U0), blocks
    )
    add(
        BlockSpec("H0c", "system angular momentum about the CMC", r"\mathbf{H}_0^{\mathrm{c}}", "17"),
        H0c,
    )
    return blocks


def _sym(blocks: list[Block], name: str) -> sp.Matrix:
    return next(b for b in blocks if b.name == name).symbols


def assemble(s: ContactSymbols, model: str, defs: list[Block]) -> list[Equation]:
    """The governing equations from the momentum principles and kinematics."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    M, m = s.main.mass, s.rdv.mass
    P, p = _sym(defs, "P"), _sym(defs, "p")
    Sigma0, sigma0 = _sym(defs, "Sigma0"), _sym(defs, "sigma0")
    rdv_main = RigidBody("m", m, _sym(defs, "iM"), s.rdv.structure)
    H0 = s.main.angular_momentum(s.Omega0)  # Eq. (5)
    h0 = rdv_main.angular_momentum(s.omega0)  # Eq. (6)
    linear = Equation("1", M * s.U0 + m * s.u0, M * s.V0 + m * s.v0, "linear momentum")
    kinematic = Equation(
        "3",
        (s.v0 + p.cross(s.omega0)) - (s.V0 + P.cross(s.Omega0)),
        s.qdot_c,
        "prescribed velocity of C_m relative to C_M",
    )
    main_about_c = (Sigma0 + M * P.cross(s.U0), H0 + M * P.cross(s.V0))
    rdv_about_c = (sigma0 + m * p.cross(s.u0), h0 + m * p.cross(s.v0))
    if model == "prescribed":
        return [
            linear,
            Equation(
                "2",
                main_about_c[0] + rdv_about_c[0],
                main_about_c[1] + rdv_about_c[1],
                "system angular momentum about the contact point",
            ),
            kinematic,
            Equation("4", s.omega0 - s.Omega0, s.nu0, "prescribed relative angular velocity"),
        ]
    return [
        linear,
        Equation("2'", *main_about_c, "angular momentum of M about the contact point"),
        kinematic,
        Equation("4'", *rdv_about_c, "angular momentum of m about the contact point"),
    ]


def solve(s: ContactSymbols, model: str) -> ClosedForm:
    defs = definitions(s)
    eqs = assemble(s, model, defs)
    # Momentum balances read "before = after"; orient every residual so that
    # the unknowns enter with a positive sign (the named matrices are then the
    # physical, positive-definite inertias).
    residuals = [
        sp.Matrix(e.rhs) - sp.Matrix(e.lhs) if e.tag in MOMENTUM_TAGS else sp.Matrix(e.lhs) - sp.Matrix(e.rhs)
        for e in eqs
    ]
    mu_r = _sym(defs, "mu_r")[0]
    q, p = _sym(defs, "q"), _sym(defs, "p")
    iM = _sym(defs, "iM")
    eye = sp.eye(3)
    if model == "prescribed":
        steps = [
            Step(s.omega0, 3),
            Step(s.V0, 0),
            Step(s.v0, 2),
            Step(
                s.Omega0,
                1,
                matrix=BlockSpec(
                    "J0", "system inertia about the CMC at contact", r"\mathbf{I}_0^{\mathrm{c}}",
                    symmetric=True,
                ),
                rhs=BlockSpec("b0", "right-hand side of the system for Omega0", r"\mathbf{b}_0"),
            ),
        ]
        identify = {
            # Block elimination produces these; they are recognised (and checked)
            # as the CMC inertia and H0^c less the prescribed relative motion.
            "J0": s.main.inertia + iM + mu_r * (q.dot(q) * eye - q * q.T),
            "b0": _sym(defs, "H0c") - iM * s.nu0 - mu_r * q.cross(s.qdot_c - p.cross(s.nu0)),
        }
    else:
        steps = [
            Step(s.V0, 0),
            Step(s.v0, 2),
            Step(
                s.omega0,
                3,
                matrix=BlockSpec(
                    "Jm", "inertia of m about the contact point, reduced mass",
                    r"\mathbf{J}_m", symmetric=True,
                ),
            ),
            Step(
                s.Omega0,
                1,
                matrix=BlockSpec("K0", "Schur complement of the system for Omega0", r"\mathbf{K}_0"),
                rhs=BlockSpec("b0", "right-hand side of the system for Omega0", r"\mathbf{b}_0"),
            ),
        ]
        identify = {"Jm": iM + mu_r * (p.dot(p) * eye - p * p.T)}
    elim = block_eliminate(residuals, steps, context=defs, identify=identify)

    # The partial solutions, latest first, are a compact chain of definitions.
    solved = []
    for unknown, value in reversed(elim.partial):
        name = str(unknown[2] if unknown[0] == 0 else unknown[0]).rsplit("_", 1)[0]
        solved.append(make_block(BlockSpec(name, f"{name} just after contact"), value))
        # Keep the unknown's own symbols so later values refer to them.
        solved[-1] = Block(name, unknown, value, solved[-1].description)

    M, m = s.main.mass, s.rdv.mass
    P = _sym(defs, "P")
    rdv_main = RigidBody("m", m, iM, s.rdv.structure)
    # Angular momenta after contact, Eqs. (5)-(6), shared by (10) and the energy.
    momenta = [
        make_block(BlockSpec("H0", "angular momentum of M after contact", r"\mathbf{H}_0", "5"),
                   s.main.angular_momentum(s.Omega0)),
        make_block(BlockSpec("h0", "angular momentum of m after contact", r"\mathbf{h}_0", "6"),
                   rdv_main.angular_momentum(s.omega0)),
    ]
    H0, h0 = momenta[0].symbols, momenta[1].symbols
    Sigma0, sigma0 = _sym(defs, "Sigma0"), _sym(defs, "sigma0")
    impulse = M * (s.V0 - s.U0)  # Eq. (9)
    torque = H0 - Sigma0 - impulse.cross(P)  # Eq. (10)

    # Kinetic energy lost, T(0-) - T(0+), written per body as
    # 1/2 [m (v - u).(v + u) + (w - l).(h + s)]: the same quantity as the
    # difference of the two quadratic forms (the tensors are symmetric), but
    # with a third of the multiplications.
    def gain(mass, u, v, lam, om, sig, h):
        return (mass * (v - u).dot(v + u) + (om - lam).dot(h + sig)) / 2

    energy_loss = -(
        gain(M, s.U0, s.V0, s.Lambda0, s.Omega0, Sigma0, H0)
        + gain(m, s.u0, s.v0, s.lambda0, s.omega0, sigma0, h0)
    )

    inputs = [
        Port("M", sp.Matrix([M]), "mass of M [kg]", "M"),
        Port("I", s.main.inertia, "inertia tensor of M about its mass centre, main axes [kg m^2]", r"\mathbf{I}"),
        Port("U0", s.U0, "velocity of M before contact [m/s]", r"\mathbf{U}_0"),
        Port("Lambda0", s.Lambda0, "angular velocity of M before contact [rad/s]", r"\boldsymbol{\Lambda}_0"),
        Port("m", sp.Matrix([m]), "mass of m [kg]", "m"),
        Port("i", s.rdv.inertia, "inertia tensor of m about its mass centre, rendezvous axes [kg m^2]", r"\mathbf{i}"),
        Port("C", s.C, "DCM from rendezvous axes to main axes", r"\mathbf{C}"),
        Port("u0", s.u0, "velocity of m before contact [m/s]", r"\mathbf{u}_0"),
        Port("lambda0", s.lambda0, "angular velocity of m before contact [rad/s]", r"\boldsymbol{\lambda}_0"),
        Port("main_point", s.main_point, "contact point C_M from M's mass centre, main axes [m]", r"\mathbf{c}_M"),
        Port("rendezvous_point", s.rendezvous_point, "contact point C_m from m's mass centre, rendezvous axes [m]", r"\boldsymbol{\rho}"),
        Port("qdot_c", s.qdot_c, "velocity of C_m relative to C_M just after contact [m/s]", r"\dot{\mathbf{q}}_c"),
    ]
    if model == "prescribed":
        inputs.append(
            Port("nu0", s.nu0, "angular velocity of m relative to M just after contact [rad/s]", r"\boldsymbol{\nu}_0")
        )
    outputs = [
        Port("V0", s.V0, "velocity of M after contact [m/s]", r"\mathbf{V}_0"),
        Port("v0", s.v0, "velocity of m after contact [m/s]", r"\mathbf{v}_0"),
        Port("Omega0", s.Omega0, "angular velocity of M after contact [rad/s]", r"\boldsymbol{\Omega}_0"),
        Port("omega0", s.omega0, "angular velocity of m after contact [rad/s]", r"\boldsymbol{\omega}_0"),
        Port("impulse", impulse, "contact impulse I_c on M, Eq. (9) [N s]", r"\mathbf{I}_c"),
        Port("torque", torque, "concentrated contact torque tau_c on M, Eq. (10) [N m s]", r"\boldsymbol{\tau}_c"),
        Port("energy_loss", sp.Matrix([energy_loss]), "kinetic energy before minus after [J]", r"\Delta T"),
        Port("H0c", _sym(defs, "H0c"), "system angular momentum about the CMC [kg m^2/s]", r"\mathbf{H}_0^{\mathrm{c}}"),
    ]
    name = "contact_prescribed" if model == "prescribed" else "contact_torque_free"
    summary = (
        "Initial contact with prescribed relative motion, Eqs. (1)-(10)"
        if model == "prescribed"
        else "Initial contact with zero contact torque (appendix), Eqs. (1), (3), (9), (10)"
    )
    return ClosedForm(
        name=name,
        module=__name__,
        summary=summary,
        inputs=inputs,
        outputs=outputs,
        blocks=[*defs, *elim.blocks, *solved, *momenta],
        equations=eqs,
    )


@register("contact_prescribed")
def contact_prescribed() -> ClosedForm:
    """General 3-D contact with prescribed q̇_c and ν0, Eqs. (1)-(10)."""
    return solve(contact_symbols("general"), "prescribed")


@register("contact_torque_free")
def contact_torque_free() -> ClosedForm:
    """General 3-D contact with zero contact torque (appendix)."""
    return solve(contact_symbols("general"), "torque-free")
