"""Figures of a compliant contact (issue 22; matplotlib, Agg backend; imported lazily).

Three figures, written by ``docking run SCENARIO --plot DIR`` for a scenario
with ``model = "compliant"``:

- ``<name>-capture-path``: each probe centre's path in each guide's frame (M-fixed),
  a side view (distance along the guide's axis against the lateral offset in the
  plane of the largest excursion) and, for a cone, the end view down its axis;
  the guide's outline, the surface the probe centre touches it at (the outline
  offset by the probe's radius), the capture sphere, and each contact episode
  drawn thick and numbered where it starts;
- ``<name>-contact-force``: the total contact force on M against time, its
  components and magnitude, the episodes shaded and the capture marked;
- ``<name>-capture-rate``: M's angular velocity Omega through the compliant phase.

Times are from the start of the run (t = 0: the vehicles apart).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

_COLORS = ("tab:blue", "tab:orange", "tab:green")
_EPISODE = "tab:red"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _unit(a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return a / np.linalg.norm(a)


def guide_frame(guide, centers: np.ndarray) -> np.ndarray:
    """Rows (a, e1, e2): the guide's unit axis and two lateral unit vectors,
    e1 along the largest lateral excursion of ``centers`` (n, 3) from the guide's
    point (any perpendicular when they have none)."""
    a = _unit(guide.axis)
    d = np.asarray(centers, dtype=float) - np.asarray(guide.point, dtype=float)
    lateral = d - np.outer(d @ a, a)
    if np.max(np.linalg.norm(lateral, axis=1), initial=0.0) > 0:
        e1 = np.linalg.svd(lateral, full_matrices=False)[2][0]
        e1 = e1 - (e1 @ a) * a
    else:
        e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 = _unit(e1)
    if np.sum(lateral @ e1) < 0:  # a fixed sign: the path mostly on the +e1 side
        e1 = -e1
    return np.array([a, e1, np.cross(a, e1)])


def _episode_masks(time: np.ndarray, capture, probe: int, guide: int):
    """(index of the episode, boolean mask of its samples) of one probe-guide pair."""
    out = []
    for k, ep in enumerate(capture.episodes):
        if ep.probe != probe or ep.guide != guide:
            continue
        end = float(ep.end) if np.isfinite(float(ep.end)) else float(time[-1])
        out.append((k, (time >= float(ep.start)) & (time <= end)))
    return out


def _side_view(ax, guide, radius: float, frame: np.ndarray, xy: np.ndarray, cap, masks) -> None:
    """Axial distance from the guide's point against the e1 offset."""
    if guide.shape == "cone":
        alpha = np.radians(float(guide.half_angle_deg))
        x_end = float(guide.length) * np.cos(alpha)
        x = np.array([0.0, x_end])
        for sgn in (1, -1):
            ax.plot(sgn * x * np.tan(alpha), x, color="k", lw=2.0)
            # where the probe centre touches the wall: the wall moved in by r / cos(alpha)
            x_in = np.array([radius / np.sin(alpha), x_end])
            ax.plot(
                sgn * (x_in * np.tan(alpha) - radius / np.cos(alpha)),
                x_in,
                color="grey",
                ls="--",
                lw=1.0,
            )
    else:
        span = max(np.ptp(xy[:, 1]), 4 * radius, 0.1)
        mid = float(np.mean(xy[:, 1]))
        ys = np.array([mid - span, mid + span])
        ax.plot(ys, [0.0, 0.0], color="k", lw=2.0)
        ax.plot(ys, [radius, radius], color="grey", ls="--", lw=1.0)
    ax.plot(xy[:, 1], xy[:, 0], color="tab:blue", lw=1.0, label="probe centre")
    ax.plot(xy[0, 1], xy[0, 0], "o", color="tab:blue", ms=5, label="start")
    for k, mask in masks:
        if np.any(mask):
            ax.plot(xy[mask, 1], xy[mask, 0], color=_EPISODE, lw=2.6)
            i = int(np.argmax(mask))
            ax.annotate(
                str(k + 1),
                (xy[i, 1], xy[i, 0]),
                xytext=(4, 2),
                textcoords="offset points",
                fontsize="small",
                color=_EPISODE,
            )
    ax.plot([], [], color=_EPISODE, lw=2.6, label="in contact (episode no.)")
    cx = frame @ (np.asarray(cap.point, dtype=float) - np.asarray(guide.point, dtype=float))
    ax.add_patch(_circle((cx[1], cx[0]), float(cap.radius)))
    ax.plot([], [], color="tab:green", lw=1.2, label="capture sphere")
    ax.plot([], [], color="grey", ls="--", lw=1.0, label="probe centre touching")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)


def _circle(centre, radius: float):
    from matplotlib.patches import Circle

    return Circle(centre, radius, fill=False, color="tab:green", lw=1.2)


def _end_view(ax, guide, radius: float, xy: np.ndarray, cap_xy, cap_radius, masks) -> None:
    """Down the cone's axis: the mouth, and the probe centre's lateral path."""
    alpha = np.radians(float(guide.half_angle_deg))
    phi = np.linspace(0, 2 * np.pi, 200)
    mouth = float(guide.length) * np.sin(alpha)
    ax.plot(mouth * np.cos(phi), mouth * np.sin(phi), color="k", lw=2.0, label="mouth")
    ax.plot(xy[:, 1], xy[:, 2], color="tab:blue", lw=1.0)
    ax.plot(xy[0, 1], xy[0, 2], "o", color="tab:blue", ms=5)
    for _, mask in masks:
        if np.any(mask):
            ax.plot(xy[mask, 1], xy[mask, 2], color=_EPISODE, lw=2.6)
    ax.add_patch(_circle((cap_xy[1], cap_xy[2]), cap_radius))
    ax.plot(0, 0, "+", color="k", ms=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)


