"""Monte Carlo sweeps: batch path = scalar path, identical records whatever the
workers / chunking / scheduler, percentiles, CLI."""

from __future__ import annotations

import re
import sys

import numpy as np
import pytest

import independent as ind
from docking.io import schema
from docking.io.cli import main
from docking.io.scenario import builtin_dict, builtin_path
from docking.phases.simulate import simulate
from docking.studies import sweep as sw
from tests.conftest import loaded_idss_text

DISPERSIONS = """
[dispersions]
"rendezvous.velocity" = { distribution = "normal", sigma = [0.01, 0.005, 0.005] }
"rendezvous.attitude" = { distribution = "rotation", max_angle = 0.03 }
"rendezvous.inertia" = { distribution = "normal", sigma = [500, 500, 500], max_angle = 0.02 }
"main.mass" = { distribution = "uniform", low = 58000, high = 62000 }
"contact.main_point" = { distribution = "normal", sigma = 0.02 }
"latch.main_point" = { distribution = "normal", sigma = 0.01 }
[dispersions."rendezvous.angular_velocity"]
distribution = "uniform"
low = [0.0011, -0.00493, 0.0007]
high = [0.0031, -0.00293, 0.0027]
"""

LOADED = loaded_idss_text()


pytestmark = pytest.mark.usefixtures("compiled_cache")


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("sweep") / "idss-sweep.toml"
    p.write_text(LOADED + DISPERSIONS)
    return p


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(1e-300, float(np.max(np.abs(b)))))


def test_batch_path_matches_simulate_of_each_dispersed_scenario(sweep_file):
    spec = sw.load_spec(sweep_file, seed=7)
    rec = sw.run_chunk(spec, 40, 300)  # spans a partial compiled block
    for k in (40, 41, 200, 299):
        r = simulate(sw.dispersed_scenario(spec, k))
        j = k - 40
        assert rec["sample"][j] == k
        ref = {
            "contact_impulse": r.contact.impulse,
            "contact_torque": r.contact.torque,
            "latch_impulse": r.latch.impulse,
            "latch_torque": r.latch.torque,
            "final_rate": r.latch.OmegaC_T,
        }
        for name, want in ref.items():
            got = [rec[f"{name}.{a}"][j] for a in "xyz"]
            assert _rel(got, want) < 1e-12, name
        mech = np.linalg.norm(r.maneuver.mechanism_force, axis=1).max()
        assert _rel(rec["peak_mechanism_force"][j], mech) < 1e-12
        tq = np.linalg.norm(r.maneuver.mechanism_torque, axis=1).max()
        assert _rel(rec["peak_mechanism_torque"][j], tq) < 1e-12
        assert _rel(rec["theta_T"][j], np.linalg.norm(r.maneuver.rotation_vector[-1])) < 1e-12
        assert _rel(rec["contact_energy_loss"][j], r.contact.energy_loss) < 1e-12
        assert _rel(rec["latch_energy_loss"][j], r.latch.energy_loss) < 1e-12
    assert np.all(rec["latch_impulse"] > 1.0)  # the latch really carries loads here


@pytest.mark.parametrize("port", [None, "rotated"])
def test_port_records_are_the_port_transform_of_the_mechanism_loads(tmp_path, port):
    """peak_port_force and peak_port_moment: max over the samples of |C_pᵀ f_M| and
    |C_pᵀ (n_M - r_p × f_M)| (the moment about the interface point r_p), written
    out here from simulate()'s mechanism loads of each dispersed scenario, with
    the port point following the dispersed latch point unless [port] gives it."""
    text = LOADED + DISPERSIONS
    if port:
        text += "\n[port]\npoint = [9.5, 0.3, -0.1]\n"
        text += "attitude = { axis = [0.2, 0.9, 0.1], angle = 0.4 }\n"
    path = tmp_path / "port.toml"
    path.write_text(text)
    spec = sw.load_spec(path, seed=11, compiled=False)
    rec = sw.run_chunk(spec, 0, 3)
    for k in range(3):
        sc = sw.dispersed_scenario(spec, k)
        r = simulate(sc)
        if port:
            r_p = np.array([9.5, 0.3, -0.1])
            C_p = np.asarray(sc.port.attitude, dtype=float)
        else:
            r_p, C_p = np.asarray(sc.latch.main_point, dtype=float), np.eye(3)
        f, n = r.maneuver.mechanism_force, r.maneuver.mechanism_torque
        f_p = f @ C_p  # rows: C_pᵀ f
        n_p = (n - np.cross(r_p, f)) @ C_p
        assert _rel(rec["peak_port_force"][k], np.linalg.norm(f_p, axis=1).max()) < 1e-13
        assert _rel(rec["peak_port_moment"][k], np.linalg.norm(n_p, axis=1).max()) < 1e-13


