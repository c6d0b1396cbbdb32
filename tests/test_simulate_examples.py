"""The paper's examples run end to end through ``simulate`` on the built-ins.

The parameter values are read from the built-in scenario files (after checking
that the files encode the paper's geometry), and every result is compared with
the paper's printed closed form: Eqs. (40), (43), (46), (47), (48) for
Example 1 and (53), (56), (57), (59), (60) for Example 2 (docs/notation.md lists
them as confirmed by an independent solver).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from docking.io.scenario import Scenario, builtin_dict
from docking.phases.simulate import simulate

REL = 1e-9


def _rel(got, want, scale=None) -> float:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    s = np.max(np.abs(want)) if scale is None else scale
    return float(np.max(np.abs(got - want)) / s)


# ------------------------------------------------------------------ Example 1
def example_1_parameters(d: dict) -> dict:
    mn, rd, ct, mv, la = d["main"], d["rendezvous"], d["contact"], d["maneuver"], d["latch"]
    M, I = mn["mass"], mn["inertia"][2][2]
    a, b = ct["main_point"][0], -ct["main_point"][1]
    nu = ct["relative_velocity"][1]
    D = b - la["port_position"][1]
    # The file is the paper's Fig. 5: equal vehicles, P = [-a, b], p = [-a, -b], ...
    assert rd["mass"] == M and rd["inertia"] == mn["inertia"]
    assert ct["rendezvous_point"] == [a, b, 0.0] and la["port_position"][0] == a
    assert mn["velocity"] == rd["velocity"] and mn["angular_velocity"] == [0, 0, 0]
    assert la["main_point"] == [a, -D / 2, 0.0]  # P_L = [-a, D/2]
    assert math.isclose(mv["duration"], (2 * b - D) / nu, rel_tol=1e-15)  # Eq. (42)
    assert mv["translation"] == "constant-velocity" and mv["rotation"] == "none"
    return dict(M=M, I=I, a=a, b=b, D=D, nu=nu, lambda0=rd["angular_velocity"][2], T=mv["duration"])


@pytest.fixture(scope="module")
def example_1():
    d = builtin_dict("paper-example-1")
    return example_1_parameters(d), simulate("paper-example-1")


def test_example_1_maneuver_eq_40_and_43(example_1):
    p, res = example_1
    mv = res.maneuver
    M, I, b, D, nu = p["M"], p["I"], p["b"], p["D"], p["nu"]
    H0c = I * p["lambda0"]  # Eq. (40): H0^c = I lambda0
    Omega = H0c / (2 * I + (M / 2) * (2 * b - nu * mv.t) ** 2)  # Eq. (40)
    assert _rel(mv.Omega[:, 2], Omega) < REL
    assert np.all(np.abs(mv.Omega[:, 2] - Omega) <= REL * np.abs(Omega))  # every sample
    assert np.max(np.abs(mv.Omega[:, :2])) < 1e-15
    rg = math.sqrt(I / M)
    theta_T = H0c / (M * rg * nu) * math.atan(rg * (2 * b - D) / (2 * rg**2 + b * D))  # Eq. (43)
    assert abs(mv.rotation_vector[-1, 2] / theta_T - 1) < REL
    assert np.max(np.abs(mv.rotation_vector[:, :2])) < 1e-15


def test_example_1_latch_eq_47_and_48(example_1):
    p, res = example_1
    M, I, a, D, nu = p["M"], p["I"], p["a"], p["D"], p["nu"]
    H0c = I * p["lambda0"]
    OmegaC = H0c / (2 * I + M * D**2 / 2)  # Eq. (47)
    la = res.latch
    assert _rel(la.OmegaC_T, [0, 0, OmegaC]) < REL
    assert _rel(res.maneuver.Omega_T, [0, 0, OmegaC]) < REL  # "= Omega_T"
    scale = M * nu / 2
    assert _rel(la.impulse, [0, M * nu / 2, 0], scale) < REL  # Eq. (48)
    assert _rel(la.torque, [0, 0, -M * nu * a / 2], scale * a) < REL


def test_example_1_with_control_forces_eq_46():
    """Two forces parallel to M's longitudinal axis E1 (Eq. 44), a couple of lever L."""
    d = builtin_dict("paper-example-1")
    p = example_1_parameters(d)
    L, k_theta, k_Omega = 2.0, 125.0, 250.0
    d["maneuver"]["force"] = [
        {
            "lever_arm": [0, -L, 0],
            "direction": [1, 0, 0],
            "axis": [0, 0, 1],
            "k_attitude": k_theta,
            "k_rate": k_Omega,
        },
        {
            "lever_arm": [0, L, 0],
            "direction": [-1, 0, 0],
            "axis": [0, 0, 1],
            "k_attitude": k_theta,
            "k_rate": k_Omega,
        },
    ]
    res = simulate(Scenario.from_dict(d))
    M, I, b, nu = p["M"], p["I"], p["b"], p["nu"]
    K_theta, K_Omega = 2 * L * k_theta, 2 * L * k_Omega
    Omega0 = I * p["lambda0"] / (2 * (I + M * b**2))  # Eq. (37)

    def eq_46(t, y):  # I^c θ'' + [K_Ω - M ν (2b - ν t)] θ' + K_θ θ = 0
        Ic = 2 * I + (M / 2) * (2 * b - nu * t) ** 2
        return [y[1], -((K_Omega - M * nu * (2 * b - nu * t)) * y[1] + K_theta * y[0]) / Ic]

    t = res.maneuver.t
    sol = solve_ivp(
        eq_46, (0, t[-1]), [0.0, Omega0], t_eval=t, method="DOP853", rtol=1e-13, atol=1e-16
    )
    assert sol.success
    theta = res.maneuver.rotation_vector[:, 2]
    assert _rel(theta, sol.y[0]) < REL
    assert _rel(res.maneuver.Omega[:, 2], sol.y[1]) < REL
    # The forces are a couple about E3 of magnitude -(k_theta theta + k_Omega Omega) each.
    F = res.maneuver.control_force
    f = -(k_theta * sol.y[0] + k_Omega * sol.y[1])
    assert (
        _rel(F[:, 0, 0], f, np.max(np.abs(f))) < REL
        and _rel(F[:, 1, 0], -f, np.max(np.abs(f))) < REL
    )
    # The gains do reduce the attitude change of Eq. (43).
    assert abs(theta[-1]) < abs(simulate("paper-example-1").maneuver.rotation_vector[-1, 2])


