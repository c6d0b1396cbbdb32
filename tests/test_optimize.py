"""docking.studies.optimize: a known optimum, the engine's reproduction of the design,
limits checked after the fact, the idss-3d reductions (on a reduced grid and
degree here; the full case is run by ``docking optimize idss-3d``), errors and
the command line.

The known optimum: a docking along the line of both mass centres, without
rotation or forces, has f_M = -mu_r s''.  With s(0) = 0, s(T) = D and rest at
both ends, min int |f_M|^2 dt = 12 mu_r^2 D^2 / T^3 (the cubic, by the Euler-
Lagrange equation s'''' = 0), and minimum jerk gives (120/7) mu_r^2 D^2 / T^3.
"""

from __future__ import annotations

import dataclasses
import json
import sys

import casadi as ca
import numpy as np
import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from docking import Scenario, simulate
from docking.engine import api as engine
from docking.io.cli import main
from docking.io.scenario import builtin, builtin_dict
from docking.io.toml_writer import dumps_toml
from docking.phases import bezier as bz
from docking.studies.optimization_result import comparison
from docking.studies.optimize import OptimizationError, optimize

M, m, T, D = 5000.0, 1000.0, 30.0, 0.3
MU = M * m / (M + m)


def _line(samples: int = 101, translation="minimum-jerk") -> dict:
    return {
        "main": {
            "mass": M,
            "inertia": [[4e3, 0, 0], [0, 6e3, 0], [0, 0, 7e3]],
            "velocity": [0.01, 0, 0],
        },
        "rendezvous": {
            "mass": m,
            "inertia": [[500, 0, 0], [0, 800, 0], [0, 0, 900]],
            "velocity": [-0.05, 0, 0],
        },
        "contact": {"main_point": [2.0, 0, 0], "rendezvous_point": [-1.5, 0, 0]},
        "maneuver": {
            "duration": T,
            "translation": translation,
            "rotation": "none",
            "samples": samples,
        },
        "latch": {"main_point": [2.0 - D, 0, 0], "port_position": [2.0 - D, 0, 0]},
    }


@pytest.fixture(scope="module")
def line_result():
    return optimize(Scenario.from_dict(_line(samples=201), name="line"), "force-l2")


def test_known_optimum_force_l2(line_result):
    r = line_result
    assert abs(r.objective / (12 * MU**2 * D**2 / T**3) - 1) < 1e-6
    assert abs(r.baseline / (120 / 7 * MU**2 * D**2 / T**3) - 1) < 1e-6
    assert r.status["success"] and r.status["solver"] == "ipopt"
    # The optimum is the cubic: its degree-7 control points are the elevated
    # cubic's (P0 = P1 = s(0), P2..P5 on the cubic's polygon, P6 = P7 = s(T)),
    # up to the Simpson sum's discretisation of the integral (201 samples).
    s0 = np.array([2.0, 0, 0])
    cubic = s0 + np.outer(bz.elevate(np.array([0, 0, 1, 1.0]), 7), [-D, 0, 0])
    assert np.abs(r.scenario.maneuver.translation.points - cubic).max() < 1e-5 * D


def test_simulate_reproduces_the_objective(line_result):
    r = line_result
    res = simulate(r.scenario)
    mm = res.maneuver
    f2 = np.sum(mm.mechanism_force**2, axis=1)
    # Trapezoid on 201 samples of a quadratic in t: error T^2/(12 N^2) f2''.
    assert abs(np.trapezoid(f2, mm.t) / r.objective - 1) < 1e-4
    # And the line docking is what the test says: f_M = -mu_r s''.
    sddot = -np.gradient(np.gradient(mm.port_position[:, 0], mm.t), mm.t)
    mid = slice(5, -5)
    assert np.abs(mm.mechanism_force[mid, 0] - MU * sddot[mid]).max() < 1e-3 * MU * 6 * D / T**2
    assert np.abs(mm.mechanism_force[:, 1:]).max() < 1e-12


def test_keep_ends_keeps_contact_and_latch(line_result):
    r = line_result
    a, b = simulate(r.baseline_scenario), simulate(r.scenario)
    assert np.abs(a.contact.impulse - b.contact.impulse).max() < 1e-9
    assert np.abs(a.latch.impulse - b.latch.impulse).max() < 1e-9
    mo = r.scenario.motion()
    assert np.abs(mo.at(0.0)["sdot"]).max() < 1e-15 and np.abs(mo.at(T)["sdot"]).max() < 1e-12


def test_free_ends_do_no_worse():
    sc = Scenario.from_dict(_line(), name="line")
    kept = optimize(sc, "force-l2", degree=5)
    free = optimize(sc, "force-l2", degree=5, keep_ends=False)
    # Free end rates: int s''^2 is smallest for the straight line (s'' = 0).
    assert free.objective < 1e-6 * kept.objective


