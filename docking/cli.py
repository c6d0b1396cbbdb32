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
    """Print built-in scenario NAME as TOML, to start a new one from (a TOML
    file NAME is validated and printed as the toolkit writes scenarios)."""
    from docking.scenario import Scenario, ScenarioError, builtin_names, builtin_path, read_toml

    if name not in builtin_names() and Path(name).is_file():
        from docking.optimize import dumps_toml

        d = read_toml(name)
        errors = Scenario.validate(d)
        if errors:
            raise ScenarioError(errors)
        sys.stdout.write(dumps_toml(d))
        return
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
@click.option("--samples", "-n", type=int, required=True, help="Number of dispersed dockings.")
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
def sweep(
    scenario: str,
    samples: int,
    seed: int,
    workers: int | None,
    scheduler: str | None,
    out: Path | None,
    plot: Path | None,
) -> None:
    """Monte Carlo sweep of SCENARIO (a TOML file with a [dispersions] table,
    or a built-in name); progress on stderr, percentile table on stdout."""
    from docking import sweep as sw

    if out is not None and out.suffix not in (".parquet", ".csv"):
        raise InputError("--out", f"must end in .parquet or .csv, got {out.name!r}")
    res = sw.sweep(
        scenario, samples, seed=seed, workers=workers, scheduler=scheduler, progress=True
    )
    sys.stdout.write(res.summary() + "\n")
    if out is not None:
        sw.write_records(res, out)
        print(f"wrote {out}", file=sys.stderr)
    if plot is not None:
        for path in sw.write_plots(res, plot):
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
@click.option(
    "--plot",
    type=click.Path(path_type=Path),
    metavar="DIR",
    help="Write the baseline and optimised profiles and loads into DIR.",
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["png", "svg"]),
    default="png",
    show_default=True,
    help="Figure format.",
)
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
    from docking.optimize import comparison, optimize, write_plots

    parsed: dict[str, float] = {}
    for item in limits:
        name, eq, value = item.partition("=")
        try:
            parsed[name.strip()] = float(value)
        except ValueError:
            eq = ""
        if not eq:
            raise InputError("--limit", f"expected NAME=VALUE (e.g. stroke=0.5), got {item!r}")
    if not (scenario in _builtin_names() or Path(scenario).exists()):
        _load(scenario)  # the one-line message for a missing file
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
        res.write(out)
        print(f"wrote {out}", file=sys.stderr)
    if plot is not None:
        for path in write_plots(res, plot, fmt):
            print(f"wrote {path}", file=sys.stderr)


def _builtin_names() -> tuple[str, ...]:
    from docking.scenario import builtin_names

    return builtin_names()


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