def test_dispersed_full_docking_matches_independent_formulation(sweep_file):
    """Two dispersed samples against the scipy two-body formulation (independent/__init__.py)."""
    spec = sw.load_spec(sweep_file, seed=3)
    rec = sw.run_chunk(spec, 0, 2)
    import json

    for k in range(2):
        sc = sw.dispersed_scenario(spec, k)
        d = json.loads(json.dumps(spec.scenario))
        for key, val in sw._engine(spec).dispersions and ds_values(spec, k).items():
            section, name = key.split(".", 1)
            d[section][name] = val
        ref = ind.simulate(
            ind.from_scenario(d), samples=sc.maneuver.samples, rtol=1e-11, atol=1e-13
        )
        got_c = [rec[f"contact_impulse.{a}"][k] for a in "xyz"]
        assert _rel(got_c, ref["contact"]["impulse"]) < 1e-9
        got_l = [rec[f"latch_impulse.{a}"][k] for a in "xyz"]
        assert _rel(got_l, ref["latch"]["impulse"]) < 1e-6
        got_w = [rec[f"final_rate.{a}"][k] for a in "xyz"]
        assert _rel(got_w, ref["latch"]["OmegaC_T"]) < 1e-7


def ds_values(spec, k):
    from docking.studies import dispersions as ds

    s = ds.sample(sw._engine(spec).dispersions, spec.seed, np.array([k]))
    return {key: np.asarray(v[0]).tolist() for key, v in s.values.items()}


def test_contact_only_sweep_matches_independent_linear_solve(tmp_path):
    """No maneuver: the batched closed forms of Eqs. (1)-(10) against plain 18x18 solves."""
    text = builtin_path("paper-example-2").read_text()
    d = builtin_dict("paper-example-2")  # a sweep needs [dispersions]: added below
    assert "maneuver" in d
    d.pop("maneuver")
    d.pop("latch", None)
    d["contact"]["relative_velocity"] = [0.01, -0.02, 0.005]
    d["contact"]["relative_angular_velocity"] = [0.0, 0.0, -0.02]
    d["dispersions"] = {
        "contact.relative_velocity": {"distribution": "normal", "sigma": 0.01},
        "contact.relative_angular_velocity": {"distribution": "normal", "sigma": 0.005},
        "rendezvous.attitude": {"distribution": "rotation", "max_angle": 0.3},
        "main.inertia": {"distribution": "normal", "sigma": [50, 50, 50], "max_angle": 0.5},
    }
    del text
    res = sw.sweep(d, 500, seed=1)
    assert res.outputs == ("contact_impulse", "contact_torque", "contact_energy_loss")
    spec = sw.load_spec(d, seed=1)
    for k in (0, 123, 499):
        v = ds_values(spec, k)
        base = spec.scenario
        mn, rd, ct = base["main"], base["rendezvous"], base["contact"]

        def get(key, default, v=v):
            return np.asarray(v.get(key, default), float)

        ref = ind.solve_contact(
            float(mn["mass"]),
            get("main.inertia", mn["inertia"]),
            float(rd["mass"]),
            np.asarray(rd["inertia"], float),
            get("rendezvous.attitude", np.eye(3)),
            np.asarray(mn.get("velocity", [0, 0, 0]), float),
            np.asarray(mn.get("angular_velocity", [0, 0, 0]), float),
            np.asarray(rd.get("velocity", [0, 0, 0]), float),
            np.asarray(rd.get("angular_velocity", [0, 0, 0]), float),
            np.asarray(ct["main_point"], float),
            np.asarray(ct["rendezvous_point"], float),
            get("contact.relative_velocity", None),
            get("contact.relative_angular_velocity", None),
        )
        for name, key in (("contact_impulse", "impulse"), ("contact_torque", "torque")):
            got = [res.columns[f"{name}.{a}"][k] for a in "xyz"]
            assert _rel(got, ref[key]) < 1e-9


