"""Heat-maps of a two-input grid sweep (``distribution = "grid"``).

With exactly two grid dispersions, each key output gets one heat-map over the
grid: the mean over the replicates at each grid point (the random dispersions
riding along), with the replicate count in the title.  A scalar grid's axis is
its values; a vector grid's is the one component it varies (or the point
number when it varies several).  The grid point of sample k is k mod G
(:mod:`docking.studies.dispersions`), so the heat-maps need only the records'
``sample`` column and the outputs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from docking.io import report
from docking.io.scenario import Scenario
from docking.studies import dispersions as ds

_AXES = "xyz"


def _axis(d: ds.Dispersion) -> tuple[np.ndarray, str]:
    """Coordinates and label of one grid's axis."""
    unit = report.column_unit(d.key)
    if d.points.shape[1] == 1:
        return d.points[:, 0], f"{d.key} [{unit}]"
    varies = np.flatnonzero(np.ptp(d.points, axis=0) > 0)
    if varies.size == 1:
        j = int(varies[0])
        return d.points[:, j], f"{d.key}.{_AXES[j]} [{report.column_unit(d.key + '.x')}]"
    return np.arange(len(d.points), dtype=float), f"{d.key} (grid point)"


def _dispersions(spec) -> tuple[ds.Dispersion, ...]:
    sc = Scenario.from_dict(spec.scenario, name=spec.name)
    return ds.parse(spec.dispersions, sc)


def grid_means(disp, columns, output: str) -> tuple[list[ds.Dispersion], np.ndarray, int]:
    """(the two grids of the dispersions ``disp``, the mean of ``output`` per
    grid cell (n0, n1), the fewest replicates of a cell)."""
    grids = [d for d in disp if d.distribution == "grid"]
    G = ds.grid_size(disp)
    g = np.asarray(columns["sample"], dtype=np.int64) % G
    y = np.asarray(columns[output], dtype=float)
    sums = np.bincount(g, weights=y, minlength=G)
    counts = np.bincount(g, minlength=G)
    with np.errstate(invalid="ignore"):
        means = sums / counts
    return grids, means.reshape(len(grids[0].points), len(grids[1].points)), int(counts.min())


def write_heatmaps(
    result, outdir: str | Path, fmt: str = "png", labels=None, skip=()
) -> list[Path]:
    """One heat-map per key output of a two-input grid sweep (none otherwise),
    except the outputs ``skip`` (round-off in every sample)."""
    spec = getattr(result, "spec", None)
    disp = () if spec is None else _dispersions(spec)
    if len(ds.grid_keys(disp)) != 2:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    labels = labels or {}
    for name in result.outputs:
        if name in skip:
            continue
        grids, z, reps = grid_means(disp, result.columns, name)
        (x0, l0), (x1, l1) = _axis(grids[0]), _axis(grids[1])
        fig, ax = plt.subplots(figsize=(6.8, 4.8), layout="constrained")
        mesh = ax.pcolormesh(x1, x0, z, shading="nearest", cmap="viridis")
        bar = fig.colorbar(mesh, ax=ax)
        bar.set_label(f"{labels.get(name, name)} [{report.column_unit(name)}]")
        ax.set_xlabel(l1)
        ax.set_ylabel(l0)
        what = "mean of " if reps > 1 else ""
        ax.set_title(
            f"{what}{name} over the grid ({reps} replicate(s) per point)", fontsize="medium"
        )
        path = out / f"grid_{name}.{fmt}"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
