"""derive.emit.parallel: forked work comes back complete, in order, with its errors."""

import os
import threading
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import pytest

from derive.emit import parallel
from derive.emit.parallel import Forked, forked_map

needs_fork = pytest.mark.skipif(parallel.jobs() < 2, reason="needs fork and two cores")


def single_threaded(check) -> None:
    """Run ``check`` in a process with no other thread, as jobs() requires for
    a fork: this one, unless an earlier test in it left a thread running (a
    sweep's Dask offload thread or tqdm monitor, in a pytest-xdist worker);
    then a freshly spawned interpreter."""
    if threading.active_count() == 1:
        check()
        return
    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
        pool.submit(check).result()


def _square_with_pid(k: int) -> tuple[int, int]:
    return k * k, os.getpid()


def _check_order() -> None:
    out = forked_map(_square_with_pid, 9, order=[8, 0, 7, 1, 6, 2, 5, 3, 4])
    assert [v for v, _ in out] == [k * k for k in range(9)]


@needs_fork
def test_forked_map_returns_every_item_in_index_order_whatever_the_start_order():
    single_threaded(_check_order)


def _fail_on_3(k: int) -> int:
    if k == 3:
        raise ValueError("item 3 is bad")
    return k


def _check_failure() -> None:
    with pytest.raises(ValueError, match="item 3 is bad"):
        forked_map(_fail_on_3, 6)


@needs_fork
def test_a_failing_item_raises_its_own_exception_in_the_caller():
    single_threaded(_check_failure)


def test_one_job_runs_everything_in_the_caller(monkeypatch):
    monkeypatch.setenv("DOCKING_JOBS", "1")
    out = forked_map(_square_with_pid, 4)
    assert out == [(k * k, os.getpid()) for k in range(4)]
    assert Forked(lambda: os.getpid()).result() == os.getpid()


def test_a_bad_job_count_names_the_variable(monkeypatch):
    monkeypatch.setenv("DOCKING_JOBS", "two")
    with pytest.raises(SystemExit, match="DOCKING_JOBS"):
        parallel.jobs()


def _check_forked() -> None:
    assert Forked(lambda: os.getpid()).result() != os.getpid()


@needs_fork
def test_a_forked_result_is_computed_in_another_process():
    single_threaded(_check_forked)
