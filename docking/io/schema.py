"""The scenario schema: one row per key of a scenario file.

:data:`FIELDS` is the one table of the file format.  Each :class:`Field` gives
a dotted key (``main.mass``, ``maneuver.rtol``; ``maneuver.force[].k_rate``
for a key of every ``[[maneuver.force]]``), its kind and shape, its range,
its default, its unit and frame, the engine slot it fills as it stands, and a
description.  Everything else reads this table:

- :mod:`docking.io.scenario` checks every field by :meth:`Field.check`, both
  in the Spec classes (Python) and in the error-collecting dict parser (files);
- the engine's key-to-slot map (:data:`SCENARIO_KEYS`), the differentiable
  inputs of :mod:`docking.studies.sensitivities` (:data:`INPUTS`,
  :data:`FORCE_INPUTS`, :data:`SLOTS`) and the units of reports and sweep
  columns (:data:`UNITS`, :data:`OUTPUTS`);
- the CLI help, and ``docs/scenario.md``, printed by
  ``python -m docking.io.schema docs/scenario.md``.

Adding a scenario key is adding its row here and its physics where it acts.
The symbols are those of the paper: U0, Λ0, u0, λ0 (Eqs. 1-10), q̇_c and ν0
(Eqs. 3, 4, 21), the control forces of Eq. (44), the latching point P_L
(Eqs. 23-33).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from docking.model import validate as v
from docking.phases.bezier import Bezier
from docking.phases.profiles import ROTATIONS, TRANSLATIONS

#: Contact models: "prescribed" (Eqs. 1-10), "torque-free" (the appendix),
#: "impact" (a point impact: Stronge's energetic restitution, Coulomb friction)
#: or "compliant" (free flight and Kelvin-Voigt contact of probes and guides
#: until capture or escape, issue 22).
MODELS: tuple[str, ...] = ("prescribed", "torque-free", "impact", "compliant")
#: The keys of [contact] that only the impact model takes (required by it).
IMPACT_KEYS: tuple[str, ...] = ("contact.normal", "contact.restitution", "contact.friction")
#: The keys of [contact] that are outputs, not inputs, of the impact model.
IMPACT_OUTPUTS: tuple[str, ...] = ("contact.relative_velocity", "contact.relative_angular_velocity")
#: The keys of [contact] that only the compliant model takes (sub-tables included).
COMPLIANT_KEYS: tuple[str, ...] = (
    "contact.stiffness",
    "contact.damping",
    "contact.friction_velocity",
    "contact.duration",
    "contact.probe",
    "contact.guide",
    "contact.capture",
)
#: The keys the compliant model requires (damping or restitution: exactly one).
COMPLIANT_REQUIRED: tuple[str, ...] = (
    "contact.stiffness",
    "contact.duration",
    "contact.probe",
    "contact.guide",
    "contact.capture",
)
#: ``contact.friction_velocity`` when not given: v_s [m/s] of the regularised Coulomb law.
FRICTION_VELOCITY = 1e-3
#: Guide shapes of the compliant model.
GUIDE_SHAPES: tuple[str, ...] = ("plane", "cone")
#: Arrays of tables: ``[[name]]``; their rows are keyed ``name[].key``.
ARRAYS: tuple[str, ...] = ("maneuver.force", "contact.probe", "contact.guide")
#: Integrators of the maneuver (docking.phases.maneuver.integrate).
METHODS: tuple[str, ...] = ("cvodes", "erk")
#: The bodies a control force acts on (``maneuver.force[].body``).
FORCE_BODIES: tuple[str, ...] = ("main", "rendezvous")
#: Most output times of a maneuver.
MAX_SAMPLES = 100_000

#: Marks a key that must be given.
REQUIRED = object()


@dataclass(frozen=True)
class Range:
    """A closed interval [low, high]; ``open_low`` excludes ``low`` (x > low)."""

    low: float = -math.inf
    high: float = math.inf
    open_low: bool = False
    open_high: bool = False

    def __contains__(self, x: float) -> bool:
        above = x > self.low if self.open_low else x >= self.low
        below = x < self.high if self.open_high else x <= self.high
        return bool(above and below)

    @property
    def text(self) -> str:
        if self.high == math.inf:
            return f"{'>' if self.open_low else '>='} {_num(self.low)}"
        left = "(" if self.open_low else "["
        right = ")" if self.open_high else "]"
        return f"{left}{_num(self.low)}, {_num(self.high)}{right}"

    def reason(self, x: Any) -> str:
        """The error text for a value outside the range."""
        if self.open_low and self.low == 0 and self.high == math.inf:
            return f"must be positive, got {v.short(x)}"
        if self.high == math.inf:
            return f"must be {self.text}, got {v.short(x)}"
        return f"must lie in {self.text}, got {v.short(x)}"


POSITIVE = Range(0.0, math.inf, open_low=True)
NONNEGATIVE = Range(0.0, math.inf)


def _num(x: float) -> str:
    """A bound as written: 2, 100000, 1e-9 (a power of ten), 0.5."""
    if x == int(x) and abs(x) < 1e7:
        return str(int(x))
    exp = round(math.log10(abs(x)))
    return f"1e{exp}" if x == 10.0**exp else f"{x:g}"


#: kind -> (shape, what a value of it is, for the error messages).
KINDS: dict[str, tuple[tuple[int, ...] | None, str]] = {
    "number": ((), "a number"),
    "integer": ((), "an integer"),
    "vector": ((3,), "a list of 3 numbers"),
    "vector6": ((6,), "a list of 6 numbers"),
    "inertia": ((3, 3), "a 3x3 list of lists of numbers"),
    "rotation": ((3, 3), "a 3x3 list of lists of numbers"),
    "choice": ((), "a name"),
    "profile": (None, "a profile name or a Bezier table"),
}


@dataclass(frozen=True)
class Field:
    """One scenario key: see the module docstring."""

    key: str
    kind: str
    unit: str
    description: str
    default: Any = None  # REQUIRED, None (optional, no value) or the default value
    frame: str = ""
    range: Range | None = None
    choices: tuple[str, ...] = ()
    slot: str | None = None
    differentiable: bool = False
    #: a number that may be +inf (``contact.friction``: rough, never slips); NaN never
    infinite: bool = False
    #: a vector that must not be zero (it is a direction, normalised where it acts)
    nonzero: bool = False

    @property
    def section(self) -> str:
        return self.key.rsplit(".", 1)[0]

    @property
    def name(self) -> str:
        return self.key.rsplit(".", 1)[1]

    @property
    def shape(self) -> tuple[int, ...] | None:
        return KINDS[self.kind][0]

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def default_value(self) -> Any:
        """A fresh copy of the default (None when there is none)."""
        if self.default is REQUIRED or self.default is None:
            return None
        return np.array(self.default, dtype=float) if self.shape else self.default

    def check(self, x: Any, key: str | None = None) -> Any:
        """``x`` as this field's value, or :class:`InputError` naming ``key``
        (by default this row's key; a force's key names its index)."""
        key = key or self.key
        kind = self.kind
        if kind == "choice":
            if not isinstance(x, str) or x not in self.choices:
                opts = ", ".join(repr(o) for o in self.choices)
                raise v.InputError(key, f"must be one of {opts}, got {v.short(x)}")
            return x
        if kind == "profile":
            return self._profile(x, key)
        if kind == "integer":
            integer = isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))
            if not integer or x not in self.range:
                raise v.InputError(
                    key, f"must be an integer in {self.range.text}, got {v.short(x)}"
                )
            return int(x)
        if self.infinite and _is_inf(x):
            return math.inf
        a = real(x, key, self.shape, KINDS[kind][1])
        if self.nonzero and not np.any(a):
            raise v.InputError(key, "must be a non-zero vector (it is normalised)")
        if kind == "number":
            if self.range is not None and float(a) not in self.range:
                raise v.InputError(key, self.range.reason(x))
            return float(a)
        if kind == "vector6" and (bad := [k for k, x in enumerate(a) if x not in self.range]):
            raise v.InputError(key, f"entry {bad[0]} (of 6) {self.range.reason(float(a[bad[0]]))}")
        if kind == "inertia":
            return v.inertia(a, key)
        if kind == "rotation":
            return v.rotation(a, key)
        return a

    def _profile(self, x: Any, key: str) -> Any:
        """A profile name, a Bezier, or (from Python) a function of the time symbol."""
        named = isinstance(x, str) and x in self.choices
        if not (named or isinstance(x, Bezier) or (callable(x) and not isinstance(x, str))):
            opts = ", ".join(repr(o) for o in self.choices)
            raise v.InputError(
                key,
                f"must be one of {opts} or a table {{kind = 'bezier', points = [...]}}, "
                f"got {v.short(x)}",
            )
        if isinstance(x, Bezier):
            translation = self.name == "translation"
            if x.points.ndim != (2 if translation else 1):
                shape = "(n+1, 3) points [m]" if translation else "n+1 angles [rad]"
                raise v.InputError(
                    f"{key}.points",
                    f"a Bezier {self.name} takes {shape}, got shape {x.points.shape}",
                )
        return x


#: How an infinite value is written where JSON has no infinity (``Scenario.to_dict``).
INF_TEXT = "inf"


def _is_inf(x: Any) -> bool:
    """``x`` is +inf: a float (TOML's ``inf``) or the string ``"inf"`` (JSON has none)."""
    return (isinstance(x, (float, np.floating)) and x == math.inf) or x == INF_TEXT


def real(x: Any, key: str, shape: tuple[int, ...], want: str) -> np.ndarray:
    """``x`` as a finite float array of ``shape``, by the one coercion rule
    (:func:`docking.model.validate.real_array`); InputError naming ``key``."""
    if isinstance(x, Mapping):
        raise v.InputError(key, f"expected {want}, got a table {v.short(x)}")
    try:
        a = v.real_array(x, key)
    except v.InputError as exc:
        reason = exc.reason if not shape else f"expected {want}: {exc.reason}"
        raise v.InputError(key, reason) from exc
    if a.shape != shape:
        if a.ndim == len(shape) + 1 and a.shape[1:] == shape:
            raise v.InputError(key, "a scenario is one case, not a batch")
        raise v.InputError(key, f"expected {want}, got {v.short(x)}")
    if not np.all(np.isfinite(a)):
        raise v.InputError(
            key, "contains NaN or inf" if shape else f"must be finite, got {v.short(x)}"
        )
    return a


#: Rated loads (``[limits]`` keys, named as the peaks): name -> (unit,
#: description, the phase that loads it).
LOADS: dict[str, tuple[str, str, str]] = {
    "port_force": ("N", "mechanism force on M at the port", "maneuver"),
    "port_moment": ("N m", "mechanism moment on M about the interface point", "maneuver"),
    "mechanism_force": ("N", "mechanism force on M", "maneuver"),
    "mechanism_torque": ("N m", "mechanism torque on M about its mass centre", "maneuver"),
    "control_force": ("N", "largest single control force on M", "maneuver"),
    "contact_impulse": ("N s", "contact impulse I_c on M", "contact"),
    "contact_torque": ("N m s", "concentrated contact torque tau_c on M", "contact"),
    "latch_impulse": ("N s", "latch impulse I_L on M", "latch"),
    "latch_torque": ("N m s", "concentrated latch torque tau_L on M", "latch"),
    "contact_force": (
        "N",
        "compliant contact force on M (largest |total| before capture)",
        "capture",
    ),
}

#: Peaks of an impedance mechanism ([maneuver.mechanism]), not loads: name -> (unit, meaning).
PEAKS: dict[str, tuple[str, str]] = {
    "peak_tracking_position": ("m", "max over the maneuver of |s - s_ref|, m's port off its path"),
    "peak_tracking_angle": ("rad", "max over the maneuver of |rotvec(C C_ref^T)|"),
    "latch_misalignment_position": ("m", "|s - s_ref| at T: the offset the latch absorbs"),
    "latch_misalignment_angle": ("rad", "|rotvec(C C_ref^T)| at T: the latch's angle"),
}

_ZERO = (0.0, 0.0, 0.0)
_EYE = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
_MAIN, _RDV, _TURN = "main axes", "rendezvous axes", "rendezvous -> main axes"
_COMPLIANT = "model compliant only"


def _vehicle(sec: str, sym: tuple[str, str, str, str], who: str) -> tuple[Field, ...]:
    """The rows of a vehicle table; [rendezvous] also has its attitude C(0)."""
    axes = _MAIN if sec == "main" else _RDV
    attitude = (
        (
            Field(
                f"{sec}.attitude",
                "rotation",
                "rad",
                "C(0), DCM rendezvous -> main axes (or an "
                "attitude table); derivatives and dispersions by a small rotation [rad]",
                _EYE,
                _TURN,
                slot="C",
                differentiable=True,
            ),
        )
        if sec == "rendezvous"
        else ()
    )
    position = (
        (
            Field(
                f"{sec}.position",
                "vector",
                "m",
                "r(0), m's mass centre from M's at t = 0; required with model compliant "
                "(the vehicles start apart), refused otherwise",
                None,
                _MAIN,
            ),
        )
        if sec == "rendezvous"
        else ()
    )
    return (
        Field(
            f"{sec}.mass",
            "number",
            "kg",
            f"mass of {who}",
            REQUIRED,
            range=POSITIVE,
            slot=sym[0],
            differentiable=True,
        ),
        Field(
            f"{sec}.inertia",
            "inertia",
            "kg m^2",
            f"inertia tensor of {who} about "
            "its mass centre (or a table {moments, products, convention})",
            REQUIRED,
            axes,
            slot=sym[1],
            differentiable=True,
        ),
        *attitude,
        *position,
        Field(
            f"{sec}.velocity",
            "vector",
            "m/s",
            f"velocity {sym[2]} of {who}'s mass centre",
            _ZERO,
            _MAIN,
            slot=sym[2],
            differentiable=True,
        ),
        Field(
            f"{sec}.angular_velocity",
            "vector",
            "rad/s",
            f"angular velocity {sym[3]} of {who}",
            _ZERO,
            _MAIN,
            slot=sym[3],
            differentiable=True,
        ),
    )


# A table reads best one row to a line or two: the formatter leaves it alone.
# fmt: off
FIELDS_LIST: tuple[Field, ...] = (
    *_vehicle("main", ("M", "I", "U0", "Lambda0"), "M"),
    *_vehicle("rendezvous", ("m", "i", "u0", "lambda0"), "m"),
    Field("contact.main_point", "vector", "m", "contact point C_M from M's mass centre "
          "(P = -main_point); required, except with compliant (the capture point)", REQUIRED,
          _MAIN, slot="main_point", differentiable=True),
    Field("contact.rendezvous_point", "vector", "m", "rho: contact point C_m (m's docking "
          "port) from m's mass centre; required, except with compliant (the capturing probe's "
          "centre)", REQUIRED, _RDV, slot="rendezvous_point", differentiable=True),
    Field("contact.model", "choice", "-", "contact model: prescribed (Eqs. 1-10), "
          "torque-free (the appendix) or impact (restitution and friction)", "prescribed",
          choices=MODELS),
    Field("contact.relative_velocity", "vector", "m/s", "qdot_c, relative velocity of the "
          "contact points; required only without [maneuver]; not with impact (an output)",
          None, _MAIN, slot="qdot_c", differentiable=True),
    Field("contact.relative_angular_velocity", "vector", "rad/s", "nu0, relative angular "
          "velocity; required only without [maneuver] (prescribed model); not with impact",
          None, _MAIN, slot="nu0", differentiable=True),
    Field("contact.normal", "vector", "-", "n, contact normal from M into m (normalised, "
          "non-zero); impact model only, required there", None, _MAIN, slot="normal",
          differentiable=True, nonzero=True),
    Field("contact.restitution", "number", "-", "e, Stronge's energetic coefficient of "
          "restitution; impact model (required) or compliant: the apparent e(zeta) of the "
          "clipped Kelvin-Voigt law, in (0, 1], c = 2 zeta(e) sqrt(k m_eff) at each episode's "
          "onset (give damping or restitution)", None, range=Range(0.0, 1.0),
          slot="restitution", differentiable=True),
    Field("contact.friction", "number", "-", "mu, Coulomb friction coefficient (inf or 'inf': "
          "rough, never slips; finite with compliant); required with impact, default 0 with "
          "compliant", None, range=NONNEGATIVE, slot="friction", differentiable=True,
          infinite=True),
    Field("contact.stiffness", "number", "N/m", "k, normal stiffness of each probe-guide "
          "contact; " + _COMPLIANT + ", required there", None, range=POSITIVE),
    Field("contact.damping", "number", "N s/m", "c, normal damping of each contact, "
          "F_n = max(0, k delta + c delta_dot); " + _COMPLIANT + " (or restitution)", None,
          range=NONNEGATIVE),
    Field("contact.friction_velocity", "number", "m/s", "v_s, Coulomb friction regularised "
          f"below it (default {FRICTION_VELOCITY:g} m/s); " + _COMPLIANT, None, range=POSITIVE),
    Field("contact.duration", "number", "s", "horizon: not captured by then is an escape; "
          + _COMPLIANT + ", required there", None, range=POSITIVE),
    Field("contact.probe[].center", "vector", "m", "probe sphere's centre rho_j from m's mass "
          "centre", REQUIRED, _RDV),
    Field("contact.probe[].radius", "number", "m", "probe sphere's radius r_j", REQUIRED,
          range=POSITIVE),
    Field("contact.guide[].shape", "choice", "-", "plane, or cone (the inside of a funnel "
          "opening along +axis)", REQUIRED, choices=GUIDE_SHAPES),
    Field("contact.guide[].point", "vector", "m", "plane: a point on it; cone: its apex; from "
          "M's mass centre", REQUIRED, _MAIN),
    Field("contact.guide[].axis", "vector", "-", "plane: outward normal; cone: axis, the "
          "funnel opening along it (normalised, non-zero)", REQUIRED, _MAIN, nonzero=True),
    Field("contact.guide[].half_angle_deg", "number", "deg", "alpha, the cone's half angle; "
          "cone only, required there", None, range=Range(0.0, 90.0, True, True)),
    Field("contact.guide[].length", "number", "m", "L, the cone's slant length from the apex; "
          "cone only, required there", None, range=POSITIVE),
    Field("contact.capture.point", "vector", "m", "the socket, M-fixed: captured when a probe "
          "centre is within radius of it", REQUIRED, _MAIN),
    Field("contact.capture.radius", "number", "m", "capture sphere's radius", REQUIRED,
          range=POSITIVE),
    Field("contact.capture.max_speed", "number", "m/s", "largest speed of the probe centre "
          "relative to M (in M's frame) that is captured", REQUIRED, range=POSITIVE),
    Field("maneuver.duration", "number", "s", "T, duration of the maneuver", REQUIRED,
          range=POSITIVE, slot="T", differentiable=True),
    Field("maneuver.translation", "profile", "m", "port path s(t): a profile name or "
          "{kind = 'bezier', points = [[x, y, z], ...]} (first point = contact.main_point, "
          "last = s(T))", "none", _MAIN, choices=TRANSLATIONS),
    Field("maneuver.rotation", "profile", "rad", "rotation C(t) C(0)^T: a profile name or "
          "{kind = 'bezier', points = [0, ..., phi_n], axis = [..]} (axis default: that of "
          "C(T) C(0)^T)", "none", _MAIN, choices=ROTATIONS),
    Field("maneuver.gravity", "vector", "m/s^2", "uniform gravity g", _ZERO, _MAIN, slot="g",
          differentiable=True),
    Field("maneuver.samples", "integer", "-", "output times over [0, T]", 201,
          range=Range(2, MAX_SAMPLES)),
    Field("maneuver.rtol", "number", "-", "relative tolerance of the integrator", 1e-10,
          range=Range(1e-15, 1e-3)),
    Field("maneuver.method", "choice", "-", "integrator: erk or cvodes", "erk", choices=METHODS),
    Field("maneuver.mechanism.stiffness", "vector6", "N/m, N m/rad", "impedance: diag K_t (N/m) "
          "then K_r (N m/rad); on m's port F = K_t (s_ref - s) + ..., N = K_r theta + ..., theta "
          "= rotvec(C_ref C^T) (README, Mechanism models)", REQUIRED, "port axes",
          range=NONNEGATIVE, differentiable=True),
    Field("maneuver.mechanism.damping", "vector6", "N s/m, N m s/rad", "impedance: diag C_t "
          "(N s/m) then C_r (N m s/rad), on s_ref' - s' and nu_ref - nu", REQUIRED, "port axes",
          range=NONNEGATIVE, differentiable=True),
    Field("maneuver.force[].k_attitude", "number", "N/rad", "attitude gain, Eq. (44)", 0.0,
          differentiable=True),
    Field("maneuver.force[].k_rate", "number", "N s/rad", "rate gain, Eq. (44)", 0.0,
          differentiable=True),
    Field("maneuver.force[].lever_arm", "vector", "m", "point of application from its body's "
          "mass centre, in its body's axes", REQUIRED, _MAIN, differentiable=True),
    Field("maneuver.force[].direction", "vector", "-", "line of action, fixed in its body "
          "(normalised)", REQUIRED, _MAIN),
    Field("maneuver.force[].axis", "vector", "-", "feedback axis a, fixed in its body "
          "(normalised)", REQUIRED, _MAIN),
    Field("maneuver.force[].body", "choice", "-", "the body the force acts on: main (M; "
          "main axes, M's theta and Omega) or rendezvous (m; rendezvous axes, m's theta_m and "
          "omega)", "main", choices=FORCE_BODIES),
    Field("latch.main_point", "vector", "m", "latching point on M from M's mass centre "
          "(P_L = -main_point)", REQUIRED, _MAIN, slot="latch_point", differentiable=True),
    Field("latch.port_position", "vector", "m", "s(T), where m's port ends (default: "
          "contact.main_point)", None, _MAIN, slot="port_position", differentiable=True),
    Field("latch.relative_attitude", "rotation", "rad", "C(T), DCM or an attitude table "
          "(default: C(0)); derivatives and dispersions by a small rotation [rad]", None, _TURN,
          differentiable=True),
    Field("port.point", "vector", "m", "M's docking interface point from M's mass centre "
          "(default: latch.main_point, or contact.main_point without a latch)", None, _MAIN),
    Field("port.attitude", "rotation", "-", "C_p, DCM port axes -> main axes", _EYE,
          "port -> main axes"),
    *(Field(f"limits.{k}", "number", unit, f"rated peak of the {text} ([{phase}])", None,
            range=POSITIVE) for k, (unit, text, phase) in LOADS.items()),
)
# fmt: on

FIELDS: dict[str, Field] = {f.key: f for f in FIELDS_LIST}

#: Top-level tables: name -> (required, description).
SECTIONS: dict[str, tuple[bool, str]] = {
    "main": (True, "the main vehicle M"),
    "rendezvous": (True, "the rendezvous vehicle m"),
    "contact": (
        True,
        "the contact phase (Eqs. 1-10, the appendix, a point impact, or "
        "compliant contact until capture)",
    ),
    "contact.probe": (
        False,
        "[[contact.probe]]: spheres fixed in m (model compliant: one or more)",
    ),
    "contact.guide": (
        False,
        "[[contact.guide]]: planes and cones fixed in M (model compliant: one or more)",
    ),
    "contact.capture": (False, "the capture condition (model compliant: required)"),
    "maneuver": (False, "the maneuver (Eqs. 11-22); without it only the contact is solved"),
    "maneuver.mechanism": (False, "an impedance tracking the profiles (default: prescribed)"),
    "maneuver.force": (
        False,
        "[[maneuver.force]]: any number of control forces on M or m, Eq. (44)",
    ),
    "latch": (False, "latching (Eqs. 23-33; needs [maneuver])"),
    "port": (False, "M's docking port: loads in port axes (docking.io.report)"),
    "limits": (False, "rated magnitudes of the loads, SI"),
    "dispersions": (False, "sweep files only: docking.studies.dispersions (a scenario ignores it)"),
}


def section(name: str) -> tuple[Field, ...]:
    """The rows of one table (``"maneuver.force"``: those of every force)."""
    prefix = f"{name}[]" if name in ARRAYS else name
    return tuple(f for f in FIELDS_LIST if f.section == prefix)


def default(key: str) -> Any:
    """The default value of ``key`` (a fresh copy)."""
    return FIELDS[key].default_value()


#: The integrator's tolerance range (``maneuver.rtol``), read wherever an rtol is checked.
RTOL_RANGE: Range = FIELDS["maneuver.rtol"].range

#: Engine slot -> scenario key, for the slots that are scenario values as they stand.
SCENARIO_KEYS: dict[str, str] = {f.slot: f.key for f in FIELDS_LIST if f.slot}
#: Scenario key -> engine slot (the inverse of :data:`SCENARIO_KEYS`).
SLOTS: dict[str, str] = {f.key: f.slot for f in FIELDS_LIST if f.slot}
#: Differentiable scenario keys -> unit (a force's are :data:`FORCE_INPUTS`).
INPUTS: dict[str, str] = {
    f.key: f.unit for f in FIELDS_LIST if f.differentiable and f.section != "maneuver.force[]"
}
#: Sweep outputs of a compliant contact only (``contact.model = "compliant"``).
CAPTURE_COLUMNS: tuple[str, ...] = ("captured", "t_capture", "bumps", "peak_contact_force")
#: Differentiable keys of every ``[[maneuver.force]]`` -> unit.
FORCE_INPUTS: dict[str, str] = {
    f.name: f.unit for f in section("maneuver.force") if f.differentiable
}
#: Scenario key -> unit.
UNITS: dict[str, str] = {f.key: f.unit for f in FIELDS_LIST}

#: The sweep outputs of an impact contact only (``contact.model = "impact"``).
IMPACT_COLUMNS: tuple[str, ...] = (
    "contact_normal_impulse",
    "contact_friction_impulse",
    "contact_energy_loss_friction",
    "contact_separating",
)

#: Key outputs of a sweep (scalars): name -> (unit, description).
OUTPUTS: dict[str, tuple[str, str]] = {
    "contact_impulse": ("N s", "|I_c|, contact impulse on M, Eq. (9)"),
    "contact_torque": ("N m s", "|tau_c|, concentrated contact torque on M, Eq. (10)"),
    "contact_energy_loss": ("J", "kinetic energy dissipated at contact"),
    "contact_normal_impulse": ("N s", "P_n = Pi.n, normal impulse of an impact on m"),
    "contact_friction_impulse": ("N s", "|tangential impulse of an impact on M|"),
    "contact_energy_loss_friction": ("J", "kinetic energy dissipated by friction at an impact"),
    "contact_separating": ("-", "1 when the points separate after an impact (u+.n > 0), else 0"),
    "captured": ("-", "1 when a compliant contact is captured before its horizon, else 0"),
    "t_capture": ("s", "capture time of a compliant contact (NaN when it escapes)"),
    "bumps": ("-", "contact episodes of a compliant contact before capture or escape"),
    "peak_contact_force": ("N", "max over the compliant contact of |total contact force on M|"),
    "theta_T": ("rad", "|theta(T)|, M's rotation during the maneuver"),
    "peak_mechanism_force": ("N", "max over the maneuver of |mechanism force on M|"),
    "peak_mechanism_torque": ("N m", "max over the maneuver of |mechanism torque on M|"),
    "peak_port_force": ("N", "max over the maneuver of |port_force|, mechanism force at [port]"),
    "peak_port_moment": (
        "N m",
        "max over the maneuver of |port_moment|, about the interface point",
    ),
    "peak_control_force": (
        "N",
        "max over the maneuver and the forces (if any) of |control force|",
    ),
    "latch_impulse": ("N s", "|I_L|, latch impulse on M, Eq. (31)"),
    "latch_torque": ("N m s", "|tau_L|, concentrated latch torque on M, Eq. (32)"),
    "latch_energy_loss": ("J", "kinetic energy dissipated at latching"),
    "final_rate": ("rad/s", "|Omega_T^c|, angular rate of the latched vehicles, Eq. (29)"),
}


# --------------------------------------------------------------------------
# docs/scenario.md
# --------------------------------------------------------------------------


def _default_text(f: Field, code: bool = True) -> str:
    if f.required:
        return "required"
    if f.default is None:
        return "-"
    if f.default == _EYE:
        return "identity"
    if f.default == _ZERO:
        return "[0, 0, 0]"
    if isinstance(f.default, str):
        return f"`{f.default}`" if code else f.default
    return _num(f.default)


def _range_text(f: Field) -> str:
    if f.choices:
        return " \\| ".join(f"`{c}`" for c in f.choices)
    return f.range.text if f.range is not None else "-"


def markdown() -> str:
    """``docs/scenario.md``: the table, printed from :data:`FIELDS`."""
    lines = [
        "# Scenario keys",
        "",
        "<!-- Generated by `python -m docking.io.schema docs/scenario.md` from",
        "docking/io/schema.py; tests/test_schema.py keeps it in step. -->",
        "",
        "A scenario file is TOML (SI units).  Each key below is one row of",
        "`docking.io.schema.FIELDS`; `maneuver.force[]` keys belong to every",
        "`[[maneuver.force]]` table.  Attitudes are a DCM or a table `{axis, angle}`,",
        "`{axis, angle_deg}` or `{mated, misalignment}`; an inertia may be a table",
        "`{moments, products, convention}` (docking/io/scenario.py).",
        "",
        "## Tables",
        "",
        "| table | required | what |",
        "|---|---|---|",
    ]
    for name, (req, text) in SECTIONS.items():
        lines.append(f"| `[{name}]` | {'yes' if req else 'no'} | {text} |")
    lines += [
        "",
        "## Keys",
        "",
        "| key | type | shape | range | default | unit | frame | engine slot | description |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for f in FIELDS_LIST:
        shape = "-" if f.shape is None else "x".join(map(str, f.shape)) or "scalar"
        cells = (
            f"`{f.key}`",
            f.kind,
            shape,
            _range_text(f),
            _default_text(f),
            f.unit,
            f.frame or "-",
            f"`{f.slot}`" if f.slot else "-",
            f.description.replace("|", "\\|"),
        )
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Sweep outputs",
        "",
        "| column | unit | description |",
        "|---|---|---|",
    ]
    for name, (unit, text) in OUTPUTS.items():
        lines.append(f"| `{name}` | {unit} | {text.replace('|', chr(92) + '|')} |")
    return "\n".join(lines) + "\n"


def summary() -> str:
    """One line per key (key, unit, default, range or choices): the CLI help
    of ``docking check``.  The leading ``\\b`` keeps click from rewrapping it."""
    lines = ["\b", "Scenario keys (unit, default, range or choices; docs/scenario.md):"]
    for f in FIELDS_LIST:
        allowed = " | ".join(f.choices) if f.choices else (f.range.text if f.range else "")
        default = _default_text(f, code=False)
        lines.append(f"  {f.key:<34} {f.unit:<7} {default:<10} {allowed}".rstrip())
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m docking.io.schema [PATH]``: write docs/scenario.md (stdout without PATH)."""
    args = sys.argv[1:] if argv is None else argv
    text = markdown()
    if args:
        Path(args[0]).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
