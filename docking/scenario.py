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
    translation = "none"   # "constant-velocity" | "minimum-jerk" | "none", or a Bezier
                           # port path: { kind = "bezier", points = [[x, y, z], ...] } (m,
                           # main axes; first = contact.main_point, last = s(T))
    rotation = "none"      # "constant-rate" | "minimum-jerk" | "none", or a Bezier angle
                           # about a fixed axis: { kind = "bezier", points = [0, ..., phi_n],
                           # axis = [..] } (rad; axis default: that of C(T) C(0)^T)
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
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from docking import _validate as v
from docking.forces import ControlForce, ForceLaw
from docking.maneuver import METHODS
from docking.profiles import (
    BEZIER,
    CONSISTENCY_TOL,
    ROTATIONS,
    TRANSLATIONS,
    Bezier,
    Motion,
    TimeFunction,
    axis_angle_matrix,
    motion,
    relative_motion,
)
from docking.vehicle import Vehicle, inertia_tensor

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

InputError = v.InputError

MODELS = ("prescribed", "torque-free")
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
                "contact.model", f"must be one of {', '.join(MODELS)}, got {self.model!r}"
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
    ``law(t, state)`` (:data:`docking.forces.ForceLaw`).  ``method`` selects the
    integrator (``"erk"``, the default, or ``"cvodes"``; see
    :func:`docking.maneuver.integrate`).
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
                        f"maneuver.{name}", f"must be one of {', '.join(options)}, got {val!r}"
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
                    f"expected a profile name, a Bezier or a function of time, got {val!r}",
                )
        set_(
            self, "gravity", _one(v.vector(self.gravity, "maneuver.gravity"), 1, "maneuver.gravity")
        )
        n = self.samples
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 2 <= n <= MAX_SAMPLES:
            raise InputError(
                "maneuver.samples", f"must be an integer in [2, {MAX_SAMPLES}], got {n!r}"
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
                    raise InputError(f"maneuver.force[{k}]", f"expected a ControlForce, got {f!r}")
            set_(self, "forces", forces)
        if self.method not in METHODS:
            raise InputError(
                "maneuver.method", f"must be one of {', '.join(METHODS)}, got {self.method!r}"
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

    def __post_init__(self) -> None:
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
        if errors:
            raise ScenarioError(errors)
        return scenario

    @staticmethod
    def validate(d: Mapping[str, Any]) -> list[InputError]:
        """Every problem of a scenario dict, without raising (empty if valid)."""
        scenario, errors = _parse(d, "")
        if errors:
            return errors
        errors = scenario.problems()
        if not errors and "dispersions" in d:
            from docking.dispersions import parse

            try:
                parse(d["dispersions"], scenario)
            except InputError as exc:
                errors = list(getattr(exc, "errors", [exc]))
        return errors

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
        )

    def problems(self) -> list[InputError]:
        """Cross-field problems (all that can be found), as a list."""
        errors: list[InputError] = []
        ct, mv, la = self.contact, self.maneuver, self.latch
        if ct.model not in MODELS:
            errors.append(InputError("contact.model", f"must be one of {', '.join(MODELS)}"))
            return errors
        if la is not None and mv is None:
            errors.append(InputError("latch", "latching needs a [maneuver] (the docking time T)"))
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
        torque-free consistency check and :func:`docking.simulate` use it.
        """
        cached = self.__dict__.get("_contact")
        if cached is None:
            from docking.contact import contact  # local: contact imports nothing of ours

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
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _number(x, key: str, e: _Errors, *, positive: bool = False) -> Any:
    if not _is_number(x):
        return e.add(key, f"expected a number, got {x!r}")
    if not math.isfinite(x):
        return e.add(key, f"must be finite, got {x!r}")
    if positive and not x > 0:
        return e.add(key, f"must be positive, got {x!r}")
    return float(x)


def _vector(x, key: str, e: _Errors) -> Any:
    if not (isinstance(x, (list, tuple)) and len(x) == 3 and all(_is_number(c) for c in x)):
        return e.add(key, f"expected a list of 3 numbers, got {x!r}")
    a = np.array(x, dtype=float)
    if not np.all(np.isfinite(a)):
        return e.add(key, "contains NaN or inf")
    return a


def _matrix(x, key: str, e: _Errors) -> Any:
    ok = (
        isinstance(x, (list, tuple))
        and len(x) == 3
        and all(
            isinstance(r, (list, tuple)) and len(r) == 3 and all(_is_number(c) for c in r)
            for r in x
        )
    )
    if not ok:
        return e.add(key, f"expected a 3x3 list of lists of numbers, got {x!r}")
    a = np.array(x, dtype=float)
    if not np.all(np.isfinite(a)):
        return e.add(key, "contains NaN or inf")
    return a


def _table(x, key: str, e: _Errors) -> Any:
    if not isinstance(x, Mapping):
        return e.add(key, f"expected a table, got {x!r}")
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
            return e.add(f"{key}.convention", f"must be 'integral' or 'tensor', got {conv!r}")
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


def _attitude(x, key: str, e: _Errors) -> Any:
    if isinstance(x, Mapping):
        _keys(x, key, ("axis", "angle"), ("axis", "angle"), e)
        if "axis" not in x or "angle" not in x:
            return _BAD
        axis = _vector(x["axis"], f"{key}.axis", e)
        angle = _number(x["angle"], f"{key}.angle", e)
        if axis is _BAD or angle is _BAD:
            return _BAD
        if not np.linalg.norm(axis) > 0:
            return e.add(f"{key}.axis", "must be a non-zero vector")
        return axis_angle_matrix(axis, angle)
    a = _matrix(x, key, e)
    if a is _BAD:
        return _BAD
    return e.run(lambda: v.rotation(a, key))


def _choice(x, key: str, options: Sequence[str], e: _Errors) -> Any:
    if not isinstance(x, str) or x not in options:
        return e.add(key, f"must be one of {', '.join(repr(o) for o in options)}, got {x!r}")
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
        ("main", "rendezvous", "contact", "maneuver", "latch", "dispersions"),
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

    if e.items or any(x is _BAD for x in (main, rdv, contact, maneuver, latch)):
        return None, e.items
    return Scenario(main, rdv, contact, maneuver, latch, name), []


def _maneuver(mv: Mapping, e: _Errors) -> Any:
    _keys(
        mv,
        "maneuver",
        ("duration", "translation", "rotation", "gravity", "samples", "rtol", "force"),
        ("duration",),
        e,
    )
    T = _number(mv["duration"], "maneuver.duration", e, positive=True) if "duration" in mv else _BAD
    tr = _profile(mv.get("translation", "none"), "maneuver.translation", TRANSLATIONS, e)
    ro = _profile(mv.get("rotation", "none"), "maneuver.rotation", ROTATIONS, e)
    g = _vector(mv.get("gravity", [0, 0, 0]), "maneuver.gravity", e)
    n = mv.get("samples", 201)
    if isinstance(n, bool) or not isinstance(n, int) or not 2 <= n <= MAX_SAMPLES:
        n = e.add("maneuver.samples", f"must be an integer in [2, {MAX_SAMPLES}], got {n!r}")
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
    if any(x is _BAD for x in (T, tr, ro, g, n, rtol, *forces)):
        return _BAD
    return ManeuverSpec(T, tr, ro, g, n, rtol, tuple(forces))


# --------------------------------------------------------------------------
# files and built-ins
# --------------------------------------------------------------------------


def read_toml(path: str | Path) -> dict:
    """The raw dict of a TOML scenario file (syntax errors name the file)."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as exc:
        raise InputError(str(p), "no such scenario file") from exc
    except tomllib.TOMLDecodeError as exc:
        raise InputError(str(p), f"not valid TOML: {exc}") from exc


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
        raise InputError("scenario", f"no built-in scenario {name!r}; known: {', '.join(BUILTINS)}")


@functools.cache
def _builtin_text(name: str) -> str:
    return resources.files("docking").joinpath("scenarios", f"{name}.toml").read_text()


def builtin_dict(name: str) -> dict:
    """The raw dict of a built-in scenario (a fresh copy each call)."""
    _check_builtin(name)
    return tomllib.loads(_builtin_text(name))


def builtin_path(name: str) -> Path:
    """Path of a built-in scenario's TOML file."""
    _check_builtin(name)
    return Path(str(resources.files("docking").joinpath("scenarios", f"{name}.toml")))


def builtin(name: str) -> Scenario:
    """A built-in scenario by name (see :func:`builtin_names`)."""
    return Scenario.from_dict(builtin_dict(name), name=name)
