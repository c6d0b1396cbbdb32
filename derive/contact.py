"""Initial contact, impulsive: Eqs. (1)-(10), and the appendix variant.

Two models are assembled from the body descriptions:

``prescribed``
    Linear momentum (1), angular momentum about the contact point (2), and the
    kinematic conditions (3)-(4) with q̇_c and ν0 given.
``torque-free`` (appendix)
    (1) and (3) hold; (2) and (4) are replaced by conservation of each
    vehicle's angular momentum about the contact point (zero contact torque).
    The impulse I_c of Eq. (9) is carried as an unknown.

Both are linear.  Block elimination (:func:`~derive.closed_form.block_eliminate`)
removes the unknowns that follow by a division or from a named 3x3 inertia,
leaving one named system solved by explicit cofactors:

- prescribed: I_0^c Ω0 = b0, the system inertia about the CMC (Eq. 51b's form);
- torque-free: K0 I_c = q̇_c^- - q̇_c, the classical collision matrix (inverse
  effective mass at the contact point).

The elimination's results are then re-expressed through cheaper named
intermediates (relative velocities, the first moment m r, the change in
relative velocity), each checked symbolically against what the elimination
produced before it is used, and the kinetic-energy change is written as the
work of the contact impulses, checked against the difference of the kinetic
energies modulo the governing equations.  This keeps the emitted functions
short (fewer virtual-machine instructions per case) without typing in a
result.

Planar bodies (``contact_symbols("planar")``) go through the same steps on the
components that are not structurally zero (translations in X1-X2, rotations
about X3).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp

from derive.bodies import (
    RigidBody,
    Structure,
    direction_cosines,
    mass_ports,
    rotation,
    skew,
    translation,
)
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
    linear_parts,
    make_block,
    recognise,
    same,
)
from derive.registry import register

MODELS = ("prescribed", "torque-free")
#: Momentum balances read "before = after"; their residuals are after - before.
MOMENTUM_TAGS = ("1", "2", "2'", "4'", "9")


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
    Ic: sp.Matrix  # impulse on M, Eq. (9): an unknown of the torque-free model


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
        Ic=translation("Ic", structure),
    )


# --------------------------------------------------------------------------
# Small linear-algebra helpers on the structurally non-zero components


def active(vec: sp.Matrix) -> list[int]:
    """Indices of the components of an unknown that are not structurally zero."""
    return [k for k in range(vec.rows) if vec[k] != 0]


def _embed(sub: sp.Matrix, rows: Sequence[int], cols: Sequence[int] | None = None) -> sp.Matrix:
    """A 3x1 (``cols`` None) or 3x3 matrix holding ``sub`` at ``rows`` (and ``cols``)."""
    if cols is None:
        out = sp.zeros(3, 1)
        for a, j in enumerate(rows):
            out[j, 0] = sub[a, 0]
        return out
    out = sp.zeros(3, 3)
    for a, j in enumerate(rows):
        for b, k in enumerate(cols):
            out[j, k] = sub[a, b]
    return out


def adjugate(A: sp.Matrix) -> sp.Matrix:
    """The adjugate of a 1x1, 2x2 or 3x3 matrix, by explicit cofactors."""
    n = A.rows
    if n == 1:
        return sp.Matrix([[1]])
    if n == 2:
        return sp.Matrix([[A[1, 1], -A[0, 1]], [-A[1, 0], A[0, 0]]])
    if n == 3:
        return sp.Matrix(
            3,
            3,
            lambda j, k: (
                A[(k + 1) % 3, (j + 1) % 3] * A[(k + 2) % 3, (j + 2) % 3]
                - A[(k + 1) % 3, (j + 2) % 3] * A[(k + 2) % 3, (j + 1) % 3]
            ),
        )
    raise ValueError(f"adjugate of a {n}x{n} matrix is not needed here")


def _det_from_adjugate(A: sp.Matrix, adj: sp.Matrix) -> sp.Expr:
    """det A = (first row of A) . (first column of adj A): reuses the cofactors."""
    return sum((A[0, k] * adj[k, 0] for k in range(A.rows)), sp.Integer(0))


def _as_matrix(x) -> sp.Matrix:
    return x if isinstance(x, sp.MatrixBase) else sp.Matrix([x])


def _check(lhs, rhs, blocks: Sequence[Block], what: str) -> None:
    """Raise unless ``lhs == rhs`` identically once ``blocks`` are expanded."""
    if not same(_as_matrix(expand_blocks(lhs, blocks)), _as_matrix(expand_blocks(rhs, blocks))):
        raise AssertionError(f"{what}: the re-expressed form does not match the derivation")


def _restrict(mat: sp.Matrix, idx: Sequence[int]) -> sp.Matrix:
    """``mat`` with every entry outside rows/cols ``idx`` set to zero."""
    return sp.Matrix(3, 3, lambda j, k: mat[j, k] if j in idx and k in idx else 0)


@dataclass
class _Chain:
    """Blocks appended in emission order, looked up by name."""

    blocks: list[Block]

    def add(self, spec: BlockSpec, value: sp.Matrix) -> Block:
        blk = make_block(spec, sp.Matrix(value))
        self.blocks.append(blk)
        return blk

    def own(self, name: str, symbols: sp.Matrix, value: sp.Matrix, description: str) -> Block:
        """A block that keeps existing symbols (a solved unknown or output)."""
        blk = Block(name, symbols, sp.Matrix(value), description)
        self.blocks.append(blk)
        return blk


def inverse_blocks(
    chain: _Chain, name: str, A: sp.Matrix, idx: Sequence[int], description: str, latex: str
) -> sp.Matrix:
    """Name the inverse of ``A`` restricted to components ``idx`` (structural zeros
    elsewhere), with its determinant, by explicit cofactors.  Returns its symbols."""
    sub = A.extract(list(idx), list(idx))
    adj = adjugate(sub)
    if len(idx) == 1:
        inv = sp.Matrix([[1 / sub[0, 0]]])
    else:
        det = chain.add(
            BlockSpec(f"det_{name}", f"determinant of {name}", rf"\det {latex}" if latex else ""),
            sp.Matrix([_det_from_adjugate(sub, adj)]),
        ).symbols[0]
        inv = adj / det
    return chain.add(
        BlockSpec(f"{name}_inv", description, rf"{latex}^{{-1}}" if latex else "", symmetric=True),
        _embed(inv, idx, idx),
    ).symbols


def named_system(
    chain: _Chain,
    residual: sp.Matrix,
    unknown: sp.Matrix,
    matrix: BlockSpec,
    rhs: BlockSpec,
    matrix_form: sp.Matrix,
    rhs_form: sp.Matrix,
    context: Sequence[Block],
) -> sp.Matrix:
    """Solve ``residual(unknown) = 0`` (linear) as ``A x = b`` with A, b named.

    ``matrix_form``/``rhs_form`` are the physical forms of A and b; each is
    checked symbolically against what the residual gives (``context`` blocks
    expanded) before it is used.  The solution is written with the adjugate
    and determinant of the named matrix, both named as well.  Only the
    structurally non-zero components of ``unknown`` take part.
    """
    idx = active(unknown)
    others = [k for k in range(residual.rows) if k not in idx]
    if any(sp.expand(residual[k]) != 0 for k in others):
        raise AssertionError(f"{matrix.name}: residual has components outside the unknown's")
    A, b = linear_parts(residual.extract(idx, [0]), unknown.extract(idx, [0]))
    if not same(expand_blocks(A, context), expand_blocks(matrix_form.extract(idx, idx), context)):
        raise AssertionError(f"identification of {matrix.name} does not match the elimination")
    if not same(expand_blocks(b, context), expand_blocks(rhs_form.extract(idx, [0]), context)):
        raise AssertionError(f"identification of {rhs.name} does not match the elimination")
    J = chain.add(matrix, _restrict(matrix_form, idx)).symbols
    bb = chain.add(rhs, _embed(rhs_form.extract(idx, [0]), idx)).symbols
    Js, bs = J.extract(idx, idx), bb.extract(idx, [0])
    if len(idx) == 1:
        return _embed(sp.Matrix([bs[0] / Js[0, 0]]), idx)
    adj = chain.add(
        BlockSpec(
            f"adj_{matrix.name}",
            f"adjugate of {matrix.name} (explicit cofactors)",
            rf"\operatorname{{adj}} {matrix.latex}" if matrix.latex else "",
            symmetric=matrix.symmetric,
        ),
        _embed(adjugate(Js), idx, idx),
    ).symbols.extract(idx, idx)
    det = chain.add(
        BlockSpec(
            f"det_{matrix.name}",
            f"determinant of {matrix.name}",
            rf"\det {matrix.latex}" if matrix.latex else "",
        ),
        sp.Matrix([_det_from_adjugate(Js, adj)]),
    ).symbols[0]
    return _embed(adj * bs / det, idx)


def _compressed(residuals: Sequence[sp.Matrix]) -> list[sp.Matrix]:
    """Drop the rows that are identically zero (structural zeros of planar bodies)."""
    return [sp.Matrix([r for r in res if r != 0]) for res in residuals]


def _unknown(vec: sp.Matrix) -> sp.Matrix:
    return vec.extract(active(vec), [0])


# --------------------------------------------------------------------------
# Definitions and equations


def definitions(s: ContactSymbols) -> list[Block]:
    """Named intermediates that only re-express the inputs (Fig. 1, Eqs. 7, 8, 15-17)."""
    M, m = s.main.mass, s.rdv.mass
    c = _Chain([])
    e = c.add(BlockSpec("eps", "mass ratio m/M", r"\epsilon", "15"), sp.Matrix([m / M])).symbols[0]
    mu_r = c.add(
        BlockSpec("mu_r", "reduced mass M m/(M+m) = m/(1+eps)", r"\mu_r", "16"),
        sp.Matrix([m / (1 + e)]),
    ).symbols[0]
    P = c.add(BlockSpec("P", "contact point to M's mass centre", r"\mathbf{P}"), -s.main_point)
    rho_M = c.add(
        BlockSpec(
            "rho_M",
            "contact point C_m from m's mass centre, main axes, C rho",
            r"\boldsymbol{\rho}'",
        ),
        s.C * s.rendezvous_point,
    )
    p = c.add(BlockSpec("p", "contact point to m's mass centre", r"\mathbf{p}"), -rho_M.symbols)
    q = c.add(
        BlockSpec("q", "m's mass centre relative to M's", r"\mathbf{q}"), p.symbols - P.symbols
    ).symbols
    iM = c.add(
        BlockSpec("iM", "inertia of m in main axes, C i C^T", r"\mathbf{i}'", symmetric=True),
        s.rdv.inertia_in_main_axes(s.C),
    ).symbols
    Sigma0 = c.add(
        BlockSpec("Sigma0", "angular momentum of M before contact", r"\boldsymbol{\Sigma}_0", "7"),
        s.main.angular_momentum(s.Lambda0),
    ).symbols
    rdv_main = RigidBody("m", m, iM, s.rdv.structure)
    sigma0 = c.add(
        BlockSpec("sigma0", "angular momentum of m before contact", r"\boldsymbol{\sigma}_0", "8"),
        rdv_main.angular_momentum(s.lambda0),
    ).symbols
    # CMC positions, Eq. (15): R = -eps/(1+eps) q, r = q/(1+eps), so m r = mu_r q = -M R.
    R = -e / (1 + e) * q
    r = q / (1 + e)
    mr = c.add(
        BlockSpec(
            "mr", "first moment of m about the CMC, m r = mu_r q = -M R", r"m\mathbf{r}", "15"
        ),
        recognise(m * r, mu_r * q, c.blocks),
    ).symbols
    du0 = c.add(
        BlockSpec(
            "du0",
            "velocity of m's mass centre relative to M's before contact, u0 - U0",
            r"\dot{\mathbf{q}}_0^-",
        ),
        s.u0 - s.U0,
    ).symbols
    # H0^c about the CMC; since M R + m r = 0 it is Sigma0 + sigma0 + m r x (u0 - U0).
    H0c = recognise(
        Sigma0 + M * R.cross(s.U0) + sigma0 + m * r.cross(s.u0),
        Sigma0 + sigma0 + mr.cross(du0),
        c.blocks,
    )
    c.add(
        BlockSpec(
            "H0c", "system angular momentum about the CMC", r"\mathbf{H}_0^{\mathrm{c}}", "17"
        ),
        H0c,
    )
    # Velocity of C_m relative to C_M just before contact (the left side of Eq. 3 at 0-).
    c.add(
        BlockSpec(
            "qdot_m",
            "velocity of C_m relative to C_M just before contact",
            r"\dot{\mathbf{q}}_c^-",
            "3",
        ),
        recognise(
            (s.u0 + p.symbols.cross(s.lambda0)) - (s.U0 + P.symbols.cross(s.Lambda0)),
            du0 + p.symbols.cross(s.lambda0) - P.symbols.cross(s.Lambda0),
            c.blocks,
        ),
    )
    return c.blocks


def _sym(blocks: Sequence[Block], name: str) -> sp.Matrix:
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
        Equation("9", M * s.U0 + s.Ic, M * s.V0, "impulse on M"),
    ]


def residuals_of(eqs: Sequence[Equation]) -> list[sp.Matrix]:
    """Residuals oriented so that the unknowns enter with a positive sign (the
    named matrices are then the physical, positive-definite inertias)."""
    return [
        sp.Matrix(e.rhs) - sp.Matrix(e.lhs)
        if e.tag in MOMENTUM_TAGS
        else sp.Matrix(e.lhs) - sp.Matrix(e.rhs)
        for e in eqs
    ]


def _in_terms_of(elim) -> dict[sp.Symbol, sp.Expr]:
    """The eliminated unknowns, back-substituted, in terms of the one left for
    the final named system (which is not an elimination step)."""
    solved: dict[sp.Symbol, sp.Expr] = {}
    for unknown, x in reversed(elim.partial):
        solved.update(zip(unknown, x.xreplace(solved), strict=True))
    return solved


def energy_identity(
    s: ContactSymbols, eqs: Sequence[Equation], defs: Sequence[Block], model: str
) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """The kinetic energy lost as the work of the contact impulses.

    Returns ``(exact, cheap, combination)``: ``exact`` is T(0-) - T(0+) from
    the body descriptions; ``cheap`` is

        1/2 I_c . (q̇_c + q̇_c^-) + 1/2 tau_c . (ν0 + λ0 - Λ0)

    (the impulse and torque on M times the mean relative velocities of the
    contact points; the torque term vanishes for the torque-free model), with
    I_c and tau_c from Eqs. (9), (10); ``combination`` is a linear combination
    of the residuals of the governing equations such that
    ``exact == cheap + combination`` holds identically.
    """
    M, m = s.main.mass, s.rdv.mass
    P, p = _sym(defs, "P"), _sym(defs, "p")
    Sigma0, qdot_m = _sym(defs, "Sigma0"), _sym(defs, "qdot_m")
    iM = _sym(defs, "iM")
    rdv_main = RigidBody("m", m, iM, s.rdv.structure)
    H0 = s.main.angular_momentum(s.Omega0)
    Ic = M * (s.V0 - s.U0)  # Eq. (9)
    tau = H0 - Sigma0 - Ic.cross(P)  # Eq. (10)
    exact = (
        s.main.kinetic_energy(s.U0, s.Lambda0)
        + rdv_main.kinetic_energy(s.u0, s.lambda0)
        - s.main.kinetic_energy(s.V0, s.Omega0)
        - rdv_main.kinetic_energy(s.v0, s.omega0)
    )
    res = residuals_of(eqs)
    half = sp.Rational(1, 2)
    r1, r3 = res[0], res[2]
    if model == "prescribed":
        r2, r4 = res[1], res[3]
        cheap = half * Ic.dot(s.qdot_c + qdot_m) + half * tau.dot(s.nu0 + s.lambda0 - s.Lambda0)
        extra = half * tau.dot(r4)
    else:
        # tau_c is the residual of (2') itself: zero on the solution.
        r2 = res[1] + res[3]
        cheap = half * Ic.dot(s.qdot_c + qdot_m)
        extra = half * res[1].dot(s.omega0 - s.Omega0 + s.lambda0 - s.Lambda0)
    combination = (
        half * Ic.dot(r3)
        + extra
        - half * r1.dot(s.v0 + s.u0)
        - half * (s.omega0 + s.lambda0).dot(r2 - p.cross(r1))
    )
    return exact, cheap, combination


# --------------------------------------------------------------------------
# Solution


def _light(blocks: Sequence[Block]) -> list[Block]:
    """The blocks to expand in a check, without C i C^T: the identities hold for
    any symmetric i', and expanding it to direction cosines only costs time."""
    return [b for b in blocks if b.name != "iM"]


