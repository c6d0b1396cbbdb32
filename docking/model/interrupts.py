"""Interrupts stay interrupts.

CasADi checks for Ctrl-C inside long evaluations (CVODES steps, IPOPT
iterations): Python's SIGINT handler runs there and raises
``KeyboardInterrupt``, which CasADi turns into a ``RuntimeError`` or a failed
status, and the caller then into an ``InputError`` ("needs more than 500,000
integrator steps") or "the solver did not converge".  :func:`keeps_interrupts`
records, around a public function, every SIGINT (and SIGTERM, when a Python
handler takes it, as the command line's does) that arrives, and re-raises
``KeyboardInterrupt`` when one did, whatever became of it inside.
"""

from __future__ import annotations

import functools
import signal
import threading
from collections.abc import Callable
from typing import ParamSpec, TypeVar

P = ParamSpec("P")
R = TypeVar("R")


class _Watch:
    """Installs counting handlers (in the main thread; once when nested)."""

    depth = 0
    seen = 0
    base = 0  #: ``seen`` when the outermost watch began
    old: dict[int, object] = {}

    @classmethod
    def enter(cls) -> int:
        if threading.current_thread() is threading.main_thread():
            if cls.depth == 0:
                cls.base = cls.seen
                cls._install()
            cls.depth += 1
        return cls.seen

    @classmethod
    def exit(cls) -> None:
        if threading.current_thread() is not threading.main_thread() or cls.depth == 0:
            return
        cls.depth -= 1
        if cls.depth == 0:
            for num, handler in cls.old.items():
                try:
                    signal.signal(num, handler)
                except (ValueError, TypeError):
                    pass
            cls.old = {}

    @classmethod
    def _install(cls) -> None:
        cls.old = {}
        for num in (signal.SIGINT, getattr(signal, "SIGTERM", None)):
            if num is None:
                continue
            previous = signal.getsignal(num)
            if not callable(previous):
                continue  # SIG_DFL (the process ends) or SIG_IGN: nothing to record
            try:
                signal.signal(num, functools.partial(cls._handler, previous))
            except ValueError:
                continue
            cls.old[num] = previous

    @classmethod
    def _handler(cls, previous, num, frame) -> None:
        cls.seen += 1
        previous(num, frame)  # raises KeyboardInterrupt: CasADi stops early


def keeps_interrupts(fn: Callable[P, R]) -> Callable[P, R]:
    """``fn`` with every interrupt that arrives during it re-raised as
    ``KeyboardInterrupt``, never an ``InputError`` or a ``RuntimeError``."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        mark = _Watch.enter()
        try:
            result = fn(*args, **kwargs)
        except KeyboardInterrupt:
            raise
        except Exception as exc:
            if _Watch.seen != mark:
                raise KeyboardInterrupt() from exc
            raise
        finally:
            _Watch.exit()
        if _Watch.seen != mark:  # swallowed inside, and a result made anyway
            raise KeyboardInterrupt()
        return result

    return wrapper


def raise_if_interrupted() -> None:
    """Raise ``KeyboardInterrupt`` if an interrupt arrived during the current
    guarded call: for the places that turn a CasADi failure into an error, so
    that they do not first retry or re-run what was interrupted."""
    if _Watch.depth and _Watch.seen != _Watch.base:
        raise KeyboardInterrupt()


__all__ = ["keeps_interrupts", "raise_if_interrupted"]
