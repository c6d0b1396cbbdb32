"""Continuous maneuver, Eqs. (11)-(22): the derived equations against the paper
and against an independent Newton-Euler formulation.

- Symbolic: the general 3-D derivation specialised to Example 1 (Eqs. 40,
  45, 46) and Example 2 (Eq. 53), compared with the formulas the paper prints
  (typed in here, with docs/notation.md's reading notes).
- Numeric, seeded random 3-D cases, evaluating the generated functions:
  two free rigid bodies held by an unknown mechanism wrench that enforces the
  prescribed relative motion (Newton-Euler for each, solved as one linear
  system); h^c constant in inertial axes without forces (and changing at the
  rate of the torque about the CMC with them), by CasADi AD along the flow;
  the first integral returning the Ω that produced h^c.
"""

import random

import casadi as ca
import mpmath
import numpy as np
import pytest
import sympy as sp

from derive.examples import (
    EX1,
    EX2,
    MOTION,
    example_1_maneuver,
    example_2_maneuver,
)
from docking.engine.batch import evaluate
from docking.engine.loader import load
from tests.conftest import SHARED_DERIVATION_GROUP

# On the worker of the session's derivation (tests/conftest.py): the paper's
# examples (derive.examples, functools-cached) are derived there for the
# LaTeX document already, so these tests read them instead of deriving again.
pytestmark = pytest.mark.xdist_group(SHARED_DERIVATION_GROUP)


def _result(results, name):
    return next(r for r in results if r.name == name).derived


def _zero(expr) -> bool:
    return sp.simplify(expr) == 0


# --------------------------------------------------------------------------
# Example 1 (Eqs. 38-46)


def test_example_1_first_integral_eq40():
    e, t = EX1, MOTION.t
    res = example_1_maneuver()
    Ic = 2 * e.I + e.M / 2 * (2 * e.b - e.nu * t) ** 2
    H0c = e.I * e.lambda_0  # Eq. (40), right-hand side
    Omega = _result(res, "Omega")
    assert _zero(Omega * Ic - H0c)
    # The same from the system angular momentum h^c written by maneuver_rates.
    hc = _result(res, "hc").xreplace({MOTION.thetadot: Omega})
    assert _zero(hc - H0c)
    assert _zero(_result(res, "Ic") - Ic)


def test_example_1_control_forces_eq45_eq46():
    e, mo = EX1, MOTION
    res = example_1_maneuver()
    t, theta, thetadot = mo.t, mo.theta, mo.thetadot
    # Eq. (45): the two forces of Eq. (44) give -2L(k_theta theta + k_Omega Omega).
    assert _zero(_result(res, "torque_c") + 2 * mo.L * (mo.k_theta * theta + mo.k_Omega * thetadot))
    Ic = 2 * e.I + e.M / 2 * (2 * e.b - e.nu * t) ** 2
    K_theta, K_Omega = 2 * mo.L * mo.k_theta, 2 * mo.L * mo.k_Omega
    thetaddot = _result(res, "thetaddot")
    # Eq. (46): I^c theta'' + [K_Omega - M nu (2b - nu t)] theta' + K_theta theta = 0.
    assert _zero(
        Ic * thetaddot + (K_Omega - e.M * e.nu * (2 * e.b - e.nu * t)) * thetadot + K_theta * theta
    )


# --------------------------------------------------------------------------
# Example 2 (Eqs. 52-53)


def test_example_2_first_integral_eq53():
    e, delta = EX2, MOTION.delta
    res = example_2_maneuver()
    mu_r = e.m / (1 + e.m / e.M)  # m (1 + eps)^-1
    Ic = e.I + e.i + mu_r * (e.a**2 + e.b**2 + 2 * e.a * e.b * sp.cos(delta))
    i_t = e.i + mu_r * e.b * (e.a * sp.cos(delta) + e.b)
    H0c = -mu_r * (e.a * e.u_0 + e.b * e.U_0) * sp.sin(e.delta_0)  # as under Eq. (51b)
    assert _zero(_result(res, "Ic") - Ic)
    assert _zero(_result(res, "i_t") - i_t)
    assert _zero(Ic * _result(res, "Omega") - (i_t * e.mu_0 + H0c))


def test_example_2_eq53_at_contact_is_eq51b():
    """(53) at t = 0 is (51b) (the paper's remark under Eq. 53)."""
    from derive.examples import example_2_contact

    Omega0 = _result(example_2_contact(), "Omega0")
    Omega_t = _result(example_2_maneuver(), "Omega")
    assert _zero(Omega_t.xreplace({MOTION.delta: EX2.delta_0}) - Omega0)


