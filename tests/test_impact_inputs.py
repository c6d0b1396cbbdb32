"""Bad input to ``docking.contact(model="impact")`` raises an InputError naming the argument.

The API side of issue 21's bad-input acceptance: a zero normal, e outside
[0, 1], μ < 0, NaN, and contact points that do not approach.  (The scenario
and CLI side, with keys ``contact.normal`` etc. and exit code 2, is in the
CLI and scenario tests.)
"""

from __future__ import annotations

import numpy as np
import pytest

from docking import InputError, Vehicle, contact

I_GOOD = np.array([[3.0, -0.2, 0.1], [-0.2, 4.0, 0.3], [0.1, 0.3, 5.0]])
MAIN_POINT = np.array([1.0, 2.0, 0.5])
RDV_POINT = np.array([-0.5, 0.0, 1.0])


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def vehicles(n: int | None = None):
    """M at rest, m closing along -x at 0.1 m/s: u⁻ = (-0.1, 0, 0), so n = +x approaches."""
    main = Vehicle(1000.0, I_GOOD, name="main")
    rdv = Vehicle(
        200.0, I_GOOD / 5, [-0.1, 0.0, 0.0], [0.0, 0.0, 0.0], rot_z(0.3), name="rendezvous"
    )
    if n is None:
        return main, rdv
    rep = lambda a: np.repeat(np.asarray(a, float)[None], n, axis=0)  # noqa: E731
    main = Vehicle(rep(1000.0), rep(I_GOOD), name="main")
    rdv = Vehicle(
        rep(200.0),
        rep(I_GOOD / 5),
        rep([-0.1, 0, 0]),
        rep([0, 0, 0]),
        rep(rot_z(0.3)),
        name="rendezvous",
    )
    return main, rdv


def impact(n=None, **kw):
    main, rdv = vehicles(n)
    args = {
        "main_point": MAIN_POINT if n is None else np.repeat(MAIN_POINT[None], n, 0),
        "rendezvous_point": RDV_POINT if n is None else np.repeat(RDV_POINT[None], n, 0),
        "model": "impact",
        "normal": [1.0, 0.0, 0.0] if n is None else np.tile([1.0, 0.0, 0.0], (n, 1)),
        "restitution": 0.5 if n is None else np.full(n, 0.5),
        "friction": 0.3 if n is None else np.full(n, 0.3),
        **kw,
    }
    return contact(main, rdv, **args)


def raises(field: str, **kw) -> InputError:
    with pytest.raises(ValueError) as info:
        impact(**kw)
    err = info.value
    assert isinstance(err, InputError)
    assert err.field == field, str(err)
    assert str(err).startswith(f"{field}:")
    return err


def test_good_inputs_pass():
    r = impact()
    assert np.all(np.isfinite(r.V0)) and r.normal_impulse > 0
    # the normal is normalised: any positive multiple gives the same impact
    s = impact(normal=[7.5, 0.0, 0.0])
    assert np.allclose(s.impulse, r.impulse, rtol=1e-14, atol=0)
    # μ = ∞ (rough) and the end points of e are allowed
    for kw in ({"friction": np.inf}, {"restitution": 0.0}, {"restitution": 1.0}, {"friction": 0.0}):
        assert np.all(np.isfinite(impact(**kw).impulse))


# ---------------------------------------------------------------- normal
@pytest.mark.parametrize("normal", [[0.0, 0.0, 0.0], [-0.0, 0.0, 0.0]])
def test_zero_normal(normal):
    raises("normal", normal=normal)


@pytest.mark.parametrize(
    "normal", [[np.nan, 0.0, 0.0], [1.0, np.inf, 0.0], [1.0, 0.0], [[1.0, 0.0, 0.0, 0.0]], "x"]
)
def test_bad_normal(normal):
    raises("normal", normal=normal)


def test_missing_normal():
    main, rdv = vehicles()
    with pytest.raises(InputError) as info:
        contact(
            main, rdv, main_point=MAIN_POINT, rendezvous_point=RDV_POINT, model="impact",
            restitution=0.5, friction=0.3,
        )  # fmt: skip
    assert info.value.field == "normal"


@pytest.mark.parametrize("normal", [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 5.0, 0.0]])
def test_points_that_do_not_approach(normal):
    """u⁻·n ≥ 0: the contact points separate (or slide past): no impact."""
    err = raises("normal", normal=normal)
    assert "separate" in str(err)


def test_relative_velocity_at_rest_does_not_approach():
    main = Vehicle(1000.0, I_GOOD, name="main")
    rdv = Vehicle(200.0, I_GOOD / 5, attitude=rot_z(0.3), name="rendezvous")
    with pytest.raises(InputError) as info:
        contact(
            main, rdv, main_point=MAIN_POINT, rendezvous_point=RDV_POINT, model="impact",
            normal=[1.0, 0.0, 0.0], restitution=0.5, friction=0.3,
        )  # fmt: skip
    assert info.value.field == "normal" and "separate" in str(info.value)


# ---------------------------------------------------------------- coefficients
@pytest.mark.parametrize("e", [-0.01, 1.01, -np.inf, np.inf, np.nan, [[0.5]]])
def test_restitution_outside_0_1(e):
    raises("restitution", restitution=e)


@pytest.mark.parametrize("mu", [-0.01, -np.inf, np.nan, [[0.3]]])
def test_negative_or_nan_friction(mu):
    raises("friction", friction=mu)


@pytest.mark.parametrize("field", ["restitution", "friction"])
def test_coefficient_not_a_number(field):
    raises(field, **{field: "high"})


# ---------------------------------------------------------------- other arguments
def test_nan_contact_points():
    raises("main_point", main_point=[np.nan, 0.0, 0.0])
    raises("rendezvous_point", rendezvous_point=[0.0, np.inf, 0.0])


def test_outputs_are_not_inputs():
    """relative_velocity and relative_angular_velocity are outputs of the impact."""
    raises("relative_velocity", relative_velocity=[0.0, 0.1, 0.0])
    raises("relative_angular_velocity", relative_angular_velocity=[0.0, 0.0, 0.01])


# ---------------------------------------------------------------- in a batch
def test_batch_good():
    r = impact(n=4)
    assert r.normal_impulse.shape == (4,)
    assert np.allclose(r.impulse, impact().impulse[None], rtol=1e-13, atol=0)


@pytest.mark.parametrize(
    ("field", "bad"),
    [
        ("normal", [0.0, 0.0, 0.0]),
        ("normal", [np.nan, 0.0, 0.0]),
        ("normal", [-1.0, 0.0, 0.0]),  # separates
        ("restitution", 1.5),
        ("restitution", np.nan),
        ("friction", -0.2),
        ("friction", np.nan),
    ],
)
def test_batch_names_the_first_bad_sample(field, bad):
    n = 5
    arg = {
        "normal": np.tile([1.0, 0.0, 0.0], (n, 1)),
        "restitution": np.full(n, 0.5),
        "friction": np.full(n, 0.3),
    }[field]
    arg[3] = bad
    with pytest.raises(InputError) as info:
        impact(n=n, **{field: arg})
    assert info.value.field == field
    assert "sample 3" in str(info.value), str(info.value)
