"""Scenarios: the whole docking described as data (TOML or a dict).

A scenario has the tables [main] and [rendezvous] (the vehicles M and m),
[contact], and optionally [maneuver] (with any number of [[maneuver.force]]),
[latch], [port] and [limits].  Every key, with its type, range, default, unit
and frame, is a row of :data:`docking.io.schema.FIELDS`, printed as
``docs/scenario.md``; the Spec classes (:mod:`docking.io.specs`) and the dict
parser (:mod:`docking.io.scenario_dict`) both check by those rows.  For
example::

    [main]
    mass = 5000.0                      # kg
    inertia = [[...], [...], [...]]    # kg m^2 about the mass centre, main axes

    [maneuver]
    duration = 30.0                    # T, s
    translation = "minimum-jerk"       # or { kind = "bezier", points = [[x, y, z], ...] }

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

With ``model = "compliant"`` (issue 22) the vehicles start apart and fly
freely until a probe is captured or escapes: :mod:`docking.io.scenario_compliant`.

With ``model = "impact"`` the contact is a point impact decided by the bodies
and the interface: ``normal`` n (from M into m), ``restitution`` e and
``friction`` mu are required, and q̇_c and ν0 are its outputs, not inputs
(``relative_velocity`` and ``relative_angular_velocity`` are refused).  The
contact points must approach, u·n < 0 (:func:`approach_velocity`).  A
maneuver then starts from the impact's state: ``from-contact`` profiles take
its q̇_c and ν0, and any other profile must agree with them.

Every problem is reported as an :class:`~docking.InputError` naming the dotted
key; :meth:`Scenario.validate` collects all of them in one pass, and
:meth:`Scenario.from_dict` raises them together as a :class:`ScenarioError`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from docking.io import scenario_compliant, schema
from docking.io.scenario_dict import ANGLE_WARN, parse
from docking.io.scenario_files import (
    BUILTINS,
    MAX_DEPTH,
    MAX_FILE_BYTES,
    builtin_description,
    builtin_dict,
    builtin_names,
    builtin_path,
    parse_toml,
    read_toml,
)
from docking.io.schema import MAX_SAMPLES, MODELS
from docking.io.specs import (
    CaptureSpec,
    ContactSpec,
    GuideSpec,
    LatchSpec,
    ManeuverSpec,
    MechanismSpec,
    PortSpec,
    ProbeSpec,
    ScenarioError,
    check_limits,
    model_problems,
)
from docking.model import validate as v
from docking.model.vehicle import Vehicle
from docking.phases.bezier import Bezier
from docking.phases.profiles import (
    CONSISTENCY_TOL,
    FROM_CONTACT,
    Motion,
    motion,
    relative_motion,
)

InputError = v.InputError

#: The documented envelope of contact conditions; beyond it a scenario still
#: runs but draws a warning (a speed in mm/s or a rate in deg/s, most often).
#: Relative speed of the mass centres |u0 - U0| and of the contact points
#: |q̇_c| [m/s]; any angular velocity, and relative rate |ν0| [rad/s].
ENVELOPE = {"speed": 1.0, "rate": 0.1}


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
    #: r(0), m's mass centre from M's at t = 0, main axes [m] (``rendezvous.position``):
    #: the compliant model's start, where the vehicles are apart.
    rendezvous_position: np.ndarray | None = None

    def __post_init__(self) -> None:
        if (r0 := self.rendezvous_position) is not None:
            object.__setattr__(
                self, "rendezvous_position", schema.FIELDS["rendezvous.position"].check(r0)
            )
        if self.port is not None and not isinstance(self.port, PortSpec):
            raise InputError("port", f"expected a PortSpec, got {type(self.port).__name__}")
        if self.limits is not None:
            object.__setattr__(self, "limits", check_limits(self.limits))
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
        """Build from a scenario dict (``docs/scenario.md``); raises
        :class:`ScenarioError` with every problem.  A ``[dispersions]`` table
        is left to the sweeps (:mod:`docking.studies.dispersions`)."""
        scenario, errors = cls._parse(d, name)
        problems = errors or scenario.problems()
        if problems:
            raise ScenarioError(problems)
        return scenario

    @classmethod
    def validate(cls, d: Mapping[str, Any]) -> list[InputError]:
        """Every problem of a scenario dict, without raising (empty if valid)."""
        scenario, errors = cls._parse(d, "")
        return errors or scenario.problems()

    @classmethod
    def _parse(cls, d: Mapping[str, Any], name: str) -> tuple[Scenario | None, list[InputError]]:
        parts, errors, warnings = parse(d)
        if errors:
            return None, errors
        scenario = cls(**parts, name=name)
        object.__setattr__(scenario, "_parse_warnings", tuple(warnings))
        return scenario, []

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
        c: dict[str, Any] = {"model": ct.model}
        if not ct.socket_implied:
            c["main_point"] = lst(ct.main_point)
            c["rendezvous_point"] = lst(ct.rendezvous_point)
        if self.rendezvous_position is not None:
            out["rendezvous"]["position"] = lst(self.rendezvous_position)
        for k in ("relative_velocity", "relative_angular_velocity", "normal"):
            if getattr(ct, k) is not None:
                c[k] = lst(getattr(ct, k))
        if ct.restitution is not None:
            c["restitution"] = float(ct.restitution)
        if ct.friction is not None:  # JSON has no infinity: a rough contact is "inf"
            mu = float(ct.friction)
            c["friction"] = schema.INF_TEXT if mu == np.inf else mu
        c.update(scenario_compliant.file_entries(ct))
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
                        # only off the default: files written before forces on m stay as they were
                        **({} if f.body == "main" else {"body": f.body}),
                    }
                    for f in mv.forces
                ],
            }
            if mv.mechanism is not None:
                out["maneuver"]["mechanism"] = mv.mechanism.to_dict()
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
            start_velocity=self._start_velocity(),
            start_angular_velocity=self._start_rate(),
        )

    def _start_velocity(self) -> np.ndarray | None:
        """q̇_c for a ``from-contact`` translation: ``contact.relative_velocity``,
        or after an impact the relative velocity it leaves (q̇_c = u⁺)."""
        mv, ct = self.maneuver, self.contact
        if ct.model != "impact":
            return ct.relative_velocity
        if not (isinstance(mv.translation, str) and mv.translation == FROM_CONTACT):
            return None
        return np.asarray(self.solve_contact().relative_velocity, dtype=float)

    def _start_rate(self) -> np.ndarray | None:
        """ν0 for a ``from-contact`` rotation: the prescribed model's
        ``relative_angular_velocity``, or for a torque-free contact the rate it
        leaves, ω0 - Ω0 (appendix), which needs only q̇_c = ṡ(0+)."""
        mv, ct = self.maneuver, self.contact
        if not (isinstance(mv.rotation, str) and mv.rotation == FROM_CONTACT):
            return None
        if ct.model == "prescribed":
            return ct.relative_angular_velocity
        if ct.model == "impact":  # the impact leaves nu0 (it needs no maneuver)
            return np.asarray(self.solve_contact().relative_angular_velocity, dtype=float)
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
            phase = schema.LOADS[k][2]
            if (phase == "maneuver" and mv is None) or (phase == "latch" and la is None):
                errors.append(
                    InputError(f"limits.{k}", f"the scenario has no [{phase}] to load it")
                )
        errors += model_problems(ct)
        errors += scenario_compliant.problems(self, errors)
        if ct.model == "compliant":
            return errors
        if mv is None and ct.model != "impact":
            if ct.relative_velocity is None:
                errors.append(
                    InputError("contact.relative_velocity", "required without [maneuver]")
                )
            if ct.model == "prescribed" and ct.relative_angular_velocity is None:
                errors.append(
                    InputError("contact.relative_angular_velocity", "required without [maneuver]")
                )
        if ct.model == "impact" and not errors:
            un = float(approach_velocity(self) @ _unit(ct.normal))
            if not un < 0:
                errors.append(InputError("contact.normal", _separating(un)))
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

    def capture_arguments(self) -> dict[str, Any]:
        """The keyword arguments of :func:`docking.capture` for this compliant
        scenario (all but the two vehicles): ``docking.capture(sc.main,
        sc.rendezvous, **sc.capture_arguments())``."""
        return scenario_compliant.capture_arguments(self)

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
        if not errors and ct.model == "impact":
            errors += self._impact_start(qdot_c, nu0)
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

    def _impact_start(self, qdot_c: np.ndarray, nu0: np.ndarray) -> list[InputError]:
        """The maneuver after an impact starts from the impact's state: its
        ṡ(0+) and ν(0+) are the q̇_c and ν0 the impact leaves."""
        res = self.solve_contact()
        errors = []
        for key, what, got, want in (
            ("maneuver.translation", "s'(0+)", qdot_c, res.relative_velocity),
            ("maneuver.rotation", "nu(0+)", nu0, res.relative_angular_velocity),
        ):
            want = np.asarray(want, dtype=float)
            if not _close(got, want):
                errors.append(
                    InputError(
                        key,
                        f"after an impact the maneuver starts from the impact's state, "
                        f"{want.tolist()}, but {what} = {np.asarray(got).tolist()} "
                        "(use 'from-contact')",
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
        if cached is None and self.contact.model == "compliant":
            raise InputError(
                "contact.model",
                "a compliant contact is a simulation (docking.capture(..., "
                "**scenario.capture_arguments())), not an impulsive contact phase",
            )
        if cached is None:
            from docking.phases.contact import contact  # local: contact imports nothing of ours

            ct = self.contact
            if ct.model == "impact":
                # the impact needs no prescription (q̇_c and ν0 are its outputs)
                kwargs = {
                    "normal": ct.normal,
                    "restitution": ct.restitution,
                    "friction": ct.friction,
                }
            else:
                qdot_c, nu0 = self.contact_prescriptions()
                kwargs = {"relative_velocity": qdot_c, "relative_angular_velocity": nu0}
            try:
                cached = contact(
                    self.main,
                    self.rendezvous,
                    main_point=ct.main_point,
                    rendezvous_point=ct.rendezvous_point,
                    model=ct.model,
                    **kwargs,
                )
            except InputError as exc:
                raise InputError(contact_key(exc.field), exc.reason) from exc
            object.__setattr__(self, "_contact", cached)
        return cached

    def contact_prescriptions(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(q̇_c, ν0) for the contact phase: from the maneuver at 0+ when there is
        one; (None, None) for an impact, whose outputs they are."""
        ct = self.contact
        if ct.model == "impact":
            return None, None
        if self.maneuver is None:
            return ct.relative_velocity, ct.relative_angular_velocity
        start = self.motion().at_start()
        return start["sdot"], (start["nu"] if ct.model == "prescribed" else None)


