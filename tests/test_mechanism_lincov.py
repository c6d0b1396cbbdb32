"""LinCov of an impedance-mechanism docking (issue 23) over dispersions of its
stiffness and damping (``maneuver.mechanism.stiffness``/``damping``, six
entries each, port axes).

LinCov's covariance must be J Σ Jᵀ with J the blocks of ``docking.sensitivity``
(its own graph, :mod:`docking.studies.mechanism_sensitivity`) and Σ the
per-entry variances of the dispersions (σ² for a normal, (high - low)²/12 for
a uniform); and its standard deviations must agree with a Monte Carlo of
``docking.simulate`` on draws of a seeded numpy generator (not the product's
sampler) within the sampling error of a standard deviation.  Last, the
``docking optimize --bounds LOW,HIGH`` option of the same issue: the dampings'
bounds of ``peak-port-force`` as multiples of the scenario's, validated.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

import docking
from docking import InputError
from docking.io.cli import main as cli_main
from docking.io.scenario import builtin_dict

SCENARIO = "soft-capture"
DATA = Path(__file__).parent / "data" / "soft-capture-with-dispersions.toml"
K, C = "maneuver.mechanism.stiffness", "maneuver.mechanism.damping"
OUTPUTS = ("latch.impulse", "latch.torque", "maneuver.Omega_T", "maneuver.tracking_position_T")
#: 1 % of each nominal entry: small, so that the outputs stay linear in the entries.
REL_SIGMA = 0.01
SAMPLES = 40


def _nominal() -> dict:
    return builtin_dict(SCENARIO)


def _dispersions(d: dict) -> dict:
    k = np.asarray(d["maneuver"]["mechanism"]["stiffness"], float)
    c = np.asarray(d["maneuver"]["mechanism"]["damping"], float)
    return {
        K: {"distribution": "normal", "sigma": (REL_SIGMA * k).tolist()},
        C: {"distribution": "normal", "sigma": (REL_SIGMA * c).tolist()},
    }


@pytest.fixture(scope="module")
def case():
    d = _nominal()
    disp = _dispersions(d)
    lc = docking.lincov(docking.Scenario.from_dict(d), list(OUTPUTS), dispersions=disp)
    return d, disp, lc


def test_covariance_is_J_sigma_Jt_of_the_sensitivity_blocks(case):
    d, disp, lc = case
    # the inputs in LinCov's (sorted) order: the variational system, so its steps, is the same
    sens = docking.sensitivity(docking.Scenario.from_dict(d), list(OUTPUTS), [C, K])
    var = np.concatenate([np.asarray(disp[k]["sigma"]) ** 2 for k in (K, C)])
    J = np.vstack(
        [np.hstack([np.asarray(sens[o][k]).reshape(-1, 6) for k in (K, C)]) for o in OUTPUTS]
    )
    P = (J * var) @ J.T
    order = np.concatenate([np.arange(lc.index[o].start, lc.index[o].stop) for o in OUTPUTS])
    got = lc.covariance[np.ix_(order, order)]
    np.testing.assert_allclose(got, P, rtol=1e-12, atol=1e-12 * np.abs(P).max())
    assert np.all(np.diag(P) > 0)  # every output moves with the mechanism
    # normal dispersions about the nominal: the mean is the nominal output
    for o in OUTPUTS:
        np.testing.assert_allclose(lc.mean[o], sens.nominal[o], rtol=0, atol=0)


def test_uniform_dispersion_variance_is_width_squared_over_12():
    d = _nominal()
    c = np.asarray(d["maneuver"]["mechanism"]["damping"], float)
    half = 0.02 * c
    disp = {C: {"distribution": "uniform", "low": (c - half).tolist(), "high": (c + half).tolist()}}
    lc = docking.lincov(docking.Scenario.from_dict(d), ["latch.impulse"], dispersions=disp)
    J = np.asarray(
        docking.sensitivity(docking.Scenario.from_dict(d), "latch.impulse", C)["latch.impulse"][C]
    )
    P = (J * (2 * half) ** 2 / 12) @ J.T
    np.testing.assert_allclose(lc.covariance, P, rtol=1e-12, atol=0)
    labels = set(lc.contributions["latch.impulse"])
    assert labels == {f"{C}.{e}" for e in ("t.x", "t.y", "t.z", "r.x", "r.y", "r.z")}


def test_sigmas_agree_with_a_monte_carlo_of_simulate(case):
    d, disp, lc = case
    rng = np.random.default_rng(20261224)
    k0 = np.asarray(d["maneuver"]["mechanism"]["stiffness"], float)
    c0 = np.asarray(d["maneuver"]["mechanism"]["damping"], float)
    sk, sc_ = np.asarray(disp[K]["sigma"]), np.asarray(disp[C]["sigma"])
    ys: dict[str, list] = {o: [] for o in OUTPUTS}
    lin: dict[str, list] = {o: [] for o in OUTPUTS}
    sens = docking.sensitivity(docking.Scenario.from_dict(d), list(OUTPUTS), [K, C])
    for _ in range(SAMPLES):
        dk, dc = sk * rng.standard_normal(6), sc_ * rng.standard_normal(6)
        di = copy.deepcopy(d)
        di["maneuver"]["samples"] = 3  # every output is at T
        di["maneuver"]["mechanism"] = {
            "stiffness": (k0 + dk).tolist(),
            "damping": (c0 + dc).tolist(),
        }
        r = docking.simulate(docking.Scenario.from_dict(di))
        got = {
            "latch.impulse": r.latch.impulse,
            "latch.torque": r.latch.torque,
            "maneuver.Omega_T": r.maneuver.Omega_T,
            "maneuver.tracking_position_T": r.maneuver.tracking_position[-1],
        }
        for o in OUTPUTS:
            ys[o].append(np.asarray(got[o], float))
            lin[o].append(sens.nominal[o] + sens[o][K] @ dk + sens[o][C] @ dc)
    # the standard error of a sample standard deviation is sigma / sqrt(2 (n - 1)): 11 %
    # at 40 samples; 4 of them bound the disagreement
    se = 1.0 / np.sqrt(2 * (SAMPLES - 1))
    for o in OUTPUTS:
        y, yl = np.array(ys[o]), np.array(lin[o])
        s_mc = y.std(axis=0, ddof=1)
        np.testing.assert_allclose(s_mc, lc.sigma[o], rtol=4 * se, err_msg=o)
        # on the same draws the linearisation reproduces the spread closely: the
        # statistical error cancels, what is left is the nonlinearity at 1 % sigma
        np.testing.assert_allclose(s_mc, yl.std(axis=0, ddof=1), rtol=0.03, err_msg=o)


def test_other_dispersed_keys_are_refused_naming_them():
    d = _nominal()
    disp = {"main.mass": {"distribution": "normal", "sigma": 10.0}}
    with pytest.raises(InputError) as exc:
        docking.lincov(docking.Scenario.from_dict(d), dispersions=disp)
    assert "main.mass" in exc.value.field, exc.value
    with pytest.raises(InputError) as exc:
        docking.lincov(docking.Scenario.from_dict(d), dispersions={**_dispersions(d), **disp})
    assert "main.mass" in exc.value.field, exc.value


def test_mechanism_keys_need_a_mechanism():
    d = _nominal()
    del d["maneuver"]["mechanism"]
    with pytest.raises(Exception) as exc:
        docking.lincov(docking.Scenario.from_dict(d), dispersions=_dispersions(_nominal()))
    assert "maneuver.mechanism" in str(exc.value)


def test_a_negative_entry_is_refused():
    d = _nominal()
    disp = {K: {"distribution": "normal", "sigma": [-1.0, 0, 0, 0, 0, 0]}}
    with pytest.raises(Exception) as exc:
        docking.lincov(docking.Scenario.from_dict(d), dispersions=disp)
    assert f"dispersions.{K}.sigma" in str(exc.value)


def test_cli_sweep_lincov_prints_the_table(capsys):
    # the CLI's entry point in this process (a `python -m docking` start would
    # import everything again): the table and the exit code are what is tested
    code = cli_main(["sweep", str(DATA), "--method", "lincov"])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "LinCov" in out.out
    row = next(line for line in out.out.splitlines() if line.startswith("latch_impulse "))
    sigma = float(row.split()[-3])  # ... sigma, mean-3sigma, mean+3sigma
    assert sigma > 0
    lc = docking.lincov(DATA, ["latch.impulse"])
    assert sigma == pytest.approx(lc.norm("latch.impulse")[2], rel=1e-5)


# --------------------------------------------------------------------------
# docking optimize --bounds (the dampings' bounds of peak-port-force)
# --------------------------------------------------------------------------


@pytest.mark.parametrize("bounds", ["x", "1", "2,1", "-1,2", "nan,2", "0,0"])
def test_optimize_bounds_are_validated(bounds, capsys):
    from docking.io.cli import main

    argv = ["optimize", SCENARIO, "--objective", "peak-port-force", "--bounds", bounds]
    assert main([*argv, "--quiet"]) == 2
    assert "--bounds" in capsys.readouterr().err


def test_optimize_bounds_need_the_mechanism(capsys):
    from docking.io.cli import main

    argv = ["optimize", "idss-3d", "--objective", "peak-port-force", "--bounds", "0.5,2"]
    assert main(argv) == 2
    assert "--bounds" in capsys.readouterr().err


def test_optimize_bounds_are_multiples_of_the_scenarios_dampings(monkeypatch):
    """The CLI hands optimize() LOW c and HIGH c (the solve itself:
    tests/test_mechanism_optimize.py)."""
    from docking.io.cli import main
    from docking.studies import optimize as op

    seen = {}

    def fake(scenario, objective, **kw):
        seen.update(kw)
        raise InputError("objective", "stopped by the test")

    monkeypatch.setattr(op, "optimize", fake)
    argv = ["optimize", SCENARIO, "--objective", "peak-port-force", "--bounds", "0.5,2"]
    assert main([*argv, "--quiet"]) == 2
    c = np.asarray(_nominal()["maneuver"]["mechanism"]["damping"], float)
    lo, hi = seen["damping_bounds"]
    np.testing.assert_array_equal(lo, 0.5 * c)
    np.testing.assert_array_equal(hi, 2.0 * c)
