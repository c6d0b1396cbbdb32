"""What the toolkit says while it works: one ``logging`` logger, ``docking``.

Waits over about a second (a first compile, a long figure set) say what they
are doing at INFO; fallbacks (no C compiler, a damaged library) at WARNING;
details at DEBUG.  Until the application configures logging itself, the
logger writes its lines to the current ``sys.stderr`` as ``docking: ...``
(``docking -q`` keeps only warnings, ``-v`` adds the details; from Python,
``logging.getLogger("docking").setLevel(logging.WARNING)`` silences the
notices).
"""

from __future__ import annotations

import logging
import sys

LOG = logging.getLogger("docking")


class _Stderr(logging.Handler):
    """Writes to ``sys.stderr`` as it is at each line (pytest, a redirected CLI)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            print(f"docking: {record.getMessage()}", file=sys.stderr, flush=True)
        except Exception:  # noqa: BLE001 - a notice must never fail the computation
            self.handleError(record)


if not LOG.handlers:
    LOG.addHandler(_Stderr())
    LOG.setLevel(logging.INFO)
    LOG.propagate = False


def say(text: str) -> None:
    """A notice of what is being done (INFO)."""
    LOG.info(text)


def warn(text: str) -> None:
    """A fallback the user should know of (WARNING)."""
    LOG.warning(text)


def set_verbosity(verbose: int = 0, quiet: bool = False) -> None:
    """``-v`` (DEBUG), ``-q`` (WARNING) or the default (INFO)."""
    LOG.setLevel(logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO)


__all__ = ["LOG", "say", "set_verbosity", "warn"]