def test_peak_force_epigraph_is_between_the_bounds():
    sc = Scenario.from_dict(_line(samples=51), name="line")
    r = optimize(sc, "peak-force", degree=7)
    # Rest to rest over D in T needs max |s''| >= 4 D/T^2 (bang-bang); minimum
    # jerk's peak is 10/sqrt(3) D/T^2.
    assert 4 * MU * D / T**2 <= r.objective < r.baseline
    assert abs(r.baseline / (10 / np.sqrt(3) * MU * D / T**2) - 1) < 2e-3  # sampled peak
    assert r.objective < 0.85 * r.baseline


def test_kinematic_limits_hold_on_a_fine_grid():
    sc = Scenario.from_dict(_line(samples=21), name="line")
    limits = {"speed": 0.0145, "acceleration": 2.5e-3, "stroke": 0.31}
    r = optimize(sc, "force-l2", degree=7, limits=limits)
    assert set(r.limits) == set(limits)
    assert all(c["holds"] for c in r.limits.values()), r.limits
    # Independently of check_limits: the scenario's own motion on 3001 instants.
    mo = r.scenario.motion()
    t = np.linspace(0.0, T, 3001)
    s = np.array([mo.at(x)["s"] for x in t])
    sdot = np.array([mo.at(x)["sdot"] for x in t])
    assert np.max(np.linalg.norm(sdot, axis=1)) <= limits["speed"]
    assert np.max(np.linalg.norm(s - s[0], axis=1)) <= limits["stroke"]
    sddot = np.gradient(sdot[:, 0], t)
    assert np.max(np.abs(sddot[2:-2])) <= limits["acceleration"] * (1 + 1e-6)
    # The speed limit binds (the unconstrained cubic peaks at 1.5 D/T = 0.015 m/s).
    assert r.limits["speed"]["peak"] > 0.99 * limits["speed"]
    assert r.objective > 12 * MU**2 * D**2 / T**3


def test_force_limit_holds_on_a_fine_grid():
    sc = Scenario.from_dict(_line(samples=31), name="line")
    r = optimize(sc, "force-l2", degree=6, limits={"force": 1.5})
    # The unconstrained cubic peaks at 6 mu_r D/T^2 = 1.67 N: the limit binds.
    assert 0.99 * 1.5 < r.limits["force"]["peak"] <= 1.5
    fine = dataclasses.replace(r.scenario.maneuver, samples=1001)
    res = simulate(dataclasses.replace(r.scenario, maneuver=fine))
    assert np.max(np.linalg.norm(res.maneuver.mechanism_force, axis=1)) <= 1.5
    assert r.objective > 12 * MU**2 * D**2 / T**3


def test_infeasible_limits_raise_naming_the_reason():
    sc = Scenario.from_dict(_line(samples=31), name="line")
    with pytest.raises(OptimizationError, match="mean speed.*infeasible") as exc:
        optimize(sc, "force-l2", degree=5, limits={"speed": 0.009})  # < D/T = 0.01
    assert exc.value.field == "limits.speed"
    with pytest.raises(OptimizationError, match="kept ends") as exc:
        optimize(sc, "force-l2", degree=5, limits={"stroke": 0.2})  # the end is 0.3 away
    assert exc.value.field == "limits.stroke"
    # Feasible on average, not with the acceleration allowed: the solver says so.
    with pytest.raises(OptimizationError, match="IPOPT") as exc:
        optimize(sc, "force-l2", degree=5, limits={"acceleration": 1e-4, "speed": 0.0105})
    assert exc.value.field == "limits" and exc.value.status["return_status"] not in (
        "Solve_Succeeded",
        "Solved_To_Acceptable_Level",
    )
    with pytest.raises(OptimizationError, match="iteration limit"):
        optimize(sc, "peak-force", degree=7, max_iter=1)
    with pytest.raises(Exception, match="objective"):
        optimize(sc, "jerk-l2")
    with pytest.raises(Exception, match="limits.travel"):
        optimize(sc, "force-l2", limits={"travel": 1.0})


def _idss(samples: int) -> Scenario:
    sc = builtin("idss-3d")
    return dataclasses.replace(sc, maneuver=dataclasses.replace(sc.maneuver, samples=samples))


@pytest.mark.parametrize("objective", ["torque-l2", "attitude"])
def test_idss_reductions_and_reproduction(objective):
    # Reduced grid and degree (make test budget); `docking optimize idss-3d
    # --objective torque-l2` runs the full case (201 samples, degree 7).
    r = optimize(_idss(51), objective, degree=5)
    assert r.objective <= 0.9 * r.baseline
    mm = simulate(r.scenario).maneuver
    if objective == "torque-l2":
        got = np.trapezoid(np.sum(mm.mechanism_torque**2, axis=1), mm.t)
        base = simulate(_idss(51)).maneuver
        want = np.trapezoid(np.sum(base.mechanism_torque**2, axis=1), base.t)
        assert abs(want / r.baseline - 1) < 0.01
    else:
        got = float(np.linalg.norm(mm.rotation_vector[-1]))
    assert abs(got - r.objective) <= 0.01 * r.objective + 1e-12
    json.dumps(r.to_dict(), allow_nan=False)


