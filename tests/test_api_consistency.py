"""One API across entry points (issue 24, item 6): every study accepts a
Scenario, results print briefly, the dict methods are not shadowed, and the
command line reports its version and every exit code."""

from __future__ import annotations

import numpy as np
import pytest

import docking
from docking.io.cli import main
from docking.io.scenario import builtin_dict

DISP = {"rendezvous.mass": {"distribution": "normal", "sigma": 25.0}}


def _scenario(name: str = "paper-example-1") -> docking.Scenario:
    return docking.Scenario.from_dict(builtin_dict(name), name=name)


def test_lincov_accepts_a_scenario_as_the_other_studies_do():
    sc = _scenario()
    via_object = docking.lincov(sc, ["latch.V_T"], dispersions=DISP)
    d = builtin_dict("paper-example-1")
    d["dispersions"] = DISP
    via_dict = docking.lincov(d, ["latch.V_T"])
    assert np.array_equal(via_object.covariance, via_dict.covariance)
    assert np.max(via_object.sigma["latch.V_T"]) > 0


def test_lincov_of_a_scenario_without_dispersions_names_them():
    with pytest.raises(docking.InputError) as err:
        docking.lincov(_scenario())
    assert err.value.field == "dispersions"


def test_sensitivity_keeps_the_dict_methods_and_prints_briefly():
    sens = docking.sensitivity(_scenario(), ["latch.V_T"], ["rendezvous.mass"])
    assert list(sens.keys()) == ["latch.V_T"]
    (block,) = sens.values()  # the dict method: the nominal outputs are `nominal`
    assert set(block) == {"rendezvous.mass"}
    assert np.shape(sens.nominal["latch.V_T"]) == (3,)
    assert len(repr(sens)) < 200


def test_results_print_briefly():
    sc = _scenario("idss-3d")
    assert len(repr(docking.simulate(sc).maneuver)) < 300
    assert len(repr(docking.lincov(sc, dispersions=DISP))) < 200


def test_version_and_the_exit_codes_in_the_help(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"docking {docking.__version__}"
    assert main(["--help"]) == 0
    assert "130 interrupted" in " ".join(capsys.readouterr().out.split())
