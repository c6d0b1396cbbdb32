"""The governing equations and named intermediates in the paper's vector notation.

For each registered derivation, :func:`vector_forms` assembles from the
bodies' named vectors and tensors (its Ports and Blocks: U_0, I, C, P, ...)

- the governing equations, Eqs. (1)-(4), (2'), (4'), (9) at contact, (16) and
  (17) during the maneuver, (29) at latching, as the paper states them: cross
  products, I . Omega, C i C^T, the combined inertia I^c;
- the named intermediates and outputs that have a vector form (P = -c_M,
  i' = C i C^T, H_0^c = Sigma_0 + sigma_0 + m r x (u_0 - U_0), I^c_0, ...).

Every form is checked before it is returned: its components, with the
intermediates substituted back, equal those the derivation assembled
(:attr:`ClosedForm.equations`, :attr:`Block.value`, :attr:`Port.value`); a form
that does not is an error, not a silent fallback.  The solutions of the 3x3
systems (cofactors, determinants, Omega_0, Omega_T^c, ...) have no such form
and stay in components, where an engineer checks numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import sympy as sp

from derive.closed_form import ClosedForm, expand_blocks
from derive.vector import EYE, Vec, VecEquation, named, scalar


@dataclass
class VectorForms:
    """Vector forms of one derivation, keyed by equation tag, block and output name."""

    equations: dict[str, VecEquation] = field(default_factory=dict)
    blocks: dict[str, Vec] = field(default_factory=dict)
    outputs: dict[str, Vec] = field(default_factory=dict)
    #: Named tensors that are neither inputs nor intermediates (A_eta).
    defined: dict[str, tuple[Vec, str]] = field(default_factory=dict)
    #: Per form (("equation", tag), ("block", name), ("output", name)): the
    #: intermediates to substitute back before its components equal the
    #: derivation's; empty when both are written in the same ones.
    expand: dict[tuple[str, str], tuple] = field(default_factory=dict)


class _Names:
    """The derivation's vectors and scalars by name, as Vec leaves."""

    def __init__(self, cf: ClosedForm):
        self.cf = cf
        self.unknowns: set[sp.Symbol] = set()

    def __getattr__(self, name: str) -> Vec:
        return self[name]

    def __getitem__(self, name: str) -> Vec:
        cf = self.cf
        for blk in cf.blocks:
            if blk.name == name and blk.latex:
                if blk.symbols.shape == (1, 1):
                    return scalar(blk.symbols[0])
                return named(blk.latex, blk.symbols)
        for port in [*cf.inputs, *cf.outputs]:
            if port.name == name:
                if port.value.shape == (1, 1):
                    return scalar(port.value[0])
                return named(port.latex, port.value)
        raise KeyError(name)

    def sym(self, name: str) -> sp.Expr:
        """A scalar block or input (epsilon, mu_r, M) as a sympy symbol."""
        return self[name].args[0]

    def unknown(self, block: str, latex: str) -> Vec:
        """A solved unknown: the block's symbols under its output's typesetting."""
        symbols = self.cf.block(block).symbols
        self.unknowns |= {s for s in symbols if isinstance(s, sp.Symbol)}
        return named(latex, symbols)


def skew(v: Vec) -> Vec:
    """``[v]x``, the cross-product matrix: ``[v]x w = v x w``."""
    return Vec("skew", (v,))


def _parallel_axis(mass: sp.Expr, r: Vec) -> Vec:
    """mass (|r|^2 1 - r r^T): the inertia of a point mass at r."""
    return mass * (r.norm2() * EYE - r.times(r.T))