# --------------------------------------------------------------------------
# Random 3-D cases against an independent formulation


def _skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def _dcm(quat):
    w, x, y, z = quat / np.linalg.norm(quat)
    return np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )


def _inertia(rng):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    moments = rng.uniform(1.0, 2.0, 3)
    return Q @ np.diag(moments) @ Q.T * rng.uniform(10, 1000)


def _random_case(rng, forces=True):
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    c = rng.normal(size=4)
    return {
        "M": rng.uniform(100, 5000),
        "I": _inertia(rng),
        "m": rng.uniform(50, 3000),
        "i": _inertia(rng),
        "quat": quat,
        "Omega": rng.normal(size=3) * 0.1,
        "q": rng.normal(size=3) * 3,
        "qdot_rel": rng.normal(size=3) * 0.2,
        "qddot_rel": rng.normal(size=3) * 0.05,
        "C": _dcm(c),
        "nu": rng.normal(size=3) * 0.05,
        "nudot": rng.normal(size=3) * 0.01,
        "F": rng.normal(size=3) * 20 * forces,
        "N": rng.normal(size=3) * 30 * forces,
        "g": rng.normal(size=3) * 0.5,
        "f_m": rng.normal(size=3) * 15 * forces,
        "n_m": rng.normal(size=3) * 25 * forces,
    }


def _newton_euler(c):
    """Two free rigid bodies and an unknown mechanism wrench (f on M, n_M about
    M's mass centre; -f and -n_M + q x f about m's) that makes m follow the
    prescribed q(t), C(t).  Unknowns V̇, v̇, Ω̇, f, n_M (main axes at t,
    inertial accelerations); the relative kinematics are the textbook ones.
    Control forces: F, N on M, f_m, n_m on m (about its mass centre)."""
    M, m, I, q, Om = c["M"], c["m"], c["I"], c["q"], c["Omega"]
    iM = c["C"] @ c["i"] @ c["C"].T
    nu, om = c["nu"], c["Omega"] + c["nu"]
    g_t = _dcm(c["quat"]).T @ c["g"]
    Z, E = np.zeros((3, 3)), np.eye(3)
    # rows: Newton M, Newton m, Euler M, Euler m, relative translation
    # columns: Vdot, vdot, Omdot, f, n
    A = np.block(
        [
            [M * E, Z, Z, -E, Z],
            [Z, m * E, Z, E, Z],
            [Z, Z, I, Z, -E],
            [Z, Z, iM, -_skew(q), E],
            [-E, E, _skew(q), Z, Z],  # v̇ - V̇ - Ω̇ x q = rest of q̈
        ]
    )
    # m's inertial angular acceleration: Ω̇ + ν̇ + Ω x ν (ν̇ as seen in M).
    alpha_rest = c["nudot"] + np.cross(Om, nu)
    qddot_rest = np.cross(Om, np.cross(Om, q)) + 2 * np.cross(Om, c["qdot_rel"]) + c["qddot_rel"]
    b = np.concatenate(
        [
            c["F"] + M * g_t,
            m * g_t + c["f_m"],
            c["N"] - np.cross(Om, I @ Om),
            c["n_m"] - np.cross(om, iM @ om) - iM @ alpha_rest,
            qddot_rest,
        ]
    )
    x = np.linalg.solve(A, b)
    Vdot, vdot, Omdot, f, n = np.split(x, 5)
    VC_dot = _dcm(c["quat"]) @ (M * Vdot + m * vdot) / (M + m)
    return {"Omega_dot": Omdot, "mechanism_force": f, "mechanism_torque": n, "VC_dot": VC_dot}


def _evaluate(name, case):
    gen = load(name)
    return evaluate(gen, {k: case[k] for k, _, _ in gen.inputs}, None)


@pytest.mark.parametrize("seed", range(5))
def test_rates_match_two_free_bodies_with_a_constraint_wrench(seed):
    case = _random_case(np.random.default_rng(seed))
    out = _evaluate("maneuver_rates", case)
    ref = _newton_euler(case)
    for key, want in ref.items():
        scale = max(np.abs(want).max(), 1e-12)
        np.testing.assert_allclose(out[key], want, rtol=0, atol=1e-10 * scale, err_msg=key)
    # Attitude kinematics: d/dt R(quat) = R [Ω]x, through the quaternion rate.
    quat, qd = case["quat"], out["quat_dot"]
    h = 1e-6
    dR = (_dcm(quat + h * qd) - _dcm(quat - h * qd)) / (2 * h)
    np.testing.assert_allclose(dR, _dcm(quat) @ _skew(case["Omega"]), atol=1e-8)


