"""The impedance mechanism's core (issue 23): conservation laws of the two free
bodies under the spring-damper wrench, and the stiff limit (the paper's
prescribed maneuver).

The conserved quantities are recomputed here from the reported relative state
(q, q', C, nu, Omega, m's omega, attitude, V^c), not taken from the
runtime's own h^c: about the CMC, H = mu q x (q' + Omega x q) + I Omega + C i
omega (main axes at t, mu = M m/(M + m)).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from docking.io.scenario import Scenario
from docking.model.rotations import quaternion_matrix_np
from docking.model.validate import InputError
from docking.phases import forces as fz
from docking.phases import mechanism
from docking.phases.latch import latch
from docking.phases.simulate import simulate
from independent import random_rotation, random_scenario

RTOL = 1e-12
SAMPLES = 3201  # Simpson's rule on the samples resolves the mechanism's oscillation


def _case(seed: int, translation: str, rotation: str, *, n_forces=0, gravity=False, samples=41):
    rng = np.random.default_rng(seed)
    d = random_scenario(
        rng, translation, rotation, n_forces=n_forces, gravity=gravity, samples=samples
    )
    return Scenario.from_dict(d), rng


def _kwargs(sc: Scenario, stiffness, damping, port_attitude=None, **over) -> dict:
    res_c = sc.solve_contact()
    mv = sc.maneuver
    kw = dict(
        main_mass=float(sc.main.mass),
        main_inertia=sc.main.inertia,
        rendezvous_mass=float(sc.rendezvous.mass),
        rendezvous_inertia=sc.rendezvous.inertia,
        rendezvous_point=sc.contact.rendezvous_point,
        port_attitude=np.eye(3) if port_attitude is None else port_attitude,
        stiffness=stiffness,
        damping=damping,
        V0=res_c.V0,
        v0=res_c.v0,
        Omega0=res_c.Omega0,
        omega0=res_c.omega0,
        relative_attitude0=sc.rendezvous.attitude,
        motion=sc.motion(),
        forces=mv.forces,
        gravity=mv.gravity,
        samples=mv.samples,
        rtol=mv.rtol,
        method=mv.method,
    )
    kw.update(over)
    return kw


def _momenta(sc: Scenario, res):
    """Linear momentum (inertial) and angular momentum about the CMC
    (inertial), per sample, from the reported state."""
    M, m = float(sc.main.mass), float(sc.rendezvous.mass)
    mu = M * m / (M + m)
    I, i = np.asarray(sc.main.inertia), np.asarray(sc.rendezvous.inertia)
    A = quaternion_matrix_np(res.attitude)  # main axes at t -> inertial
    w = res.qdot_rel + np.cross(res.Omega, res.q)  # m's velocity relative to M, main axes
    h = mu * np.cross(res.q, w) + res.Omega @ I.T + np.einsum("njk,kl,nl->nj", res.C, i, res.omega)
    H = np.einsum("njk,nk->nj", A, h)
    P = (M + m) * res.VC
    return P, H, A, w, mu, I, i


def _skew(a) -> np.ndarray:
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def _scale(x: np.ndarray) -> float:
    return max(float(np.max(np.abs(x))), 1e-300)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_momenta_conserved_without_forces_or_gravity(seed):
    sc, rng = _case(seed, "minimum-jerk", "minimum-jerk")
    k = rng.uniform(1e3, 1e5, 6)
    c = rng.uniform(1e2, 1e4, 6)
    Cp = random_rotation(rng)
    res = mechanism.integrate(**_kwargs(sc, k, c, Cp, rtol=RTOL))
    assert res.mechanism == "impedance"
    P, H, *_ = _momenta(sc, res)
    # the momenta's own size, and the orbital part's terms, set the scale
    assert np.max(np.abs(P - P[0])) <= 1e-10 * _scale(P)
    H0 = sc.solve_contact().H0c
    assert np.max(np.abs(H - H0)) <= 1e-10 * _scale(H)
    # the mechanism does work: the reference moved m (not a trivial case)
    assert np.max(np.abs(res.mechanism_force)) > 1.0
    assert np.max(np.abs(res.tracking_position)) > 0


@pytest.mark.parametrize("seed", [4, 5])
def test_energy_conserved_without_damping_constant_reference_isotropic(seed):
    sc, rng = _case(seed, "none", "none")
    kt = rng.uniform(1e3, 1e4, 3)
    k = np.concatenate([kt, np.full(3, rng.uniform(1e3, 1e4))])
    Cp = random_rotation(rng)
    res = mechanism.integrate(**_kwargs(sc, k, np.zeros(6), Cp, rtol=RTOL))
    P, H, A, w, mu, I, i = _momenta(sc, res)
    M, m = float(sc.main.mass), float(sc.rendezvous.mass)
    kinetic = (
        0.5 * (M + m) * np.sum(res.VC**2, axis=1)
        + 0.5 * mu * np.sum(w**2, axis=1)
        + 0.5 * np.einsum("nj,jk,nk->n", res.Omega, I, res.Omega)
        + 0.5 * np.einsum("nj,jk,nk->n", res.omega, i, res.omega)
    )
    spring = 0.5 * np.sum(kt * res.tracking_position**2, axis=1) + 0.5 * k[3] * np.sum(
        res.tracking_angle**2, axis=1
    )
    E = kinetic + spring
    # the spring stores a fair share of the relative motion's energy
    assert np.max(spring) > 1e-3 * np.max(kinetic - kinetic[0] + spring)
    assert np.max(np.abs(E - E[0])) <= 1e-10 * _scale(E)
    assert np.max(np.abs(H - sc.solve_contact().H0c)) <= 1e-10 * _scale(H)


def test_tracking_starts_at_zero_and_latch_takes_actual_state():
    sc, rng = _case(7, "minimum-jerk", "minimum-jerk", n_forces=2, gravity=True)
    k = np.array([4e4, 5e4, 6e4, 2e4, 3e4, 2.5e4])
    Cp = random_rotation(rng)
    res = mechanism.integrate(**_kwargs(sc, k, 0.2 * k, Cp))
    assert np.allclose(res.tracking_position[0], 0, atol=1e-12)
    assert np.allclose(res.tracking_angle[0], 0, atol=1e-12)
    ref = sc.motion().at(sc.maneuver.duration)
    # the actual port at T is the reference plus the tracking error (port axes)
    assert np.allclose(res.port_position[-1], ref["s"] + Cp @ res.tracking_position[-1], atol=1e-12)
    # and the actual attitude the reference turned by the tracking angle
    C_err = res.C[-1] @ ref["C"].T
    theta = Cp @ res.tracking_angle[-1]
    assert np.allclose(
        C_err - C_err.T,
        2 * np.sin(np.linalg.norm(theta)) * _skew(theta / np.linalg.norm(theta)),
        atol=1e-12,
    )
    assert np.max(np.abs(res.port_position[-1] - ref["s"])) > 1e-9
    d = res.to_dict()
    assert {"tracking_position", "tracking_angle"} <= set(d)
    assert np.shape(d["control_force"]) == (sc.maneuver.samples, 2, 3)


def test_bad_mechanism_inputs_name_the_key():
    sc, _ = _case(8, "minimum-jerk", "minimum-jerk")
    good = np.full(6, 1e4)
    for key, bad in (
        ("stiffness", [1e4] * 5),
        ("stiffness", [1e4, -1, 1e4, 1e4, 1e4, 1e4]),
        ("damping", [np.nan] * 6),
    ):
        kw = _kwargs(sc, good, good)
        kw[key] = bad
        with pytest.raises(InputError) as exc:
            mechanism.integrate(**kw)
        assert exc.value.field == f"maneuver.mechanism.{key}"


# --------------------------------------------------------------------------
# The stiff limit: the prescribed model


def _with_mechanism(sc: Scenario, k, c) -> Scenario:
    from docking.io.specs import MechanismSpec

    mv = dataclasses.replace(sc.maneuver, mechanism=MechanismSpec(stiffness=k, damping=c))
    return dataclasses.replace(sc, maneuver=mv)


def test_stiff_limit_converges_to_the_prescribed_maneuver():
    sc, _ = _case(11, "constant-velocity", "constant-rate", n_forces=1, gravity=True, samples=61)
    pre = simulate(sc)
    M, m = float(sc.main.mass), float(sc.rendezvous.mass)
    m_eff = M * m / (M + m)
    j_eff = float(np.min(np.linalg.eigvalsh(np.asarray(sc.rendezvous.inertia))))
    zeta = 0.7
    errors = []
    for k_t in (1e5, 1e6, 1e7):
        k_r = k_t * j_eff / m_eff
        k = np.array([k_t] * 3 + [k_r] * 3)
        c = 2 * zeta * np.sqrt(k * np.array([m_eff] * 3 + [j_eff] * 3))
        res = simulate(_with_mechanism(sc, k, c))
        assert res.maneuver.mechanism == "impedance"
        err = max(
            np.max(np.abs(res.maneuver.Omega - pre.maneuver.Omega)) / _scale(pre.maneuver.Omega),
            np.max(np.abs(res.maneuver.attitude[-1] - pre.maneuver.attitude[-1])),
            np.max(np.abs(res.latch.impulse - pre.latch.impulse)) / _scale(pre.latch.impulse),
            np.max(np.abs(res.latch.torque - pre.latch.torque)) / _scale(pre.latch.torque),
        )
        errors.append(err)
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[2] < 1e-4, errors


def test_latch_of_impedance_is_the_latch_of_its_actual_state():
    sc, _ = _case(12, "minimum-jerk", "constant-rate", samples=21)
    k = np.full(6, 3e4)
    res = simulate(_with_mechanism(sc, k, 0.3 * k))
    mv = res.maneuver
    la = latch(
        sc.main,
        sc.rendezvous,
        relative_attitude=mv.C[-1],
        q=mv.q[-1],
        qdot_rel=mv.qdot_rel[-1],
        nu=mv.nu[-1],
        Omega_T=mv.Omega_T,
        VC_T=mv.VC_T,
        latch_point=sc.latch.main_point,
    )
    assert np.array_equal(la.impulse, res.latch.impulse)
    assert np.max(np.abs(mv.q[-1] - sc.motion().at(sc.maneuver.duration)["q"])) > 1e-9


def _integral(t: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Cumulative Simpson's rule on an even number of equal steps (at the even samples)."""
    dt = t[1] - t[0]
    pieces = (f[0:-2:2] + 4 * f[1:-1:2] + f[2::2]) * dt / 3
    return np.concatenate([np.zeros((1, f.shape[1])), np.cumsum(pieces, axis=0)])


