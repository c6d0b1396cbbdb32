"""Port metadata as data: each port's unit and frame, for the emitted modules.

A derivation's :class:`~derive.closed_form.Port` carries one description
sentence that ends with its SI unit in brackets ("velocity of M before
contact [m/s]") and names its axes in words.  :func:`port_row` turns it into
the row ``(name, shape, description, unit, frame)`` that the generated module
lists in INPUTS/OUTPUTS, so that the runtime reads the unit and the frame as
fields and never parses prose.

Frames (README "Frames and sign conventions"): every vector of the contact
is in main axes at contact and every vector of the latch in main axes at T,
unless the description names other axes; a DCM or quaternion's frame is
"from -> to"; a scalar has none ("").
"""

from __future__ import annotations

import re

from derive.closed_form import Port

_UNIT = re.compile(r"\s*\[([^\[\]]+)\]\s*$")

#: Axes named in descriptions, most specific first.
_AXES = (
    "main axes at contact",
    "main axes at t",
    "main axes at T",
    "inertial axes",
    "rendezvous axes",
    "port axes",
    "main axes",
)

#: Axes of a function's vectors whose description names none (or only "main axes").
_DEFAULT = {
    "contact_prescribed": "main axes at contact",
    "contact_torque_free": "main axes at contact",
    "impact_collision": "main axes at contact",
    "impact_response": "main axes at contact",
    "contact_impact_frictionless": "main axes at contact",
    "contact_impact_sticking": "main axes at contact",
    "latch": "main axes at T",
    "maneuver_rates": "main axes at t",
    "maneuver_angular_velocity": "main axes at t",
    "mechanism_wrench": "main axes at t",
    "cmc_velocity": "main axes",
}

#: Units a description cannot end with: the bracket of "1/2 quat x [0, Omega]"
#: is a quaternion, not a unit.
_UNITS = {("maneuver_rates", "quat_dot"): "1/s"}


def split_unit(description: str) -> tuple[str, str]:
    """``(prose, unit)`` of a description ending in "[unit]" ("1" without one)."""
    m = _UNIT.search(description)
    if m is None:
        return description, "1"
    return description[: m.start()], m.group(1)


def frame(function: str, port: Port, prose: str) -> str:
    """The axes a port is expressed in (see the module docstring)."""
    if port.shape == (1, 1):
        return ""
    # "from A to B" (a DCM) and "A -> B" / "A -> at B" (a DCM or a quaternion)
    pair = re.search(r"from (\w+ axes(?: at \w+)?) to (\w+ axes(?: at \w+)?)", prose)
    if pair:
        return f"{pair.group(1)} -> {pair.group(2)}"
    arrow = re.search(r"(\w+ axes at \w+) -> (?:(\w+ axes) )?at (\w+)", prose)
    if arrow:
        return f"{arrow.group(1)} -> {arrow.group(2) or 'main axes'} at {arrow.group(3)}"
    for axes in _AXES:
        if re.search(rf"\b{re.escape(axes)}\b", prose):
            if axes == "main axes":
                return _DEFAULT.get(function, axes)
            return "inertial" if axes == "inertial axes" else axes
    return _DEFAULT.get(function, "")


def port_row(function: str, port: Port) -> tuple[str, tuple[int, int], str, str, str]:
    """``(name, shape, description, unit, frame)`` of a port of ``function``."""
    if (function, port.name) in _UNITS:
        prose, unit = port.description, _UNITS[function, port.name]
    else:
        prose, unit = split_unit(port.description)
    return (port.name, port.shape, prose, unit, frame(function, port, prose))
