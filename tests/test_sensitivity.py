"""Exact sensitivities (docking.sensitivity) against central finite differences of
the independent two-body formulation (independent/__init__.py).

The AD derivatives go through the engine (generated closed forms, the integrator's
sensitivity equations); the reference differentiates a formulation that shares
nothing with it but the scenario's numbers.  Every Jacobian block (output key x
input key) is compared along a random direction of the input (a central
difference of the independent formulation along it), within 1e-6 of the block's
largest entry; ``DOCKING_SLOW_TESTS=1`` compares every column instead.
"""

from __future__ import annotations

import copy
import dataclasses
import os

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import independent as ind
from docking import InputError
from docking.engine import api as engine
from docking.io.scenario import Scenario, builtin_dict
from docking.studies import derivatives as dv
from docking.studies import sensitivities as sn

SLOW = os.environ.get("DOCKING_SLOW_TESTS") == "1"
TOL = 1e-6
STEP = 1e-3

OUTPUTS = [
    "contact.V0",
    "contact.v0",
    "contact.Omega0",
    "contact.omega0",
    "contact.impulse",
    "contact.torque",
    "contact.energy_loss",
    "contact.H0c",
    "maneuver.Omega_T",
    "maneuver.VC_T",
    "maneuver.theta_T",
    "latch.OmegaC_T",
    "latch.V_T",
    "latch.U_T",
    "latch.impulse",
    "latch.torque",
    "latch.energy_loss",
]


# ---------------------------------------------------------------- the reference
def _kinetic(M, V, I, Om, m, v, iM, om) -> float:
    return 0.5 * (M * V @ V + Om @ I @ Om + m * v @ v + om @ iM @ om)


def independent_outputs(d: dict) -> dict[str, np.ndarray]:
    """Every output key of the independent formulation for scenario dict ``d``."""
    s = ind.from_scenario(d)
    r = ind.simulate(s, samples=2, rtol=1e-13, atol=1e-16)
    M, m, I, i, C0 = s["M"], s["m"], s["I"], s["i"], s["C0"]
    iM = C0 @ i @ C0.T
    c = r["contact"]
    out = {f"contact.{k}": np.asarray(v) for k, v in c.items()}
    # kinetic energies about the CMC (König), whose velocity the impulses do not change:
    # no cancellation of large translational energies
    Vc = (M * s["U0"] + m * s["u0"]) / (M + m)
    before = _kinetic(M, s["U0"] - Vc, I, s["Lambda0"], m, s["u0"] - Vc, iM, s["lambda0"])
    after = _kinetic(M, c["V0"] - Vc, I, c["Omega0"], m, c["v0"] - Vc, iM, c["omega0"])
    out["contact.energy_loss"] = np.asarray(before - after)
    q0 = s["main_point"] - C0 @ s["rho"]  # m's mass centre from M's
    R, rr = -m * q0 / (M + m), M * q0 / (M + m)  # from the CMC
    out["contact.H0c"] = (
        I @ c["Omega0"] + iM @ c["omega0"] + M * np.cross(R, c["V0"]) + m * np.cross(rr, c["v0"])
    )
    RM = ind.qmat(r["attitude"][-1])
    out["maneuver.Omega_T"] = r["Omega"][-1]
    out["maneuver.VC_T"] = RM.T @ r["VC"][-1]
    out["maneuver.theta_T"] = r["rotation_vector"][-1]
    la = r["latch"]
    for k in ("OmegaC_T", "U_T", "impulse", "torque"):
        out[f"latch.{k}"] = np.asarray(la[k])
    out["latch.V_T"] = r["V_T"]
    iT = r["C_T"] @ i @ r["C_T"].T
    Vc = (M * r["V_T"] + m * r["v_T"]) / (M + m)
    before = _kinetic(M, r["V_T"] - Vc, I, r["Omega"][-1], m, r["v_T"] - Vc, iT, r["omega_T"])
    Oc, U, u = la["OmegaC_T"], la["U_T"] - Vc, la["u_T"] - Vc
    after = 0.5 * (M * U @ U + m * u @ u + Oc @ (I + iT) @ Oc)
    out["latch.energy_loss"] = np.asarray(before - after)
    return out


