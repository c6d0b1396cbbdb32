"""Results of the compliant contact (issue 22): episodes, capture or escape.

All SI; vectors in M's main axes (M-fixed) unless a field says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


@dataclass(frozen=True)
class CaptureEpisode:
    """One contact episode of a probe-guide pair: from the gap's downward
    crossing of 0 to its return (``end`` nan if still in contact at t_end)."""

    probe: int
    guide: int
    start: float  #: [s]
    end: float  #: [s], nan while still in contact at the end of the run
    peak_normal_force: float  #: [N], the largest k delta + c delta_dot while it pushed
    impulse_on_main: np.ndarray  #: (3,) [N s], inertial axes: the integral of the force on M

    def to_dict(self) -> dict:
        return {
            "probe": int(self.probe),
            "guide": int(self.guide),
            "start": float(self.start),
            "end": float(self.end),
            "peak_normal_force": float(self.peak_normal_force),
            "impulse_on_main": _plain(np.asarray(self.impulse_on_main, dtype=float)),
        }


@dataclass(frozen=True, eq=False)
class CaptureResult:
    """Free flight and compliant contact until capture or escape.

    ``time`` (n,), ``probe_centers`` (n, P, 3) from M's mass centre in main
    axes, ``contact_force`` (n, 3) and ``contact_moment`` (n, 3) on M (about
    its mass centre, main axes), ``main_angular_velocity`` (n, 3) in main
    axes.  ``final``: main_position, main_velocity (inertial),
    main_attitude (main -> inertial), main_angular_velocity (main axes),
    rendezvous_position, rendezvous_velocity (inertial), rendezvous_attitude
    (rendezvous -> inertial), rendezvous_angular_velocity (rendezvous axes).
    """

    captured: bool
    t_capture: float  #: [s], nan if escaped
    t_end: float  #: [s]
    episodes: tuple[CaptureEpisode, ...]
    peak_contact_force: float  #: [N], max over time of |total contact force on M|
    time: np.ndarray
    probe_centers: np.ndarray
    contact_force: np.ndarray
    contact_moment: np.ndarray
    main_angular_velocity: np.ndarray
    final: dict = field(default_factory=dict)
    capture_probe: int = -1  #: the capturing probe's index (-1 if escaped)

    @property
    def bumps(self) -> int:
        """The number of contact episodes."""
        return len(self.episodes)

    def to_dict(self) -> dict:
        """JSON-ready (arrays as lists; nan stays nan: the io layer maps it)."""
        return {
            "captured": bool(self.captured),
            "t_capture": float(self.t_capture),
            "t_end": float(self.t_end),
            "capture_probe": int(self.capture_probe),
            "bumps": self.bumps,
            "peak_contact_force": float(self.peak_contact_force),
            "episodes": [e.to_dict() for e in self.episodes],
            "time": _plain(self.time),
            "probe_centers": _plain(self.probe_centers),
            "contact_force": _plain(self.contact_force),
            "contact_moment": _plain(self.contact_moment),
            "main_angular_velocity": _plain(self.main_angular_velocity),
            "final": _plain(self.final),
        }
