"""The commands that compile, sweep, differentiate or optimise
(``docking compile``, ``sweep``, ``optimize``, ``sensitivity``); registered on
the group of :mod:`docking.io.cli_app` when :mod:`docking.io.cli` is imported."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from docking.io import paths as _paths
from docking.io import schema
from docking.io.cli_app import (
    FORMAT,
    app,
    builtin_names_,
    load,
    not_compliant,
    plot_option,
    problems,
    source,
)
from docking.model.notices import say
from docking.model.validate import InputError


@app.command(name="compile")
@click.argument("scenario")
def compile_(scenario: str) -> None:
    """Compile the docking engine of SCENARIO's structure to C ahead of time
    (once per machine, kept in the compiled cache): later runs, sweeps and
    docking.simulate_many of any scenario of that structure start compiled."""
    import time

    from docking.engine import api as engine
    from docking.io.scenario import ScenarioError, builtin_dict, builtin_names, read_toml
    from docking.studies import covariance as lc
    from docking.studies import sweep as sw

    d = builtin_dict(scenario) if scenario in builtin_names() else read_toml(Path(scenario))
    errors = problems(d)
    if errors:
        raise ScenarioError(errors)
    sc, disp = lc.split(d)
    if sc.maneuver is not None and sc.maneuver.mechanism is not None:
        _compile_mechanism(sc, bool(disp))
        return
    if not engine.supports(sc):
        raise InputError("SCENARIO", "this scenario does not run on the docking engine")
    st = engine.structure(sc)
    wanted = [("docking run, simulate, simulate_many", None)]
    if disp:
        wanted.append(("docking sweep", sw.engine_outputs(st)))
    for what, outputs in wanted:
        if engine.prepare(st, outputs, "cached"):
            print(f"already compiled for {what}", file=sys.stderr)
            continue
        t0 = time.perf_counter()
        if not engine.prepare(st, outputs, True):
            raise InputError(
                "CC", "no working C compiler (set CC or DOCKING_CC): runs use the CasADi VM"
            )
        print(f"compiled for {what} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)


def _compile_mechanism(sc, dispersed: bool) -> None:
    """``docking compile`` of an impedance-mechanism scenario: its maneuver
    (:func:`docking.phases.mechanism.prepare`; the sweeps do not take it)."""
    import time

    from docking.phases import mechanism as mech

    what = "docking run, simulate (impedance mechanism)"
    if dispersed:
        say("the dispersions are not compiled: sweeps do not take maneuver.mechanism")
    if mech.prepare(sc, compiled="cached"):
        print(f"already compiled for {what}", file=sys.stderr)
        return
    t0 = time.perf_counter()
    if sc.maneuver.method != "erk":
        raise InputError(
            "maneuver.method", "only method 'erk' is compiled (cvodes runs in the CasADi VM)"
        )
    if not mech.prepare(sc, compiled=True):
        raise InputError(
            "CC", "no working C compiler (set CC or DOCKING_CC): runs use the CasADi VM"
        )
    print(f"compiled for {what} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)


@app.command()
@click.argument("scenario")
@click.option(
    "--samples", "-n", type=int, default=None, help="Number of dispersed dockings (mc, both)."
)
@click.option("--seed", type=int, default=0, show_default=True, help="Random seed (>= 0).")
@click.option(
    "--workers",
    type=int,
    default=None,
    help="Processes of the local pool (default: the core count; 1 = no pool).",
)
@click.option(
    "--scheduler",
    metavar="ADDRESS",
    help="An existing Dask cluster (tcp://host:port) instead of the local pool.",
)
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    metavar="FILE",
    help="Write the per-sample records (.parquet or .csv).",
)
@plot_option("Write histograms and scatter plots into DIR.")
@click.option(
    "--map",
    "map_keys",
    metavar="KEY,KEY",
    help="Compliant contact: the two dispersed input columns of the capture map "
    "(default: the two that most change the outcome).",
)
@click.option(
    "--method",
    type=click.Choice(["mc", "lincov", "both"]),
    default="mc",
    show_default=True,
    help="Monte Carlo, linear covariance (one exact Jacobian), or both side by side.",
)
def sweep(
    scenario: str,
    samples: int | None,
    seed: int,
    workers: int | None,
    scheduler: str | None,
    out: Path | None,
    plot: Path | None,
    map_keys: str | None = None,
    method: str = "mc",
) -> None:
    """Monte Carlo sweep of SCENARIO (a TOML file with a [dispersions] table);
    progress and the estimated duration on stderr, percentile table on stdout.
    Records stream to --out (written whole or not at all); Ctrl-C stops it.
    With --method lincov|both also (or only) the linear covariance of the
    outputs (lincov alone: --plot draws its tornado charts, and the sampling
    options are refused); the Monte Carlo run adds each output's correlations and
    standardised regression coefficients on the dispersed inputs."""
    from docking.studies import sweep as sw

    # every option is checked before the (long) computation starts
    if out is not None:
        _paths.check_not_input(out, [scenario], "--out")
        sw.check_records_path(out, "--out")
    if plot is not None:
        _paths.check_output_dir(plot, "--plot")
    if seed < 0:
        raise InputError("--seed", f"must be an integer >= 0, got {seed}")
    if map_keys is not None:
        from docking.io.sweep_plots import check_map

        if plot is None:
            raise InputError("--map", "draws the capture map: give --plot DIR too")
        check_map(map_keys)
    if method == "lincov":
        # One Jacobian, no samples: the Monte Carlo options have nothing to act on.
        given = {"--samples": samples, "--out": out, "--workers": workers}
        given["--scheduler"] = scheduler
        for option, value in given.items():
            if value is not None:
                raise InputError(
                    option, "not used by --method lincov (no samples); use --method mc or both"
                )
        result = _lincov_report(scenario, sw.OUTPUTS, None)
        if plot is not None:  # the variance contributions, as `docking sensitivity --plot`
            from docking.studies import covariance as lc

            for path in lc.write_tornado(result, plot):
                print(f"wrote {path}", file=sys.stderr)
        return
    if samples is None:
        grid = sw.grid_size(scenario)
        samples = grid if grid > 1 else None  # the full factorial, one replicate per point
    if samples is None:
        raise InputError("--samples", "required with --method mc or both")
    with _paths.naming_failures(out):  # of the records' stream, by its path
        res = sw.sweep(
            scenario,
            samples,
            seed=seed,
            workers=workers,
            scheduler=scheduler,
            progress=True,
            out=out,
            keep="outputs",
        )
    import numpy as np

    from docking.io import report

    # Round-off prints as 0 (the records keep the raw numbers).
    noise = report.sweep_roundoff(res.columns, res.spec.scenario if res.spec else None)
    shown = {**res.columns, **{k: np.zeros_like(res.columns[k]) for k in noise}}
    sys.stdout.write(sw.summary_table(shown, res.outputs) + "\n")
    for name in noise:
        print(f"{name}: round-off in every sample (below 1e-9 of its scale): 0", file=sys.stderr)
    limits = (res.spec.scenario.get("limits") if res.spec is not None else None) or {}
    if limits:
        sys.stdout.write(report.exceedance_table(report.exceedance(res.columns, limits), limits))
        sys.stdout.write("\n")
    _mc_sensitivity_report(res)
    if method == "both":
        _lincov_report(scenario, res.outputs, res.columns)
    if out is not None:
        print(f"wrote {out}", file=sys.stderr)
    if plot is not None:
        from docking.io.sweep_plots import check_map

        keys = check_map(map_keys, res.inputs)

        def draw(d):
            return sw.write_plots(res.for_plots(), d, map_keys=keys)

        say(f"drawing the figures into {plot}...")

        for path in _paths.write_dir(plot, draw):
            print(f"wrote {path}", file=sys.stderr)


@app.command()
@click.argument("scenario")
@click.option(
    "--objective",
    required=True,
    metavar="NAME",
    help="force-l2, torque-l2, peak-force, peak-torque, peak-port-force, attitude, "
    "latch-impulse or latch-torque (formulas and units: docking.optimize; with "
    "[maneuver.mechanism]: peak-port-force over the six dampings, within --bounds).",
)
@click.option("--degree", type=int, default=7, show_default=True, help="Bezier degree.")
@click.option(
    "--limit",
    "limits",
    multiple=True,
    metavar="NAME=VALUE",
    help="A limit (SI): stroke, speed, rate, acceleration, angular-acceleration, force, "
    "torque. Repeatable.",
)
@click.option(
    "--free-ends", is_flag=True, help="Let the rates at 0+ and T- change (keep_ends=False)."
)
@click.option(
    "--bounds",
    metavar="LOW,HIGH",
    help="With [maneuver.mechanism] (peak-port-force): the dampings' bounds as multiples of "
    "the scenario's, 0 <= LOW <= HIGH (default 0.1,10).",
)
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    metavar="FILE",
    help="Write the optimised scenario (TOML, runnable with docking run).",
)
@plot_option("Write the baseline and optimised profiles and loads into DIR.")
@FORMAT
@click.option("--quiet", is_flag=True, help="Do not show the solver's iterations.")
def optimize(
    scenario: str,
    objective: str,
    degree: int,
    limits: tuple[str, ...],
    free_ends: bool,
    bounds: str | None,
    out: Path | None,
    plot: Path | None,
    fmt: str,
    quiet: bool,
) -> None:
    """Design the maneuver of SCENARIO (a TOML file or a built-in name) that
    minimises an objective: Bezier profiles chosen by IPOPT on the docking
    engine.  Prints baseline against optimised; exit 2 if the solver fails."""
    from docking.studies.optimization_result import comparison, write_plots
    from docking.studies.optimize import optimize

    parsed: dict[str, float] = {}
    for item in limits:
        name, eq, value = item.partition("=")
        try:
            parsed[name.strip()] = float(value)
        except ValueError:
            eq = ""
        if not eq:
            raise InputError("--limit", f"expected NAME=VALUE (e.g. stroke=0.5), got {item!r}")
    if out is not None:
        _paths.check_output_file(out, "--out", inputs=[scenario])
    if plot is not None:
        _paths.check_output_dir(plot, "--plot")
    if not (scenario in builtin_names_() or Path(scenario).exists()):
        load(scenario)  # the one-line message for a missing file
    not_compliant(scenario, "optimised profiles")
    extra = {} if bounds is None else {"damping_bounds": _damping_bounds(scenario, bounds)}
    res = optimize(
        scenario,
        objective,
        degree=degree,
        limits=parsed or None,
        keep_ends=not free_ends,
        verbose=not quiet,
        **extra,
    )
    sys.stdout.flush()
    print(comparison(res))
    if out is not None:
        _paths.write_text_atomic(out, res.to_toml())
        print(f"wrote {out}", file=sys.stderr)
    if plot is not None:
        say(f"drawing the figures into {plot}...")
        for path in _paths.write_dir(plot, lambda d: write_plots(res, d, fmt)):
            print(f"wrote {path}", file=sys.stderr)


def _damping_bounds(scenario: str, text: str):
    """``--bounds LOW,HIGH`` -> (LOW c, HIGH c), c the scenario's six dampings."""
    import math

    import numpy as np

    parts = text.split(",")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise InputError("--bounds", f"expected LOW,HIGH (e.g. 0.1,10), got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi and hi > 0):
        raise InputError("--bounds", f"expected finite 0 <= LOW <= HIGH, HIGH > 0, got {text!r}")
    sc = load(scenario)
    if sc.maneuver is None or sc.maneuver.mechanism is None:
        raise InputError("--bounds", "only with [maneuver.mechanism] (the dampings' bounds)")
    c = np.asarray(sc.maneuver.mechanism.damping, dtype=float)
    return lo * c, hi * c


def _mc_sensitivity_report(res) -> None:
    from docking.studies import covariance as lc

    # the inputs are kept only in the preview records (the first samples, i.i.d.)
    cols = res.for_plots().columns
    outputs = [o for o in res.outputs if o != "captured"]  # the capture map's business
    import numpy as np

    # an escape leaves the later phases' columns NaN: the fit is over the samples that have them
    ok = np.all([np.isfinite(np.asarray(cols[o], dtype=float)) for o in outputs], axis=0)
    note = ""
    if not ok.all():
        cols = {k: np.asarray(a)[ok] for k, a in cols.items()}
        note = f" (over the {int(ok.sum())} captured samples)"
    if int(ok.sum()) < 3:
        sys.stdout.write(f"\nMonte Carlo sensitivity: too few samples{note}\n")
        return
    s = lc.mc_sensitivity(cols, res.inputs, outputs)
    sys.stdout.write("\n" + lc.mc_sensitivity_table(s) + note + "\n")


def _lincov_report(scenario: str, outputs, columns):
    """Print the LinCov table of the sweep outputs; returns the LinCov."""
    from docking.studies import covariance as lc

    names = [n for n in outputs if columns is None or n in columns]
    result, rows = lc.sweep_lincov(scenario, present_outputs(scenario, names))
    sys.stdout.write("\n" + lc.lincov_table(rows, columns) + "\n")
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    return result


def present_outputs(scenario: str, names) -> list[str]:
    """The sweep outputs the scenario's phases produce."""
    from docking.studies import covariance as lc
    from docking.studies import sensitivities as sn

    sc, _ = lc.split(scenario)
    if sc.maneuver is not None and sc.maneuver.mechanism is not None:
        from docking.studies import mechanism_sensitivity as ms  # its own graph (issue 23)

        have = set(ms.output_keys(sc))
    else:
        have = set(sn.output_keys(sc))
    keep = []
    for n in names:
        key = lc.SWEEP_OUTPUTS.get(n)
        if n in schema.IMPACT_COLUMNS:  # an impact's own outputs
            phase_ok = sc.contact.model == "impact" and (key is None or key in have)
        else:
            phase_ok = key in have if key else sc.maneuver is not None
        if n == "peak_control_force":  # a record column only with control forces
            phase_ok = phase_ok and bool(sc.maneuver.forces)
        if phase_ok:
            keep.append(n)
    return keep


@app.command()
@click.argument("scenario")
@click.option(
    "--output",
    "outputs",
    multiple=True,
    metavar="KEY",
    help="Output key (repeat, or comma-separated); default every differentiable output.",
)
@click.option(
    "--wrt",
    multiple=True,
    metavar="KEY",
    help="Input key (repeat, or comma-separated); default every differentiable input.",
)
@click.option(
    "--json",
    "json_out",
    metavar="PATH|-",
    help="Write the derivatives as JSON ('-' = stdout, table suppressed).",
)
@click.option(
    "--rtol",
    type=float,
    default=None,
    metavar="TOL",
    help=f"Relative tolerance of the sensitivity equations, in {schema.RTOL_RANGE.text} "
    "(default 1e-7, or maneuver.rtol when looser; the values stay at maneuver.rtol).",
)
@plot_option("Tornado charts of the variance contributions (needs [dispersions]).")
@FORMAT
def sensitivity(
    scenario: str,
    outputs: tuple[str, ...],
    wrt: tuple[str, ...],
    json_out: str | None,
    rtol: float | None,
    plot: Path | None,
    fmt: str,
) -> None:
    """Exact derivatives (automatic differentiation) of SCENARIO's outputs with
    respect to its inputs: a table per output with units and elasticities."""
    from docking.studies import covariance as lc
    from docking.studies import sensitivities as sn

    def keys(given):
        flat = [k.strip() for g in given for k in g.split(",") if k.strip()]
        return flat or None

    json_out = _paths.check_json_target(json_out, scenario)
    if plot is not None:
        _paths.check_output_dir(plot, "--plot")
    nominal, disp = lc.split(source(scenario))
    if plot is not None and not disp:  # before the (long) table, not after it
        raise InputError("--plot", "tornado charts need a [dispersions] table in the scenario")
    try:
        sn.sensitivity_rtol(nominal, rtol)
    except InputError as exc:
        if exc.field != "rtol":
            raise
        raise InputError("--rtol", exc.reason) from exc
    sens = sn.sensitivity(nominal, keys(outputs), keys(wrt), rtol=rtol)
    notes = list(getattr(sens, "notes", ()))  # a compliant contact's: validity, undefined entries
    payload = {**sn.to_dict(sens), **({"notes": notes} if notes else {})}
    if json_out == "-":
        sys.stdout.write(json.dumps(payload, allow_nan=False) + "\n")
    else:
        sys.stdout.write(sn.table(sens) + "".join(f"note: {n}\n" for n in notes))
        if json_out is not None:
            _paths.write_text_atomic(json_out, json.dumps(payload, indent=1) + "\n")
            print(f"wrote {json_out}", file=sys.stderr)
    if plot is not None:
        result = lc.lincov(source(scenario), list(sens), rtol=rtol)
        for note in result.notes:
            print(f"note: {note}", file=sys.stderr)
        say(f"drawing the figures into {plot}...")
        for path in _paths.write_dir(plot, lambda d: lc.write_tornado(result, d, fmt)):
            print(f"wrote {path}", file=sys.stderr)
