"""The compliant contact's outputs (issue 22): the ``capture`` section of the
JSON and of the ``docking run`` summary, and its ``contact_force`` peak.

The result is a ``CaptureResult`` (:func:`docking.capture`; SI, vectors in
main axes (M-fixed) unless said).  Its ``to_dict()`` keeps NaN where a time
does not exist (``t_capture`` of an escape, the ``end`` of an episode still
in contact at the end); JSON has no NaN, so :func:`to_json` writes those as
null, as the rest of the output does.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

#: The time histories of the ``capture`` section: key -> (unit, what).
HISTORIES: dict[str, tuple[str, str]] = {
    "time": ("s", "sample times from the start of the run (t = 0: the vehicles apart)"),
    "probe_centers": ("m", "probe centres (n, P, 3), main axes from M's mass centre"),
    "contact_force": ("N", "total contact force on M (n, 3)"),
    "contact_moment": ("N m", "total contact moment on M about its mass centre (n, 3)"),
    "main_angular_velocity": ("rad/s", "M's angular velocity Omega (n, 3), main axes"),
}


def _plain(x: Any) -> Any:
    """JSON-ready: arrays as lists, NaN as None (recursively)."""
    if isinstance(x, Mapping):
        return {str(k): _plain(val) for k, val in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(val) for val in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return None if math.isnan(float(x)) else float(x)
    return x


def to_json(capture) -> dict[str, Any]:
    """The ``capture`` section of :meth:`SimulationResult.to_dict`: the
    CaptureResult's ``to_dict()`` with NaN as null (``docs/json-output.md``)."""
    return _plain(capture.to_dict())


def force_peak(capture) -> dict[str, float]:
    """The ``contact_force`` peak: {"value": peak_contact_force [N], "t": the
    sample time of the largest |contact force| [s, from the start of the run]}."""
    f = np.asarray(capture.contact_force, dtype=float).reshape(-1, 3)
    t = np.asarray(capture.time, dtype=float)
    when = float(t[int(np.argmax(np.linalg.norm(f, axis=1)))]) if len(t) else 0.0
    return {"value": float(capture.peak_contact_force), "t": when}


def _fmt(x: float, spec: str = ".6g") -> str:
    return "-" if x is None or math.isnan(float(x)) else format(float(x), spec)


def summary_rows(scenario, capture) -> list[str]:
    """The summary's capture section: the contact law, the outcome, the bumps
    and one line per episode."""
    ct = scenario.contact
    law = f"k = {ct.stiffness:g} N/m, " + (
        f"c = {ct.damping:g} N s/m" if ct.damping is not None else f"e = {ct.restitution:g}"
    )
    law += f", mu = {0.0 if ct.friction is None else ct.friction:g}"
    if capture.captured:
        outcome = f"yes, at t = {_fmt(capture.t_capture)} s"
        if getattr(capture, "capture_probe", -1) >= 0:
            outcome += f" (probe {int(capture.capture_probe)})"
    else:
        outcome = f"no: escaped (not captured by t = {_fmt(capture.t_end)} s)"
    lines = [
        f"Compliant contact until capture ({law}), main axes (M-fixed)",
        f"  {'captured':<38s} {'-':<10s} {outcome}",
        f"  {'bumps (contact episodes)':<38s} {'-':<10s} {int(capture.bumps)}",
        f"  {'peak contact force on M':<38s} {'N':<10s} {float(capture.peak_contact_force): .6g}",
    ]
    if capture.episodes:
        lines.append(
            f"  {'episode':>9s} {'probe':>5s} {'guide':>5s} {'start [s]':>10s} {'end [s]':>10s} "
            f"{'peak F_n [N]':>13s} {'|impulse on M| [N s]':>21s}"
        )
        for k, ep in enumerate(capture.episodes):
            imp = float(np.linalg.norm(np.asarray(ep.impulse_on_main, dtype=float)))
            end = "(in contact)" if math.isnan(float(ep.end)) else _fmt(ep.end, ".4f")
            lines.append(
                f"  {k:>9d} {ep.probe:>5d} {ep.guide:>5d} {float(ep.start):>10.4f} {end:>10s} "
                f"{float(ep.peak_normal_force):>13.6g} {imp:>21.6g}"
            )
    return lines