def _solve_prescribed(s: ContactSymbols, defs: list[Block], res: list[sp.Matrix]) -> _Chain:
    M, m = s.main.mass, s.rdv.mass
    mu_r = _sym(defs, "mu_r")[0]
    q, p = _sym(defs, "q"), _sym(defs, "p")
    iM, mr = _sym(defs, "iM"), _sym(defs, "mr")
    # ω0 from (4), V0 from (1), v0 from (3): divisions.  Ω0 is left for (2).
    elim = block_eliminate(
        _compressed(res),
        [Step(_unknown(s.omega0), 3), Step(_unknown(s.V0), 0), Step(_unknown(s.v0), 2)],
        context=defs,
    )
    partial = _in_terms_of(elim)
    c = _Chain([])
    # q̇' at 0+ (Eq. 21): m's mass centre relative to M, as seen in main axes.
    qdotp0 = c.add(
        BlockSpec(
            "qdotp0",
            "velocity of m's mass centre relative to M, seen in main axes, just after contact",
            r"\dot{\mathbf{q}}'_0",
            "21",
        ),
        s.qdot_c + s.nu0.cross(p),
    ).symbols
    # v0 - V0 = q̇'_0 + Ω0 x q; the impulse from (9) with (1): M(V0 - U0) = -m(v0 - u0).
    qdot0 = qdotp0 + s.Omega0.cross(q)
    omega0 = s.Omega0 + s.nu0
    du0 = _sym(defs, "du0")
    Ic = mu_r * (du0 - qdot0)
    V0, v0 = s.U0 + Ic / M, s.u0 - Ic / m
    light = _light([*defs, *c.blocks])
    for name, mine, unknown in (("omega0", omega0, s.omega0), ("V0", V0, s.V0), ("v0", v0, s.v0)):
        _check(mine, unknown.xreplace(partial), light, name)
    # (2) with the above: I_0^c Ω0 = H0^c - i' ν0 - m r x q̇'_0 (the paper's Eq. 51b form).
    sub = dict(zip(s.omega0, omega0, strict=True)) | dict(zip(s.V0, V0, strict=True))
    sub |= dict(zip(s.v0, v0, strict=True))
    eye = sp.eye(3)
    Omega0 = named_system(
        c,
        res[1].xreplace(sub),
        s.Omega0,
        BlockSpec(
            "J0",
            "system inertia about the CMC at contact",
            r"\mathbf{I}_0^{\mathrm{c}}",
            symmetric=True,
        ),
        BlockSpec(
            "b0",
            "right-hand side of the system for Omega0: H0c less the prescribed relative motion",
            r"\mathbf{b}_0",
        ),
        s.main.inertia + iM + mr.dot(q) * eye - mr * q.T,
        _sym(defs, "H0c") - iM * s.nu0 - mr.cross(qdotp0),
        light,
    )
    c.own("Omega0", s.Omega0, Omega0, "Omega0 just after contact")
    c.own("omega0", s.omega0, omega0, "omega0 just after contact, Eq. (4)")
    rel = c.add(
        BlockSpec(
            "qdot0",
            "velocity of m's mass centre relative to M's just after contact, v0 - V0",
            r"\dot{\mathbf{q}}_0",
        ),
        qdot0,
    ).symbols
    c.own("Ic", s.Ic, mu_r * (du0 - rel), "contact impulse on M, Eq. (9)")
    c.own("V0", s.V0, s.U0 + s.Ic / M, "V0 just after contact, Eq. (9)")
    c.own("v0", s.v0, s.u0 - s.Ic / m, "v0 just after contact, Eq. (1)")
    return c


