"""Continuous maneuver: Eqs. (11)-(22), in main axes at t.

The rendezvous vehicle's motion relative to M is prescribed: q(t) with q̇'
and q̈' as seen in main axes, the attitude C(t) with the relative angular
velocity ν and its rate ν̇ as seen in main axes.  From the body descriptions:

- Eq. (14)-(15): the CMC positions R, r, solved from R + q = r, M R + m r = 0;
- Eq. (21), (23): q̇ and Ṙ by the transport theorem;
- Eq. (16)'s bracket h^c = H + h + M R x Ṙ + m r x ṙ, with H = I Ω (18) and
  h = C i Cᵀ ω, ω = Ω + ν, recognised as J Ω + C i Cᵀ ν + μ_r q x q̇' with the
  system inertia about the CMC J = I + C i Cᵀ + μ_r(|q|² 1 - q qᵀ);
- its rate as seen in main axes by the chain rule (Ċ = [ν]x C gives the rate
  of C i Cᵀ), and the balance of angular momentum about the CMC,
  d/dt(h^c) + Ω x h^c = N + R x F + n_m + r x f_m (uniform gravity acts at
  the CMC and gives no torque about it), solved for Ω̇ with explicit
  cofactors of J;
- Eq. (11), with the CMC accelerated by (F + f_m)/(M + m), and the
  docking-mechanism wrench from Newton's law for each body.

The control forces act on both bodies (the paper's generalisation, issue 23):
F and N = Σ L_k x F_k on M about its mass centre, f_m and n_m on m about its
mass centre (main axes at t).  With f_m = n_m = 0 every expression reduces
to the paper's: the extra terms are products with them, added last.

Two functions are registered: ``maneuver_rates`` (the right-hand side, with
the mechanism loads and h^c) and ``maneuver_angular_velocity`` (the
force-free first integral, Eq. 17, solved for Ω).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import sympy as sp

from derive.bodies import RigidBody, mass_ports, rotation, scalar, skew, translation
from derive.closed_form import (
    Block,
    BlockSpec,
    ClosedForm,
    Equation,
    Port,
    Step,
    block_eliminate,
    expand_blocks,
    ldl_replacement,
    ldl_solve,
    make_block,
    recognise,
    same,
)
from derive.kinematics import (
    dcm_rates,
    inertial_rate,
    quat_dcm,
    quat_rate,
    rates_of,
    time_derivative,
)
from derive.registry import register


def _sym(blocks: list[Block], name: str) -> sp.Matrix:
    return next(b for b in blocks if b.name == name).symbols


def quaternion(name: str) -> sp.Matrix:
    """A scalar-first quaternion [name_1 (scalar), name_2, name_3, name_4]."""
    return sp.Matrix([scalar(f"{name}_{k}") for k in (1, 2, 3, 4)])


def cmc_inertia_form(I: sp.Matrix, iM: sp.Matrix, mu_r: sp.Expr, q: sp.Matrix) -> sp.Matrix:
    """I + C i Cᵀ + μ_r(|q|² 1 - q qᵀ): the system inertia about the CMC."""
    return I + iM + mu_r * (q.dot(q) * sp.eye(3) - q * q.T)


@dataclass
class Chain:
    """Named intermediates in definition order (each may use the earlier ones)."""

    blocks: list[Block]

    def add(self, spec: BlockSpec, value: sp.Matrix) -> sp.Matrix:
        blk = make_block(spec, sp.Matrix(value))
        self.blocks.append(blk)
        return blk.symbols

    def keep(
        self,
        name: str,
        symbols: sp.Matrix,
        value: sp.Matrix,
        description: str,
        latex: str = "",
        tag: str = "",
    ) -> sp.Matrix:
        """A block that keeps given symbols (an unknown once it is solved)."""
        self.blocks.append(Block(name, symbols, sp.Matrix(value), description, latex, tag))
        return symbols


@dataclass(frozen=True)
class RelativeMotion:
    """Symbols of the two-body system with m's motion relative to M prescribed."""

    main: RigidBody
    rdv: RigidBody
    C: sp.Matrix  # rendezvous -> main axes
    q: sp.Matrix  # m's mass centre relative to M's, main axes
    qdot_rel: sp.Matrix  # q̇', as seen in main axes
    nu: sp.Matrix  # angular velocity of m relative to M, main axes
    Omega: sp.Matrix  # angular velocity of M, main axes


