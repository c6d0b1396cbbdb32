"""Control forces on the rendezvous vehicle m, prescribed mechanism (issue 23).

The paper's Eqs. (11)-(17) generalised: m's forces enter the CMC acceleration
(F + f_m)/(M + m), the angular momentum balance about the CMC through
n_m + r x f_m, and the mechanism wrench on M through Newton's law for each
body.  Checked here on the integrated trajectories, from the outputs alone:

- a force on m with zero gains changes nothing (bit for bit);
- momentum: without gravity, V^c(T) - V^c(0) = ∫ (F + f_m)/(M + m) dt and
  H^c(T) - H^c(0) = ∫ (total moment about the CMC) dt, on seeded random 3-D
  cases with forces on both bodies, through the engine and the direct path;
- the system moves only with the total external wrench: with m held in place
  (profiles "none"), a force on m equals the same force on M at the same
  point, except in the mechanism wrench, which then transmits it;
- the engine's sensitivities cover m's gains (against central differences);
- bad input: an unknown body is an error naming the key.

(The comparison with the independent formulation is tests/test_independent_*.)
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import independent as ind
from docking.engine import api as engine
from docking.io.scenario import Scenario, ScenarioError
from docking.model.validate import InputError
from docking.phases.forces import ControlForce
from docking.phases.maneuver import integrate
from docking.phases.simulate import cmc_velocity, simulate


def _simpson(y: np.ndarray, T: float) -> np.ndarray:
    """∫_0^T y dt on an odd number of equal samples (axis 0), composite Simpson."""
    n = y.shape[0]
    assert n % 2 == 1
    w = np.ones(n)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    return (T / (n - 1) / 3.0) * np.tensordot(w, y, axes=(0, 0))


def _scenario(seed: int, bodies, *, gravity=False, samples=401, profiles=None) -> dict:
    rng = np.random.default_rng(seed)
    profiles = profiles or ("minimum-jerk", "constant-rate")
    d = ind.random_scenario(rng, *profiles, n_forces=len(bodies), gravity=gravity, samples=samples)
    for f, body in zip(d["maneuver"]["force"], bodies, strict=True):
        f["body"] = body
    return d


def _direct(sc: Scenario):
    """The maneuver through docking.phases.maneuver.integrate (not the engine)."""
    c = sc.solve_contact()
    M, m = float(sc.main.mass), float(sc.rendezvous.mass)
    mv = sc.maneuver
    return integrate(
        main_mass=M,
        main_inertia=sc.main.inertia,
        rendezvous_mass=m,
        rendezvous_inertia=sc.rendezvous.inertia,
        Omega0=c.Omega0,
        VC0=cmc_velocity(M, c.V0, m, c.v0),
        H0c=c.H0c,
        motion=sc.motion(),
        forces=mv.forces,
        gravity=mv.gravity,
        samples=mv.samples,
        rtol=mv.rtol,
        method=mv.method,
    )


# ------------------------------------------------------------ zero gains


def test_zero_gain_force_on_m_changes_nothing():
    d = _scenario(11, ["rendezvous", "rendezvous"], gravity=True, samples=21)
    for f in d["maneuver"]["force"]:
        f["k_attitude"] = f["k_rate"] = 0.0
    sc = Scenario.from_dict(d)
    got = _direct(sc)
    ref = integrate(
        **{
            "main_mass": float(sc.main.mass),
            "main_inertia": sc.main.inertia,
            "rendezvous_mass": float(sc.rendezvous.mass),
            "rendezvous_inertia": sc.rendezvous.inertia,
            "Omega0": (c := sc.solve_contact()).Omega0,
            "VC0": cmc_velocity(float(sc.main.mass), c.V0, float(sc.rendezvous.mass), c.v0),
            "H0c": c.H0c,
            "motion": sc.motion(),
            "gravity": sc.maneuver.gravity,
            "samples": sc.maneuver.samples,
        },
        forces=(),
        formulation="rates",  # what a force selects: the same integration, bit for bit
    )
    for name in ("Omega", "attitude", "VC", "hc", "mechanism_force", "mechanism_torque"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)
    assert not np.any(got.control_force)
    # and through the engine: the same as zero-gain forces on M
    on_main = copy.deepcopy(d)
    for f in on_main["maneuver"]["force"]:
        f["body"] = "main"
    a, b = simulate(sc).maneuver, simulate(Scenario.from_dict(on_main)).maneuver
    for name in ("Omega", "attitude", "VC", "hc", "mechanism_force", "mechanism_torque"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


# ------------------------------------------------------------ momentum


def _momentum_residuals(M: float, m: float, res) -> tuple[float, float]:
    """Relative residuals of the linear and angular momentum balances of the
    whole system over [0, T], from the sampled outputs: control_force and
    lever_arm (points of application from M's mass centre, main axes at t),
    the attitude, q, V^c and H^c (inertial)."""
    T = float(res.t[-1])
    A = np.array([ind.qmat(a) for a in res.attitude])  # main axes at t -> inertial
    F_t = res.control_force.sum(axis=1)  # main axes at t
    R_cmc = -m / (M + m) * res.q  # CMC -> M's mass centre
    points = R_cmc[:, None, :] + res.lever_arm  # from the CMC
    tau_t = np.cross(points, res.control_force).sum(axis=1)
    F_in = np.einsum("sij,sj->si", A, F_t)
    tau_in = np.einsum("sij,sj->si", A, tau_t)
    dV = res.VC[-1] - res.VC[0]
    dH = res.Hc[-1] - res.Hc[0]
    want_V = _simpson(F_in, T) / (M + m)
    want_H = _simpson(tau_in, T)
    # the forces do change the momenta (the check is not vacuous)
    assert np.linalg.norm(want_V) > 1e-4 * np.abs(res.VC).max()
    assert np.linalg.norm(want_H) > 1e-3 * np.abs(res.Hc).max()
    scale_V = _simpson(np.linalg.norm(F_in, axis=1), T) / (M + m)
    scale_H = _simpson(np.linalg.norm(tau_in, axis=1), T)
    return (
        float(np.linalg.norm(dV - want_V) / scale_V),
        float(np.linalg.norm(dH - want_H) / scale_H),
    )


@pytest.mark.parametrize(
    ("seed", "bodies"),
    [
        (1, ["rendezvous"]),
        (2, ["rendezvous", "main", "rendezvous"]),
        (3, ["main", "rendezvous"]),
    ],
)
def test_momentum_balances_with_forces_on_m(seed, bodies):
    d = _scenario(100 + seed, bodies, profiles=("minimum-jerk", "minimum-jerk"))
    sc = Scenario.from_dict(d)
    assert engine.supports(sc) and engine.structure(sc).bodies == tuple(bodies)
    via_engine, direct = simulate(sc).maneuver, _direct(sc)
    for res in (via_engine, direct):
        lin, ang = _momentum_residuals(float(sc.main.mass), float(sc.rendezvous.mass), res)
        assert lin < 1e-8 and ang < 1e-8, (lin, ang)
        # a force on m acts at q + C L (rendezvous axes -> main axes)
        for k, body in enumerate(bodies):
            L = np.asarray(d["maneuver"]["force"][k]["lever_arm"])
            want = res.q + res.C @ L if body == "rendezvous" else np.broadcast_to(L, res.q.shape)
            np.testing.assert_allclose(res.lever_arm[:, k], want, rtol=0, atol=1e-12)
    # the engine and the direct path are the same model
    scale = np.abs(direct.Omega).max()
    np.testing.assert_allclose(via_engine.Omega, direct.Omega, rtol=0, atol=1e-9 * scale)
    f_scale = np.abs(direct.mechanism_force).max()
    np.testing.assert_allclose(
        via_engine.mechanism_force, direct.mechanism_force, rtol=0, atol=1e-9 * f_scale
    )


def test_q_nu_form_with_large_relative_turn():
    """The (q, ν) form of the prescription (C(t) integrated) with m turning
    about 1.5 rad relative to M: the momentum balances hold, and m's force is
    Eq. (44) with θ_m = rotvec(C(0)ᵀ A_M C) and ω = Cᵀ(Ω + ν) (scipy)."""
    import casadi as ca
    from scipy.spatial.transform import Rotation

    from docking.phases.profiles import relative_motion

    rng = np.random.default_rng(21)
    C0 = ind.random_rotation(rng)
    rho, s0 = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
    q0, v = s0 - C0 @ rho, rng.uniform(-0.05, 0.05, 3)
    w0, w1 = rng.normal(size=3), rng.normal(size=3)
    T = 20.0
    scale = 1.5 / T / np.linalg.norm(w0 + 0.5 * w1)
    motion = relative_motion(
        duration=T,
        rendezvous_point=tuple(rho),
        main_point=tuple(s0),
        attitude=tuple(map(tuple, C0)),
        relative_position=lambda t: ca.DM(q0) + ca.DM(v) * t,
        relative_angular_velocity=lambda t: scale * (ca.DM(w0) + ca.DM(w1) * (t / T)),
    )
    M, m = 8000.0, 3000.0
    forces = [
        ControlForce(rng.uniform(-2, 2, 3), rng.normal(size=3), rng.normal(size=3), 40.0, 300.0,
                     body="rendezvous"),
        ControlForce(rng.uniform(-2, 2, 3), rng.normal(size=3), rng.normal(size=3), 80.0, 900.0),
    ]  # fmt: skip
    res = integrate(
        main_mass=M,
        main_inertia=ind.random_inertia(rng, 1.5 * M),
        rendezvous_mass=m,
        rendezvous_inertia=ind.random_inertia(rng, m),
        Omega0=rng.uniform(-0.01, 0.01, 3),
        VC0=np.zeros(3),
        H0c=np.zeros(3),
        motion=motion,
        forces=forces,
        samples=401,
    )
    turn = Rotation.from_matrix(res.C[-1] @ C0.T).magnitude()
    assert 1.0 < turn < 3.0
    lin, ang = _momentum_residuals(M, m, res)
    assert lin < 1e-8 and ang < 1e-8, (lin, ang)
    f = forces[0]
    A = np.array([ind.qmat(a) for a in res.attitude])
    theta_m = Rotation.from_matrix(np.einsum("ji,sjk,skl->sil", C0, A, res.C)).as_rotvec()
    omega = np.einsum("sji,sj->si", res.C, res.Omega + res.nu)
    mag = -(f.k_attitude * theta_m @ f.axis + f.k_rate * omega @ f.axis)
    want = np.einsum("sij,j->si", res.C, f.direction) * mag[:, None]
    np.testing.assert_allclose(
        res.control_force[:, 0], want, rtol=0, atol=1e-12 * np.abs(want).max()
    )


# ------------------------------------------------------------ a force moved to m


def test_force_on_held_m_is_the_same_force_on_m_as_on_M():
    """With m held (profiles "none": q and C constant) a force fixed in m is
    fixed in M too.  Given in rendezvous axes (d_m = C0ᵀ d, a_m = C0ᵀ a, its
    point L_m = C0ᵀ(L - q0)), it is the force on M at L, with m's θ_m = C0ᵀ θ
    and ω = C0ᵀ Ω in its magnitude: M's motion is the same, and the
    mechanism transmits it: f_M grows by the force f, n_M by its moment L x f."""
    rng = np.random.default_rng(7)
    d = ind.random_scenario(rng, "none", "none", n_forces=1, gravity=True, samples=41)
    sc = Scenario.from_dict(d)
    C0 = np.asarray(sc.rendezvous.attitude)
    q0 = np.asarray(sc.contact.main_point) - C0 @ np.asarray(sc.contact.rendezvous_point)
    f_main = d["maneuver"]["force"][0]
    L, dvec, a = (np.asarray(f_main[k], dtype=float) for k in ("lever_arm", "direction", "axis"))
    on_m = copy.deepcopy(d)
    on_m["maneuver"]["force"][0].update(
        body="rendezvous",
        lever_arm=(C0.T @ (L - q0)).tolist(),
        direction=(C0.T @ dvec).tolist(),
        axis=(C0.T @ a).tolist(),
    )
    A, B = simulate(sc).maneuver, simulate(Scenario.from_dict(on_m)).maneuver
    for name in ("Omega", "attitude", "VC", "hc", "control_force", "lever_arm"):
        want = getattr(A, name)
        tol = 1e-11 * max(np.abs(want).max(), 1e-300)
        np.testing.assert_allclose(getattr(B, name), want, rtol=0, atol=tol, err_msg=name)
    f = A.control_force[:, 0]
    assert np.abs(f).max() > 1e-3 * np.abs(A.mechanism_force).max()  # not vacuous
    scale = np.abs(A.mechanism_force).max() + np.abs(f).max()
    np.testing.assert_allclose(B.mechanism_force - A.mechanism_force, f, rtol=0, atol=1e-10 * scale)
    scale = np.abs(A.mechanism_torque).max() + np.abs(np.cross(L, f)).max()
    np.testing.assert_allclose(
        B.mechanism_torque - A.mechanism_torque, np.cross(L, f), rtol=0, atol=1e-10 * scale
    )


def test_stability_check_takes_m_forces_in_rendezvous_axes():
    """The closed-loop eigenvalues (m held at contact) of a force on m given
    in rendezvous axes equal those of the same force on M."""
    from docking.io.stability import closed_loop_eigenvalues

    rng = np.random.default_rng(8)
    d = ind.random_scenario(rng, "minimum-jerk", "constant-rate", n_forces=1, samples=5)
    d["maneuver"]["force"][0]["k_attitude"] *= -1  # an unstable law: a real growth rate
    sc = Scenario.from_dict(d)
    C0 = np.asarray(sc.rendezvous.attitude)
    q0 = np.asarray(sc.contact.main_point) - C0 @ np.asarray(sc.contact.rendezvous_point)
    f = d["maneuver"]["force"][0]
    on_m = copy.deepcopy(d)
    on_m["maneuver"]["force"][0].update(
        body="rendezvous",
        lever_arm=(C0.T @ (np.asarray(f["lever_arm"]) - q0)).tolist(),
        direction=(C0.T @ np.asarray(f["direction"])).tolist(),
        axis=(C0.T @ np.asarray(f["axis"])).tolist(),
    )
    a = np.sort_complex(closed_loop_eigenvalues(sc))
    b = np.sort_complex(closed_loop_eigenvalues(Scenario.from_dict(on_m)))
    assert np.abs(a).max() > 0
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * np.abs(a).max())


# ------------------------------------------------------------ sensitivities


def test_sensitivities_cover_the_gains_of_m_forces():
    from docking.studies.sensitivities import sensitivity

    d = _scenario(5, ["rendezvous", "main"], samples=21)
    sc = Scenario.from_dict(d)
    keys = ["maneuver.force[0].k_attitude", "maneuver.force[0].k_rate"]
    sens = sensitivity(sc, ["maneuver.Omega_T"], keys, compiled=False)
    for key in keys:
        k = int(key[len("maneuver.force[") :].split("]")[0])
        name = key.rsplit(".", 1)[1]
        x0 = d["maneuver"]["force"][k][name]
        h = 1e-4 * max(abs(x0), 1.0)
        vals = []
        for sign in (1, -1):
            dd = copy.deepcopy(d)
            dd["maneuver"]["force"][k][name] = x0 + sign * h
            vals.append(simulate(Scenario.from_dict(dd)).maneuver.Omega_T)
        fd = (vals[0] - vals[1]) / (2 * h)
        got = np.asarray(sens["maneuver.Omega_T"][key])
        assert np.abs(fd).max() > 0
        np.testing.assert_allclose(got, fd, rtol=0, atol=1e-5 * np.abs(fd).max(), err_msg=key)


# ------------------------------------------------------------ bad input


def test_unknown_body_is_an_error_naming_the_key():
    with pytest.raises(InputError, match=r"maneuver\.force\[2\]\.body"):
        ControlForce([0, 1, 0], [1, 0, 0], [0, 0, 1], body="other", name="maneuver.force[2]")
    with pytest.raises(InputError, match=r"^force\.body"):
        ControlForce([0, 1, 0], [1, 0, 0], [0, 0, 1], body="Main")
    d = _scenario(0, ["main"], samples=5)
    d["maneuver"]["force"][0]["body"] = "other"
    with pytest.raises(ScenarioError, match=r"maneuver\.force\[0\]\.body: must be one of"):
        Scenario.from_dict(d)
    d["maneuver"]["force"][0]["body"] = 1
    with pytest.raises(ScenarioError, match=r"maneuver\.force\[0\]\.body"):
        Scenario.from_dict(d)


def test_body_round_trips_through_the_scenario_dict():
    d = _scenario(0, ["rendezvous", "main"], samples=5)
    sc = Scenario.from_dict(d)
    assert [f.body for f in sc.maneuver.forces] == ["rendezvous", "main"]
    again = Scenario.from_dict(sc.to_dict())
    assert [f.body for f in again.maneuver.forces] == ["rendezvous", "main"]


def test_rendezvous_state_at_any_relative_angle():
    """θ_m from :func:`rendezvous_state` is the rotation vector of
    C(0)ᵀ A_M C (scipy) for relative turns up to π (every branch of the
    matrix -> quaternion conversion), and ω = Cᵀ(Ω + ν)."""
    import casadi as ca
    from scipy.spatial.transform import Rotation

    from docking.model.rotations import rotation_vector
    from docking.phases.forces import rendezvous_state

    quat, Om, nu = ca.SX.sym("quat", 4), ca.SX.sym("Omega", 3), ca.SX.sym("nu", 3)
    C, C0 = ca.SX.sym("C", 3, 3), ca.SX.sym("C0", 3, 3)
    quat_m, omega = rendezvous_state(quat, Om, C, nu, C0)
    fn = ca.Function("state", [quat, Om, C, nu, C0], [rotation_vector(quat_m), omega])
    rng = np.random.default_rng(4)
    for angle in [0.0, 1e-9, 0.3, 1.5, 2.2, 2.9, 3.1, np.pi - 1e-6]:
        for _ in range(4):
            C0_ = ind.random_rotation(rng)
            axis = rng.normal(size=3)
            delta = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
            qM = rng.normal(size=4) * [1, 0.05, 0.05, 0.05]  # M turned a little
            qM *= np.sign(qM[0]) / np.linalg.norm(qM)
            Om_, nu_ = rng.normal(size=3), rng.normal(size=3)
            theta, w = (np.asarray(a).ravel() for a in fn(qM, Om_, delta @ C0_, nu_, C0_))
            A_m0_A_m = C0_.T @ ind.qmat(qM) @ delta @ C0_
            want = Rotation.from_matrix(A_m0_A_m).as_rotvec()
            # scipy's angle is in [0, π]; θ_m's runs on past π with M's turn (as θ's)
            if np.linalg.norm(theta) < 3.1:
                np.testing.assert_allclose(theta, want, rtol=0, atol=1e-12)
            else:
                assert np.linalg.norm(theta) < 2 * np.pi
            np.testing.assert_allclose(
                Rotation.from_rotvec(theta).as_matrix(), A_m0_A_m, rtol=0, atol=1e-12
            )
            np.testing.assert_allclose(w, (delta @ C0_).T @ (Om_ + nu_), rtol=0, atol=1e-14)
