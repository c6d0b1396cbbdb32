"""Bézier (Bernstein) profiles: exact reproduction of the cubic Hermite and of
minimum jerk, degree elevation, scenario syntax and its errors, and the engine
path (``simulate``) against the built-in profiles."""

from __future__ import annotations

import copy
import math

import casadi as ca
import numpy as np
import pytest

import independent as ind
from docking import InputError, Scenario, simulate
from docking.io.cli import main
from docking.io.scenario import builtin, builtin_dict
from docking.model import rotations as rot
from docking.phases import bezier as bz
from docking.phases import profiles as pf

NAMES = ("s", "sdot", "C", "q", "qdot_rel", "qddot_rel", "nu", "nudot")


def _assert_same(a: pf.Motion, b: pf.Motion, T: float, tol: float = 1e-12) -> None:
    for t in np.linspace(0.0, T, 9):
        x, y = a.at(t), b.at(t)
        for name in NAMES:
            scale = max(1.0, float(np.abs(y[name]).max()))
            assert np.abs(x[name] - y[name]).max() < tol * scale, (name, t)


def _rodrigues_np(axis, angle):
    return rot.axis_angle_matrix(axis, angle)


def test_degree_3_is_the_cubic_hermite():
    rng = np.random.default_rng(7)
    T = 17.0
    s0, sT = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
    v0, v1 = rng.uniform(-0.1, 0.1, 3), rng.uniform(-0.1, 0.1, 3)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    Phi, w0, w1 = 0.7, 0.02, -0.03
    C0 = ind.random_rotation(rng)
    rho = rng.uniform(-2, 2, 3)

    def hermite(tau, p0, p1, m0, m1):  # the Hermite basis, independent of Bernstein's
        return (
            (2 * tau**3 - 3 * tau**2 + 1) * p0
            + (tau**3 - 2 * tau**2 + tau) * m0
            + (-2 * tau**3 + 3 * tau**2) * p1
            + (tau**3 - tau**2) * m1
        )

    def s_user(t):
        tau = t / T
        return ca.vertcat(*[hermite(tau, s0[k], sT[k], T * v0[k], T * v1[k]) for k in range(3)])

    def C_user(t):
        phi = hermite(t / T, 0.0, Phi, T * w0, T * w1)
        return rot.axis_angle_matrix(ca.SX(axis), phi) @ ca.SX(C0)

    kw = dict(duration=T, rendezvous_point=rho, main_point=s0, attitude=C0)
    user = pf.motion(**kw, translation=s_user, rotation=C_user)
    CT = _rodrigues_np(axis, Phi) @ C0
    bez = pf.motion(
        **kw,
        translation=pf.Bezier([s0, s0 + T * v0 / 3, sT - T * v1 / 3, sT]),
        rotation=pf.Bezier([0.0, T * w0 / 3, Phi - T * w1 / 3, Phi], axis),
        port_position=sT,
        relative_attitude=CT,
    )
    _assert_same(bez, user, T)
    start, end = bez.at(0.0), bez.at(T)
    assert np.allclose(start["sdot"], v0, atol=1e-14) and np.allclose(end["sdot"], v1, atol=1e-14)
    assert np.allclose(start["nu"], w0 * axis, atol=1e-14)


@pytest.mark.parametrize("seed", [1, 2])
def test_degree_5_is_minimum_jerk(seed):
    rng = np.random.default_rng(seed)
    T = rng.uniform(5, 60)
    C0 = ind.random_rotation(rng)
    CT = ind.random_rotation(rng, 2.0) @ C0
    s0 = rng.uniform(-3, 3, 3)
    sT = s0 + rng.uniform(-1, 1, 3)
    kw = dict(
        duration=T,
        rendezvous_point=rng.uniform(-2, 2, 3),
        main_point=s0,
        attitude=C0,
        port_position=sT,
        relative_attitude=CT,
    )
    # 10τ³ - 15τ⁴ + 6τ⁵ = B_3^5 + B_4^5 + B_5^5 (expand the Bernstein basis).
    f = np.array([0, 0, 0, 1, 1, 1.0])
    axis, angle = rot.axis_angle(CT @ C0.T)
    mj = pf.motion(**kw, translation="minimum-jerk", rotation="minimum-jerk")
    bez = pf.motion(
        **kw, translation=pf.Bezier(s0 + np.outer(f, sT - s0)), rotation=pf.Bezier(angle * f)
    )
    _assert_same(bez, mj, T)


