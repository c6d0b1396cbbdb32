"""Where a sweep's chunks run: in this process, a local pool of processes or
an existing Dask cluster; and what the parent does meanwhile (chunks taken in
sample order, progress, interrupts held until a safe point).

Nothing here knows what a chunk computes: ``task(spec, start, stop)`` is a
module-level function (picklable by name) returning a dict of record columns,
so the records do not depend on where or in which order the chunks ran.
"""

from __future__ import annotations

import math
import os
import sys
import time
from typing import Any

import numpy as np

from docking.model.validate import InputError, short

#: Local pool size limit, as a multiple of the core count.
MAX_WORKERS_PER_CORE = 4


def chunks(samples: int, chunk: int) -> list[tuple[int, int]]:
    return [(a, min(a + chunk, samples)) for a in range(0, samples, chunk)]


def guided_chunks(samples: int, workers: int) -> list[tuple[int, int]]:
    """Tasks of a quarter of what is left per worker (128 ... 2,000 samples):
    large while much is left (a task costs about a millisecond besides its
    dockings), small at the end, so the workers finish nearly together."""
    parts, a = [], 0
    while a < samples:
        size = max(128, min(2000, math.ceil((samples - a) / (4 * workers))))
        parts.append((a, min(samples, a + size)))
        a = parts[-1][1]
    return parts


def cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def check_workers(workers: Any) -> int:
    """Validate a local pool size: refused above 4x the cores, warned above the cores."""
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise InputError("--workers", f"must be an integer >= 1, got {short(workers)}")
    n = cores()
    if workers > MAX_WORKERS_PER_CORE * n:
        raise InputError(
            "--workers",
            f"{workers} processes on {n} core(s) would only thrash (at most "
            f"{MAX_WORKERS_PER_CORE * n}, {MAX_WORKERS_PER_CORE}x the cores; best: {n})",
        )
    if workers > n:
        import warnings

        warnings.warn(
            f"--workers {workers} is more than the {n} core(s): expect it to be slower, not faster",
            RuntimeWarning,
            stacklevel=3,
        )
    return int(workers)


_SCHEMES = ("tcp", "tls", "ws", "wss", "inproc", "ucx")


def check_scheduler(address: Any) -> str:
    """A Dask scheduler address: ``scheme://host:port`` (no spaces)."""
    import re

    if not isinstance(address, str) or not re.fullmatch(
        rf"(?:{'|'.join(_SCHEMES)})://[^\s/]+/?", address
    ):
        raise InputError(
            "--scheduler",
            f"expected a Dask scheduler address such as tcp://host:8786, got {short(address)}",
        )
    return address


class Sink:
    """Takes chunks in completion order; writes and keeps them in sample order.

    ``kept(name)``: whether a column is kept in memory for every sample
    (``None``: all are); when some are not, every column of the first
    ``preview`` samples is kept as well (:attr:`preview`)."""

    def __init__(self, parts, writer, kept, bar, workers: int | None, preview: int):
        self.starts = [a for a, _ in parts]
        self.total = parts[-1][1]
        self.next = 0
        self.pending: dict[int, tuple[int, dict]] = {}
        self.writer = writer
        self.kept = kept
        self.bar = bar
        self.workers = workers
        self.columns: dict[str, np.ndarray] = {}
        self.preview: dict[str, np.ndarray] | None = None
        self.preview_n = min(preview, self.total)
        self.filled = 0
        self.names: list[str] | None = None
        self.t0 = time.perf_counter()
        self.done = 0

    @property
    def backlog(self) -> int:
        """Chunks done but not yet written (they wait for an earlier one)."""
        return len(self.pending)

    def add(self, a: int, b: int, rec: dict) -> None:
        if self.done == 0:  # before anything is written
            self._estimate(b - a)
        self.pending[a] = (b, rec)
        while self.next < len(self.starts) and self.starts[self.next] in self.pending:
            _, r = self.pending.pop(self.starts[self.next])
            self.next += 1
            self._take(r)
        self.done += b - a
        self.bar.update(b - a)

    def _estimate(self, n: int) -> None:
        dt = time.perf_counter() - self.t0
        if self.workers:  # chunks run `workers` at a time
            est = dt * math.ceil(self.total / n / self.workers)
        else:
            est = dt * self.total / n
        if est > 5:
            self.bar.note(
                f"first chunk of {n} samples took {dt:.1f} s: the sweep of {self.total} "
                f"samples should take about {duration(est)}"
            )

    def _take(self, rec: dict) -> None:
        if self.names is None:
            # preallocated, filled in sample order: no concatenation copy at the end
            self.names = list(rec)
            kept = self.names if self.kept is None else [k for k in self.names if self.kept(k)]
            self.columns = {k: np.empty(self.total, dtype=rec[k].dtype) for k in kept}
            if self.kept is not None:
                n = self.preview_n
                self.preview = {k: np.empty(n, dtype=rec[k].dtype) for k in self.names}
        if self.writer is not None:
            self.writer.write(rec)
        a = self.filled
        b = a + len(rec["sample"])
        for k, col in self.columns.items():
            col[a:b] = rec[k]
        if self.preview is not None and a < self.preview_n:
            m = min(b, self.preview_n) - a
            for k, col in self.preview.items():
                col[a : a + m] = rec[k][:m]
        self.filled = b

    def finished(self) -> None:
        """Check that every chunk arrived and was taken, in order."""
        assert not self.pending and self.next == len(self.starts) and self.filled == self.total