def test_records_identical_for_any_workers_chunking_and_scheduler(sweep_file):
    """2,000 full dockings: in-process, other chunking, a 2-process pool, a Dask LocalCluster."""
    from distributed import Client, LocalCluster

    n = 2000
    base = sw.sweep(sweep_file, n, seed=5, workers=1)
    assert len(base) == n
    runs = {
        "chunk 137": sw.sweep(sweep_file, n, seed=5, workers=1, chunk=137),
        "workers 2": sw.sweep(sweep_file, n, seed=5, workers=2),
    }
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        runs["dask 2"] = sw.sweep(
            sweep_file, n, seed=5, scheduler=cluster.scheduler_address, chunk=300
        )
        with Client(cluster) as client:
            # workers did the work, and never imported sympy
            info = client.run(
                lambda: ("docking.studies.sweep" in sys.modules, "sympy" in sys.modules)
            )
            assert len(info) == 2
            assert all(d for d, _ in info.values())
            assert not any(s for _, s in info.values())
    for name, res in runs.items():
        assert list(res.columns) == list(base.columns), name
        for k, col in base.columns.items():
            assert np.array_equal(res.columns[k], col), f"{name}: column {k}"
    other_seed = sw.sweep(sweep_file, 50, seed=6)
    assert not np.array_equal(
        other_seed.columns["contact_impulse"], base.columns["contact_impulse"][:50]
    )


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_cli_percentiles_match_numpy_on_the_written_file(sweep_file, tmp_path, capsys, suffix):
    out = tmp_path / f"records{suffix}"
    plots = tmp_path / "plots"
    argv = [
        "sweep",
        str(sweep_file),
        "--samples",
        "400",
        "--seed",
        "2",
        "--workers",
        "1",
        "--out",
        str(out),
    ]
    if suffix == ".csv":
        argv += ["--plot", str(plots)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    cols = sw.read_records(out)
    assert np.array_equal(cols["sample"], np.arange(400))
    outputs = [k for k in sw.OUTPUTS if k in cols]
    # free drift: no forces; a prescribed contact: none of an impact's outputs
    assert set(sw.OUTPUTS) - set(outputs) == {
        "peak_control_force",
        *schema.IMPACT_COLUMNS,
        *schema.CAPTURE_COLUMNS,
    }
    for name in outputs:
        a = cols[name]
        want = [np.percentile(a, p) for p in sw.PERCENTILES] + [a.max()]
        line = re.search(rf"^{name}\s+(.*)$", text, re.M)
        assert line, name
        printed = [float(x) for x in line.group(1).split()]
        assert np.allclose(printed, want, rtol=5e-6, atol=0), name
        exact = sw.percentiles(cols, [name])[name]
        assert list(exact.values()) == [float(w) for w in want]
    if suffix == ".csv":
        names = {p.name for p in plots.iterdir()}
        for name in outputs:
            assert f"hist_{name}.png" in names
        assert "scatter_contact_impulse.png" in names


def test_cli_errors_exit_2(sweep_file, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        LOADED + '\n[dispersions]\n"main.colour" = { distribution = "normal", sigma = 1 }\n'
    )
    assert main(["sweep", str(bad), "--samples", "10", "--workers", "1"]) == 2
    assert "dispersions.main.colour" in capsys.readouterr().err
    assert main(["sweep", str(sweep_file), "--samples", "10", "--out", "x.txt"]) == 2
    assert main(["sweep", str(sweep_file), "--samples", "0", "--workers", "1"]) == 2