def test_degree_elevation_keeps_the_curve():
    rng = np.random.default_rng(3)
    P = rng.normal(size=(4, 3))
    Q = bz.elevate(P, 9)
    tau = np.linspace(0, 1, 33)
    a = sum(b[:, None] * p for b, p in zip(bz.bernstein(3, tau), P, strict=True))
    b = sum(c[:, None] * q for c, q in zip(bz.bernstein(9, tau), Q, strict=True))
    assert np.abs(a - b).max() < 1e-13
    # A built-in blend's coefficients are the blend itself in the Bernstein basis.
    for kind in ("constant-velocity", "minimum-jerk"):
        c = bz.bezier_blend_points(kind, 8)
        val = sum(bb * cc for bb, cc in zip(bz.bernstein(8, tau), c, strict=True))
        assert np.abs(val - pf.blend(kind, tau)).max() < 1e-13


def _idss_bezier(degree: int = 5) -> dict:
    d = builtin_dict("idss-3d")
    sc = builtin("idss-3d")
    s0 = np.array(d["contact"]["main_point"])
    sT = np.array(d["latch"]["port_position"])
    f = bz.elevate(np.array([0, 0, 0, 1, 1, 1.0]), degree)
    _, angle = rot.axis_angle(sc.latch.relative_attitude @ sc.rendezvous.attitude.T)
    d["maneuver"]["translation"] = {
        "kind": "bezier",
        "points": (s0 + np.outer(f, sT - s0)).tolist(),
    }
    d["maneuver"]["rotation"] = {"kind": "bezier", "points": (angle * f).tolist()}
    return d


def test_simulate_bezier_scenario_equals_minimum_jerk():
    a = simulate("idss-3d")
    b = simulate(Scenario.from_dict(_idss_bezier(7), name="bez"))
    for name in ("Omega", "mechanism_force", "mechanism_torque", "rotation_vector"):
        x, y = getattr(b.maneuver, name), getattr(a.maneuver, name)
        assert np.abs(x - y).max() < 1e-9 * np.abs(y).max(), name
    assert np.abs(b.contact.impulse - a.contact.impulse).max() < 1e-9
    assert np.abs(b.latch.OmegaC_T - a.latch.OmegaC_T).max() < 1e-12


def test_scenario_files_take_bezier_profiles(tmp_path, capsys):
    from docking.io.toml_writer import dumps_toml

    path = tmp_path / "bez.toml"
    path.write_text(dumps_toml(_idss_bezier()))
    assert main(["check", str(path)]) == 0
    assert main(["run", str(path)]) == 0
    assert main(["show", str(path)]) == 0
    out = capsys.readouterr().out
    assert 'kind = "bezier"' in out


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (
            lambda d: d["maneuver"]["translation"]["points"][0].__setitem__(0, 9.0),
            "maneuver.translation.points",
        ),
        (
            lambda d: d["maneuver"]["translation"]["points"][-1].__setitem__(0, 1.0),
            "latch.port_position",
        ),
        (
            lambda d: d["maneuver"]["rotation"]["points"].__setitem__(0, 0.1),
            "maneuver.rotation.points",
        ),
        (
            lambda d: d["maneuver"]["rotation"]["points"].__setitem__(-1, 0.5),
            "maneuver.rotation.points",
        ),
        (
            lambda d: d["maneuver"]["rotation"].__setitem__("axis", [1, 0, 0]),
            "latch.relative_attitude",
        ),
        (
            lambda d: d["maneuver"]["translation"].__setitem__("kind", "spline"),
            "maneuver.translation.kind",
        ),
        (
            lambda d: d["maneuver"]["translation"].__setitem__("axis", [0, 0, 1]),
            "maneuver.translation.axis",
        ),
        (
            lambda d: d["maneuver"]["translation"].__setitem__("points", [[0, 0]]),
            "maneuver.translation.points",
        ),
        (
            lambda d: d["maneuver"]["rotation"].__setitem__("points", [0.0]),
            "maneuver.rotation.points",
        ),
        (lambda d: d["maneuver"]["rotation"].pop("points"), "maneuver.rotation.points"),
    ],
)
def test_bad_bezier_tables_name_the_key(edit, field):
    d = copy.deepcopy(_idss_bezier())
    edit(d)
    errors = Scenario.validate(d)
    assert errors, "accepted a bad Bezier table"
    assert errors[0].field == field, errors


def test_bezier_api_errors():
    with pytest.raises(InputError, match="points"):
        pf.Bezier([[0, 0, math.nan], [1, 1, 1]])
    with pytest.raises(InputError, match="degree 1 to"):
        pf.Bezier([[0, 0, 0]])
    with pytest.raises(InputError, match="axis"):
        pf.Bezier([0.0, 1.0], axis=[0, 0, 0])
    assert pf.Bezier(np.zeros((8, 3))).kind == "bezier-7"