def _solve_torque_free(s: ContactSymbols, defs: list[Block], res: list[sp.Matrix]) -> _Chain:
    M, m = s.main.mass, s.rdv.mass
    mu_r = _sym(defs, "mu_r")[0]
    p, P = _sym(defs, "p"), _sym(defs, "P")
    iM = _sym(defs, "iM")
    R = active(s.Omega0)
    # V0 from (9), v0 from (1), Ω0 from (2'), ω0 from (4'), all in terms of I_c.
    elim = block_eliminate(
        _compressed(res),
        [
            Step(_unknown(s.V0), 4),
            Step(_unknown(s.v0), 0),
            Step(
                _unknown(s.Omega0),
                1,
                matrix=BlockSpec("A_M", "inertia of M, Eq. (2')", symmetric=True),
            ),
            Step(
                _unknown(s.omega0),
                3,
                matrix=BlockSpec("A_m", "inertia of m, Eq. (4')", symmetric=True),
            ),
        ],
        context=defs,
    )
    partial = _in_terms_of(elim)
    c = _Chain([])
    I_inv = inverse_blocks(
        c, "I", s.main.inertia, R, "inverse of M's inertia tensor", r"\mathbf{I}"
    )
    i_inv = inverse_blocks(c, "iM", iM, R, "inverse of m's inertia in main axes", r"\mathbf{i}'")
    # Rotation per unit impulse: Ω0 - Λ0 = I^-1 (I_c x P), ω0 - λ0 = i'^-1 (p x I_c).
    W_M = c.add(
        BlockSpec(
            "W_M", "change of M's angular velocity per unit impulse, I^-1 [P]x^T", r"\mathbf{W}_M"
        ),
        I_inv * skew(P).T,
    ).symbols
    W_m = c.add(
        BlockSpec(
            "W_m", "change of m's angular velocity per unit impulse, i'^-1 [p]x", r"\mathbf{W}_m"
        ),
        i_inv * skew(p),
    ).symbols
    Omega0 = s.Lambda0 + W_M * s.Ic
    omega0 = s.lambda0 + W_m * s.Ic
    V0 = s.U0 + s.Ic / M
    v0 = s.u0 - s.Ic / m
    known = _light([*defs, *elim.blocks, *c.blocks])
    for name, mine, unknown in (
        ("V0", V0, s.V0),
        ("v0", v0, s.v0),
        ("Omega0", Omega0, s.Omega0),
        ("omega0", omega0, s.omega0),
    ):
        _check(mine, unknown.xreplace(partial), known, name)
    # (3): K0 I_c = q̇_c^- - q̇_c with K0 = (1/mu_r) 1 + [P]x^T I^-1 [P]x + [p]x^T i'^-1 [p]x.
    sub = dict(zip(s.V0, V0, strict=True)) | dict(zip(s.v0, v0, strict=True))
    sub |= dict(zip(s.Omega0, Omega0, strict=True)) | dict(zip(s.omega0, omega0, strict=True))
    r3 = -res[2].xreplace(sub)
    T = active(s.Ic)
    K_form = sp.eye(3) / mu_r + skew(P).T * I_inv * skew(P) + skew(p).T * i_inv * skew(p)
    cheap_K = sp.eye(3) / mu_r + skew(P) * W_M - skew(p) * W_m
    _check(
        K_form, cheap_K, [b for b in c.blocks if b.name in ("W_M", "W_m")], "K0 through W_M, W_m"
    )
    Ic = named_system(
        c,
        r3,
        s.Ic,
        BlockSpec(
            "K0",
            "collision matrix: inverse effective mass at the contact point",
            r"\mathbf{K}_0",
            symmetric=True,
        ),
        BlockSpec(
            "b0", "velocity of C_m relative to C_M to be removed, qdot_m - qdot_c", r"\mathbf{b}_0"
        ),
        _restrict(cheap_K, T),
        _sym(defs, "qdot_m") - s.qdot_c,
        [b for b in defs if b.name in ("eps", "mu_r", "du0", "qdot_m")],
    )
    c.own("Ic", s.Ic, Ic, "contact impulse on M, Eq. (9)")
    c.own("Omega0", s.Omega0, Omega0, "Omega0 just after contact, Eq. (2')")
    c.own("omega0", s.omega0, omega0, "omega0 just after contact, Eq. (4')")
    c.own("V0", s.V0, V0, "V0 just after contact, Eq. (9)")
    c.own("v0", s.v0, v0, "v0 just after contact, Eq. (1)")
    return c


