"""Reading scenario files (issue 25, item 9): only regular files, a UTF-8 BOM
accepted, and a huge array refused before it is parsed."""

from __future__ import annotations

import os
import sys
import time

import pytest

import docking
from docking.io.cli import main
from docking.io.scenario import builtin_path, read_toml


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_a_fifo_is_refused_not_waited_on(tmp_path, capsys):
    fifo = tmp_path / "scenario.toml"
    os.mkfifo(fifo)
    # a blocking open would hang: the check must come first (an alarm guards the test)
    import signal

    def hung(*_):
        raise AssertionError("reading a FIFO blocked")

    old = signal.signal(signal.SIGALRM, hung)
    signal.alarm(10)
    try:
        with pytest.raises(docking.InputError) as err:
            read_toml(fifo)
        assert err.value.field == str(fifo) and "FIFO" in err.value.reason
        assert main(["check", str(fifo)]) == 2
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert "FIFO" in capsys.readouterr().err


@pytest.mark.skipif(sys.platform != "linux", reason="/dev/zero is Linux's")
def test_a_device_is_refused():
    with pytest.raises(docking.InputError) as err:
        read_toml("/dev/zero")
    assert "device" in err.value.reason


def test_a_utf8_bom_is_accepted(tmp_path):
    text = builtin_path("paper-example-1").read_text(encoding="utf-8")
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    assert read_toml(path) == read_toml(builtin_path("paper-example-1"))
    assert main(["check", str(path)]) == 0


def test_a_huge_array_is_refused_before_parsing(tmp_path):
    from docking.io.scenario_files import MAX_ARRAY

    path = tmp_path / "huge.toml"
    n = 3 * MAX_ARRAY
    path.write_text("[main]\nmass = 1.0\ninertia = [" + ",".join(["1.0"] * n) + "]\n")
    t0 = time.process_time()
    with pytest.raises(docking.InputError) as err:
        read_toml(path)
    # (CPU time, not a speed target: parsing these 1.2 MB would take seconds)
    assert time.process_time() - t0 < 0.5
    assert err.value.field == str(path) and "MAX_ARRAY" in err.value.reason
