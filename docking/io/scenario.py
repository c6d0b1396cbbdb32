"""Scenarios: the whole docking described as data (TOML or a dict).

Schema (SI units; vectors in main axes at contact unless noted)::

    [main]                 # the main vehicle M
    mass = 5000.0          # kg (required)
    inertia = [[...], [...], [...]]   # kg m^2 about the mass centre, main axes (required)
    velocity = [0, 0, 0]          # U0, m/s (default zero)
    angular_velocity = [0, 0, 0]  # Λ0, rad/s (default zero)

    [rendezvous]           # the rendezvous vehicle m
    mass, inertia          # inertia in m's own (rendezvous) axes (required)
    attitude = [[...]]     # C(0), DCM rendezvous -> main axes, or {axis = [..], angle = rad}
                           # (default identity)
    velocity, angular_velocity    # u0, λ0 (default zero)

    [contact]
    main_point = [..]      # contact point C_M from M's mass centre (required); P = -main_point
    rendezvous_point = [..]  # ρ: contact point C_m (m's docking port) from m's mass centre,
                           # rendezvous axes (required)
    model = "prescribed"   # or "torque-free" (the appendix)
    relative_velocity = [..]          # q̇_c; required only without [maneuver]
    relative_angular_velocity = [..]  # ν0; required only without [maneuver] (prescribed model)

    [maneuver]             # optional: without it only the contact is solved
    duration = 30.0        # T, s (required, > 0)
    translation = "none"   # "constant-velocity" | "minimum-jerk" | "none" | "from-contact",
                           # or a Bezier port path: { kind = "bezier", points = [[x, y, z],
                           # ...] } (m, main axes; first = contact.main_point, last = s(T))
    rotation = "none"      # "constant-rate" | "minimum-jerk" | "none" | "from-contact", or a
                           # Bezier angle about a fixed axis: { kind = "bezier", points =
                           # [0, ..., phi_n], axis = [..] } (rad; axis default: that of
                           # C(T) C(0)^T)
                           # from-contact: start at q̇_c = contact.relative_velocity, and at
                           # ν0 (prescribed: contact.relative_angular_velocity; torque-free:
                           # ω0 - Ω0 of the contact), end at rest (docking.profiles)
    method = "erk"         # integrator: "erk" | "cvodes"
    gravity = [0, 0, 0]    # uniform g, m/s^2
    samples = 201          # output times over [0, T]
    rtol = 1e-10           # integrator tolerance

    [[maneuver.force]]     # any number of control forces on M, Eq. (44) in 3-D
    lever_arm = [..]       # from M's mass centre (required)
    direction = [..]       # line of action, fixed in M (required, normalised)
    axis = [..]            # feedback axis a (required, normalised)
    k_attitude = 0.0       # N/rad
    k_rate = 0.0           # N s/rad

    [latch]                # optional (needs [maneuver])
    main_point = [..]      # latching point on M from M's mass centre (required): P_L = -main_point
    port_position = [..]   # s(T), where m's port ends, main axes (default: the contact point)
    relative_attitude = [[..]]  # C(T), DCM or {axis, angle} (default C(0))

    [port]                 # optional: M's docking port (loads in port axes: docking.report)
    point = [..]           # interface point from M's mass centre, main axes (default
                           # latch.main_point, or contact.main_point without a latch)
    attitude = [[..]]      # C_p, port axes -> main axes (default identity)

    [limits]               # optional rated magnitudes, SI, named as the peaks
    port_force = 500.0     # N; also port_moment, mechanism_force, mechanism_torque,
                           # control_force, contact_impulse, contact_torque,
                           # latch_impulse, latch_torque (docking.io.report.LOADS)

Attitudes (``rendezvous.attitude``, ``latch.relative_attitude``,
``port.attitude``) are a DCM, ``{axis = [..], angle = rad}`` or ``{axis,
angle_deg = deg}``, or ``{mated = <attitude>, misalignment = {axis, angle |
angle_deg}}``: the mated attitude turned by the misalignment about an axis in
main axes, C = R(axis, angle) C_mated.  An ``angle`` above 1 rad draws a
warning (degrees meant?), as do speeds and rates beyond :data:`ENVELOPE` and a
control law that is unstable about the initial state
(:meth:`Scenario.warnings`).

Inertia may also be given as a table ``{moments = [I11, I22, I33], products =
[P12, P13, P23], convention = "integral" | "tensor"}`` (see
:func:`docking.inertia_tensor`; ``convention`` is required with products).

With a maneuver, the contact prescriptions are implied by the maneuver at
t = 0+ (ν0 = ν(0+), q̇_c = ṡ(0+)); if ``relative_velocity`` or
``relative_angular_velocity`` are also given they must agree within 1e-9.

Every problem is reported as an :class:`~docking.InputError` naming the dotted
key; :meth:`Scenario.validate` collects all of them in one pass, and
:meth:`Scenario.from_dict` raises them together as a :class:`ScenarioError`.
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from docking.io.paths import package_file
from docking.io.report import LOADS
from docking.model import validate as v
from docking.model.rotations import axis_angle_matrix
from docking.model.vehicle import Vehicle, inertia_tensor
from docking.phases.bezier import BEZIER, Bezier
from docking.phases.forces import ControlForce, ForceLaw
from docking.phases.maneuver import METHODS
from docking.phases.profiles import (
    CONSISTENCY_TOL,
    FROM_CONTACT,
    ROTATIONS,
    TRANSLATIONS,
    Motion,
    TimeFunction,
    motion,
    relative_motion,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

InputError = v.InputError

MODELS = ("prescribed", "torque-free")

#: An ``angle`` above this [rad] draws a warning: degrees were probably meant.
ANGLE_WARN = 1.0

#: The documented envelope of contact conditions; beyond it a scenario still
#: runs but draws a warning (a speed in mm/s or a rate in deg/s, most often).
#: Relative speed of the mass centres |u0 - U0| and of the contact points
#: |q̇_c| [m/s]; any angular velocity, and relative rate |ν0| [rad/s].
ENVELOPE = {"speed": 1.0, "rate": 0.1}
MAX_SAMPLES = 100_000

#: Built-in scenarios: name -> one-line description.
BUILTINS: dict[str, str] = {
    "paper-example-1": (
        "Paper Example 1 (Figs. 4-5): identical vehicles side by side, drawn together at "
        "0.1 m/s; no relative rotation"
    ),
    "paper-example-2": (
        "Paper Example 2 (Figs. 6-7): front-to-back, m misaligned by 10 deg and rotated into "
        "alignment at 0.02 rad/s about the held contact point"
    ),
    "idss-3d": (
        "Realistic 3-D capture inside the IDSS envelope: non-principal inertias, 4 deg "
        "misalignment, 0.08 m/s closing, 0.04 m/s lateral, 0.2 deg/s rates; minimum-jerk "
        "retraction and alignment"
    ),
    "torque-free-capture": (
        "Torque-free contact (appendix) then a maneuver from the contact's rates: the "
        "idss-3d vehicles, a pivoting capture ring, from-contact profiles, port loads and limits"
    ),
}


class ScenarioError(InputError):
    """Several scenario problems at once; ``errors`` lists each InputError."""

    def __init__(self, errors: Sequence[InputError]):
        self.errors = list(errors)
        first = self.errors[0]
        if len(self.errors) == 1:
            super().__init__(first.field, first.reason)
        else:
            lines = "\n".join(f"  {e}" for e in self.errors)
            ValueError.__init__(self, f"{len(self.errors)} problems in the scenario:\n{lines}")
            self.field, self.reason = first.field, first.reason

    def __reduce__(self):
        return (type(self), (self.errors,))

    def __str__(self) -> str:
        return self.args[0]


# --------------------------------------------------------------------------
# specs
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ContactSpec:
    """[contact]: see the module docstring."""

    main_point: np.ndarray
    rendezvous_point: np.ndarray
    model: str = "prescribed"
    relative_velocity: np.ndarray | None = None
    relative_angular_velocity: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(
            self,
            "main_point",
            _one(v.vector(self.main_point, "contact.main_point"), 1, "contact.main_point"),
        )
        set_(
            self,
            "rendezvous_point",
            _one(
                v.vector(self.rendezvous_point, "contact.rendezvous_point"),
                1,
                "contact.rendezvous_point",
            ),
        )
        if self.model not in MODELS:
            raise InputError(
                "contact.model", f"must be one of {', '.join(MODELS)}, got {v.short(self.model)}"
            )
        for name in ("relative_velocity", "relative_angular_velocity"):
            val = getattr(self, name)
            if val is not None:
                set_(self, name, _one(v.vector(val, f"contact.{name}"), 1, f"contact.{name}"))


@dataclass(frozen=True, eq=False)
class ManeuverSpec:
    """[maneuver]: see the module docstring.

    From Python, ``translation`` and ``rotation`` may also be functions of the
    CasADi time symbol returning s(t) and C(t); or ``relative_position`` and
    ``relative_angular_velocity`` may give q(t) and ν(t) instead (then
    ``translation`` and ``rotation`` stay "none" and [latch]'s port_position and
    relative_attitude are not used).  ``forces`` may be a force law
    ``law(t, state)`` (:data:`docking.phases.forces.ForceLaw`).  ``method`` selects the
    integrator (``"erk"``, the default, or ``"cvodes"``; see
    :func:`docking.phases.maneuver.integrate`).
    """

    duration: float
    translation: str | Bezier | TimeFunction = "none"
    rotation: str | Bezier | TimeFunction = "none"
    gravity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    samples: int = 201
    rtol: float = 1e-10
    forces: tuple[ControlForce, ...] | ForceLaw = ()
    relative_position: TimeFunction | None = None
    relative_angular_velocity: TimeFunction | None = None
    method: str = "erk"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(
            self,
            "duration",
            float(
                _one(
                    v.scalar(self.duration, "maneuver.duration", positive=True),
                    0,
                    "maneuver.duration",
                )
            ),
        )
        for name, options in (("translation", TRANSLATIONS), ("rotation", ROTATIONS)):
            val = getattr(self, name)
            if isinstance(val, str):
                if val not in options:
                    raise InputError(
                        f"maneuver.{name}",
                        f"must be one of {', '.join(options)}, got {v.short(val)}",
                    )
            elif isinstance(val, Bezier):
                want = 2 if name == "translation" else 1
                if val.points.ndim != want:
                    shape = "(n+1, 3) points [m]" if want == 2 else "n+1 angles [rad]"
                    raise InputError(
                        f"maneuver.{name}.points",
                        f"a Bezier {name} takes {shape}, got shape {val.points.shape}",
                    )
            elif not callable(val):
                raise InputError(
                    f"maneuver.{name}",
                    f"expected a profile name, a Bezier or a function of time, got {v.short(val)}",
                )
        set_(
            self, "gravity", _one(v.vector(self.gravity, "maneuver.gravity"), 1, "maneuver.gravity")
        )
        n = self.samples
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 2 <= n <= MAX_SAMPLES:
            raise InputError(
                "maneuver.samples", f"must be an integer in [2, {MAX_SAMPLES}], got {v.short(n)}"
            )
        set_(self, "samples", int(n))
        rtol = float(_one(v.scalar(self.rtol, "maneuver.rtol", positive=True), 0, "maneuver.rtol"))
        if not 1e-15 <= rtol <= 1e-3:
            raise InputError("maneuver.rtol", f"must lie in [1e-15, 1e-3], got {rtol!r}")
        set_(self, "rtol", rtol)
        if not callable(self.forces):
            forces = tuple(self.forces)
            for k, f in enumerate(forces):
                if not isinstance(f, ControlForce):
                    raise InputError(
                        f"maneuver.force[{k}]", f"expected a ControlForce, got {v.short(f)}"
                    )
            set_(self, "forces", forces)
        if self.method not in METHODS:
            raise InputError(
                "maneuver.method",
                f"must be one of {', '.join(METHODS)}, got {v.short(self.method)}",
            )


@dataclass(frozen=True, eq=False)
class LatchSpec:
    """[latch]: see the module docstring."""

    main_point: np.ndarray
    port_position: np.ndarray | None = None
    relative_attitude: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(
            self,
            "main_point",
            _one(v.vector(self.main_point, "latch.main_point"), 1, "latch.main_point"),
        )
        if self.port_position is not None:
            set_(
                self,
                "port_position",
                _one(v.vector(self.port_position, "latch.port_position"), 1, "latch.port_position"),
            )
        if self.relative_attitude is not None:
            set_(
                self,
                "relative_attitude",
                _one(
                    v.rotation(self.relative_attitude, "latch.relative_attitude"),
                    2,
                    "latch.relative_attitude",
                ),
            )


@dataclass(frozen=True, eq=False)
class PortSpec:
    """[port]: M's docking port, in which the mechanism is designed.

    ``point``: the interface point on M from M's mass centre, main axes [m]
    (``None``: ``latch.main_point``, or ``contact.main_point`` without a latch).
    ``attitude``: C_p, port axes -> main axes (default identity).
    """

    point: np.ndarray | None = None
    attitude: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.point is not None:
            set_(self, "point", _one(v.vector(self.point, "port.point"), 1, "port.point"))
        att = np.eye(3) if self.attitude is None else self.attitude
        set_(self, "attitude", _one(v.rotation(att, "port.attitude"), 2, "port.attitude"))


def _one(a: np.ndarray, ndim: int, field_: str) -> np.ndarray:
    if a.ndim != ndim:
        raise InputError(field_, "a scenario is one case, not a batch")
    return a


@dataclass(frozen=True, eq=False)
class Scenario:
    """A whole docking: vehicles, contact, optional maneuver and latch."""

    main: Vehicle
    rendezvous: Vehicle
    contact: ContactSpec
    maneuver: ManeuverSpec | None = None
    latch: LatchSpec | None = None
    name: str = ""
    port: PortSpec | None = None
    limits: Mapping[str, float] | None = None

    def __post_init__(self) -> None:
        if self.port is not None and not isinstance(self.port, PortSpec):
            raise InputError("port", f"expected a PortSpec, got {type(self.port).__name__}")
        if self.limits is not None:
            object.__setattr__(self, "limits", _check_limits(self.limits))
        for key, veh in (("main", self.main), ("rendezvous", self.rendezvous)):
            if not isinstance(veh, Vehicle):
                raise InputError(key, f"expected a Vehicle, got {type(veh).__name__}")
            if np.ndim(veh.mass) != 0:
                raise InputError(f"{key}.mass", "a scenario is one case, not a batch")
        if np.max(np.abs(self.main.attitude - np.eye(3))) > v.ROTATION_TOL:
            raise InputError("main.attitude", "main axes are the reference: must be the identity")
        for key, val, cls in (
            ("contact", self.contact, ContactSpec),
            ("maneuver", self.maneuver, ManeuverSpec),
            ("latch", self.latch, LatchSpec),
        ):
            if val is not None and not isinstance(val, cls):
                raise InputError(key, f"expected a {cls.__name__}, got {type(val).__name__}")
        if self.contact is None:
            raise InputError("contact", "missing (required)")

    # ---------------------------------------------------------------- input
    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, name: str = "") -> Scenario:
        """Build from the schema; raises :class:`ScenarioError` with every problem."""
        scenario, errors = _parse(d, name)
        if not errors:
            errors = scenario.problems()
        errors = [*errors, *_dispersion_errors(d, None if errors else scenario)]
        if errors:
            raise ScenarioError(errors)
        return scenario

    @staticmethod
    def validate(d: Mapping[str, Any]) -> list[InputError]:
        """Every problem of a scenario dict, without raising (empty if valid)."""
        scenario, errors = _parse(d, "")
        if not errors:
            errors = scenario.problems()
        return [*errors, *_dispersion_errors(d, None if errors else scenario)]

    def warnings(self) -> list[InputError]:
        """Likely mistakes that are not errors: an ``angle`` above ~1 rad (degrees
        meant?) and speeds or rates beyond :data:`ENVELOPE`; each names its key."""
        out = list(self.__dict__.get("_parse_warnings", ()))
        speed, rate = ENVELOPE["speed"], ENVELOPE["rate"]
        rel = np.asarray(self.rendezvous.velocity) - np.asarray(self.main.velocity)
        checks = [
            ("rendezvous.velocity", rel, speed, "m/s", "relative speed |u0 - U0|"),
            ("main.angular_velocity", self.main.angular_velocity, rate, "rad/s", "|Lambda0|"),
            (
                "rendezvous.angular_velocity",
                self.rendezvous.angular_velocity,
                rate,
                "rad/s",
                "|lambda0|",
            ),
        ]
        ct = self.contact
        if ct.relative_velocity is not None:
            checks.append(
                ("contact.relative_velocity", ct.relative_velocity, speed, "m/s", "|qdot_c|")
            )
        if ct.relative_angular_velocity is not None:
            checks.append(
                (
                    "contact.relative_angular_velocity",
                    ct.relative_angular_velocity,
                    rate,
                    "rad/s",
                    "|nu0|",
                )
            )
        if self.maneuver is not None and not self.problems():
            from docking.io.report import stability_warning

            text = stability_warning(self)
            if text is not None:
                out.append(InputError("maneuver.force", text))
        for key, val, lim, unit, what in checks:
            mag = float(np.linalg.norm(val))
            if mag > lim:
                out.append(
                    InputError(
                        key,
                        f"{what} = {mag:g} {unit} is beyond the documented envelope "
                        f"({lim:g} {unit}); check the units",
                    )
                )
        return out

    def to_dict(self) -> dict | None:
        """The scenario in the file schema (plain lists and numbers), such that
        ``Scenario.from_dict(sc.to_dict())`` is the same scenario; ``None`` when
        it holds Python functions (user profiles or a force law)."""
        mv = self.maneuver
        if mv is not None and (
            not isinstance(mv.translation, (str, Bezier))
            or not isinstance(mv.rotation, (str, Bezier))
            or callable(mv.forces)
            or self.relative_form
        ):
            return None

        def lst(a):
            return np.asarray(a, dtype=float).tolist()

        def profile(val):
            return val.to_dict() if isinstance(val, Bezier) else val

        def vehicle(veh, attitude):
            d = {
                "mass": float(veh.mass),
                "inertia": lst(veh.inertia),
                "velocity": lst(veh.velocity),
                "angular_velocity": lst(veh.angular_velocity),
            }
            if attitude:
                d["attitude"] = lst(veh.attitude)
            return d

        ct = self.contact
        out: dict[str, Any] = {
            "main": vehicle(self.main, False),
            "rendezvous": vehicle(self.rendezvous, True),
        }
        c = {
            "main_point": lst(ct.main_point),
            "rendezvous_point": lst(ct.rendezvous_point),
            "model": ct.model,
        }
        for k in ("relative_velocity", "relative_angular_velocity"):
            if getattr(ct, k) is not None:
                c[k] = lst(getattr(ct, k))
        out["contact"] = c
        if mv is not None:
            out["maneuver"] = {
                "duration": mv.duration,
                "translation": profile(mv.translation),
                "rotation": profile(mv.rotation),
                "gravity": lst(mv.gravity),
                "samples": mv.samples,
                "rtol": mv.rtol,
                "method": mv.method,
                "force": [
                    {
                        "lever_arm": lst(f.lever_arm),
                        "direction": lst(f.direction),
                        "axis": lst(f.axis),
                        "k_attitude": f.k_attitude,
                        "k_rate": f.k_rate,
                    }
                    for f in mv.forces
                ],
            }
        la = self.latch
        if la is not None:
            out["latch"] = {"main_point": lst(la.main_point)}
            if la.port_position is not None:
                out["latch"]["port_position"] = lst(la.port_position)
            if la.relative_attitude is not None:
                out["latch"]["relative_attitude"] = lst(la.relative_attitude)
        if self.port is not None:
            out["port"] = {"attitude": lst(self.port.attitude)}
            if self.port.point is not None:
                out["port"]["point"] = lst(self.port.point)
        if self.limits:
            out["limits"] = dict(self.limits)
        return out

    # ---------------------------------------------------------- consistency
    def motion(self) -> Motion:
        """The prescribed relative motion of the maneuver (needs [maneuver]).

        Built once per scenario (scenarios are immutable)."""
        cached = self.__dict__.get("_motion")
        if cached is None:
            cached = self._build_motion()
            object.__setattr__(self, "_motion", cached)
        return cached

    def _build_motion(self) -> Motion:
        if self.maneuver is None:
            raise InputError("maneuver", "the scenario has no maneuver")
        mv, ct = self.maneuver, self.contact
        la = self.latch
        if mv.relative_position is not None or mv.relative_angular_velocity is not None:
            if mv.relative_position is None or mv.relative_angular_velocity is None:
                raise InputError(
                    "maneuver.relative_position",
                    "give both relative_position q(t) and relative_angular_velocity nu(t)",
                )
            if not (
                isinstance(mv.translation, str)
                and mv.translation == "none"
                and isinstance(mv.rotation, str)
                and mv.rotation == "none"
            ):
                raise InputError(
                    "maneuver.translation",
                    "a maneuver given by q(t) and nu(t) cannot also have translation/rotation",
                )
            return relative_motion(
                duration=mv.duration,
                rendezvous_point=ct.rendezvous_point,
                main_point=ct.main_point,
                attitude=self.rendezvous.attitude,
                relative_position=mv.relative_position,
                relative_angular_velocity=mv.relative_angular_velocity,
            )
        return motion(
            duration=mv.duration,
            rendezvous_point=ct.rendezvous_point,
            main_point=ct.main_point,
            attitude=self.rendezvous.attitude,
            translation=mv.translation,
            rotation=mv.rotation,
            port_position=None if la is None else la.port_position,
            relative_attitude=None if la is None else la.relative_attitude,
            start_velocity=ct.relative_velocity,
            start_angular_velocity=self._start_rate(),
        )

    def _start_rate(self) -> np.ndarray | None:
        """ν0 for a ``from-contact`` rotation: the prescribed model's
        ``relative_angular_velocity``, or for a torque-free contact the rate it
        leaves, ω0 - Ω0 (appendix), which needs only q̇_c = ṡ(0+)."""
        mv, ct = self.maneuver, self.contact
        if not (isinstance(mv.rotation, str) and mv.rotation == FROM_CONTACT):
            return None
        if ct.model == "prescribed":
            return ct.relative_angular_velocity
        from docking.phases.contact import contact  # local: contact imports nothing of ours

        la = self.latch
        # s(t) does not depend on the rotation: q̇_c from the translation alone.
        qdot_c = motion(
            duration=mv.duration,
            rendezvous_point=ct.rendezvous_point,
            main_point=ct.main_point,
            attitude=self.rendezvous.attitude,
            translation=mv.translation,
            port_position=None if la is None else la.port_position,
            start_velocity=ct.relative_velocity,
        ).at_start()["sdot"]
        res = contact(
            self.main,
            self.rendezvous,
            main_point=ct.main_point,
            rendezvous_point=ct.rendezvous_point,
            relative_velocity=qdot_c,
            model="torque-free",
        )
        return np.asarray(res.omega0) - np.asarray(res.Omega0)

    def problems(self) -> list[InputError]:
        """Cross-field problems (all that can be found), as a list."""
        errors: list[InputError] = []
        ct, mv, la = self.contact, self.maneuver, self.latch
        if ct.model not in MODELS:
            errors.append(InputError("contact.model", f"must be one of {', '.join(MODELS)}"))
            return errors
        if la is not None and mv is None:
            errors.append(InputError("latch", "latching needs a [maneuver] (the docking time T)"))
        for k in self.limits or {}:
            phase = LOADS[k][2]
            if (phase == "maneuver" and mv is None) or (phase == "latch" and la is None):
                errors.append(
                    InputError(f"limits.{k}", f"the scenario has no [{phase}] to load it")
                )
        if mv is None:
            if ct.relative_velocity is None:
                errors.append(
                    InputError("contact.relative_velocity", "required without [maneuver]")
                )
            if ct.model == "prescribed" and ct.relative_angular_velocity is None:
                errors.append(
                    InputError("contact.relative_angular_velocity", "required without [maneuver]")
                )
        if ct.model == "torque-free" and ct.relative_angular_velocity is not None:
            errors.append(
                InputError(
                    "contact.relative_angular_velocity",
                    "not allowed with model 'torque-free': the relative rate after contact "
                    "follows from zero contact torque",
                )
            )
        if mv is None or errors:
            return errors
        # The maneuver checks evaluate the motion (and may solve the contact):
        # done once per scenario (scenarios are immutable), as motion() is.
        cached = self.__dict__.get("_maneuver_problems")
        if cached is None:
            cached = tuple(self._maneuver_problems())
            object.__setattr__(self, "_maneuver_problems", cached)
        return list(cached)

    def _maneuver_problems(self) -> list[InputError]:
        errors: list[InputError] = []
        ct, mv, la = self.contact, self.maneuver, self.latch
        # Profile endpoints that 'none' cannot reach: report both at once.
        if la is not None and not self.relative_form:
            if mv.translation == "none" and la.port_position is not None:
                if not _close(la.port_position, ct.main_point):
                    errors.append(
                        InputError(
                            "latch.port_position",
                            f"translation 'none' holds the port at the contact point "
                            f"{ct.main_point.tolist()}, but latch.port_position is "
                            f"{la.port_position.tolist()}",
                        )
                    )
            if mv.rotation == "none" and la.relative_attitude is not None:
                if not _close(la.relative_attitude, self.rendezvous.attitude):
                    errors.append(
                        InputError(
                            "latch.relative_attitude",
                            "rotation 'none' holds m's attitude at C(0) (rendezvous.attitude), "
                            "but latch.relative_attitude differs from it",
                        )
                    )
        if errors:
            return errors
        try:
            mo = self.motion()
        except InputError as exc:
            return [exc]
        start = mo.at_start()
        qdot_c, nu0 = start["sdot"], start["nu"]
        if ct.relative_velocity is not None and not _close(ct.relative_velocity, qdot_c):
            errors.append(
                InputError(
                    "contact.relative_velocity",
                    f"{ct.relative_velocity.tolist()} disagrees with the maneuver's port velocity "
                    f"at t = 0+, sdot(0+) = {qdot_c.tolist()}",
                )
            )
        if ct.relative_angular_velocity is not None and not _close(
            ct.relative_angular_velocity, nu0
        ):
            errors.append(
                InputError(
                    "contact.relative_angular_velocity",
                    f"{ct.relative_angular_velocity.tolist()} disagrees with the maneuver's "
                    f"relative angular velocity at t = 0+, nu(0+) = {nu0.tolist()}",
                )
            )
        if not errors and ct.model == "torque-free":
            res = self.solve_contact()
            after = np.asarray(res.omega0) - np.asarray(res.Omega0)
            if not _close(after, nu0):
                errors.append(
                    InputError(
                        "maneuver.rotation",
                        f"with a torque-free contact the relative angular velocity just after "
                        f"contact is omega0 - Omega0 = {after.tolist()}, but the maneuver starts "
                        f"with nu(0+) = {nu0.tolist()} (appendix: they must agree)",
                    )
                )
        return errors

    @property
    def relative_form(self) -> bool:
        """True when the maneuver is given as q(t) and ν(t) (Python API)."""
        mv = self.maneuver
        return mv is not None and (
            mv.relative_position is not None or mv.relative_angular_velocity is not None
        )

    def solve_contact(self):
        """The contact phase of this scenario (a ContactResult), solved once.

        The prescriptions are :meth:`contact_prescriptions`; both the
        torque-free consistency check and :func:`docking.phases.simulate` use it.
        """
        cached = self.__dict__.get("_contact")
        if cached is None:
            from docking.phases.contact import contact  # local: contact imports nothing of ours

            ct = self.contact
            qdot_c, nu0 = self.contact_prescriptions()
            cached = contact(
                self.main,
                self.rendezvous,
                main_point=ct.main_point,
                rendezvous_point=ct.rendezvous_point,
                relative_velocity=qdot_c,
                relative_angular_velocity=nu0,
                model=ct.model,
            )
            object.__setattr__(self, "_contact", cached)
        return cached

    def contact_prescriptions(self) -> tuple[np.ndarray, np.ndarray | None]:
        """(q̇_c, ν0) for the contact phase: from the maneuver at 0+ when there is one."""
        ct = self.contact
        if self.maneuver is None:
            return ct.relative_velocity, ct.relative_angular_velocity
        start = self.motion().at_start()
        return start["sdot"], (start["nu"] if ct.model == "prescribed" else None)


def _dispersion_errors(d: Any, scenario: Scenario | None) -> list[InputError]:
    """Problems of a [dispersions] table: against the nominal values when the
    scenario is valid, otherwise the checks that need none (so all show at once)."""
    if not isinstance(d, Mapping) or "dispersions" not in d:
        return []
    from docking.studies.dispersions import parse

    try:
        parse(d["dispersions"], scenario)
    except InputError as exc:
        return list(getattr(exc, "errors", [exc]))
    return []


def _close(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bool(np.max(np.abs(a - b)) <= CONSISTENCY_TOL * max(1.0, float(np.max(np.abs(b)))))


# --------------------------------------------------------------------------
# parsing with error collection
# --------------------------------------------------------------------------

_BAD = object()


class _Errors:
    def __init__(self) -> None:
        self.items: list[InputError] = []
        self.warnings: list[InputError] = []

    def warn(self, field_: str, reason: str) -> None:
        self.warnings.append(InputError(field_, reason))

    def add(self, field_: str, reason: str) -> object:
        self.items.append(InputError(field_, reason))
        return _BAD

    def run(self, fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except InputError as exc:
            if isinstance(exc, ScenarioError):
                self.items.extend(exc.errors)
            else:
                self.items.append(exc)
            return _BAD


def _is_number(x) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(
        x, (bool, np.bool_)
    )


def _real(x, key: str, e: _Errors, shape: tuple[int, ...], want: str) -> Any:
    """``x`` as a float array of ``shape`` by the one coercion rule (docking._validate)."""
    if isinstance(x, Mapping):
        return e.add(key, f"expected {want}, got a table {v.short(x)}")
    try:
        a = v.real_array(x, key)
    except InputError as exc:
        return e.add(key, exc.reason if not shape else f"expected {want}: {exc.reason}")
    if a.shape != shape:
        return e.add(key, f"expected {want}, got {v.short(x)}")
    if not np.all(np.isfinite(a)):
        return e.add(key, "contains NaN or inf" if shape else f"must be finite, got {v.short(x)}")
    return a


def _number(x, key: str, e: _Errors, *, positive: bool = False) -> Any:
    a = _real(x, key, e, (), "a number")
    if a is _BAD:
        return _BAD
    if positive and not a > 0:
        return e.add(key, f"must be positive, got {v.short(x)}")
    return float(a)


def _vector(x, key: str, e: _Errors) -> Any:
    return _real(x, key, e, (3,), "a list of 3 numbers")


def _matrix(x, key: str, e: _Errors) -> Any:
    return _real(x, key, e, (3, 3), "a 3x3 list of lists of numbers")


def _table(x, key: str, e: _Errors) -> Any:
    if not isinstance(x, Mapping):
        return e.add(key, f"expected a table, got {v.short(x)}")
    return x


def _keys(sec: Mapping, prefix: str, allowed: Sequence[str], required: Sequence[str], e: _Errors):
    for k in sec:
        if k not in allowed:
            e.add(
                f"{prefix}.{k}" if prefix else str(k),
                f"unknown key (allowed: {', '.join(allowed)})",
            )
    for k in required:
        if k not in sec:
            e.add(f"{prefix}.{k}" if prefix else k, "missing (required)")


def _inertia(x, key: str, e: _Errors) -> Any:
    if isinstance(x, Mapping):
        _keys(x, key, ("moments", "products", "convention"), ("moments",), e)
        if "moments" not in x:
            return _BAD
        moments = _vector(x["moments"], f"{key}.moments", e)
        products = _vector(x.get("products", [0, 0, 0]), f"{key}.products", e)
        conv = x.get("convention")
        if conv is None:
            if "products" in x:
                return e.add(f"{key}.convention", "required with products: 'integral' or 'tensor'")
            conv = "tensor"
        if conv not in ("integral", "tensor"):
            return e.add(
                f"{key}.convention", f"must be 'integral' or 'tensor', got {v.short(conv)}"
            )
        if moments is _BAD or products is _BAD:
            return _BAD

        def build():
            try:
                return inertia_tensor(moments, products, convention=conv)
            except InputError as exc:
                raise InputError(key, exc.reason) from exc

        return e.run(build)
    a = _matrix(x, key, e)
    if a is _BAD:
        return _BAD
    return e.run(lambda: v.inertia(a, key))


def _angle(x: Mapping, key: str, e: _Errors) -> Any:
    """``angle`` [rad] or ``angle_deg`` [deg] of an angle table (exactly one)."""
    if ("angle" in x) == ("angle_deg" in x):
        return e.add(f"{key}.angle", "give exactly one of angle (rad) or angle_deg (deg)")
    if "angle_deg" in x:
        deg = _number(x["angle_deg"], f"{key}.angle_deg", e)
        return deg if deg is _BAD else math.radians(deg)
    angle = _number(x["angle"], f"{key}.angle", e)
    if angle is not _BAD and abs(angle) > ANGLE_WARN:
        e.warn(
            f"{key}.angle",
            f"{angle:g} rad ({math.degrees(angle):g} deg) is more than {ANGLE_WARN:g} rad: "
            "if degrees were meant, write angle_deg",
        )
    return angle


def _axis_angle(x, key: str, e: _Errors) -> Any:
    _keys(x, key, ("axis", "angle", "angle_deg"), ("axis",), e)
    if "axis" not in x:
        return _BAD
    axis = _vector(x["axis"], f"{key}.axis", e)
    angle = _angle(x, key, e)
    if axis is _BAD or angle is _BAD:
        return _BAD
    if not np.linalg.norm(axis) > 0:
        return e.add(f"{key}.axis", "must be a non-zero vector")
    return axis_angle_matrix(axis, angle)


def _attitude(x, key: str, e: _Errors) -> Any:
    """A DCM, ``{axis, angle | angle_deg}``, or ``{mated, misalignment}``.

    ``{mated = C_mated, misalignment = {axis, angle}}`` is the mated attitude
    turned by the misalignment, a rotation about ``axis`` in main axes:
    C = R(axis, angle) C_mated.
    """
    if isinstance(x, Mapping) and ("mated" in x or "misalignment" in x):
        _keys(x, key, ("mated", "misalignment"), ("mated", "misalignment"), e)
        if "mated" not in x or "misalignment" not in x:
            return _BAD
        if isinstance(x["mated"], Mapping) and "mated" in x["mated"]:
            return e.add(f"{key}.mated", "must be a DCM or {axis, angle}, not another mated table")
        mated = _attitude(x["mated"], f"{key}.mated", e)
        mis = x["misalignment"]
        if not isinstance(mis, Mapping):
            return e.add(f"{key}.misalignment", f"expected a table {{axis, angle}}, got {mis!r}")
        R = _axis_angle(mis, f"{key}.misalignment", e)
        if mated is _BAD or R is _BAD:
            return _BAD
        return R @ mated
    if isinstance(x, Mapping):
        return _axis_angle(x, key, e)
    a = _matrix(x, key, e)
    if a is _BAD:
        return _BAD
    return e.run(lambda: v.rotation(a, key))


def _port(x, e: _Errors) -> Any:
    sec = _table(x, "port", e)
    if sec is _BAD:
        return _BAD
    _keys(sec, "port", ("point", "attitude"), (), e)
    point = _vector(sec["point"], "port.point", e) if "point" in sec else None
    att = _attitude(sec["attitude"], "port.attitude", e) if "attitude" in sec else None
    if point is _BAD or att is _BAD:
        return _BAD
    return e.run(lambda: PortSpec(point, att))


def _limits(x, e: _Errors) -> Any:
    sec = _table(x, "limits", e)
    if sec is _BAD:
        return _BAD
    _keys(sec, "limits", tuple(LOADS), (), e)
    out = {}
    for k, val in sec.items():
        if k in LOADS:
            out[k] = _number(val, f"limits.{k}", e, positive=True)
    if any(val is _BAD for val in out.values()):
        return _BAD
    return out


def _check_limits(limits: Mapping[str, float]) -> dict[str, float]:
    if not isinstance(limits, Mapping):
        raise InputError("limits", f"expected a mapping of load name -> limit, got {limits!r}")
    out = {}
    for k, val in limits.items():
        if k not in LOADS:
            raise InputError(f"limits.{k}", f"unknown load (allowed: {', '.join(LOADS)})")
        out[k] = float(_one(v.scalar(val, f"limits.{k}", positive=True), 0, f"limits.{k}"))
    return out


def _choice(x, key: str, options: Sequence[str], e: _Errors) -> Any:
    if not isinstance(x, str) or x not in options:
        return e.add(key, f"must be one of {', '.join(repr(o) for o in options)}, got {v.short(x)}")
    return x


def _profile(x, key: str, options: Sequence[str], e: _Errors) -> Any:
    """A profile name, or a Bézier table ``{kind = "bezier", points, axis}``."""
    if not isinstance(x, Mapping):
        if not isinstance(x, str) or x not in options:
            return e.add(
                key,
                f"must be one of {', '.join(repr(o) for o in options)} or a table "
                f"{{kind = {BEZIER!r}, points = [...]}}, got {x!r}",
            )
        return x
    rotation = key.endswith("rotation")
    allowed = ("kind", "points", "axis") if rotation else ("kind", "points")
    _keys(x, key, allowed, ("kind", "points"), e)
    if "kind" in x and x["kind"] != BEZIER:
        return e.add(f"{key}.kind", f"must be {BEZIER!r}, got {x['kind']!r}")
    if "kind" not in x or "points" not in x:
        return _BAD
    pts = x["points"]
    if rotation:
        ok = isinstance(pts, list) and all(_is_number(c) for c in pts)
        want = "a list of angles [rad]"
    else:
        ok = isinstance(pts, list) and all(
            isinstance(r, list) and len(r) == 3 and all(_is_number(c) for c in r) for r in pts
        )
        want = "a list of [x, y, z] points [m]"
    if not ok:
        return e.add(f"{key}.points", f"expected {want}, got {pts!r}")
    axis = None
    if "axis" in x:
        axis = _vector(x["axis"], f"{key}.axis", e)
        if axis is _BAD:
            return _BAD

    def build():
        try:
            return Bezier(np.array(pts, dtype=float), axis)
        except InputError as exc:
            raise InputError(f"{key}.{exc.field}", exc.reason) from exc

    return e.run(build)


def _vehicle(sec: Mapping, prefix: str, e: _Errors, *, attitude: bool) -> Any:
    allowed = ["mass", "inertia", "velocity", "angular_velocity"]
    if attitude:
        allowed.insert(2, "attitude")
    _keys(sec, prefix, allowed, ("mass", "inertia"), e)
    mass = _number(sec["mass"], f"{prefix}.mass", e, positive=True) if "mass" in sec else _BAD
    inertia = _inertia(sec["inertia"], f"{prefix}.inertia", e) if "inertia" in sec else _BAD
    vel = _vector(sec.get("velocity", [0, 0, 0]), f"{prefix}.velocity", e)
    ang = _vector(sec.get("angular_velocity", [0, 0, 0]), f"{prefix}.angular_velocity", e)
    att = np.eye(3)
    if attitude and "attitude" in sec:
        att = _attitude(sec["attitude"], f"{prefix}.attitude", e)
    if any(x is _BAD for x in (mass, inertia, vel, ang, att)):
        return _BAD
    return e.run(lambda: Vehicle(mass, inertia, vel, ang, att, name=prefix))


def _parse(d: Mapping[str, Any], name: str) -> tuple[Scenario | None, list[InputError]]:
    e = _Errors()
    if not isinstance(d, Mapping):
        e.add("scenario", f"expected a table (dict), got {type(d).__name__}")
        return None, e.items
    _keys(
        d,
        "",
        # [dispersions] belongs to sweeps (docking.dispersions); a scenario
        # built from such a file is the nominal case.
        ("main", "rendezvous", "contact", "maneuver", "latch", "port", "limits", "dispersions"),
        ("main", "rendezvous", "contact"),
        e,
    )

    def section(key):
        return _table(d[key], key, e) if key in d else _BAD

    main = section("main")
    rdv = section("rendezvous")
    ct = section("contact")
    main = _vehicle(main, "main", e, attitude=False) if main is not _BAD else _BAD
    rdv = _vehicle(rdv, "rendezvous", e, attitude=True) if rdv is not _BAD else _BAD

    contact = _BAD
    if ct is not _BAD:
        _keys(
            ct,
            "contact",
            (
                "main_point",
                "rendezvous_point",
                "model",
                "relative_velocity",
                "relative_angular_velocity",
            ),
            ("main_point", "rendezvous_point"),
            e,
        )
        mp = _vector(ct["main_point"], "contact.main_point", e) if "main_point" in ct else _BAD
        rp = (
            _vector(ct["rendezvous_point"], "contact.rendezvous_point", e)
            if "rendezvous_point" in ct
            else _BAD
        )
        model = _choice(ct.get("model", "prescribed"), "contact.model", MODELS, e)
        rv = (
            _vector(ct["relative_velocity"], "contact.relative_velocity", e)
            if "relative_velocity" in ct
            else None
        )
        ra = (
            _vector(ct["relative_angular_velocity"], "contact.relative_angular_velocity", e)
            if "relative_angular_velocity" in ct
            else None
        )
        if not any(x is _BAD for x in (mp, rp, model, rv, ra)):
            contact = ContactSpec(mp, rp, model, rv, ra)

    maneuver = None
    if "maneuver" in d:
        mv = _table(d["maneuver"], "maneuver", e)
        maneuver = _BAD if mv is _BAD else _maneuver(mv, e)

    latch = None
    if "latch" in d:
        la = _table(d["latch"], "latch", e)
        latch = _BAD
        if la is not _BAD:
            _keys(
                la,
                "latch",
                ("main_point", "port_position", "relative_attitude"),
                ("main_point",),
                e,
            )
            lp = _vector(la["main_point"], "latch.main_point", e) if "main_point" in la else _BAD
            pp = (
                _vector(la["port_position"], "latch.port_position", e)
                if "port_position" in la
                else None
            )
            rel = (
                _attitude(la["relative_attitude"], "latch.relative_attitude", e)
                if "relative_attitude" in la
                else None
            )
            if not any(x is _BAD for x in (lp, pp, rel)):
                latch = LatchSpec(lp, pp, rel)

    port = _port(d["port"], e) if "port" in d else None
    limits = _limits(d["limits"], e) if "limits" in d else None

    if e.items or any(x is _BAD for x in (main, rdv, contact, maneuver, latch, port, limits)):
        return None, e.items
    sc = Scenario(main, rdv, contact, maneuver, latch, name, port, limits)
    object.__setattr__(sc, "_parse_warnings", tuple(e.warnings))
    return sc, []


def _maneuver(mv: Mapping, e: _Errors) -> Any:
    _keys(
        mv,
        "maneuver",
        ("duration", "translation", "rotation", "gravity", "samples", "rtol", "method", "force"),
        ("duration",),
        e,
    )
    T = _number(mv["duration"], "maneuver.duration", e, positive=True) if "duration" in mv else _BAD
    tr = _profile(mv.get("translation", "none"), "maneuver.translation", TRANSLATIONS, e)
    ro = _profile(mv.get("rotation", "none"), "maneuver.rotation", ROTATIONS, e)
    g = _vector(mv.get("gravity", [0, 0, 0]), "maneuver.gravity", e)
    n = mv.get("samples", 201)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 2 <= n <= MAX_SAMPLES:
        n = e.add("maneuver.samples", f"must be an integer in [2, {MAX_SAMPLES}], got {v.short(n)}")
    rtol = _number(mv.get("rtol", 1e-10), "maneuver.rtol", e, positive=True)
    if rtol is not _BAD and not 1e-15 <= rtol <= 1e-3:
        rtol = e.add("maneuver.rtol", f"must lie in [1e-15, 1e-3], got {rtol!r}")
    forces_raw = mv.get("force", [])
    forces: list = []
    if not isinstance(forces_raw, list):
        forces = [e.add("maneuver.force", "expected an array of tables ([[maneuver.force]])")]
    for k, f in enumerate(forces_raw if isinstance(forces_raw, list) else []):
        key = f"maneuver.force[{k}]"
        f = _table(f, key, e)
        if f is _BAD:
            forces.append(_BAD)
            continue
        _keys(
            f,
            key,
            ("lever_arm", "direction", "axis", "k_attitude", "k_rate"),
            ("lever_arm", "direction", "axis"),
            e,
        )
        vals = {
            "lever_arm": _vector(f["lever_arm"], f"{key}.lever_arm", e)
            if "lever_arm" in f
            else _BAD,
            "direction": _vector(f["direction"], f"{key}.direction", e)
            if "direction" in f
            else _BAD,
            "axis": _vector(f["axis"], f"{key}.axis", e) if "axis" in f else _BAD,
            "k_attitude": _number(f.get("k_attitude", 0.0), f"{key}.k_attitude", e),
            "k_rate": _number(f.get("k_rate", 0.0), f"{key}.k_rate", e),
        }
        if any(x is _BAD for x in vals.values()):
            forces.append(_BAD)
            continue
        forces.append(e.run(lambda vals=vals, key=key: ControlForce(**vals, name=key)))
    method = _choice(mv.get("method", "erk"), "maneuver.method", METHODS, e)
    if any(x is _BAD for x in (T, tr, ro, g, n, rtol, method, *forces)):
        return _BAD
    return ManeuverSpec(T, tr, ro, g, n, rtol, tuple(forces), method=method)


# --------------------------------------------------------------------------
# files and built-ins
# --------------------------------------------------------------------------


#: Largest scenario file read, in bytes (a scenario is a few kB; anything near
#: this is not one, and /dev/zero or a huge file must not be read to the end).
MAX_FILE_BYTES = 16 * 2**20

#: Deepest nesting of tables and arrays in a scenario (the schema needs 4).
MAX_DEPTH = 32


def _depth_problem(d: Any) -> str | None:
    """The dotted key of the first value nested deeper than MAX_DEPTH, else None."""
    stack: list[tuple[Any, int, str]] = [(d, 0, "")]
    while stack:
        x, depth, key = stack.pop()
        if depth > MAX_DEPTH:
            return key or "(top level)"
        if isinstance(x, Mapping):
            stack.extend((val, depth + 1, f"{key}.{k}" if key else str(k)) for k, val in x.items())
        elif isinstance(x, (list, tuple)):
            stack.extend((val, depth + 1, f"{key}[{j}]") for j, val in enumerate(x))
    return None


def parse_toml(text: str, source: str) -> dict:
    """TOML text -> dict, with the depth limit; errors name ``source``."""
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, f"not valid TOML: {v.clip(str(exc), 200)}") from exc
    except RecursionError as exc:
        raise InputError(
            source, f"arrays or inline tables nested too deeply (limit {MAX_DEPTH})"
        ) from exc
    where = _depth_problem(d)
    if where is not None:
        raise InputError(source, f"nested deeper than {MAX_DEPTH} levels (at {v.clip(where, 60)})")
    return d


def read_toml(path: str | Path) -> dict:
    """The raw dict of a TOML scenario file.

    Bounded: at most :data:`MAX_FILE_BYTES` are read and nesting is limited to
    :data:`MAX_DEPTH`; every problem (missing, a directory, unreadable, not
    UTF-8, too large, too deep, bad syntax) is an :class:`InputError` naming
    the file.
    """
    p = Path(path)
    src = str(p)
    try:
        with p.open("rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError as exc:
        raise InputError(src, "no such scenario file") from exc
    except IsADirectoryError as exc:
        raise InputError(src, "is a directory, not a scenario file") from exc
    except PermissionError as exc:
        raise InputError(src, "cannot read the scenario file: permission denied") from exc
    except OSError as exc:
        raise InputError(src, f"cannot read the scenario file: {exc.strerror or exc}") from exc
    if len(data) > MAX_FILE_BYTES:
        raise InputError(
            src, f"larger than {MAX_FILE_BYTES // 2**20} MB: not a scenario file (the limit)"
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(
            src, f"not a UTF-8 text file (invalid byte at offset {exc.start}): is it binary?"
        ) from exc
    return parse_toml(text, src)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a TOML scenario file."""
    p = Path(path)
    return Scenario.from_dict(read_toml(p), name=p.stem)


def builtin_names() -> tuple[str, ...]:
    """Names of the built-in scenarios."""
    return tuple(BUILTINS)


def builtin_description(name: str) -> str:
    _check_builtin(name)
    return BUILTINS[name]


def _check_builtin(name: str) -> None:
    if name not in BUILTINS:
        raise InputError(
            "scenario", f"no built-in scenario {v.short(name)}; known: {', '.join(BUILTINS)}"
        )


@functools.cache
def _builtin_text(name: str) -> str:
    return package_file("docking", "scenarios", f"{name}.toml").read_text()


def builtin_dict(name: str) -> dict:
    """The raw dict of a built-in scenario (a fresh copy each call)."""
    _check_builtin(name)
    return parse_toml(_builtin_text(name), name)


def builtin_path(name: str) -> Path:
    """Path of a built-in scenario's TOML file."""
    _check_builtin(name)
    return Path(str(package_file("docking", "scenarios", f"{name}.toml")))


def builtin(name: str) -> Scenario:
    """A built-in scenario by name (see :func:`builtin_names`)."""
    return Scenario.from_dict(builtin_dict(name), name=name)
