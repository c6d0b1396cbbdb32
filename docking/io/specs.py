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


def _check_row(spec, prefix: str, key: str, names: Sequence[str]) -> list[InputError]:
    """Like :func:`check_fields` for a table of an array (``contact.probe[]``),
    the errors naming ``key`` (``contact.probe[1]``)."""
    errors: list[InputError] = []
    for name in names:
        val = getattr(spec, name)
        if val is None:
            continue
        try:
            row = schema.FIELDS[f"{prefix}.{name}"]
            object.__setattr__(spec, name, row.check(val, f"{key}.{name}"))
        except InputError as exc:
            errors.extend(errors_of(exc))
    return errors


@dataclass(frozen=True, eq=False)
class ProbeSpec:
    """[[contact.probe]]: a sphere fixed in m, ``center`` rho_j from m's mass
    centre in rendezvous axes [m], ``radius`` r_j [m]."""

    center: np.ndarray
    radius: float
    key: str = "contact.probe[0]"

    def __post_init__(self) -> None:
        errors = []
        for name in ("center", "radius"):
            if getattr(self, name) is None:
                errors.append(InputError(f"{self.key}.{name}", "missing (required)"))
        errors += _check_row(self, "contact.probe[]", self.key, ("center", "radius"))
        raise_all(errors)

    def to_dict(self) -> dict:
        return {"center": np.asarray(self.center, float).tolist(), "radius": float(self.radius)}


@dataclass(frozen=True, eq=False)
class GuideSpec:
    """[[contact.guide]]: a surface fixed in M (main axes, from M's mass centre).

    ``shape="plane"``: ``point`` on it, ``axis`` its outward normal.
    ``shape="cone"``: ``point`` its apex, ``axis`` the direction the funnel
    opens along, ``half_angle_deg`` alpha in (0, 90), ``length`` L its slant
    length; the probe moves inside it.  ``axis`` is kept as given (it is
    normalised where it acts)."""

    shape: str
    point: np.ndarray
    axis: np.ndarray
    half_angle_deg: float | None = None
    length: float | None = None
    key: str = "contact.guide[0]"

    def __post_init__(self) -> None:
        names = ("shape", "point", "axis", "half_angle_deg", "length")
        errors = []
        for name in names[:3]:
            if getattr(self, name) is None:
                errors.append(InputError(f"{self.key}.{name}", "missing (required)"))
        errors += _check_row(self, "contact.guide[]", self.key, names)
        if not errors:
            for name in ("half_angle_deg", "length"):
                given = getattr(self, name) is not None
                if self.shape == "cone" and not given:
                    errors.append(InputError(f"{self.key}.{name}", "required with shape 'cone'"))
                if self.shape == "plane" and given:
                    errors.append(
                        InputError(
                            f"{self.key}.{name}", "only with shape 'cone' (a plane has none)"
                        )
                    )
        raise_all(errors)

    @property
    def unit_axis(self) -> np.ndarray:
        a = np.asarray(self.axis, dtype=float)
        return a / np.linalg.norm(a)

    def gap(self, center: np.ndarray, radius: float) -> float | None:
        """g of a sphere (centre in main axes [m], radius [m]) against this guide:
        the signed distance of the centre to the surface on its free side, minus
        the radius; None where a cone has no contact (axial projection of the
        centre outside 0..L cos alpha).  The integrated geometry is the derived
        one (derive/compliant.py); this closed form serves the start check
        (a probe may not start inside a guide)."""
        d = np.asarray(center, dtype=float) - np.asarray(self.point, dtype=float)
        n = self.unit_axis
        if self.shape == "plane":
            return float(d @ n) - radius
        alpha = np.radians(self.half_angle_deg)
        x = float(d @ n)
        if not 0.0 <= x <= self.length * np.cos(alpha):
            return None
        rho = float(np.linalg.norm(d - x * n))
        return x * np.sin(alpha) - rho * np.cos(alpha) - radius

    def to_dict(self) -> dict:
        out = {
            "shape": self.shape,
            "point": np.asarray(self.point, float).tolist(),
            "axis": np.asarray(self.axis, float).tolist(),
        }
        if self.shape == "cone":
            out["half_angle_deg"] = float(self.half_angle_deg)
            out["length"] = float(self.length)
        return out