def _flow_derivative(case):
    """d/dt of R(quat) h^c along the prescribed motion and the emitted rates,
    by CasADi AD of the generated h^c output."""
    f = load("maneuver_rates").function
    sym = {k: ca.SX.sym(k, np.size(v)) for k, v in case.items()}
    hc = f.call(sym)["hc"]
    w, x, y, z = (sym["quat"][k] for k in range(4))
    R = ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )
    Hc = R @ hc
    out = _evaluate("maneuver_rates", case)
    Cdot = _skew(case["nu"]) @ case["C"]
    rates = {
        "quat": out["quat_dot"],
        "Omega": out["Omega_dot"],
        "q": case["qdot_rel"],
        "qdot_rel": case["qddot_rel"],
        "C": Cdot.reshape(-1),  # row-major, as the port
        "nu": case["nudot"],
    }
    total = 0
    for k, rate in rates.items():
        jac = ca.Function("j", list(sym.values()), [ca.jacobian(Hc, sym[k])])
        vals = [np.reshape(v, (-1, 1)) for v in case.values()]
        total = total + np.asarray(jac(*vals)) @ np.reshape(rate, (-1, 1))
    return np.asarray(total).ravel(), out


@pytest.mark.parametrize("seed", range(3))
def test_hc_constant_in_inertial_axes_without_forces(seed):
    case = _random_case(np.random.default_rng(100 + seed), forces=False)
    dHc, out = _flow_derivative(case)
    scale = np.abs(out["hc"]).max()
    assert np.abs(dHc).max() < 1e-12 * scale


@pytest.mark.parametrize("seed", range(3))
def test_hc_changes_at_the_torque_about_the_cmc(seed):
    """Eq. (16): d/dt H^c = R(quat) (N + R x F + n_m + r x f_m), R = -m/(M+m) q,
    r = M/(M+m) q (gravity: none; forces on both bodies)."""
    case = _random_case(np.random.default_rng(200 + seed))
    dHc, _ = _flow_derivative(case)
    R_cmc = -case["m"] / (case["M"] + case["m"]) * case["q"]
    r_cmc = case["M"] / (case["M"] + case["m"]) * case["q"]
    moment = case["N"] + np.cross(R_cmc, case["F"]) + case["n_m"] + np.cross(r_cmc, case["f_m"])
    want = _dcm(case["quat"]) @ moment
    np.testing.assert_allclose(dHc, want, rtol=0, atol=1e-10 * np.abs(want).max())


@pytest.mark.parametrize("seed", range(3))
def test_first_integral_returns_the_angular_velocity(seed):
    """Eq. (17): maneuver_angular_velocity inverts h^c for Ω."""
    case = _random_case(np.random.default_rng(300 + seed))
    hc = _evaluate("maneuver_rates", case)["hc"]
    inv = _evaluate("maneuver_angular_velocity", {**case, "Hc": _dcm(case["quat"]) @ hc})
    np.testing.assert_allclose(inv["Omega"], case["Omega"], rtol=0, atol=1e-12)
    # And h^c as the system inertia about the CMC applied to Ω plus the
    # relative-motion part, from the bodies (parallel-axis theorem).
    M, m, q = case["M"], case["m"], case["q"]
    R, r = -m / (M + m) * q, M / (M + m) * q
    iM = case["C"] @ case["i"] @ case["C"].T
    qdot = np.cross(case["Omega"], q) + case["qdot_rel"]
    om = case["Omega"] + case["nu"]
    want = (
        case["I"] @ case["Omega"]
        + iM @ om
        + M * np.cross(R, -m / (M + m) * qdot)
        + m * np.cross(r, M / (M + m) * qdot)
    )
    np.testing.assert_allclose(hc, want, rtol=0, atol=1e-11 * np.abs(want).max())


def test_generated_signatures_are_the_contract():
    """The runtime calls these by name and order (inputs fixed; outputs may grow)."""
    rates = load("maneuver_rates")
    assert [p[0] for p in rates.inputs] == (
        "M I m i quat Omega q qdot_rel qddot_rel C nu nudot F N g f_m n_m".split()
    )
    outputs = "quat_dot Omega_dot VC_dot mechanism_force mechanism_torque hc".split()
    assert [p[0] for p in rates.outputs][:6] == outputs
    first = load("maneuver_angular_velocity")
    assert [p[0] for p in first.inputs] == "M I m i quat q qdot_rel C nu Hc".split()
    assert [p[0] for p in first.outputs][:1] == ["Omega"]


