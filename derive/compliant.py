"""Compliant contact (issue 22): geometry of the capture guides and the free
flight of both vehicles under contact wrenches.

Everything here is assembled from the guide and body descriptions:

- ``compliant_gap_plane``, ``compliant_gap_cone``: for a spherical probe
  (centre c, radius r, fixed in m) and a guide fixed in M (a plane through a
  point with outward normal, or the inside of a funnel: apex, axis, half
  angle alpha, slant length L), the gap g (signed distance of the centre to
  the surface, minus r), its rate, the unit normal n (towards the centre's
  free side) and the contact point c - r n.  The rate is derived as the chain
  rule of the gap along the centre's velocity relative to M's frame, and the
  normal as the gradient of the signed distance, each checked.
- ``compliant_contact_force``: the Kelvin-Voigt law with regularised Coulomb
  friction on m, F_n n - mu F_n v_t / s, with F_n = k delta + c delta_dot,
  delta = -g, and v_t the tangential part of the relative velocity of the
  contact points.  The clipping (F_n >= 0 while g < 0) and the slip scale
  s = max(|v_t|, v_s) are modes of the runtime's integration, which holds
  each mode for a whole step and locates where it changes.
- ``compliant_probe_state``, ``compliant_slip_velocity``: the probe centre in
  M's main axes and its velocity relative to M, and the relative velocity of
  the two material points at a contact point, from both bodies' states.
- ``compliant_body_rates``: the state derivative of one free rigid body under
  a force and a moment about its mass centre (Newton, Euler's equations in its
  own axes, q̇ = ½ q ⊗ [0, ω]); solved by LDL^T of its inertia.
"""

from __future__ import annotations

import sympy as sp

from derive.bodies import cross, scalar, translation
from derive.closed_form import Block, ClosedForm, Equation, Port, ldl_solve
from derive.kinematics import quat_dcm, quat_rate, time_derivative
from derive.registry import register

#: The emitted functions, in the order the LaTeX section shows them.
COMPLIANT_FUNCTIONS = (
    "compliant_gap_plane",
    "compliant_gap_cone",
    "compliant_contact_force",
    "compliant_probe_state",
    "compliant_slip_velocity",
    "compliant_body_rates",
)


def _vec(name: str) -> sp.Matrix:
    return translation(name)


def _probe_inputs(c: sp.Matrix, w: sp.Matrix, r: sp.Symbol) -> list[Port]:
    return [
        Port("center", c, "probe centre from M's mass centre, main axes [m]", r"\mathbf{c}"),
        Port(
            "center_velocity",
            w,
            "velocity of the probe centre relative to M's frame, main axes [m/s]",
            r"\mathbf{w}",
        ),
        Port("radius", sp.Matrix([r]), "probe radius [m]", "r"),
    ]


def _gap_outputs(g, g_dot, n, x) -> list[Port]:
    return [
        Port("gap", sp.Matrix([g]), "gap g: signed distance of the centre minus r [m]", "g"),
        Port("gap_rate", sp.Matrix([g_dot]), "rate of the gap [m/s]", r"\dot{g}"),
        Port("normal", n, "unit surface normal towards the probe centre, main axes", r"\mathbf{n}"),
        Port("contact_point", x, "contact point c - r n, main axes [m]", r"\mathbf{x}"),
    ]


def _vanishes(expr, what: str) -> None:
    """``expr`` (in c, w, the guide's symbols) is identically 0, checked at
    seeded rational points to 40 digits: the expressions are analytic in their
    symbols, so a non-zero one does not vanish at random points (sympy's
    simplification of the cone's takes minutes)."""
    expr = sp.Matrix([expr]) if not isinstance(expr, sp.MatrixBase) else expr
    import random

    rng = random.Random(22)
    syms = sorted(set().union(*(e.free_symbols for e in expr)), key=str)
    for _ in range(3):
        point = {s: sp.Rational(rng.randint(1, 97), rng.randint(98, 199)) for s in syms}
        for e in expr:
            if abs(sp.N(e.xreplace(point), 40)) > 1e-30:
                raise AssertionError(what)


def _check_rate(g, g_dot, c: sp.Matrix, w: sp.Matrix, what: str, full: dict) -> None:
    """The printed rate is the chain rule of the gap along w (c moves with w)."""
    rates = dict(zip(list(c), list(w), strict=True))
    for sub in full.items():  # in order: a later one may appear in an earlier's value
        g, g_dot = g.xreplace(dict([sub])), g_dot.xreplace(dict([sub]))
    _vanishes(time_derivative(g, rates) - g_dot, f"{what}: gap rate is not d g / d t")


