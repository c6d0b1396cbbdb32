"""The impact derivation (issue 21), symbolically and through the generated functions.

- the frictionless closed form: P_n = -(1 + e) u^-.n / (n^T K n), energy lost
  1/2 (1 - e^2) (u^-.n)^2 / (n^T K n);
- the collision matrix K from the momentum balances equals the torque-free K0;
- the planar closed forms of every mode satisfy their impulse-space ODE and
  the energetic restitution;
- the emitted CasADi functions against plain numpy on a seeded 3-D case, and a
  sphere against a wall of (nearly) infinite mass.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp

from derive.closed_form import expand_blocks
from derive.contact import contact_torque_free
from derive.impact import (
    contact_impact_frictionless,
    contact_impact_sticking,
    impact_collision,
    planar_modes,
)
from derive.impact_planar import MODES
from derive.registry import derivations
from docking.engine.loader import load


@pytest.fixture(scope="module")
def form(derived_forms):
    """The registered closed form by name: the session's derivation
    (tests/conftest.py), which is these functions' own output."""
    builders = {
        "impact_collision": impact_collision,
        "contact_impact_frictionless": contact_impact_frictionless,
        "contact_impact_sticking": contact_impact_sticking,
        "contact_torque_free": contact_torque_free,
    }
    registered = derivations()
    for name, fn in builders.items():
        assert registered[name] is fn, name  # the session's forms are these functions'
    return derived_forms.__getitem__


def zero(expr) -> bool:
    if isinstance(expr, sp.MatrixBase):
        return all(zero(e) for e in expr)
    return sp.simplify(expr) == 0


def _blocks(cf, *names):
    return [b for b in cf.blocks if b.name in names]


# --------------------------------------------------------------------------
# Symbolic


def test_frictionless_normal_impulse_and_energy_loss(form):
    cf = form("contact_impact_frictionless")
    K = cf.block("K").symbols
    n = cf.block("n").symbols
    u = cf.block("qdot_m").symbols
    e = cf.input("restitution").value[0]
    chain = _blocks(cf, "un", "kn", "Pn")
    Pn = expand_blocks(cf.output("normal_impulse").value[0], chain)
    loss = expand_blocks(cf.output("energy_loss").value[0], chain)
    nKn = (n.T * K * n)[0, 0]
    un = u.dot(n)
    assert zero(Pn - (-(1 + e) * un / nKn))
    assert zero(loss - sp.Rational(1, 2) * (1 - e**2) * un**2 / nKn)
    # no friction in either output
    assert cf.output("friction_impulse").value == sp.zeros(3, 1)
    assert cf.output("energy_loss_friction").value[0] == 0


def test_collision_matrix_is_the_torque_free_K0(form):
    K = form("impact_collision")
    K0 = form("contact_torque_free")
    light = lambda cf: [b for b in cf.blocks if b.name != "iM"]  # noqa: E731
    a = expand_blocks(K.block("K").value, light(K))
    b = expand_blocks(K0.block("K0").value, light(K0))
    assert all(sp.cancel(sp.expand(x)) == 0 for x in a - b)


def test_sticking_conditions(form):
    cf = form("contact_impact_sticking")
    n = cf.block("n")
    e = cf.input("restitution").value[0]
    up = expand_blocks(cf.output("separation_velocity").value, [n, *_blocks(cf, "u_p")])
    nn = n.value
    un1 = cf.block("un1").symbols[0]
    assert zero(up - up.dot(nn) * nn)  # tangential u^+ = 0
    assert zero(up.dot(nn) + e * un1)  # u^+.n = -e u_n1


# --------------------------------------------------------------------------
# Planar modes


@pytest.fixture(scope="module")
def modes():
    return planar_modes()


def test_planar_modes_cover_strong_list(modes):
    assert set(modes.modes) >= {
        "slide",
        "stick-compression",
        "stick-restitution",
        "reverse-compression",
        "reverse-restitution",
    }


# Each mode's symbolic checks are exact reductions (derive.zero.zero_modulo):
# a fraction of a CPU-second, so no mode needs a pytest-xdist work unit of its own.
@pytest.mark.parametrize("mode", MODES)
def test_planar_mode_satisfies_its_impulse_space_ode(modes, mode):
    """Integrated back, segment by segment: du/dP_n = K (n - mu sigma_k t) on
    each segment reproduces u_t^+, u_n^+ and the tangential impulse; the work
    of the normal impulse is (1 - e^2) W_c; the friction loss is the total
    loss less the normal loss; the mode's own conditions hold at a numeric
    point where the mode applies."""
    mo = modes.modes[mode]
    errors = modes.verify(mode)
    assert errors == [], errors
    assert mo.point, "each mode has a point where it applies"


