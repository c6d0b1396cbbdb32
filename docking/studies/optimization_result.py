"""The result of :func:`docking.studies.optimize.optimize`: the optimised
scenario, its file form (TOML, headed by the design), its figures and its
comparison table against the baseline.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from docking.io import report
from docking.io.scenario import Scenario
from docking.io.toml_writer import dumps_toml
from docking.model.rotations import axis_angle
from docking.model.validate import InputError
from docking.phases import bezier as bz

#: Objective name -> (formula, unit).
OBJECTIVES: dict[str, tuple[str, str]] = {
    "force-l2": ("integral over [0, T] of |f_M|^2 dt (mechanism force on M)", "N^2 s"),
    "torque-l2": ("integral over [0, T] of |n_M|^2 dt (mechanism torque on M)", "N^2 m^2 s"),
    "peak-force": ("max over t of |f_M(t)| (epigraph over the samples)", "N"),
    "peak-torque": ("max over t of |n_M(t)| (epigraph over the samples)", "N m"),
    "peak-port-force": (
        "max over t of |port_force(t)| = |C_p^T f_M(t)| (epigraph over the samples; with "
        "maneuver.mechanism: over the six dampings)",
        "N",
    ),
    "attitude": ("|theta_T|, M's rotation at T", "rad"),
    "latch-impulse": ("|I_L|, latch impulse on M, Eq. (31)", "N s"),
    "latch-torque": ("|tau_L|, concentrated latch torque on M, Eq. (32)", "N m s"),
}

#: Limit name -> (quantity, unit).
LIMITS: dict[str, tuple[str, str]] = {
    "stroke": ("|s(t) - s(0)|, port travel from the contact point", "m"),
    "speed": ("|sdot(t)|, port speed relative to M", "m/s"),
    "rate": ("|nu(t)|, angular rate of m relative to M", "rad/s"),
    "acceleration": ("|sddot(t)|, port acceleration relative to M", "m/s^2"),
    "angular-acceleration": ("|nudot(t)|, relative angular acceleration", "rad/s^2"),
    "force": ("|f_M(t)|, mechanism force on M", "N"),
    "torque": ("|n_M(t)|, mechanism torque on M", "N m"),
}


class OptimizationError(InputError):
    """The solver did not find an optimum; ``status`` holds its return."""

    def __init__(self, field_: str, reason: str, status: Mapping[str, Any] | None = None):
        super().__init__(field_, reason)
        self.status = dict(status or {})


@dataclass(frozen=True)
class OptimizationResult:
    """The optimised maneuver.

    ``objective`` and ``baseline`` are the objective (unit :attr:`unit`) of the
    optimised profile and of the scenario's own profile; ``scenario`` is the
    scenario with the optimised Bézier profiles (``simulate`` runs it);
    ``status`` is the solver's return (``return_status``, ``success``,
    ``iterations``, ``time`` [s], ``solver``); ``limits`` maps each given limit
    to ``{limit, peak, t, holds}`` checked on a fine grid after the solve.
    """

    name: str
    unit: str
    objective: float
    baseline: float
    scenario: Scenario
    baseline_scenario: Scenario
    status: dict
    limits: dict
    degree: int
    keep_ends: bool
    source: dict | None = dataclasses.field(default=None, repr=False, compare=False)

    @property
    def reduction(self) -> float:
        """1 - objective / baseline (0 when the baseline is 0)."""
        return 1.0 - self.objective / self.baseline if self.baseline > 0 else 0.0

    def to_dict(self) -> dict:
        """JSON-ready."""
        mv = self.scenario.maneuver
        profile = {}
        for key in ("translation", "rotation"):
            val = getattr(mv, key)
            profile[key] = val.to_dict() if isinstance(val, bz.Bezier) else val
        return {
            "objective": {
                "name": self.name,
                "formula": OBJECTIVES[self.name][0],
                "unit": self.unit,
                "value": self.objective,
                "baseline": self.baseline,
                "reduction": self.reduction,
            },
            "degree": self.degree,
            "keep_ends": self.keep_ends,
            "status": dict(self.status),
            "limits": {k: dict(v) for k, v in self.limits.items()},
            "profile": profile,
        }

    def to_toml(self) -> str:
        """:attr:`scenario` as a TOML scenario file (the input file's tables and
        keys, with the optimised profiles), headed by a comment on the design."""
        d = scenario_dict(self.scenario, self.source)
        if not self.keep_ends:
            for k in ("relative_velocity", "relative_angular_velocity"):
                d["contact"].pop(k, None)  # implied by the new start rates
        head = [
            f"# Written by docking optimize: objective {self.name} "
            f"({OBJECTIVES[self.name][0]}) [{self.unit}]",
            f"# baseline {self.baseline:.6g}, optimised {self.objective:.6g} "
            f"({-100 * self.reduction:+.1f} %); Bezier degree {self.degree}, "
            f"keep_ends = {str(self.keep_ends).lower()}",
        ]
        for k, c in self.limits.items():
            head.append(
                f"# limit {k} {c['limit']:g} {LIMITS[k][1]}: peak {c['peak']:.6g} "
                f"at t = {c['t']:.4g} s"
            )
        return "\n".join(head) + "\n\n" + dumps_toml(d)

    def write(self, path: str | Path) -> Path:
        """Write :meth:`to_toml` to ``path``."""
        path = Path(path)
        path.write_text(self.to_toml())
        return path


# --------------------------------------------------------------------------
# scenario files
# --------------------------------------------------------------------------


def scenario_dict(sc: Scenario, source: Mapping | None = None) -> dict:
    """The scenario-file dict of ``sc``: ``source`` (the file it was read
    from) with its maneuver profiles replaced, else built from the fields."""
    mv = sc.maneuver

    def profile(val):
        return val.to_dict() if isinstance(val, bz.Bezier) else val

    if source is not None:
        d = json.loads(json.dumps(source))  # a deep copy of plain data
        d["maneuver"]["translation"] = profile(mv.translation)
        d["maneuver"]["rotation"] = profile(mv.rotation)
        return d

    d = sc.to_dict()
    if d is None:
        raise InputError("scenario", "holds Python functions: it cannot be written to a file")
    return d


# --------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------


def write_plots(result: OptimizationResult, outdir: str | Path, fmt: str = "png") -> list[Path]:
    """Two figures into ``outdir``: the baseline and optimised profiles (port
    displacement s(t) - s(0) per axis, rotation angle of C(t) C(0)^T) and their
    mechanism loads |f_M|, |n_M| with the force and torque limits of the solve,
    each pair on shared axes."""
    from docking.phases.simulate import simulate

    if fmt not in ("png", "svg"):
        raise InputError("--format", f"must be png or svg, got {fmt!r}")
    from docking.io import figstyle

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    runs = (
        ("baseline", simulate(result.baseline_scenario).maneuver, "--"),
        ("optimised", simulate(result.scenario).maneuver, "-"),
    )
    name = result.baseline_scenario.name or "scenario"
    colors = ("tab:blue", "tab:orange", "tab:green")
    written = []

    fig, axes = figstyle.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for label, m, style in runs:
        ds = m.port_position - m.port_position[0]
        for k in range(3):
            axes[0].plot(m.t, ds[:, k], style, color=colors[k], label=f"{label}, axis {k + 1}")
        C0 = m.C[0]
        angle = np.degrees([axis_angle(C @ C0.T)[1] for C in m.C])
        axes[1].plot(m.t, angle, style, color="k", label=label)
    axes[0].set_ylabel("port travel s(t) - s(0) [m]")
    axes[1].set_ylabel("angle of C(t) C(0)$^T$ [deg]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="x-small", ncol=2)
    axes[0].set_title(f"{name}: baseline and optimised ({result.name}) profiles")
    path = out / f"{name}-optimized-profiles.{fmt}"
    figstyle.save(fig, path, dpi=120)
    written.append(path)

    fig, axes = figstyle.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for label, m, style in runs:
        axes[0].plot(m.t, np.linalg.norm(m.mechanism_force, axis=1), style, label=label)
        axes[1].plot(m.t, np.linalg.norm(m.mechanism_torque, axis=1), style, label=label)
    # the limits the design was solved under (--limit force=..., torque=...)
    for ax, key, unit in ((axes[0], "force", "N"), (axes[1], "torque", "N m")):
        if key in result.limits:
            value = float(result.limits[key]["limit"])
            figstyle.limit_line(ax, value, f"limit {key} = {value:.4g} {unit}")
    axes[0].set_ylabel("$|f_M|$, mechanism force on M [N]")
    axes[1].set_ylabel("$|n_M|$, mechanism torque on M [N m]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        # outside the axes: an optimum rides its limit, where "best" would put the legend
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    axes[0].set_title(
        f"{name}: {result.name} {result.baseline:.4g} -> {result.objective:.4g} {result.unit}"
    )
    path = out / f"{name}-optimized-loads.{fmt}"
    figstyle.save(fig, path, dpi=120)
    written.append(path)
    return written


def comparison(result: OptimizationResult) -> str:
    """A text table: the objective and the main loads, baseline against optimised."""
    from docking.phases.simulate import simulate

    rows = [(result.name, result.unit, result.baseline, result.objective)]
    sims = [simulate(result.baseline_scenario), simulate(result.scenario)]

    def peaks(r):
        # round-off shown as 0, by the run summary's rule (report.clean, report.scales)
        m, la, s = r.maneuver, r.latch, report.scales(r)
        vals = [
            (m.mechanism_force, "force"),
            (m.mechanism_torque, "moment"),
            (m.rotation_vector[-1:], None),
        ]
        if la is not None:
            vals += [(la.impulse[None], "impulse"), (la.torque[None], "angular_impulse")]
        out = []
        for x, kind in vals:
            mag = np.linalg.norm(np.asarray(x, dtype=float), axis=-1)
            out.append(float(np.max(report.clean(mag, s[kind]) if kind else mag)))
        return out

    labels = [
        ("peak mechanism force |f_M|", "N"),
        ("peak mechanism torque |n_M|", "N m"),
        ("M rotation at T, |theta_T|", "rad"),
        ("latch impulse |I_L|", "N s"),
        ("latch torque |tau_L|", "N m s"),
    ]
    for (lab, unit), b, o in zip(labels, peaks(sims[0]), peaks(sims[1]), strict=False):
        rows.append((lab, unit, b, o))
    out = [f"{'':32s} {'unit':10s} {'baseline':>13s} {'optimised':>13s} {'change':>9s}"]
    for lab, unit, b, o in rows:
        change = f"{100 * (o / b - 1):+8.1f}%" if abs(b) > 1e-12 else f"{'':9s}"
        out.append(f"{lab:32s} {unit:10s} {b:13.6g} {o:13.6g} {change}")
    st = result.status
    out.append(
        f"solver: IPOPT {st['return_status']}, {st['iterations']} iterations, "
        f"{st['time']:.2f} s; "
        + (f"Bezier degree {result.degree}" if result.degree else "the six dampings")
    )
    for k, c in result.limits.items():
        verdict = "holds" if c["holds"] else "EXCEEDED"
        out.append(
            f"limit {k} {c['limit']:g} {LIMITS[k][1]}: peak {c['peak']:.6g} at t = "
            f"{c['t']:.4g} s ({verdict}, checked on a fine grid)"
        )
    return "\n".join(out)


__all__ = [
    "LIMITS",
    "OBJECTIVES",
    "OptimizationError",
    "OptimizationResult",
    "comparison",
    "scenario_dict",
    "write_plots",
]
