"""The docking mechanism as an impedance (issue 23): the spring-damper wrench
between the two free vehicles during the retraction.

The paper prescribes the relative motion (Eqs. 16-22): the mechanism is
infinitely stiff.  Here it is a spring-damper in port axes that tracks the
same prescription, and both vehicles are free rigid bodies (their Newton-Euler
equations are ``compliant_body_rates`` of :mod:`derive.compliant`, one call per
body).  ``mechanism_wrench`` assembles, from the two bodies' states:

- m's port point p = r + A_m rho, its position s = A_M^T (p - R) from M's mass
  centre in main axes, its rate s_dot as seen in main axes (transport
  theorem), the relative attitude C = A_M^T A_m, the relative angular velocity
  nu = C omega - Omega, and q, q' (Eqs. 21, 22 without the prescription);
- the wrench on m, in main axes, with K_t = C_p diag(k_t) C_p^T and so on
  (C_p the port's axes):
  F = K_t (s_ref - s) + C_t (s_dot_ref - s_dot),
  N = K_r theta + C_r (nu_ref - nu), theta = rotvec(C_ref C^T);
- F acts on m at p and -F on M at the same point p; N is a couple on m and -N
  on M.  The loads on each body about its own mass centre (inertial axes) feed
  its Euler equations; on M in main axes they are the mechanism force -F and
  torque s x (-F) - N.

Checked here: s_dot and nu are the time derivatives of s and C along the
bodies' kinematics; the four loads have zero resultant and zero moment about
any point (so linear and angular momentum are conserved exactly); their
power is F . s_dot + N . nu (so without damping and with a constant reference
the spring energy of the translational spring, and of an isotropic rotational
one, is an exact integral).  theta, a rotation vector of a matrix, is
formed at run time (docking.phases.mechanism).
"""

from __future__ import annotations

import sympy as sp

from derive.bodies import cross, scalar, skew, translation
from derive.closed_form import Block, ClosedForm, Equation, Port
from derive.kinematics import quat_dcm, quat_rate, time_derivative
from derive.registry import register
from derive.zero import zero_modulo

#: The emitted functions, in the order the LaTeX section shows them.
MECHANISM_FUNCTIONS = ("mechanism_wrench",)


def _vec(name: str) -> sp.Matrix:
    return translation(name)


def _quat(name: str) -> sp.Matrix:
    return sp.Matrix([scalar(f"{name}_{j}") for j in (1, 2, 3, 4)])


def _mat(name: str) -> sp.Matrix:
    return sp.Matrix(3, 3, lambda j, k: sp.Symbol(f"{name}_{j + 1}{k + 1}", real=True))


def _vanishes(expr: sp.Matrix, quats: tuple[sp.Matrix, ...], what: str) -> None:
    """``expr`` is 0 wherever every quaternion in ``quats`` is a unit
    quaternion: exactly, its entries lie in the ideal of the unit norms
    (:func:`derive.zero.zero_modulo`), which holds every polynomial that
    vanishes on unit quaternions."""
    if not zero_modulo(expr, [q.dot(q) - 1 for q in quats]):
        raise AssertionError(what)


def _state_ports(R, V, Q, Om, r, v, q, om) -> list[Port]:
    return [
        Port("R", R, "position of M's mass centre, inertial axes [m]", r"\mathbf{R}"),
        Port("V", V, "velocity of M's mass centre, inertial axes [m/s]", r"\mathbf{V}"),
        Port(
            "Q", Q, "attitude quaternion of M, main axes -> inertial (scalar first)", r"\mathbf{Q}"
        ),
        Port("Omega", Om, "angular velocity of M, main axes [rad/s]", r"\boldsymbol{\Omega}"),
        Port("r", r, "position of m's mass centre, inertial axes [m]", r"\mathbf{r}"),
        Port("v", v, "velocity of m's mass centre, inertial axes [m/s]", r"\mathbf{v}"),
        Port(
            "q",
            q,
            "attitude quaternion of m, rendezvous axes -> inertial (scalar first)",
            r"\mathbf{q}",
        ),
        Port("omega", om, "angular velocity of m, rendezvous axes [rad/s]", r"\boldsymbol{\omega}"),
    ]


def _check(R, V, Q, Om, r, v, q, om, rho, s, sdot, C, nu) -> None:
    """The printed rates are the derivatives along the kinematics of the two
    free bodies (Q' = Q x [0, Omega]/2, q' = q x [0, omega]/2)."""
    rates = dict(zip(list(R) + list(r), list(V) + list(v), strict=True))
    rates.update(zip(Q, quat_rate(Q, Om), strict=True))
    rates.update(zip(q, quat_rate(q, om), strict=True))
    _vanishes(time_derivative(s, rates) - sdot, (Q, q), "mechanism: s_dot is not d s / d t")
    # [nu]x C = dC/dt: C's rate as seen in main axes is nu x C (appendix)
    _vanishes(time_derivative(C, rates) - skew(nu) * C, (Q, q), "mechanism: nu is not C's rate")