def _check_normal(dist, n, c: sp.Matrix, what: str, full: dict) -> None:
    """The normal is the gradient of the signed distance (unit, towards the free side)."""
    for sub in full.items():
        dist, n = dist.xreplace(dict([sub])), n.xreplace(dict([sub]))
    grad = sp.Matrix([sp.diff(dist, s) for s in c])
    _vanishes(grad - n, f"{what}: normal is not the gradient of the distance")
    _vanishes(sp.Matrix([n.dot(n) - 1]), f"{what}: normal is not a unit vector")


@register("compliant_gap_plane")
def compliant_gap_plane() -> ClosedForm:
    """Sphere-plane gap: g = (c - p) . n - r, n = a/|a|."""
    c, w, r = _vec("c"), _vec("w"), scalar("r", positive=True)
    p, a = _vec("p"), _vec("a")
    a_len = sp.Symbol("a_n", positive=True)
    blocks = [Block("a_n", sp.Matrix([a_len]), sp.Matrix([sp.sqrt(a.dot(a))]), "|a|", "|a|")]
    n = a / a_len
    dist = (c - p).dot(n)
    g = dist - r
    g_dot = w.dot(n)
    full = {a_len: sp.sqrt(a.dot(a))}
    _check_rate(g, g_dot, c, w, "compliant_gap_plane", full)
    _check_normal(dist, n, c, "compliant_gap_plane", full)
    return ClosedForm(
        name="compliant_gap_plane",
        module=__name__,
        summary="Gap, gap rate, normal and contact point of a spherical probe on a plane guide",
        inputs=[
            *_probe_inputs(c, w, r),
            Port("point", p, "a point of the plane, main axes [m]", r"\mathbf{p}"),
            Port("axis", a, "outward normal of the plane (any length), main axes", r"\mathbf{a}"),
        ],
        outputs=_gap_outputs(g, g_dot, n, c - r * n),
        blocks=blocks,
    )


@register("compliant_gap_cone")
def compliant_gap_cone() -> ClosedForm:
    """Sphere inside a funnel: with d = c - apex, axial coordinate s = d . e,
    radial vector d - s e of length rho, the signed distance to the cone's
    surface, measured inward in the meridian plane, is s sin(alpha) - rho
    cos(alpha); the contact holds only while 0 <= s <= L cos(alpha)."""
    c, w, r = _vec("c"), _vec("w"), scalar("r", positive=True)
    p, a = _vec("p"), _vec("a")
    alpha, L = scalar("alpha", positive=True), scalar("L", positive=True)
    eps = scalar("epsilon", positive=True)
    a_len = sp.Symbol("a_n", positive=True)
    e = a / a_len
    d = c - p
    s_sym = sp.Symbol("xi", real=True)
    d_sym = sp.Matrix([sp.Symbol(f"d_{j}", real=True) for j in (1, 2, 3)])
    rho_s = sp.Symbol("rho", positive=True)
    n_sym = sp.Matrix([sp.Symbol(f"n_{j}", real=True) for j in (1, 2, 3)])
    radial = d - s_sym * e
    rho = sp.sqrt(d_sym.dot(d_sym) + eps**2)
    n = sp.sin(alpha) * e - sp.cos(alpha) * d_sym / rho_s
    blocks = [
        Block("a_n", sp.Matrix([a_len]), sp.Matrix([sp.sqrt(a.dot(a))]), "|a|", "|a|"),
        Block("xi", sp.Matrix([s_sym]), sp.Matrix([d.dot(e)]), "axial coordinate", r"\xi"),
        Block("d", d_sym, radial, "radial vector of the centre", r"\mathbf{d}"),
        Block("rho", sp.Matrix([rho_s]), sp.Matrix([rho]), "radial distance", r"\rho"),
        Block("n", n_sym, n, "unit normal", r"\mathbf{n}"),
    ]
    s_ax = s_sym
    dist = s_ax * sp.sin(alpha) - rho_s * sp.cos(alpha)
    g = dist - r
    g_dot = w.dot(n_sym)
    # the checks see the blocks as the functions they name (rho without its floor),
    # substituted in turn (a later one appears in an earlier one's value)
    full = {
        **dict(zip(n_sym, n, strict=True)),
        rho_s: sp.sqrt(d_sym.dot(d_sym)),
        **dict(zip(d_sym, radial, strict=True)),
        s_sym: d.dot(e),
        a_len: sp.sqrt(a.dot(a)),
    }
    _check_rate(g, g_dot, c, w, "compliant_gap_cone", full)
    _check_normal(dist, n_sym, c, "compliant_gap_cone", full)
    lo = s_ax
    hi = L * sp.cos(alpha) - s_ax
    return ClosedForm(
        name="compliant_gap_cone",
        module=__name__,
        summary="Gap, gap rate, normal and contact point of a spherical probe inside a cone guide",
        inputs=[
            *_probe_inputs(c, w, r),
            Port("apex", p, "apex of the cone, main axes [m]", r"\mathbf{p}"),
            Port(
                "axis",
                a,
                "axis of the cone, opening along it (any length), main axes",
                r"\mathbf{a}",
            ),
            Port("half_angle", sp.Matrix([alpha]), "half angle of the cone [rad]", r"\alpha"),
            Port("length", sp.Matrix([L]), "slant length of the cone from the apex [m]", "L"),
            Port(
                "epsilon",
                sp.Matrix([eps]),
                "floor of the radial distance, keeps the normal finite on the axis [m]",
                r"\epsilon",
            ),
        ],
        outputs=[
            *_gap_outputs(g, g_dot, n_sym, c - r * n_sym),
            Port(
                "axial_from_apex",
                sp.Matrix([lo]),
                "axial coordinate of the centre from the apex [m]",
                r"\xi",
            ),
            Port(
                "axial_to_mouth",
                sp.Matrix([hi]),
                "axial distance of the centre to the mouth plane, L cos(alpha) - s [m]",
                "s_L",
            ),
        ],
        blocks=blocks,
    )


