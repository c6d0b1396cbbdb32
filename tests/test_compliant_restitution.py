"""The apparent restitution e(zeta) of the clipped Kelvin-Voigt contact.

- symbolic: each regime derive gives solves the equation of motion with the
  initial conditions, its contact force vanishes at the separation it gives
  (exactly, at damping ratios where the roots are rational), and the pieces
  join continuously at zeta = 1 with e(0) = 1, e -> 0;
- numeric, independent of derive and of the product: scipy integrates the
  clipped law to its force-zero event at seeded damping ratios in [0, 5];
- the emitted functions against the closed forms in 40-digit arithmetic
  (the stable arrangement near zeta = 1 included);
- the inverse: round trips to 1e-12 and its input errors.
"""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from derive.compliant_restitution import (
    force_per_mass,
    ode_residual,
    omega_n,
    restitution_derivation,
    t,
    v0,
    zeta,
)
from docking.model.validate import InputError
from docking.phases.compliant_restitution import (
    E_CRITICAL,
    contact_duration,
    damping_ratio_from_restitution,
    restitution_from_damping_ratio,
)


@pytest.fixture(scope="module")
def derivation(derived_forms):
    # After the session's derivation, which derived it already (functools.cache):
    # asking for derived_forms puts this module on that worker (tests/conftest.py).
    return restitution_derivation()


# ------------------------------------------------------------------ symbolic


#: Damping ratios with rational sqrt(|1 - zeta^2|): (3/5, 4/5), (5/4, 3/4), (13/5, 12/5).
UNDER = (sp.Rational(3, 5), sp.Rational(5, 13))
OVER = (sp.Rational(5, 4), sp.Rational(13, 5))


def _regime_at(derivation, z):
    if z == 1:
        return derivation.critical
    return derivation.under if z < 1 else derivation.over


@pytest.mark.parametrize("z", [*UNDER, sp.Integer(1), *OVER])
def test_each_regime_solves_the_equation_of_motion_and_separates_at_zero_force(derivation, z):
    regime = _regime_at(derivation, z)
    delta = regime.delta.xreplace({zeta: z})
    assert sp.simplify(ode_residual(delta, z)) == 0
    assert sp.simplify(delta.xreplace({t: 0})) == 0
    assert sp.simplify(delta.diff(t).xreplace({t: 0}) - v0) == 0
    ts = regime.tau.xreplace({zeta: z}) / omega_n
    at_ts = {t: ts}
    force = sp.expand_trig(force_per_mass(delta, z).xreplace(at_ts))
    assert sp.simplify(sp.expand_log(force, force=True)) == 0
    # e is the separation speed over the approach speed, and e = exp(-zeta omega_n t_s)
    e = regime.e.xreplace({zeta: z})
    sep = -sp.expand_trig(delta.diff(t).xreplace(at_ts)) / v0
    assert abs(sp.N(sep - e, 40)) < 1e-35
    assert abs(sp.N(e - sp.exp(-z * omega_n * ts), 40)) < 1e-35
    # the force is positive before t_s (the first zero) and delta still is at t_s
    num = {omega_n: sp.Rational(7, 3), v0: sp.Rational(1, 2)}
    tsn = float(ts.xreplace(num))
    f = sp.lambdify(t, force_per_mass(delta, z).xreplace(num), "mpmath")
    d = sp.lambdify(t, delta.xreplace(num), "mpmath")
    assert all(f(mp.mpf(tsn) * k / 50) > 0 for k in range(50))
    assert f(mp.mpf(tsn) * 1.01) < 0
    assert d(mp.mpf(tsn)) > 0


def test_the_regimes_join_continuously_at_critical_damping(derivation):
    d = derivation
    assert d.critical.e == sp.exp(-2) and d.critical.tau == 2
    for regime, side in ((d.under, "-"), (d.over, "+")):
        assert sp.limit(regime.e, zeta, 1, side) == sp.exp(-2)
        assert sp.limit(regime.tau, zeta, 1, side) == 2
    assert d.under.e.xreplace({zeta: 0}) == 1
    assert d.under.tau.xreplace({zeta: 0}) == sp.pi  # half the undamped period
    assert sp.limit(d.over.e, zeta, sp.oo) == 0


def test_the_slope_of_minus_log_e_is_positive(derivation):
    d = derivation
    (b,) = d.slope_under.free_symbols
    (uu,) = d.slope_over.free_symbols
    for k in range(1, 40):
        assert d.slope_under.xreplace({b: sp.pi / 2 * k / 40}) > 0
        assert d.slope_over.xreplace({uu: sp.Rational(k, 8)}) > 0
    assert d.slope_at_one == sp.Rational(4, 3)


# ------------------------------------------------------ independent numeric


def _integrate(z: float, omega: float = 3.7, speed: float = 0.8) -> tuple[float, float, float]:
    """(t_s, e, delta(t_s)) of m delta'' + c delta' + k delta = 0 per unit mass,
    to the first downward zero of the force k delta + c delta'."""

    def rhs(_t, y):
        return [y[1], -(2 * z * omega * y[1] + omega**2 * y[0])]

    def force(_t, y):
        return omega**2 * y[0] + 2 * z * omega * y[1]

    force.terminal = True
    force.direction = -1
    sol = solve_ivp(
        rhs,
        (0.0, 50.0 / omega),
        [0.0, speed],
        method="DOP853",
        rtol=1e-12,
        atol=1e-16,
        events=force,
    )
    (ts,) = sol.t_events[0]
    (y,) = sol.y_events[0]
    return ts * omega, -y[1] / speed, y[0]


ZETAS = np.concatenate([[0.0, 1.0], np.random.default_rng(22).uniform(0.0, 5.0, 28)])


