"""The ``docking`` command line (also ``python -m docking``).

Exit codes: 0 success; 2 usage or scenario error (one line on stderr naming
the file, key or option, no traceback); 1 internal failure; 3 a load limit of
the scenario's [limits] exceeded (the run's outputs are written first); 130
interrupted (SIGINT or SIGTERM).  Output paths are checked before any computation, and
outputs are written through a temporary file and a rename.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import warnings
from pathlib import Path

if "numpy" not in sys.modules:  # the command line is the process (not an embedding)
    # One BLAS thread unless the environment says otherwise: the commands'
    # linear algebra is 3x3 to 20,000 x 10, where OpenBLAS's thread pool only
    # costs (it is started at numpy's import, 40 ms of a cold start, and its
    # threads spin against a sweep's workers); the benchmarks run so too.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import click

from docking.io import paths as _paths
from docking.io import schema
from docking.io.report import LimitExceeded
from docking.model.interrupts import keeps_interrupts
from docking.model.validate import InputError, clip
from docking.version import VERSION

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_LIMIT = 3

#: Exception class -> (exit code, message prefix), most specific first.  A new
#: kind of failure with its own code (a load limit, say) is one more row.
EXIT_CODES: list[tuple[type[BaseException], int, str]] = [
    (InputError, EXIT_USAGE, "error"),
    (LimitExceeded, EXIT_LIMIT, "error"),
]


#: ``--format`` of every command that draws figures.
_FORMAT = click.option(
    "--format",
    "fmt",
    type=click.Choice(["png", "svg"]),
    default="png",
    show_default=True,
    help="Figure format.",
)


def _plot_option(help_: str):
    """``--plot DIR`` with the command's own help text."""
    return click.option("--plot", type=click.Path(path_type=Path), metavar="DIR", help=help_)


@click.group(
    name="docking",
    context_settings={"help_option_names": ["-h", "--help"]},
)
@click.version_option(VERSION, "--version", prog_name="docking", message="%(prog)s %(version)s")
def app() -> None:
    """Rigid-body spacecraft docking dynamics (Grubin): initial contact,
    continuous maneuver and latching, from a TOML scenario.

    SI units; every vector is in main axes at the instant concerned.
    Exit codes: 0 success, 2 usage or scenario error, 1 internal failure,
    3 a load limit ([limits]) exceeded, 130 interrupted (SIGINT or SIGTERM).
    """


def _problems(d) -> list[InputError]:
    """Every problem of a scenario file's dict, those of a sweep file's
    ``[dispersions]`` table included (checked against the nominal scenario
    when that is valid, else as far as they can be without it)."""
    from docking.io.scenario import Scenario

    errors = Scenario.validate(d)
    if isinstance(d, dict) and "dispersions" in d:
        from docking.studies import dispersions as ds

        nominal = None if errors else Scenario.from_dict(d)
        try:
            ds.parse(d["dispersions"], nominal)
        except InputError as exc:
            errors = [*errors, *getattr(exc, "errors", [exc])]
    return errors


def _load(spec: str):
    """A built-in scenario name or a TOML path."""
    from docking.io.scenario import Scenario, ScenarioError, builtin, builtin_names, read_toml

    if spec in builtin_names():
        return builtin(spec)
    path = Path(spec)
    if not path.exists():
        raise InputError(
            "SCENARIO",
            f"{spec!r} is neither a file nor a built-in scenario "
            f"(built-ins: {', '.join(builtin_names())})",
        )
    d = read_toml(path)
    errors = _problems(d)
    if errors:
        raise ScenarioError(errors)
    return Scenario.from_dict(d, name=path.stem)


def _not_compliant(spec: str, what: str) -> None:
    """Refuse a compliant contact where the study needs the differentiable engine."""
    if _load(spec).contact.model == "compliant":
        raise InputError(
            "contact.model",
            f"{what} of a compliant contact are not implemented (the engine's derivatives "
            "cover the impulsive contact models); use docking sweep (Monte Carlo) instead",
        )


