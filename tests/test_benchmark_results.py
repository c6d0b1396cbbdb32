"""benchmarks/results.json and results-sensitivity.json are well-formed, every
figure is judged on the median of equal, interleaved runs, and the README's
table is generated from them."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys

import pytest

from benchmarks import Side, figure, interleaved, loaded_library, sides, targets, value_of
from tests.conftest import ROOT

SIDE_KEYS = {"label", "unit", "median", "min", "max", "runs"}


def _files() -> list[dict]:
    return [json.loads(p.read_text()) for p in (targets.RESULTS, targets.SENSITIVITY)]


def _figures() -> list[dict]:
    return [f for res in _files() for f in res["figures"]]


def test_results_hold_the_figures_of_every_target():
    names = [f["name"] for f in json.loads(targets.RESULTS.read_text())["figures"]]
    for key in (
        "contact() prescribed",
        "contact() torque-free",
        "simulate()",
        "docking sweep",
        "cold start",
    ):
        assert any(n.startswith(key) for n in names), key
    names = [f["name"] for f in json.loads(targets.SENSITIVITY.read_text())["figures"]]
    assert any(n.startswith("sensitivity(): full Jacobian") for n in names)
    assert any(n.startswith("lincov()") for n in names)


@pytest.mark.parametrize("f", _figures(), ids=lambda f: f["name"][:40])
def test_every_figure_has_both_sides_with_equal_runs(f):
    assert f["statistic"] == "median"
    for side in ("measured", "baseline"):
        s = f[side]
        assert s is not None, f"{f['name']}: no {side} side"
        assert set(s) >= SIDE_KEYS, (side, set(s))
        assert s["label"] and s["unit"] == "s"
        assert 0 < s["min"] <= s["median"] <= s["max"], (side, s)
        assert isinstance(s["runs"], int) and s["runs"] >= 3
    assert f["measured"]["runs"] == f["baseline"]["runs"]


@pytest.mark.parametrize("f", _figures(), ids=lambda f: f["name"][:40])
def test_met_follows_from_the_medians_and_the_target(f):
    m, b = f["measured"]["median"], f["baseline"]["median"]
    # the value recomputed from the two medians by hand, formula by formula
    by_hand = {
        "scale * measured": f["scale"] * m,
        "scale / measured": f["scale"] / m,
        "baseline / measured": b / m,
        "measured / baseline": m / b,
    }[f["formula"]]
    assert math.isclose(f["value"], by_hand, rel_tol=1e-12), f["name"]
    ok = by_hand >= f["target"] if f["better"] == "higher" else by_hand <= f["target"]
    assert f["met"] is ok, f["name"]
    # the median of the runs (or median over median) lies within the range of the runs
    # (or of the run pairs' ratios): the median is monotone and homogeneous
    assert f["min"] * (1 - 1e-12) <= f["value"] <= f["max"] * (1 + 1e-12), f["name"]


def test_a_ratio_is_median_over_median_and_its_range_the_run_pairs():
    t_meas = (1.0, 2.0, 10.0)  # median 2
    t_base = (30.0, 40.0, 50.0)  # median 40
    f = figure(
        "x",
        "x",
        25.0,
        "higher",
        "baseline / measured",
        sides_of("a", t_meas),
        sides_of("b", t_base),
    )
    assert f["value"] == 20.0  # 40 / 2, not best over best (30 / 1) nor a mean
    assert not f["met"]  # 20 < 25: missed on the median, though 30 / 1 would pass
    assert (f["min"], f["max"]) == (5.0, 30.0)  # 50 / 10 and 30 / 1
    runs = sides_of("a", (0.5e-3, 0.8e-3, 0.7e-3))
    g = figure("y", "ms", 0.6, "lower", "scale * measured", runs, scale=1e3)
    assert math.isclose(g["value"], 0.7) and not g["met"]
    assert math.isclose(g["min"], 0.5) and math.isclose(g["max"], 0.8)
    unequal = sides_of("a", (1, 2)), sides_of("b", (1,))
    with pytest.raises(ValueError, match="runs"):
        figure("z", "x", 1, "higher", "baseline / measured", *unequal)
    assert value_of("scale / measured", 0.5, None, 100.0) == 200.0


def sides_of(label: str, times: tuple[float, ...]) -> Side:
    return Side(label, tuple(float(t) for t in times))


def test_interleaved_alternates_and_gives_every_side_the_same_runs():
    calls: list[str] = []
    a, b = interleaved([lambda: calls.append("a"), lambda: calls.append("b")], 4, warmup=True)
    assert calls == ["a", "b"] + ["a", "b"] * 4  # the warm-up, then A B A B ...
    assert len(a) == len(b) == 4
    ticks = iter(range(100))
    (s,) = sides([("t", lambda: None)], 3, clock=lambda: float(next(ticks)), warmup=False)
    assert s.times == (1.0, 1.0, 1.0) and s.record()["runs"] == 3
    with pytest.raises(ValueError, match="at least 1"):
        interleaved([lambda: None], 0)


def test_table_shows_median_range_baseline_and_met():
    for res in targets.load_results():
        text = targets.table(res)
        assert "| figure | target | median | min-max | baseline median | met |" in text
        for f in res["figures"]:
            (line,) = [r for r in text.splitlines() if r.startswith(f"| {f['name']} |")]
            cells = [c.strip() for c in line.strip("|").split("|")]
            assert cells[2] == f"{f['value']:.4g} {f['unit']}"
            assert cells[3] == f"{f['min']:.4g}-{f['max']:.4g}"
            assert cells[4].startswith(f["baseline"]["label"])
            assert f"({f['measured']['runs']} runs each)" in cells[4]
            assert cells[5] == ("yes" if f["met"] else "**no**")


def test_readme_table_is_generated_from_results_json():
    text = (ROOT / "README.md").read_text()
    assert targets.readme_with_table(text, targets.load_results()) == text, (
        "README.md's performance table is stale: run python -m benchmarks.targets --readme"
    )


def test_a_missed_target_is_reported(monkeypatch, capsys):
    """python -m benchmarks exits 1 and names a figure whose median misses."""
    import benchmarks.__main__ as entry

    missed = figure("slow", "x", 2.0, "higher", "baseline / measured",
                    sides_of("a", (1.0, 1.0, 1.0)), sides_of("b", (1.5, 1.5, 9.0)))  # fmt: skip
    fake = type(sys)("benchmarks.fake")
    fake.NAME = "fake"
    fake.main = lambda: [missed]
    monkeypatch.setattr(entry, "MODULES", ("benchmarks.fake",))
    monkeypatch.setitem(sys.modules, "benchmarks.fake", fake)
    assert entry.main(["fake"]) == 1
    assert "target missed on the median: slow" in capsys.readouterr().err


def test_the_compiled_field_says_what_ran(compiled_cache):
    """benchmarks.sweep's ``compiled`` reads the libraries this process loaded: True
    after the compiled lane kernel ran, False in a process that ran the VM only."""
    from docking.engine import compiled as cc

    if shutil.which(cc.compiler_command(None)) is None:
        pytest.skip("no C compiler: the lane kernel cannot be compiled")
    import numpy as np

    import independent as ind
    from docking.engine import api as engine

    code = (
        "import numpy as np, independent as ind\n"
        "from benchmarks import loaded_library\n"
        "from docking.engine import api as engine\n"
        "n = engine.CLOSED_FORM_BLOCK\n"
        "a = ind.random_contact_args(n, np.random.default_rng(0), distinct=8)\n"
        "engine.closed_form('contact_prescribed', a, n, compiled=False)\n"
        "print(loaded_library('contact_prescribed'))\n"
    )
    vm = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert vm.returncode == 0, vm.stderr
    assert vm.stdout.split()[-1] == "False"
    n = engine.CLOSED_FORM_BLOCK
    a = ind.random_contact_args(n, np.random.default_rng(0), distinct=8)
    engine.closed_form("contact_prescribed", a, n, compiled=True)
    assert loaded_library("contact_prescribed") is True


def test_the_sweep_baseline_in_pieces_solves_the_same_systems():
    """benchmarks.sweep solves its 10^6 cases in batches (memory): the pieces
    give the numbers of one batched solve, bit for bit, including a short last one."""
    import numpy as np

    import independent as ind
    from benchmarks.sweep import numpy_contact

    a = ind.random_contact_args(23, np.random.default_rng(3))
    whole = numpy_contact(a, chunk=23)
    np.testing.assert_array_equal(numpy_contact(a, chunk=5), whole)
    assert whole.shape == (23, 18) and np.all(np.isfinite(whole))
