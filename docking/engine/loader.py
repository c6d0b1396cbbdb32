"""The one loader for the generated casadi functions.

Each module in ``docking._generated.casadi`` (the repository's ``generated/``
tree) builds one casadi.SX Function.  Building takes milliseconds, so every
function is built once per process, on first use.  The manifest records the
casadi version the tree was emitted and tested with; a different installed
minor version triggers one clear warning.
"""

from __future__ import annotations

import functools
import importlib
import json
import warnings
from dataclasses import dataclass

import casadi as ca

from docking.io.paths import package_file


@dataclass(frozen=True)
class Generated:
    """A generated function with its port metadata (logical shapes)."""

    function: ca.Function
    inputs: tuple[tuple[str, tuple[int, int], str], ...]
    outputs: tuple[tuple[str, tuple[int, int], str], ...]

    @property
    def name(self) -> str:
        return self.function.name()


@functools.cache
def manifest() -> dict:
    text = package_file("docking._generated", "manifest.json").read_text()
    return json.loads(text)


def _minor(version: str) -> tuple[str, ...]:
    return tuple(version.split(".")[:2])


@functools.cache
def check_casadi_version() -> None:
    built = manifest()["casadi"]
    if _minor(built) != _minor(ca.__version__):
        warnings.warn(
            f"docking: generated functions were emitted and tested with casadi {built}, "
            f"but casadi {ca.__version__} is installed; results may differ. "
            "Install the pinned version (see pyproject.toml) or run `make regenerate-equations`.",
            RuntimeWarning,
            stacklevel=3,
        )


@functools.cache
def ports(name: str) -> Generated:
    """The port metadata of ``name`` without building its function (``function`` is None)."""
    known = manifest()["functions"]
    if name not in known:
        raise KeyError(f"no generated function {name!r}; known: {', '.join(sorted(known))}")
    mod = importlib.import_module(f"docking._generated.casadi.{name}")
    return Generated(None, tuple(mod.INPUTS), tuple(mod.OUTPUTS))


@functools.cache
def load(name: str) -> Generated:
    """The generated function ``name`` (for example ``"contact_prescribed"``)."""
    known = manifest()["functions"]
    if name not in known:
        raise KeyError(f"no generated function {name!r}; known: {', '.join(sorted(known))}")
    check_casadi_version()
    mod = importlib.import_module(f"docking._generated.casadi.{name}")
    return Generated(mod.build(), tuple(mod.INPUTS), tuple(mod.OUTPUTS))
