"""Latching, impulsive: Eqs. (23)-(33), in main axes at T.

Just before latching M moves with Ω_T, m with ω_T = Ω_T + ν_T, and the CMC
with V_T^c; the prescribed motion gives q_T, q̇'_T and C_T.  From the body
descriptions:

- Eq. (15), (21), (23)-(25): R_T, r_T, q̇_T, V_T (and v_T, Eq. 26);
- Eq. (27): the angular momentum about the CMC before latching, H_T^c;
- Eq. (28)-(29): after latching one rigid body with the inertia about the
  CMC from the parallel-axis theorem, I^c = I + M(|R|² 1 - R Rᵀ) + C i Cᵀ +
  m(|r|² 1 - r rᵀ), recognised as I + C i Cᵀ + μ_r(|q|² 1 - q qᵀ); solved for
  Ω_T^c with explicit cofactors;
- Eq. (30)-(31): U_T and the latch impulse I_L on M from M's linear momentum,
  recognised as μ_r q̇_T + M Ω_T^c x R_T;
- Eq. (32)-(33): the concentrated latch torque τ_L on M;
- the kinetic energy dissipated.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import sympy as sp

from derive.bodies import RigidBody, mass_ports, rotation, scalar, translation
from derive.closed_form import (
    Block,
    BlockSpec,
    ClosedForm,
    Equation,
    Port,
    Step,
    block_eliminate,
    expand_blocks,
    ldl_solve,
    same,
)
from derive.closed_form import recognise as _recognise
from derive.kinematics import inertial_rate, rates_of
from derive.maneuver import Chain, cmc_inertia_form, cmc_positions, mass_blocks
from derive.registry import register


@dataclass(frozen=True)
class LatchSymbols:
    """Inputs (main axes at T) and the unknown Ω_T^c."""

    main: RigidBody
    rdv: RigidBody
    C_T: sp.Matrix
    q_T: sp.Matrix
    qdot_rel_T: sp.Matrix
    nu_T: sp.Matrix
    Omega_T: sp.Matrix
    VC_T: sp.Matrix
    latch_point: sp.Matrix  # latching point from M's mass centre: P_L = -latch_point
    OmegaC_T: sp.Matrix


def latch_symbols() -> LatchSymbols:
    return LatchSymbols(
        main=RigidBody.symbolic("M", "M", "I"),
        rdv=RigidBody.symbolic("m", "m", "i"),
        C_T=sp.Matrix(3, 3, lambda j, k: scalar(f"C_T_{j + 1}{k + 1}")),
        q_T=translation("q_T"),
        qdot_rel_T=translation("qdot_rel_T"),
        nu_T=rotation("nu_T"),
        Omega_T=rotation("Omega_T"),
        VC_T=translation("VC_T"),
        latch_point=translation("cL"),
        OmegaC_T=rotation("OmegaC_T"),
    )


def solve(s: LatchSymbols) -> ClosedForm:
    M, m = s.main.mass, s.rdv.mass
    chain = Chain([])

    def recognise(value, structured):
        return _recognise(value, structured, chain.blocks)

    eps, mu_r = mass_blocks(chain, M, m)
    iM = chain.add(
        BlockSpec("iM", "inertia of m in main axes, C_T i C_T^T", r"\mathbf{i}'_T", symmetric=True),
        s.rdv.inertia_in_main_axes(s.C_T),
    )
    R_sol, r_sol = cmc_positions(M, m, s.q_T)
    R = chain.add(
        BlockSpec("R", "CMC to M's mass centre at T", r"\mathbf{R}_T", "15"),
        recognise(R_sol, -eps / (1 + eps) * s.q_T),
    )
    r = chain.add(
        BlockSpec("r", "CMC to m's mass centre at T", r"\mathbf{r}_T", "15"),
        recognise(r_sol, s.q_T / (1 + eps)),
    )
    q_rates = rates_of(s.q_T, s.qdot_rel_T)
    qdot = chain.add(
        BlockSpec("qdot", "inertial velocity of m relative to M at T", r"\dot{\mathbf{q}}_T", "25"),
        inertial_rate(s.q_T, q_rates, s.Omega_T),
    )
    # Eq. (23)-(24), (26): mass-centre velocities before latching.
    V_T = chain.add(
        BlockSpec("V", "velocity of M before latching", r"\mathbf{V}_T", "24"),
        recognise(
            s.VC_T + inertial_rate(R_sol, q_rates, s.Omega_T), s.VC_T - eps / (1 + eps) * qdot
        ),
    )
    v_T = chain.add(
        BlockSpec("v", "velocity of m before latching", r"\mathbf{v}_T", "26"),
        recognise(s.VC_T + inertial_rate(r_sol, q_rates, s.Omega_T), s.VC_T + qdot / (1 + eps)),
    )
    omega_T = s.Omega_T + s.nu_T
    rdv_main = RigidBody("m", m, iM, s.rdv.structure)
    H_T = chain.add(
        BlockSpec("H", "angular momentum of M before latching", r"\mathbf{H}_T", "18"),
        s.main.angular_momentum(s.Omega_T),
    )
    h_T = chain.add(
        BlockSpec("h", "angular momentum of m before latching", r"\mathbf{h}_T"),
        rdv_main.angular_momentum(omega_T),
    )
    # Eq. (27): about the CMC, with the CMC-relative velocities V - V^c, v - V^c.
    HcT = recognise(
        H_T + M * R.cross(V_T - s.VC_T) + h_T + m * r.cross(v_T - s.VC_T),
        H_T + h_T + mu_r * s.q_T.cross(qdot),
    )
    HcT = chain.add(
        BlockSpec(
            "HcT",
            "angular momentum about the CMC before latching",
            r"\mathbf{H}_T^{\mathrm{c}}",
            "27",
        ),
        HcT,
    )
    # Eq. (28)-(29): one rigid body after latching; its inertia about the CMC
    # by the parallel-axis theorem, from each body's own inertia.
    eye = sp.eye(3)
    Ic = s.main.inertia + M * (R.dot(R) * eye - R * R.T) + iM + m * (r.dot(r) * eye - r * r.T)
    latched = Equation("29", HcT, Ic * s.OmegaC_T, "angular momentum about the CMC conserved")
    elim = block_eliminate(
        [sp.Matrix(latched.rhs) - sp.Matrix(latched.lhs)],
        [
            Step(
                s.OmegaC_T,
                0,
                matrix=BlockSpec(
                    "Jc",
                    "inertia of the latched vehicle about the CMC",
                    r"\mathbf{I}_T^{\mathrm{c}}",
                    "28",
                    symmetric=True,
                ),
            )
        ],
        context=chain.blocks,
        identify={"Jc": cmc_inertia_form(s.main.inertia, iM, mu_r, s.q_T)},
    )
    chain.blocks.extend(elim.blocks)
    # Energy before minus after (both bodies) with Ω_T^c still a free symbol:
    # König's split removes V^c, leaving the rotational and relative parts.
    after_m = s.VC_T + s.OmegaC_T.cross(r)
    U_free = s.VC_T + s.OmegaC_T.cross(R)
    before = s.main.kinetic_energy(V_T, s.Omega_T) + rdv_main.kinetic_energy(v_T, omega_T)
    after = s.main.kinetic_energy(U_free, s.OmegaC_T) + rdv_main.kinetic_energy(after_m, s.OmegaC_T)
    Jc = elim.blocks[0].symbols
    loss = recognise(
        sp.Matrix([before - after]),
        sp.Matrix(
            [
                (
                    s.Omega_T.dot(H_T)
                    + omega_T.dot(h_T)
                    + mu_r * qdot.dot(qdot)
                    - s.OmegaC_T.dot(Jc * s.OmegaC_T)
                )
                / 2
            ]
        ),
    )
    # The loss as a sum of squares (no cancellation when it is small): with
    # x = (Ω, ω, q̇) weighted by (I, i', μ_r) and x_c = (Ω^c, Ω^c, Ω^c x q),
    # 2 ΔT = |x - x_c|² exactly when Ω^c solves Eq. (29).  Checked with Ω^c
    # free: the two forms differ by Ω^c . (H_T^c - I^c Ω^c), zero by Eq. (29).
    dW, dw = s.Omega_T - s.OmegaC_T, omega_T - s.OmegaC_T
    dq = qdot - s.OmegaC_T.cross(s.q_T)
    squares = sp.Matrix([(dW.dot(s.main.inertia * dW) + dw.dot(iM * dw) + mu_r * dq.dot(dq)) / 2])
    recognise(loss - squares, sp.Matrix([s.OmegaC_T.dot(HcT - Jc * s.OmegaC_T)]))
    energy_loss = squares
    # Eq. (30): linear momentum of M alone, recognised as Eq. (31) (checked
    # with Ω_T^c still free: the identity does not depend on its value).
    impulse = recognise(M * U_free - M * V_T, mu_r * qdot + M * s.OmegaC_T.cross(R))
    OmegaC = chain.keep(
        "OmegaC_T",
        s.OmegaC_T,
        elim.solve(s.OmegaC_T),
        "angular velocity after latching",
        r"\boldsymbol{\Omega}_T^{\mathrm{c}}",
        "29",
    )
    U_T = chain.add(BlockSpec("U", "velocity of M after latching", r"\mathbf{U}_T", "30"), U_free)
    # Eq. (32)-(33): angular momentum of M about its own mass centre.
    P_L = -s.latch_point
    Sigma_T = s.main.angular_momentum(OmegaC)
    torque = Sigma_T - H_T - impulse.cross(P_L)
    numeric_blocks, numeric_values = _numeric(
        s, chain.blocks, HcT, iM, mu_r, {"impulse": impulse, "torque": torque, "loss": squares}
    )

    inputs = [
        *mass_ports(s.main),
        *mass_ports(s.rdv),
        Port("C_T", s.C_T, "DCM from rendezvous axes to main axes at T", r"\mathbf{C}_T"),
        Port("q_T", s.q_T, "m's mass centre relative to M's at T, main axes [m]", r"\mathbf{q}_T"),
        Port(
            "qdot_rel_T",
            s.qdot_rel_T,
            "velocity of m's mass centre relative to M's as seen in main axes at T- [m/s]",
            r"\dot{\mathbf{q}}'_T",
        ),
        Port(
            "nu_T",
            s.nu_T,
            "angular velocity of m relative to M at T-, main axes [rad/s]",
            r"\boldsymbol{\nu}_T",
        ),
        Port(
            "Omega_T",
            s.Omega_T,
            "angular velocity of M before latching, main axes [rad/s]",
            r"\boldsymbol{\Omega}_T",
        ),
        Port(
            "VC_T",
            s.VC_T,
            "velocity of the CMC at T, main axes at T [m/s]",
            r"\mathbf{V}_T^{\mathrm{c}}",
        ),
        Port(
            "latch_point",
            s.latch_point,
            "latching point on M from M's mass centre, main axes (P_L = -latch_point) [m]",
            r"\mathbf{c}_L",
        ),
    ]
    outputs = [
        Port(
            "OmegaC_T",
            OmegaC,
            "angular velocity of the latched vehicle, Eq. (29) [rad/s]",
            r"\boldsymbol{\Omega}_T^{\mathrm{c}}",
        ),
        Port("V_T", V_T, "velocity of M before latching, Eq. (24) [m/s]", r"\mathbf{V}_T"),
        Port("U_T", U_T, "velocity of M after latching, Eq. (30) [m/s]", r"\mathbf{U}_T"),
        Port("R_T", R, "CMC to M's mass centre at T, Eq. (15) [m]", r"\mathbf{R}_T"),
        Port(
            "qdot_T",
            qdot,
            "inertial velocity of m relative to M at T-, Eq. (25) [m/s]",
            r"\dot{\mathbf{q}}_T",
        ),
        Port("impulse", impulse, "latch impulse I_L on M, Eq. (31) [N s]", r"\mathbf{I}_L"),
        Port(
            "torque",
            torque,
            "concentrated latch torque tau_L on M, Eq. (32) [N m s]",
            r"\boldsymbol{\tau}_L",
        ),
        Port(
            "energy_loss",
            energy_loss,
            "kinetic energy before minus after latching [J]",
            r"\Delta T_L",
        ),
        Port(
            "HcT",
            HcT,
            "angular momentum about the CMC before latching, Eq. (27) [kg m^2/s]",
            r"\mathbf{H}_T^{\mathrm{c}}",
        ),
    ]
    return ClosedForm(
        name="latch",
        module=__name__,
        summary="Latching: angular velocity of the latched vehicle, latch impulse and torque "
        "on M, Eqs. (23)-(33)",
        inputs=inputs,
        outputs=outputs,
        blocks=chain.blocks,
        equations=[latched],
        numeric_blocks=numeric_blocks,
        numeric_outputs=[replace(p, value=numeric_values.get(p.name, p.value)) for p in outputs],
    )


def _numeric(
    s: LatchSymbols,
    blocks: list[Block],
    HcT: sp.Matrix,
    iM: sp.Matrix,
    mu_r: sp.Expr,
    paper: dict[str, sp.Matrix],
) -> tuple[list[Block], dict[str, sp.Matrix]]:
    """The arrangement emitted for CasADi: Eq. (29) solved for the *change*
    dΩ = Ω_T^c - Ω_T, I_T^c dΩ = i'_T ν_T + μ_r q_T x q̇'_T, by LDL^T.

    Why: when M >> m, Ω_T^c - Ω_T is tiny, and the paper's torque
    I Ω_T^c - H_T (and the impulse μ_r q̇_T + M Ω_T^c x R_T) cancel
    catastrophically (38 % error at M = 5e7 kg, m = 0.1 kg); written through
    dΩ no term cancels.  Proof: I_T^c Ω_T + (the new right-hand side) = H_T^c
    identically (any symmetric i'); ldl_solve proves I_T^c dΩ = rhs; and every
    output re-expressed through dΩ equals the paper's with Ω_T^c = Ω_T + dΩ.

    When m >> M the right-hand side's i'_T ν_T is the largest term by far and
    dΩ ≈ ν_T is recovered from it through I_T^c's condition number (1.7x
    LAPACK's error at m/M = 2e5 in a seeded sweep).  So dΩ = δ + θ ν_T and
    I_T^c δ = (1 - θ) i'_T ν_T - θ A ν_T + μ_r q_T x q̇'_T, with
    A = I + μ_r(|q_T|² 1 - q_T q_T^T), t_A = tr A, t_i = tr i'_T,
    θ = t_i² / (t_A + t_i)², 1 - θ = t_A (t_A + 2 t_i) / (t_A + t_i)²: every
    term is of size min(t_A, t_i)|ν_T|, for M >> m the shift is negligible,
    and θ is smooth in the inputs (the same shift as the first integral's,
    derive.maneuver).  Proof: I_T^c = A + i'_T and the two shares add to 1,
    so I_T^c dΩ = c exactly for any θ.
    """
    Jc = next(b for b in blocks if b.name == "Jc").symbols
    light = [b for b in blocks if b.name != "iM"]
    rhs_value = iM * s.nu_T + mu_r * s.q_T.cross(s.qdot_rel_T)
    if not same(
        expand_blocks(Jc * s.Omega_T + rhs_value - HcT, light), sp.zeros(3, 1)
    ):  # pragma: no cover - a derivation error
        raise AssertionError("latch: I_T^c Omega_T + rhs != H_T^c")
    chain = Chain([b for b in blocks if b.name in _BEFORE_SOLVE and b.name != "Jc"])
    # The shift dOmega = delta + theta nu_T (see the docstring), with
    # I_T^c = A + i'_T formed from its two parts.
    q = s.q_T
    A = chain.add(
        BlockSpec("A", "inertia of M and of the relative mass about the CMC", symmetric=True),
        s.main.inertia + mu_r * (q.dot(q) * sp.eye(3) - q * q.T),
    )
    paper_Jc = next(b for b in blocks if b.name == "Jc")
    chain.blocks.append(replace(paper_Jc, value=A + iM))
    if not same(expand_blocks(A + iM, chain.blocks[-2:-1]), paper_Jc.value):
        raise AssertionError("latch: A + i' != I_T^c")  # pragma: no cover
    w = chain.add(BlockSpec("w_tr", "1 / tr I_T^c"), sp.Matrix([1 / (A.trace() + iM.trace())]))
    theta = chain.add(
        BlockSpec("theta", "shift share theta and 1 - theta"),
        sp.Matrix([(iM.trace() * w[0]) ** 2, A.trace() * (A.trace() + 2 * iM.trace()) * w[0] ** 2]),
    )
    rhs = chain.add(
        BlockSpec("c", "right-hand side of I_T^c delta = c"),
        theta[1] * (iM * s.nu_T) - theta[0] * (A * s.nu_T) + mu_r * s.q_T.cross(s.qdot_rel_T),
    )
    new_blocks = chain.blocks[-4:]
    if not same(
        expand_blocks(rhs + theta[0] * (Jc * s.nu_T), new_blocks), rhs_value
    ):  # pragma: no cover - a derivation error
        raise AssertionError("latch: c + theta I_T^c nu_T != i'_T nu_T + mu_r q_T x qdot'_T")
    delta = rotation("delta")
    new, _ = ldl_solve("delta", Jc, rhs, "I_T^c delta = c", delta)
    chain.blocks.extend(new)
    dOmega = rotation("dOmega")
    chain.keep("dOmega", dOmega, delta + theta[0] * s.nu_T, "change of angular velocity")
    chain.keep("OmegaC_T", s.OmegaC_T, s.Omega_T + dOmega, "angular velocity after latching")
    chain.blocks.extend(b for b in blocks if b.name == "U")
    impulse = mu_r * (s.qdot_rel_T - dOmega.cross(s.q_T))
    torque = s.main.inertia * dOmega + impulse.cross(s.latch_point)
    dq = s.qdot_rel_T - dOmega.cross(s.q_T)
    dw = s.nu_T - dOmega
    loss = sp.Matrix(
        [(dOmega.dot(s.main.inertia * dOmega) + dw.dot(iM * dw) + mu_r * dq.dot(dq)) / 2]
    )
    values = {"impulse": impulse, "torque": torque, "loss": loss}
    at = dict(zip(s.OmegaC_T, s.Omega_T + dOmega, strict=True))
    for key, value in values.items():
        if not same(
            expand_blocks(paper[key].xreplace(at), light), expand_blocks(value, light)
        ):  # pragma: no cover - a derivation error
            raise AssertionError(f"latch: {key} through dOmega differs from the paper's")
    return chain.blocks, {"impulse": impulse, "torque": torque, "energy_loss": loss}


#: Blocks of the paper's chain that precede the solve of Eq. (29).
_BEFORE_SOLVE = ("eps", "mu_r", "iM", "R", "r", "qdot", "V", "v", "H", "h", "HcT", "Jc")


@register("latch")
def latch() -> ClosedForm:
    """General 3-D latching, Eqs. (23)-(33)."""
    return solve(latch_symbols())
