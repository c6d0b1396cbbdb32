"""Prescribed relative motion: kinematic identities of the profiles and user paths.

Every derived quantity (q, q̇', q̈', ν, ν̇) is compared with closed forms
differentiated by hand in ``independent/__init__.py``; the profiles' defining
properties (end points, fixed rotation axis, zero end rates of minimum-jerk)
are checked directly.
"""

from __future__ import annotations

import itertools
import math

import casadi as ca
import numpy as np
import pytest

import independent as ind
from docking import InputError
from docking.model.rotations import (
    axis_angle,
    axis_angle_matrix,
    matrix_to_quaternion,
    rotation_vector,
    rotation_vector_np,
)
from docking.phases.profiles import (
    ROTATIONS,
    TRANSLATIONS,
    motion,
    relative_motion,
)

# "from-contact" needs the contact's start rates: tests/test_report.py covers it.
PAIRS = [
    (a, b) for a, b in itertools.product(TRANSLATIONS, ROTATIONS) if "from-contact" not in (a, b)
]


def _case(rng, translation, rotation):
    C0 = ind.random_rotation(rng)
    CT = C0 if rotation == "none" else ind.random_rotation(rng, 2.5) @ C0
    s0 = rng.uniform(-3, 3, 3)
    sT = s0 if translation == "none" else s0 + rng.uniform(-1, 1, 3)
    return dict(
        duration=rng.uniform(2, 50),
        rendezvous_point=rng.uniform(-2, 2, 3),
        main_point=s0,
        attitude=C0,
        translation=translation,
        rotation=rotation,
        port_position=sT,
        relative_attitude=CT,
    )


@pytest.mark.parametrize(("translation", "rotation"), PAIRS)
def test_profiles_match_hand_derivatives(translation, rotation):
    rng = np.random.default_rng(100 + PAIRS.index((translation, rotation)))
    kw = _case(rng, translation, rotation)
    mo = motion(**kw)
    ref = ind.Prescribed(
        kw["duration"],
        kw["rendezvous_point"],
        kw["main_point"],
        kw["port_position"],
        kw["attitude"],
        kw["relative_attitude"],
        translation,
        rotation,
    )
    T = kw["duration"]
    for t in np.linspace(0, T, 7):
        got, want = mo.at(t), ref.at(t)
        for name, wname in (
            ("s", "s"),
            ("sdot", "sdot"),
            ("C", "C"),
            ("q", "q"),
            ("qdot_rel", "qdot"),
            ("qddot_rel", "qddot"),
            ("nu", "nu"),
            ("nudot", "nudot"),
        ):
            scale = max(1.0, np.abs(want[wname]).max())
            assert np.abs(got[name] - want[wname]).max() < 1e-12 * scale, (name, t)


@pytest.mark.parametrize(("translation", "rotation"), PAIRS)
def test_profile_end_points_axis_and_rates(translation, rotation):
    rng = np.random.default_rng(7 + PAIRS.index((translation, rotation)))
    kw = _case(rng, translation, rotation)
    mo = motion(**kw)
    T = kw["duration"]
    a, b = mo.at(0.0), mo.at(T)
    assert np.allclose(a["s"], kw["main_point"], rtol=0, atol=1e-13)
    assert np.allclose(b["s"], kw["port_position"], rtol=0, atol=1e-12)
    assert np.allclose(a["C"], kw["attitude"], rtol=0, atol=1e-13)
    assert np.allclose(b["C"], kw["relative_attitude"], rtol=0, atol=1e-12)
    axis, angle = axis_angle(kw["relative_attitude"] @ kw["attitude"].T)
    for t in np.linspace(0, T, 9):
        x = mo.at(t)
        C = x["C"]
        assert np.abs(C @ C.T - np.eye(3)).max() < 1e-14
        # The rotation from C(0) is about the fixed axis of C(T) C(0)^T ...
        if angle > 0 and t > 0:
            k, _ = axis_angle(C @ kw["attitude"].T)
            assert np.abs(k - axis).max() < 1e-10
            # ... so nu is along that axis.
            assert np.linalg.norm(np.cross(x["nu"], axis)) < 1e-14
        # Contact prescription identity: sdot = q̇' - nu x p, p = -C rho.
        p = -C @ kw["rendezvous_point"]
        assert np.abs(x["sdot"] - (x["qdot_rel"] - np.cross(x["nu"], p))).max() < 1e-14
    span = (kw["port_position"] - kw["main_point"]) / T
    if translation == "minimum-jerk":
        for x in (a, b):
            assert np.abs(x["sdot"]).max() < 1e-15
            if rotation == "none":  # then q̈' = s̈: zero end acceleration too
                assert np.abs(x["qddot_rel"]).max() < 1e-15
    if translation == "constant-velocity":
        for t in (0.0, T / 3, T):
            assert np.abs(mo.at(t)["sdot"] - span).max() < 1e-14
    if rotation == "minimum-jerk":
        for x in (a, b):
            assert np.abs(x["nu"]).max() < 1e-15
            assert np.abs(x["nudot"]).max() < 1e-15
    if rotation == "constant-rate":
        for t in (0.0, T / 2, T):
            x = mo.at(t)
            assert np.abs(x["nu"] - axis * angle / T).max() < 1e-14
            assert np.abs(x["nudot"]).max() < 1e-15