@register("mechanism_wrench")
def mechanism_wrench() -> ClosedForm:
    """The impedance's wrench from both bodies' states and the reference."""
    R, V, Q, Om = _vec("R"), _vec("V"), _quat("Q"), _vec("Omega")
    r, v, q, om = _vec("r"), _vec("v"), _quat("q"), _vec("omega")
    rho = _vec("rho")
    Cp = _mat("P")
    k = sp.Matrix([scalar(f"k_{j}") for j in range(1, 7)])
    c = sp.Matrix([scalar(f"c_{j}") for j in range(1, 7)])
    s_ref, sd_ref, theta, nu_ref = _vec("sigma"), _vec("w"), _vec("theta"), _vec("mu")

    CM, Cm = quat_dcm(Q), quat_dcm(q)
    CMs, Cms = _mat("CM"), _mat("Cm")
    bs = sp.Matrix([sp.Symbol(f"b_{j}", real=True) for j in (1, 2, 3)])
    ds = sp.Matrix([sp.Symbol(f"d_{j}", real=True) for j in (1, 2, 3)])
    ss = sp.Matrix([sp.Symbol(f"s_{j}", real=True) for j in (1, 2, 3)])
    sds = sp.Matrix([sp.Symbol(f"u_{j}", real=True) for j in (1, 2, 3)])
    Crs = _mat("C")
    nus = sp.Matrix([sp.Symbol(f"nu_{j}", real=True) for j in (1, 2, 3)])
    ys = sp.Matrix([sp.Symbol(f"y_{j}", real=True) for j in range(1, 7)])  # port-axes errors
    Fs = sp.Matrix([sp.Symbol(f"F_{j}", real=True) for j in (1, 2, 3)])
    Ns = sp.Matrix([sp.Symbol(f"N_{j}", real=True) for j in (1, 2, 3)])
    FIs = sp.Matrix([sp.Symbol(f"f_{j}", real=True) for j in (1, 2, 3)])
    NIs = sp.Matrix([sp.Symbol(f"n_{j}", real=True) for j in (1, 2, 3)])

    # kinematics of m's port point relative to M
    b = Cms * rho  # p - r, inertial
    d = r + bs - R  # p - R, inertial
    s = CMs.T * ds
    sdot = CMs.T * (v - V + cross(Cms * om, bs)) - cross(Om, ss)
    C = CMs.T * Cms
    nu = Crs * om - Om
    qrel = CMs.T * (r - R)
    qdot = CMs.T * (v - V) - cross(Om, qrel)
    # the errors along the port axes (the diagonal stiffness and damping act there)
    y_t = Cp.T * (s_ref - ss)
    y_v = Cp.T * (sd_ref - sds)
    y_w = Cp.T * (nu_ref - nus)
    y_th = Cp.T * theta
    F = Cp * sp.Matrix([k[j] * ys[j] + c[j] * y_v[j] for j in range(3)])
    N = Cp * sp.Matrix([k[3 + j] * ys[3 + j] + c[3 + j] * y_w[j] for j in range(3)])
    blocks = [
        Block("CM", CMs, CM, "DCM of M, main axes -> inertial", r"\mathbf{C}_M"),
        Block("Cm", Cms, Cm, "DCM of m, rendezvous axes -> inertial", r"\mathbf{C}_m"),
        Block("b", bs, b, "m's port point from m's mass centre, inertial", r"\mathbf{b}"),
        Block("d", ds, d, "m's port point from M's mass centre, inertial", r"\mathbf{d}"),
        Block("s", ss, s, "m's port point from M's mass centre, main axes", r"\mathbf{s}"),
        Block("u", sds, sdot, "rate of s as seen in main axes", r"\dot{\mathbf{s}}"),
        Block("C", Crs, C, "DCM rendezvous axes -> main axes", r"\mathbf{C}"),
        Block("nu", nus, nu, "relative angular velocity, main axes", r"\boldsymbol{\nu}"),
        Block(
            "y",
            ys,
            sp.Matrix([*y_t, *y_th]),
            "position and angle errors of the port, port axes",
            r"\mathbf{y}",
        ),
        Block("F", Fs, F, "mechanism force on m, main axes", r"\mathbf{F}"),
        Block("N", Ns, N, "mechanism couple on m, main axes", r"\mathbf{N}"),
        Block("f", FIs, CMs * Fs, "mechanism force on m, inertial", r"\mathbf{f}"),
        Block("n", NIs, CMs * Ns, "mechanism couple on m, inertial", r"\mathbf{n}"),
    ]
    force_m, moment_m = FIs, cross(bs, FIs) + NIs
    force_M, moment_M = -FIs, cross(ds, -FIs) - NIs

    # The balances below hold for any F and N, so they are proven with F and N
    # (and the errors y behind them) kept as symbols: the same identities,
    # without multiplying out the spring-damper law.
    kinematic = [blk for blk in blocks if blk.name not in ("y", "F", "N")]

    def expand(e: sp.Matrix) -> sp.Matrix:
        for blk in reversed(kinematic):
            e = e.xreplace(dict(blk.pairs()))
        return e

    _check(R, V, Q, Om, r, v, q, om, rho, expand(ss), expand(sds), expand(Crs), expand(nus))
    # equal and opposite, collinear: zero resultant and zero moment about the origin
    _vanishes(expand(force_m + force_M), (Q, q), "mechanism: the forces do not cancel")
    _vanishes(
        expand(cross(R, force_M) + moment_M + cross(r, force_m) + moment_m),
        (Q, q),
        "mechanism: the wrench has a moment: angular momentum would not be conserved",
    )
    # power of the loads on both bodies = F . s_dot + N . nu (main axes)
    CMe, Cme = quat_dcm(Q), quat_dcm(q)
    power = (
        force_m.dot(v)
        + moment_m.dot(Cme * om)
        + force_M.dot(V)
        + moment_M.dot(CMe * Om)
        - (Fs.dot(sds) + Ns.dot(nus))
    )
    _vanishes(expand(sp.Matrix([power])), (Q, q), "mechanism: power is not F.s_dot + N.nu")

    Cp_port = Port(
        "Cp", Cp, "DCM from port axes to main axes at t (the port's attitude)", r"\mathbf{C}_p"
    )
    return ClosedForm(
        name="mechanism_wrench",
        module=__name__,
        summary="Spring-damper wrench of the docking mechanism between two free vehicles",
        inputs=[
            *_state_ports(R, V, Q, Om, r, v, q, om),
            Port(
                "rho",
                rho,
                "m's port point from its mass centre, rendezvous axes [m]",
                r"\boldsymbol{\rho}",
            ),
            Cp_port,
            Port(
                "stiffness",
                k,
                "k_t (3, N/m) then k_r (3, N m/rad), port axes",
                r"\mathbf{k}",
            ),
            Port(
                "damping",
                c,
                "c_t (3, N s/m) then c_r (3, N m s/rad), port axes",
                r"\mathbf{c}",
            ),
            Port(
                "s_ref",
                s_ref,
                "reference port position s_ref, main axes [m]",
                r"\boldsymbol{\sigma}",
            ),
            Port(
                "sdot_ref", sd_ref, "reference port rate, as seen in main axes [m/s]", r"\mathbf{w}"
            ),
            Port(
                "theta",
                theta,
                "rotation vector of C_ref C^T, main axes [rad]",
                r"\boldsymbol{\theta}",
            ),
            Port(
                "nu_ref",
                nu_ref,
                "reference relative angular velocity, main axes [rad/s]",
                r"\boldsymbol{\mu}",
            ),
        ],
        outputs=[
            Port("s", ss, "m's port point from M's mass centre, main axes [m]", r"\mathbf{s}"),
            Port("sdot", sds, "rate of s as seen in main axes [m/s]", r"\dot{\mathbf{s}}"),
            Port("C", Crs, "DCM from rendezvous axes to main axes at t", r"\mathbf{C}"),
            Port(
                "nu",
                nus,
                "relative angular velocity C omega - Omega, main axes [rad/s]",
                r"\boldsymbol{\nu}",
            ),
            Port("qrel", qrel, "m's mass centre from M's, main axes [m]", r"\mathbf{q}_r"),
            Port("qdot_rel", qdot, "rate of qrel as seen in main axes [m/s]", r"\dot{\mathbf{q}}'"),
            Port("force", Fs, "mechanism force on m, main axes [N]", r"\mathbf{F}"),
            Port("moment", Ns, "mechanism couple on m, main axes [N m]", r"\mathbf{N}"),
            Port("force_M", force_M, "mechanism force on M, inertial axes [N]", r"\mathbf{F}_M"),
            Port(
                "moment_M",
                moment_M,
                "mechanism moment on M about its mass centre, inertial axes [N m]",
                r"\boldsymbol{\tau}_M",
            ),
            Port("force_m", force_m, "mechanism force on m, inertial axes [N]", r"\mathbf{F}_m"),
            Port(
                "moment_m",
                moment_m,
                "mechanism moment on m about its mass centre, inertial axes [N m]",
                r"\boldsymbol{\tau}_m",
            ),
            Port("mechanism_force", -Fs, "mechanism force on M, main axes [N]", r"\mathbf{F}_c"),
            Port(
                "mechanism_torque",
                cross(ss, -Fs) - Ns,
                "mechanism torque on M about its mass centre, main axes [N m]",
                r"\mathbf{T}_c",
            ),
            Port(
                "tracking_position",
                -sp.Matrix(ys[0:3]),
                "port position error C_p^T (s - s_ref), port axes [m]",
                r"\mathbf{e}_s",
            ),
            Port(
                "tracking_angle",
                -sp.Matrix(ys[3:6]),
                "rotation vector of C C_ref^T, port axes [rad]",
                r"\mathbf{e}_\theta",
            ),
        ],
        blocks=blocks,
        equations=[
            Equation("W.1", Fs, F, "force on m at its port point, main axes"),
            Equation("W.2", Ns, N, "couple on m, main axes"),
        ],
    )
