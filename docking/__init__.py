"""Rigid-body spacecraft docking dynamics (Grubin): runtime package.

Evaluates the closed forms emitted by ``derive`` into ``generated/``; this
package never imports sympy.
"""

from docking._validate import InputError
from docking.contact import ContactResult, contact
from docking.covariance import lincov  # linear covariance of a sweep scenario
from docking.forces import ControlForce, ManeuverState
from docking.latch import latch  # shadows the submodule name
from docking.latex import latex  # shadows the submodule name; `from docking.latex import X` works
from docking.maneuver import ManeuverResult
from docking.optimize import (  # shadows the submodule name; `from docking.optimize import X` works
    OptimizationError,
    OptimizationResult,
    optimize,
)
from docking.scenario import (
    ContactSpec,
    LatchSpec,
    ManeuverSpec,
    Scenario,
    ScenarioError,
    load_scenario,
)
from docking.sensitivities import sensitivity  # exact derivatives (AD through the engine)
from docking.simulate import LatchResult, SimulationResult, simulate  # shadows the submodule name
from docking.sweep import SweepResult, SweepSpec  # docking.sweep.sweep runs one
from docking.vehicle import Vehicle, inertia_tensor
from docking.version import VERSION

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
