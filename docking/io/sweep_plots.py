"""Figures of a Monte Carlo sweep (:mod:`docking.studies.sweep`).

One histogram per key output, with its symbol and unit on the axis and the
p50 and p99 lines, and one scatter against its most correlated input.  θ_T is
given in degrees beside radians.  An output that is round-off in every sample
(:func:`docking.io.report.sweep_roundoff`, e.g. the latch impulse of a latch that
carries no load) is not drawn as a distribution.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from docking.io import figstyle, report

#: Axis labels: output -> symbol in mathtext (units: the schema's, report.column_unit).
LABELS: dict[str, str] = {
    "contact_impulse": r"contact impulse $|I_c|$",
    "contact_torque": r"contact torque $|\tau_c|$",
    "contact_energy_loss": r"kinetic energy lost at contact $\Delta E_c$",
    "theta_T": r"rotation of M during the maneuver $|\theta_T|$",
    "peak_mechanism_force": r"peak mechanism force $\max_t |f_M|$",
    "peak_mechanism_torque": r"peak mechanism torque $\max_t |n_M|$",
    "peak_port_force": r"peak port force $\max_t |C_p^T f_M|$",
    "peak_port_moment": r"peak port moment $\max_t |C_p^T (n_M - r_p \times f_M)|$",
    "peak_control_force": r"peak control force $\max_{t,k} |F_k|$",
    "latch_impulse": r"latch impulse $|I_L|$",
    "latch_torque": r"latch torque $|\tau_L|$",
    "latch_energy_loss": r"kinetic energy lost at latch $\Delta E_L$",
    "final_rate": r"final rate $|\Omega_T^c|$",
    "t_capture": r"capture time $t_{capture}$",
    "bumps": r"contact episodes before capture or escape",
    "peak_contact_force": r"peak contact force $\max_t |F_c|$",
}


def _label(name: str) -> str:
    sym, unit = LABELS.get(name, name), report.column_unit(name)
    return f"{sym} [{unit}]"


def _input_label(name: str) -> str:
    unit = report.column_unit(name)
    return f"{name} [{unit}]"


def most_correlated(columns: Mapping[str, np.ndarray], output: str, inputs) -> str | None:
    """The input with the largest |Pearson correlation| with ``output`` (None if none varies)."""
    y = np.asarray(columns[output], dtype=float)
    if np.ptp(y) == 0:
        return None
    best, best_r = None, -1.0
    for name in inputs:
        x = np.asarray(columns[name], dtype=float)
        if np.ptp(x) == 0:
            continue
        r = abs(float(np.corrcoef(x, y)[0, 1]))
        if np.isfinite(r) and r > best_r:
            best, best_r = name, r
    return best


def map_inputs(columns: Mapping[str, np.ndarray], inputs) -> tuple[str, str] | None:
    """The two dispersed inputs that most change a compliant contact's outcome:
    the largest |correlation| with ``captured`` (with ``peak_contact_force``
    when every case has the same outcome); None with fewer than two that vary."""
    y = "captured" if np.ptp(np.asarray(columns["captured"], dtype=float)) else "peak_contact_force"
    ranked = []
    target = np.asarray(columns[y], dtype=float)
    for name in inputs:
        x = np.asarray(columns[name], dtype=float)
        if np.ptp(x) == 0 or np.ptp(target) == 0:
            continue
        r = abs(float(np.corrcoef(x, target)[0, 1]))
        ranked.append((-r if np.isfinite(r) else 0.0, name))
    ranked.sort()
    return (ranked[0][1], ranked[1][1]) if len(ranked) >= 2 else None


def check_map(keys: str | None, inputs=None) -> tuple[str, str] | None:
    """``--map KEY,KEY``: two dispersed input columns (InputError naming --map);
    ``inputs=None`` checks the form only (before the sweep runs)."""
    if keys is None:
        return None
    from docking.model.validate import InputError

    parts = [k.strip() for k in keys.split(",")]
    if len(parts) != 2 or parts[0] == parts[1]:
        raise InputError("--map", f"expected two different input columns KEY,KEY, got {keys!r}")
    for k in parts:
        if inputs is not None and k not in inputs:
            raise InputError(
                "--map", f"{k!r} is not a dispersed input (inputs: {', '.join(inputs)})"
            )
    return parts[0], parts[1]


def capture_map(result, outdir: Path, fmt: str, keys: tuple[str, str] | None) -> Path | None:
    """Captured and escaped samples over two dispersed inputs (``keys``, or
    :func:`map_inputs`); the title gives the capture probability and its
    Wilson 95 % interval."""
    import matplotlib.pyplot as plt

    cols = result.columns
    keys = keys or map_inputs(cols, result.inputs)
    if keys is None:
        return None
    ok = np.asarray(cols["captured"], dtype=float) > 0
    x, y = (np.asarray(cols[k], dtype=float) for k in keys)
    k, n = int(ok.sum()), int(ok.size)
    lo, hi = report.wilson(k, n)
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    ax.scatter(x[ok], y[ok], s=10, marker="o", color="tab:green", alpha=0.6, label="captured")
    ax.scatter(x[~ok], y[~ok], s=14, marker="x", color="tab:red", alpha=0.8, label="escaped")
    ax.set_xlabel(_input_label(keys[0]))
    ax.set_ylabel(_input_label(keys[1]))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    ax.set_title(
        f"capture map: {k}/{n} captured = {100 * k / n:.3g} % "
        f"(Wilson 95 %: {100 * lo:.3g}-{100 * hi:.3g} %)",
        fontsize="medium",
    )
    path = outdir / f"capture_map.{fmt}"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def write_plots(
    result, outdir: str | Path, fmt: str = "png", map_keys: tuple[str, str] | None = None
) -> list[Path]:
    """Write the sweep's figures into ``outdir``; returns the paths.  A
    compliant contact's sweep adds the capture map (over ``map_keys``, or the
    two inputs that most change the outcome)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    cols = result.columns
    spec = getattr(result, "spec", None)
    skip = set(report.sweep_roundoff(cols, None if spec is None else spec.scenario))
    limits = {}
    if spec is not None:
        lim = spec.scenario.get("limits") or {}
        limits = {col: lim[k] for k, col in report.SWEEP_COLUMNS.items() if k in lim}

    def save(fig, path):
        figstyle.fold_offsets(fig)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    if "captured" in cols:
        path = capture_map(result, out, fmt, map_keys)
        if path is not None:
            written.append(path)
    for name in result.outputs:
        if name in skip or name == "captured":
            continue
        cols = result.columns
        y = np.asarray(cols[name], dtype=float)
        if np.isnan(y.sum()):  # a column an escape leaves NaN: the cases that have it
            keep = ~np.isnan(y)
            if not keep.any():
                continue
            cols = {k: np.asarray(a)[keep] for k, a in cols.items()}
            y = y[keep]
        p50, p99 = np.percentile(y, 50), np.percentile(y, 99)
        fig, ax = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
        ax.hist(y, bins=60, color="tab:blue", alpha=0.8)
        ax.axvline(p50, color="k", ls="--", lw=1, label=f"p50 = {p50:.4g}")
        ax.axvline(p99, color="tab:red", ls="-", lw=1.2, label=f"p99 = {p99:.4g}")
        if name in limits:
            frac = float(np.mean(y > limits[name]))
            # the exceedance is a share of the samples, not an amount of the load
            ax.axvline(
                limits[name],
                color="tab:purple",
                ls="-.",
                lw=1.4,
                label=f"limit {limits[name]:.4g} {report.column_unit(name)};\n"
                f"{100 * frac:.3g} % of samples exceed it",
            )
        ax.set_xlabel(_label(name))
        ax.set_ylabel("samples")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
        ax.set_title(f"{len(y)} samples, max {y.max():.4g}", fontsize="medium")
        if name == "theta_T":
            sec = ax.secondary_xaxis("top", functions=(np.degrees, np.radians))
            sec.set_xlabel(r"$|\theta_T|$ [deg]")
        save(fig, out / f"hist_{name}.{fmt}")
        xname = most_correlated(cols, name, result.inputs)
        if xname is None:
            continue
        x = np.asarray(cols[xname], dtype=float)
        r = float(np.corrcoef(x, y)[0, 1])
        fig, ax = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
        ax.scatter(x, y, s=2, alpha=0.4)
        ax.axhline(p99, color="tab:red", lw=1, label=f"p99 = {p99:.4g}")
        ax.set_xlabel(_input_label(xname))
        ax.set_ylabel(_label(name))
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
        ax.set_title(f"most correlated input: r = {r:.3f}", fontsize="medium")
        save(fig, out / f"scatter_{name}.{fmt}")
    from docking.io.grid_plots import write_heatmaps  # a two-input grid: heat-maps

    written += write_heatmaps(result, out, fmt, LABELS, skip)
    return written
