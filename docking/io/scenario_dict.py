"""The scenario dict (a parsed TOML file) -> the parts of a Scenario, every problem collected.

The keys, their defaults and their checks are the rows of
:mod:`docking.io.schema`; this module adds what only a file has: unknown and
missing keys, and the table forms of inertias (``{moments, products,
convention}``), attitudes (``{axis, angle | angle_deg}``, ``{mated,
misalignment}``) and Bézier profiles (``{kind = "bezier", points, axis}``).
Each value is checked by its row as the Spec classes check theirs, and every
problem is kept, so that one pass reports them all.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from docking.io import schema
from docking.io.specs import (
    ContactSpec,
    LatchSpec,
    ManeuverSpec,
    MechanismSpec,
    PortSpec,
    errors_of,
)
from docking.model import validate as v
from docking.model.rotations import axis_angle_matrix
from docking.model.vehicle import Vehicle, inertia_tensor
from docking.phases.bezier import BEZIER, Bezier
from docking.phases.forces import ControlForce

InputError = v.InputError

#: An ``angle`` above this [rad] draws a warning: degrees were probably meant.
ANGLE_WARN = 1.0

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
            self.items.extend(errors_of(exc))
            return _BAD


def _is_number(x) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(
        x, (bool, np.bool_)
    )


def _real(x, key: str, e: _Errors, kind: str) -> Any:
    shape, want = schema.KINDS[kind]
    return e.run(lambda: schema.real(x, key, shape, want))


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


def _values(
    sec: Mapping,
    name: str,
    e: _Errors,
    prefix: str | None = None,
    tables: Sequence[str] = (),
    optional: Sequence[str] = (),
) -> dict[str, Any]:
    """Every row of table ``name`` read from ``sec``: its value, its default,
    or _BAD (missing or wrong, the error recorded).  ``prefix``: the dotted
    key of this table (a force's is ``maneuver.force[k]``); ``tables``: the
    keys of its sub-tables, read by the caller; ``optional``: required rows
    that this table may leave out (the compliant model's socket)."""
    prefix = prefix or name
    rows = schema.section(name)
    allowed = [f.name for f in rows] + list(tables)
    required = [f.name for f in rows if f.required and f.name not in optional]
    _keys(sec, prefix, allowed, required, e)
    out = {}
    for f in rows:
        key = f"{prefix}.{f.name}"
        if f.name not in sec:
            out[f.name] = _BAD if f.name in required else f.default_value()
            continue
        x = sec[f.name]
        if isinstance(x, Mapping) and f.kind == "inertia":
            x = _inertia(x, key, e)
        elif isinstance(x, Mapping) and f.kind == "rotation":
            x = _attitude(x, key, e)
        elif isinstance(x, Mapping) and f.kind == "profile":
            x = _profile(x, key, e)
        out[f.name] = _BAD if x is _BAD else e.run(lambda f=f, x=x, key=key: f.check(x, key))
    return out


def _bad(*values) -> bool:
    return any(x is _BAD for x in values)


def _inertia(x: Mapping, key: str, e: _Errors) -> Any:
    """``{moments, products, convention}`` -> the tensor (docking.inertia_tensor)."""
    _keys(x, key, ("moments", "products", "convention"), ("moments",), e)
    if "moments" not in x:
        return _BAD
    moments = _real(x["moments"], f"{key}.moments", e, "vector")
    products = _real(x.get("products", [0, 0, 0]), f"{key}.products", e, "vector")
    conv = x.get("convention")
    if conv is None:
        if "products" in x:
            return e.add(f"{key}.convention", "required with products: 'integral' or 'tensor'")
        conv = "tensor"
    if conv not in ("integral", "tensor"):
        return e.add(f"{key}.convention", f"must be 'integral' or 'tensor', got {v.short(conv)}")
    if _bad(moments, products):
        return _BAD

    def build():
        try:
            return inertia_tensor(moments, products, convention=conv)
        except InputError as exc:
            raise InputError(key, exc.reason) from exc

    return e.run(build)


def _angle(x: Mapping, key: str, e: _Errors) -> Any:
    """``angle`` [rad] or ``angle_deg`` [deg] of an angle table (exactly one)."""
    if ("angle" in x) == ("angle_deg" in x):
        return e.add(f"{key}.angle", "give exactly one of angle (rad) or angle_deg (deg)")
    if "angle_deg" in x:
        deg = _real(x["angle_deg"], f"{key}.angle_deg", e, "number")
        return deg if deg is _BAD else math.radians(float(deg))
    angle = _real(x["angle"], f"{key}.angle", e, "number")
    if angle is _BAD:
        return _BAD
    angle = float(angle)
    if abs(angle) > ANGLE_WARN:
        e.warn(
            f"{key}.angle",
            f"{angle:g} rad ({math.degrees(angle):g} deg) is more than {ANGLE_WARN:g} rad: "
            "if degrees were meant, write angle_deg",
        )
    return angle


def _axis_angle(x: Mapping, key: str, e: _Errors) -> Any:
    _keys(x, key, ("axis", "angle", "angle_deg"), ("axis",), e)
    if "axis" not in x:
        return _BAD
    axis = _real(x["axis"], f"{key}.axis", e, "vector")
    angle = _angle(x, key, e)
    if _bad(axis, angle):
        return _BAD
    if not np.linalg.norm(axis) > 0:
        return e.add(f"{key}.axis", "must be a non-zero vector")
    return axis_angle_matrix(axis, angle)


def _attitude(x, key: str, e: _Errors) -> Any:
    """An attitude table: ``{axis, angle | angle_deg}``, or ``{mated, misalignment}``
    (a DCM is checked by its row).

    ``{mated = C_mated, misalignment = {axis, angle}}`` is the mated attitude
    turned by the misalignment, a rotation about ``axis`` in main axes:
    C = R(axis, angle) C_mated.
    """
    if not isinstance(x, Mapping):
        a = _real(x, key, e, "rotation")
        return a if a is _BAD else e.run(lambda: v.rotation(a, key))
    if "mated" not in x and "misalignment" not in x:
        return _axis_angle(x, key, e)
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
    if _bad(mated, R):
        return _BAD
    return R @ mated


def _profile(x: Mapping, key: str, e: _Errors) -> Any:
    """A Bézier table ``{kind = "bezier", points, axis}`` -> a Bezier."""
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
        axis = _real(x["axis"], f"{key}.axis", e, "vector")
        if axis is _BAD:
            return _BAD

    def build():
        try:
            return Bezier(np.array(pts, dtype=float), axis)
        except InputError as exc:
            raise InputError(f"{key}.{exc.field}", exc.reason) from exc

    return e.run(build)


def _vehicle(sec: Mapping, name: str, e: _Errors, position: dict | None = None) -> Any:
    val = _values(sec, name, e)
    att = val.get("attitude", np.eye(3))
    if "position" in val:  # the compliant model's r(0): a Scenario field, not the Vehicle's
        pos = val.pop("position")
        if position is not None and pos is not None:
            position["rendezvous_position"] = pos
    if _bad(*val.values()):
        return _BAD
    return e.run(
        lambda: Vehicle(
            val["mass"], val["inertia"], val["velocity"], val["angular_velocity"], att, name=name
        )
    )


def _spec(sec: Mapping, name: str, cls, e: _Errors) -> Any:
    val = _values(sec, name, e)
    return _BAD if _bad(*val.values()) else e.run(lambda: cls(**val))


def _rows(raw, name: str, e: _Errors) -> Any:
    """The tables of an array ``[[name]]`` (``contact.probe``), each read by
    its rows and keyed ``name[k]``: a list of dicts, or _BAD."""
    if not isinstance(raw, list):
        return e.add(name, f"expected an array of tables ([[{name}]]), got {v.short(raw)}")
    out: list = []
    for k, t in enumerate(raw):
        key = f"{name}[{k}]"
        t = _table(t, key, e)
        out.append(_BAD if t is _BAD else _values(t, name, e, key))
    if any(x is _BAD or _bad(*x.values()) for x in out):
        return _BAD
    return [{k: x for k, x in t.items() if x is not None} for t in out]


def _contact(ct: Mapping, e: _Errors) -> Any:
    """[contact], with the compliant model's sub-tables (probe, guide, capture)."""
    # The compliant model's socket is its capture: no main_point, rendezvous_point.
    socket = ("main_point", "rendezvous_point") if ct.get("model") == "compliant" else ()
    val = _values(ct, "contact", e, tables=("probe", "guide", "capture"), optional=socket)
    extra: dict[str, Any] = {}
    for name, attr in (("probe", "probes"), ("guide", "guides")):
        if name in ct:
            extra[attr] = _rows(ct[name], f"contact.{name}", e)
    if "capture" in ct:
        cap = _table(ct["capture"], "contact.capture", e)
        extra["capture"] = _BAD if cap is _BAD else _values(cap, "contact.capture", e)
        if extra["capture"] is not _BAD and _bad(*extra["capture"].values()):
            extra["capture"] = _BAD
    if _bad(*val.values(), *extra.values()):
        return _BAD
    return e.run(lambda: ContactSpec(**val, **extra))


def _mechanism(mv: Mapping, e: _Errors) -> Any:
    """[maneuver.mechanism] -> a MechanismSpec (None when not given), or _BAD."""
    if "mechanism" not in mv:
        return None
    sec = _table(mv["mechanism"], "maneuver.mechanism", e)
    if sec is _BAD:
        return _BAD
    val = _values(sec, "maneuver.mechanism", e)
    return _BAD if _bad(*val.values()) else e.run(lambda: MechanismSpec(**val))


def _maneuver(mv: Mapping, e: _Errors) -> Any:
    val = _values(mv, "maneuver", e, tables=("force", "mechanism"))
    mechanism = _mechanism(mv, e)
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
        fv = _values(f, "maneuver.force", e, key)
        if _bad(*fv.values()):
            forces.append(_BAD)
            continue
        forces.append(e.run(lambda fv=fv, key=key: ControlForce(**fv, name=key)))
    if _bad(*val.values(), *forces, mechanism):
        return _BAD
    return e.run(lambda: ManeuverSpec(**val, forces=tuple(forces), mechanism=mechanism))


def _limits(x, e: _Errors) -> Any:
    sec = _table(x, "limits", e)
    if sec is _BAD:
        return _BAD
    rows = _values(sec, "limits", e)
    val = {k: rows[k] for k in sec if k in rows}
    return _BAD if _bad(*val.values()) else val


def parse(d: Mapping[str, Any]) -> tuple[dict[str, Any] | None, list[InputError], list[InputError]]:
    """(the Scenario's keyword arguments or None, errors, warnings) of a scenario dict.

    ``[dispersions]`` is allowed and left alone: it belongs to sweeps
    (:mod:`docking.studies.dispersions`), and a scenario built from such a file
    is the nominal case."""
    e = _Errors()
    if not isinstance(d, Mapping):
        e.add("scenario", f"expected a table (dict), got {type(d).__name__}")
        return None, e.items, e.warnings
    tables = [k for k in schema.SECTIONS if "." not in k]
    _keys(d, "", tables, [k for k in tables if schema.SECTIONS[k][0]], e)

    def section(key):
        return _table(d[key], key, e) if key in d else _BAD

    main, rdv, ct = section("main"), section("rendezvous"), section("contact")
    position: dict[str, Any] = {}
    parts = {
        "main": _BAD if main is _BAD else _vehicle(main, "main", e),
        "rendezvous": _BAD if rdv is _BAD else _vehicle(rdv, "rendezvous", e, position),
        "contact": _BAD if ct is _BAD else _contact(ct, e),
    }
    parts.update(position)
    if "maneuver" in d:
        mv = section("maneuver")
        parts["maneuver"] = _BAD if mv is _BAD else _maneuver(mv, e)
    for key, cls in (("latch", LatchSpec), ("port", PortSpec)):
        if key in d:
            sec = section(key)
            parts[key] = _BAD if sec is _BAD else _spec(sec, key, cls, e)
    if "limits" in d:
        parts["limits"] = _limits(d["limits"], e)
    if e.items or _bad(*parts.values()):
        return None, e.items, e.warnings
    return parts, [], e.warnings
