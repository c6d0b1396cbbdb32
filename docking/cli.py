"""The ``docking`` command line (also ``python -m docking``).

Exit codes: 0 success; 2 usage or scenario error (message on stderr, no
traceback); 1 internal failure.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click
import numpy as np

from docking._validate import InputError

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE = 0, 1, 2


@click.group(
    name="docking",
    context_settings={"help_option_names": ["-h", "--help"]},
)
def app() -> None:
    """Rigid-body spacecraft docking dynamics (Grubin): initial contact,
    continuous maneuver and latching, from a TOML scenario.

    SI units; every vector is in main axes at the instant concerned.
    Exit codes: 0 success, 2 usage or scenario error, 1 internal failure.
    """


def _load(spec: str):
    """A built-in scenario name or a TOML path."""
    from docking.scenario import builtin, builtin_names, load_scenario

    if spec in builtin_names():
        return builtin(spec)
    path = Path(spec)
    if not path.exists():
        raise InputError(
            "SCENARIO",
            f"{spec!r} is neither a file nor a built-in scenario "
            f"(built-ins: {', '.join(builtin_names())})",
        )
    return load_scenario(path)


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
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["png", "svg"]),
    default="png",
    show_default=True,
    help="Figure format.",
)
def run(scenario: str, json_out: str | None, plot: Path | None, fmt: str) -> None:
    """Run SCENARIO (a TOML file or a built-in name): contact, maneuver and
    latch; print a summary table."""
    from docking.simulate import simulate
    from docking.summary import summary

    sc = _load(scenario)
    res = simulate(sc)
    d = res.to_dict()
    if json_out == "-":
        sys.stdout.write(json.dumps(d, allow_nan=False) + "\n")
    else:
        sys.stdout.write(summary(res) + "\n")
        if json_out is not None:
            Path(json_out).write_text(json.dumps(d, indent=1, allow_nan=False) + "\n")
            print(f"wrote {json_out}", file=sys.stderr)
    if plot is not None:
        from docking.plots import write_plots

        for path in write_plots(res, plot, fmt):
            print(f"wrote {path}", file=sys.stderr)


@app.command()
def examples() -> None:
    """List the built-in scenarios."""
    from docking.scenario import builtin_description, builtin_names

    names = builtin_names()
    width = max(map(len, names))
    for name in names:
        print(f"{name:<{width}}  {builtin_description(name)}")


@app.command()
@click.argument("name")
def show(name: str) -> None:
    """Print built-in scenario NAME as TOML, to start a new one from."""
    from docking.scenario import builtin_path

    sys.stdout.write(builtin_path(name).read_text())


@app.command()
@click.argument("scenario")
def check(scenario: str) -> None:
    """Validate SCENARIO and report every problem found, one per line."""
    from docking.scenario import Scenario, builtin_dict, builtin_names, read_toml

    d = builtin_dict(scenario) if scenario in builtin_names() else read_toml(scenario)
    errors = Scenario.validate(d)
    if errors:
        for e in errors:
            print(f"{e.field}: {e.reason}", file=sys.stderr)
        print(f"{scenario}: {len(errors)} problem(s)", file=sys.stderr)
        raise click.exceptions.Exit(EXIT_USAGE)
    print(f"{scenario}: OK")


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
    from docking.latex import latex as render

    try:
        text = render(phase, standalone=standalone)
    except ValueError as exc:
        raise InputError("--phase", str(exc)) from exc
    if output is None:
        sys.stdout.write(text)
    else:
        output.write_text(text)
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
@click.option(
    "--plot",
    type=click.Path(path_type=Path),
    metavar="DIR",
    help="Write histograms and scatter plots into DIR.",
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
    method: str = "mc",
) -> None:
    """Monte Carlo sweep of SCENARIO (a TOML file with a [dispersions] table,
    or a built-in name); progress on stderr, percentile table on stdout.
    With --method lincov|both also (or only) the linear covariance of the
    outputs; the Monte Carlo run adds each output's correlations and
    standardised regression coefficients on the dispersed inputs."""
    from docking import sweep as sw

    if out is not None and out.suffix not in (".parquet", ".csv"):
        raise InputError("--out", f"must end in .parquet or .csv, got {out.name!r}")
    if method == "lincov":
        _lincov_report(scenario, sw.OUTPUTS, None)
        return
    if samples is None:
        raise InputError("--samples", "required with --method mc or both")
    res = sw.sweep(
        scenario, samples, seed=seed, workers=workers, scheduler=scheduler, progress=True
    )
    sys.stdout.write(res.summary() + "\n")
    _mc_sensitivity_report(res)
    if method == "both":
        _lincov_report(scenario, res.outputs, res.columns)
    if out is not None:
        sw.write_records(res, out)
        print(f"wrote {out}", file=sys.stderr)
    if plot is not None:
        for path in sw.write_plots(res, plot):
            print(f"wrote {path}", file=sys.stderr)


def _mc_sensitivity_report(res) -> None:
    from docking import covariance as lc

    s = lc.mc_sensitivity(res.columns, res.inputs, res.outputs)
    sys.stdout.write("\n" + lc.mc_sensitivity_table(s) + "\n")


def _lincov_report(scenario: str, outputs, columns) -> None:
    from docking import covariance as lc

    names = [n for n in outputs if columns is None or n in columns]
    result, rows = lc.sweep_lincov(scenario, _present(scenario, names))
    sys.stdout.write("\n" + lc.lincov_table(rows, columns) + "\n")
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)


def _present(scenario: str, names) -> list[str]:
    """The sweep outputs the scenario's phases produce."""
    from docking import covariance as lc
    from docking import sensitivities as sn

    sc, _ = lc.split(scenario)
    have = set(sn.output_keys(sc))
    keep = []
    for n in names:
        key = lc.SWEEP_OUTPUTS.get(n)
        phase_ok = key in have if key else sc.maneuver is not None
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
    "--plot",
    type=click.Path(path_type=Path),
    metavar="DIR",
    help="Tornado charts of the variance contributions (needs [dispersions]).",
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["png", "svg"]),
    default="png",
    show_default=True,
    help="Figure format.",
)
def sensitivity(
    scenario: str,
    outputs: tuple[str, ...],
    wrt: tuple[str, ...],
    json_out: str | None,
    plot: Path | None,
    fmt: str,
) -> None:
    """Exact derivatives (automatic differentiation) of SCENARIO's outputs with
    respect to its inputs: a table per output with units and elasticities."""
    from docking import covariance as lc
    from docking import sensitivities as sn

    def keys(given):
        flat = [k.strip() for g in given for k in g.split(",") if k.strip()]
        return flat or None

    nominal, disp = lc.split(_source(scenario))
    sens = sn.sensitivity(nominal, keys(outputs), keys(wrt))
    if json_out == "-":
        sys.stdout.write(json.dumps(sn.to_dict(sens), allow_nan=False) + "\n")
    else:
        sys.stdout.write(sn.table(sens))
        if json_out is not None:
            Path(json_out).write_text(json.dumps(sn.to_dict(sens), indent=1) + "\n")
            print(f"wrote {json_out}", file=sys.stderr)
    if plot is not None:
        if not disp:
            raise InputError("--plot", "tornado charts need a [dispersions] table in the scenario")
        result = lc.lincov(_source(scenario), list(sens))
        for note in result.notes:
            print(f"note: {note}", file=sys.stderr)
        for path in lc.write_tornado(result, plot, fmt):
            print(f"wrote {path}", file=sys.stderr)


def _source(spec: str):
    """A built-in name as it stands, else a path that must exist."""
    from docking.scenario import builtin_names

    if spec in builtin_names():
        return spec
    if not Path(spec).exists():
        raise InputError(
            "SCENARIO",
            f"{spec!r} is neither a file nor a built-in scenario "
            f"(built-ins: {', '.join(builtin_names())})",
        )
    return Path(spec)


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point; returns (and exits with) the exit code."""
    np.seterr(all="ignore")
    try:
        rv = app.main(args=argv, prog_name="docking", standalone_mode=False)
        code = rv if isinstance(rv, int) else EXIT_OK
    except click.exceptions.Exit as exc:
        code = exc.exit_code
    except click.exceptions.Abort:
        print("aborted", file=sys.stderr)
        code = EXIT_INTERNAL
    except click.exceptions.ClickException as exc:  # usage errors
        exc.show()
        code = EXIT_USAGE
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = EXIT_USAGE
    except BrokenPipeError:
        code = EXIT_OK
    except Exception as exc:  # noqa: BLE001 - the contract is exit code 1, one line
        print(f"internal error ({type(exc).__name__}): {exc}", file=sys.stderr)
        code = EXIT_INTERNAL
    if argv is None:
        sys.exit(code)
    return code
