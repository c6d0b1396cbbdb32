"""A scenario dict written as TOML: the writer behind ``docking show`` and
optimised scenario files (the standard library reads TOML but does not write it).

Top-level tables become sections, a table holding multi-line arrays (or too
long for one line) a sub-section, and lists of tables ``[[...]]``; numbers are written with
``repr``, so ``tomllib.loads(dumps_toml(d)) == d`` for the plain data of a
scenario (finite floats, ints, bools, strings, lists and tables).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping

import numpy as np

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if not math.isfinite(x):
            raise ValueError(f"cannot write a non-finite number {x!r} to a scenario file")
        return repr(x)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        if v and all(isinstance(x, (list, tuple, np.ndarray)) for x in v):
            rows = ",\n".join("    " + _toml_value(x) for x in v)
            return "[\n" + rows + ",\n]"
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to a scenario file")


def _is_tables(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, Mapping) for x in v)


#: An inline table longer than this (``key = { ... }``) is written as a sub-section.
LINE = 100


def _long(k: str, v: Mapping) -> bool:
    """Whether the table ``k = v`` reads better as a ``[section.k]`` of its own:
    it holds multi-line arrays, or its inline form is a long line (the six
    stiffnesses of ``[maneuver.mechanism]``)."""
    text = _toml_value(v)
    return "\n" in text or len(k) + 3 + len(text) > LINE


def dumps_toml(d: Mapping) -> str:
    """A scenario dict as TOML (top-level tables as sections; a table value
    holding multi-line arrays or longer than :data:`LINE` as a sub-section;
    lists of tables as ``[[...]]``).
    ``tomllib.loads`` of the text gives ``d`` back."""
    lines: list[str] = []

    def section(name: str, sec: Mapping, header: str) -> None:
        lines.append(header)
        subs, arrays = [], []
        for k, v in sec.items():
            if _is_tables(v):
                arrays.append((k, v))
            elif isinstance(v, Mapping) and _long(k, v):
                subs.append((k, v))
            else:
                lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        lines.append("")
        for k, v in subs:
            full = f"{name}.{_toml_key(k)}"
            section(full, v, f"[{full}]")
        for k, items in arrays:
            full = f"{name}.{_toml_key(k)}"
            for item in items:
                section(full, item, f"[[{full}]]")

    for k, val in d.items():
        if not isinstance(val, Mapping):
            lines.insert(0, f"{_toml_key(k)} = {_toml_value(val)}")
    for k, val in d.items():
        if isinstance(val, Mapping):
            section(_toml_key(k), val, f"[{_toml_key(k)}]")
    return "\n".join(lines).rstrip("\n") + "\n"


__all__ = ["dumps_toml"]