def solve(s: ContactSymbols, model: str) -> ClosedForm:
    defs = definitions(s)
    eqs = assemble(s, model, defs)
    res = residuals_of(eqs)
    M = s.main.mass
    P, Sigma0 = _sym(defs, "P"), _sym(defs, "Sigma0")
    chain = (
        _solve_prescribed(s, defs, res)
        if model == "prescribed"
        else _solve_torque_free(s, defs, res)
    )
    H0 = chain.add(
        BlockSpec("H0", "angular momentum of M after contact", r"\mathbf{H}_0", "5"),
        s.main.angular_momentum(s.Omega0),
    ).symbols
    half = sp.Rational(1, 2)
    exact, cheap, combination = energy_identity(s, eqs, defs, model)
    _check(exact, cheap + combination, _light(defs), "energy loss as the work of the impulses")
    Ic_def = M * (s.V0 - s.U0)  # Eq. (9), for the checks below
    if model == "torque-free":
        # The appendix: no concentrated torque.  Checked with the impulse left
        # free: M's angular momentum about the contact point is unchanged.
        _check(
            H0 - Sigma0 - s.Ic.cross(P),
            sp.zeros(3, 1),
            _light([*defs, *[b for b in chain.blocks if b.name != "Ic"]]),
            "zero torque",
        )
        torque = sp.zeros(3, 1)
        energy_loss = half * s.Ic.dot(s.qdot_c + _sym(defs, "qdot_m"))
    else:
        # Angular impulse on M about its mass centre, then Eq. (10).
        dH0 = chain.add(
            BlockSpec(
                "dH0",
                "change of M's angular momentum, H0 - Sigma0 = I_c x P + tau_c",
                r"\Delta\mathbf{H}_0",
                "10",
            ),
            H0 - Sigma0,
        ).symbols
        torque = chain.add(
            BlockSpec("tau_c", "concentrated contact torque on M", r"\boldsymbol{\tau}_c", "10"),
            dH0 - s.Ic.cross(P),
        ).symbols
        # The work of the impulses with I_c . (P x Lambda0) + tau_c . Lambda0 =
        # Lambda0 . (H0 - Sigma0) by (10): no cross product with Lambda0.
        p, du0 = _sym(defs, "p"), _sym(defs, "du0")
        energy_loss = half * (
            s.Ic.dot(s.qdot_c + du0 + p.cross(s.lambda0))
            + torque.dot(s.nu0 + s.lambda0)
            - s.Lambda0.dot(dH0)
        )
        definitional = {
            **dict(zip(s.Ic, Ic_def, strict=True)),
            **dict(zip(dH0, H0 - Sigma0, strict=True)),
        }
        tau_def = H0 - Sigma0 - Ic_def.cross(P)
        definitional |= dict(zip(torque, tau_def, strict=True))
        _check(
            cheap,
            energy_loss.xreplace(definitional),
            _light([*defs, *[b for b in chain.blocks if b.name == "H0"]]),
            "energy loss, emitted form",
        )
    blocks = [*defs, *chain.blocks]
    numeric = (
        _numeric_prescribed(s, defs, chain.blocks)
        if model == "prescribed"
        else _numeric_torque_free(s, defs, chain.blocks, res)
    )

    inputs = [
        *mass_ports(s.main),
        Port("U0", s.U0, "velocity of M before contact [m/s]", r"\mathbf{U}_0"),
        Port(
            "Lambda0",
            s.Lambda0,
            "angular velocity of M before contact [rad/s]",
            r"\boldsymbol{\Lambda}_0",
        ),
        *mass_ports(s.rdv),
        Port("C", s.C, "DCM from rendezvous axes to main axes", r"\mathbf{C}"),
        Port("u0", s.u0, "velocity of m before contact [m/s]", r"\mathbf{u}_0"),
        Port(
            "lambda0",
            s.lambda0,
            "angular velocity of m before contact [rad/s]",
            r"\boldsymbol{\lambda}_0",
        ),
        Port(
            "main_point",
            s.main_point,
            "contact point C_M from M's mass centre, main axes [m]",
            r"\mathbf{c}_M",
        ),
        Port(
            "rendezvous_point",
            s.rendezvous_point,
            "contact point C_m from m's mass centre, rendezvous axes [m]",
            r"\boldsymbol{\rho}",
        ),
        Port(
            "qdot_c",
            s.qdot_c,
            "velocity of C_m relative to C_M just after contact [m/s]",
            r"\dot{\mathbf{q}}_c",
        ),
    ]
    if model == "prescribed":
        inputs.append(
            Port(
                "nu0",
                s.nu0,
                "angular velocity of m relative to M just after contact [rad/s]",
                r"\boldsymbol{\nu}_0",
            )
        )
    outputs = [
        Port("V0", s.V0, "velocity of M after contact [m/s]", r"\mathbf{V}_0"),
        Port("v0", s.v0, "velocity of m after contact [m/s]", r"\mathbf{v}_0"),
        Port(
            "Omega0",
            s.Omega0,
            "angular velocity of M after contact [rad/s]",
            r"\boldsymbol{\Omega}_0",
        ),
        Port(
            "omega0",
            s.omega0,
            "angular velocity of m after contact [rad/s]",
            r"\boldsymbol{\omega}_0",
        ),
        Port("impulse", s.Ic, "contact impulse I_c on M, Eq. (9) [N s]", r"\mathbf{I}_c"),
        Port(
            "torque",
            torque,
            "concentrated contact torque tau_c on M, Eq. (10) [N m s]",
            r"\boldsymbol{\tau}_c",
        ),
        Port(
            "energy_loss",
            sp.Matrix([energy_loss]),
            "kinetic energy before minus after, the work of the contact impulses [J]",
            r"\Delta T",
        ),
        Port(
            "H0c",
            _sym(defs, "H0c"),
            "system angular momentum about the CMC [kg m^2/s]",
            r"\mathbf{H}_0^{\mathrm{c}}",
        ),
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
        blocks=blocks,
        equations=list(eqs),
        numeric_blocks=numeric,
    )


