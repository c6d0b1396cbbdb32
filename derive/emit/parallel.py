"""Independent pieces of the regeneration in forked worker processes.

The derivations and the sections of the examples fragment do not depend on
each other, and sympy is single-threaded, so on a machine with two cores
``make regenerate-equations`` takes about half the time when they run side by
side.  A worker is a ``fork`` of the calling process: it inherits what the
caller has computed (the example results, sympy's caches) and sends back plain
data -- text, and expressions that are ordinary (evaluated) sympy objects, so
that unpickling rebuilds them unchanged.  Results come back in the order the
work was given, whatever order the workers finish in, so the output does not
depend on the scheduling.

``DOCKING_JOBS=1`` (or a platform without ``fork``, or a caller with other
threads running) runs everything in the calling process, in the same order.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import traceback
from collections.abc import Callable, Sequence
from typing import Any, Generic, TypeVar

T = TypeVar("T")


def jobs() -> int:
    """How many processes may work at once: ``$DOCKING_JOBS``, else the cores
    this process may run on; 1 where ``fork`` is not available."""
    env = os.environ.get("DOCKING_JOBS", "").strip()
    try:
        wanted = max(1, int(env)) if env else None
    except ValueError:
        raise SystemExit(f"DOCKING_JOBS must be an integer >= 1, got {env!r}") from None
    if "fork" not in multiprocessing.get_all_start_methods():
        return 1
    if threading.active_count() > 1:
        # A fork copies only the calling thread: a lock another thread holds
        # (an import, logging) would stay held in the child for ever.
        return 1
    if wanted is not None:
        return wanted
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


class WorkerError(RuntimeError):
    """A worker failed in a way that cannot be re-raised as it was."""


def _run(fn: Callable[[], Any], conn) -> None:
    try:
        value = (True, fn())
    except BaseException as exc:  # noqa: BLE001 -- every failure goes back to the caller
        value = (False, (exc, traceback.format_exc()))
    try:
        conn.send(value)
    except Exception:  # an unpicklable result or exception: send its text
        conn.send((False, (None, traceback.format_exc())))
    finally:
        conn.close()


class Forked(Generic[T]):
    """``fn()`` computed in a forked child while the caller goes on;
    :meth:`result` waits for it (and re-raises what the child raised).  With
    :func:`jobs` 1 it is computed by :meth:`result`, in the caller."""

    def __init__(self, fn: Callable[[], T], parallel: bool | None = None):
        self._fn = fn
        self._proc = None
        self._done: tuple[bool, Any] | None = None
        if parallel if parallel is not None else jobs() > 1:
            ctx = multiprocessing.get_context("fork")
            self._conn, child = ctx.Pipe(duplex=False)
            self._proc = ctx.Process(target=_run, args=(fn, child))
            self._proc.start()
            child.close()

    def cancel(self) -> None:
        """Stop the child (its result is no longer wanted)."""
        if self._proc is not None and self._done is None:
            self._proc.terminate()
            self._proc.join()
            self._conn.close()
            self._done = (False, (None, "cancelled"))

    def result(self) -> T:
        if self._done is None:
            if self._proc is None:
                self._done = (True, self._fn())
            else:
                try:
                    self._done = self._conn.recv()
                except EOFError:
                    self._done = (False, (None, f"worker exited with code {self._proc.exitcode}"))
                finally:
                    self._conn.close()
                    self._proc.join()
        ok, value = self._done
        if ok:
            return value
        exc, text = value
        if isinstance(exc, BaseException):
            raise exc
        raise WorkerError(f"a regeneration worker failed:\n{text}")


def forked_map(fn: Callable[[int], T], count: int, order: Sequence[int] | None = None) -> list[T]:
    """``[fn(0), ..., fn(count - 1)]``, computed by up to :func:`jobs` forked
    workers (the caller is one of them).

    ``order`` is the order the items are started in (the slowest first
    balances best); the result is in index order either way.  Each worker
    takes the next item not yet started, so an item is computed exactly once.
    """
    order = list(range(count)) if order is None else list(order)
    if sorted(order) != list(range(count)):
        raise ValueError(f"order must be a permutation of range({count}), got {order}")
    n = min(jobs(), count)
    if n <= 1:
        return [fn(k) for k in range(count)]
    ctx = multiprocessing.get_context("fork")
    counter = ctx.Value("i", 0)

    def next_item() -> int | None:
        with counter.get_lock():
            k = counter.value
            counter.value += 1
        return order[k] if k < count else None

    def work() -> dict[int, T]:
        out: dict[int, T] = {}
        while (k := next_item()) is not None:
            out[k] = fn(k)
        return out

    others = [Forked(work, parallel=True) for _ in range(n - 1)]
    results: dict[int, T] = {}
    errors: list[BaseException] = []
    try:
        results.update(work())
    except BaseException as exc:  # noqa: BLE001 -- stop the others, then raise
        with counter.get_lock():
            counter.value = count
        errors.append(exc)
    for f in others:  # every worker is waited for, whatever failed
        try:
            results.update(f.result())
        except BaseException as exc:  # noqa: BLE001
            errors.append(exc)
    if errors:
        raise errors[0]
    return [results[k] for k in range(count)]