# --------------------------------------------------------------------------
# The attitude change over the maneuver, theta_T (Eqs. 41-43 and 54-56)
#
# The derived theta_T (derive.examples: sympy's integral of the first
# integral's Omega, with H^c held as the symbol MOTION.Hc) and the paper's
# printed arctangent forms are compared as functions of the moving end of the
# range: D for Example 1 (nu T = 2b - D), delta_0 for Example 2 (delta(T) = 0).
# Both vanish where the range is empty and have the same derivative; both are
# continuous on the range (the paper's arctangent arguments have no pole for
# D > 0 and |delta_0| < pi), so they are the same function there.  mpmath
# quadrature of Omega(t) checks the printed formulas at random parameter values.


def _zero_trig(d) -> bool:
    """``d`` (rational in symbols, radicals, sin and cos) is zero: its
    numerator, reduced with sin^2 + cos^2 = 1, expands to 0."""
    args = sorted({f.args[0] for f in d.atoms(sp.sin, sp.cos)}, key=sp.default_sort_key)
    sub, pairs = {}, []
    for n, x in enumerate(args):
        S, C = sp.Dummy(f"s{n}"), sp.Dummy(f"c{n}")
        sub[sp.sin(x)], sub[sp.cos(x)] = S, C
        pairs.append((S, C))
    num = sp.expand(sp.numer(sp.together(d.xreplace(sub))))
    for S, C in pairs:
        num = sp.rem(num, S**2 + C**2 - 1, S)
    return sp.expand(num) == 0


_W = sp.Dummy("w", real=True)


def _in_half_angles(expr, x):
    """Trigonometric functions of x through sin and cos of half angles, x = 2w."""
    if not any(f.has(x) for f in expr.atoms(sp.sin, sp.cos, sp.tan)):
        return expr
    out = expr.xreplace({x: 2 * _W}).replace(sp.tan, lambda a: sp.sin(a) / sp.cos(a))
    return sp.expand_trig(out)


def _derivative_in(expr, x):
    return _in_half_angles(sp.diff(expr, x), x)


def _same_function(a, b, x, x0) -> bool:
    """Equal at x0 and equal derivatives in x (continuity is the caller's)."""
    at = {x: x0}
    return _zero_trig(a.xreplace(at) - b.xreplace(at)) and _zero_trig(
        _derivative_in(a, x) - _derivative_in(b, x)
    )


def _mp(x) -> mpmath.mpf:
    return mpmath.mpf(str(sp.N(x, 30)))


def _quadrature(Omega, t, T, values) -> mpmath.mpf:
    """int_0^T Omega dt by mpmath (tanh-sinh), at the current working precision."""
    f = sp.lambdify(t, Omega.xreplace(values), "mpmath")
    return mpmath.quad(f, [0, _mp(T.xreplace(values))])


def _rand(rng, lo, hi):
    return sp.Rational(rng.uniform(lo, hi)).limit_denominator(10**6)


def test_example_1_attitude_change_eq43():
    e, mo = EX1, MOTION
    res = example_1_maneuver()
    (theta,) = [r for r in res if r.name == "theta_T"]
    quad, Hc = theta.integral, MOTION.Hc
    rg = sp.sqrt(e.I / e.M)  # the radius of gyration under Eq. (43)
    eq43 = Hc / (e.M * rg * e.nu) * sp.atan(rg * (2 * e.b - e.D) / (2 * rg**2 + e.b * e.D))
    assert quad.variable == e.D and quad.start == 2 * e.b  # T = 0 at D = 2b, Eq. (42)
    assert _same_function(quad.general, eq43, e.D, 2 * e.b)
    # The printed form differentiates to the integrand as the paper prints it,
    # Eq. (40) at t = T, times dT/dD = -1/nu.
    Ic_T = 2 * e.I + e.M / 2 * e.D**2
    assert _zero_trig(_derivative_in(eq43, e.D) + Hc / Ic_T / e.nu)
    H0c = e.I * e.lambda_0  # Eq. (40)
    assert quad.held == ((Hc, "H0c", H0c),)
    assert theta.derived == quad.general.xreplace({Hc: H0c})
    assert _zero(_result(res, "r_g") - rg)
    assert _zero(_result(res, "H0c") - H0c)

    rng = random.Random(43)
    T = (2 * e.b - e.D) / e.nu
    with mpmath.workdps(30):
        for _ in range(3):
            b = _rand(rng, 0.5, 3.0)
            values = {
                e.M: _rand(rng, 100, 5000),
                e.I: _rand(rng, 50, 5000),
                e.b: b,
                e.D: b * _rand(rng, 0.1, 1.9),  # 0 < D < 2b
                e.nu: _rand(rng, 0.01, 0.5),
                e.lambda_0: _rand(rng, 0.001, 0.1),
            }
            want = _quadrature(_result(res, "Omega"), mo.t, T, values)
            printed = _mp(eq43.xreplace({Hc: H0c}).xreplace(values))
            derived = _mp(theta.derived.xreplace(values))
            assert abs(printed / want - 1) < 1e-12
            assert abs(derived / want - 1) < 1e-12


