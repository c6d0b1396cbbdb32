"""derive.emit.parallel: forked work comes back complete, in order, with its errors."""

import os

import pytest

from derive.emit import parallel
from derive.emit.parallel import Forked, forked_map

needs_fork = pytest.mark.skipif(parallel.jobs() < 2, reason="needs fork and two cores")


def _square_with_pid(k: int) -> tuple[int, int]:
    return k * k, os.getpid()


@needs_fork
def test_forked_map_returns_every_item_in_index_order_whatever_the_start_order():
    out = forked_map(_square_with_pid, 9, order=[8, 0, 7, 1, 6, 2, 5, 3, 4])
    assert [v for v, _ in out] == [k * k for k in range(9)]


@needs_fork
def test_a_failing_item_raises_its_own_exception_in_the_caller():
    def fn(k: int) -> int:
        if k == 3:
            raise ValueError("item 3 is bad")
        return k

    with pytest.raises(ValueError, match="item 3 is bad"):
        forked_map(fn, 6)


def test_one_job_runs_everything_in_the_caller(monkeypatch):
    monkeypatch.setenv("DOCKING_JOBS", "1")
    out = forked_map(_square_with_pid, 4)
    assert out == [(k * k, os.getpid()) for k in range(4)]
    assert Forked(lambda: os.getpid()).result() == os.getpid()


def test_a_bad_job_count_names_the_variable(monkeypatch):
    monkeypatch.setenv("DOCKING_JOBS", "two")
    with pytest.raises(SystemExit, match="DOCKING_JOBS"):
        parallel.jobs()


@needs_fork
def test_a_forked_result_is_computed_in_another_process():
    assert Forked(lambda: os.getpid()).result() != os.getpid()