def contact_key(name: str) -> str:
    """The scenario key of an argument of :func:`docking.contact` (``normal`` ->
    ``contact.normal``; a vehicle's ``main.mass`` and other keys as they are)."""
    if name in {f.name for f in schema.section("contact")}:
        return f"contact.{name}"
    return schema.SCENARIO_KEYS.get(name, name)


def _unit(n) -> np.ndarray:
    n = np.asarray(n, dtype=float)
    return n / np.linalg.norm(n)


def approach_velocity(scenario: Scenario) -> np.ndarray:
    """u⁻ = (v + ω × r_m) − (V + Ω × r_M): the velocity of m's contact point
    relative to M's before contact, main axes [m/s] (r_M = ``contact.main_point``,
    r_m = C ``contact.rendezvous_point``).  An impact needs u⁻·n < 0."""
    M, m, ct = scenario.main, scenario.rendezvous, scenario.contact
    r_M = np.asarray(ct.main_point, dtype=float)
    r_m = np.asarray(m.attitude, dtype=float) @ np.asarray(ct.rendezvous_point, dtype=float)
    u_m = np.asarray(m.velocity, dtype=float) + np.cross(m.angular_velocity, r_m)
    return u_m - (np.asarray(M.velocity, dtype=float) + np.cross(M.angular_velocity, r_M))