@pytest.mark.parametrize("z", ZETAS)
def test_e_agrees_with_an_integration_of_the_clipped_law(z):
    tau, e, depth = _integrate(float(z))
    # separation by force, before delta returns to zero (undamped: at delta = 0)
    assert depth > 0 if z > 0 else abs(depth) < 1e-12
    assert restitution_from_damping_ratio(z) == pytest.approx(e, abs=1e-9, rel=1e-9)
    assert contact_duration(z, 3.7) * 3.7 == pytest.approx(tau, rel=1e-9)


# ------------------------------------------------------ emitted functions


def _G(z):
    z = mp.mpf(z)
    if z < 1:
        return mp.acos(z) / mp.sqrt(1 - z * z)
    if z > 1:
        return mp.acosh(z) / mp.sqrt(z * z - 1)
    return mp.mpf(1)


NEAR_ONE = [1 - 2e-2, 1 - 1.9999e-2, 1 - 1e-3, 1 - 1e-9, 1.0, 1 + 1e-12, 1 + 1e-5, 1 + 2e-2]


@pytest.mark.parametrize("z", [0.0, 1e-9, 0.2, 0.7, *NEAR_ONE, 1.5, 3.0, 40.0, 1e6])
def test_the_emitted_function_is_the_closed_form_to_rounding(z):
    from docking.engine import loader  # noqa: PLC0415

    mp.mp.dps = 40
    e, de = (float(v) for v in loader.load("compliant_restitution").function(z))
    exact = mp.exp(-2 * mp.mpf(z) * _G(z))
    slope = mp.diff(lambda x: mp.exp(-2 * x * _G(x)), mp.mpf(z)) if z > 0 else -mp.pi
    # exp(-g) carries the rounding of its exponent g: relative error ~ eps (1 + g)
    assert abs(e - exact) <= 4e-16 * (1 - mp.log(exact)) * exact
    assert abs(de - slope) <= 1e-13 * abs(slope)
    (ts,) = (float(v) for v in [loader.load("compliant_contact_duration").function(z, 2.0)])
    assert abs(ts - _G(z)) <= 4e-16 * _G(z)


def test_e_decreases_from_one_to_zero():
    z = np.linspace(0.0, 20.0, 4001)
    e = restitution_from_damping_ratio(z)
    assert e[0] == 1.0 and np.all(np.diff(e) < 0)
    assert restitution_from_damping_ratio(1.0) == pytest.approx(E_CRITICAL, rel=1e-15)
    assert restitution_from_damping_ratio(1e4) * 4e8 == pytest.approx(1.0, rel=1e-6)


# ------------------------------------------------------------------ inverse


def test_the_inverse_round_trips_to_1e_12():
    rng = np.random.default_rng(7)
    e = np.concatenate(
        [rng.uniform(0.0, 1.0, 400), [1.0, 1 - 1e-12, E_CRITICAL, 1e-6, 1e-12, 1e-100]]
    )
    e = e[e > 0]
    z = damping_ratio_from_restitution(e)
    assert z.shape == e.shape and np.all(z >= 0)
    assert np.all(np.abs(restitution_from_damping_ratio(z) - e) <= 1e-12 * e)
    zs = np.concatenate([rng.uniform(0.0, 5.0, 400), [0.0, 1e-10, 1.0, 1 + 1e-14, 0.98, 1e3]])
    back = damping_ratio_from_restitution(restitution_from_damping_ratio(zs))
    assert np.all(np.abs(back - zs) <= 1e-12 * np.maximum(zs, 1.0))
    assert damping_ratio_from_restitution(1.0) == 0.0
    assert damping_ratio_from_restitution(E_CRITICAL) == pytest.approx(1.0, abs=1e-12)


def test_shapes_are_kept():
    assert isinstance(damping_ratio_from_restitution(0.5), float)
    assert isinstance(restitution_from_damping_ratio(0.5), float)
    grid = np.full((2, 3), 0.4)
    assert damping_ratio_from_restitution(grid).shape == (2, 3)
    assert restitution_from_damping_ratio(grid).shape == (2, 3)
    assert damping_ratio_from_restitution([]).shape == (0,)


@pytest.mark.parametrize(
    ("value", "words"),
    [
        (0.0, "infinity"),
        (-0.1, "(0, 1]"),
        (1.5, "(0, 1]"),
        (float("inf"), "(0, 1]"),
        (float("nan"), "nan"),
        ([0.5, float("nan")], "nan"),
        ([0.5, 0.0], "infinity"),
        ("half", "number"),
        (True, "real"),
    ],
)
def test_a_bad_restitution_names_contact_restitution(value, words):
    with pytest.raises(InputError, match=r"^contact\.restitution: ") as info:
        damping_ratio_from_restitution(value)
    assert info.value.field == "contact.restitution"
    assert words in str(info.value)


@pytest.mark.parametrize("value", [-1e-3, float("inf"), float("nan"), "x", [0.1, -2.0]])
def test_a_bad_damping_ratio_is_refused(value):
    with pytest.raises(InputError) as info:
        restitution_from_damping_ratio(value, field="contact.damping_ratio")
    assert info.value.field == "contact.damping_ratio"
    with pytest.raises(InputError):
        contact_duration(0.5, 0.0)


def test_docs_quote_the_exported_restitution():
    from tests.conftest import ROOT  # noqa: PLC0415

    md = (ROOT / "docs" / "derivation.md").read_text()
    section = md.split("## The compliant contact's apparent restitution", 1)[1]
    quoted = section.split("```latex\n", 1)[1].split("\n```", 1)[0]
    assert quoted in (ROOT / "generated" / "latex" / "contact.tex").read_text()
    assert f"e = 0.5$ is $\\zeta \\approx {damping_ratio_from_restitution(0.5):.4f}$" in section