# --------------------------------------------------------------------------
# The arrangements emitted for CasADi (numerically stable, proven equal)


def _pick(blocks: Sequence[Block], *names: str) -> list[Block]:
    return [next(b for b in blocks if b.name == n) for n in names]


def _numeric_prescribed(
    s: ContactSymbols, defs: list[Block], chain: Sequence[Block]
) -> list[Block] | None:
    """Eq. (2) solved for the *change* dΩ = Ω0 - Λ0 by LDL^T:

        I_0^c dΩ = i' (λ0 - Λ0 - ν0) + μ_r q x w,   w = (u0 - U0) - q̇'_0 - Λ0 x q,

    then I_c = μ_r (w - dΩ x q), ΔH0 = I dΩ.  Why: with the cofactor solution
    the loss grows with the square of the condition number of I_0^c, and
    I Ω0 - Σ0 cancels when M >> m; here nothing cancels and the 3x3 solve is
    backward stable.  Proof: I_0^c Λ0 + rhs = b0 identically (any symmetric
    i'), ldl_solve proves I_0^c dΩ = rhs, and I_c, ΔH0 through dΩ equal the
    paper's with Ω0 = Λ0 + dΩ.
    """
    if active(s.Omega0) != [0, 1, 2]:
        return None  # planar specialisations are not emitted
    mu_r = _sym(defs, "mu_r")[0]
    q, iM, du0 = _sym(defs, "q"), _sym(defs, "iM"), _sym(defs, "du0")
    J0, b0 = _sym(chain, "J0"), _sym(chain, "b0")
    light = _light([*defs, *chain])
    c = _Chain([*_pick(chain, "qdotp0", "J0")])
    qdotp0 = _sym(chain, "qdotp0")
    w = c.add(
        BlockSpec("w", "relative velocity to remove: (u0 - U0) - qdot'_0 - Lambda0 x q"),
        du0 - qdotp0 - s.Lambda0.cross(q),
    ).symbols
    rhs = c.add(
        BlockSpec("c0", "right-hand side of I_0^c dOmega0 = c0"),
        iM * ((s.lambda0 - s.Lambda0) - s.nu0) + mu_r * q.cross(w),
    ).symbols
    _check(J0 * s.Lambda0 + rhs, b0, [*light, *c.blocks], "I_0^c Lambda0 + c0 = b0")
    dOmega = rotation("dOmega0")
    new, _ = ldl_solve("dOmega0", J0, rhs, "I_0^c dOmega0 = c0", dOmega)
    c.blocks.extend(new)
    c.own("Omega0", s.Omega0, s.Lambda0 + dOmega, "Omega0 just after contact")
    c.blocks.extend(_pick(chain, "omega0"))
    Ic = mu_r * (w - dOmega.cross(q))
    at = dict(zip(s.Omega0, s.Lambda0 + dOmega, strict=True))
    paper_Ic = _pick(chain, "Ic")[0].value.xreplace(_sym_map(chain, "qdot0")).xreplace(at)
    _check(Ic, paper_Ic, [*light, *c.blocks[: -len(new) - 2]], "I_c through dOmega0")
    c.own("Ic", s.Ic, Ic, "contact impulse on M, Eq. (9)")
    c.blocks.extend(_pick(chain, "V0", "v0"))
    dH0 = _pick(chain, "dH0")[0]
    _check(
        s.main.inertia * dOmega,
        expand_blocks(dH0.value, _pick(chain, "H0")).xreplace(at),
        light,
        "Delta H0 through dOmega0",
    )
    c.own("dH0", dH0.symbols, s.main.inertia * dOmega, dH0.description)
    c.blocks.extend(_pick(chain, "tau_c"))
    return [*defs, *c.blocks]


