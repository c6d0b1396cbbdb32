"""Sensitivities of the impedance mechanism (issue 23) with respect to its
stiffness and damping, against central differences of the independent
formulation (:mod:`independent.mechanism`, scipy, written without the
product's code) on the built-in ``soft-capture``.

The product differentiates its own graph exactly (forward variational
equations at the sensitivity tolerance, 1e-7); the reference differentiates
nothing: it re-integrates the two free bodies at perturbed stiffness and
damping entries (DOP853 at rtol 1e-11, relative step 1e-3: truncation error
about 1e-6 of the derivative, integration noise about 1e-8).  Each block must
agree to 1e-5 of its largest entry.  A few entries only (each costs two
scipy runs): one translational and one rotational stiffness, one
translational and one rotational damping.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from docking import InputError
from docking.io.scenario import builtin_dict
from docking.studies import sensitivities as sn
from independent import mechanism as im

SCENARIO = "soft-capture"
REL_STEP = 1e-3
TOL = 1e-5
#: (input key, entry): k_t,x, k_r,y, c_t,z, c_r,x (port axes).
ENTRIES = (
    ("maneuver.mechanism.stiffness", 0),
    ("maneuver.mechanism.stiffness", 4),
    ("maneuver.mechanism.damping", 2),
    ("maneuver.mechanism.damping", 3),
)
OUTPUTS = (
    "maneuver.Omega_T",
    "maneuver.VC_T",
    "maneuver.tracking_position_T",
    "maneuver.tracking_angle_T",
    "latch.OmegaC_T",
    "latch.U_T",
    "latch.impulse",
    "latch.torque",
)


def _reference(d: dict) -> dict[str, np.ndarray]:
    r = im.simulate(im.from_scenario(d), samples=2, rtol=1e-11, atol=1e-13)
    return {
        "maneuver.Omega_T": r["Omega_T"],
        "maneuver.VC_T": r["VC_T"],
        "maneuver.tracking_position_T": r["tracking_position"][-1],
        "maneuver.tracking_angle_T": r["tracking_angle"][-1],
        "latch.OmegaC_T": r["latch"]["OmegaC_T"],
        "latch.U_T": r["latch"]["U_T"],
        "latch.impulse": r["latch"]["impulse"],
        "latch.torque": r["latch"]["torque"],
    }


@pytest.fixture(scope="module")
def product():
    return sn.sensitivity(SCENARIO, list(OUTPUTS))


def test_nominal_values_are_simulates(product):
    from docking.phases.simulate import simulate

    res = simulate(SCENARIO)
    np.testing.assert_allclose(product.nominal["maneuver.Omega_T"], res.maneuver.Omega_T, 0, 1e-14)
    np.testing.assert_allclose(product.nominal["latch.impulse"], res.latch.impulse, 0, 1e-12)
    np.testing.assert_allclose(
        product.nominal["maneuver.tracking_position_T"],
        res.maneuver.tracking_position[-1],
        0,
        1e-15,
    )


def test_blocks_match_central_differences_of_the_independent_formulation(product):
    d0 = builtin_dict(SCENARIO)
    for key, j in ENTRIES:
        name = key.rsplit(".", 1)[1]
        x0 = float(d0["maneuver"]["mechanism"][name][j])
        h = REL_STEP * x0
        sides = []
        for sign in (+1, -1):
            d = copy.deepcopy(d0)
            d["maneuver"]["mechanism"][name][j] = x0 + sign * h
            sides.append(_reference(d))
        for out in OUTPUTS:
            fd = (sides[0][out] - sides[1][out]) / (2 * h)
            block = product[out][key]
            scale = np.max(np.abs(block))
            assert scale > 0, (out, key)
            err = np.max(np.abs(block[..., j] - fd))
            assert err <= TOL * scale, (out, key, j, err / scale, block[..., j], fd)


def test_other_inputs_and_peaks_are_refused_by_name():
    with pytest.raises(InputError) as exc:
        sn.sensitivity(SCENARIO, "latch.impulse", "main.mass")
    assert exc.value.field == "main.mass"
    with pytest.raises(InputError) as exc:
        sn.sensitivity(SCENARIO, "peak_port_force", "maneuver.mechanism.damping")
    assert exc.value.field == "peak_port_force"
