"""Property-based tests (hypothesis): seeded (derandomized), bounded, fast.

- random valid vehicles and geometry conserve linear momentum, and angular
  momentum about the combined mass centre, across contact and latch;
- the latch never creates energy;
- batch results equal per-case results;
- generated bad inputs always end in InputError/ScenarioError naming a field.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from docking import Vehicle, contact, latch
from docking.io.scenario import Scenario, ScenarioError, builtin_dict
from docking.model.validate import InputError
from tests.test_contact_random import check_physics

#: Seeded and bounded: the same examples every run, within the test budget.
BOUNDED = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
vec = st.tuples(finite, finite, finite).map(np.array)


def around(center) -> st.SearchStrategy:
    """Vectors within 1 of ``center`` (|center| > 1: never zero, so that the
    relative checks have a scale)."""
    return vec.map(lambda a: np.asarray(center, dtype=float) + a)


@st.composite
def rotations(draw):
    q = np.array(draw(st.tuples(finite, finite, finite, finite)))
    if np.linalg.norm(q) < 1e-3:
        q = np.array([1.0, 0.0, 0.0, 0.0])
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@st.composite
def bodies(draw):
    """(mass, inertia): log-uniform mass, moments obeying the triangle
    inequality (with margin), random principal axes."""
    mass = 10 ** draw(st.floats(1.0, 5.0))
    x, y = draw(st.floats(0.2, 1.0)), draw(st.floats(0.2, 1.0))
    z = abs(x - y) + draw(st.floats(0.05, 0.95)) * (x + y - abs(x - y))
    size = 10 ** draw(st.floats(-0.5, 1.0))  # radius of gyration [m]
    R = draw(rotations())
    moments = np.array([x, y, z]) * mass * size**2
    return mass, R @ np.diag(moments) @ R.T


@st.composite
def contact_cases(draw):
    (M, I), (m, i) = draw(bodies()), draw(bodies())
    clipped = min(max(m, M * 1e-3), M * 1e3)  # mass ratios 1e-3 .. 1e3
    m, i = clipped, i * (clipped / m)  # the same radius of gyration
    return {
        "M": np.array(M),
        "I": I,
        "U0": draw(around([1.2, -0.9, 0.6])),
        "Lambda0": 0.1 * draw(around([0.8, 1.1, -0.9])),
        "m": np.array(m),
        "i": i,
        "C": draw(rotations()),
        "u0": draw(around([-1.1, 0.7, 0.9])),
        "lambda0": 0.1 * draw(around([-0.7, 1.0, 1.2])),
        "main_point": 3 * draw(vec),
        "rendezvous_point": 3 * draw(vec),
        "qdot_c": 0.1 * draw(vec),
        "nu0": 0.05 * draw(vec),
    }


def _contact(d, model):
    main = Vehicle(d["M"], d["I"], d["U0"], d["Lambda0"], name="main")
    rdv = Vehicle(d["m"], d["i"], d["u0"], d["lambda0"], d["C"], name="rendezvous")
    extra = {"relative_angular_velocity": d["nu0"]} if model == "prescribed" else {}
    return contact(
        main,
        rdv,
        main_point=d["main_point"],
        rendezvous_point=d["rendezvous_point"],
        relative_velocity=d["qdot_c"],
        model=model,
        **extra,
    )


@pytest.mark.parametrize("model", ["prescribed", "torque-free"])
@BOUNDED
@given(d=contact_cases())
def test_contact_conserves_momentum_about_the_cmc(model, d):
    r = _contact(d, model)
    batch = {k: np.asarray(v)[None] for k, v in d.items()}
    one = type(r)(**{k: np.asarray(getattr(r, k))[None] for k in r.__dataclass_fields__})
    check_physics(batch, one, model)  # Eqs. (1), (3), (4), (9), (10), H0c, energy


@st.composite
def latch_cases(draw):
    (M, I), (m, i) = draw(bodies()), draw(bodies())
    return {
        "M": M,
        "I": I,
        "m": m,
        "i": i,
        "C_T": draw(rotations()),
        "q_T": 3 * draw(vec),
        "qdot_rel_T": 0.1 * draw(vec),
        "nu_T": 0.02 * draw(vec),
        "Omega_T": 0.05 * draw(around([0.9, -1.3, 1.1])),
        "VC_T": draw(around([1.1, 0.8, -1.2])),
        "latch_point": 2 * draw(vec),
    }


def _latch(c):
    return latch(
        Vehicle(c["M"], c["I"], name="main"),
        Vehicle(c["m"], c["i"], name="rendezvous"),
        relative_attitude=c["C_T"],
        q=c["q_T"],
        qdot_rel=c["qdot_rel_T"],
        nu=c["nu_T"],
        Omega_T=c["Omega_T"],
        VC_T=c["VC_T"],
        latch_point=c["latch_point"],
    )


@BOUNDED
@given(c=latch_cases())
def test_latch_conserves_momentum_and_never_creates_energy(c):
    r = _latch(c)
    M, m, q, I = c["M"], c["m"], c["q_T"], c["I"]
    iM = c["C_T"] @ c["i"] @ c["C_T"].T
    # before: velocities from the CMC definition (main axes at T)
    qdot = c["qdot_rel_T"] + np.cross(c["Omega_T"], q)
    V = c["VC_T"] - m / (M + m) * qdot
    v = c["VC_T"] + M / (M + m) * qdot
    W, w = c["Omega_T"], c["Omega_T"] + c["nu_T"]
    # after: one rigid body turning at Omega_T^c; m's mass centre moves with it
    Wc, U = np.asarray(r.OmegaC_T), np.asarray(r.U_T)
    u = U + np.cross(Wc, q)
    p_scale = M * np.linalg.norm(V) + m * np.linalg.norm(v) + np.linalg.norm(r.impulse)
    assert np.linalg.norm((M * U + m * u) - (M * V + m * v)) <= 1e-10 * p_scale
    assert np.linalg.norm(M * (U - V) - r.impulse) <= 1e-10 * p_scale  # Eq. (31) on M
    R, rr = -m / (M + m) * q, M / (M + m) * q
    H_before = I @ W + iM @ w + M * np.cross(R, V) + m * np.cross(rr, v)
    H_after = I @ Wc + iM @ Wc + M * np.cross(R, U) + m * np.cross(rr, u)
    h_scale = (
        np.linalg.norm(I @ W)
        + np.linalg.norm(iM @ w)
        + M * np.linalg.norm(np.cross(R, V))
        + m * np.linalg.norm(np.cross(rr, v))
    )
    assert np.linalg.norm(H_after - H_before) <= 1e-10 * h_scale

    def ke(mass, vel, inertia, om):
        return 0.5 * mass * vel @ vel + 0.5 * om @ inertia @ om

    before = ke(M, V, I, W) + ke(m, v, iM, w)
    after = ke(M, U, I, Wc) + ke(m, u, iM, Wc)
    assert after <= before * (1 + 1e-12)  # never creates energy
    assert float(r.energy_loss) >= -1e-12 * before
    assert math.isclose(float(r.energy_loss), before - after, rel_tol=0, abs_tol=1e-9 * before)


@BOUNDED
@given(cases=st.lists(contact_cases(), min_size=2, max_size=5))
def test_batch_equals_per_case(cases):
    d = {k: np.stack([np.asarray(c[k]) for c in cases]) for k in cases[0]}
    for model in ("prescribed", "torque-free"):
        batch = _contact(d, model)
        for j, c in enumerate(cases):
            one = _contact(c, model)
            for k in one.__dataclass_fields__:
                if getattr(one, k) is None:  # the impact's fields, for another model
                    assert getattr(batch, k) is None, (model, k)
                    continue
                a, b = np.asarray(getattr(batch, k))[j], np.asarray(getattr(one, k))
                scale = max(1.0, float(np.max(np.abs(b))))
                assert np.max(np.abs(a - b)) <= 1e-13 * scale, (model, k)


# --------------------------------------------------------------- bad inputs

#: Values no numeric field accepts.
not_a_number = st.one_of(
    st.booleans(),
    st.text(max_size=5),
    st.binary(max_size=5),
    st.complex_numbers(allow_nan=False, allow_infinity=False, min_magnitude=1e-3),
    st.none(),
    st.just(float("nan")),
    st.just(float("inf")),
    st.just(10**400),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    st.lists(st.floats(allow_nan=False), min_size=4, max_size=6),
    st.lists(st.lists(st.integers(), max_size=2), min_size=1, max_size=2),
    st.just([1.0, True, 0.0]),
    st.just(np.array([1 + 1j, 0, 0])),
    st.just(np.datetime64("2020-01-01")),
)

BASE = builtin_dict("paper-example-2")

#: Numeric leaves of the scenario: (section, key).
NUMERIC = [
    (s, k)
    for s, sec in BASE.items()
    if isinstance(sec, dict)
    for k, val in sec.items()
    if not isinstance(val, (str, dict, list)) or isinstance(val, list)
]
NUMERIC = [(s, k) for s, k in NUMERIC if s != "maneuver" or k not in ("force",)]


@st.composite
def bad_scenarios(draw):
    d = {s: dict(sec) if isinstance(sec, dict) else sec for s, sec in BASE.items()}
    kind = draw(st.sampled_from(["number", "choice", "unknown", "section"]))
    if kind == "number":
        s, k = draw(st.sampled_from(NUMERIC))
        d[s][k] = draw(not_a_number)
    elif kind == "choice":
        s, k = draw(
            st.sampled_from(
                [("contact", "model"), ("maneuver", "translation"), ("maneuver", "rotation")]
            )
        )
        d[s][k] = draw(
            st.one_of(
                st.text(max_size=6).filter(
                    lambda t: (
                        t
                        not in (
                            "prescribed",
                            "torque-free",
                            "none",
                            "constant-velocity",
                            "minimum-jerk",
                            "constant-rate",
                        )
                    )
                ),
                not_a_number,
            )
        )
    elif kind == "unknown":
        s = draw(st.sampled_from(["", "main", "rendezvous", "contact", "maneuver", "latch"]))
        key = "x_" + draw(st.text("abc", min_size=1, max_size=4))
        (d if s == "" else d[s])[key] = draw(st.integers())
    else:
        s = draw(st.sampled_from(["main", "rendezvous", "contact"]))
        d[s] = draw(not_a_number)
    return d


@BOUNDED
@given(d=bad_scenarios())
def test_bad_scenarios_always_end_in_input_errors_naming_a_field(d):
    errors = Scenario.validate(d)
    assert errors and all(isinstance(e, InputError) for e in errors)
    assert all(isinstance(e.field, str) and e.field for e in errors)
    assert all(len(str(e)) < 300 for e in errors)
    with pytest.raises(ScenarioError) as exc:
        Scenario.from_dict(d)
    assert exc.value.field


@BOUNDED
@given(bad=not_a_number, where=st.sampled_from(["mass", "velocity", "angular_velocity", "inertia"]))
def test_bad_api_values_end_in_input_errors_naming_the_argument(bad, where):
    kw = {"mass": 100.0, "inertia": np.diag([1.0, 1.2, 1.5])}
    kw[where] = bad
    with pytest.raises(InputError) as exc:
        Vehicle(**kw, name="main")
    assert exc.value.field == f"main.{where}"