@register("compliant_contact_force")
def compliant_contact_force() -> ClosedForm:
    """Kelvin-Voigt normal force and regularised Coulomb friction on m."""
    g, g_dot = scalar("g"), scalar("g_dot")
    n, u = _vec("n"), _vec("u")
    k, c_d = scalar("k", positive=True), scalar("c")
    mu, s = scalar("mu"), scalar("s", positive=True)
    delta, delta_dot = -g, -g_dot
    Fn = k * delta + c_d * delta_dot
    un_s = sp.Symbol("u_n", real=True)
    ut_s = sp.Matrix([sp.Symbol(f"t_{j}", real=True) for j in (1, 2, 3)])
    Fn_s = sp.Symbol("F_n", real=True)
    u_t = u - un_s * n
    blocks = [
        Block("u_n", sp.Matrix([un_s]), sp.Matrix([u.dot(n)]), "normal relative velocity", "u_n"),
        Block("t", ut_s, u_t, "tangential relative velocity", r"\mathbf{u}_t"),
        Block("F_n", sp.Matrix([Fn_s]), sp.Matrix([Fn]), "normal force", "F_n"),
    ]
    force = Fn_s * n - mu * Fn_s * ut_s / s
    return ClosedForm(
        name="compliant_contact_force",
        module=__name__,
        summary="Kelvin-Voigt normal force with regularised Coulomb friction on m at a contact",
        inputs=[
            Port("gap", sp.Matrix([g]), "gap g [m]", "g"),
            Port("gap_rate", sp.Matrix([g_dot]), "rate of the gap [m/s]", r"\dot{g}"),
            Port("normal", n, "unit normal towards m's side, main axes", r"\mathbf{n}"),
            Port(
                "relative_velocity",
                u,
                "velocity of m's material point relative to M's at the contact, main axes [m/s]",
                r"\mathbf{u}",
            ),
            Port("stiffness", sp.Matrix([k]), "contact stiffness k [N/m]", "k"),
            Port("damping", sp.Matrix([c_d]), "contact damping c [N s/m]", "c"),
            Port("friction", sp.Matrix([mu]), "Coulomb friction coefficient", r"\mu"),
            Port(
                "slip_scale",
                sp.Matrix([s]),
                "max(|u_t|, v_s), the regularised slip speed [m/s]",
                "s",
            ),
        ],
        outputs=[
            Port(
                "normal_force",
                sp.Matrix([Fn_s]),
                "normal force k delta + c delta_dot, unclipped [N]",
                "F_n",
            ),
            Port(
                "tangential_velocity",
                ut_s,
                "tangential relative velocity u_t, main axes [m/s]",
                r"\mathbf{u}_t",
            ),
            Port("force", force, "contact force on m, main axes [N]", r"\mathbf{F}"),
        ],
        blocks=blocks,
    )


