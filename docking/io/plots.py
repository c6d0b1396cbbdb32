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
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")


def _loads(ax, t, y, label: str, unit: str, marks) -> None:
    """Components, magnitude, and the impulsive loads as labelled markers.

    The legend sits outside the axes (right), so it never covers the curves or
    the impulse annotations."""
    for k in range(3):
        ax.plot(t, y[:, k], color=_COLORS[k], lw=1.1, label=f"${{{label}}}_{k + 1}$")
    ax.plot(t, np.linalg.norm(y, axis=1), color="k", lw=1.8, label=f"$|{label}|$")
    ax.set_ylabel(f"${label}$ [{unit}]")
    ax.grid(True, alpha=0.3)
    T = float(t[-1])
    ax.set_xlim(-0.05 * T, 1.05 * T)  # margins for the impulse labels, outside the curves
    for when, what, imp, iunit in marks:
        mag = float(np.linalg.norm(imp))
        ax.axvline(when, color="tab:purple", lw=1.0, ls="--")
        sym = "I" if iunit == "N s" else "τ"
        ax.annotate(
            f"{what}: |{sym}| = {mag:.4g} {iunit}",
            xy=(when, 0.5),
            xycoords=("data", "axes fraction"),
            xytext=(-3 if when == 0 else 3, 0),
            textcoords="offset points",
            rotation=90,
            ha="right" if when == 0 else "left",
            va="center",
            fontsize="x-small",
            color="tab:purple",
        )
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")


def capture_of(result):
    """The compliant contact's CaptureResult of ``result`` (None for the other models)."""
    return getattr(result, "capture", None)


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
    # a compliant contact's maneuver starts at the capture (the socket's contact)
    since = "time since capture t [s]" if capture_of(result) else "time since contact t [s]"

    def save(fig, stem: str) -> None:
        fig.tight_layout()
        path = out / f"{name}-{stem}.{fmt}"
        fig.savefig(path, dpi=120, bbox_inches="tight")
        plt.close(fig)
        written.append(path)

    # 1. Angular velocity with the two impulsive jumps.
    fig, ax = plt.subplots(figsize=(8, 4.5))
    lam0 = np.asarray(result.scenario.main.angular_velocity, dtype=float)
    capture = capture_of(result)
    if capture is not None:  # compliant: M's rate just before the socket's impulse
        lam0 = np.asarray(capture.main_angular_velocity, dtype=float)[-1]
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
    # The jump labels sit just above the axes, where no curve can run into them.
    for x, text, ha in (
        (0, "contact: $\\Lambda_0 \\to \\Omega_0$", "left"),
        (T, "latch: $\\Omega_T \\to \\Omega_T^c$", "right"),
    ):
        ax.annotate(
            text,
            xy=(x, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(0, 3),
            textcoords="offset points",
            ha=ha,
            va="bottom",
            fontsize="small",
        )
    ax.set_xlabel(since)
    ax.set_ylabel("angular velocity of M, main axes [rad/s]")
    ax.set_title(
        f"{name}: angular velocity of M (dotted: before contact; dashed: after latch)",
        fontsize="medium",
        pad=18,
    )
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    save(fig, "angular-velocity")

    # 2. Attitude: rotation angle and rotation-vector components.
    theta = np.asarray(m.rotation_vector)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(t, np.degrees(np.linalg.norm(theta, axis=1)), color="k")
    a1.set_ylabel("rotation angle |θ| [deg]")
    a1.grid(True, alpha=0.3)
    _components(a2, t, np.degrees(theta), "θ", "deg")
    a2.set_xlabel(since)
    a1.set_title(f"{name}: attitude of M relative to its attitude at contact")
    save(fig, "attitude")

    # 3. Mechanism loads on M (main axes) and at the port (port axes), each with
    # its magnitude and the impulsive loads marked at t = 0 and T.
    from docking.io import report

    ports = report.port_loads(result)
    c, la = result.contact, result.latch
    s = report.scales(result)
    marks_f = [(0.0, "contact", report.clean(c.impulse, s["impulse"]), "N s")]
    if la is not None:
        marks_f.append((T, "latch", report.clean(la.impulse, s["impulse"]), "N s"))
    marks_n = [(0.0, "contact", report.clean(c.torque, s["angular_impulse"]), "N m s")]
    if la is not None:
        marks_n.append((T, "latch", report.clean(la.torque, s["angular_impulse"]), "N m s"))
    for stem, what, f, n, (lf, ln) in (
        (
            "mechanism-loads",
            "docking-mechanism force and torque on M (main axes, about M's mass centre)",
            m.mechanism_force,
            m.mechanism_torque,
            ("f", "n"),
        ),
        (
            "port-loads",
            "mechanism loads on M at the port (port axes, about the interface point)",
            ports["maneuver"]["port_force"],
            ports["maneuver"]["port_moment"],
            ("f_{p}", "n_{p}"),
        ),
    ):
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8.5, 6.5), sharex=True)
        _loads(a1, t, np.asarray(f), lf, "N", marks_f if stem == "mechanism-loads" else ())
        _loads(a2, t, np.asarray(n), ln, "N m", marks_n if stem == "mechanism-loads" else ())
        a2.set_xlabel(since)
        a1.set_title(f"{name}: {what}", fontsize="medium")
        save(fig, stem)

    # 4. Control forces (only when there are any).
    cf = np.asarray(m.control_force)
    if cf.size == 0 or not np.any(cf):
        return written
    fig, ax = plt.subplots(figsize=(8.5, 4.5))
    for j in range(cf.shape[1]):
        for k in range(3):
            ax.plot(
                t,
                cf[:, j, k],
                color=_COLORS[k],
                ls=("-", "--", ":", "-.")[j % 4],
                label=f"$F_{{{j + 1},{k + 1}}}$",
            )
        ax.plot(
            t,
            np.linalg.norm(cf[:, j], axis=1),
            color="k",
            ls=("-", "--", ":", "-.")[j % 4],
            lw=1.6,
            label=f"$|F_{j + 1}|$",
        )
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    ax.set_xlabel(since)
    ax.set_ylabel("control force on M, main axes [N]")
    ax.set_title(f"{name}: control forces (Eq. 44)", fontsize="medium")
    ax.grid(True, alpha=0.3)
    save(fig, "control-forces")
    return written