@dataclass(frozen=True, eq=False)
class CaptureSpec:
    """[contact.capture]: captured when a probe centre is within ``radius`` [m]
    of ``point`` (M-fixed, main axes from M's mass centre) with its speed
    relative to M at most ``max_speed`` [m/s]."""

    point: np.ndarray
    radius: float
    max_speed: float

    def __post_init__(self) -> None:
        names = ("point", "radius", "max_speed")
        errors = [
            InputError(f"contact.capture.{n}", "missing (required)")
            for n in names
            if getattr(self, n) is None
        ]
        errors += check_fields(self, "contact.capture", names)
        raise_all(errors)

    def to_dict(self) -> dict:
        return {
            "point": np.asarray(self.point, float).tolist(),
            "radius": float(self.radius),
            "max_speed": float(self.max_speed),
        }


def _probe(x, k: int) -> ProbeSpec:
    key = f"contact.probe[{k}]"
    if isinstance(x, ProbeSpec):
        return x if x.key == key else ProbeSpec(x.center, x.radius, key)
    if isinstance(x, Mapping):
        _only(x, key, ("center", "radius"))
        return ProbeSpec(x.get("center"), x.get("radius"), key)
    raise InputError(key, f"expected a ProbeSpec or a table {{center, radius}}, got {v.short(x)}")


def _guide(x, k: int) -> GuideSpec:
    key = f"contact.guide[{k}]"
    names = ("shape", "point", "axis", "half_angle_deg", "length")
    if isinstance(x, GuideSpec):
        return x if x.key == key else GuideSpec(*(getattr(x, n) for n in names), key)
    if isinstance(x, Mapping):
        _only(x, key, names)
        return GuideSpec(*(x.get(n) for n in names), key)
    raise InputError(
        key, f"expected a GuideSpec or a table {{shape, point, axis, ...}}, got {v.short(x)}"
    )


def _only(x: Mapping, key: str, names: Sequence[str]) -> None:
    for k in x:
        if k not in names:
            raise InputError(f"{key}.{k}", f"unknown key (allowed: {', '.join(names)})")


def _array(values, key: str, make) -> tuple:
    if values is None:
        return ()
    if isinstance(values, (Mapping, str)) or not isinstance(values, Sequence):
        raise InputError(key, f"expected an array of tables ([[{key}]]), got {v.short(values)}")
    out, errors = [], []
    for k, x in enumerate(values):
        try:
            out.append(make(x, k))
        except InputError as exc:
            errors.extend(errors_of(exc))
    raise_all(errors)
    return tuple(out)


