"""Every figure the package draws keeps its text inside the figure and apart.

Each writer of :data:`WRITERS` is run with ``Figure.savefig`` replaced by a
check of the figure as drawn: no visible text artist (titles, axis labels,
tick labels, legend entries, annotations, offset texts) extends beyond the
figure's bounding box, and no two of the axis labels, offset texts and titles
overlap.  A new kind of figure is checked by adding its writer to the list.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

from matplotlib.figure import Figure  # noqa: E402
from matplotlib.text import Text  # noqa: E402

from docking.io.scenario import Scenario, builtin_dict  # noqa: E402
from docking.phases.simulate import simulate  # noqa: E402

#: Pixels a text may reach past the figure edge, or into another label, before it
#: counts (anti-aliasing and the rounding of text extents).
TOL = 1.5

DISPERSIONS = {
    "rendezvous.velocity": {"distribution": "normal", "sigma": [0.01, 0.005, 0.005]},
    "rendezvous.angular_velocity": {"distribution": "normal", "sigma": [2e-4, 2e-4, 2e-4]},
    "rendezvous.attitude": {"distribution": "rotation", "max_angle": 0.02},
    "contact.main_point": {"distribution": "normal", "sigma": [0.01, 0.01, 0.01]},
    "main.mass": {"distribution": "uniform", "low": 58000.0, "high": 62000.0},
}


def _all_axes(fig: Figure):
    def walk(ax):
        yield ax
        for child in getattr(ax, "child_axes", ()):
            yield from walk(child)

    for ax in fig.axes:
        yield from walk(ax)


def _undrawn_tick_labels(fig: Figure) -> set[int]:
    """ids of the tick labels of ticks outside the view (kept by matplotlib, not drawn)."""
    out: set[int] = set()
    for ax in _all_axes(fig):
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            eps = 1e-9 * max(hi - lo, abs(hi), 1e-300)
            for ticks, locs in (
                (axis.get_major_ticks(), axis.get_majorticklocs()),
                (axis.get_minor_ticks(), axis.get_minorticklocs()),
            ):
                for i, tick in enumerate(ticks):
                    if i >= len(locs) or not lo - eps <= locs[i] <= hi + eps:
                        out |= {id(tick.label1), id(tick.label2)}
    return out


def _shown(t: Text) -> bool:
    if not t.get_visible() or (t.axes is not None and not t.axes.get_visible()):
        return False
    return bool(t.get_text().strip()) and (t.get_alpha() is None or t.get_alpha() > 0)


def _describe(t: Text) -> str:
    return f"{type(t).__name__} {t.get_text()!r}"


def layout_problems(fig: Figure) -> list[str]:
    """What is wrong with the text of ``fig`` as drawn: text beyond the figure's
    edge, and overlapping axis labels, offset texts and titles."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    hidden = _undrawn_tick_labels(fig)
    problems = []
    for t in fig.findobj(Text):
        if id(t) in hidden or not _shown(t):
            continue
        e = t.get_window_extent(renderer)
        out = {
            "left": box.x0 - e.x0,
            "right": e.x1 - box.x1,
            "bottom": box.y0 - e.y0,
            "top": e.y1 - box.y1,
        }
        for side, by in out.items():
            if by > TOL:
                problems.append(f"{_describe(t)} extends {by:.1f} px beyond the {side} edge")
    labels = []
    for ax in _all_axes(fig):
        labels += [ax.title, ax.xaxis.label, ax.yaxis.label]
        labels += [ax.xaxis.get_offset_text(), ax.yaxis.get_offset_text()]
    labels = [t for t in labels if _shown(t)]
    for a, b in itertools.combinations(labels, 2):
        ea, eb = a.get_window_extent(renderer), b.get_window_extent(renderer)
        w = min(ea.x1, eb.x1) - max(ea.x0, eb.x0)
        h = min(ea.y1, eb.y1) - max(ea.y0, eb.y0)
        if w > TOL and h > TOL:
            problems.append(f"{_describe(a)} overlaps {_describe(b)} ({w:.0f} x {h:.0f} px)")
    return problems


# --------------------------------------------------------------------------
# the figure writers, each run on a small case
# --------------------------------------------------------------------------


def _run_limits(tmp: Path) -> list[Path]:
    """A built-in with a maneuver, a latch, a [port] and [limits]."""
    from docking.io.plots import write_plots

    return write_plots(simulate("torque-free-capture"), tmp)


def _run_control(tmp: Path) -> list[Path]:
    """idss-3d with a thruster pair (the control-forces figure) and limits on every
    maneuver load."""
    from docking.io.plots import write_plots

    d = builtin_dict("idss-3d")
    d["maneuver"]["samples"] = 61
    d["maneuver"]["force"] = [
        {
            "lever_arm": [-8.0, 2.0, 0.0],
            "direction": [0.0, 0.0, 1.0],
            "axis": [0.0, 1.0, 0.0],
            "k_attitude": 2.0e3,
            "k_rate": 2.0e4,
        }
    ]
    d["limits"] = {
        "mechanism_force": 20.0,
        "mechanism_torque": 50.0,
        "port_force": 20.0,
        "port_moment": 60.0,
        "control_force": 5.0,
        "contact_impulse": 1000.0,
        "contact_torque": 100.0,
    }
    return write_plots(simulate(Scenario.from_dict(d, name="forced")), tmp)


