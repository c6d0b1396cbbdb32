"""Grid studies (issue 24, item 3): ``distribution = "grid"`` runs the full
factorial of the grid inputs, random dispersions riding along as replicates;
records carry the grid point, and a two-input grid gets heat-maps."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import docking
from docking.io.cli import main
from docking.io.scenario import builtin_dict
from docking.studies import dispersions as ds
from docking.studies import sweep as sw

MASSES = [9000.0, 10000.0, 11000.0]
GRID = {
    "rendezvous.mass": {"distribution": "grid", "values": MASSES},
    "rendezvous.velocity": {
        "distribution": "grid",
        "low": [-0.05, 0.0, 0.0],
        "high": [-0.15, 0.0, 0.0],
        "count": 2,
    },
}


def _sweep_dict(extra: dict | None = None) -> dict:
    d = builtin_dict("paper-example-1")
    d["dispersions"] = {**GRID, **(extra or {})}
    return d


def _parse(table: dict):
    sc = docking.Scenario.from_dict(builtin_dict("paper-example-1"))
    return ds.parse(table, sc)


def test_the_samples_run_the_full_factorial_and_replicates_repeat_it():
    disp = _parse({**GRID, "main.mass": {"distribution": "normal", "sigma": 10.0}})
    assert ds.grid_size(disp) == 6 and ds.grid_keys(disp) == (
        "rendezvous.mass",
        "rendezvous.velocity",
    )
    s = ds.sample(disp, 0, np.arange(12))
    m, vx = s.columns["rendezvous.mass"], s.columns["rendezvous.velocity.x"]
    first = set(zip(m[:6], vx[:6], strict=True))
    assert first == set(itertools.product(MASSES, [-0.05, -0.15]))  # every point once
    assert np.array_equal(m[6:], m[:6]) and np.array_equal(vx[6:], vx[:6])
    assert np.array_equal(s.columns["grid_point"], np.arange(12) % 6)
    main_mass = s.columns["main.mass"]  # the random dispersion differs between replicates
    assert np.all(main_mass[6:] != main_mass[:6])
    # the first key varies slowest
    assert list(m[:6]) == [9000.0, 9000.0, 10000.0, 10000.0, 11000.0, 11000.0]


@pytest.mark.parametrize(
    ("spec", "field"),
    [
        ({"distribution": "grid", "values": [1.0, -2.0]}, "dispersions.rendezvous.mass.values[1]"),
        (
            {"distribution": "grid", "values": [1.0, float("nan")]},
            "dispersions.rendezvous.mass.values[1]",
        ),
        ({"distribution": "grid", "values": []}, "dispersions.rendezvous.mass.values"),
        ({"distribution": "grid", "values": "9000"}, "dispersions.rendezvous.mass.values"),
        (
            {"distribution": "grid", "values": [1.0], "count": 2},
            "dispersions.rendezvous.mass.count",
        ),
        ({"distribution": "grid", "low": 1.0, "high": 2.0}, "dispersions.rendezvous.mass.count"),
        (
            {"distribution": "grid", "low": 1.0, "high": 2.0, "count": 0},
            "dispersions.rendezvous.mass.count",
        ),
        (
            {"distribution": "grid", "low": 1.0, "high": 2.0, "count": 2.5},
            "dispersions.rendezvous.mass.count",
        ),
        (
            {"distribution": "grid", "values": [1.0], "sigma": 2},
            "dispersions.rendezvous.mass.sigma",
        ),
    ],
)
def test_bad_grids_name_the_field(spec, field):
    with pytest.raises(docking.InputError) as err:
        _parse({"rendezvous.mass": spec})
    assert err.value.field == field


def test_grids_of_tensors_and_attitudes_are_refused_by_name():
    with pytest.raises(docking.InputError) as err:
        _parse({"rendezvous.attitude": {"distribution": "grid", "values": [[0, 0, 0]]}})
    assert err.value.field == "dispersions.rendezvous.attitude.distribution"


def test_each_grid_record_is_the_docking_at_that_point():
    res = sw.sweep(_sweep_dict(), 6, workers=1, compiled=False)
    c = res.columns
    for k in range(6):
        d = builtin_dict("paper-example-1")
        d["rendezvous"]["mass"] = float(c["rendezvous.mass"][k])
        d["rendezvous"]["velocity"] = [float(c[f"rendezvous.velocity.{a}"][k]) for a in "xyz"]
        want = docking.simulate(docking.Scenario.from_dict(d))
        got = c["contact_impulse"][k]
        assert abs(got - np.linalg.norm(want.contact.impulse)) <= 1e-12 * abs(got)
    assert "grid_point" not in res.inputs  # a key, not a dispersed input


def test_the_sample_count_must_be_a_multiple_of_the_grid():
    with pytest.raises(docking.InputError) as err:
        sw.sweep(_sweep_dict(), 7, workers=1, compiled=False)
    assert err.value.field == "--samples" and "multiple of the 6 points" in err.value.reason


def test_lincov_refuses_a_grid_by_name():
    with pytest.raises(docking.InputError) as err:
        docking.lincov(_sweep_dict())
    assert err.value.field == "dispersions.rendezvous.mass.distribution"


def test_a_two_input_grid_sweep_with_replicates_from_the_cli(tmp_path, capsys):
    import csv

    import tomli_w

    path = tmp_path / "grid.toml"
    extra = {"main.mass": {"distribution": "normal", "sigma": 50.0}}
    path.write_bytes(tomli_w.dumps(_sweep_dict(extra)).encode())
    out, figs = tmp_path / "runs.csv", tmp_path / "fig"
    code = main(
        ["sweep", str(path), "-n", "12", "--workers", "1", "--out", str(out), "--plot", str(figs)]
    )
    assert code == 0, capsys.readouterr().err
    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["grid_point"]) for r in rows] == [k % 6 for k in range(12)]
    heat = figs / "grid_contact_impulse.png"
    assert heat.stat().st_size > 5000
    # without -n the grid runs once per point
    assert main(["sweep", str(path), "--workers", "1"]) == 0
    assert "6 samples" in capsys.readouterr().out
    assert main(["sweep", str(path), "-n", "5", "--workers", "1"]) == 2
    assert "--samples" in capsys.readouterr().err
