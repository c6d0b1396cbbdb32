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
class Port:
    """One port of a generated function, as derive emits it."""

    name: str
    shape: tuple[int, int]  #: logical shape (matrices are flattened row-major)
    description: str
    unit: str  #: SI unit, "1" when dimensionless
    frame: str  #: the axes it is expressed in ("" for a scalar)


@dataclass(frozen=True)
class Generated:
    """A generated function with its port metadata (:class:`Port` records in
    ``in_ports``/``out_ports``; ``inputs``/``outputs`` are their
    ``(name, shape, description)``)."""

    function: ca.Function
    in_ports: tuple[Port, ...]
    out_ports: tuple[Port, ...]

    @property
    def name(self) -> str:
        return self.function.name()

    @property
    def inputs(self) -> tuple[tuple[str, tuple[int, int], str], ...]:
        return tuple((p.name, p.shape, p.description) for p in self.in_ports)

    @property
    def outputs(self) -> tuple[tuple[str, tuple[int, int], str], ...]:
        return tuple((p.name, p.shape, p.description) for p in self.out_ports)

    def port(self, name: str) -> Port:
        """The input or output port ``name`` (inputs first)."""
        for p in (*self.in_ports, *self.out_ports):
            if p.name == name:
                return p
        raise KeyError(f"{self.function_name}: no port {name!r}")

    @property
    def function_name(self) -> str:
        return self.function.name() if self.function is not None else "generated function"


def logical_shape(port_shape: tuple[int, int]) -> tuple[int, ...]:
    """A port's shape as numpy gives it: (1, 1) -> (), (3, 1) -> (3,), (3, 3) -> (3, 3)."""
    if port_shape == (1, 1):
        return ()
    if port_shape[1] == 1:
        return (port_shape[0],)
    return tuple(port_shape)


def _ports(rows) -> tuple[Port, ...]:
    return tuple(Port(*row) for row in rows)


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
    return Generated(None, _ports(mod.INPUTS), _ports(mod.OUTPUTS))


@functools.cache
def load(name: str) -> Generated:
    """The generated function ``name`` (for example ``"contact_prescribed"``)."""
    known = manifest()["functions"]
    if name not in known:
        raise KeyError(f"no generated function {name!r}; known: {', '.join(sorted(known))}")
    check_casadi_version()
    mod = importlib.import_module(f"docking._generated.casadi.{name}")
    return Generated(mod.build(), _ports(mod.INPUTS), _ports(mod.OUTPUTS))