@app.command()
@click.argument("scenario")
@click.option(
    "--json",
    "json_out",
    metavar="PATH|-",
    help="Write simulate(...).to_dict() as JSON ('-' = stdout, summary suppressed).",
)
@click.option(
    "--plot", type=click.Path(path_type=Path), metavar="DIR", help="Write the figures into DIR."
)
@_FORMAT
@click.option(
    "--csv",
    "csv_dir",
    type=click.Path(path_type=Path),
    metavar="DIR",
    help="Write the maneuver time series to DIR/<scenario>-maneuver.csv (header with units).",
)
def run(
    scenario: str, json_out: str | None, plot: Path | None, fmt: str, csv_dir: Path | None
) -> None:
    """Run SCENARIO (a TOML file or a built-in name): contact, maneuver and
    latch; print a summary table with the peak loads and, with [limits], each
    limit and margin (exit code 3 when a limit is exceeded)."""
    from docking.io import report
    from docking.io.summary import summary
    from docking.phases.simulate import simulate

    json_out = _paths.check_json_target(json_out, scenario)
    if plot is not None:
        _paths.check_output_dir(plot, "--plot")
    if csv_dir is not None:
        _paths.check_output_dir(csv_dir, "--csv")
    sc = _load(scenario)
    if csv_dir is not None and sc.maneuver is None:
        raise InputError("--csv", "the scenario has no [maneuver]: no time series to write")
    if plot is not None and sc.maneuver is None and sc.contact.model != "compliant":
        raise InputError("--plot", "the scenario has no [maneuver]: no time histories to draw")
    _warn(sc)
    res = simulate(sc)
    d = res.to_dict()
    if json_out == "-":
        sys.stdout.write(json.dumps(d, allow_nan=False) + "\n")
    else:
        sys.stdout.write(summary(res) + "\n")
        if json_out is not None:
            _paths.write_text_atomic(json_out, json.dumps(d, indent=1, allow_nan=False) + "\n")
            print(f"wrote {json_out}", file=sys.stderr)
    if plot is not None:
        from docking.io.plots import write_plots

        def draw(d):
            paths = []
            if getattr(res, "capture", None) is not None:  # compliant: first touch to capture
                from docking.io.capture_plots import write_capture_plots

                paths += write_capture_plots(res, d, fmt)
            if res.maneuver is not None:
                paths += write_plots(res, d, fmt)
            return paths

        for path in _paths.write_dir(plot, draw):
            print(f"wrote {path}", file=sys.stderr)
    if csv_dir is not None and res.maneuver is None:  # a compliant contact that escaped
        print("no maneuver: the compliant contact escaped; no time series written", file=sys.stderr)
    elif csv_dir is not None:
        (path,) = _paths.write_dir(csv_dir, lambda d: [report.write_csv(res, d)])
        print(f"wrote {path}", file=sys.stderr)
    report.check_limits(res)


def _warn(sc) -> None:
    """Likely mistakes (Scenario.warnings) on stderr, one line each."""
    for w in sc.warnings():
        print(f"warning: {w.field}: {w.reason}", file=sys.stderr)


@app.command()
def examples() -> None:
    """List the built-in scenarios."""
    from docking.io.scenario import builtin_description, builtin_names

    names = builtin_names()
    width = max(map(len, names))
    for name in names:
        print(f"{name:<{width}}  {builtin_description(name)}")


@app.command()
@click.argument("name")
def show(name: str) -> None:
    """Print built-in scenario NAME as TOML, to start a new one from (a TOML
    file NAME is validated and printed as the toolkit writes scenarios)."""
    from docking.io.scenario import ScenarioError, builtin_names, builtin_path, read_toml

    if name not in builtin_names() and Path(name).is_file():
        from docking.io.toml_writer import dumps_toml

        d = read_toml(name)
        errors = _problems(d)
        if errors:
            raise ScenarioError(errors)
        sys.stdout.write(dumps_toml(d))
        return
    sys.stdout.write(builtin_path(name).read_text())