def _sym_map(blocks: Sequence[Block], name: str) -> dict[sp.Symbol, sp.Expr]:
    return dict(_pick(blocks, name)[0].pairs())


def _numeric_torque_free(
    s: ContactSymbols, defs: list[Block], chain: Sequence[Block], res: Sequence[sp.Matrix]
) -> list[Block] | None:
    """The appendix solved for the changes of both angular velocities,
    z = (Ω0 - Λ0, ω0 - λ0), by LDL^T of the 6x6 SPD system

        (diag(I, i') + μ_r Bᵀ B) z = -μ_r Bᵀ b0,   B = [-[P]x, [p]x],

    then I_c = μ_r (b0 + B z) (Eq. 3 with Eqs. 1, 9).  Why: the paper's K0
    holds [p]xᵀ i'⁻¹ [p]x, which for a slender body is huge along one
    direction; forming it rounds away the rest of K0, and the error grows
    with the square of i's condition number (slip of the contact point
    1.7e-7 m/s at principal moments (1e-3, 1e3, 1e3)).  The 6x6 matrix is the
    generalised inertia of the two rotations, positive definite whatever the
    bodies, and never inverted.  Proof: with z free, I_c as above, V0, v0
    from Eqs. (9), (1), the residuals of Eqs. (1), (3), (9) vanish
    identically and those of Eqs. (2'), (4') are the rows of the 6x6 system;
    ldl_solve proves that system solved; the governing equations have one
    solution, which the paper's closed form is.
    """
    if active(s.Ic) != [0, 1, 2]:
        return None
    M, m = s.main.mass, s.rdv.mass
    mu_r = _sym(defs, "mu_r")[0]
    P, p, iM = _sym(defs, "P"), _sym(defs, "p"), _sym(defs, "iM")
    b0 = _pick(chain, "b0")[0]
    c = _Chain([])
    B = sp.Matrix.hstack(-skew(P), skew(p))
    K6 = c.add(
        BlockSpec(
            "K6",
            "generalised inertia of the two rotations at contact, diag(I, i') + mu_r B^T B",
            symmetric=True,
        ),
        sp.diag(s.main.inertia, iM) + mu_r * B.T * B,
    ).symbols
    c.blocks.append(b0)
    rhs = c.add(
        BlockSpec("c6", "right-hand side of K6 z = c6, -mu_r B^T b0"), -mu_r * B.T * b0.symbols
    ).symbols
    z = sp.Matrix([sp.Symbol(f"z_{k + 1}", real=True) for k in range(6)])
    Ic = mu_r * (b0.symbols + B * z)
    sub = dict(zip(s.Omega0, s.Lambda0 + z[:3, 0], strict=True))
    sub |= dict(zip(s.omega0, s.lambda0 + z[3:, 0], strict=True))
    sub |= dict(zip(s.V0, s.U0 + Ic / M, strict=True)) | dict(zip(s.v0, s.u0 - Ic / m, strict=True))
    sub |= dict(zip(s.Ic, Ic, strict=True))
    rows = K6 * z - rhs
    light = _light([*defs, *c.blocks])
    # res: (1), (2'), (3), (4'), (9); (2') and (4') are after - before.
    want = [sp.zeros(3, 1), rows[:3, 0], sp.zeros(3, 1), rows[3:, 0], sp.zeros(3, 1)]
    for k, (r, w) in enumerate(zip(res, want, strict=True)):
        _check(r.xreplace(sub), w, light, f"torque-free residual {k} through K6")
    # Not refined: this solve meets the accuracy bar without it (tests/test_accuracy.py,
    # and 6,400 further seeded cases), and refining the 6x6 made the batched contact
    # cost 1.4x the paper's arrangement (benchmarks/accuracy_cost.py; target 1.3x).
    new, _ = ldl_solve("z", K6, rhs, "K6 z = c6", z, refine=False)
    c.blocks.extend(new)
    c.own("Ic", s.Ic, Ic, "contact impulse on M, Eq. (9)")
    c.own("Omega0", s.Omega0, s.Lambda0 + z[:3, 0], "Omega0 just after contact, Eq. (2')")
    c.own("omega0", s.omega0, s.lambda0 + z[3:, 0], "omega0 just after contact, Eq. (4')")
    return [*defs, *c.blocks, *_pick(chain, "V0", "v0", "H0")]


@register("contact_prescribed")
def contact_prescribed() -> ClosedForm:
    """General 3-D contact with prescribed q̇_c and ν0, Eqs. (1)-(10)."""
    return solve(contact_symbols("general"), "prescribed")


@register("contact_torque_free")
def contact_torque_free() -> ClosedForm:
    """General 3-D contact with zero contact torque (appendix)."""
    return solve(contact_symbols("general"), "torque-free")