def test_planar_verify_rejects_a_mode_with_a_wrong_result(modes):
    """The checks above can fail: u_n^+ off by e/1000 is reported (and
    nothing else is)."""
    mo = modes.modes["stick-restitution"]
    wrong = dataclasses.replace(mo, u_n=mo.u_n + modes.e / 1000)
    broken = dataclasses.replace(modes, modes={**modes.modes, "stick-restitution": wrong})
    assert broken.verify("stick-restitution") == ["stick-restitution: u_n^+ = u_n^- + (K P)_n"]


# --------------------------------------------------------------------------
# Numeric: the generated functions


def _skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def _case(seed=7):
    rng = np.random.default_rng(seed)

    def spd():
        A = rng.normal(size=(3, 3))
        return A @ A.T + 2 * np.eye(3)

    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    C = q * np.sign(np.linalg.det(q))
    case = dict(
        M=4.0 + rng.random(),
        I=spd(),
        U0=rng.normal(size=3),
        Lambda0=rng.normal(size=3),
        m=1.0 + rng.random(),
        i=spd(),
        C=C,
        u0=rng.normal(size=3),
        lambda0=rng.normal(size=3),
        main_point=rng.normal(size=3),
        rendezvous_point=rng.normal(size=3),
    )
    return case, rng


def _numpy_K(c):
    """K from the contract's formula, and u^-."""
    r_m, r_M = c["C"] @ c["rendezvous_point"], c["main_point"]
    ip = c["C"] @ c["i"] @ c["C"].T
    K = (1 / c["M"] + 1 / c["m"]) * np.eye(3)
    K -= _skew(r_m) @ np.linalg.inv(ip) @ _skew(r_m)
    K -= _skew(r_M) @ np.linalg.inv(c["I"]) @ _skew(r_M)
    u = (c["u0"] + np.cross(c["lambda0"], r_m)) - (c["U0"] + np.cross(c["Lambda0"], r_M))
    return K, u, ip


def _args(c):
    return {k: np.asarray(v, float).ravel() if np.ndim(v) else v for k, v in c.items()}


def _call(name, **kw):
    out = load(name).function(**kw)
    return {k: np.array(v).ravel() for k, v in out.items()}


def _energy(c, ip, V, W, v, w):
    return 0.5 * (c["M"] * V @ V + W @ c["I"] @ W + c["m"] * v @ v + w @ ip @ w)


