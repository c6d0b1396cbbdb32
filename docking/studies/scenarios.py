"""What the studies take as a scenario: a :class:`~docking.Scenario`, a
built-in name, a TOML path or a dict, checked once (every problem raised
together as a :class:`~docking.ScenarioError`)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from docking.io.scenario import Scenario, ScenarioError, builtin, builtin_names, load_scenario
from docking.model.validate import InputError


def checked_scenario(scenario: Scenario | str | Path | Mapping) -> Scenario:
    """A checked :class:`~docking.Scenario` from itself, a built-in name, a TOML
    path or a dict (:class:`~docking.ScenarioError` with every problem)."""
    if isinstance(scenario, Scenario):
        sc = scenario
    elif isinstance(scenario, Mapping):
        sc = Scenario.from_dict(scenario)
    elif isinstance(scenario, str) and scenario in builtin_names():
        sc = builtin(scenario)
    elif isinstance(scenario, (str, Path)):
        sc = load_scenario(scenario)
    else:
        raise InputError(
            "scenario",
            f"expected a Scenario, a built-in name, a TOML path or a dict, got {scenario!r}",
        )
    problems = sc.problems()
    if problems:
        raise ScenarioError(problems)
    return sc