def write_capture_plots(result, outdir: str | Path, fmt: str = "png") -> list[Path]:
    """Write the compliant contact's figures of ``result`` (a SimulationResult
    with a ``capture``) into ``outdir``; returns the paths written."""
    if fmt not in ("png", "svg"):
        raise ValueError(f"format must be png or svg, got {fmt!r}")
    cap = result.capture
    sc = result.scenario
    ct = sc.contact
    plt = _pyplot()
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    name = sc.name or "scenario"
    written: list[Path] = []

    def save(fig, stem: str) -> None:
        fig.tight_layout()
        path = out / f"{name}-{stem}.{fmt}"
        fig.savefig(path, dpi=120, bbox_inches="tight")
        plt.close(fig)
        written.append(path)

    t = np.asarray(cap.time, dtype=float)
    centers = np.asarray(cap.probe_centers, dtype=float).reshape(len(t), -1, 3)
    t_cap = float(cap.t_capture) if cap.captured else None
    outcome = f"captured at t = {t_cap:.3f} s" if cap.captured else "escaped"
    outcome += f" after {int(cap.bumps)} contact episode" + ("" if cap.bumps == 1 else "s")

    # 1. The path in each guide's frame (one row per probe-guide pair).
    pairs = [(j, i) for j in range(len(ct.probes)) for i in range(len(ct.guides))]
    ncol = 2 if any(g.shape == "cone" for g in ct.guides) else 1
    fig, axes = plt.subplots(
        len(pairs), ncol, figsize=(6.0 * ncol, 5.6 * len(pairs)), squeeze=False
    )
    for row, (j, i) in enumerate(pairs):
        guide, probe = ct.guides[i], ct.probes[j]
        frame = guide_frame(guide, centers[:, j])
        xy = (centers[:, j] - np.asarray(guide.point, dtype=float)) @ frame.T
        masks = _episode_masks(t, cap, j, i)
        ax = axes[row, 0]
        _side_view(ax, guide, float(probe.radius), frame, xy, ct.capture, masks)
        what = "apex" if guide.shape == "cone" else "plane"
        ax.set_xlabel(f"lateral offset e1 [m] (guide {i})")
        ax.set_ylabel(f"distance along the guide's axis from its {what} [m]")
        ax.set_title(f"probe {j} in guide {i} ({guide.shape}): side view", fontsize="medium")
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.14), ncol=2, fontsize="small")
        if ncol == 2:
            ax2 = axes[row, 1]
            if guide.shape == "cone":
                cap_xy = frame @ (np.asarray(ct.capture.point) - np.asarray(guide.point))
                _end_view(ax2, guide, float(probe.radius), xy, cap_xy, ct.capture.radius, masks)
                ax2.set_xlabel("lateral offset e1 [m]")
                ax2.set_ylabel("lateral offset e2 [m]")
                ax2.set_title("end view, down the axis", fontsize="medium")
            else:
                ax2.axis("off")
    fig.suptitle(f"{name}: probe-centre path, M-fixed guide frame ({outcome})", fontsize="medium")
    save(fig, "capture-path")

    # 2. Contact force on M against time, the episodes shaded.
    f = np.asarray(cap.contact_force, dtype=float).reshape(len(t), 3)
    fig, ax = plt.subplots(figsize=(8.5, 4.5))
    for k in range(3):
        ax.plot(t, f[:, k], color=_COLORS[k], lw=1.0, label=f"$F_{k + 1}$")
    ax.plot(t, np.linalg.norm(f, axis=1), color="k", lw=1.6, label="$|F|$")
    _mark_episodes(ax, cap, t, t_cap)
    ax.set_xlabel("time from the start of the run t [s]")
    ax.set_ylabel("contact force on M, main axes [N]")
    ax.set_title(
        f"{name}: contact force on M (peak {float(cap.peak_contact_force):.4g} N; {outcome})",
        fontsize="medium",
    )
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    save(fig, "contact-force")

    # 3. M's angular velocity through the compliant phase.
    w = np.asarray(cap.main_angular_velocity, dtype=float).reshape(len(t), 3)
    fig, ax = plt.subplots(figsize=(8.5, 4.5))
    for k in range(3):
        ax.plot(t, w[:, k], color=_COLORS[k], label=f"$\\Omega_{k + 1}$")
    _mark_episodes(ax, cap, t, t_cap)
    ax.set_xlabel("time from the start of the run t [s]")
    ax.set_ylabel("angular velocity of M, main axes [rad/s]")
    ax.set_title(f"{name}: angular velocity of M before capture", fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    save(fig, "capture-rate")
    return written


def _mark_episodes(ax, cap, t: np.ndarray, t_cap: float | None) -> None:
    for k, ep in enumerate(cap.episodes):
        end = float(ep.end) if np.isfinite(float(ep.end)) else float(t[-1])
        ax.axvspan(
            float(ep.start),
            end,
            color=_EPISODE,
            alpha=0.12,
            lw=0,
            label="episodes" if k == 0 else None,
        )
    if t_cap is not None:
        ax.axvline(t_cap, color="tab:green", ls="--", lw=1.2, label="capture")