def test_user_functions_are_differentiated_exactly():
    rng = np.random.default_rng(3)
    s0, rho, C0 = rng.uniform(-2, 2, 3), rng.uniform(-1, 1, 3), ind.random_rotation(rng)
    w = 0.3
    k = np.array([1.0, 2.0, 2.0]) / 3

    def path(t):
        return ca.vertcat(s0[0] + 0.1 * ca.sin(w * t), s0[1] + 0.02 * t**2, s0[2] - 0.05 * t)

    def attitude(t):

        return axis_angle_matrix(ca.DM(k), 0.01 * t**2) @ ca.DM(C0)

    mo = motion(
        duration=10.0,
        rendezvous_point=rho,
        main_point=s0,
        attitude=C0,
        translation=path,
        rotation=attitude,
    )
    assert mo.key is None
    for t in (0.0, 2.5, 10.0):
        x = mo.at(t)
        sd = np.array([0.1 * w * math.cos(w * t), 0.04 * t, -0.05])
        sdd = np.array([-0.1 * w * w * math.sin(w * t), 0.04, 0.0])
        nu, nud = 0.02 * t * k, 0.02 * k
        c = x["C"] @ rho
        assert np.abs(x["sdot"] - sd).max() < 1e-15
        assert np.abs(x["nu"] - nu).max() < 1e-15
        assert np.abs(x["nudot"] - nud).max() < 1e-15
        qdd = sdd - np.cross(nud, c) - np.cross(nu, np.cross(nu, c))
        assert np.abs(x["qddot_rel"] - qdd).max() < 1e-14


@pytest.mark.parametrize("rotation", ["minimum-jerk", "constant-rate"])
def test_fixed_axis_rates_equal_the_chain_rule_through_the_direction_cosines(rotation):
    # A built-in rotation takes nu = phidot k, nudot = phiddot k and q', q'' from
    # phi(t) and s(t) alone; the same C(t) and s(t) given as user functions go
    # through AD of the nine direction cosines (Cdot C^T = [nu]x).  Both agree.
    from docking.phases.profiles import blend

    rng = np.random.default_rng(11)
    kw = _case(rng, "minimum-jerk", rotation)
    T, s0, sT, C0 = kw["duration"], kw["main_point"], kw["port_position"], kw["attitude"]
    axis, angle = axis_angle(kw["relative_attitude"] @ C0.T)

    def path(t):
        return ca.DM(s0) + ca.DM(sT - s0) * blend("minimum-jerk", t / T)

    def attitude(t):
        return axis_angle_matrix(ca.DM(axis), angle * blend(rotation, t / T)) @ ca.DM(C0)

    closed = motion(**kw)
    user = {**kw, "translation": path, "rotation": attitude}
    del user["port_position"], user["relative_attitude"]
    chain = motion(**user)
    assert closed.key is not None and chain.key is None
    for t in np.linspace(0, T, 9):
        a, b = closed.at(t), chain.at(t)
        for name in ("s", "sdot", "C", "q", "qdot_rel", "qddot_rel", "nu", "nudot"):
            scale = max(1.0, np.abs(b[name]).max())
            assert np.abs(a[name] - b[name]).max() < 1e-13 * scale, (name, t)


def test_user_port_path_must_start_at_the_contact_point():
    s0 = np.array([1.0, -2.0, 0.0])
    with pytest.raises(InputError) as err:
        motion(
            duration=5.0,
            rendezvous_point=[1, 2, 0],
            main_point=s0,
            attitude=np.eye(3),
            translation=lambda t: ca.vertcat(1.0, -1.9 + 0.1 * t, 0.0),
        )
    assert err.value.field == "maneuver.translation"
    assert "[1.0, -1.9, 0.0]" in str(err.value) and "[1.0, -2.0, 0.0]" in str(err.value)