# ------------------------------------------------------------------ Example 2
def example_2_parameters(d: dict) -> dict:
    mn, rd, ct, mv, la = d["main"], d["rendezvous"], d["contact"], d["maneuver"], d["latch"]
    att = rd["attitude"]
    assert att["axis"] == [0.0, 0.0, 1.0]
    delta0 = att["angle"]
    a, b = -ct["main_point"][0], ct["rendezvous_point"][0]
    assert ct["main_point"] == [-a, 0.0, 0.0] and ct["rendezvous_point"] == [b, 0.0, 0.0]
    U0 = mn["velocity"][0]
    u = np.array(rd["velocity"])
    u0 = float(np.linalg.norm(u))
    # u0 along m's longitudinal axis [cos delta0, sin delta0] (Eq. 49a)
    assert np.abs(u - u0 * np.array([math.cos(delta0), math.sin(delta0), 0])).max() < 1e-15
    mu0 = -ct["relative_angular_velocity"][2]
    assert math.isclose(mv["duration"], delta0 / mu0, rel_tol=1e-15)  # Eq. (54)
    assert mv["translation"] == "none" and mv["rotation"] == "constant-rate"
    assert la["main_point"] == ct["main_point"]  # P_L = [a, 0]: latch at the contact point
    assert np.allclose(la["relative_attitude"], np.eye(3))
    return dict(
        M=mn["mass"],
        I=mn["inertia"][2][2],
        m=rd["mass"],
        i=rd["inertia"][2][2],
        a=a,
        b=b,
        delta0=delta0,
        U0=U0,
        u0=u0,
        mu0=mu0,
        T=mv["duration"],
    )


@pytest.fixture(scope="module")
def example_2():
    p = example_2_parameters(builtin_dict("paper-example-2"))
    M, I, m, i, a, b = p["M"], p["I"], p["m"], p["i"], p["a"], p["b"]
    mu = m / (1 + m / M)
    p["mu"] = mu
    p["H0c"] = -mu * (a * p["u0"] + b * p["U0"]) * math.sin(p["delta0"])  # under (51b)
    p["Ic"] = lambda delta: I + i + mu * (a * a + b * b + 2 * a * b * np.cos(delta))  # under (53)
    p["ic"] = lambda delta: i + mu * b * (a * np.cos(delta) + b)
    return p, simulate("paper-example-2")