def test_example_2_attitude_change_eq56():
    e, mo = EX2, MOTION
    res = example_2_maneuver()
    (theta,) = [r for r in res if r.name == "theta_T"]
    quad, Hc, d0 = theta.integral, MOTION.Hc, e.delta_0
    mu_r = e.m / (1 + e.m / e.M)  # m (1 + eps)^-1
    # Under Eq. (56): I_1, I_2 and I_T^c = I^c(t) at t = T (delta = 0).
    I1 = sp.sqrt(
        (e.I + e.i) ** 2
        + 2 * (e.I + e.i) * mu_r * (e.a**2 + e.b**2)
        + mu_r**2 * (e.a**2 - e.b**2) ** 2
    )
    I2 = e.i - e.I + mu_r * (e.b**2 - e.a**2)
    ITc = e.I + e.i + mu_r * (e.a + e.b) ** 2
    eq56 = d0 / 2 + (1 / I1) * (2 * Hc / e.mu_0 + I2) * sp.atan(I1 / ITc * sp.tan(d0 / 2))
    assert quad.variable == d0 and quad.start == 0  # the range is empty at delta_0 = 0
    assert _same_function(quad.general, eq56, d0, 0)
    # The printed form differentiates to Eq. (53) as printed, over mu_0 (dt = -d delta/mu_0).
    Ic = e.I + e.i + mu_r * (e.a**2 + e.b**2 + 2 * e.a * e.b * sp.cos(d0))
    i_t = e.i + mu_r * e.b * (e.a * sp.cos(d0) + e.b)
    rate = (i_t * e.mu_0 + Hc) / (Ic * e.mu_0)
    assert _zero_trig(_derivative_in(eq56, d0) - _in_half_angles(rate, d0))
    H0c = -mu_r * (e.a * e.u_0 + e.b * e.U_0) * sp.sin(d0)  # under Eq. (51b)
    ((sym, name, value),) = quad.held
    assert sym == Hc and name == "H0c" and _zero(value - H0c)
    assert theta.derived == quad.general.xreplace({Hc: value})
    assert _zero(_result(res, "I_1") ** 2 - I1**2)
    assert _zero(_result(res, "I_2") - I2)

    rng = random.Random(56)
    T = d0 / e.mu_0  # Eq. (54)
    Omega_t = _result(res, "Omega").xreplace({mo.delta: d0 - e.mu_0 * mo.t})  # Eq. (52b)
    with mpmath.workdps(30):
        for _ in range(3):
            values = {
                e.M: _rand(rng, 100, 5000),
                e.I: _rand(rng, 50, 5000),
                e.m: _rand(rng, 50, 3000),
                e.i: _rand(rng, 20, 3000),
                e.a: _rand(rng, 0.5, 5.0),
                e.b: _rand(rng, 0.5, 5.0),
                d0: _rand(rng, 0.05, 3.0),  # 0 < delta_0 < pi: 0 < arctan < pi/2
                e.U_0: _rand(rng, 0.01, 0.5),
                e.u_0: _rand(rng, 0.01, 0.5),
                e.mu_0: _rand(rng, 0.005, 0.2),
            }
            want = _quadrature(Omega_t, mo.t, T, values)
            printed = _mp(eq56.xreplace({Hc: H0c}).xreplace(values))
            derived = _mp(theta.derived.xreplace(values))
            assert abs(printed / want - 1) < 1e-12
            assert abs(derived / want - 1) < 1e-12