@pytest.mark.parametrize("body", ["main", "rendezvous"])
def test_momenta_change_by_the_control_forces_impulse(body):
    """With a control force (on M or on m) and gravity: the linear momentum
    changes by the force's and gravity's impulse, and the angular momentum
    about the CMC by the moment of the control force about the CMC (gravity,
    uniform, has none there)."""
    sc, rng = _case(13, "minimum-jerk", "minimum-jerk", gravity=True)
    L = rng.uniform(-1, 1, 3)
    extra = {"body": body}
    force = fz.ControlForce(L, rng.normal(size=3), rng.normal(size=3), 4e3, 3e4, **extra)
    k = np.full(6, 3e4)
    res = mechanism.integrate(**_kwargs(sc, k, 0.2 * k, forces=[force], samples=SAMPLES, rtol=RTOL))
    P, H, A, *_ = _momenta(sc, res)
    M, m = float(sc.main.mass), float(sc.rendezvous.mass)
    fI = np.einsum("njk,nk->nj", A, res.control_force[:, 0])
    g = np.asarray(sc.maneuver.gravity)
    arm = np.einsum("njk,nk->nj", A, res.lever_arm[:, 0] - m / (M + m) * res.q)
    if body != "main":  # the point of m's force: q + C L
        assert np.allclose(res.lever_arm[:, 0], res.q + res.C @ force.lever_arm, atol=1e-12)
    impulse = _integral(res.t, fI) + (M + m) * g * res.t[::2, None]
    angular = _integral(res.t, np.cross(arm, fI))
    assert np.max(np.abs(impulse[:, 0])) > 0
    # Simpson's error at 800 steps (the force oscillates at the mechanism's frequency)
    assert np.max(np.abs(P[::2] - P[0] - impulse)) <= 1e-8 * _scale(P - P[0])
    assert np.max(np.abs(H[::2] - H[0] - angular)) <= 1e-8 * _scale(angular)


