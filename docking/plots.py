"""Figures of a simulated docking (matplotlib, Agg backend; imported lazily).

Each figure's title names the scenario; axes carry units.  Angular velocity
is drawn with its impulsive jumps: Λ0 -> Ω0 at contact (t = 0) and
Ω_T -> Ω_T^c at latching (t = T).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

_AXES = ("x1", "x2", "x3")
_COLORS = ("tab:blue", "tab:orange", "tab:green")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _components(ax, t, y, label: str, unit: str) -> None:
    for k in range(3):
        ax.plot(t, y[:, k], color=_COLORS[k], label=f"{label}$_{k + 1}$")
    ax.set_ylabel(f"{label} [{unit}]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")


def write_plots(result, outdir: str | Path, fmt: str = "png") -> list[Path]:
    """Write the figures of ``result`` (a SimulationResult) into ``outdir``."""
    if fmt not in ("png", "svg"):
        raise ValueError(f"format must be png or svg, got {fmt!r}")
    m = result.maneuver
    if m is None:
        raise ValueError("the scenario has no maneuver: nothing to plot")
    plt = _pyplot()
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    name = result.scenario.name or "scenario"
    t, T = m.t, float(m.t[-1])
    written: list[Path] = []

    def save(fig, stem: str) -> None:
        fig.tight_layout()
        path = out / f"{name}-{stem}.{fmt}"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)

    # 1. Angular velocity with the two impulsive jumps.
    fig, ax = plt.subplots(figsize=(8, 4.5))
    lam0 = np.asarray(result.scenario.main.angular_velocity, dtype=float)
    pad = 0.06 * T
    for k in range(3):
        c = _COLORS[k]
        ax.plot(t, m.Omega[:, k], color=c, label=f"$\\Omega_{k + 1}$")
        ax.plot([-pad, 0], [lam0[k]] * 2, color=c, ls=":")
        ax.plot([0, 0], [lam0[k], m.Omega[0, k]], color=c, ls=":", lw=0.8)
        if result.latch is not None:
            w = np.asarray(result.latch.OmegaC_T)[k]
            ax.plot([T, T + pad], [w] * 2, color=c, ls="--")
            ax.plot([T, T], [m.Omega[-1, k], w], color=c, ls="--", lw=0.8)
    ax.axvline(0, color="grey", lw=0.8)
    ax.axvline(T, color="grey", lw=0.8)
    ymax = ax.get_ylim()[1]
    ax.text(0, ymax, " contact: $\\Lambda_0 \\to \\Omega_0$", va="top", fontsize="small")
    ax.text(T, ymax, "latch: $\\Omega_T \\to \\Omega_T^c$ ", va="top", ha="right", fontsize="small")
    ax.set_xlabel("time since contact t [s]")
    ax.set_ylabel("angular velocity of M, main axes [rad/s]")
    ax.set_title(f"{name}: angular velocity of M (dotted: before contact; dashed: after latch)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    save(fig, "angular-velocity")

    # 2. Attitude: rotation angle and rotation-vector components.
    theta = np.asarray(m.rotation_vector)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(t, np.degrees(np.linalg.norm(theta, axis=1)), color="k")
    a1.set_ylabel("rotation angle |θ| [deg]")
    a1.grid(True, alpha=0.3)
    _components(a2, t, np.degrees(theta), "θ", "deg")
    a2.set_xlabel("time since contact t [s]")
    a1.set_title(f"{name}: attitude of M relative to its attitude at contact")
    save(fig, "attitude")

    # 3. Mechanism loads on M.
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    _components(a1, t, np.asarray(m.mechanism_force), "f", "N")
    _components(a2, t, np.asarray(m.mechanism_torque), "n", "N m")
    a2.set_xlabel("time since contact t [s]")
    a1.set_title(f"{name}: docking-mechanism force and torque on M (main axes)")
    save(fig, "mechanism-loads")

    # 4. Control forces.
    cf = np.asarray(m.control_force)
    fig, ax = plt.subplots(figsize=(8, 4))
    if cf.size == 0:
        ax.text(
            0.5,
            0.5,
            "no control forces in this scenario",
            ha="center",
            va="center",
            transform=ax.transAxes,
        )
    else:
        for j in range(cf.shape[1]):
            for k in range(3):
                ax.plot(
                    t,
                    cf[:, j, k],
                    color=_COLORS[k],
                    ls=("-", "--", ":", "-.")[j % 4],
                    label=f"F{j + 1},{k + 1}",
                )
        ax.legend(loc="best", fontsize="small", ncol=cf.shape[1])
    ax.set_xlabel("time since contact t [s]")
    ax.set_ylabel("control force on M, main axes [N]")
    ax.set_title(f"{name}: control forces")
    ax.grid(True, alpha=0.3)
    save(fig, "control-forces")
    return written