def test_generated_functions_against_numpy():
    c, rng = _case()
    K, um, ip = _numpy_K(c)
    a = _args(c)
    out = _call("impact_collision", **a)
    np.testing.assert_allclose(out["K"].reshape(3, 3), K, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["u_minus"], um, rtol=0, atol=1e-12)
    T0 = _energy(c, ip, c["U0"], c["Lambda0"], c["u0"], c["lambda0"])

    Pi = rng.normal(size=3)
    o = _call("impact_response", **a, Pi=Pi)
    np.testing.assert_allclose(o["separation_velocity"], um + K @ Pi, atol=1e-12)
    np.testing.assert_allclose(o["impulse"], -Pi, atol=0)
    np.testing.assert_allclose(o["V0"], c["U0"] - Pi / c["M"], atol=1e-12)
    T1 = _energy(c, ip, o["V0"], o["Omega0"], o["v0"], o["omega0"])
    np.testing.assert_allclose(o["energy_loss"][0], T0 - T1, atol=1e-12)
    np.testing.assert_allclose(o["energy_loss"][0], -0.5 * Pi @ (2 * um + K @ Pi), atol=1e-12)
    assert not o["torque"].any()

    normal = rng.normal(size=3) * 3.0
    if um @ normal > 0:
        normal = -normal
    n = normal / np.linalg.norm(normal)
    e = 0.55
    o = _call("contact_impact_frictionless", **a, normal=normal, restitution=e)
    nKn = n @ K @ n
    Pn = -(1 + e) * (um @ n) / nKn
    np.testing.assert_allclose(o["normal_impulse"][0], Pn, rtol=1e-12)
    np.testing.assert_allclose(o["impulse"], -Pn * n, atol=1e-12)
    np.testing.assert_allclose(o["separation_velocity"], um + Pn * K @ n, atol=1e-12)
    np.testing.assert_allclose(o["separation_velocity"] @ n, -e * (um @ n), atol=1e-12)
    loss = 0.5 * (1 - e**2) * (um @ n) ** 2 / nKn
    np.testing.assert_allclose(o["energy_loss"][0], loss, rtol=1e-12)
    T1 = _energy(c, ip, o["V0"], o["Omega0"], o["v0"], o["omega0"])
    np.testing.assert_allclose(T0 - T1, loss, rtol=1e-12)
    assert not o["friction_impulse"].any() and o["energy_loss_friction"][0] == 0

    o = _call("contact_impact_sticking", **a, normal=normal, restitution=e)
    Ki = np.linalg.inv(K)
    un1 = n @ Ki @ um / (n @ Ki @ n)
    up = -e * un1 * n
    Pi = Ki @ (up - um)
    np.testing.assert_allclose(o["separation_velocity"], up, atol=1e-12)
    np.testing.assert_allclose(o["relative_velocity"], up, atol=1e-12)
    np.testing.assert_allclose(o["impulse"], -Pi, atol=1e-12)
    np.testing.assert_allclose(o["normal_impulse"][0], Pi @ n, atol=1e-12)
    np.testing.assert_allclose(o["friction_impulse"], -(Pi - (Pi @ n) * n), atol=1e-12)
    np.testing.assert_allclose(
        o["relative_angular_velocity"], o["omega0"] - o["Omega0"], atol=1e-15
    )
    T1 = _energy(c, ip, o["V0"], o["Omega0"], o["v0"], o["omega0"])
    np.testing.assert_allclose(o["energy_loss"][0], T0 - T1, atol=1e-12)
    normal_loss = 0.5 * (1 - e**2) * un1**2 * (n @ Ki @ n)
    np.testing.assert_allclose(o["energy_loss_friction"][0], T0 - T1 - normal_loss, atol=1e-12)
    assert o["energy_loss_friction"][0] >= 0


def test_sphere_on_an_infinitely_massive_wall():
    """A solid sphere (i = 2/5 m r^2) hits a wall: sticking leaves 5/7 of the
    tangential velocity of its centre; the normal velocity is -e of the approach."""
    m, r, e, big = 2.0, 0.3, 0.4, 1e15
    n = np.array([0.0, 0.0, 1.0])  # from the wall (M) into the sphere (m)
    v = np.array([1.5, -0.7, -2.0])
    c = dict(
        M=big,
        I=big * np.eye(3),
        U0=np.zeros(3),
        Lambda0=np.zeros(3),
        m=m,
        i=0.4 * m * r**2 * np.eye(3),
        C=np.eye(3),
        u0=v,
        lambda0=np.zeros(3),
        main_point=np.zeros(3),
        rendezvous_point=-r * n,
    )
    o = _call("contact_impact_sticking", **_args(c), normal=2.0 * n, restitution=e)
    vt = v - (v @ n) * n
    np.testing.assert_allclose(o["v0"] - (o["v0"] @ n) * n, 5 / 7 * vt, rtol=0, atol=1e-12)
    np.testing.assert_allclose(o["v0"] @ n, -e * (v @ n), rtol=1e-12)
    np.testing.assert_allclose(o["separation_velocity"], -e * (v @ n) * n, atol=1e-12)
    f = _call("contact_impact_frictionless", **_args(c), normal=n, restitution=e)
    np.testing.assert_allclose(f["v0"], vt - e * (v @ n) * n, atol=1e-12)


def test_planar_slide_gives_the_sphere_on_a_wall(modes):
    """Sliding throughout, for a solid sphere on an infinitely massive wall
    (beta = 7/(2m), alpha = 0, kappa = 1/m): the centre's tangential velocity
    changes by mu (1 + e) |v_n^-|, and v_n^+ = -e v_n^-."""
    m, e, mu, vt, vn = sp.Rational(2), sp.Rational(2, 5), sp.Rational(1, 10), 3, -2
    pm = modes
    point = {pm.beta: sp.Rational(7, 2) / m, pm.alpha: 0, pm.kappa: 1 / m}
    point |= {pm.ut: vt, pm.un: vn, pm.e: e, pm.mu: mu, pm.sigma: 1}
    assert pm.holds("slide", point)
    got = pm.evaluate("slide", point)
    # the tangential impulse on the sphere, divided by its mass
    assert abs(-got["P_t"] / float(m) - float(mu * (1 + e) * abs(vn))) < 1e-12
    assert abs(got["u_n"] - float(-e * vn)) < 1e-12
