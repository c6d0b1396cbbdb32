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
from docking.io.cli_app import FORMAT, app, load, problems
from docking.io.report import LimitExceeded
from docking.model.interrupts import keeps_interrupts
from docking.model.notices import say
from docking.model.validate import InputError, clip

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_LIMIT = 3

#: Exception class -> (exit code, message prefix), most specific first.  A new
#: kind of failure with its own code (a load limit, say) is one more row.
EXIT_CODES: list[tuple[type[BaseException], int, str]] = [
    (InputError, EXIT_USAGE, "error"),
    (LimitExceeded, EXIT_LIMIT, "error"),
]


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
@FORMAT
@click.option(
    "--csv",
    "csv_dir",
    type=click.Path(path_type=Path),
    metavar="DIR",
    help="Write the maneuver time series to DIR/<scenario>-maneuver.csv (header with units).",
)
@click.option(
    "--compare-stiffness",
    "compare",
    metavar="F,F,...",
    help="With --plot and a [maneuver.mechanism]: also draw the prescribed model against "
    "the impedance at these multiples of its stiffness, damping ratio held "
    "(DIR/<scenario>-mechanism-comparison; e.g. 0.1,1,10).",
)
def run(
    scenario: str,
    json_out: str | None,
    plot: Path | None,
    fmt: str,
    csv_dir: Path | None,
    compare: str | None = None,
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
    sc = load(scenario)
    if csv_dir is not None and sc.maneuver is None:
        raise InputError("--csv", "the scenario has no [maneuver]: no time series to write")
    if plot is not None and sc.maneuver is None and sc.contact.model != "compliant":
        raise InputError("--plot", "the scenario has no [maneuver]: no time histories to draw")
    factors = _compare_factors(compare, plot, sc)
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
            if factors:
                from docking.io.mechanism_plots import write_comparison

                say("running the prescribed and scaled impedance maneuvers to compare...")
                paths.append(write_comparison(sc, d, fmt, factors))
            return paths

        say(f"drawing the figures into {plot}...")

        for path in _paths.write_dir(plot, draw):
            print(f"wrote {path}", file=sys.stderr)
    if csv_dir is not None and res.maneuver is None:  # a compliant contact that escaped
        print("no maneuver: the compliant contact escaped; no time series written", file=sys.stderr)
    elif csv_dir is not None:
        (path,) = _paths.write_dir(csv_dir, lambda d: [report.write_csv(res, d)])
        print(f"wrote {path}", file=sys.stderr)
    report.check_limits(res)


def _compare_factors(text: str | None, plot: Path | None, sc) -> tuple[float, ...]:
    """The stiffness factors of ``--compare-stiffness`` (checked before any run)."""
    if text is None:
        return ()
    if plot is None:
        raise InputError("--compare-stiffness", "draws a figure: give --plot DIR too")
    if sc.maneuver is None or sc.maneuver.mechanism is None:
        raise InputError(
            "--compare-stiffness",
            "needs an impedance mechanism ([maneuver.mechanism]) whose stiffness it scales",
        )
    from docking.io.mechanism_plots import check_factors

    try:
        return check_factors(text.split(","), "--compare-stiffness")
    except InputError as exc:
        raise InputError("--compare-stiffness", f"{exc.reason} (e.g. 0.1,1,10)") from exc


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
        errors = problems(d)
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
    errors = problems(d)
    if errors:
        for e in errors:
            print(f"{e.field}: {e.reason}", file=sys.stderr)
        print(f"{scenario}: {len(errors)} problem(s)", file=sys.stderr)
        raise click.exceptions.Exit(EXIT_USAGE)
    # Likely mistakes that are not errors: angles in degrees, speeds beyond the
    # envelope, a control law that is unstable about the initial state.
    _warn(Scenario.from_dict(d, name=Path(scenario).stem))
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


from docking.io import cli_studies  # noqa: E402,F401  (registers compile, sweep, optimize, sensitivity)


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
