"""Rigid-body spacecraft docking dynamics (Grubin): runtime package.

Evaluates the closed forms emitted by ``derive`` into ``generated/``; this
package never imports sympy.
"""

from docking._validate import InputError
from docking.contact import ContactResult, contact
from docking.vehicle import Vehicle, inertia_tensor

__all__ = ["ContactResult", "InputError", "Vehicle", "contact", "inertia_tensor"]
__version__ = "0.1.0"