@app.command(epilog=schema.summary())
@click.argument("scenario")
def check(scenario: str) -> None:
    """Validate SCENARIO and report every problem found, one per line."""
    from docking.io.scenario import Scenario, builtin_dict, builtin_names, read_toml

    d = builtin_dict(scenario) if scenario in builtin_names() else read_toml(scenario)
    errors = _problems(d)
    if errors:
        for e in errors:
            print(f"{e.field}: {e.reason}", file=sys.stderr)
        print(f"{scenario}: {len(errors)} problem(s)", file=sys.stderr)
        raise click.exceptions.Exit(EXIT_USAGE)
    # Likely mistakes that are not errors: angles in degrees, speeds beyond the
    # envelope, a control law that is unstable about the initial state.
    _warn(Scenario.from_dict(d, name=Path(scenario).stem))
    print(f"{scenario}: OK")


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
    errors = _problems(d)
    if errors:
        raise ScenarioError(errors)
    sc, disp = lc.split(d)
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
        print(
            f"compiling the docking engine for {what}, once per machine (~5-60 s)...",
            file=sys.stderr,
            flush=True,
        )
        t0 = time.perf_counter()
        if not engine.prepare(st, outputs, True):
            raise InputError(
                "CC", "no working C compiler (set CC or DOCKING_CC): runs use the CasADi VM"
            )
        print(f"compiled for {what} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)


@app.command()
@click.option(
    "--phase",
    type=click.Choice(["contact", "maneuver", "latch", "examples", "all"]),
    default="all",
    show_default=True,
    help="Which fragment.",
)
@click.option("--standalone", is_flag=True, help="A complete document (article, amsmath).")
@click.option("-o", "--output", type=click.Path(path_type=Path), help="Write to FILE.")
def latex(phase: str, standalone: bool, output: Path | None) -> None:
    """Print the derivation as LaTeX (the fragments emitted into generated/latex)."""
    from docking.io.latex import latex as render

    output = None if output is None or _paths.is_stdout(output) else output
    if output is not None:
        _paths.check_output_file(output, "--output")
    try:
        text = render(phase, standalone=standalone)
    except ValueError as exc:
        raise InputError("--phase", str(exc)) from exc
    if output is None:
        sys.stdout.write(text)
    else:
        _paths.write_text_atomic(output, text)
        print(f"wrote {output}", file=sys.stderr)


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
@_plot_option("Write histograms and scatter plots into DIR.")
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
    if method != "mc":
        _not_compliant(scenario, "linear covariances")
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
    if samples is None and sw.grid_size(scenario) > 1:
        samples = sw.grid_size(scenario)  # the full factorial, one replicate per point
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

        for path in _paths.write_dir(plot, draw):
            print(f"wrote {path}", file=sys.stderr)


@app.command()
@click.argument("scenario")
@click.option(
    "--objective",
    required=True,
    metavar="NAME",
    help="force-l2, torque-l2, peak-force, peak-torque, attitude, latch-impulse or "
    "latch-torque (formulas and units: docking.optimize).",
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
    "--out",
    type=click.Path(path_type=Path),
    metavar="FILE",
    help="Write the optimised scenario (TOML, runnable with docking run).",
)
@_plot_option("Write the baseline and optimised profiles and loads into DIR.")
@_FORMAT
@click.option("--quiet", is_flag=True, help="Do not show the solver's iterations.")
def optimize(
    scenario: str,
    objective: str,
    degree: int,
    limits: tuple[str, ...],
    free_ends: bool,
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
    if not (scenario in _builtin_names() or Path(scenario).exists()):
        _load(scenario)  # the one-line message for a missing file
    _not_compliant(scenario, "optimised profiles")
    res = optimize(
        scenario,
        objective,
        degree=degree,
        limits=parsed or None,
        keep_ends=not free_ends,
        verbose=not quiet,
    )
    sys.stdout.flush()
    print(comparison(res))
    if out is not None:
        _paths.write_text_atomic(out, res.to_toml())
        print(f"wrote {out}", file=sys.stderr)
    if plot is not None:
        for path in _paths.write_dir(plot, lambda d: write_plots(res, d, fmt)):
            print(f"wrote {path}", file=sys.stderr)


def _builtin_names() -> tuple[str, ...]:
    from docking.io.scenario import builtin_names

    return builtin_names()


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

    _not_compliant(scenario, "linear covariances")
    names = [n for n in outputs if columns is None or n in columns]
    result, rows = lc.sweep_lincov(scenario, _present(scenario, names))
    sys.stdout.write("\n" + lc.lincov_table(rows, columns) + "\n")
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    return result


def _present(scenario: str, names) -> list[str]:
    """The sweep outputs the scenario's phases produce."""
    from docking.studies import covariance as lc
    from docking.studies import sensitivities as sn

    sc, _ = lc.split(scenario)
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
@_plot_option("Tornado charts of the variance contributions (needs [dispersions]).")
@_FORMAT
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
    _not_compliant(scenario, "sensitivities")
    nominal, disp = lc.split(_source(scenario))
    if plot is not None and not disp:  # before the (long) table, not after it
        raise InputError("--plot", "tornado charts need a [dispersions] table in the scenario")
    try:
        sn.sensitivity_rtol(nominal, rtol)
    except InputError as exc:
        if exc.field != "rtol":
            raise
        raise InputError("--rtol", exc.reason) from exc
    sens = sn.sensitivity(nominal, keys(outputs), keys(wrt), rtol=rtol)
    if json_out == "-":
        sys.stdout.write(json.dumps(sn.to_dict(sens), allow_nan=False) + "\n")
    else:
        sys.stdout.write(sn.table(sens))
        if json_out is not None:
            _paths.write_text_atomic(json_out, json.dumps(sn.to_dict(sens), indent=1) + "\n")
            print(f"wrote {json_out}", file=sys.stderr)
    if plot is not None:
        result = lc.lincov(_source(scenario), list(sens), rtol=rtol)
        for note in result.notes:
            print(f"note: {note}", file=sys.stderr)
        for path in _paths.write_dir(plot, lambda d: lc.write_tornado(result, d, fmt)):
            print(f"wrote {path}", file=sys.stderr)


def _source(spec: str):
    """A built-in name as it stands, else a path that must exist."""
    from docking.io.scenario import builtin_names

    if spec in builtin_names():
        return spec
    if not Path(spec).exists():
        raise InputError(
            "SCENARIO",
            f"{spec!r} is neither a file nor a built-in scenario "
            f"(built-ins: {', '.join(builtin_names())})",
        )
    return Path(spec)


class Interrupted(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like SIGINT's KeyboardInterrupt."""


def _on_sigterm(signum, frame) -> None:
    raise Interrupted()


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    # one line, no source location: the user did nothing wrong in our files
    print(f"warning: {clip(str(message), 400)}", file=sys.stderr)


def _exit_code(exc: BaseException) -> int:
    exc = _paths.as_input_error(exc)  # a refused write: its path and the reason (exit 2)
    for cls, code, prefix in EXIT_CODES:
        if isinstance(exc, cls):
            print(f"{prefix}: {_one_line(exc)}", file=sys.stderr)
            return code
    print(f"internal error ({type(exc).__name__}): {_one_line(exc)}", file=sys.stderr)
    return EXIT_INTERNAL


def _one_line(exc: BaseException) -> str:
    """The message, bounded (several scenario problems stay one per line)."""
    lines = str(exc).splitlines() or [""]
    return "\n".join(clip(ln, 400) for ln in lines[:50])


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point; returns (and exits with) the exit code."""
    old_term = None
    try:
        old_term = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread (an embedding application): leave it
        pass
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            code = _main(argv)
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    if argv is None:
        # The command is done: its files are written and closed (or discarded),
        # its workers joined (or stopped).  Leave without the interpreter's
        # teardown of numpy, casadi and pyarrow, 30-60 ms of a short command's
        # wall time; and after an interrupt the teardown would join the process
        # pool's manager thread, which can wait forever on the workers just stopped.
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe: nothing more to say
                pass
        os._exit(code)
    return code


def _main(argv: list[str] | None) -> int:
    stdout = sys.stdout
    try:
        # (an interrupt that CasADi made a failure is still an interrupt)
        rv = keeps_interrupts(app.main)(args=argv, prog_name="docking", standalone_mode=False)
        sys.stdout.flush()  # a full disk behind stdout is an error, not a success
        return rv if isinstance(rv, int) else EXIT_OK
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except SystemExit:
        # click handles a closed stdout pipe itself (`docking sweep ... | head`):
        # it wraps sys.stdout and exits 1; for us, as a BrokenPipeError, that is
        # the reader's choice, not our failure
        if sys.stdout is not stdout:
            return EXIT_OK
        raise
    except (click.exceptions.Abort, KeyboardInterrupt):
        # click turns a KeyboardInterrupt into Abort; the sweep has already
        # stopped its workers and removed its temporary file
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except click.exceptions.ClickException as exc:  # usage errors
        exc.show()
        return EXIT_USAGE
    except BrokenPipeError:
        return EXIT_OK
    except Exception as exc:  # noqa: BLE001 - the contract: one line, a code from the table
        return _exit_code(exc)
