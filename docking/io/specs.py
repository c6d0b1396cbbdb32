"""The sections of a scenario as Python values: [contact], [maneuver], [latch], [port].

Each Spec checks its fields by the rows of :mod:`docking.io.schema` (the rule
the dict parser :mod:`docking.io.scenario_dict` applies too), and reports every
bad field at once: one :class:`~docking.InputError`, or a
:class:`ScenarioError` listing several.  The keys are those of the file
(``docs/scenario.md``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from docking.io import schema
from docking.model import validate as v
from docking.phases.bezier import Bezier
from docking.phases.forces import ControlForce, ForceLaw
from docking.phases.profiles import TimeFunction

InputError = v.InputError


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


def errors_of(exc: InputError) -> list[InputError]:
    """The InputErrors an exception carries (several for a ScenarioError)."""
    return list(getattr(exc, "errors", [exc]))


def raise_all(errors: Sequence[InputError]) -> None:
    """Raise the one error, or all of them as a ScenarioError; nothing if none."""
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise ScenarioError(errors)


def check_fields(spec, section: str, names: Sequence[str]) -> list[InputError]:
    """Check and set each named field of ``spec`` by its schema row
    (``section.name``); a ``None`` is an absent optional key.  Returns the errors."""
    errors: list[InputError] = []
    for name in names:
        val = getattr(spec, name)
        if val is None:
            continue
        try:
            object.__setattr__(spec, name, schema.FIELDS[f"{section}.{name}"].check(val))
        except InputError as exc:
            errors.extend(errors_of(exc))
    return errors


def _default(key: str):
    return field(default_factory=lambda: schema.default(key))


@dataclass(frozen=True, eq=False)
class ContactSpec:
    """[contact]: the contact points and prescriptions (``docs/scenario.md``).

    ``normal``, ``restitution`` and ``friction`` belong to ``model="impact"``
    (n from M into m, main axes, normalised where it acts; Stronge's e in
    [0, 1]; Coulomb's mu >= 0, ``inf`` for a rough contact).  Which keys each
    model takes is checked by :meth:`docking.io.scenario.Scenario.problems`.
    """

    main_point: np.ndarray
    rendezvous_point: np.ndarray
    model: str = schema.default("contact.model")
    relative_velocity: np.ndarray | None = None
    relative_angular_velocity: np.ndarray | None = None
    normal: np.ndarray | None = None
    restitution: float | None = None
    friction: float | None = None

    def __post_init__(self) -> None:
        names = (
            "main_point",
            "rendezvous_point",
            "model",
            "relative_velocity",
            "relative_angular_velocity",
            "normal",
            "restitution",
            "friction",
        )
        raise_all(check_fields(self, "contact", names))


def model_problems(ct: ContactSpec) -> list[InputError]:
    """The [contact] keys a model takes: the impact's own keys with it (and
    not q̇_c, ν0, which it leaves), none of them with the other models."""
    errors = []
    given = {k for k in (*schema.IMPACT_KEYS, *schema.IMPACT_OUTPUTS) if _get(ct, k) is not None}
    if ct.model == "impact":
        for key in schema.IMPACT_OUTPUTS:
            if key in given:
                errors.append(
                    InputError(
                        key,
                        "not allowed with model 'impact': it is an output of the impact "
                        f"(ContactResult.{key.split('.')[1]})",
                    )
                )
        for key in schema.IMPACT_KEYS:
            if key not in given:
                errors.append(InputError(key, "required with model 'impact'"))
    else:
        for key in schema.IMPACT_KEYS:
            if key in given:
                errors.append(
                    InputError(key, f"only with model 'impact' (the model is {ct.model!r})")
                )
    return errors


def _get(ct: ContactSpec, key: str):
    return getattr(ct, key.split(".")[1])


@dataclass(frozen=True, eq=False)
class ManeuverSpec:
    """[maneuver] (``docs/scenario.md``).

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
    translation: str | Bezier | TimeFunction = schema.default("maneuver.translation")
    rotation: str | Bezier | TimeFunction = schema.default("maneuver.rotation")
    gravity: np.ndarray = _default("maneuver.gravity")
    samples: int = schema.default("maneuver.samples")
    rtol: float = schema.default("maneuver.rtol")
    forces: tuple[ControlForce, ...] | ForceLaw = ()
    relative_position: TimeFunction | None = None
    relative_angular_velocity: TimeFunction | None = None
    method: str = schema.default("maneuver.method")

    def __post_init__(self) -> None:
        names = ("duration", "translation", "rotation", "gravity", "samples", "rtol", "method")
        errors = check_fields(self, "maneuver", names)
        if not callable(self.forces):
            forces = tuple(self.forces)
            for k, f in enumerate(forces):
                if not isinstance(f, ControlForce):
                    errors.append(
                        InputError(
                            f"maneuver.force[{k}]", f"expected a ControlForce, got {v.short(f)}"
                        )
                    )
            object.__setattr__(self, "forces", forces)
        raise_all(errors)


@dataclass(frozen=True, eq=False)
class LatchSpec:
    """[latch]: the latching point and the end of the maneuver (``docs/scenario.md``)."""

    main_point: np.ndarray
    port_position: np.ndarray | None = None
    relative_attitude: np.ndarray | None = None

    def __post_init__(self) -> None:
        names = ("main_point", "port_position", "relative_attitude")
        raise_all(check_fields(self, "latch", names))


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
        if self.attitude is None:
            object.__setattr__(self, "attitude", schema.default("port.attitude"))
        raise_all(check_fields(self, "port", ("point", "attitude")))


def check_limits(limits) -> dict[str, float]:
    """[limits] as ``{load: limit}``, each checked by its schema row."""
    if not isinstance(limits, Mapping):
        raise InputError("limits", f"expected a mapping of load name -> limit, got {limits!r}")
    out, errors = {}, []
    for k, val in limits.items():
        row = schema.FIELDS.get(f"limits.{k}")
        if row is None:
            errors.append(
                InputError(f"limits.{k}", f"unknown load (allowed: {', '.join(schema.LOADS)})")
            )
            continue
        try:
            out[k] = row.check(val, f"limits.{k}")
        except InputError as exc:
            errors.extend(errors_of(exc))
    raise_all(errors)
    return out
