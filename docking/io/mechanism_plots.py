"""The two mechanism models side by side (matplotlib, Agg backend; imported lazily).

:func:`comparison_runs` runs one maneuver with the prescribed mechanism (the
paper's, Eqs. 11-22) and with the impedance of ``[maneuver.mechanism]`` at
several multiples of its stiffness; :func:`comparison_figure` draws them in one
figure: the mechanism torque on M, M's rate, and the departure of M's rate from
the prescribed model's, which falls as the stiffness grows (the prescribed
model is the impedance's stiff limit).

The damping ratio is held as the stiffness is scaled: each damping entry
scales with the square root of the stiffness factor (c = 2 ζ sqrt(k m_eff)).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from docking.io import figstyle
from docking.model.validate import InputError

#: Multiples of the scenario's stiffness drawn by default: a tenth, as given, ten times.
FACTORS: tuple[float, float, float] = (0.1, 1.0, 10.0)

_COLORS = ("tab:orange", "tab:green", "tab:blue", "tab:purple", "tab:brown")


def with_stiffness(scenario, factor: float):
    """``scenario`` with its impedance ``factor`` times as stiff, the damping
    ratio held (every damping entry times sqrt(factor))."""
    mech = scenario.maneuver.mechanism
    scaled = type(mech)(
        np.asarray(mech.stiffness, float) * factor,
        np.asarray(mech.damping, float) * np.sqrt(factor),
    )
    maneuver = dataclasses.replace(scenario.maneuver, mechanism=scaled)
    return dataclasses.replace(scenario, maneuver=maneuver)


def prescribed(scenario):
    """``scenario`` with the prescribed mechanism (the paper's model)."""
    return dataclasses.replace(
        scenario, maneuver=dataclasses.replace(scenario.maneuver, mechanism=None)
    )


def check_factors(factors: Sequence[float], key: str = "factors") -> tuple[float, ...]:
    """The stiffness factors as floats: one or more, each finite and positive."""
    try:
        out = tuple(float(f) for f in factors)
    except (TypeError, ValueError) as exc:
        raise InputError(key, f"expected numbers, got {factors!r}") from exc
    if not out or not all(np.isfinite(f) and f > 0 for f in out):
        raise InputError(key, f"expected one or more positive finite numbers, got {factors!r}")
    return out


def comparison_runs(scenario, factors: Sequence[float] = FACTORS):
    """(prescribed run, [(factor, impedance run), ...]) of ``scenario`` (a
    Scenario with ``[maneuver.mechanism]``): the SimulationResults that
    :func:`comparison_figure` draws."""
    from docking.phases.simulate import simulate

    if scenario.maneuver is None or scenario.maneuver.mechanism is None:
        raise InputError(
            "maneuver.mechanism",
            "the comparison needs an impedance mechanism ([maneuver.mechanism]) to scale",
        )
    factors = check_factors(factors)
    base = simulate(prescribed(scenario))
    return base, [(f, simulate(with_stiffness(scenario, f))) for f in factors]


def comparison_figure(base, runs, name: str = ""):
    """One figure of the prescribed run ``base`` and the impedance ``runs``
    [(factor, run)]: |mechanism torque on M| [N m], M's rate component that
    changes most [rad/s], and |Ω − Ω_prescribed| [rad/s] (log scale)."""
    pm = base.maneuver
    t = np.asarray(pm.t, dtype=float)
    Omega0 = np.asarray(pm.Omega, dtype=float)
    j = int(np.argmax(np.ptp(Omega0, axis=0)))
    fig, (a1, a2, a3) = figstyle.subplots(3, 1, figsize=(8.5, 8), sharex=True)
    a1.plot(t, np.linalg.norm(pm.mechanism_torque, axis=1), color="k", lw=2.2, label="prescribed")
    a2.plot(t, Omega0[:, j], color="k", lw=2.2, label="prescribed")
    for k, (factor, run) in enumerate(runs):
        m = run.maneuver
        mech = run.scenario.maneuver.mechanism
        kt = float(np.max(mech.stiffness[:3]))
        kr = float(np.max(mech.stiffness[3:]))
        label = f"impedance x{factor:g}\n($K_t$ {kt:.3g} N/m,\n$K_r$ {kr:.3g} N m/rad)"
        color = _COLORS[k % len(_COLORS)]
        a1.plot(t, np.linalg.norm(m.mechanism_torque, axis=1), color=color, lw=1.2, label=label)
        a2.plot(t, np.asarray(m.Omega)[:, j], color=color, lw=1.2, label=label)
        dev = np.linalg.norm(np.asarray(m.Omega) - Omega0, axis=1)
        a3.semilogy(t[1:], np.maximum(dev[1:], 1e-300), color=color, lw=1.2, label=label)
    a1.set_ylabel("|mechanism torque on M|\n[N m]")
    a2.set_ylabel(f"M's rate $\\Omega_{j + 1}$\n[rad/s]")
    a3.set_ylabel("$|\\Omega - \\Omega_{prescribed}|$\n[rad/s]")
    a3.set_xlabel("time since contact t [s]")
    for ax in (a1, a2, a3):
        ax.grid(True, alpha=0.3)
    a1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    a1.set_title(
        f"{name + ': ' if name else ''}prescribed vs impedance mechanism "
        "(damping ratio held as the stiffness scales)",
        fontsize="medium",
    )
    return fig


def write_comparison(
    scenario, outdir: str | Path, fmt: str = "png", factors: Sequence[float] = FACTORS
) -> Path:
    """Run :func:`comparison_runs` and write ``outdir/<name>-mechanism-comparison.<fmt>``."""
    if fmt not in ("png", "svg"):
        raise ValueError(f"format must be png or svg, got {fmt!r}")
    base, runs = comparison_runs(scenario, factors)
    name = scenario.name or "scenario"
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}-mechanism-comparison.{fmt}"
    figstyle.save(comparison_figure(base, runs, name), path, dpi=120)
    return path


__all__ = [
    "FACTORS",
    "check_factors",
    "comparison_figure",
    "comparison_runs",
    "prescribed",
    "with_stiffness",
    "write_comparison",
]