def _body_states():
    R, V = _vec("R"), _vec("V")
    qM = sp.Matrix([scalar(f"Q_{j}") for j in (1, 2, 3, 4)])
    Om = _vec("Omega")
    r, v = _vec("r"), _vec("v")
    qm = sp.Matrix([scalar(f"q_{j}") for j in (1, 2, 3, 4)])
    om = _vec("omega")
    ports = [
        Port("R", R, "position of M's mass centre, inertial axes [m]", r"\mathbf{R}"),
        Port("V", V, "velocity of M's mass centre, inertial axes [m/s]", r"\mathbf{V}"),
        Port(
            "Q", qM, "attitude quaternion of M, main axes -> inertial (scalar first)", r"\mathbf{Q}"
        ),
        Port("Omega", Om, "angular velocity of M, main axes [rad/s]", r"\boldsymbol{\Omega}"),
        Port("r", r, "position of m's mass centre, inertial axes [m]", r"\mathbf{r}"),
        Port("v", v, "velocity of m's mass centre, inertial axes [m/s]", r"\mathbf{v}"),
        Port(
            "q",
            qm,
            "attitude quaternion of m, rendezvous axes -> inertial (scalar first)",
            r"\mathbf{q}",
        ),
        Port("omega", om, "angular velocity of m, rendezvous axes [rad/s]", r"\boldsymbol{\omega}"),
    ]
    return R, V, qM, Om, r, v, qm, om, ports


@register("compliant_probe_state")
def compliant_probe_state() -> ClosedForm:
    """Probe centre in main axes, c = C_M^T (r + C_m rho - R), and its velocity
    relative to M's frame, the main-axes components of its inertial velocity
    less that of M's point there (transport theorem)."""
    R, V, qM, Om, r, v, qm, om, ports = _body_states()
    rho = _vec("rho")
    CM, Cm = quat_dcm(qM), quat_dcm(qm)
    CMs = sp.Matrix(3, 3, lambda j, k: sp.Symbol(f"CM_{j + 1}{k + 1}", real=True))
    Cms = sp.Matrix(3, 3, lambda j, k: sp.Symbol(f"Cm_{j + 1}{k + 1}", real=True))
    arm_s = sp.Matrix([sp.Symbol(f"b_{j}", real=True) for j in (1, 2, 3)])
    blocks = [
        Block("CM", CMs, CM, "DCM of M, main axes -> inertial", r"\mathbf{C}_M"),
        Block("Cm", Cms, Cm, "DCM of m, rendezvous axes -> inertial", r"\mathbf{C}_m"),
        Block("b", arm_s, Cms * rho, "probe centre from m's mass centre, inertial", r"\mathbf{b}"),
    ]
    x_I = r + arm_s - R
    center = CMs.T * x_I
    vel_I = v + cross(Cms * om, arm_s)
    w = CMs.T * (vel_I - V) - cross(Om, center)
    return ClosedForm(
        name="compliant_probe_state",
        module=__name__,
        summary="Probe centre in M's main axes and its velocity relative to M's frame",
        inputs=[
            *ports,
            Port(
                "rho",
                rho,
                "probe centre from m's mass centre, rendezvous axes [m]",
                r"\boldsymbol{\rho}",
            ),
        ],
        outputs=[
            Port(
                "center", center, "probe centre from M's mass centre, main axes [m]", r"\mathbf{c}"
            ),
            Port(
                "center_velocity",
                w,
                "velocity of the probe centre relative to M's frame, main axes [m/s]",
                r"\mathbf{w}",
            ),
            Port("CM", CMs, "DCM of M, from main axes to inertial axes", r"\mathbf{C}_M"),
            Port("Cm", Cms, "DCM of m, from rendezvous axes to inertial axes", r"\mathbf{C}_m"),
        ],
        blocks=blocks,
    )


