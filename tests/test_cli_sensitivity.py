"""``docking sensitivity`` and ``docking sweep --method lincov|both`` from the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from docking.io.scenario import builtin_dict
from docking.studies import sensitivities as sn
from tests.test_cli import docking, no_traceback

DISPERSIONS = {
    "rendezvous.velocity": {"distribution": "normal", "sigma": [0.01, 0.005, 0.005]},
    "rendezvous.attitude": {"distribution": "rotation", "max_angle": 0.02},
    "main.mass": {"distribution": "uniform", "low": 58000.0, "high": 62000.0},
}


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    import tomli_w

    d = builtin_dict("idss-3d")
    d["dispersions"] = DISPERSIONS
    path = tmp_path_factory.mktemp("sens") / "idss-sweep.toml"
    path.write_bytes(tomli_w.dumps(d).encode())
    return path


def test_json_matches_the_api_with_units_and_elasticities():
    p = docking(
        "sensitivity", "paper-example-2", "--output", "latch.torque,contact.energy_loss",
        "--wrt", "main.mass", "--wrt", "rendezvous.attitude", "--json", "-",
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    api = sn.sensitivity(
        "paper-example-2",
        ["latch.torque", "contact.energy_loss"],
        ["main.mass", "rendezvous.attitude"],
    )
    blk = d["sensitivity"]["latch.torque"]["main.mass"]
    assert blk["unit"] == "N m s per kg"
    assert np.allclose(blk["value"], api["latch.torque"]["main.mass"], rtol=1e-12, atol=0)
    # elasticity = (x / y) dy/dx where both are non-zero, null elsewhere
    y = np.array(d["outputs"]["latch.torque"]["value"])
    x = d["inputs"]["main.mass"]["value"]
    for j, e in enumerate(blk["elasticity"]):
        if y[j] == 0:
            assert e is None
        else:
            assert e == pytest.approx(blk["value"][j] * x / y[j], rel=1e-12)
    att = d["sensitivity"]["contact.energy_loss"]["rendezvous.attitude"]
    assert att["unit"] == "J per rad" and len(att["value"]) == 3
    assert all(e is None for e in att["elasticity"])  # a rotation has no logarithm


def test_table_and_errors():
    p = docking("sensitivity", "idss-3d", "--output", "maneuver.Omega_T", "--wrt", "main.mass")
    assert p.returncode == 0, p.stderr
    assert "maneuver.Omega_T [rad/s]" in p.stdout and "rad/s per kg" in p.stdout
    for args, key in (
        (("--wrt", "maneuver.translation"), "maneuver.translation"),
        (("--output", "peak_mechanism_force"), "peak_mechanism_force"),
        (("--plot", "out"), "--plot"),
    ):
        p = docking("sensitivity", "idss-3d", *args)
        assert p.returncode == 2, p.stderr
        assert key in p.stderr
        no_traceback(p)
    # --plot without [dispersions] is refused before the table is computed and printed
    p = docking("sensitivity", "idss-3d", "--plot", "out")
    assert p.stdout == "" and "[dispersions]" in p.stderr


def test_table_shows_round_off_as_zero():
    # torque-free-capture ends at rest relative to M: its latch torque is
    # round-off of the momenta (~1e-14 N m s against a contact impulse of
    # ~800 N s), so the table prints 0 and no elasticity of it, as the run
    # summary does; the contact impulse keeps its numbers.  (idss-3d ends at
    # rest too, but its minimum-jerk rates are closed-form and exactly zero at
    # T, so its latch torque is exactly 0, not round-off.)
    scenario = "torque-free-capture"
    sens = sn.sensitivity(scenario, ["latch.torque", "contact.impulse"], ["rendezvous.mass"])
    raw = sens.nominal["latch.torque"]
    assert 0 < np.abs(raw).max() < 1e-9 * np.linalg.norm(sens.nominal["contact.impulse"])
    assert np.isfinite(sens.elasticity("latch.torque", "rendezvous.mass")).any()
    p = docking(
        "sensitivity", scenario, "--output", "latch.torque,contact.impulse",
        "--wrt", "rendezvous.mass",
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    head = next(ln for ln in lines if ln.startswith("latch.torque"))
    assert head.endswith("nominal [0, 0, 0]")
    row = lines[lines.index(head) + 2]
    assert row.split()[-6:] == ["[0,", "0,", "0]", "[-,", "-,", "-]"], row
    imp = lines[next(k for k, ln in enumerate(lines) if ln.startswith("contact.impulse")) + 2]
    elasticities = imp.rsplit("[", 1)[1].rstrip("]").split(", ")
    assert all(np.isfinite(float(e)) for e in elasticities), imp


def test_tornado_charts(sweep_file, tmp_path):
    p = docking(
        "sensitivity", str(sweep_file), "--output", "contact.impulse,maneuver.theta_T",
        "--wrt", "main.mass", "--plot", str(tmp_path),
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    for name in ("tornado_contact_impulse.png", "tornado_maneuver_theta_T.png"):
        assert (tmp_path / name).stat().st_size > 1000
    assert "note: main.mass: uniform" in p.stderr


def test_sweep_lincov_and_both(sweep_file):
    p = docking("sweep", str(sweep_file), "--method", "lincov")
    assert p.returncode == 0, p.stderr
    assert "LinCov" in p.stdout and "mean+3sigma" in p.stdout and "MC" not in p.stdout
    p = docking("sweep", str(sweep_file), "--method", "both", "-n", "300", "--workers", "1")
    assert p.returncode == 0, p.stderr
    assert "MC p99.87" in p.stdout and "SRC" in p.stdout and "R^2" in p.stdout
    p = docking("sweep", str(sweep_file))
    assert p.returncode == 2 and "--samples" in p.stderr


def test_sweep_lincov_refuses_the_monte_carlo_options_and_honours_plot(sweep_file, tmp_path):
    for extra, option in (
        (("-n", "100"), "--samples"),
        (("--out", str(tmp_path / "r.csv")), "--out"),
        (("--workers", "1"), "--workers"),
    ):
        p = docking("sweep", str(sweep_file), "--method", "lincov", *extra)
        assert p.returncode == 2 and option in p.stderr and p.stdout == "", p.stderr
        no_traceback(p)
    p = docking("sweep", str(sweep_file), "--method", "lincov", "--plot", str(tmp_path / "fig"))
    assert p.returncode == 0, p.stderr
    charts = sorted((tmp_path / "fig").glob("tornado_*.png"))
    assert charts and all(c.stat().st_size > 1000 for c in charts)
    assert all(f"wrote {c}" in p.stderr for c in charts)


def test_sensitivity_tolerance_option():
    args = (
        "sensitivity", "idss-3d", "--output", "latch.torque", "--wrt", "main.mass", "--json", "-",
    )  # fmt: skip
    loose = json.loads(docking(*args).stdout)
    full = docking(*args, "--rtol", "1e-10")
    assert full.returncode == 0, full.stderr
    full = json.loads(full.stdout)
    a = np.array(loose["sensitivity"]["latch.torque"]["main.mass"]["value"])
    b = np.array(full["sensitivity"]["latch.torque"]["main.mass"]["value"])
    assert np.max(np.abs(a - b)) <= 1e-6 * np.max(np.abs(b))
    assert loose["sensitivity_rtol"] == sn.SENSITIVITY_RTOL and full["sensitivity_rtol"] == 1e-10
    assert loose["outputs"]["latch.torque"]["value"] == full["outputs"]["latch.torque"]["value"]
    # (the values are the engine's, at maneuver.rtol, whatever --rtol)
    for bad in ("0", "1e-2", "nan"):
        p = docking("sensitivity", "idss-3d", "--output", "latch.torque", "--rtol", bad)
        assert p.returncode == 2 and "--rtol" in p.stderr, p.stderr
        no_traceback(p)
