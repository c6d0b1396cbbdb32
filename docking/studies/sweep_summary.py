"""The summary of a sweep: percentiles of each output over the samples that
have it, and the fractions (separating impacts, captures) with their Wilson
95 % intervals (:func:`docking.io.report.wilson`)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from docking.io.report import wilson

#: Percentiles of the summary table.
PERCENTILES: tuple[float, ...] = (50.0, 90.0, 99.0, 99.87)


def percentiles(columns: Mapping[str, np.ndarray], outputs) -> dict[str, dict[str, float]]:
    out = {}
    for name in outputs:
        a = np.asarray(columns[name], dtype=float)
        a = a[~np.isnan(a)] if np.isnan(a.sum()) else a  # NaN: a phase an escape never reached
        a = a if a.size else np.array([np.nan])
        # one partition for every percentile (the same values as one call each)
        values = np.percentile(a, PERCENTILES)
        row = {f"p{p:g}": float(v) for p, v in zip(PERCENTILES, values, strict=True)}
        row["max"] = float(np.max(a))
        out[name] = row
    return out


def summary_table(columns: Mapping[str, np.ndarray], outputs) -> str:
    """Text table: output, p50, p90, p99, p99.87, max (of the cases that have
    it); for an impact, the fraction of cases separating, for a compliant
    contact the capture probability, each with its Wilson 95 % interval."""
    sep, cap = columns.get("contact_separating"), columns.get("captured")
    outputs = [o for o in outputs if o not in ("contact_separating", "captured")]
    stats = percentiles(columns, outputs)
    heads = ["output", *(f"p{p:g}" for p in PERCENTILES), "max"]
    rows = [[name, *(f"{v:.6g}" for v in stats[name].values())] for name in outputs]
    n = len(next(iter(columns.values())))
    widths = [max(len(r[j]) for r in [heads, *rows]) for j in range(len(heads))]
    lines = [f"{n} samples"]
    lines.append(
        "  ".join(
            h.ljust(w) if j == 0 else h.rjust(w)
            for j, (h, w) in enumerate(zip(heads, widths, strict=True))
        )
    )
    for r in rows:
        lines.append(
            "  ".join(
                c.ljust(w) if j == 0 else c.rjust(w)
                for j, (c, w) in enumerate(zip(r, widths, strict=True))
            )
        )
    for what, col in (("separating", sep), ("capture probability", cap)):
        if col is None:
            continue
        k, m = int(np.count_nonzero(np.asarray(col) > 0)), len(col)
        lo, hi = wilson(k, m)
        lines.append(
            f"{what}: {k}/{m} = {100 * k / m:.4g} % (Wilson 95 %: {100 * lo:.4g}-{100 * hi:.4g} %)"
        )
    return "\n".join(lines)


__all__ = ["PERCENTILES", "percentiles", "summary_table", "wilson"]
