"""The ``docking`` command group and what its commands share: the options
``--format`` and ``--plot``, and how a SCENARIO argument is read and checked
(:mod:`docking.io.cli` holds the commands of one docking and the entry point,
:mod:`docking.io.cli_studies` those that compile, sweep, differentiate or
optimise)."""

from __future__ import annotations

from pathlib import Path

import click

from docking.model.validate import InputError
from docking.version import VERSION

#: ``--format`` of every command that draws figures.
FORMAT = click.option(
    "--format",
    "fmt",
    type=click.Choice(["png", "svg"]),
    default="png",
    show_default=True,
    help="Figure format.",
)


def plot_option(help_: str):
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


def problems(d) -> list[InputError]:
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


def load(spec: str):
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
    errors = problems(d)
    if errors:
        raise ScenarioError(errors)
    return Scenario.from_dict(d, name=path.stem)


def not_compliant(spec: str, what: str) -> None:
    """Refuse a compliant contact where the study needs the differentiable engine."""
    if load(spec).contact.model == "compliant":
        raise InputError(
            "contact.model",
            f"{what} of a compliant contact are not implemented (the engine's derivatives "
            "cover the impulsive contact models); use docking sweep (Monte Carlo) instead",
        )


def builtin_names_() -> tuple[str, ...]:
    from docking.io.scenario import builtin_names

    return builtin_names()


def source(spec: str):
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