@dataclass(frozen=True, eq=False)
class ContactSpec:
    """[contact]: the contact points and prescriptions (``docs/scenario.md``).

    ``normal``, ``restitution`` and ``friction`` belong to ``model="impact"``
    (n from M into m, main axes, normalised where it acts; Stronge's e in
    [0, 1]; Coulomb's mu >= 0, ``inf`` for a rough contact).

    ``model="compliant"`` (issue 22) takes ``stiffness`` k [N/m], exactly one
    of ``damping`` c [N s/m] or ``restitution`` e (the apparent restitution of
    the clipped Kelvin-Voigt law), ``friction`` mu (default 0),
    ``friction_velocity`` v_s [m/s] (default
    :data:`~docking.io.schema.FRICTION_VELOCITY`), ``duration`` [s], and the
    ``probes``, ``guides`` (sequences of :class:`ProbeSpec`, :class:`GuideSpec`
    or their tables) and ``capture`` (:class:`CaptureSpec` or its table).
    Its socket is the capture: ``main_point`` and ``rendezvous_point`` are not
    given, and read as ``capture.point`` and the first probe's centre.

    Which keys each model takes is checked by :func:`model_problems`.
    """

    main_point: np.ndarray | None = None
    rendezvous_point: np.ndarray | None = None
    model: str = schema.default("contact.model")
    relative_velocity: np.ndarray | None = None
    relative_angular_velocity: np.ndarray | None = None
    normal: np.ndarray | None = None
    restitution: float | None = None
    friction: float | None = None
    stiffness: float | None = None
    damping: float | None = None
    friction_velocity: float | None = None
    duration: float | None = None
    probes: Sequence[ProbeSpec] = ()
    guides: Sequence[GuideSpec] = ()
    capture: CaptureSpec | None = None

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
            "stiffness",
            "damping",
            "friction_velocity",
            "duration",
        )
        errors = check_fields(self, "contact", names)
        for name, key, make in (
            ("probes", "contact.probe", _probe),
            ("guides", "contact.guide", _guide),
        ):
            try:
                object.__setattr__(self, name, _array(getattr(self, name), key, make))
            except InputError as exc:
                errors.extend(errors_of(exc))
        cap = self.capture
        if isinstance(cap, Mapping):
            try:
                _only(cap, "contact.capture", ("point", "radius", "max_speed"))
                cap = CaptureSpec(cap.get("point"), cap.get("radius"), cap.get("max_speed"))
                object.__setattr__(self, "capture", cap)
            except InputError as exc:
                errors.extend(errors_of(exc))
        elif cap is not None and not isinstance(cap, CaptureSpec):
            errors.append(
                InputError(
                    "contact.capture", f"expected a CaptureSpec or a table, got {v.short(cap)}"
                )
            )
        raise_all(errors)
        if self.model != "compliant":
            for name in ("main_point", "rendezvous_point"):
                if getattr(self, name) is None:
                    raise InputError(f"contact.{name}", "missing (required)")
        elif self.main_point is None and self.rendezvous_point is None:
            # The socket is the capture: the chain after it (the torque-free
            # contact there, the maneuver, the latch) reads these two.
            if isinstance(self.capture, CaptureSpec):
                object.__setattr__(self, "main_point", np.array(self.capture.point, float))
            if self.probes:
                object.__setattr__(self, "rendezvous_point", np.array(self.probes[0].center))
            object.__setattr__(self, "_socket_implied", True)

    @property
    def socket_implied(self) -> bool:
        """True when main_point and rendezvous_point are the capture's (compliant)."""
        return bool(self.__dict__.get("_socket_implied", False))


def model_problems(ct: ContactSpec) -> list[InputError]:
    """The [contact] keys a model takes: the impact's own keys with it (and
    not q̇_c, ν0, which it leaves), the compliant model's with it, none of
    them with the other models."""
    if ct.model == "compliant":
        return _compliant_problems(ct)
    errors = []
    for key in schema.COMPLIANT_KEYS:
        if _given(ct, key):
            errors.append(
                InputError(key, f"only with model 'compliant' (the model is {ct.model!r})")
            )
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


def _given(ct: ContactSpec, key: str) -> bool:
    name = key.split(".")[1]
    attr = {"probe": "probes", "guide": "guides"}.get(name, name)
    val = getattr(ct, attr)
    return bool(val) if attr in ("probes", "guides") else val is not None


def _compliant_problems(ct: ContactSpec) -> list[InputError]:
    errors = []
    for key in ("contact.relative_velocity", "contact.relative_angular_velocity", "contact.normal"):
        if _get(ct, key) is not None:
            errors.append(InputError(key, "not used with model 'compliant' (remove it)"))
    if not ct.socket_implied:
        for key in ("contact.main_point", "contact.rendezvous_point"):
            if _get(ct, key) is None:
                continue
            errors.append(
                InputError(
                    key,
                    "not used with model 'compliant': the capture defines the socket "
                    "(contact.capture.point and the capturing probe's centre)",
                )
            )
    for key in schema.COMPLIANT_REQUIRED:
        if not _given(ct, key):
            errors.append(InputError(key, "required with model 'compliant'"))
    if (ct.damping is None) == (ct.restitution is None):
        both = ct.damping is not None
        errors.append(
            InputError(
                "contact.restitution" if both else "contact.damping",
                "give exactly one of damping (c, N s/m) or restitution (e), "
                + ("not both" if both else "got neither"),
            )
        )
    if ct.restitution is not None and not ct.restitution > 0:
        errors.append(
            InputError(
                "contact.restitution",
                f"must lie in (0, 1] with model 'compliant', got {ct.restitution:g} (a "
                "Kelvin-Voigt contact never stops dead: e -> 0 only as zeta -> inf)",
            )
        )
    if ct.friction is not None and ct.friction == np.inf:
        errors.append(
            InputError(
                "contact.friction",
                "must be finite with model 'compliant' (the regularised Coulomb law)",
            )
        )
    return errors


