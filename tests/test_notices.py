"""Waits say what they are doing (issue 24, item 1): a build announces itself
on stderr before it starts, ``-q`` keeps only warnings, and drawing figures
says so before it starts."""

from __future__ import annotations

import casadi as ca
import pytest

from docking.engine import compiled as cc
from docking.io.cli import main
from docking.model import notices
from tests.conftest import needs_cc


@pytest.fixture()
def empty_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("DOCKING_CACHE_DIR", str(tmp_path / "cache"))
    yield tmp_path / "cache"
    notices.set_verbosity()


def _tiny() -> ca.Function:
    x = ca.SX.sym("x")
    return ca.Function("notice_probe", [x], [2 * x], ["x"], ["y"])


@needs_cc
def test_a_build_is_announced_before_it_starts(empty_cache, capsys):
    order = []

    def make():
        order.append(capsys.readouterr().err)  # what was said before the build began
        return _tiny()

    fn, ok = cc.compile_keyed("notice_probe", ["a"], make)
    assert ok and float(fn(3.0)) == 6.0
    assert order and "docking: compiling the function notice_probe to C" in order[0]
    # warm: loaded from the cache, nothing to say
    cc.compile_keyed("notice_probe", ["a"], make)
    assert "compiling" not in capsys.readouterr().err


@needs_cc
def test_quiet_keeps_only_warnings(empty_cache, capsys):
    notices.set_verbosity(quiet=True)
    cc.compile_keyed("notice_probe", ["quiet"], _tiny)
    assert capsys.readouterr().err == ""
    notices.warn("a fallback")
    assert capsys.readouterr().err == "docking: a fallback\n"


def test_drawing_figures_says_so_first(tmp_path, capsys):
    assert main(["run", "paper-example-1", "--plot", str(tmp_path / "fig")]) == 0
    err = capsys.readouterr().err.splitlines()
    first = next(k for k, line in enumerate(err) if line.startswith("wrote "))
    assert any("drawing the figures into" in line for line in err[:first])
    assert main(["-q", "run", "paper-example-1", "--plot", str(tmp_path / "fig2")]) == 0
    assert "drawing the figures" not in capsys.readouterr().err