def test_idss_torque_with_limits():
    # Reduced (21 samples, degree 4); the full case with a force limit too,
    # 201 samples and degree 7, is in the README.
    limits = {"stroke": 0.32, "rate": 0.0025}
    r = optimize(_idss(21), "torque-l2", degree=4, limits=limits)
    # The comparison table shows round-off as 0, by the run summary's rule:
    # both maneuvers end at rest relative to M, so their latch impulses are
    # round-off of the momenta (the optimised one, ~1e-8 N s against a contact
    # impulse of 800 N s; the baseline's minimum-jerk rates are closed-form and
    # exactly zero at T, so its latch impulse is exactly 0).
    base, opt = simulate(r.baseline_scenario), simulate(r.scenario)
    scale = 1e-9 * float(np.linalg.norm(base.contact.impulse))
    assert float(np.linalg.norm(base.latch.impulse)) < scale
    assert 0 < float(np.linalg.norm(opt.latch.impulse)) < scale
    # columns: label (32), unit (10), baseline (13), optimised (13), change
    rows = {ln[:32].strip(): (ln[44:57], ln[58:71], ln[71:]) for ln in comparison(r).splitlines()}
    assert float(rows["latch impulse |I_L|"][0]) == 0.0
    assert float(rows["latch impulse |I_L|"][1]) == 0.0
    assert rows["latch impulse |I_L|"][2].strip() == ""  # no % change of round-off
    torque = rows["peak mechanism torque |n_M|"]
    assert float(torque[0]) > 0 and torque[2].strip().endswith("%")
    assert all(c["holds"] for c in r.limits.values()), r.limits
    assert r.objective < r.baseline


def test_engine_derivatives_are_finite_at_rest():
    # Minimum jerk starts at rest: |sdot(0+)| = 0 must not poison the sensitivities.
    d = _line(
        samples=21, translation={"kind": "bezier", "points": [[2, 0, 0]] * 3 + [[1.7, 0, 0]] * 3}
    )
    sc = Scenario.from_dict(d)
    st = engine.structure(sc)
    p0 = engine.pack(sc, st)
    slot = {s.name: s for s in engine.layout(st)}["translation_points"]
    x = ca.MX.sym("x", slot.size)
    p = ca.vertcat(ca.DM(p0[: slot.start]), x, ca.DM(p0[slot.stop :]))
    out = engine.function(st)(p=p)
    J = ca.Function("sens", [x], [ca.jacobian(out["maneuver_mechanism_force"], x)])
    assert np.all(np.isfinite(np.asarray(J(p0[slot.start : slot.stop]))))


def test_toml_round_trip_and_written_file_runs(line_result, tmp_path):
    d = builtin_dict("idss-3d")
    assert tomllib.loads(dumps_toml(d)) == d
    path = line_result.write(tmp_path / "opt.toml")
    text = path.read_text()
    assert text.startswith("# Written by docking optimize: objective force-l2")
    again = simulate(path)
    ref = simulate(line_result.scenario)
    assert np.array_equal(again.maneuver.mechanism_force, ref.maneuver.mechanism_force)


def test_cli_optimize(tmp_path, capsys):
    src = tmp_path / "line.toml"
    src.write_text(dumps_toml(_line(samples=31)))
    out = tmp_path / "opt.toml"
    plots = tmp_path / "plots"
    code = main(
        [
            "optimize",
            str(src),
            "--objective",
            "force-l2",
            "--degree",
            "5",
            "--limit",
            "stroke=0.31",
            "--out",
            str(out),
            "--plot",
            str(plots),
        ]
    )
    cap = capsys.readouterr()
    assert code == 0, cap.err
    assert "baseline" in cap.out and "optimised" in cap.out and "iter" in cap.out.lower()
    assert main(["run", str(out)]) == 0
    assert sorted(p.name for p in plots.iterdir()) == [
        "line-optimized-loads.png",
        "line-optimized-profiles.png",
    ]
    capsys.readouterr()
    assert main(["optimize", str(src), "--objective", "nope", "--quiet"]) == 2
    assert main(["optimize", str(src), "--objective", "force-l2", "--limit", "stroke"]) == 2
    code = main(
        ["optimize", str(src), "--objective", "force-l2", "--quiet", "--limit", "speed=0.005"]
    )
    assert code == 2
    assert "infeasible" in capsys.readouterr().err
