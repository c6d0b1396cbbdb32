"""What the tables and files show (issue 24, item 9): no negative zeros, and a
load that is zero has no margin to print, not "inf"."""

from __future__ import annotations

import csv

import docking
from docking.io import report, summary
from docking.io.scenario import builtin_dict


def _cells(text: str) -> list[str]:
    return text.replace("[", " ").replace("]", " ").replace(",", " ").split()


def test_the_maneuver_csv_has_no_negative_zeros(tmp_path):
    # Example 2's relative motion is planar: many components are exactly zero
    path = report.write_csv(docking.simulate("paper-example-2"), tmp_path)
    with path.open() as fh:
        rows = list(csv.reader(fh))[1:]
    cells = [c for r in rows for c in r]
    assert cells and "-0" not in cells
    assert any(float(c) == 0 for c in cells)


def test_a_zero_peak_has_no_margin_and_the_summary_no_negative_zero():
    d = builtin_dict("paper-example-1")
    d["limits"] = {"control_force": 10.0, "latch_torque": 100.0}  # no control forces: peak 0
    result = docking.simulate(docking.Scenario.from_dict(d, name="limits"))
    text = summary.summary(result)
    row = next(ln for ln in text.splitlines() if ln.strip().startswith("control_force"))
    assert "(no load)" in row and "inf" not in row
    row = next(ln for ln in text.splitlines() if ln.strip().startswith("latch_torque"))
    peak = report.peaks(result)["latch_torque"]["value"]
    assert row.split()[-1] == f"{report.margin(100.0, peak):.3g}"  # finite: 100 vs 50 N m s
    assert "-0" not in _cells(text)


def test_elasticities_of_zero_derivatives_show_no_negative_zero():
    import numpy as np

    from docking.studies.sensitivity_result import table

    # Example 1's contact impulse has exactly-zero derivatives that come out as -0.0
    sens = docking.sensitivity("paper-example-1", ["contact.impulse"], ["main.velocity"])
    E = np.ravel(sens.elasticity("contact.impulse", "main.velocity"))
    assert np.any((E == 0) & np.signbit(E))  # the case the table must clean
    assert "-0" not in _cells(table(sens))


def test_plain_progress_ends_with_the_final_count(monkeypatch, capsys):
    import builtins

    from docking.studies import pool

    real = builtins.__import__

    def no_tqdm(name, *args, **kwargs):
        if name == "tqdm":
            raise ImportError("tqdm is not installed")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_tqdm)
    bar = pool.progress(300, enabled=True)
    for _ in range(3):
        bar.update(100)
    bar.close()
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "100/300 samples" and lines[-1] == "300/300 samples"


def test_the_latex_writes_no_ascii_formulas_in_text():
    # "->" in text mode typesets as "-¿"; "q''" and "rate of nu" are formulas
    import re
    from pathlib import Path

    import generated

    for tex in sorted(Path(generated.__file__).parent.joinpath("latex").glob("*.tex")):
        text = re.sub(r"\$[^$]*\$", "", tex.read_text(encoding="utf-8"))
        for ascii_formula in ("->", "q''", "rate of nu", " x F_k"):
            assert ascii_formula not in text, (tex.name, ascii_formula)