@register("compliant_slip_velocity")
def compliant_slip_velocity() -> ClosedForm:
    """Velocity of m's material point at x relative to M's, main axes."""
    R, V, qM, Om, r, v, qm, om, ports = _body_states()
    x = _vec("x")
    CM, Cm = quat_dcm(qM), quat_dcm(qm)
    CMs = sp.Matrix(3, 3, lambda j, k: sp.Symbol(f"CM_{j + 1}{k + 1}", real=True))
    Cms = sp.Matrix(3, 3, lambda j, k: sp.Symbol(f"Cm_{j + 1}{k + 1}", real=True))
    xs = sp.Matrix([sp.Symbol(f"y_{j}", real=True) for j in (1, 2, 3)])
    blocks = [
        Block("CM", CMs, CM, "DCM of M, main axes -> inertial", r"\mathbf{C}_M"),
        Block("Cm", Cms, Cm, "DCM of m, rendezvous axes -> inertial", r"\mathbf{C}_m"),
        Block("y", xs, CMs * x + R, "the contact point, inertial", r"\mathbf{y}"),
    ]
    vel_m = v + cross(Cms * om, xs - r)
    vel_M = V + cross(CMs * Om, xs - R)
    u = CMs.T * (vel_m - vel_M)
    return ClosedForm(
        name="compliant_slip_velocity",
        module=__name__,
        summary="Relative velocity of the two vehicles' material points at a contact point",
        inputs=[
            *ports,
            Port("x", x, "contact point from M's mass centre, main axes [m]", r"\mathbf{x}"),
        ],
        outputs=[
            Port(
                "relative_velocity",
                u,
                "velocity of m's material point relative to M's at x, main axes [m/s]",
                r"\mathbf{u}",
            )
        ],
        blocks=blocks,
    )


@register("compliant_body_rates")
def compliant_body_rates() -> ClosedForm:
    """One free rigid body: a = F/m, I omega_dot = C^T tau - omega x (I omega)
    (Euler), q_dot = 1/2 q x [0, omega], omega in the body's own axes."""
    m = scalar("m", positive=True)
    In = sp.Matrix(3, 3, lambda j, k: scalar(f"i_{min(j, k) + 1}{max(j, k) + 1}"))
    q = sp.Matrix([scalar(f"q_{j}") for j in (1, 2, 3, 4)])
    om = _vec("omega")
    F, tau = _vec("F"), _vec("tau")
    Cs = sp.Matrix(3, 3, lambda j, k: sp.Symbol(f"C_{j + 1}{k + 1}", real=True))
    hs = sp.Matrix([sp.Symbol(f"h_{j}", real=True) for j in (1, 2, 3)])
    bs = sp.Matrix([sp.Symbol(f"e_{j}", real=True) for j in (1, 2, 3)])
    blocks = [
        Block("C", Cs, quat_dcm(q), "DCM of the body, own axes -> inertial", r"\mathbf{C}"),
        Block("h", hs, In * om, "angular momentum about the mass centre, own axes", r"\mathbf{h}"),
        Block(
            "e", bs, Cs.T * tau - cross(om, hs), "right side of Euler's equations", r"\mathbf{e}"
        ),
    ]
    ldl, om_dot = ldl_solve("J", In, bs, "the body's inertia", refine=False)
    acc = F / m
    qd = quat_rate(q, om)
    return ClosedForm(
        name="compliant_body_rates",
        module=__name__,
        summary="State derivative of a free rigid body under a force and a moment (Newton, Euler)",
        inputs=[
            Port("mass", sp.Matrix([m]), "mass of the body [kg]", "m"),
            Port(
                "inertia",
                In,
                "inertia tensor about the mass centre, own axes [kg m^2]",
                r"\mathbf{i}",
            ),
            Port(
                "quat", q, "attitude quaternion, own axes -> inertial (scalar first)", r"\mathbf{q}"
            ),
            Port("omega", om, "angular velocity, own axes [rad/s]", r"\boldsymbol{\omega}"),
            Port("force", F, "total force on the body, inertial axes [N]", r"\mathbf{F}"),
            Port(
                "moment",
                tau,
                "moment about the mass centre, inertial axes [N m]",
                r"\boldsymbol{\tau}",
            ),
        ],
        outputs=[
            Port(
                "acceleration",
                acc,
                "acceleration of the mass centre, inertial axes [m/s^2]",
                r"\dot{\mathbf{v}}",
            ),
            Port("quat_dot", qd, "rate of the attitude quaternion [1/s]", r"\dot{\mathbf{q}}"),
            Port(
                "omega_dot",
                om_dot,
                "angular acceleration, own axes [rad/s^2]",
                r"\dot{\boldsymbol{\omega}}",
            ),
        ],
        blocks=[*blocks, *ldl],
        equations=[
            Equation("C.1", In * om_dot, Cs.T * tau - cross(om, hs), "Euler's equations, own axes"),
        ],
    )