def _get(ct: ContactSpec, key: str):
    return getattr(ct, key.split(".")[1])


@dataclass(frozen=True, eq=False)
class MechanismSpec:
    """[maneuver.mechanism]: the docking mechanism as an impedance in port axes.

    ``stiffness`` = diag K_t [N/m] (3 entries) then diag K_r [N m/rad] (3),
    ``damping`` = diag C_t [N s/m] then diag C_r [N m s/rad], all >= 0.  The
    mechanism tracks the prescribed profile s_ref(t), C_ref(t) of
    ``translation`` and ``rotation`` with the wrench on m at its port point

        F = C_p K_t C_pᵀ (s_ref - s) + C_p C_t C_pᵀ (ṡ_ref - ṡ)
        N = C_p K_r C_pᵀ θ + C_p C_r C_pᵀ (ν_ref - ν),   θ = rotvec(C_ref Cᵀ)

    (main axes; C_p = ``port.attitude``) and the opposite wrench on M at the
    same point.  The prescribed model (Eqs. 11-22) is its stiff limit.
    """

    stiffness: np.ndarray
    damping: np.ndarray

    def __post_init__(self) -> None:
        names = ("stiffness", "damping")
        errors = [
            InputError(f"maneuver.mechanism.{n}", "missing (required)")
            for n in names
            if getattr(self, n) is None
        ]
        errors += check_fields(self, "maneuver.mechanism", names)
        raise_all(errors)

    def to_dict(self) -> dict:
        return {
            "stiffness": np.asarray(self.stiffness, float).tolist(),
            "damping": np.asarray(self.damping, float).tolist(),
        }


def _mechanism(x) -> MechanismSpec | None:
    if x is None or isinstance(x, MechanismSpec):
        return x
    if isinstance(x, Mapping):
        _only(x, "maneuver.mechanism", ("stiffness", "damping"))
        return MechanismSpec(x.get("stiffness"), x.get("damping"))
    raise InputError(
        "maneuver.mechanism",
        f"expected a MechanismSpec or a table {{stiffness, damping}}, got {v.short(x)}",
    )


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
    :func:`docking.phases.maneuver.integrate`).  ``mechanism`` (a
    :class:`MechanismSpec` or its table) makes the mechanism an impedance that
    tracks the profiles; ``None``, the default, prescribes them (the paper).
    The impedance takes neither a force law nor the q(t), ν(t) form.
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
    mechanism: MechanismSpec | None = None

    def __post_init__(self) -> None:
        names = ("duration", "translation", "rotation", "gravity", "samples", "rtol", "method")
        errors = check_fields(self, "maneuver", names)
        try:
            object.__setattr__(self, "mechanism", _mechanism(self.mechanism))
        except InputError as exc:
            errors.extend(errors_of(exc))
        if self.mechanism is not None:
            errors += _impedance_problems(self)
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


def _impedance_problems(mv: ManeuverSpec) -> list[InputError]:
    """What the impedance mechanism does not take: a force law (its state is
    the prescribed model's) and a maneuver given as q(t), ν(t) (no reference
    port path s_ref, C_ref to track)."""
    errors = []
    if callable(mv.forces):
        errors.append(
            InputError(
                "maneuver.mechanism",
                "the impedance mechanism takes control forces as ControlForce "
                "([[maneuver.force]]), not a force law law(t, state)",
            )
        )
    if mv.relative_position is not None or mv.relative_angular_velocity is not None:
        errors.append(
            InputError(
                "maneuver.mechanism",
                "the impedance mechanism tracks translation and rotation profiles: "
                "give those, not relative_position and relative_angular_velocity",
            )
        )
    return errors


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