def test_example_2_maneuver_eq_53_and_56(example_2):
    p, res = example_2
    mv = res.maneuver
    delta = p["delta0"] - p["mu0"] * mv.t  # Eq. (52b)
    Omega = (p["ic"](delta) * p["mu0"] + p["H0c"]) / p["Ic"](delta)  # Eq. (53)
    assert np.all(np.abs(mv.Omega[:, 2] - Omega) <= REL * np.max(np.abs(Omega)))
    assert np.max(np.abs(mv.Omega[:, :2])) < 1e-15
    I, i, a, b, mu = p["I"], p["i"], p["a"], p["b"], p["mu"]
    I1 = math.sqrt((I + i) ** 2 + 2 * (I + i) * mu * (a * a + b * b) + mu**2 * (a * a - b * b) ** 2)
    I2 = i - I + mu * (b * b - a * a)
    ITc = p["Ic"](0.0)
    d0 = p["delta0"]
    theta_T = d0 / 2 + (1 / I1) * (2 * p["H0c"] / p["mu0"] + I2) * math.atan(
        I1 / ITc * math.tan(d0 / 2)
    )  # Eq. (56)
    assert abs(mv.rotation_vector[-1, 2] / theta_T - 1) < REL
    # m's relative attitude reached alignment (delta(T) = 0).
    assert np.abs(mv.C[-1] - np.eye(3)).max() < 1e-14


def test_example_2_latch_eq_57_59_60(example_2):
    p, res = example_2
    M, I, m, i, a, b, mu, mu0 = (p[k] for k in ("M", "I", "m", "i", "a", "b", "mu", "mu0"))
    ITc, iT = p["Ic"](0.0), p["ic"](0.0)
    Omega_T = (iT * mu0 + p["H0c"]) / ITc  # Eq. (59)
    assert _rel(res.maneuver.Omega_T, [0, 0, Omega_T]) < REL
    OmegaC = p["H0c"] / ITc  # Eq. (57)
    assert _rel(res.latch.OmegaC_T, [0, 0, OmegaC]) < REL
    IL = mu * (mu0 / ITc) * (b * I - a * i)  # Eq. (60)
    tau = -(mu0 / ITc) * (I * i + mu * (b * b * I + a * a * i))
    assert _rel(res.latch.impulse, [0, IL, 0], abs(IL)) < REL
    assert _rel(res.latch.torque, [0, 0, tau]) < REL


# ------------------------------------------------------------------ all built-ins
@pytest.mark.parametrize("name", ["paper-example-1", "paper-example-2", "idss-3d"])
def test_builtin_output_is_json_ready_and_conserves_momentum(name):
    res = simulate(name)
    d = res.to_dict()
    json.dumps(d, allow_nan=False)
    assert set(d) == {"contact", "maneuver", "latch", "peaks", "limits", "meta"}
    assert set(d["maneuver"]) == {
        "t",
        "Omega",
        "attitude",
        "rotation_vector",
        "control_force",
        "mechanism_force",
        "mechanism_torque",
        "Omega_T",
        "VC_T",
        "port_force",
        "port_moment",
    }
    assert set(d["latch"]) == {
        "OmegaC_T",
        "V_T",
        "U_T",
        "impulse",
        "torque",
        "energy_loss",
        "port_impulse",
        "port_torque",
    }
    assert len(d["maneuver"]["t"]) == 201
    sc = res.scenario
    mv, la = res.maneuver, res.latch
    M, m = float(sc.main.mass), float(sc.rendezvous.mass)
    # Eq. (17): no forces, so h^c is constant in inertial axes and equals H0^c of contact.
    assert _rel(mv.Hc, np.broadcast_to(res.contact.H0c, mv.Hc.shape)) < 1e-10
    # Across the latch: linear momentum and angular momentum about the CMC (Eqs. 26, 29).
    q, qdot_T = mv.q[-1], la.qdot_T
    v_T = la.V_T + qdot_T
    u_T = la.U_T + np.cross(la.OmegaC_T, q)
    p_before, p_after = M * la.V_T + m * v_T, M * la.U_T + m * u_T
    assert _rel(p_after, p_before, np.linalg.norm(p_before) + m * np.linalg.norm(qdot_T)) < 1e-12
    C = mv.C[-1]
    J = (
        sc.main.inertia
        + C @ sc.rendezvous.inertia @ C.T
        + M * m / (M + m) * (q @ q * np.eye(3) - np.outer(q, q))
    )
    assert _rel(J @ la.OmegaC_T, mv.hc[-1]) < 1e-12
    # The latch dissipates energy (never creates it).
    assert la.energy_loss > -1e-9 * np.abs(la.HcT).max()


def test_idss_minimum_jerk_latch_carries_no_load():
    """Minimum-jerk profiles end with zero relative rates: the latch is trivial."""
    res = simulate("idss-3d")
    m = float(res.scenario.rendezvous.mass)
    assert np.abs(res.latch.impulse).max() < 1e-9 * m * 0.1
    assert np.abs(res.latch.torque).max() < 1e-9 * m * 0.1 * 10
    assert _rel(res.latch.OmegaC_T, res.maneuver.Omega_T) < 1e-12
    # while the contact itself did carry the capture impulse
    assert np.linalg.norm(res.contact.impulse) > 0.01 * m * 0.08