def _perturbed(d: dict, key: str, direction: np.ndarray, h: float) -> dict:
    """``d`` with input ``key`` moved by h * direction (rotations: exp([h dir]x) C)."""
    e = copy.deepcopy(d)
    section, name = key.split(".", 1)
    if key.startswith("maneuver.force["):
        k, field = int(key[len("maneuver.force[")]), key.rsplit(".", 1)[1]
        tab = e["maneuver"]["force"][k]
    else:
        tab, field = e[section], name
    val = np.asarray(tab[field], dtype=float)
    if key in sn.ROTATIONS:
        R = Rotation.from_rotvec(h * direction).as_matrix()
        tab[field] = (R @ val).tolist()
    else:
        tab[field] = (val + h * direction.reshape(val.shape)).tolist()
    return e


def _direction(key: str, shape: tuple[int, ...], rng) -> np.ndarray:
    v = rng.normal(size=shape)
    if key.endswith("inertia"):
        v = 0.5 * (v + v.T)  # inertia tensors stay symmetric
    return v


def _step(key: str, d: dict) -> float:
    """A central-difference step: STEP of the input's scale (truncation error of
    the fourth-order stencil about STEP^4 of the derivative; the reference's
    integration noise, about 1e-10 of |y| in the latch loads, is divided by it)."""
    if key in sn.ROTATIONS:
        return STEP
    section, name = key.split(".", 1)
    if key.startswith("maneuver.force["):
        k, field = int(key[len("maneuver.force[")]), key.rsplit(".", 1)[1]
        val = d["maneuver"]["force"][k][field]
    else:
        val = d[section].get(name, d["contact"]["main_point"] if name == "port_position" else 0)
    scale = float(np.max(np.abs(np.asarray(val, dtype=float))))
    floors = {"velocity": 0.1, "angular_velocity": 0.01, "gravity": 1.0}
    return STEP * max(scale, floors.get(name, 1e-3))


def _fd(d: dict, key: str, v: np.ndarray) -> dict[str, np.ndarray]:
    """Central difference of fourth order, (-f(2h) + 8 f(h) - 8 f(-h) + f(-2h)) / 12h."""
    h = _step(key, d)
    f = {k: independent_outputs(_perturbed(d, key, v, k * h)) for k in (-2, -1, 1, 2)}
    return {o: (-f[2][o] + 8 * f[1][o] - 8 * f[-1][o] + f[-2][o]) / (12 * h) for o in f[1]}


def _check_block(J: np.ndarray, v: np.ndarray, fd: np.ndarray, what: str, floor=0.0) -> None:
    """|J v - FD| within TOL of the block's largest entry (times |v|_1); ``floor``
    (|y| / the input's scale) stands in for the scale of a block that vanishes."""
    in_axes = tuple(range(J.ndim - v.ndim, J.ndim))
    ad = np.tensordot(J, v, axes=(in_axes, tuple(range(v.ndim))))
    scale = max(np.max(np.abs(J)), floor) * np.sum(np.abs(v))
    err = np.max(np.abs(ad - fd))
    assert err <= TOL * max(scale, 1e-300) or err < 1e-13, (
        f"{what}: AD {ad} vs FD {fd} (error {err:.3g}, block scale {scale:.3g})"
    )


def _random_dict(seed: int, translation: str, rotation: str) -> dict:
    rng = np.random.default_rng(seed)
    d = ind.random_scenario(rng, translation, rotation, n_forces=2, gravity=True, samples=21)
    d["maneuver"]["rtol"] = 1e-12
    return d


CASES = [
    (2024, "constant-velocity", "constant-rate"),
    (8, "minimum-jerk", "constant-rate"),
]


