"""Many dockings at once (:func:`simulate_many`): the compiled, batched engine.

A Python loop over :func:`~docking.simulate` runs each docking on the CasADi
virtual machine unless the structure's compiled library is already on disk
(a few ms each, against ~0.3 ms compiled); after
:data:`docking.engine.evaluate.VM_HINT_AFTER` such runs of one structure it
says so once on stderr, but never compiles by itself inside a user's loop.
:func:`simulate_many` groups the scenarios by engine structure (the contact
model, profile kinds, number of control forces, output grid and integrator),
compiles each structure's engine once per machine (announced on stderr;
``docking compile SCENARIO`` does it ahead of time), and maps it over the
group with ``Function.map``.  The results are those of
:func:`~docking.simulate`, to round-off, in the order given.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from docking.engine import api as engine
from docking.io.scenario import Scenario, ScenarioError, builtin, builtin_names, load_scenario
from docking.model.validate import InputError
from docking.phases.simulate import SimulationResult, simulate

__all__ = ["simulate_many"]


def _scenario(item, j: int) -> Scenario:
    """scenarios[j] as a checked Scenario; errors name ``scenarios[j]``."""
    field = f"scenarios[{j}]"
    if isinstance(item, Scenario):
        sc = item
    elif isinstance(item, str) and item in builtin_names():
        sc = builtin(item)
    elif isinstance(item, (str, Path)):
        try:
            sc = load_scenario(item)
        except InputError as exc:
            raise InputError(f"{field}: {exc.field}", exc.reason) from exc
    else:
        raise InputError(
            field, f"expected a Scenario, a built-in name or a TOML path, got {type(item).__name__}"
        )
    problems = sc.problems()
    if problems:
        raise ScenarioError([InputError(f"{field}: {e.field}", e.reason) for e in problems])
    return sc


def simulate_many(
    scenarios: Iterable[Scenario | str | Path], *, compiled: bool = True
) -> list[SimulationResult]:
    """Run many scenarios; the same results as ``[simulate(s) for s in scenarios]``.

    Scenarios of one engine structure run as one batch through the engine
    mapped with ``Function.map``; ``compiled=True`` (the default) compiles
    that engine to C once per machine (the VM without a C compiler),
    ``compiled=False`` keeps the VM.  Scenarios the engine does not cover run
    one by one through :func:`~docking.simulate`.

    Raises
    ------
    InputError
        A bad scenario, its field prefixed with ``scenarios[j]``.
    """
    if isinstance(scenarios, (str, Path, Scenario)):
        raise InputError("scenarios", "expected a sequence of scenarios (use simulate() for one)")
    if not isinstance(compiled, bool):
        raise InputError("compiled", f"must be True or False, got {compiled!r}")
    items = [_scenario(item, j) for j, item in enumerate(scenarios)]
    results: list[SimulationResult | None] = [None] * len(items)
    groups: dict[engine.Structure, list[int]] = {}
    for j, sc in enumerate(items):
        if engine.supports(sc):
            groups.setdefault(engine.structure(sc), []).append(j)
        else:
            results[j] = simulate(sc)
    for index in groups.values():
        batch = [items[j] for j in index]
        for j, (c, m, la) in zip(index, engine.run_many(batch, compiled), strict=True):
            results[j] = SimulationResult(items[j], c, m, la)
    return results  # type: ignore[return-value]
