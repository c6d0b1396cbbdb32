"""Linear covariance analysis (LinCov) of a sweep scenario, and the Monte Carlo
sensitivity summary.

:func:`lincov` propagates a ``[dispersions]`` table (:mod:`docking.studies.dispersions`)
to the outputs through one exact Jacobian (:func:`docking.sensitivity`):
mean ≈ y(nominal) + J (E[x] - x_nominal) and covariance J Σ Jᵀ, the dispersions
being independent.  Each dispersion is written as a linear map of a few random
variables with known mean and variance:

- ``normal`` (vectors, scalars: also an impact's ``contact.normal``,
  ``contact.restitution`` and ``contact.friction``): the components, σ²; exact
  for the linearised model (an impact's mode sequence is a kink: the
  linearisation holds while the dispersion keeps it, see
  :mod:`docking.studies.sensitivities`);
- ``uniform``: the components, mean (low + high)/2, variance (high - low)²/12;
- ``rotation`` of an attitude, C = R C_nominal with R a rotation by an angle
  uniform in [0, max_angle] about a uniform axis: the rotation vector δθ,
  mean 0 and covariance max_angle²/9 · 1 (E[φ²] = max²/3, E[a aᵀ] = 1/3);
- inertia tensors: the principal moments (normal or uniform, as above) through
  dI = V diag(dw) Vᵀ, and the turn of the principal axes δφ (as a rotation)
  through dI = [δφ]x I - I [δφ]x.

Only normal dispersions are propagated as they are; the others are
linearised through their first two moments, and :attr:`LinCov.notes` says so
(also: the triangle-inequality clip of the sampled moments is not modelled).

:func:`mc_sensitivity` summarises a Monte Carlo run: for every output, the
Pearson correlation with every dispersed input and the standardised regression
coefficients (SRC) of a linear fit on all of them, with its R².
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from docking.io.scenario import Scenario, builtin_dict, builtin_names, read_toml
from docking.model.interrupts import keeps_interrupts
from docking.model.rotations import skew
from docking.model.validate import InputError, compiled_flag
from docking.studies import dispersions as ds
from docking.studies import sensitivities as sn

_AXES = "xyz"


@dataclass(frozen=True)
class Variable:
    """A random variable of a dispersion: dx (of the input key) = column * dv."""

    label: str
    key: str
    column: np.ndarray  #: d(input)/d(variable), the input's shape
    mean: float  #: E[v] - v_nominal
    variance: float


def _vector_variables(d: ds.Dispersion) -> list[Variable]:
    n = d.nominal.size
    out = []
    labels = ds.component_labels(d.key)
    for j in range(n):
        col = np.zeros(n)
        col[j] = 1.0
        label = labels[j]
        if d.distribution == "normal":
            mean, var = 0.0, float(d.sigma[j]) ** 2
        else:
            lo, hi = float(d.low[j]), float(d.high[j])
            mean, var = 0.5 * (lo + hi) - float(d.nominal.reshape(-1)[j]), (hi - lo) ** 2 / 12
        out.append(Variable(label, d.key, col.reshape(d.nominal.shape), mean, var))
    return out


def variables(d: ds.Dispersion) -> list[Variable]:
    """The random variables of one dispersion (module docstring)."""
    if d.kind in ds.SCALARS or d.kind in ("vector", "vector6"):
        return _vector_variables(d)
    rot_var = d.max_angle**2 / 9.0
    if d.kind == "attitude":
        return [
            Variable(f"{d.key}.rotation.{_AXES[j]}", d.key, np.eye(3)[j], 0.0, rot_var)
            for j in range(3)
        ]
    # inertia: principal moments, then the turn of the axes
    w, V = np.linalg.eigh(d.nominal)
    out = []
    if d.distribution in ("normal", "uniform"):
        for j in range(3):
            col = np.outer(V[:, j], V[:, j])
            if d.distribution == "normal":
                mean, var = 0.0, float(d.sigma[j]) ** 2
            else:
                lo, hi = float(d.low[j]), float(d.high[j])
                mean, var = 0.5 * (lo + hi) - float(w[j]), (hi - lo) ** 2 / 12
            out.append(Variable(f"{d.key}.moment{j + 1}", d.key, col, mean, var))
    if d.distribution == "rotation" or d.max_angle > 0:
        for j in range(3):
            K = skew(np.eye(3)[j])
            col = K @ d.nominal - d.nominal @ K
            out.append(Variable(f"{d.key}.axes.{_AXES[j]}", d.key, col, 0.0, rot_var))
    return out


def _notes(disp: Sequence[ds.Dispersion]) -> list[str]:
    notes = []
    for d in disp:
        if d.distribution == "uniform":
            notes.append(
                f"{d.key}: uniform, linearised through its mean and variance ((high - low)^2/12)"
            )
        if d.distribution == "rotation" or (d.kind == "inertia" and d.max_angle > 0):
            what = "axes turned" if d.kind == "inertia" else "rotation"
            notes.append(
                f"{d.key}: {what} by a uniform angle up to {d.max_angle:g} rad about a uniform "
                "axis, linearised through its covariance max_angle^2/9"
            )
        if d.kind == "inertia" and d.distribution in ("normal", "uniform"):
            notes.append(f"{d.key}: the triangle-inequality clip of the moments is not modelled")
    return notes


@dataclass
class LinCov:
    """Result of :func:`lincov`.

    ``mean[y]``, ``sigma[y]`` (output shape), ``covariance`` over the
    flattened outputs in order (``index[y]`` gives each output's slice),
    ``contributions[y][label]``: the variance of each output component due to
    each random variable (they add up to ``sigma[y]**2``), ``nominal[y]``,
    ``units[y]``, ``notes``.
    """

    outputs: tuple[str, ...]
    nominal: dict[str, np.ndarray]
    mean: dict[str, np.ndarray]
    sigma: dict[str, np.ndarray]
    covariance: np.ndarray
    index: dict[str, slice]
    contributions: dict[str, dict[str, np.ndarray]]
    units: dict[str, str]
    notes: list[str] = field(default_factory=list)

    def __repr__(self) -> str:
        n = self.covariance.shape[0]
        k = len(self.outputs)
        return f"<LinCov of {k} outputs ({n} components); .mean, .sigma, .covariance>"

    def norm(self, output: str) -> tuple[float, float, float]:
        """(nominal, mean, σ) of |y|, linearised about the nominal y (u = y/|y|)."""
        y = np.asarray(self.nominal[output], dtype=float).reshape(-1)
        r = np.linalg.norm(y)
        if r == 0:
            return 0.0, float("nan"), float("nan")
        u = y / r
        sl = self.index[output]
        cov = self.covariance[sl, sl]
        mean = float(u @ np.asarray(self.mean[output]).reshape(-1))
        return float(r), mean, float(math.sqrt(max(u @ cov @ u, 0.0)))


def split(
    source: Scenario | str | Path | Mapping,
) -> tuple[Scenario, tuple[ds.Dispersion, ...]]:
    """(nominal scenario, dispersions) of a sweep source: a :class:`Scenario` (no
    dispersions of its own), TOML path, built-in name or dict."""
    if isinstance(source, Scenario):
        return source, ()
    if isinstance(source, Mapping):
        d = dict(source)
        name = ""
    elif isinstance(source, str) and source in builtin_names():
        d, name = builtin_dict(source), source
    else:
        p = Path(source)
        d, name = read_toml(p), p.stem
    table = d.pop("dispersions", None)
    sc = Scenario.from_dict(d, name=name)
    return sc, ds.parse(table, sc)


def _is_impedance(sc: Scenario) -> bool:
    return sc.maneuver is not None and getattr(sc.maneuver, "mechanism", None) is not None


def _mechanism_keys(sc: Scenario, disp: Sequence[ds.Dispersion]) -> None:
    """An impedance mechanism's Jacobian (:mod:`docking.studies.mechanism_sensitivity`)
    has only its stiffness and damping as inputs: any other dispersed key is refused,
    naming it, rather than propagated as if it had no effect."""
    if not _is_impedance(sc):
        return
    from docking.studies import mechanism_sensitivity as ms  # local: impedance scenarios only

    for d in disp:
        if d.key not in ms.INPUTS:
            raise InputError(
                f"dispersions.{d.key}",
                "with maneuver.mechanism, LinCov propagates dispersions of "
                f"{' and '.join(ms.INPUTS)} only (the other inputs are not in the "
                "mechanism's Jacobian)",
            )


@keeps_interrupts
def lincov(
    scenario: Scenario | str | Path | Mapping,
    outputs: Sequence[str] | None = None,
    *,
    dispersions: Mapping | None = None,
    rtol: float | None = None,
    compiled: sn.Compiled = "cached",
) -> LinCov:
    """Linear covariance of ``outputs`` (dotted keys, default every differentiable
    output) under the scenario's ``[dispersions]`` (or ``dispersions``, a table
    of the same form).  ``rtol``: the sensitivity tolerance of the Jacobian
    (:func:`docking.studies.sensitivities.sensitivity_rtol`; None, the default there).
    See the module docstring."""
    compiled_flag(compiled)
    sc, disp = split(scenario)
    if dispersions is not None:
        disp = ds.parse(dispersions, sc)
    _mechanism_keys(sc, disp)
    if not disp:
        raise InputError(
            "dispersions",
            "the scenario has no [dispersions] to propagate (a Scenario object carries none:"
            " pass dispersions={...})",
        )
    grids = ds.grid_keys(disp)
    if grids:
        raise InputError(
            f"dispersions.{grids[0]}.distribution",
            "a grid is not random: LinCov propagates random dispersions only (the Monte "
            "Carlo sweep runs the grid)",
        )
    keys = sorted({d.key for d in disp})
    sens = sn.sensitivity(sc, outputs, keys, rtol=rtol, compiled=compiled)
    outs = tuple(sens)
    var = [v for d in disp for v in variables(d)]
    sizes = [int(np.prod(np.shape(sens.nominal[o]), dtype=int)) for o in outs]
    index, k = {}, 0
    for o, s in zip(outs, sizes, strict=True):
        index[o] = slice(k, k + s)
        k += s
    # A: d(flattened outputs)/d(variables)
    A = np.zeros((k, len(var)))
    for j, v in enumerate(var):
        for o in outs:
            J = sens[o][v.key]
            col = np.tensordot(J, v.column, axes=v.column.ndim) if v.column.ndim else J * v.column
            A[index[o], j] = np.asarray(col).reshape(-1)
    variances = np.array([v.variance for v in var])
    means = np.array([v.mean for v in var])
    cov = (A * variances) @ A.T
    y0 = np.concatenate([np.asarray(sens.nominal[o], dtype=float).reshape(-1) for o in outs])
    mean = y0 + A @ means
    contrib = {
        o: {
            v.label: (A[index[o], j] ** 2 * v.variance).reshape(np.shape(sens.nominal[o]))
            for j, v in enumerate(var)
        }
        for o in outs
    }
    shape = {o: np.shape(sens.nominal[o]) for o in outs}
    return LinCov(
        outputs=outs,
        nominal={o: np.asarray(sens.nominal[o]) for o in outs},
        mean={o: mean[index[o]].reshape(shape[o]) for o in outs},
        sigma={o: np.sqrt(np.maximum(np.diag(cov)[index[o]], 0.0)).reshape(shape[o]) for o in outs},
        covariance=cov,
        index=index,
        contributions=contrib,
        units=dict(sens.output_units),
        # a compliant contact's Jacobian notes its validity and any undefined entry
        notes=_notes(disp) + list(getattr(sens, "notes", ())),
    )


# --------------------------------------------------------------------------
# the sweep's outputs: norms of the vectors
# --------------------------------------------------------------------------

#: Sweep output (docking.studies.sweep.OUTPUTS) -> differentiable output whose norm it is.
SWEEP_OUTPUTS: dict[str, str | None] = {
    "contact_impulse": "contact.impulse",
    "contact_torque": "contact.torque",
    "contact_energy_loss": "contact.energy_loss",
    "contact_normal_impulse": "contact.normal_impulse",
    "contact_friction_impulse": "contact.friction_impulse",
    "contact_energy_loss_friction": "contact.energy_loss_friction",
    "contact_separating": None,  # a yes/no: not differentiable
    "theta_T": "maneuver.theta_T",
    "peak_mechanism_force": None,  # a maximum over time: not differentiable
    "peak_mechanism_torque": None,
    "peak_port_force": None,
    "peak_port_moment": None,
    "peak_control_force": None,
    "latch_impulse": "latch.impulse",
    "latch_torque": "latch.torque",
    "latch_energy_loss": "latch.energy_loss",
    "final_rate": "latch.OmegaC_T",
    "captured": None,  # compliant contact: integers of the episode sequence
    "bumps": None,
    "peak_contact_force": "capture.peak_contact_force",
    "t_capture": "capture.t_capture",
}


def sweep_lincov(source: str | Path | Mapping, names: Sequence[str]) -> tuple[LinCov, dict]:
    """LinCov of the sweep outputs ``names``: (result, {name: row}) where a row
    holds the unit, nominal, mean, sigma and mean -/+ 3 sigma of the norm (or the scalar),
    and of each component ``name.x`` ... (NaN where not differentiable)."""
    sweep_outputs = dict(SWEEP_OUTPUTS)
    sc, _ = split(source)
    if _is_impedance(sc):  # only the outputs at T of the mechanism's graph are differentiable
        from docking.studies import mechanism_sensitivity as ms  # local: impedance only

        have = set(ms.output_keys(sc))
        sweep_outputs = {n: k if k in have else None for n, k in SWEEP_OUTPUTS.items()}
    wanted = [sweep_outputs[n] for n in names if sweep_outputs.get(n)]
    lc = lincov(source, list(dict.fromkeys(wanted)))
    rows: dict[str, dict[str, float]] = {}
    for n in names:
        key = sweep_outputs.get(n)
        if key is None:
            rows[n] = {"nominal": math.nan, "mean": math.nan, "sigma": math.nan, "unit": ""}
            continue
        y = np.asarray(lc.nominal[key], dtype=float)
        if y.ndim == 0:
            nom, mean, sig = float(y), float(lc.mean[key]), float(lc.sigma[key])
        else:
            nom, mean, sig = lc.norm(key)
        rows[n] = {"nominal": nom, "mean": mean, "sigma": sig, "unit": lc.units[key]}
        if y.ndim:
            for j in range(3):
                rows[f"{n}.{_AXES[j]}"] = {
                    "nominal": float(y[j]),
                    "mean": float(lc.mean[key][j]),
                    "sigma": float(lc.sigma[key][j]),
                    "unit": lc.units[key],
                }
    # Both ends: for a component that can be negative, mean + 3 sigma alone is no bound.
    for r in rows.values():
        r["mean-3sigma"] = r["mean"] - 3 * r["sigma"]
        r["mean+3sigma"] = r["mean"] + 3 * r["sigma"]
    return lc, rows


def _fmt(x: float) -> str:
    # + 0.0 turns a -0 (a zero component's round-off sign) into 0
    return "n/a" if not np.isfinite(x) else f"{x + 0.0:.6g}"


def _table(heads: list[str], rows: list[list[str]]) -> list[str]:
    widths = [max(len(r[j]) for r in [heads, *rows]) for j in range(len(heads))]

    def line(cells):
        return "  ".join(
            c.ljust(w) if j == 0 else c.rjust(w)
            for j, (c, w) in enumerate(zip(cells, widths, strict=True))
        )

    return [line(heads), *(line(r) for r in rows)]


def lincov_table(rows: Mapping[str, Mapping[str, float]], mc: Mapping | None = None) -> str:
    """Text table of :func:`sweep_lincov` rows; with ``mc`` (sweep columns) the
    Monte Carlo mean, σ, p99.87 and max beside them."""
    heads = ["output", "unit", "nominal", "LinCov mean", "sigma", "mean-3sigma", "mean+3sigma"]
    if mc is not None:
        heads += ["MC mean", "MC sigma", "MC p99.87", "MC max"]
    body = []
    for name, r in rows.items():
        keys = ("nominal", "mean", "sigma", "mean-3sigma", "mean+3sigma")
        cells = [name, r.get("unit", ""), *(_fmt(r[k]) for k in keys)]
        if mc is not None:
            if name in mc:
                a = np.asarray(mc[name], dtype=float)
                cells += [
                    _fmt(float(a.mean())),
                    _fmt(float(a.std(ddof=1)) if a.size > 1 else math.nan),
                    _fmt(float(np.percentile(a, 99.87))),
                    _fmt(float(a.max())),
                ]
            else:
                cells += ["n/a"] * 4
        body.append(cells)
    lines = ["LinCov (linear covariance, one exact Jacobian): sigma and the 3-sigma interval"]
    lines += _table(heads, body)
    lines.append(
        "  n/a: a maximum over time (but a compliant contact's peak force), an integer, or the "
        "norm of a zero vector, has no derivative"
    )
    return "\n".join(lines)


# --------------------------------------------------------------------------
# Monte Carlo sensitivity summary
# --------------------------------------------------------------------------


def regressors(inputs: Sequence[str]) -> list[str]:
    """The record columns that are the dispersions' random variables: scalars,
    vector components, attitude rotation vectors and principal moments."""
    out = []
    for name in inputs:
        if name in ds.KEYS:
            out.append(name)
            continue
        for key in ds.KEYS:
            if not name.startswith(key + "."):
                continue
            rest = name[len(key) + 1 :]
            if rest in ("x", "y", "z") or rest in ("rotation.x", "rotation.y", "rotation.z"):
                out.append(name)
            elif rest in ("moment1", "moment2", "moment3"):
                out.append(name)
    return out


@dataclass(frozen=True)
class MCSensitivity:
    """``r[output][input]`` Pearson correlations, ``src[output][input]``
    standardised regression coefficients, ``r2[output]`` of the linear fit."""

    inputs: tuple[str, ...]
    r: dict[str, dict[str, float]]
    src: dict[str, dict[str, float]]
    r2: dict[str, float]


def mc_sensitivity(columns: Mapping[str, np.ndarray], inputs, outputs) -> MCSensitivity:
    """Correlations and SRCs of every output against every dispersed input."""
    names = [n for n in regressors(inputs) if np.ptp(np.asarray(columns[n], dtype=float)) > 0]
    X = np.column_stack([np.asarray(columns[n], dtype=float) for n in names]) if names else None
    r: dict[str, dict[str, float]] = {}
    src: dict[str, dict[str, float]] = {}
    r2: dict[str, float] = {}
    fitted: dict[str, np.ndarray] = {}
    for o in outputs:
        y = np.asarray(columns[o], dtype=float)
        r[o], src[o] = {}, {}
        if X is None or np.ptp(y) == 0 or y.size < 3:
            r2[o] = math.nan
            continue
        fitted[o] = (y - y.mean()) / y.std()
    if fitted:
        # one standardisation of the inputs and one least-squares solve for every output
        Z = (X - X.mean(axis=0)) / X.std(axis=0)
        Y = np.column_stack(list(fitted.values()))
        B, *_ = np.linalg.lstsq(Z, Y, rcond=None)
        R = Z.T @ Y / Y.shape[0]
        resid = Y - Z @ B
        for k, o in enumerate(fitted):
            yz = Y[:, k]
            r2[o] = float(1.0 - resid[:, k] @ resid[:, k] / (yz @ yz))
            for j, n in enumerate(names):
                r[o][n] = float(R[j, k])
                src[o][n] = float(B[j, k])
    return MCSensitivity(tuple(names), r, src, r2)


def mc_sensitivity_table(s: MCSensitivity) -> str:
    """Text: per output, r and SRC of every dispersed input (largest |SRC| first)."""
    lines = [
        "Monte Carlo sensitivity: Pearson r and standardised regression coefficients (SRC) "
        "of each output on the dispersed inputs"
    ]
    for o, rs in s.r.items():
        if not rs:
            lines.append(f"{o}: constant, no sensitivity")
            continue
        lines.append(f"{o} (R^2 of the linear fit {s.r2[o]:.4f})")
        order = sorted(rs, key=lambda n: -abs(s.src[o][n]))
        body = [[f"  {n}", f"{rs[n]:+.4f}", f"{s.src[o][n]:+.4f}"] for n in order]
        lines += _table(["  input", "r", "SRC"], body)
    return "\n".join(lines)


# --------------------------------------------------------------------------
# tornado chart
# --------------------------------------------------------------------------


def write_tornado(lc: LinCov, outdir: str | Path, fmt: str = "png", top: int = 10) -> list[Path]:
    """One tornado chart per output: the ±1σ swing due to each random variable
    (largest contributions to the variance first), labelled with its share."""
    from matplotlib.ticker import MaxNLocator

    from docking.io import figstyle

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for o in lc.outputs:
        y = np.asarray(lc.nominal[o], dtype=float)
        comps = [()] if y.ndim == 0 else [(j,) for j in range(y.size)]
        fig, axes = figstyle.subplots(1, len(comps), figsize=(5.6 * len(comps), 4.6), squeeze=False)
        for ax, c in zip(axes[0], comps, strict=True):
            contrib = {k: float(np.asarray(v)[c]) for k, v in lc.contributions[o].items()}
            total = sum(contrib.values())
            order = sorted(contrib, key=lambda k: -contrib[k])[:top][::-1]
            nom = float(y[c])
            sig = [math.sqrt(contrib[k]) for k in order]
            ax.barh(range(len(order)), [2 * s for s in sig], left=[nom - s for s in sig])
            ax.axvline(nom, color="k", lw=0.8)
            ax.xaxis.set_major_locator(MaxNLocator(4))
            ax.set_yticks(range(len(order)))
            share = [100 * contrib[k] / total if total > 0 else 0.0 for k in order]
            ax.set_yticklabels(
                [f"{k} ({p:.0f}%)" for k, p in zip(order, share, strict=True)],
                fontsize="small",
            )
            comp = "" if not c else f".{_AXES[c[0]]}"
            # two lines: the output's dotted name is as long as the axes are wide
            ax.set_title(
                f"{o}{comp}\nσ = {math.sqrt(max(total, 0)):.3g} {lc.units[o]}",
                fontsize="medium",
            )
            ax.set_xlabel(f"nominal ± 1σ of each input [{lc.units[o]}]")
        path = out / f"tornado_{o.replace('.', '_')}.{fmt}"
        figstyle.save(fig, path, dpi=100)
        written.append(path)
    return written


__all__ = [
    "SWEEP_OUTPUTS",
    "LinCov",
    "MCSensitivity",
    "Variable",
    "lincov",
    "lincov_table",
    "mc_sensitivity",
    "mc_sensitivity_table",
    "regressors",
    "split",
    "sweep_lincov",
    "variables",
    "write_tornado",
]