@pytest.mark.parametrize("seed, translation, rotation", CASES)
def test_every_block_matches_independent_fd(seed, translation, rotation):
    d = _random_dict(seed, translation, rotation)
    sc = Scenario.from_dict(d)
    wrt = sn.input_keys(sc)
    assert "rendezvous.attitude" in wrt and "maneuver.force[1].lever_arm" in wrt
    sens = sn.sensitivity(sc, OUTPUTS, wrt, compiled=False)
    base = independent_outputs(d)
    # the nominal values agree too (the derivatives are of the same function)
    for o in OUTPUTS:
        scale = max(np.max(np.abs(base[o])), 1e-300)
        assert np.max(np.abs(sens.nominal[o] - base[o])) <= 1e-7 * scale, o
    # a latch that carries loads, gravity and forces: the derivatives are not trivial
    assert np.linalg.norm(base["latch.impulse"]) > 1e-3
    rng = np.random.default_rng(seed + 1)
    for key in wrt:
        shape = sens.inputs[key].shape
        dirs = (
            [np.eye(int(np.prod(shape)))[j].reshape(shape) for j in range(int(np.prod(shape)))]
            if SLOW
            else [_direction(key, shape, rng)]
        )
        for v in dirs:
            if key.endswith("inertia"):
                v = 0.5 * (v + v.T)
            fd = _fd(d, key, v)
            x_scale = _step(key, d) / STEP
            for o in OUTPUTS:
                floor = np.max(np.abs(base[o])) / x_scale
                _check_block(sens[o][key], v, fd[o], f"d {o} / d {key}", floor)


def test_contact_only_inputs_match_independent():
    """Without a maneuver the prescriptions q̇_c and ν0 are inputs (every column)."""
    rng = np.random.default_rng(5)
    d = _random_dict(5, "constant-velocity", "constant-rate")
    del d["maneuver"], d["latch"]
    d["contact"]["relative_velocity"] = rng.uniform(-0.1, 0.1, 3).tolist()
    d["contact"]["relative_angular_velocity"] = rng.uniform(-0.02, 0.02, 3).tolist()
    sc = Scenario.from_dict(d)
    outs = [k for k in OUTPUTS if k.startswith("contact.") and k not in ("contact.H0c",)]
    sens = sn.sensitivity(
        sc,
        outs,
        ["contact.relative_velocity", "contact.relative_angular_velocity", "rendezvous.attitude"],
        compiled=False,
    )

    def solve(e):
        s = Scenario.from_dict(e)
        C0 = s.rendezvous.attitude
        return ind.solve_contact(
            s.main.mass, s.main.inertia, s.rendezvous.mass, s.rendezvous.inertia, C0,
            s.main.velocity, s.main.angular_velocity, s.rendezvous.velocity,
            s.rendezvous.angular_velocity, s.contact.main_point, s.contact.rendezvous_point,
            s.contact.relative_velocity, s.contact.relative_angular_velocity,
        )  # fmt: skip

    h = 1e-6
    for key in (
        "contact.relative_velocity",
        "contact.relative_angular_velocity",
        "rendezvous.attitude",
    ):
        for j in range(3):
            v = np.eye(3)[j]
            hh = h if key not in sn.ROTATIONS else 1e-5
            a, b = solve(_perturbed(d, key, v, hh)), solve(_perturbed(d, key, v, -hh))
            for o in outs:
                name = o.split(".")[1]
                if name == "energy_loss":
                    continue
                fd = (np.asarray(a[name]) - np.asarray(b[name])) / (2 * hh)
                _check_block(sens[o][key], v, fd, f"d {o} / d {key}")


def _end_structure(sc: Scenario) -> engine.Structure:
    return dataclasses.replace(engine.structure(sc), samples=2)


