"""The compliant model's side of a scenario (issue 22): its cross-field checks
and the arguments it hands to :func:`docking.capture`.

With ``model = "compliant"`` the vehicles start apart, m's mass centre at
``rendezvous.position``, and fly freely; spheres fixed in m
(``[[contact.probe]]``) meet planes and cones fixed in M (``[[contact.guide]]``)
through a Kelvin-Voigt law of stiffness k and damping c (or the restitution e
that gives c), with regularised Coulomb friction, until a probe is captured
(``[contact.capture]``) or the horizon ``contact.duration`` passes.  No probe
may start inside a guide (gap g > 0, :meth:`~docking.io.specs.GuideSpec.gap`)
or captured.  The capture is the socket: ``main_point`` and
``rendezvous_point`` are not given (they read as the capture point and the
first probe's centre), and a maneuver after it starts from the capture's
state, so its profiles are ``from-contact`` (the chain is
:func:`docking.phases.simulate.simulate`'s).

``sc`` below is a :class:`docking.io.scenario.Scenario` (not imported: it
imports this module).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from docking.io import schema
from docking.model import validate as v
from docking.phases.profiles import FROM_CONTACT

InputError = v.InputError


def problems(sc: Any, errors: list[InputError]) -> list[InputError]:
    """The compliant model's cross-field checks of ``sc`` (for the other
    models: that none of its keys is given).  The start
    position, the probes clear of every guide and not yet captured, and a
    maneuver that starts from the capture (``from-contact``).  ``errors``:
    those found so far (the geometry is checked only without them)."""
    out: list[InputError] = []
    ct, mv = sc.contact, sc.maneuver
    if ct.model != "compliant":
        for k in sc.limits or {}:
            if schema.LOADS[k][2] == "capture":
                out.append(InputError(f"limits.{k}", "only a compliant contact loads it"))
        if sc.rendezvous_position is not None:
            out.append(
                InputError(
                    "rendezvous.position",
                    f"only with model 'compliant' (the model is {ct.model!r}: the vehicles "
                    "start in contact)",
                )
            )
        return out
    if sc.rendezvous_position is None:
        out.append(
            InputError(
                "rendezvous.position",
                "required with model 'compliant': m's mass centre from M's at t = 0 (main axes, m)",
            )
        )
    if mv is not None:
        for key, val in (
            ("maneuver.translation", mv.translation),
            ("maneuver.rotation", mv.rotation),
        ):
            if not (isinstance(val, str) and val == FROM_CONTACT):
                out.append(
                    InputError(
                        key,
                        f"after a compliant capture the maneuver starts from the capture's "
                        f"state: use '{FROM_CONTACT}', got {v.short(val)}",
                    )
                )
    if errors or out:
        return out
    C = np.asarray(sc.rendezvous.attitude, dtype=float)
    cap = ct.capture
    for j, probe in enumerate(ct.probes):
        c = sc.rendezvous_position + C @ probe.center
        for i, guide in enumerate(ct.guides):
            g = guide.gap(c, probe.radius)
            if g is not None and not g > 0:
                out.append(
                    InputError(
                        f"contact.probe[{j}].center",
                        f"probe {j} starts inside contact.guide[{i}] ({guide.shape}): gap "
                        f"g = {g:.6g} m <= 0 at t = 0 (its centre r(0) + C(0) rho is "
                        f"{np.round(c, 9).tolist()} m, main axes); start the vehicles apart "
                        "(rendezvous.position)",
                    )
                )
        if np.linalg.norm(c - cap.point) <= cap.radius:
            out.append(
                InputError(
                    f"contact.probe[{j}].center",
                    f"probe {j} starts captured: its centre is within contact.capture.radius "
                    f"= {cap.radius:g} m of contact.capture.point at t = 0",
                )
            )
    return out


def capture_arguments(sc: Any) -> dict[str, Any]:
    """The keyword arguments of :func:`docking.capture` for this compliant
    scenario (all but the two vehicles): ``docking.capture(sc.main,
    sc.rendezvous, **sc.capture_arguments())``."""
    ct = sc.contact
    if ct.model != "compliant":
        raise InputError("contact.model", f"capture needs model 'compliant', got {ct.model!r}")
    fv = ct.friction_velocity
    return {
        "position": np.array(sc.rendezvous_position, dtype=float),
        "probes": [p.to_dict() for p in ct.probes],
        "guides": [g.to_dict() for g in ct.guides],
        "capture": ct.capture.to_dict(),
        "stiffness": float(ct.stiffness),
        "damping": None if ct.damping is None else float(ct.damping),
        "restitution": None if ct.restitution is None else float(ct.restitution),
        "friction": 0.0 if ct.friction is None else float(ct.friction),
        "friction_velocity": schema.FRICTION_VELOCITY if fv is None else float(fv),
        "duration": float(ct.duration),
    }


def file_entries(ct: Any) -> dict[str, Any]:
    """The compliant keys of a ContactSpec ``ct`` as in the file (for
    ``Scenario.to_dict``): none for the other models."""
    out: dict[str, Any] = {}
    for k in ("stiffness", "damping", "friction_velocity", "duration"):
        if getattr(ct, k) is not None:
            out[k] = float(getattr(ct, k))
    if ct.probes:
        out["probe"] = [p.to_dict() for p in ct.probes]
    if ct.guides:
        out["guide"] = [g.to_dict() for g in ct.guides]
    if ct.capture is not None:
        out["capture"] = ct.capture.to_dict()
    return out
