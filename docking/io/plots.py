"""Figures of a simulated docking (matplotlib, Agg backend; imported lazily).

Each figure's title names the scenario; axes carry units.  Angular velocity
is drawn with its impulsive jumps: Λ0 -> Ω0 at contact (t = 0) and
Ω_T -> Ω_T^c at latching (t = T).  The load figures mark the contact and
latch impulses (at the port on the port-loads figure) and draw the scenario's
``[limits]`` of the loads they show as labelled horizontal lines.  An
impedance mechanism adds its tracking error.  Layout and
number formatting: :mod:`docking.io.figstyle`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from docking.io import figstyle, report

_AXES = ("x1", "x2", "x3")
_COLORS = ("tab:blue", "tab:orange", "tab:green")


def _components(ax, t, y, label: str, unit: str) -> None:
    for k in range(3):
        ax.plot(t, y[:, k], color=_COLORS[k], label=f"{label}$_{k + 1}$")
    ax.set_ylabel(f"{label} [{unit}]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")


def _loads(ax, t, y, label: str, unit: str, marks, limit) -> None:
    """Components, magnitude, the impulsive loads as labelled markers, and the
    rated limit of the magnitude (``limit`` = (value, name) or None).

    The legend sits outside the axes (right), so it never covers the curves or
    the impulse annotations."""
    for k in range(3):
        ax.plot(t, y[:, k], color=_COLORS[k], lw=1.1, label=f"${{{label}}}_{k + 1}$")
    ax.plot(t, np.linalg.norm(y, axis=1), color="k", lw=1.8, label=f"$|{label}|$")
    if limit is not None:
        value, key = limit
        figstyle.limit_line(ax, value, f"limit {key}\n= {value:.4g} {unit}")
    ax.set_ylabel(f"${label}$ [{unit}]")
    ax.grid(True, alpha=0.3)
    T = float(t[-1])
    ax.set_xlim(-0.05 * T, 1.05 * T)  # margins for the impulse labels, outside the curves
    for when, what, imp, iunit, lim in marks:
        mag = float(np.linalg.norm(imp))
        ax.axvline(when, color="tab:purple", lw=1.0, ls="--")
        sym = "I" if iunit == "N s" else "τ"
        rated = "" if lim is None else f" (limit {lim:.4g} {iunit})"
        ax.annotate(
            f"{what}: |{sym}| = {mag:.4g} {iunit}{rated}",
            xy=(when, 0.5),
            xycoords=("data", "axes fraction"),
            xytext=(-3 if when == 0 else 3, 0),
            textcoords="offset points",
            rotation=90,
            ha="right" if when == 0 else "left",
            va="center",
            fontsize="x-small",
            color="tab:purple",
            # a limit line runs the full width, through the label
            bbox={"fc": "white", "ec": "none", "alpha": 0.85, "pad": 0.5},
        )
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")


def _marks(result, ports, T: float, at_port: bool):
    """(t, phase, vector, unit, limit) of the contact and latch impulses (forces
    figure) and torques (torques figure), on M about its mass centre or, with
    ``at_port``, at the port in port axes (:func:`docking.io.report.port_loads`).
    The limit is the scenario's [limits] of that impulse or torque: an impulse's
    magnitude is the same at the port, a concentrated torque's is not (the port
    moment adds the impulse's moment arm), so the torque limits sit only beside
    the mechanism figure's markers."""
    s = report.scales(result)
    lim = getattr(result.scenario, "limits", None) or {}
    phases = [("contact", result.contact, 0.0)]
    if result.latch is not None:
        phases.append(("latch", result.latch, T))
    f_marks, n_marks = [], []
    for phase, r, when in phases:
        if at_port:
            imp, tor = ports[phase]["port_impulse"], ports[phase]["port_torque"]
        else:
            imp, tor = r.impulse, r.torque
        li = lim.get(f"{phase}_impulse")
        lt = None if at_port else lim.get(f"{phase}_torque")
        f_marks.append((when, phase, report.clean(imp, s[f"{phase}_impulse"]), "N s", li))
        n_marks.append((when, phase, report.clean(tor, s[f"{phase}_angular_impulse"]), "N m s", lt))
    return f_marks, n_marks


def capture_of(result):
    """The compliant contact's CaptureResult of ``result`` (None for the other models)."""
    return getattr(result, "capture", None)