def test_engine_cut_at_its_integrator_is_the_engine():
    """engine.split: post(p, P, integrate(x0, P)) with (x0, P) = pre(p), integrated
    from the split's own right-hand side and options, is the engine's output."""
    sc = Scenario.from_dict(_random_dict(3, "minimum-jerk", "constant-rate"))
    st = _end_structure(sc)
    cut = engine.split(st)
    p = engine.pack(sc, st)
    x0, P = cut.pre(p)
    tau, x, Ps = ca.SX.sym("tau"), ca.SX.sym("x", x0.numel()), ca.SX.sym("P", P.numel())
    dae = {"t": tau, "x": x, "p": Ps, "ode": cut.ode(tau, x, Ps)}
    integ = ca.integrator("check", st.method, dae, 0.0, [0.0, 1.0], cut.options)
    got = cut.post(p, P, integ(x0=x0, p=P)["xf"])
    want = engine.function(st)(p)
    for name, a, b in zip(engine.output_names(st), got, want, strict=True):
        a, b = np.asarray(a), np.asarray(b)
        assert np.allclose(a, b, rtol=0, atol=1e-12 * max(np.max(np.abs(b)), 1e-300)), name


def test_variational_jacobian_matches_casadi_generic_derivative():
    """The sensitivity equations of sensitivity() (the adjoint here: 7 entries of
    x(T) read, 8 input directions) against CasADi's own forward derivative of the
    whole engine graph, integrator node included: two AD paths."""
    sc = Scenario.from_dict(_random_dict(11, "constant-velocity", "constant-rate"))
    st = _end_structure(sc)
    outs = ["latch.torque", "maneuver.Omega_T", "maneuver.theta_T", "contact.impulse"]
    wrt = ["main.mass", "rendezvous.attitude", "contact.main_point", "maneuver.force[0].k_rate"]
    # at the scenario's own tolerance: the same integration, two derivatives of it
    sens = sn.sensitivity(sc, outs, wrt, rtol=sc.maneuver.rtol, compiled=False)
    p = ca.MX.sym("p", engine.size(st))
    res = engine.function(st).call({"p": p})
    for o in outs:
        desc = sn.describe(o)
        e = res[desc.engine_name]
        e = e[:, -1] if desc.last_column else ca.vec(e)
        J = np.asarray(ca.Function("J", [p], [ca.jacobian(e, p)])(engine.pack(sc, st)))
        for k in wrt:
            t = sn.tangent(sc, k)
            want = (J @ t.D).reshape(desc.shape + t.shape)
            got = sens[o][k]
            assert np.max(np.abs(got - want)) <= 1e-8 * max(np.max(np.abs(want)), 1e-300), (o, k)


def test_adjoint_grid_too_coarse_falls_back_to_forward_equations(monkeypatch):
    """Two formulations of the maneuver's derivative: the adjoint on a fixed grid
    (where fewer entries of x(T) are read than there are input directions) and
    the forward variational equations under error control.  On a grid too
    coarse (4 intervals instead of 96) the adjoint's Richardson estimate exceeds
    the tolerance and the forward equations answer instead: both results agree
    within 2 rtol of every block's largest entry."""
    sc = Scenario.from_dict(_random_dict(2024, "constant-velocity", "constant-rate"))
    outs = ["maneuver.Omega_T", "latch.torque", "contact.impulse"]
    wrt = sn.input_keys(sc)
    adjoint = sn.sensitivity(sc, outs, wrt, compiled=False)
    monkeypatch.setattr(dv, "_ADJOINT_INTERVALS", 4)
    forward = sn.sensitivity(sc, outs, wrt, compiled=False)
    for o in outs:
        for k in wrt:
            a, b = adjoint[o][k], forward[o][k]
            bound = 2 * adjoint.rtol * max(np.max(np.abs(b)), 1e-300)
            assert np.max(np.abs(a - b)) <= bound, (o, k)


def test_symmetric_inertia_gradient():
    """The inertia block is the symmetric gradient: dy = sum G_jk dI_jk for symmetric dI."""
    sens = sn.sensitivity("paper-example-2", ["latch.torque"], ["main.inertia"], compiled=False)
    G = sens["latch.torque"]["main.inertia"]
    assert np.allclose(G, np.swapaxes(G, -1, -2), rtol=0, atol=1e-12 * np.max(np.abs(G)))