def _contact(cf: ClosedForm, n: _Names) -> VectorForms:
    f = VectorForms()
    M, m, mu_r = n.sym("M"), n.sym("m"), n.sym("mu_r")
    V0, v0 = n.unknown("V0", r"\mathbf{V}_0"), n.unknown("v0", r"\mathbf{v}_0")
    Om, om = (
        n.unknown("Omega0", r"\boldsymbol{\Omega}_0"),
        n.unknown("omega0", r"\boldsymbol{\omega}_0"),
    )
    Ic = n.unknown("Ic", r"\mathbf{I}_c")
    U0, u0, P, p = n.U0, n.u0, n.P, n.p
    I, iM = n.I, n.iM
    eq = f.equations
    eq["1"] = VecEquation("1", M * U0 + m * u0, M * V0 + m * v0, "")
    eq["3"] = VecEquation("3", v0 + p.cross(om) - V0 - P.cross(Om), n.qdot_c, "")
    if cf.name == "contact_prescribed":
        eq["2"] = VecEquation(
            "2",
            n.Sigma0 + M * P.cross(U0) + n.sigma0 + m * p.cross(u0),
            I.dot(Om) + M * P.cross(V0) + iM.dot(om) + m * p.cross(v0),
            "",
        )
        eq["4"] = VecEquation("4", om - Om, n.nu0, "")
    else:
        eq["2'"] = VecEquation("2'", n.Sigma0 + M * P.cross(U0), I.dot(Om) + M * P.cross(V0), "")
        eq["4'"] = VecEquation("4'", n.sigma0 + m * p.cross(u0), iM.dot(om) + m * p.cross(v0), "")
        eq["9"] = VecEquation("9", Ic + M * U0, M * V0, "")
    b = f.blocks
    b["P"] = -n.main_point
    b["rho_M"] = n.C.times(n.rendezvous_point)
    b["p"] = -n.rho_M
    b["q"] = p - P
    b["iM"] = n.C.times(n.i).times(n.C.T)
    b["Sigma0"] = I.dot(n.Lambda0)
    b["sigma0"] = iM.dot(n.lambda0)
    b["mr"] = mu_r * n.q
    b["du0"] = u0 - U0
    b["H0c"] = n.Sigma0 + n.sigma0 + n.mr.cross(n.du0)
    b["qdot_m"] = n.du0 + n.Lambda0.cross(P) - n.lambda0.cross(p)
    b["V0"] = U0 + (1 / M) * Ic
    b["v0"] = u0 - (1 / m) * Ic
    b["H0"] = I.dot(Om)
    b["omega0"] = Om + n.nu0 if cf.name == "contact_prescribed" else n.lambda0 + n.W_m.times(Ic)
    if cf.name == "contact_prescribed":
        b["qdotp0"] = n.qdot_c + n.nu0.cross(p)
        b["J0"] = I + iM + n.mr.dot(n.q) * EYE - n.mr.times(n.q.T)
        b["b0"] = n.H0c - iM.dot(n.nu0) - n.mr.cross(n.qdotp0)
        b["qdot0"] = n.qdotp0 + Om.cross(n.q)
        b["Ic"] = mu_r * (n.du0 - n.qdot0)
        b["dH0"] = n.H0 - n.Sigma0
        b["tau_c"] = n.dH0 + P.cross(Ic)
    else:
        b["W_M"] = n.I_inv.times(skew(P).T)
        b["W_m"] = n.iM_inv.times(skew(p))
        b["K0"] = (1 / mu_r) * EYE + skew(P).times(n.W_M) + skew(p).T.times(n.W_m)
        b["b0"] = n.qdot_m - n.qdot_c
    return f


def _maneuver(cf: ClosedForm, n: _Names) -> VectorForms:
    f = VectorForms()
    eps, mu_r = n.sym("eps"), n.sym("mu_r")
    q, qd, iM, I, nu = n.q, n.qdot_rel, n.iM, n.I, n.nu
    (eq,) = cf.equations
    by_name = {s.name: s for s in sp.Matrix(eq.lhs).free_symbols}
    Om = named(r"\boldsymbol{\Omega}", sp.Matrix([by_name[f"Omega_{k}"] for k in (1, 2, 3)]))
    if cf.name == "maneuver_angular_velocity":
        n.unknowns |= set(Om.args[1])
    b = f.blocks
    b["iM"] = n.C.times(n.i).times(n.C.T)
    b["R"] = (-eps / (1 + eps)) * q
    b["h_rel"] = iM.dot(nu) + mu_r * q.cross(qd)
    b["J"] = I + iM + _parallel_axis(mu_r, q)
    J = n.J
    if cf.name == "maneuver_angular_velocity":
        A = named(r"\mathbf{A}_{\eta}", eq.rhs.jacobian(cf.input("Hc").value).T)
        f.defined[r"\mathbf{A}_{\eta}"] = (A, "the DCM of the quaternion $\\boldsymbol{\\eta}$")
        f.equations["17"] = VecEquation(
            "17", (I + iM + _parallel_axis(mu_r, q)).dot(Om) + n.h_rel, A.T.dot(n.Hc), ""
        )
        b["b"] = A.T.dot(n.Hc) - n.h_rel
        return f
    Omd = n.unknown("Omega_dot", r"\dot{\boldsymbol{\Omega}}")
    b["qdot"] = qd + Om.cross(q)
    b["iM_dot"] = skew(nu).times(iM) - iM.times(skew(nu))
    b["J_dot"] = n.iM_dot + mu_r * (2 * q.dot(qd) * EYE - qd.times(q.T) - q.times(qd.T))
    b["h_rel_dot"] = iM.dot(n.nudot) + n.iM_dot.dot(nu) + mu_r * q.cross(n.qddot_rel)
    hc = J.dot(Om) + n.h_rel
    f.equations["16"] = VecEquation(
        "16",
        n.J_dot.dot(Om) + J.dot(Omd) + n.h_rel_dot + Om.cross(hc),
        n.N + n.R.cross(n.F) + n.n_m + n.r.cross(n.f_m),
        "",
    )
    b["r"] = (1 / (1 + eps)) * q
    b["b"] = (
        n.R.cross(n.F)
        + n.N
        + n.n_m
        + n.r.cross(n.f_m)
        - n.J_dot.dot(Om)
        - Om.cross(hc)
        - n.h_rel_dot
    )
    b["qddot"] = n.qddot_rel + 2 * Om.cross(qd) + Om.cross(Om.cross(q)) + Omd.cross(q)
    o = f.outputs
    o["mechanism_force"] = (-eps / (1 + eps)) * n.F + (1 / (1 + eps)) * n.f_m - mu_r * n.qddot
    o["mechanism_torque"] = I.dot(Omd) + Om.cross(I.dot(Om)) - n.N
    o["hc"] = J.dot(Om) + n.h_rel
    return f