def tracking_figure(m, name: str, since: str):
    """The impedance mechanism's tracking error in port axes: m's port from its
    reference, s - s_ref [mm], and its rotation from the reference attitude,
    rotvec(C C_refᵀ) [mrad], components and magnitude; the values at T are
    the misalignment the latch absorbs."""
    t = np.asarray(m.t, dtype=float)
    fig, (a1, a2) = figstyle.subplots(2, 1, figsize=(8.5, 6), sharex=True)
    for ax, y, sym, unit in (
        (a1, 1e3 * np.asarray(m.tracking_position, dtype=float), "e", "mm"),
        (a2, 1e3 * np.asarray(m.tracking_angle, dtype=float), "\\vartheta", "mrad"),
    ):
        for k in range(3):
            ax.plot(t, y[:, k], color=_COLORS[k], lw=1.1, label=f"${sym}_{k + 1}$")
        mag = np.linalg.norm(y, axis=1)
        ax.plot(t, mag, color="k", lw=1.8, label=f"$|{sym}|$")
        at_latch = f"at latch: {mag[-1]:.3g} {unit}"
        ax.plot([t[-1]], [mag[-1]], "o", color="tab:purple", label=at_latch)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    a1.set_ylabel("$e = s - s_{ref}$ [mm]")
    a2.set_ylabel("$\\vartheta$ = rotvec$(C C_{ref}^T)$ [mrad]")
    a2.set_xlabel(since)
    a1.set_title(
        f"{name}: tracking error of the impedance mechanism (port axes)", fontsize="medium"
    )
    return fig


def write_plots(result, outdir: str | Path, fmt: str = "png") -> list[Path]:
    """Write the figures of ``result`` (a SimulationResult) into ``outdir``."""
    if fmt not in ("png", "svg"):
        raise ValueError(f"format must be png or svg, got {fmt!r}")
    m = result.maneuver
    if m is None:
        raise ValueError("the scenario has no maneuver: nothing to plot")
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    name = result.scenario.name or "scenario"
    t, T = m.t, float(m.t[-1])
    written: list[Path] = []
    # a compliant contact's maneuver starts at the capture (the socket's contact)
    since = "time since capture t [s]" if capture_of(result) else "time since contact t [s]"

    lim = getattr(result.scenario, "limits", None) or {}

    def limit(key: str):
        return (float(lim[key]), key) if key in lim else None

    def save(fig, stem: str) -> None:
        path = out / f"{name}-{stem}.{fmt}"
        figstyle.save(fig, path, dpi=120)
        written.append(path)

    # 1. Angular velocity with the two impulsive jumps.
    fig, ax = figstyle.subplots(figsize=(8, 4.5))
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
    fig, (a1, a2) = figstyle.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(t, np.degrees(np.linalg.norm(theta, axis=1)), color="k")
    a1.set_ylabel("rotation angle |θ| [deg]")
    a1.grid(True, alpha=0.3)
    _components(a2, t, np.degrees(theta), "θ", "deg")
    a2.set_xlabel(since)
    a1.set_title(f"{name}: attitude of M relative to its attitude at contact")
    save(fig, "attitude")

    # 3. Mechanism loads on M (main axes) and at the port (port axes), each with
    # its magnitude and the impulsive loads marked at t = 0 and T.
    ports = report.port_loads(result)
    marks = {False: _marks(result, ports, T, False), True: _marks(result, ports, T, True)}
    for stem, what, f, n, (lf, ln), (kf, kn), at_port in (
        (
            "mechanism-loads",
            "docking-mechanism force and torque on M\n(main axes, about M's mass centre)",
            m.mechanism_force,
            m.mechanism_torque,
            ("f", "n"),
            ("mechanism_force", "mechanism_torque"),
            False,
        ),
        (
            "port-loads",
            "mechanism loads on M at the port\n(port axes, about the interface point)",
            ports["maneuver"]["port_force"],
            ports["maneuver"]["port_moment"],
            ("f_{p}", "n_{p}"),
            ("port_force", "port_moment"),
            True,
        ),
    ):
        fig, (a1, a2) = figstyle.subplots(2, 1, figsize=(8.5, 6.5), sharex=True)
        mf, mn = marks[at_port]
        _loads(a1, t, np.asarray(f), lf, "N", mf, limit(kf))
        _loads(a2, t, np.asarray(n), ln, "N m", mn, limit(kn))
        a2.set_xlabel(since)
        a1.set_title(f"{name}: {what}", fontsize="medium")
        save(fig, stem)

    # 4. The impedance mechanism's tracking error (the prescribed one has none).
    if report.is_impedance(m):
        fig = tracking_figure(m, name, since)
        save(fig, "tracking-error")

    # 5. Control forces (only when there are any).
    cf = np.asarray(m.control_force)
    if cf.size == 0 or not np.any(cf):
        return written
    fig, ax = figstyle.subplots(figsize=(8.5, 4.5))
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
    if limit("control_force") is not None:
        value = limit("control_force")[0]
        figstyle.limit_line(ax, value, f"limit control_force\n= {value:.4g} N")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    ax.set_xlabel(since)
    ax.set_ylabel("control force on M, main axes [N]")
    ax.set_title(f"{name}: control forces (Eq. 44)", fontsize="medium")
    ax.grid(True, alpha=0.3)
    save(fig, "control-forces")
    return written
