"""Rigid-body spacecraft docking dynamics (Grubin): runtime package.

Evaluates the closed forms emitted by ``derive`` into ``generated/``; this
package never imports sympy.

The public names are loaded on first use (PEP 562), so that a command needs
only the modules it uses: ``docking run`` never imports the sweep,
covariance or optimisation modules.
"""

from __future__ import annotations

import importlib
import sys
import types

from docking.version import VERSION

#: Public name -> the module defining it.
_SOURCES = {
    "InputError": "docking._validate",
    "ContactResult": "docking.contact",
    "contact": "docking.contact",
    "lincov": "docking.covariance",  # linear covariance of a sweep scenario
    "ControlForce": "docking.forces",
    "ManeuverState": "docking.forces",
    "latch": "docking.latch",
    "latex": "docking.latex",
    "ManeuverResult": "docking.maneuver",
    "OptimizationError": "docking.optimize",
    "OptimizationResult": "docking.optimize",
    "optimize": "docking.optimize",
    "ContactSpec": "docking.scenario",
    "LatchSpec": "docking.scenario",
    "ManeuverSpec": "docking.scenario",
    "Scenario": "docking.scenario",
    "ScenarioError": "docking.scenario",
    "load_scenario": "docking.scenario",
    "sensitivity": "docking.sensitivities",  # exact derivatives (AD through the engine)
    "LatchResult": "docking.simulate",
    "SimulationResult": "docking.simulate",
    "simulate": "docking.simulate",
    "SweepResult": "docking.sweep",  # docking.sweep.sweep runs one
    "SweepSpec": "docking.sweep",
    "Vehicle": "docking.vehicle",
    "inertia_tensor": "docking.vehicle",
}

#: Submodules whose public function has their name: ``docking.latch`` is the
#: function (``from docking.latch import X`` still imports the module).
_SHADOWED = frozenset({"contact", "latch", "latex", "optimize", "simulate"})

__all__ = ["ContactResult", "InputError", "Vehicle", "contact", "inertia_tensor", "latex"]
__all__ += ["latch"]
__all__ += [
    "ContactSpec",
    "ControlForce",
    "LatchResult",
    "LatchSpec",
    "ManeuverResult",
    "ManeuverSpec",
    "ManeuverState",
    "Scenario",
    "ScenarioError",
    "SimulationResult",
    "load_scenario",
    "simulate",
]
__all__ += ["SweepResult", "SweepSpec"]
__all__ += ["OptimizationError", "OptimizationResult", "optimize"]
__all__ += ["lincov", "sensitivity"]
__version__ = VERSION


def __getattr__(name: str):
    source = _SOURCES.get(name)
    if source is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(source), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_SOURCES))


class _Package(types.ModuleType):
    """The package module: importing a shadowed submodule binds its function."""

    def __setattr__(self, name: str, value) -> None:
        if (
            name in _SHADOWED
            and isinstance(value, types.ModuleType)
            and value.__name__ == f"{__name__}.{name}"
        ):
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
