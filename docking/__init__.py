"""Rigid-body spacecraft docking dynamics (Grubin): runtime package.

Evaluates the closed forms emitted by ``derive`` into ``generated/``; this
package never imports sympy.

The public names are loaded on first use (PEP 562), so that a command needs
only the modules it uses: ``docking run`` never imports the sweep,
covariance or optimisation modules.
"""

from __future__ import annotations

import importlib

from docking.version import VERSION

#: Public name -> the module defining it.
_SOURCES = {
    "InputError": "docking.model.validate",
    "ContactResult": "docking.model.results",
    "contact": "docking.phases.contact",
    "lincov": "docking.studies.covariance",  # linear covariance of a sweep scenario
    "ControlForce": "docking.phases.forces",
    "ManeuverState": "docking.phases.forces",
    "latch": "docking.phases.latch",
    "latex": "docking.io.latex",
    "ManeuverResult": "docking.model.results",
    "OptimizationError": "docking.studies.optimize",
    "OptimizationResult": "docking.studies.optimize",
    "optimize": "docking.studies.optimize",
    "ContactSpec": "docking.io.scenario",
    "LatchSpec": "docking.io.scenario",
    "ManeuverSpec": "docking.io.scenario",
    "Scenario": "docking.io.scenario",
    "ScenarioError": "docking.io.scenario",
    "load_scenario": "docking.io.scenario",
    "sensitivity": "docking.studies.sensitivities",  # exact derivatives (AD through the engine)
    "LatchResult": "docking.model.results",
    "SimulationResult": "docking.phases.simulate",
    "simulate": "docking.phases.simulate",
    "simulate_many": "docking.phases.many",
    "SweepResult": "docking.studies.sweep",  # docking.studies.sweep.sweep runs one
    "SweepSpec": "docking.studies.sweep",
    "Vehicle": "docking.model.vehicle",
    "inertia_tensor": "docking.model.vehicle",
    "capture": "docking.phases.compliant",  # compliant contact until capture or escape
    "CaptureResult": "docking.model.compliant_result",
    "CaptureEpisode": "docking.model.compliant_result",
}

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
    "simulate_many",
]
__all__ += ["SweepResult", "SweepSpec"]
__all__ += ["OptimizationError", "OptimizationResult", "optimize"]
__all__ += ["lincov", "sensitivity"]
__all__ += ["CaptureEpisode", "CaptureResult", "capture"]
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