@pytest.mark.parametrize(
    "key, words",
    [
        ("maneuver.translation", "structural"),
        ("contact.model", "structural"),
        ("maneuver.samples", "structural"),
        ("maneuver.force[0].direction", "unit vectors"),
        ("contact.relative_velocity", "implied by the maneuver"),
        ("main.attitude", "not a differentiable input"),
    ],
)
def test_non_differentiable_inputs_raise(key, words):
    d = _random_dict(3, "constant-velocity", "constant-rate")
    with pytest.raises(InputError, match=words) as exc:
        sn.sensitivity(d, ["latch.torque"], [key], compiled=False)
    assert exc.value.field == key


@pytest.mark.parametrize(
    "key, words",
    [
        ("maneuver.peak_mechanism_force", "maximum over time"),
        ("peak_mechanism_torque", "maximum over time"),
        ("maneuver.Omega", "time history"),
        ("latch.nothing", "not a differentiable output"),
    ],
)
def test_non_differentiable_outputs_raise(key, words):
    with pytest.raises(InputError, match=words) as exc:
        sn.sensitivity("idss-3d", [key], ["main.mass"], compiled=False)
    assert exc.value.field == key


def test_missing_phase_raises():
    d = builtin_dict("idss-3d")
    del d["latch"]
    with pytest.raises(InputError, match="no \\[latch\\]"):
        sn.sensitivity(d, ["latch.torque"], ["main.mass"], compiled=False)


def test_sensitivity_tolerance_keeps_values_and_bounds_the_derivatives():
    """At the default sensitivity tolerance (README: "Sensitivities"), the values
    are the engine's at maneuver.rtol and every block is within 2 rtol of its
    largest entry of the run at the scenario's own tolerance (measured: <= 0.01
    rtol on random scenarios, 0.32 rtol on the benchmark)."""
    sc = Scenario.from_dict(_random_dict(5, "constant-velocity", "constant-rate"))
    tol = sn.sensitivity_rtol(sc)
    assert tol == sn.SENSITIVITY_RTOL > sc.maneuver.rtol
    wrt = sn.input_keys(sc)
    loose = sn.sensitivity(sc, OUTPUTS, wrt, compiled=False)
    full = sn.sensitivity(sc, OUTPUTS, wrt, rtol=sc.maneuver.rtol, compiled=False)
    st = _end_structure(sc)
    res = engine.function(st).call({"p": engine.pack(sc, st)})
    for o in OUTPUTS:
        desc = sn.describe(o)
        e = np.asarray(res[desc.engine_name])
        want = (e[:, -1] if desc.last_column else e.reshape(-1, order="F")).reshape(desc.shape)
        scale = max(np.max(np.abs(want)), 1e-300)
        assert np.max(np.abs(loose.nominal[o] - want)) <= 1e-12 * scale, o
        for k in wrt:
            J, ref = loose[o][k], full[o][k]
            bound = 2 * tol * max(np.max(np.abs(ref)), 1e-300)
            assert np.max(np.abs(J - ref)) <= bound, (o, k)
    # ... and a tolerance looser still shows that it is the derivatives' tolerance
    looser = sn.sensitivity(sc, ["latch.V_T"], ["rendezvous.mass"], rtol=1e-4, compiled=False)
    a, b = looser["latch.V_T"]["rendezvous.mass"], full["latch.V_T"]["rendezvous.mass"]
    assert not np.allclose(a, b, rtol=1e-9, atol=0)
    assert np.allclose(looser.nominal["latch.V_T"], full.nominal["latch.V_T"], rtol=1e-12, atol=0)


@pytest.mark.parametrize(
    "bad", [0.0, -1e-8, 1e-2, 1e-16, float("nan"), float("inf"), "1e-8", True, [1e-8]]
)
def test_bad_sensitivity_tolerance_raises(bad):
    with pytest.raises(InputError, match="^rtol: "):
        sn.sensitivity("idss-3d", ["latch.torque"], ["main.mass"], rtol=bad, compiled=False)
