"""Issue 21: the planar closed forms of every Stronge mode (derive.impact's
``planar_modes``, derived in sympy) agree with the product's general 3-D
integration in normal-impulse space to 1e-12.

The cases are 3-D bodies that share a plane of symmetry (X1-X2: X3 a principal
axis of both inertias, m's attitude a rotation about X3), with the contact
points, the velocities and the normal in that plane and the rates about X3.
The product does not know that: it runs its general frictional path (0 < mu
< inf).  For each case the test finds the mode whose closed-form conditions
hold and compares the normal and tangential impulses and the exit velocity.
"""

from __future__ import annotations

import numpy as np
import pytest

from derive.impact import planar_modes
from docking import Vehicle, contact
from independent import impact as ind

MODES = (
    "slide",
    "stick-compression",
    "stick-restitution",
    "reverse-compression",
    "reverse-restitution",
)


def about_x3(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def planar_inertia(rng, mass, size):
    """X3 principal; principal moments from a mass distribution (triangle inequality)."""
    x = rng.uniform(0.2, 1.0, 3) * size
    moments = mass * np.array([x[1] ** 2 + x[2] ** 2, x[0] ** 2 + x[2] ** 2, x[0] ** 2 + x[1] ** 2])
    R = about_x3(rng.uniform(0, np.pi))
    return R @ np.diag(moments) @ R.T


def planar_cases(rng, n):
    cases = []
    while len(cases) < n:
        M, m = rng.uniform(50, 5000), rng.uniform(10, 1000)
        d = {
            "M": M,
            "I": planar_inertia(rng, M, 2.0),
            "U0": np.r_[rng.normal(0, 0.3, 2), 0.0],
            "Lambda0": np.r_[0.0, 0.0, rng.normal(0, 0.05)],
            "m": m,
            "i": planar_inertia(rng, m, 1.0),
            "C": about_x3(rng.uniform(-np.pi, np.pi)),
            "u0": np.r_[rng.normal(0, 0.3, 2), 0.0],
            "lambda0": np.r_[0.0, 0.0, rng.normal(0, 0.05)],
            "main_point": np.r_[rng.normal(0, 1.5, 2), 0.0],
            "rendezvous_point": np.r_[rng.normal(0, 1.0, 2), 0.0],
            "restitution": rng.uniform(0.0, 1.0),
            "friction": rng.uniform(0.02, 1.2),
        }
        theta = rng.uniform(-np.pi, np.pi)
        d["normal"] = np.array([np.cos(theta), np.sin(theta), 0.0])
        u = ind.pre_contact_velocity(
            d["M"], d["I"], d["U0"], d["Lambda0"], d["m"], d["i"], d["C"], d["u0"],
            d["lambda0"], d["main_point"], d["rendezvous_point"],
        )  # fmt: skip
        if u @ d["normal"] < -1e-3 * np.linalg.norm(u):
            cases.append(d)
    return cases


@pytest.fixture(scope="module")
def modes():
    return planar_modes()


def test_planar_closed_forms_agree_with_the_3d_integration(modes):
    rng = np.random.default_rng(2131)
    cases = planar_cases(rng, 160)
    stack = {k: np.array([c[k] for c in cases]) for k in cases[0]}
    main = Vehicle(stack["M"], stack["I"], stack["U0"], stack["Lambda0"])
    rdv = Vehicle(stack["m"], stack["i"], stack["u0"], stack["lambda0"], stack["C"])
    r = contact(
        main,
        rdv,
        main_point=stack["main_point"],
        rendezvous_point=stack["rendezvous_point"],
        model="impact",
        normal=stack["normal"],
        restitution=stack["restitution"],
        friction=stack["friction"],
    )
    seen = set()
    pm = modes
    for k, c in enumerate(cases):
        K = ind.collision_matrix(
            c["M"], c["I"], c["m"], c["i"], c["C"], c["main_point"], c["rendezvous_point"]
        )
        u = ind.pre_contact_velocity(
            c["M"], c["I"], c["U0"], c["Lambda0"], c["m"], c["i"], c["C"], c["u0"],
            c["lambda0"], c["main_point"], c["rendezvous_point"],
        )  # fmt: skip
        n = c["normal"]
        t = np.cross([0.0, 0.0, 1.0], n)
        ut, un = t @ u, n @ u
        if ut < 0:  # the planar forms take t along the first slip
            t, ut = -t, -ut
        point = {
            pm.beta: t @ K @ t,
            pm.alpha: t @ K @ n,
            pm.kappa: n @ K @ n,
            pm.ut: ut,
            pm.un: un,
            pm.e: c["restitution"],
            pm.mu: c["friction"],
            pm.sigma: 1,
        }
        held = [name for name in MODES if pm.holds(name, point)]
        assert len(held) == 1, (k, held)
        got = pm.evaluate(held[0], point)
        seen.add(held[0])
        Pi = -r.impulse[k]  # on m
        scale = np.linalg.norm(Pi)
        assert abs(Pi @ n - got["P_f"]) <= 1e-12 * scale, (k, held[0])
        assert abs(Pi @ t - got["P_t"]) <= 1e-12 * scale, (k, held[0])
        assert abs(Pi[2]) <= 1e-12 * scale
        us = np.linalg.norm(u)
        up = r.separation_velocity[k]
        assert abs(up @ t - got["u_t"]) <= 1e-12 * us, (k, held[0])
        assert abs(up @ n - got["u_n"]) <= 1e-12 * us, (k, held[0])
    # every mode of Stronge's list comes out of the 3-D machinery somewhere
    assert seen == set(MODES), seen