def test_user_attitude_must_start_at_contact_attitude_and_be_a_rotation():
    with pytest.raises(InputError) as err:
        motion(
            duration=5.0,
            rendezvous_point=[1, 2, 0],
            main_point=[0, 0, 0],
            attitude=np.eye(3),
            rotation=lambda t: ca.DM(axis_angle_matrix([0, 0, 1], 0.1)),
        )
    assert err.value.field == "maneuver.rotation"
    with pytest.raises(InputError) as err:
        motion(
            duration=5.0,
            rendezvous_point=[1, 2, 0],
            main_point=[0, 0, 0],
            attitude=np.eye(3),
            rotation=lambda t: ca.SX.eye(3) * (1 + t),
        )
    assert err.value.field == "maneuver.rotation"


def test_relative_motion_form_checks_the_start():
    with pytest.raises(InputError) as err:
        relative_motion(
            duration=5.0,
            rendezvous_point=[1, 2, 0],
            main_point=[1, -2, 0],
            attitude=np.eye(3),
            relative_position=lambda t: ca.vertcat(0, -3.9 + 0.1 * t, 0),
            relative_angular_velocity=lambda t: ca.vertcat(0, 0, 0),
        )
    assert err.value.field == "maneuver.relative_position"
    mo = relative_motion(
        duration=5.0,
        rendezvous_point=[1, 2, 0],
        main_point=[1, -2, 0],
        attitude=np.eye(3),
        relative_position=lambda t: ca.vertcat(0, -4 + 0.1 * t, 0),
        relative_angular_velocity=lambda t: ca.vertcat(0, 0, 0.01 * t),
    )
    start = mo.at_start()
    assert np.allclose(start["sdot"], [0, 0.1, 0]) and np.allclose(start["nudot"], [0, 0, 0.01])


def test_held_profiles_refuse_to_move():
    with pytest.raises(InputError) as err:
        motion(
            duration=5.0,
            rendezvous_point=[1, 2, 0],
            main_point=[0, 0, 0],
            attitude=np.eye(3),
            translation="none",
            port_position=[0, 0, 0.1],
        )
    assert err.value.field == "latch.port_position"
    with pytest.raises(InputError) as err:
        motion(
            duration=5.0,
            rendezvous_point=[1, 2, 0],
            main_point=[0, 0, 0],
            attitude=np.eye(3),
            rotation="none",
            relative_attitude=axis_angle_matrix([1, 0, 0], 0.2),
        )
    assert err.value.field == "latch.relative_attitude"
    for bad in (0.0, -1.0):
        with pytest.raises(InputError) as err:
            motion(
                duration=bad, rendezvous_point=[1, 2, 0], main_point=[0, 0, 0], attitude=np.eye(3)
            )
        assert err.value.field == "maneuver.duration"


@pytest.mark.parametrize("angle", [0.0, 1e-9, 0.7, math.pi - 1e-6, math.pi])
def test_axis_angle_round_trip(angle):
    k = np.array([0.2, -0.6, 0.77])
    k /= np.linalg.norm(k)
    R = axis_angle_matrix(k, angle)
    axis, got = axis_angle(R)
    assert abs(got - angle) < 1e-9
    assert np.abs(axis_angle_matrix(axis, got) - R).max() < 1e-12
    q = matrix_to_quaternion(R)
    assert abs(np.linalg.norm(q) - 1) < 1e-15 and q[0] >= 0


def test_rotation_vector_is_smooth_at_identity():
    """θ(quat) feeds the Eq. (44) forces from t = 0: its derivative must exist there."""
    quat = ca.SX.sym("quat", 4)
    th = rotation_vector(quat)
    f = ca.Function("f", [quat], [th, ca.jacobian(th, quat)])
    value, jac = f([1, 0, 0, 0])
    assert np.all(np.array(value) == 0)
    assert np.allclose(np.array(jac), np.hstack([np.zeros((3, 1)), 2 * np.eye(3)]))
    rng = np.random.default_rng(5)
    for angle in (1e-7, 0.3, 2.0, 3.1):
        k = rng.normal(size=3)
        k /= np.linalg.norm(k)
        qq = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * k]) * 1.7  # unnormalised
        assert np.abs(np.array(f(qq)[0]).ravel() - angle * k).max() < 1e-14
        assert np.abs(rotation_vector_np(qq) - angle * k).max() < 1e-14
        jac = np.array(f(qq)[1])
        h = 1e-7
        fd = np.array(
            [
                (np.array(f(qq + h * e)[0]) - np.array(f(qq - h * e)[0])).ravel() / (2 * h)
                for e in np.eye(4)
            ]
        ).T
        assert np.abs(jac - fd).max() < 1e-6