def test_compiled_run_gives_the_virtual_machines_numbers():
    """The integrator and its outputs compiled to C (mechanism.prepare, then
    simulate's ``compiled="cached"`` loads it) run the same operations."""
    sc, _ = _case(14, "minimum-jerk", "constant-rate", n_forces=1, samples=11)
    k = np.full(6, 2e4)
    kw = _kwargs(sc, k, 0.3 * k)
    vm = mechanism.integrate(**kw, compiled=False)
    c = mechanism.integrate(**kw, compiled=True)
    warm = mechanism.integrate(**kw)  # "cached": the library is on disk now
    for name in ("Omega", "attitude", "mechanism_torque", "tracking_angle", "Hc", "q"):
        a = getattr(vm, name)
        assert np.max(np.abs(getattr(c, name) - a)) <= 1e-12 * _scale(a), name
        assert np.array_equal(getattr(warm, name), getattr(c, name)), name
    with pytest.raises(InputError) as exc:
        mechanism.integrate(**kw, compiled="always")
    assert exc.value.field == "compiled"


def test_studies_refuse_the_impedance_mechanism():
    """Until the engine builds the impedance maneuver, LinCov propagates only the
    mechanism's own dispersions, optimize designs only the dampings for the peak
    force, and sensitivities exist only with respect to the mechanism's
    stiffness and damping: each says so, naming the key (not a silent prescribed answer)."""
    import docking

    sc, _ = _case(15, "minimum-jerk", "minimum-jerk", samples=11)
    imp = _with_mechanism(sc, np.full(6, 1e4), np.full(6, 1e3))
    # sensitivities exist for the mechanism's own stiffness and damping only
    # (docking.studies.mechanism_sensitivity, tests/test_mechanism_sensitivity.py)
    with pytest.raises(InputError) as exc:
        docking.sensitivity(imp, "latch.impulse", "main.mass")
    assert exc.value.field == "main.mass", exc.value
    # LinCov propagates dispersions of the mechanism's entries only
    # (tests/test_mechanism_lincov.py): another dispersed key is refused, naming it
    with pytest.raises(InputError) as exc:
        docking.lincov(imp, dispersions={"main.mass": {"distribution": "normal", "sigma": 10.0}})
    assert exc.value.field == "dispersions.main.mass", exc.value
    # optimize designs the six dampings for the peak force only (docking.studies.mechanism_optimize)
    with pytest.raises(InputError) as exc:
        docking.optimize(imp, "torque-l2")
    assert exc.value.field == "objective", exc.value