def _separating(un: float) -> str:
    return (
        f"the contact points separate (u.n = {un:.6g} m/s >= 0): an impact needs them to "
        "approach along the normal, u.n < 0, with u = (v + omega x r_m) - (V + Omega x r_M) "
        "and n from M into m"
    )


def _close(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bool(np.max(np.abs(a - b)) <= CONSISTENCY_TOL * max(1.0, float(np.max(np.abs(b)))))


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a TOML scenario file."""
    p = Path(path)
    return Scenario.from_dict(read_toml(p), name=p.stem)


def builtin(name: str) -> Scenario:
    """A built-in scenario by name (see :func:`builtin_names`)."""
    return Scenario.from_dict(builtin_dict(name), name=name)


__all__ = [
    "ANGLE_WARN",
    "BUILTINS",
    "CONSISTENCY_TOL",
    "ENVELOPE",
    "MAX_DEPTH",
    "MAX_FILE_BYTES",
    "MAX_SAMPLES",
    "MODELS",
    "CaptureSpec",
    "ContactSpec",
    "GuideSpec",
    "InputError",
    "LatchSpec",
    "ManeuverSpec",
    "MechanismSpec",
    "PortSpec",
    "ProbeSpec",
    "Scenario",
    "ScenarioError",
    "approach_velocity",
    "builtin",
    "builtin_description",
    "builtin_dict",
    "builtin_names",
    "builtin_path",
    "contact_key",
    "load_scenario",
    "parse_toml",
    "read_toml",
]
