"""What CasADi and the solvers it wraps print, kept off the user's stderr.

CasADi writes its own lines (CVODES's "mxstep steps taken before reaching
tout", the inputs of a function whose evaluation failed, "WARNING(...)"
lines) through Python's ``sys.stderr``.  Around an evaluation,
:func:`captured` takes what the current thread writes there, so that a failure
reports one line of ours, with the solver's reason folded in
(:func:`summary`), instead of a dump under it.  Other threads' writes (a
notice, a progress line) pass through untouched.
"""

from __future__ import annotations

import contextlib
import re
import sys
import threading
from collections.abc import Iterator


class _Capture:
    """A ``sys.stderr`` stand-in: the capturing threads' writes go to their
    buffers, everyone else's to the stream it replaced."""

    def __init__(self, stream) -> None:
        self.stream = stream
        self.buffers: dict[int, list[str]] = {}

    def write(self, text: str) -> int:
        buf = self.buffers.get(threading.get_ident())
        if buf is None:
            return self.stream.write(text)
        buf.append(str(text))
        return len(text)

    def flush(self) -> None:
        if threading.get_ident() not in self.buffers:
            self.stream.flush()

    def __getattr__(self, name: str):
        return getattr(self.stream, name)


_LOCK = threading.Lock()
_LAST = threading.local()


@contextlib.contextmanager
def captured() -> Iterator[list[str]]:
    """Collect what this thread writes to ``sys.stderr`` (CasADi's lines)
    inside the block; the list yielded holds the pieces written."""
    me = threading.get_ident()
    _LAST.text = ""
    with _LOCK:
        cap = sys.stderr
        if not isinstance(cap, _Capture):
            cap = _Capture(cap)
            sys.stderr = cap
        outer = cap.buffers.get(me)
        mine: list[str] = []
        cap.buffers[me] = mine
    try:
        yield mine
    finally:
        with _LOCK:
            if outer is None:
                cap.buffers.pop(me, None)
            else:
                cap.buffers[me] = outer
                outer.extend(mine)
            if not cap.buffers and sys.stderr is cap:
                sys.stderr = cap.stream
        _LAST.text = summary(mine)


#: CVODES's own line at its per-call step limit (t in normalised time t/T).
_MXSTEP = re.compile(r"At t = ([^,\s]+), mxstep steps taken before reaching tout\.?")


def last(T: float | None = None) -> str:
    """:func:`summary` of the latest :func:`captured` block of this thread
    ("" if it printed nothing), taken (a later failure does not report it
    again): for the error that reports its failure.  With the maneuver's
    duration ``T``, CVODES's step-limit line is said in the scenario's terms
    (the time reached, in seconds)."""
    text, _LAST.text = getattr(_LAST, "text", ""), ""
    if T is None:
        return text

    def said(m: re.Match) -> str:
        try:
            return f"CVODES used up the step budget at t = {float(m.group(1)) * T:.6g} s"
        except ValueError:
            return "CVODES used up the step budget"

    return _MXSTEP.sub(said, text)


_NOISE = re.compile(r"^(Function \S+ \(0x[0-9a-f]+\)|Input \d+ \(|Output \d+ \()")


def summary(pieces: list[str], limit: int = 200) -> str:
    """The solver's own reason in what :func:`captured` collected, as one
    short line ("" if there is none): the dumps of inputs are dropped and
    whitespace folded."""
    lines = [ln.strip() for ln in "".join(pieces).splitlines()]
    kept = [ln for ln in lines if ln and not _NOISE.match(ln)]
    seen: list[str] = []
    for ln in kept:
        if ln not in seen:
            seen.append(ln)
    text = " ".join(" ".join(seen).split())
    return text if len(text) <= limit else text[: limit - 3].rstrip() + "..."


__all__ = ["captured", "last", "summary"]