def _latch(cf: ClosedForm, n: _Names) -> VectorForms:
    f = VectorForms()
    M, m, eps, mu_r = n.sym("M"), n.sym("m"), n.sym("eps"), n.sym("mu_r")
    q, I, iM, Om = n.q_T, n.I, n.iM, n.Omega_T
    Omc = n.unknown("OmegaC_T", r"\boldsymbol{\Omega}_T^{\mathrm{c}}")
    R, r = n.R, n.r
    f.equations["29"] = VecEquation(
        "29", n.HcT, (I + _parallel_axis(M, R) + iM + _parallel_axis(m, r)).dot(Omc), ""
    )
    b = f.blocks
    b["iM"] = n.C_T.times(n.i).times(n.C_T.T)
    b["R"] = (-eps / (1 + eps)) * q
    b["r"] = (1 / (1 + eps)) * q
    b["qdot"] = n.qdot_rel_T + Om.cross(q)
    b["V"] = n.VC_T - (eps / (1 + eps)) * n.qdot
    b["v"] = n.VC_T + (1 / (1 + eps)) * n.qdot
    b["H"] = I.dot(Om)
    b["h"] = iM.dot(Om + n.nu_T)
    b["HcT"] = n.H + n.h + mu_r * q.cross(n.qdot)
    b["Jc"] = I + iM + _parallel_axis(mu_r, q)
    b["U"] = n.VC_T + Omc.cross(R)
    o = f.outputs
    o["impulse"] = mu_r * n.qdot + M * Omc.cross(R)
    IL = named(r"\mathbf{I}_L", cf.output("impulse").value)
    o["torque"] = I.dot(Omc) - n.H + IL.cross(n.latch_point)
    dW, dw = Om - Omc, Om + n.nu_T - Omc
    dq = n.qdot - Omc.cross(q)
    half = sp.Rational(1, 2)
    o["energy_loss"] = (
        half * dW.dot(I).dot(dW) + half * dw.dot(iM).dot(dw) + (half * mu_r) * dq.norm2()
    )
    return f


