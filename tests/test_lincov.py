"""Linear covariance (docking.lincov) against Monte Carlo (docking.sweep), and the
Monte Carlo sensitivity summary.

For small normal dispersions the outputs are linear in the inputs to well
below the statistical error, so the LinCov sigma must match the sample standard
deviation within its sampling error: for n normal samples the relative standard
error of s is 1/sqrt(2(n - 1)).  The tolerance is 4 of them (4 x 0.5 % = 2 % at
n = 20,000, the issue's figure; 6.3 % at n = 2,000, the run of ``make test``) plus
0.5 % for what is left of the nonlinearity.  ``DOCKING_SLOW_TESTS=1`` runs n = 20,000.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

import independent as ind
from docking import InputError
from docking.studies import covariance as lc
from docking.studies import sweep as sw

SLOW = os.environ.get("DOCKING_SLOW_TESTS") == "1"
N = 20_000 if SLOW else 2_000


def _scenario() -> dict:
    rng = np.random.default_rng(11)
    d = ind.random_scenario(rng, "constant-velocity", "constant-rate", n_forces=2, samples=21)
    d["dispersions"] = {
        "main.mass": {"distribution": "normal", "sigma": 0.01 * d["main"]["mass"]},
        "rendezvous.mass": {"distribution": "normal", "sigma": 0.01 * d["rendezvous"]["mass"]},
        "rendezvous.velocity": {"distribution": "normal", "sigma": [0.002, 0.001, 0.001]},
        "rendezvous.angular_velocity": {"distribution": "normal", "sigma": 2e-4},
        "contact.main_point": {"distribution": "normal", "sigma": 0.005},
        "maneuver.duration": {"distribution": "normal", "sigma": 0.05},
        "latch.main_point": {"distribution": "normal", "sigma": 0.01},
        "rendezvous.inertia": {"distribution": "normal", "sigma": 0.005 * d["rendezvous"]["mass"]},
    }
    return d


def test_lincov_sigma_matches_monte_carlo():
    d = _scenario()
    names = ["contact_impulse", "latch_torque"]
    result, rows = lc.sweep_lincov(d, names)
    assert result.notes == [
        "rendezvous.inertia: the triangle-inequality clip of the moments is not modelled"
    ]
    mc = sw.sweep(d, N, seed=3, workers=1)
    tol = 4 / math.sqrt(2 * (N - 1)) + 0.005
    for name in names:
        for j in "xyz":
            col = f"{name}.{j}"
            s_mc = float(np.std(mc.columns[col], ddof=1))
            s_lc = rows[col]["sigma"]
            assert s_lc > 0
            assert abs(s_lc / s_mc - 1) < tol, (col, s_lc, s_mc, tol)
            # mean ~ nominal: the MC mean is within 4 standard errors of the LinCov mean
            m_mc = float(np.mean(mc.columns[col]))
            assert abs(m_mc - rows[col]["mean"]) < 4 * s_mc / math.sqrt(N) + 0.01 * s_lc
    # the table shows sigma and the 3-sigma bound beside the MC percentiles
    text = lc.lincov_table(rows, mc.columns)
    assert "mean+3sigma" in text and "MC p99.87" in text
    # both ends of the interval, with the unit, and no negative zero
    assert "mean-3sigma" in text and "unit" in text.splitlines()[1]
    for col, r in rows.items():
        line = next(ln for ln in text.splitlines() if ln.split()[:1] == [col])
        assert r["unit"] in line and f"{r['mean'] - 3 * r['sigma'] + 0.0:.6g}" in line
    assert " -0 " not in text + " "


def test_contributions_add_up_and_covariance_is_symmetric():
    d = _scenario()
    res = lc.lincov(d, ["latch.torque", "contact.energy_loss"])
    C = res.covariance
    assert np.allclose(C, C.T) and np.all(np.linalg.eigvalsh(C) > -1e-12 * np.max(np.abs(C)))
    for o in res.outputs:
        total = sum(res.contributions[o].values())
        assert np.allclose(total, res.sigma[o] ** 2, rtol=1e-10, atol=0)


def test_non_normal_dispersions_are_linearised_by_their_variance():
    """A uniform dispersion: the linear model's variance is (high - low)^2/12 times
    the squared derivative, and its mean moves by J ((low + high)/2 - nominal)."""
    d = _scenario()
    M = d["main"]["mass"]
    d["dispersions"] = {"main.mass": {"distribution": "uniform", "low": M - 20, "high": M + 40}}
    res = lc.lincov(d, ["latch.energy_loss"])
    from docking.studies import sensitivities as sn

    g = float(
        sn.sensitivity(d, ["latch.energy_loss"], ["main.mass"])["latch.energy_loss"]["main.mass"]
    )
    assert math.isclose(
        float(res.sigma["latch.energy_loss"]), abs(g) * 60 / math.sqrt(12), rel_tol=1e-12
    )
    assert math.isclose(
        float(res.mean["latch.energy_loss"]),
        float(res.nominal["latch.energy_loss"]) + g * 10,
        rel_tol=1e-12,
    )
    assert any("uniform" in n for n in res.notes)


def test_rotation_dispersion_covariance():
    """rotation: angle uniform in [0, a], axis uniform -> Cov(dtheta) = a^2/9 I."""
    from docking.studies import dispersions as ds

    d = _scenario()
    sc, _ = lc.split(d)
    (disp,) = ds.parse({"rendezvous.attitude": {"distribution": "rotation", "max_angle": 0.03}}, sc)
    var = lc.variables(disp)
    assert [v.variance for v in var] == pytest.approx([0.03**2 / 9] * 3)
    s = ds.sample((disp,), 1, np.arange(40_000))
    rv = np.column_stack([s.columns[f"rendezvous.attitude.rotation.{j}"] for j in "xyz"])
    cov = np.cov(rv.T)
    assert np.allclose(cov, 0.03**2 / 9 * np.eye(3), atol=0.03 * 0.03**2 / 9)


def test_lincov_needs_dispersions():
    with pytest.raises(InputError, match="no \\[dispersions\\]"):
        lc.lincov("idss-3d")


def test_mc_sensitivity_recovers_a_linear_model():
    rng = np.random.default_rng(0)
    n = 5000
    cols = {
        "main.mass": rng.normal(size=n),
        "rendezvous.velocity.x": rng.normal(size=n),
        "rendezvous.velocity.y": rng.normal(size=n),
        "rendezvous.inertia.11": rng.normal(size=n),  # not a regressor (an entry)
    }
    cols["out"] = 3 * cols["main.mass"] - 4 * cols["rendezvous.velocity.x"]
    s = lc.mc_sensitivity(cols, list(cols)[:4], ["out"])
    assert s.inputs == ("main.mass", "rendezvous.velocity.x", "rendezvous.velocity.y")
    assert s.src["out"]["main.mass"] == pytest.approx(0.6, abs=0.02)
    assert s.src["out"]["rendezvous.velocity.x"] == pytest.approx(-0.8, abs=0.02)
    assert s.r2["out"] == pytest.approx(1.0, abs=1e-12)
    assert "SRC" in lc.mc_sensitivity_table(s)


def test_lincov_sensitivity_tolerance():
    """lincov passes the sensitivity tolerance on: sigma at the default and at the
    scenario's own tolerance agree to the derivatives' accuracy; a bad one is named."""
    d = _scenario()
    loose = lc.lincov(d, ["latch.torque"], compiled=False)
    full = lc.lincov(d, ["latch.torque"], rtol=d["maneuver"].get("rtol", 1e-10), compiled=False)
    s0, s1 = loose.sigma["latch.torque"], full.sigma["latch.torque"]
    assert np.max(np.abs(s0 - s1)) <= 1e-6 * np.max(s1)
    with pytest.raises(InputError, match="^rtol: "):
        lc.lincov(d, ["latch.torque"], rtol=-1.0, compiled=False)