@dataclass(frozen=True)
class SystemMomentum:
    """The named quantities h^c is made of (block symbols)."""

    eps: sp.Expr
    mu_r: sp.Expr
    iM: sp.Matrix  # C i Cᵀ
    R: sp.Matrix  # CMC -> M's mass centre, Eq. (15)
    qdot: sp.Matrix  # Eq. (21)
    J_form: sp.Matrix  # system inertia about the CMC, in block symbols
    h_rel: sp.Matrix  # C i Cᵀ ν + μ_r q x q̇' (block)
    derived: sp.Matrix  # h^c as assembled from the bodies, Eq. (16)'s bracket
    structured: sp.Matrix  # J Ω + h_rel, recognised equal to ``derived``


def mass_blocks(chain: Chain, M: sp.Expr, m: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    eps = chain.add(BlockSpec("eps", "mass ratio m/M", r"\epsilon", "15"), sp.Matrix([m / M]))[0]
    mu_r = chain.add(
        BlockSpec("mu_r", "reduced mass M m/(M+m) = m/(1+eps)", r"\mu_r", "16"),
        sp.Matrix([m / (1 + eps)]),
    )[0]
    return eps, mu_r


def cmc_positions(M: sp.Expr, m: sp.Expr, q: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix]:
    """R and r from Eq. (14): R + q = r and M R + m r = 0 (definition of the CMC)."""
    R, r = sp.Matrix(sp.symbols("_R1:4")), sp.Matrix(sp.symbols("_r1:4"))
    eqs = [*(R + q - r), *(M * R + m * r)]
    sol = sp.solve(eqs, [*R, *r], dict=True)[0]
    return R.xreplace(sol), r.xreplace(sol)


def system_momentum(chain: Chain, s: RelativeMotion, emit_qdot: bool = True) -> SystemMomentum:
    """Assemble h^c (Eqs. 13-18, 21) and recognise its structured form.

    With ``emit_qdot`` false (Ω still unknown) q̇ is kept out of the emitted
    chain and only used to check the recognition.
    """
    M, m = s.main.mass, s.rdv.mass
    eps, mu_r = mass_blocks(chain, M, m)
    iM = chain.add(
        BlockSpec("iM", "inertia of m in main axes, C i C^T", r"\mathbf{i}'", symmetric=True),
        s.rdv.inertia_in_main_axes(s.C),
    )
    R_sol, r_sol = cmc_positions(M, m, s.q)
    R = recognise(R_sol, -eps / (1 + eps) * s.q, chain.blocks)
    r = recognise(r_sol, s.q / (1 + eps), chain.blocks)
    R = chain.add(BlockSpec("R", "CMC to M's mass centre", r"\mathbf{R}", "15"), R)
    if emit_qdot:  # the moment arm of m's control forces about the CMC (rates only)
        chain.add(BlockSpec("r", "CMC to m's mass centre", r"\mathbf{r}", "15"), r)
    # Eq. (21): q̇ by the transport theorem, q' being q as seen in main axes.
    qdot_value = inertial_rate(s.q, rates_of(s.q, s.qdot_rel), s.Omega)
    qspec = BlockSpec("qdot", "inertial velocity of m relative to M", r"\dot{\mathbf{q}}", "21")
    qblk = make_block(qspec, qdot_value)
    if emit_qdot:
        chain.blocks.append(qblk)
    qdot, scratch = qblk.symbols, [*chain.blocks, *([] if emit_qdot else [qblk])]
    # Eq. (23): Ṙ, ṙ by the transport theorem, checked against -eps/(1+eps) q̇.
    q_rates = rates_of(s.q, s.qdot_rel)
    Rdot = inertial_rate(R_sol, q_rates, s.Omega)
    rdot = inertial_rate(r_sol, q_rates, s.Omega)
    Rdot = recognise(Rdot, -eps / (1 + eps) * qdot, scratch)
    rdot = recognise(rdot, qdot / (1 + eps), scratch)
    # Eq. (13)/(16): angular momentum of each body about the CMC.
    rdv_main = RigidBody("m", m, iM, s.rdv.structure)
    H = s.main.angular_momentum(s.Omega)  # Eq. (18)
    h = rdv_main.angular_momentum(s.Omega + s.nu)  # Eq. (6) with ω = Ω + ν
    derived = H + M * R.cross(Rdot) + h + m * r.cross(rdot)
    h_rel = chain.add(
        BlockSpec(
            "h_rel",
            "angular momentum about the CMC of the prescribed relative motion, "
            "C i C^T nu + mu_r q x qdot'",
            r"\mathbf{h}_\nu",
        ),
        iM * s.nu + mu_r * s.q.cross(s.qdot_rel),
    )
    J_form = cmc_inertia_form(s.main.inertia, iM, mu_r, s.q)
    structured = recognise(derived, J_form * s.Omega + h_rel, [*scratch, chain.blocks[-1]])
    # (scratch holds every block before h_rel, and q̇ even where it is not emitted.)
    return SystemMomentum(eps, mu_r, iM, R, qdot, J_form, h_rel, derived, structured)


J_SPEC = BlockSpec(
    "J",
    "system inertia about the CMC, I + C i C^T + mu_r(|q|^2 1 - q q^T)",
    r"\mathbf{J}",
    "16",
    symmetric=True,
)


@dataclass(frozen=True)
class ManeuverSymbols:
    """Inputs of the maneuver functions (main axes at t unless noted)."""

    rel: RelativeMotion
    quat: sp.Matrix
    qddot_rel: sp.Matrix
    nudot: sp.Matrix
    F: sp.Matrix
    N: sp.Matrix
    g: sp.Matrix  # main axes at contact (inertial)
    f_m: sp.Matrix  # resultant control force on m
    n_m: sp.Matrix  # moment of m's control forces about m's mass centre
    Hc: sp.Matrix  # inertial axes
    Omega_dot: sp.Matrix  # unknown


def maneuver_symbols() -> ManeuverSymbols:
    rel = RelativeMotion(
        main=RigidBody.symbolic("M", "M", "I"),
        rdv=RigidBody.symbolic("m", "m", "i"),
        C=sp.Matrix(3, 3, lambda j, k: scalar(f"C_{j + 1}{k + 1}")),
        q=translation("q"),
        qdot_rel=translation("qdot_rel"),
        nu=rotation("nu"),
        Omega=rotation("Omega"),
    )
    return ManeuverSymbols(
        rel=rel,
        quat=quaternion("quat"),
        qddot_rel=translation("qddot_rel"),
        nudot=rotation("nudot"),
        F=translation("F"),
        N=rotation("N"),
        g=translation("g"),
        f_m=translation("f_m"),
        n_m=rotation("n_m"),
        Hc=rotation("Hc"),
        Omega_dot=rotation("Omega_dot"),
    )


def _common_inputs(s: ManeuverSymbols) -> list[Port]:
    r = s.rel
    return [
        *mass_ports(r.main),
        *mass_ports(r.rdv),
        Port(
            "quat",
            s.quat,
            "attitude of M, unit quaternion (scalar first), main axes at t -> at contact",
            r"\boldsymbol{\eta}",
        ),
    ]


def _rate_inputs(s: ManeuverSymbols) -> list[Port]:
    r = s.rel
    return [
        Port(
            "Omega",
            r.Omega,
            "angular velocity of M, main axes at t [rad/s]",
            r"\boldsymbol{\Omega}",
        ),
        Port("q", r.q, "m's mass centre relative to M's, main axes at t [m]", r"\mathbf{q}"),
        Port(
            "qdot_rel",
            r.qdot_rel,
            "velocity of m's mass centre relative to M's as seen in main axes, q' [m/s]",
            r"\dot{\mathbf{q}}'",
        ),
        Port(
            "qddot_rel",
            s.qddot_rel,
            "acceleration of m's mass centre relative to M's as seen in main axes, q'' [m/s^2]",
            r"\ddot{\mathbf{q}}'",
        ),
        Port("C", r.C, "DCM from rendezvous axes to main axes at t", r"\mathbf{C}"),
        Port(
            "nu",
            r.nu,
            "angular velocity of m relative to M, main axes at t [rad/s]",
            r"\boldsymbol{\nu}",
        ),
        Port(
            "nudot",
            s.nudot,
            "angular acceleration of m relative to M, rate of nu as seen in main axes [rad/s^2]",
            r"\dot{\boldsymbol{\nu}}",
        ),
        Port("F", s.F, "resultant control force on M, main axes at t [N]", r"\mathbf{F}"),
        Port(
            "N",
            s.N,
            "control torque about M's mass centre, sum of L_k x F_k, main axes at t [N m]",
            r"\mathbf{N}",
        ),
        Port(
            "g",
            s.g,
            "uniform gravitational acceleration, main axes at contact [m/s^2]",
            r"\mathbf{g}",
        ),
    ]


def _rendezvous_force_inputs(s: ManeuverSymbols) -> list[Port]:
    # after g: the inputs of the paper's model keep their order (zero: no force on m)
    return [
        Port("f_m", s.f_m, "resultant control force on m, main axes at t [N]", r"\mathbf{f}_m"),
        Port(
            "n_m",
            s.n_m,
            "moment of m's control forces about m's mass centre, main axes at t [N m]",
            r"\mathbf{n}_m",
        ),
    ]


def solve_rates(s: ManeuverSymbols) -> ClosedForm:
    """Ω̇ from Eq. (16) in main axes, the attitude kinematics, Eq. (11) and the
    mechanism wrench."""
    r = s.rel
    M, m = r.main.mass, r.rdv.mass
    chain = Chain([])
    hs = system_momentum(chain, r)
    mu_r, eps, iM = hs.mu_r, hs.eps, hs.iM
    # Rates as seen in main axes of every prescribed quantity (Ċ = [ν]x C).
    rates = {
        **rates_of(r.q, r.qdot_rel),
        **rates_of(r.qdot_rel, s.qddot_rel),
        **rates_of(r.nu, s.nudot),
        **rates_of(r.Omega, s.Omega_dot),
    }
    # The rate of C i C^T: chain rule through the direction cosines, recognised
    # as the commutator [ν]x i' - i' [ν]x.
    iM_value = next(b for b in chain.blocks if b.name == "iM").value
    iM_dot = recognise(
        time_derivative(iM_value, dcm_rates(r.C, r.nu)),
        skew(r.nu) * iM - iM * skew(r.nu),
        chain.blocks,
    )
    iM_dot = chain.add(
        BlockSpec(
            "iM_dot", "rate of C i C^T as seen in main axes", r"\dot{\mathbf{i}}'", symmetric=True
        ),
        iM_dot,
    )
    rates.update(rates_of(iM, iM_dot))
    J_dot = chain.add(
        BlockSpec("J_dot", "rate of J as seen in main axes", r"\dot{\mathbf{J}}", symmetric=True),
        time_derivative(hs.J_form, rates),
    )
    h_rel_value = next(b for b in chain.blocks if b.name == "h_rel").value
    hr_dot = chain.add(
        BlockSpec("h_rel_dot", "rate of h_rel as seen in main axes", r"\dot{\mathbf{h}}_\nu"),
        time_derivative(h_rel_value, rates),
    )
    # Eq. (16) in main axes: the rate of h^c as seen in M plus Ω x h^c equals
    # the torque about the CMC: M's forces (R + L_k) x F_k summed, N + R x F,
    # then m's, n_m + r x f_m (r: CMC to m's mass centre).
    hc = hs.J_form * r.Omega + h_rel_value
    hc_dot = time_derivative(hc, rates)
    r_cmc = _sym(chain.blocks, "r")
    torque_c = s.N + hs.R.cross(s.F) + (s.n_m + r_cmc.cross(s.f_m))
    balance = Equation(
        "16",
        hc_dot + r.Omega.cross(hc),
        torque_c,
        "angular momentum about the CMC, main axes",
    )
    residual = sp.Matrix(balance.lhs) - sp.Matrix(balance.rhs)
    J = make_block(J_SPEC, hs.J_form).symbols
    elim = block_eliminate(
        [residual],
        [
            Step(
                s.Omega_dot,
                0,
                matrix=J_SPEC,
                rhs=BlockSpec("b", "right-hand side of J Omega_dot = b", r"\mathbf{b}"),
            )
        ],
        context=chain.blocks,
        identify={
            "J": hs.J_form,
            "b": torque_c - r.Omega.cross(J * r.Omega + hs.h_rel) - J_dot * r.Omega - hr_dot,
        },
    )
    chain.blocks.extend(elim.blocks)
    # CasADi gets J Omega_dot = b solved by LDL^T instead of cofactors (proven
    # equal by ldl_replacement); the paper's form stays for LaTeX and the tests.
    before = list(chain.blocks)
    Omega_dot = chain.keep(
        "Omega_dot",
        s.Omega_dot,
        elim.solve(s.Omega_dot),
        "angular acceleration of M",
        r"\dot{\boldsymbol{\Omega}}",
        "16",
    )
    numeric = [
        *(b for b in before if b.name != "det_J"),
        *ldl_replacement(before, "J", _sym(before, "b"), elim.solve(s.Omega_dot), s.Omega_dot),
    ]
    n_paper = len(chain.blocks)
    # Eq. (22): q̈ by the transport theorem applied to q̇, checked as printed.
    qdot_value = next(b for b in chain.blocks if b.name == "qdot").value
    qddot = recognise(
        inertial_rate(qdot_value, rates, r.Omega),
        r.Omega.cross(r.Omega.cross(r.q))
        + Omega_dot.cross(r.q)
        + 2 * r.Omega.cross(r.qdot_rel)
        + s.qddot_rel,
        [],
    )
    qddot = chain.add(
        BlockSpec("qddot", "inertial acceleration of m relative to M", r"\ddot{\mathbf{q}}", "22"),
        qddot,
    )
    # Newton's law for each body, with the mechanism force f_M on M (-f_M on
    # m), the control forces F on M and f_m on m, and gravity g_t (main axes
    # at t) on both; v̇ - V̇ = q̈.
    Vd, vd, fM = (translation(n) for n in ("_Vdot", "_vdot", "_fM"))
    g_t = translation("_g_t")
    newton = [
        *(M * Vd - s.F - fM - M * g_t),
        *(m * vd + fM - s.f_m - m * g_t),
        *(vd - Vd - qddot),
    ]
    sol = sp.solve(newton, [*Vd, *vd, *fM], dict=True)[0]
    masses = chain.blocks[:2]  # eps, mu_r: q̈ stays a named symbol in the check
    f_M = recognise(
        fM.xreplace(sol), -eps / (1 + eps) * s.F - mu_r * qddot + s.f_m / (1 + eps), masses
    )
    # Eq. (11): gravity cancels from f_M and only accelerates the CMC; in
    # inertial components R(quat) (g_t + (F + f_m)/(M+m)) = g + R(quat) (F + f_m)/(M+m).
    recognise((M * Vd + m * vd).xreplace(sol) / (M + m), g_t + (s.F + s.f_m) / (M + m), masses)
    VC_dot = s.g + quat_dcm(s.quat) * (s.F + s.f_m) / (M + m)
    # Euler's law for M alone about its mass centre (Eq. 19): Ḣ = N + n_M.
    H_dot = inertial_rate(r.main.angular_momentum(r.Omega), rates, r.Omega)
    n_M = H_dot - s.N

    inputs = [*_common_inputs(s), *_rate_inputs(s), *_rendezvous_force_inputs(s)]
    outputs = [
        Port(
            "quat_dot",
            quat_rate(s.quat, r.Omega),
            "attitude rate, 1/2 quat x [0, Omega]",
            r"\dot{\boldsymbol{\eta}}",
        ),
        Port(
            "Omega_dot",
            Omega_dot,
            "angular acceleration of M, main axes at t [rad/s^2]",
            r"\dot{\boldsymbol{\Omega}}",
        ),
        Port(
            "VC_dot",
            VC_dot,
            "acceleration of the CMC, Eq. (11), inertial axes [m/s^2]",
            r"\dot{\mathbf{V}}^{\mathrm{c}}",
        ),
        Port(
            "mechanism_force",
            f_M,
            "force of the docking mechanism on M, main axes at t [N]",
            r"\mathbf{f}_M",
        ),
        Port(
            "mechanism_torque",
            n_M,
            "torque of the docking mechanism on M about its mass centre, main axes at t [N m]",
            r"\mathbf{n}_M",
        ),
        Port(
            "hc",
            J * r.Omega + hs.h_rel,
            "system angular momentum about the CMC, main axes at t [kg m^2/s]",
            r"\mathbf{h}^{\mathrm{c}}",
        ),
    ]
    return ClosedForm(
        name="maneuver_rates",
        module=__name__,
        summary="Continuous maneuver: attitude and angular-velocity rates of M, CMC "
        "acceleration and mechanism wrench, Eqs. (11), (16), (18)-(22)",
        inputs=inputs,
        outputs=outputs,
        blocks=chain.blocks,
        equations=[balance],
        numeric_blocks=[*numeric, *chain.blocks[n_paper:]],
    )


def solve_first_integral(s: ManeuverSymbols) -> ClosedForm:
    """Ω from Eq. (17): R(quat)ᵀ H^c = J Ω + C i Cᵀ ν + μ_r q x q̇'."""
    r = s.rel
    chain = Chain([])
    hs = system_momentum(chain, r, emit_qdot=False)
    Hc_t = quat_dcm(s.quat).T * s.Hc  # H^c in main axes at t
    integral = Equation(
        "17", hs.J_form * r.Omega + hs.h_rel, Hc_t, "force-free first integral, main axes at t"
    )
    elim = block_eliminate(
        [sp.Matrix(integral.lhs) - sp.Matrix(integral.rhs)],
        [
            Step(
                r.Omega,
                0,
                matrix=J_SPEC,
                rhs=BlockSpec("b", "right-hand side of J Omega = b", r"\mathbf{b}"),
            )
        ],
        context=chain.blocks,
        identify={"J": hs.J_form, "b": Hc_t - hs.h_rel},
    )
    chain.blocks.extend(elim.blocks)
    # CasADi gets J Omega = b solved by LDL^T instead of cofactors (proven equal).
    numeric = _numeric_first_integral(chain.blocks, r, hs, Hc_t, elim.solve(r.Omega))
    inputs = [
        *_common_inputs(s),
        *(p for p in _rate_inputs(s) if p.name in ("q", "qdot_rel", "C", "nu")),
        Port(
            "Hc",
            s.Hc,
            "system angular momentum about the CMC, main axes at contact (inertial) [kg m^2/s]",
            r"\mathbf{H}^{\mathrm{c}}",
        ),
    ]
    outputs = [
        Port(
            "Omega",
            elim.solve(r.Omega),
            "angular velocity of M, main axes at t [rad/s]",
            r"\boldsymbol{\Omega}",
        ),
    ]
    return ClosedForm(
        name="maneuver_angular_velocity",
        module=__name__,
        summary="Continuous maneuver without external forces: angular velocity of M from "
        "the first integral, Eq. (17)",
        inputs=inputs,
        outputs=outputs,
        blocks=chain.blocks,
        equations=[integral],
        numeric_blocks=numeric,
        numeric_outputs=[replace(outputs[0], value=r.Omega)],
    )


def _numeric_first_integral(
    blocks: list[Block], r: RelativeMotion, hs: SystemMomentum, Hc_t: sp.Matrix, paper: sp.Matrix
) -> list[Block]:
    """Eq. (17) as emitted for CasADi: J = A + i' with A = I + μ_r(|q|² 1 - q qᵀ),
    Ω = δ - θ ν and J δ = c solved by LDL^T (refined), where, with
    t_A = tr A, t_i = tr i', θ = t_i² / (t_A + t_i)² and
    1 - θ = t_A (t_A + 2 t_i) / (t_A + t_i)² (formed so, without cancellation),

        c = R(quat)ᵀ H^c - μ_r q x q̇' + θ A ν - (1 - θ) i' ν.

    Why: when m >> M the paper's right-hand side holds i' ν, the largest
    term by far, and J⁻¹ i' ν ≈ ν is recovered from it through J's condition
    number (5x LAPACK's error at m/M = 3e8 in a seeded sweep).  Shifting Ω by
    θ ν leaves in c only terms of size min(t_A, t_i)|ν|: for m >> M,
    δ ≈ Ω + ν is the rendezvous body's own angular velocity; for M >> m,
    θ ≈ (t_i/t_A)² is so small that the shift adds nothing that cancels
    (a first-power share did: 1.4x LAPACK's error at m/M = 4e-7).  Any θ
    gives the same Ω; this one is smooth in the inputs (differentiable).
    Proof: J = A + i' and θ + (1 - θ) = 1 exactly, hence
    J Ω = c - θ J ν = R(quat)ᵀ H^c - h_rel = b; ldl_solve proves J δ = c;
    and ldl_replacement proves the paper's cofactor Ω solves J Ω = b.
    """
    iM, b = _sym(blocks, "iM"), _sym(blocks, "b")
    mu_r = _sym(blocks, "mu_r")[0]
    nu, q = r.nu, r.q
    # The paper's cofactor solution solves J Omega = b (its blocks, checked).
    ldl_replacement(blocks, "J", b, paper, r.Omega)
    chain = Chain([blk for blk in blocks if blk.name in ("eps", "mu_r", "iM")])
    A = chain.add(
        BlockSpec("A", "inertia of M and of the relative mass about the CMC", symmetric=True),
        r.main.inertia + mu_r * (q.dot(q) * sp.eye(3) - q * q.T),
    )
    J = chain.add(J_SPEC, A + iM)
    w = chain.add(BlockSpec("w_tr", "1 / tr J"), sp.Matrix([1 / (A.trace() + iM.trace())]))[0]
    theta = chain.add(
        BlockSpec("theta", "shift share theta and 1 - theta"),
        sp.Matrix([(iM.trace() * w) ** 2, A.trace() * (A.trace() + 2 * iM.trace()) * w**2]),
    )
    c = chain.add(
        BlockSpec("c", "right-hand side of J delta = c"),
        Hc_t - mu_r * q.cross(r.qdot_rel) + theta[0] * (A * nu) - theta[1] * (iM * nu),
    )
    # Checked with eps, mu_r and i' kept as symbols (any values).
    light, new = [blk for blk in blocks if blk.name not in ("eps", "mu_r", "iM")], chain.blocks[3:]
    paper_J = next(blk for blk in blocks if blk.name == "J")
    if not same(expand_blocks(J, new), paper_J.value):  # pragma: no cover
        raise AssertionError("first integral: A + i' != J")
    if not same(
        expand_blocks(c - theta[0] * (J * nu), new), expand_blocks(b, light)
    ):  # pragma: no cover - a derivation error
        raise AssertionError("first integral: c - theta J nu != b")
    delta = rotation("delta")
    solved, _ = ldl_solve("delta", J, c, "J delta = c", delta)
    chain.blocks.extend(solved)
    chain.add(BlockSpec("Omega_out", "angular velocity of M"), delta - theta[0] * nu)
    out = chain.blocks[-1]
    chain.blocks[-1] = Block(out.name, r.Omega, out.value, out.description)
    return chain.blocks


@register("maneuver_rates")
def maneuver_rates() -> ClosedForm:
    """General 3-D maneuver right-hand side, Eqs. (11), (16), (18)-(22)."""
    return solve_rates(maneuver_symbols())


@register("maneuver_angular_velocity")
def maneuver_angular_velocity() -> ClosedForm:
    """General 3-D force-free first integral, Eq. (17)."""
    return solve_first_integral(maneuver_symbols())
