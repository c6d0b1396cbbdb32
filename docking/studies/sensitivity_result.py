"""The result of :func:`docking.studies.sensitivities.sensitivity`: the
derivatives by output and input with their units and elasticities, and their
text table and JSON form."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from docking.io.scenario import Scenario


class Sensitivity(dict):
    """``sens[output][input]``: ∂output/∂input, an ndarray of shape
    (*output shape, *input shape), SI units, the output's frame.

    Also: ``nominal[output]`` (nominal outputs; ``values()`` stays the dict
    method), ``inputs[input]`` (nominal inputs; zeros for a rotation δθ),
    ``output_units``, ``input_units``,
    ``descriptions[output]``, ``rotations`` (the inputs that are a small
    rotation δθ, C = exp([δθ]x) C0),
    ``scenario``, ``rtol`` (the sensitivity tolerance the derivatives were
    integrated at).
    """

    nominal: dict[str, np.ndarray]
    inputs: dict[str, np.ndarray]
    output_units: dict[str, str]
    descriptions: dict[str, str]
    input_units: dict[str, str]
    rotations: frozenset[str]
    scenario: Scenario
    rtol: float

    def __repr__(self) -> str:
        n_in = len(next(iter(self.values()), {}))
        return f"<Sensitivity of {len(self)} outputs to {n_in} inputs; sens[output][input]>"

    def unit(self, output: str, input: str) -> str:
        """Unit of ``self[output][input]``, e.g. ``"N s per kg"``."""
        return f"{self.output_units[output]} per {self.input_units[input]}"

    def elasticity(self, output: str, input: str) -> np.ndarray:
        """∂ln y/∂ln x, elementwise (NaN where y or x is zero, or x is a rotation)."""
        J = self[output][input]
        y = np.asarray(self.nominal[output], dtype=float)
        x = np.asarray(self.inputs[input], dtype=float)
        yy = y.reshape(y.shape + (1,) * x.ndim)
        with np.errstate(divide="ignore", invalid="ignore"):
            e = J * x / yy
        ok = (yy != 0) & (x != 0)
        if input in self.rotations:
            ok = np.zeros_like(ok)
        return np.where(np.broadcast_to(ok, e.shape), e, np.nan)


# --------------------------------------------------------------------------
# reports
# --------------------------------------------------------------------------

_AXES = "xyz"


def _components(
    key: str, shape: tuple[int, ...], rotation: bool
) -> list[tuple[str, tuple[int, ...]]]:
    """Labels and indices of an input's components (symmetric tensors: j <= k)."""
    if shape == ():
        return [(key, ())]
    if len(shape) == 1 and shape[0] > len(_AXES):  # a mechanism's six entries: by index
        return [(f"{key}[{j}]", (j,)) for j in range(shape[0])]
    if len(shape) == 1:
        part = "rotation." if rotation else ""
        return [(f"{key}.{part}{_AXES[j]}", (j,)) for j in range(shape[0])]
    return [(f"{key}.{j + 1}{k + 1}", (j, k)) for j in range(3) for k in range(j, 3)]


def _vec(a: np.ndarray) -> str:
    a = np.atleast_1d(a)
    # + 0.0: a zero derivative's sign is round-off, not information ("-0")
    cells = ["-" if not np.isfinite(x) else f"{x + 0.0:.4g}" for x in a]
    return cells[0] if len(cells) == 1 else "[" + ", ".join(cells) + "]"


#: Natural-scale kind (:func:`docking.io.report.scales`) of an output, by its unit.
_SCALE_KINDS = {
    "N s": "impulse",
    "N m s": "angular_impulse",
    "rad/s": "rate",
    "m/s": "velocity",
    "J": "energy",
}


def _display_scale(sens: Sensitivity, o: str, scales: Mapping[str, float]) -> float | None:
    """The natural scale (:func:`docking.io.report.scales`) of output ``o``, by its
    unit; None where it has none (an angle), so nothing is shown as round-off."""
    kind = _SCALE_KINDS.get(sens.output_units[o])
    return None if kind is None else scales[kind]


def table(sens: Sensitivity, scales: Mapping[str, float] | None = None) -> str:
    """Text: per output, ∂y/∂x with units and the elasticities ∂ln y/∂ln x
    ("-" where y or x is zero, or x is a rotation).  Round-off is shown as 0 by
    the run summary's rule (:func:`docking.io.report.clean`, against ``scales``,
    by default :func:`docking.io.report.scales` of the nominal run): the nominal
    against its phase's scale, a derivative where even a 100 % change of the
    input would move y by round-off, and a round-off nominal has no elasticity."""
    from docking.io import report

    if scales is None:
        from docking.phases.simulate import simulate

        scales = report.scales(simulate(sens.scenario))
    lines = []
    for o, block in sens.items():
        y = sens.nominal[o]
        scale = _display_scale(sens, o, scales)
        shown = y if scale is None else report.clean(y, scale)
        lines.append(
            f"{o} [{sens.output_units[o]}]: {sens.descriptions[o].strip()}; nominal {_vec(shown)}"
        )
        rows = []
        for i, J in block.items():
            E = sens.elasticity(o, i)
            if scale is not None:
                xs = 1.0 if i in sens.rotations else float(np.linalg.norm(sens.inputs[i]))
                if xs > 0:
                    J = np.where(np.abs(J) * xs < report.ROUNDOFF * scale, 0.0, J)
                zero = (shown == 0).reshape(np.shape(y) + (1,) * (J.ndim - np.ndim(y)))
                E = np.where(np.broadcast_to(zero, E.shape), np.nan, E)
            nd = len(y.shape)
            for label, idx in _components(i, sens.inputs[i].shape, i in sens.rotations):
                sel = (slice(None),) * nd + idx
                rows.append([f"  {label}", sens.unit(o, i), _vec(J[sel]), _vec(E[sel])])
        heads = ["  input", "unit", "d output / d input", "elasticity"]
        widths = [max(len(r[j]) for r in [heads, *rows]) for j in range(4)]
        for r in [heads, *rows]:
            lines.append("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def to_dict(sens: Sensitivity) -> dict:
    """JSON-ready: outputs and inputs (nominal, unit) and every block with its
    unit and elasticities (null where undefined)."""

    def clean(a):
        a = np.asarray(a, dtype=float)
        return np.where(np.isfinite(a), a, np.nan).tolist()

    def nulls(x):
        if isinstance(x, list):
            return [nulls(v) for v in x]
        return None if x != x else x  # NaN -> null

    return {
        "scenario": sens.scenario.name,
        "sensitivity_rtol": sens.rtol,
        "outputs": {
            o: {"unit": sens.output_units[o], "value": clean(sens.nominal[o])} for o in sens
        },
        "inputs": {
            i: {
                "unit": sens.input_units[i],
                "value": clean(sens.inputs[i]),
                "note": "a small rotation dtheta, C = exp([dtheta]x) C0"
                if i in sens.rotations
                else None,
            }
            for i in sens.inputs
        },
        "sensitivity": {
            o: {
                i: {
                    "unit": sens.unit(o, i),
                    "value": clean(J),
                    "elasticity": nulls(clean(sens.elasticity(o, i))),
                }
                for i, J in block.items()
            }
            for o, block in sens.items()
        },
    }


__all__ = ["Sensitivity", "table", "to_dict"]