def _impact(cf: ClosedForm, n: _Names) -> VectorForms:
    """The point impact (derive.impact): the momentum balances of each body,
    the definitions shared with the contact, W_M, W_m and K."""
    f = VectorForms()
    M, m, mu_r = n.sym("M"), n.sym("m"), n.sym("mu_r")

    def unknown(name: str, latex: str) -> Vec:
        if any(b.name == name for b in cf.blocks):
            return n.unknown(name, latex)
        syms = sp.Matrix([sp.Symbol(f"{name}_{k}", real=True) for k in (1, 2, 3)])
        n.unknowns |= set(syms)
        return named(latex, syms)

    V0, v0 = unknown("V0", r"\mathbf{V}_0"), unknown("v0", r"\mathbf{v}_0")
    Om = unknown("Omega0", r"\boldsymbol{\Omega}_0")
    om = unknown("omega0", r"\boldsymbol{\omega}_0")
    up = unknown("u_p", r"\mathbf{u}^+")
    Pi = named(r"\boldsymbol{\Pi}", sp.Matrix([sp.Symbol(f"Pi_{k}", real=True) for k in (1, 2, 3)]))
    U0, u0, P, p, I, iM = n.U0, n.u0, n.P, n.p, n.I, n.iM
    eq = f.equations
    eq["I.1"] = VecEquation("I.1", M * U0 - Pi, M * V0, "")
    eq["I.2"] = VecEquation("I.2", n.Sigma0 + P.cross(Pi), I.dot(Om), "")
    eq["I.3"] = VecEquation("I.3", m * u0 + Pi, m * v0, "")
    eq["I.4"] = VecEquation("I.4", n.sigma0 + Pi.cross(p), iM.dot(om), "")
    eq["I.5"] = VecEquation("I.5", v0 + p.cross(om) - V0 - P.cross(Om), up, "")
    b = f.blocks
    b["P"] = -n.main_point
    b["rho_M"] = n.C.times(n.rendezvous_point)
    b["p"] = -n.rho_M
    b["q"] = p - P
    b["iM"] = n.C.times(n.i).times(n.C.T)
    b["Sigma0"] = I.dot(n.Lambda0)
    b["sigma0"] = iM.dot(n.lambda0)
    b["mr"] = mu_r * n.q
    b["du0"] = u0 - U0
    b["H0c"] = n.Sigma0 + n.sigma0 + n.mr.cross(n.du0)
    b["qdot_m"] = n.du0 + n.Lambda0.cross(P) - n.lambda0.cross(p)
    b["W_M"] = n.I_inv.times(skew(P).T)
    b["W_m"] = n.iM_inv.times(skew(p))
    b["K"] = (1 / mu_r) * EYE + skew(P).times(n.W_M) + skew(p).T.times(n.W_m)
    return f


BUILDERS: dict[str, Callable[[ClosedForm, _Names], VectorForms]] = {
    "contact_prescribed": _contact,
    "contact_torque_free": _contact,
    "maneuver_angular_velocity": _maneuver,
    "maneuver_rates": _maneuver,
    "latch": _latch,
    "impact_collision": _impact,
    "impact_response": _impact,
    "contact_impact_frictionless": _impact,
    "contact_impact_sticking": _impact,
}


def _zero(diff) -> bool:
    diff = sp.Matrix(diff) if isinstance(diff, sp.MatrixBase) else sp.Matrix([diff])
    return all(sp.expand(e) == 0 or sp.cancel(sp.expand(e)) == 0 for e in diff)


def definitions(cf: ClosedForm, unknowns: set[sp.Symbol]) -> tuple:
    """The blocks that define intermediates, not the solved unknowns (nor
    anything written in them): what an equation may be expanded with."""
    out, solved = [], set(unknowns)
    for blk in cf.blocks:
        syms = {s for s in blk.symbols if isinstance(s, sp.Symbol)}
        if syms & solved or blk.value.free_symbols & solved:
            solved |= syms
        else:
            out.append(blk)
    return tuple(out)


def check(cf: ClosedForm, forms: VectorForms, unknowns: set[sp.Symbol]) -> None:
    """Raise unless every vector form equals the derivation's components;
    record in ``forms.expand`` what each needs substituted back."""
    defs = definitions(cf, unknowns)

    def verify(key, a, b) -> None:
        # Directly first: both sides are usually written in the same named
        # intermediates; otherwise substitute the definitions back (not the
        # solved unknowns, which would turn an equation into 0 = 0).
        if _zero(a - b):
            forms.expand[key] = ()
        elif _zero(expand_blocks(a, defs) - expand_blocks(b, defs)):
            forms.expand[key] = defs
        else:
            raise AssertionError(f"{cf.name}: the vector form of {key} differs from components")

    for tag, veq in forms.equations.items():
        (eq,) = [e for e in cf.equations if e.tag == tag]
        got = sp.Matrix(veq.lhs.value()) - sp.Matrix(veq.rhs.value())
        verify(("equation", tag), got, sp.Matrix(eq.lhs) - sp.Matrix(eq.rhs))
    for name, vec in forms.blocks.items():
        verify(("block", name), sp.Matrix(vec.value()), cf.block(name).value)
    for name, vec in forms.outputs.items():
        got = vec.value()
        got = got if isinstance(got, sp.MatrixBase) else sp.Matrix([got])
        verify(("output", name), got, cf.output(name).value)


def vector_forms(cf: ClosedForm) -> VectorForms:
    """The checked vector forms of a derivation (empty if it has none)."""
    builder = BUILDERS.get(cf.name)
    names = _Names(cf)
    forms = builder(cf, names) if builder else VectorForms()
    check(cf, forms, names.unknowns)
    return forms
