"""Scenario files: the built-in scenarios and bounded TOML reading.

:func:`read_toml` reads at most :data:`MAX_FILE_BYTES` and refuses nesting
deeper than :data:`MAX_DEPTH`; every problem is an :class:`~docking.InputError`
naming the file.  The scenario itself is built by :mod:`docking.io.scenario`.
"""

from __future__ import annotations

import functools
import stat
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from docking.io.paths import package_file
from docking.model import validate as v

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

InputError = v.InputError

#: Built-in scenarios: name -> one-line description.
BUILTINS: dict[str, str] = {
    "paper-example-1": (
        "Paper Example 1 (Figs. 4-5): identical vehicles side by side, drawn together at "
        "0.1 m/s; no relative rotation"
    ),
    "paper-example-2": (
        "Paper Example 2 (Figs. 6-7): front-to-back, m misaligned by 10 deg and rotated into "
        "alignment at 0.02 rad/s about the held contact point"
    ),
    "idss-3d": (
        "Realistic 3-D capture inside the IDSS envelope: non-principal inertias, 4 deg "
        "misalignment, 0.08 m/s closing, 0.04 m/s lateral, 0.2 deg/s rates; minimum-jerk "
        "retraction and alignment"
    ),
    "torque-free-capture": (
        "Torque-free contact (appendix) then a maneuver from the contact's rates: the "
        "idss-3d vehicles, a pivoting capture ring, from-contact profiles, port loads and limits"
    ),
    "impact-bounce": (
        "A point impact (restitution 0.4, friction 0.3): the idss-3d vehicles meet on a "
        "tilted petal, slip, stick and bounce apart; no maneuver"
    ),
    "probe-drogue": (
        "Compliant contact (issue 22): a 7 t vehicle's probe bumps in a 20 t station's 30 deg "
        "drogue (k = 2e5 N/m, e = 0.5, mu = 0.1) until captured, then retracts and latches"
    ),
    "soft-capture": (
        "idss-3d with the mechanism as an impedance (a soft-capture ring: 5e3 N/m, "
        "2e4 N m/rad, damping ratio 0.7) tracking the retraction; tracking error, latch "
        "misalignment"
    ),
}


#: Largest scenario file read, in bytes (a scenario is a few kB; anything near
#: this is not one, and /dev/zero or a huge file must not be read to the end).
MAX_FILE_BYTES = 16 * 2**20

#: Deepest nesting of tables and arrays in a scenario (the schema needs 4).
MAX_DEPTH = 32

#: Most array elements in one scenario file, counted by their separators before
#: the file is parsed (TOML parsing takes ~7 s a million elements): the largest
#: scenario key is a 10,000-point grid of 3-vectors; a bigger file is refused in
#: well under a second instead of after a minute.
MAX_ARRAY = 100_000


def _depth_problem(d: Any) -> str | None:
    """The dotted key of the first value nested deeper than MAX_DEPTH, else None."""
    stack: list[tuple[Any, int, str]] = [(d, 0, "")]
    while stack:
        x, depth, key = stack.pop()
        if depth > MAX_DEPTH:
            return key or "(top level)"
        if isinstance(x, Mapping):
            stack.extend((val, depth + 1, f"{key}.{k}" if key else str(k)) for k, val in x.items())
        elif isinstance(x, (list, tuple)):
            stack.extend((val, depth + 1, f"{key}[{j}]") for j, val in enumerate(x))
    return None


def parse_toml(text: str, source: str) -> dict:
    """TOML text -> dict, with the depth limit; errors name ``source``."""
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, f"not valid TOML: {v.clip(str(exc), 200)}") from exc
    except RecursionError as exc:
        raise InputError(
            source, f"arrays or inline tables nested too deeply (limit {MAX_DEPTH})"
        ) from exc
    where = _depth_problem(d)
    if where is not None:
        raise InputError(source, f"nested deeper than {MAX_DEPTH} levels (at {v.clip(where, 60)})")
    return d


def read_toml(path: str | Path) -> dict:
    """The raw dict of a TOML scenario file.

    Bounded: only a regular file is opened (a FIFO or a device is refused), at
    most :data:`MAX_FILE_BYTES` are read, at most :data:`MAX_ARRAY` array
    elements are parsed and nesting is limited to :data:`MAX_DEPTH`; a UTF-8
    byte-order mark is skipped.  Every problem (missing, a directory, not a
    regular file, unreadable, not UTF-8, too large, too deep, bad syntax) is an
    :class:`InputError` naming the file.
    """
    p = Path(path)
    src = str(p)
    try:
        # only a regular file: opening a FIFO would block for ever, a device read without end
        mode = p.stat().st_mode
        if not stat.S_ISREG(mode) and not stat.S_ISDIR(mode):
            what = (
                "a FIFO"
                if stat.S_ISFIFO(mode)
                else "a device"
                if (stat.S_ISCHR(mode) or stat.S_ISBLK(mode))
                else "a socket"
                if stat.S_ISSOCK(mode)
                else "not a regular file"
            )
            raise InputError(src, f"is {what}, not a scenario file (only regular files are read)")
        with p.open("rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError as exc:
        raise InputError(src, "no such scenario file") from exc
    except IsADirectoryError as exc:
        raise InputError(src, "is a directory, not a scenario file") from exc
    except PermissionError as exc:
        raise InputError(src, "cannot read the scenario file: permission denied") from exc
    except OSError as exc:
        raise InputError(src, f"cannot read the scenario file: {exc.strerror or exc}") from exc
    if len(data) > MAX_FILE_BYTES:
        raise InputError(
            src, f"larger than {MAX_FILE_BYTES // 2**20} MB: not a scenario file (the limit)"
        )
    separators = data.count(b",")
    if separators >= MAX_ARRAY:
        raise InputError(
            src,
            f"holds {separators:,} list separators: more than the {MAX_ARRAY:,} array "
            "elements a scenario file may have (MAX_ARRAY)",
        )
    if data.startswith(b"\xef\xbb\xbf"):  # a UTF-8 byte-order mark (some Windows editors)
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(
            src, f"not a UTF-8 text file (invalid byte at offset {exc.start}): is it binary?"
        ) from exc
    return parse_toml(text, src)


def builtin_names() -> tuple[str, ...]:
    """Names of the built-in scenarios."""
    return tuple(BUILTINS)


def builtin_description(name: str) -> str:
    _check_builtin(name)
    return BUILTINS[name]


def _check_builtin(name: str) -> None:
    if name not in BUILTINS:
        raise InputError(
            "scenario", f"no built-in scenario {v.short(name)}; known: {', '.join(BUILTINS)}"
        )


@functools.cache
def _builtin_text(name: str) -> str:
    return package_file("docking", "scenarios", f"{name}.toml").read_text()


def builtin_dict(name: str) -> dict:
    """The raw dict of a built-in scenario (a fresh copy each call)."""
    _check_builtin(name)
    return parse_toml(_builtin_text(name), name)


def builtin_path(name: str) -> Path:
    """Path of a built-in scenario's TOML file."""
    _check_builtin(name)
    return Path(str(package_file("docking", "scenarios", f"{name}.toml")))
