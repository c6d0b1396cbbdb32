"""benchmarks/results.json and results-sensitivity.json are well-formed and the
README's table is generated from them."""

from __future__ import annotations

import json

from benchmarks import targets
from tests.conftest import ROOT


def _results() -> dict:
    return json.loads((ROOT / "benchmarks" / "results.json").read_text())


def test_results_hold_each_figure_its_baseline_and_target():
    res = _results()
    names = [f["name"] for f in res["figures"]]
    for key in ("contact() prescribed", "contact() torque-free", "simulate()", "docking sweep"):
        assert any(n.startswith(key) for n in names), key
    assert any(n.startswith("cold start") for n in names)
    for f in res["figures"]:
        assert f["baseline"] and f["baseline_value"] > 0 and f["value"] > 0
        # "met" is what the figure says, never a hand-set flag
        ok = f["value"] >= f["target"] if f["better"] == "higher" else f["value"] <= f["target"]
        assert f["met"] == ok, f["name"]


def test_sensitivity_results_hold_each_figure_its_baseline_and_target():
    res = json.loads(targets.SENSITIVITY.read_text())
    names = [f["name"] for f in res["figures"]]
    assert any(n.startswith("sensitivity(): full Jacobian") for n in names)
    assert any(n.startswith("lincov()") for n in names)
    for f in res["figures"]:
        assert f["baseline"] and f["baseline_value"] > 0 and f["value"] > 0
        ok = f["value"] >= f["target"] if f["better"] == "higher" else f["value"] <= f["target"]
        assert f["met"] == ok, f["name"]


def test_readme_table_is_generated_from_results_json():
    text = (ROOT / "README.md").read_text()
    assert targets.readme_with_table(text, targets.load_results()) == text, (
        "README.md's performance table is stale: run python -m benchmarks targets (or sensitivity)"
    )
    for res in targets.load_results():  # every result file is in the table
        for f in res["figures"]:
            assert f["name"] in text, f["name"]