def _sweep(tmp: Path) -> list[Path]:
    """A few samples of a dispersed idss-3d whose latch carries a load, with limits;
    the figures of three outputs: one with a limit, θ_T (a second axis in degrees)
    and the final rate (a few 1e-3 rad/s)."""
    import dataclasses

    from docking.io.sweep_plots import write_plots
    from docking.studies import sweep as sw

    d = builtin_dict("idss-3d")
    d["maneuver"]["translation"] = "constant-velocity"
    d["maneuver"]["rotation"] = "constant-rate"
    d["maneuver"]["samples"] = 41
    d["limits"] = {"latch_impulse": 55.0, "contact_impulse": 1000.0}
    d["dispersions"] = DISPERSIONS
    res = sw.sweep(d, 24, seed=3, compiled=False)
    some = ("latch_impulse", "theta_T", "final_rate")
    assert set(some) <= set(res.outputs)
    return write_plots(dataclasses.replace(res, outputs=some), tmp)


def _sweep_grid(tmp: Path) -> list[Path]:
    """A two-input grid with a replicate (the heat-maps beside the histograms)."""
    import dataclasses

    from docking.io.sweep_plots import write_plots
    from docking.studies import sweep as sw

    d = builtin_dict("paper-example-1")
    d["dispersions"] = {
        "rendezvous.mass": {"distribution": "grid", "values": [9000.0, 10000.0, 11000.0]},
        "rendezvous.velocity": {
            "distribution": "grid",
            "low": [-0.05, 0.0, 0.0],
            "high": [-0.15, 0.0, 0.0],
            "count": 2,
        },
        "main.mass": {"distribution": "normal", "sigma": 10.0},
    }
    res = sw.sweep(d, 12, seed=1, compiled=False)
    some = ("contact_impulse",)
    written = write_plots(dataclasses.replace(res, outputs=some), tmp)
    assert {f"grid_{n}.png" for n in some} <= {p.name for p in written}
    return written


def _tornado(tmp: Path) -> list[Path]:
    """Tornado charts of a scalar and of 3-vector outputs, one of them (Ω_T) a
    few 1e-5 rad/s, where matplotlib would print a "1e-5" offset."""
    from docking.studies.covariance import lincov, write_tornado

    d = builtin_dict("idss-3d")
    d["maneuver"]["samples"] = 41
    lc = lincov(
        d,
        ["contact.energy_loss", "contact.impulse", "maneuver.Omega_T"],
        dispersions=DISPERSIONS,
        compiled=False,
    )
    return write_tornado(lc, tmp)


def _optimize(tmp: Path) -> list[Path]:
    """The optimize profiles and loads.  The figures only simulate the two
    scenarios of the result, so a result is built around idss-3d and a variant
    (no solve), with a force and a torque limit to draw."""
    from docking.studies.optimization_result import OptimizationResult, write_plots

    d = builtin_dict("idss-3d")
    d["maneuver"]["samples"] = 61
    base = Scenario.from_dict(d, name="idss-3d")
    d["maneuver"]["translation"] = "constant-velocity"
    d["maneuver"]["rotation"] = "constant-rate"
    other = Scenario.from_dict(d, name="idss-3d")
    res = OptimizationResult(
        name="peak-torque",
        unit="N m",
        objective=12.0,
        baseline=17.3,
        scenario=other,
        baseline_scenario=base,
        status={},
        limits={
            "force": {"limit": 10.0, "peak": 9.9, "t": 1.0, "holds": True},
            "torque": {"limit": 15.0, "peak": 14.0, "t": 1.0, "holds": True},
        },
        degree=7,
        keep_ends=True,
    )
    return write_plots(res, tmp)


#: name -> writer(outdir) -> written paths; every figure it saves is checked.
WRITERS: dict[str, Callable[[Path], list[Path]]] = {
    "run-limits": _run_limits,
    "run-control-forces": _run_control,
    "sweep": _sweep,
    "sweep-grid": _sweep_grid,
    "tornado": _tornado,
    "optimize": _optimize,
}


@pytest.fixture
def checked(monkeypatch):
    """Figure.savefig replaced by the layout check: {file name: problems}."""
    seen: dict[str, list[str]] = {}

    def check(fig, fname, *args, **kwargs):
        seen[Path(fname).name] = layout_problems(fig)

    monkeypatch.setattr(Figure, "savefig", check)
    return seen


@pytest.mark.parametrize("kind", list(WRITERS))
def test_text_stays_inside_the_figure_and_labels_apart(kind, checked, tmp_path):
    written = WRITERS[kind](tmp_path)
    assert written and sorted(checked) == sorted(p.name for p in written)
    bad = {name: p for name, p in checked.items() if p}
    assert not bad, "\n".join(f"{name}: {'; '.join(p)}" for name, p in bad.items())


def test_the_check_sees_a_clipped_title_and_an_offset_on_its_label():
    """The check itself: a title wider than its figure, and matplotlib's own
    "1e-5" offset text under a wide axis label, are both reported."""
    from docking.io import figstyle

    fig, ax = figstyle.pyplot().subplots(figsize=(3, 2))
    ax.plot([0, 1], [0, 1])
    ax.set_title("a title much wider than the three-inch figure it is drawn on")
    problems = layout_problems(fig)
    assert any("beyond the right edge" in p for p in problems), problems
    figstyle.pyplot().close(fig)

    fig, ax = figstyle.subplots(figsize=(4, 3))
    ax.plot(np.array([5.6, 7.2]) * 1e-5, [0, 1])
    ax.set_xlabel("a wide axis label of a small quantity [rad/s]")
    problems = layout_problems(fig)
    assert any("overlaps" in p and "1e" in p.lower() for p in problems), problems
    figstyle.fold_offsets(fig)  # the package's remedy: the power of ten joins the unit
    assert layout_problems(fig) == []
    assert ax.xaxis.label.get_text().startswith("a wide axis label of a small quantity [$10^{-5}$")
    figstyle.pyplot().close(fig)