def duration(seconds: float) -> str:
    """A duration for people: seconds, minutes or hours."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


class Progress:
    """The progress bar (tqdm when installed, else a line now and then) and notes.

    The bar (and the import of tqdm) starts with :meth:`start`, called once
    the workers run: until then the parent has better use for the CPU."""

    def __init__(self, total: int, enabled: bool):
        self.enabled = enabled
        self.total = total
        self.done = 0
        self.last = 0.0
        self.shown = -1  # the count of the last plain line
        self.bar = None
        self.started = False

    def start(self) -> None:
        if self.started:
            return
        self.started = True
        if self.enabled:
            try:
                from tqdm import tqdm
            except ImportError:  # the [sweep] extra is not installed: plain lines
                self.bar = None
            else:
                self.bar = tqdm(
                    total=self.total,
                    initial=self.done,
                    unit="sim",
                    file=sys.stderr,
                    dynamic_ncols=True,
                    mininterval=0.2,
                )

    def update(self, k: int) -> None:
        self.start()
        self.done += k
        if self.bar is not None:
            self.bar.update(k)
        elif self.enabled and time.perf_counter() - self.last > 5:
            self._line()

    def _line(self) -> None:
        self.last = time.perf_counter()
        self.shown = self.done
        print(f"{self.done}/{self.total} samples", file=sys.stderr)

    def note(self, text: str) -> None:
        if not self.enabled:
            return
        self.start()
        if self.bar is not None:
            self.bar.write(text, file=sys.stderr)
        else:
            print(text, file=sys.stderr)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        elif self.enabled and self.started and self.shown != self.done:
            self._line()  # plain lines end with the final count, as the bar does


def progress(total: int, enabled: bool) -> Progress:
    """The progress bar of a sweep of ``total`` samples (silent unless ``enabled``)."""
    return Progress(total, enabled)


def _worker_init(parent: int | None = None) -> None:
    import signal

    # The parent handles interrupts (and stops the workers): a Ctrl-C sent to
    # the whole process group must not print a traceback from every worker.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A forked worker inherits the parent's handlers (the CLI turns SIGTERM
    # into KeyboardInterrupt): the parent's terminate() must end it.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if parent is not None:
        die_with(parent)


def die_with(parent: int) -> None:
    """End this process when ``parent`` dies, even by SIGKILL (which no
    handler sees): ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` on Linux, else a
    thread that watches the parent id.  A worker orphaned by a killed sweep
    would otherwise compute on, holding its memory, for the rest of its queue."""
    import signal

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            PR_SET_PDEATHSIG = 1
            if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0:
                if os.getppid() != parent:  # it died before the prctl
                    os._exit(1)
                return
        except (OSError, AttributeError):
            pass
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="docking-parent-watch", daemon=True).start()


def _reraise(exc: BaseException, a: int, b: int):
    """A chunk's error in the parent: user errors keep their field and gain the samples."""
    if isinstance(exc, InputError):
        if "sample" in exc.reason or hasattr(exc, "errors"):
            raise exc
        raise InputError(exc.field, f"{exc.reason} (in samples {a}-{b - 1})") from exc
    raise exc


def _stop_pool(ex) -> None:
    """Cancel the queued chunks and stop the workers now (not after the queue)."""
    # ProcessPoolExecutor has no public terminate before Python 3.14; shutdown
    # forgets the processes, so take them first.
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=2)
        if p.is_alive():
            p.kill()
            p.join(timeout=1)


def run_pool(task, spec, parts, workers, sink: Sink) -> None:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    # fork on Linux: a worker starts as a copy of this process, with docking
    # imported and the compiled engine loaded (spawn imports and loads both
    # again in every worker, a third of a second each on 2 cores); elsewhere
    # (macOS frameworks are not fork-safe) spawn
    ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    ex = ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_worker_init, initargs=(os.getpid(),)
    )
    # A bounded window of submitted chunks: memory (chunks done but waiting for
    # an earlier one to be written) stays bounded, and an interrupt has little
    # queued work to cancel.
    window = 2 * workers
    todo = list(parts)
    running: dict = {}
    signals = DeferredSignals()
    try:
        with signals:
            while todo or running:
                while todo and len(running) + sink.backlog < window:
                    a, b = todo.pop(0)
                    running[ex.submit(task, spec, a, b)] = (a, b)
                sink.bar.start()  # the workers run (forked at the first submit)
                done, _ = wait(running, timeout=_SIGNAL_POLL, return_when=FIRST_COMPLETED)
                signals.deliver()
                _take_done(done, running, sink, BrokenProcessPool)
    except BaseException:
        _stop_pool(ex)
        raise
    ex.shutdown(wait=True)


#: How often (s) the parent of a pool looks for a deferred interrupt.
_SIGNAL_POLL = 0.1


class DeferredSignals:
    """SIGINT and SIGTERM held back while the pool loop runs, and delivered
    (:meth:`deliver`) between its steps: an interrupt raised inside
    ``ProcessPoolExecutor.submit`` or ``concurrent.futures.wait`` can leave
    one of their locks held, and stopping the pool then waits on it forever.
    Delivered means re-raised through the handler that was there before (the
    CLI's, or Python's KeyboardInterrupt), so the caller sees what it would
    have.  Outside the main thread (no handlers there) it does nothing."""

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self) -> None:
        self.pending: list[int] = []
        self.old: dict[int, object] = {}

    def __enter__(self) -> DeferredSignals:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            for name in self.SIGNALS:
                num = getattr(signal, name)
                self.old[num] = signal.signal(num, self._hold)
        return self

    def _hold(self, signum, frame) -> None:
        self.pending.append(signum)

    def _restore(self) -> None:
        import signal

        for num, handler in self.old.items():
            signal.signal(num, handler)
        self.old = {}

    def deliver(self) -> None:
        if self.pending:
            import signal

            self._restore()
            signal.raise_signal(self.pending[0])

    def __exit__(self, *exc) -> None:
        self._restore()


def _take_done(done, running: dict, sink: Sink, broken: type) -> None:
    """Hand the finished chunks to the sink, in sample order."""
    for f in sorted(done, key=lambda f: running[f][0]):
        a, b = running.pop(f)
        try:
            rec = f.result()
        except broken as exc:
            raise RuntimeError(
                f"a sweep worker died while computing samples {a}-{b - 1} "
                "(killed, or out of memory)"
            ) from exc
        except Exception as exc:  # noqa: BLE001 - re-raised with the samples
            _reraise(exc, a, b)
        sink.add(a, b, rec)


def run_dask(task, spec, parts, address, sink: Sink) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise InputError(
            "--scheduler",
            "needs dask.distributed: pip install 'docking-dynamics[sweep]'",
        ) from exc
    try:
        client = Client(address, timeout="10s")
    except (OSError, ValueError, TypeError) as exc:
        raise InputError("--scheduler", f"cannot connect to {address}: {short(exc, 200)}") from exc
    futs = []
    try:
        futs = [client.submit(task, spec, a, b, pure=False) for a, b in parts]
        where = {f.key: p for f, p in zip(futs, parts, strict=True)}
        for f in as_completed(futs):
            a, b = where[f.key]
            try:
                rec = f.result()
            except Exception as exc:  # noqa: BLE001 - re-raised with the samples
                _reraise(exc, a, b)
            sink.add(a, b, rec)
    except BaseException:
        if futs:
            client.cancel(futs)
        raise
    finally:
        client.close()


__all__ = [
    "MAX_WORKERS_PER_CORE",
    "DeferredSignals",
    "Progress",
    "Sink",
    "check_scheduler",
    "check_workers",
    "chunks",
    "cores",
    "duration",
    "guided_chunks",
    "progress",
    "run_dask",
    "run_pool",
]
