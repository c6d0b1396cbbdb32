"""Faults that used to crash or destroy (issue 25): a damaged compiled cache,
writes over what is there, interrupts outside the sweep.

Every case runs the product in a child process (``subprocess``), so a fault
that would take a process down (SIGBUS in dlopen, SIGILL in a call) fails the
test instead of the test session.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from docking.io.scenario import Scenario
from tests.conftest import ROOT, needs_cc

#: Compiles the generated ``latch`` and ``contact_prescribed`` functions (and,
#: with LANES=1, the latch lane kernel) through the cache, and checks every
#: compiled output against the CasADi VM's on the same random inputs.
CHILD = textwrap.dedent(
    """
    import os, sys
    import numpy as np
    from docking.engine import compiled as cc, loader

    rng = np.random.default_rng(3)
    for name in ("latch", "contact_prescribed"):
        fn = loader.load(name).function
        args = [rng.uniform(0.5, 1.5, fn.sparsity_in(k).shape) for k in range(fn.n_in())]
        f, ok = cc.compile_function(fn)
        assert ok, name
        for a, b in zip(f(*args), fn(*args)):
            a, b = np.asarray(a), np.asarray(b)
            assert np.isfinite(b).all(), name
            assert np.array_equal(a, b) or np.allclose(a, b, rtol=1e-12, atol=1e-12), name
    if os.environ.get("LANES"):
        kernel = cc.lane_kernel("latch_lanes")
        assert kernel is not None
        assert kernel.sizes_in[0] == 1 and len(kernel.sizes_in) == 11
    print("ok")
    """
)


def _env(cache: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "DOCKING_CACHE_DIR"}
    env.update(DOCKING_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT), **extra)
    return env


def _child(cache: Path, **extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", CHILD],
        env=_env(cache, **extra),
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )


def _libs(cache: Path, name: str) -> Path:
    (lib,) = cache.glob(f"{name}-*.so")
    return lib


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Path:
    """A cache with the two libraries and the lane kernel, built once."""
    cache = tmp_path_factory.mktemp("pristine-cache")
    r = _child(cache, LANES="1")
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
    return cache


def _truncate(lib: Path) -> None:
    os.truncate(lib, lib.stat().st_size // 2)


def _flip(lib: Path) -> None:
    data = bytearray(lib.read_bytes())
    for k in range(200):  # 200 bytes through the code and the data
        data[(k * 7919 + 4096) % len(data)] ^= 0xFF
    lib.write_bytes(bytes(data))


def _swap(a: Path, b: Path) -> None:
    tmp = a.with_name("swap.tmp")
    a.rename(tmp)
    b.rename(a)
    tmp.rename(b)


def _swap_libraries(cache: Path) -> None:
    _swap(_libs(cache, "latch"), _libs(cache, "contact_prescribed"))


def _swap_with_records(cache: Path) -> None:
    a, b = _libs(cache, "latch"), _libs(cache, "contact_prescribed")
    _swap(a, b)
    _swap(a.with_suffix(".ports"), b.with_suffix(".ports"))


#: corruption -> (what it does to the cache, libraries it damages)
MATRIX = {
    "truncated": (lambda c: _truncate(_libs(c, "latch")), 1),
    "bit-flipped": (lambda c: _flip(_libs(c, "contact_prescribed")), 1),
    "empty": (lambda c: os.truncate(_libs(c, "latch"), 0), 1),
    "text": (lambda c: _libs(c, "latch").write_text("not a library\n"), 1),
    "swapped": (_swap_libraries, 2),
    "swapped with records": (_swap_with_records, 2),
    "garbage .ports": (lambda c: _libs(c, "latch").with_suffix(".ports").write_text("12x\0"), 1),
    "missing .ports": (lambda c: _libs(c, "latch").with_suffix(".ports").unlink(), 1),
}


@needs_cc
@pytest.mark.parametrize("case", list(MATRIX))
def test_damaged_library_is_rebuilt_once_and_answers_right(pristine, tmp_path, case):
    cache = tmp_path / "cache"
    shutil.copytree(pristine, cache)
    damage, n_bad = MATRIX[case]
    damage(cache)
    r = _child(cache)
    assert r.returncode == 0, (r.returncode, r.stderr)
    assert r.stdout.strip() == "ok"
    notices = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(notices) == n_bad, r.stderr
    assert all("failed its check" in ln and "rebuilding it once" in ln for ln in notices)
    if case in ("truncated", "swapped with records"):
        again = _child(cache)  # the rebuilt libraries pass their check: silence
        assert again.returncode == 0 and again.stderr == "", again.stderr


@needs_cc
def test_damaged_lane_kernel_is_rebuilt(pristine, tmp_path):
    cache = tmp_path / "cache"
    shutil.copytree(pristine, cache)
    _truncate(_libs(cache, "latch_lanes"))
    r = _child(cache, LANES="1")
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
    assert "latch_lanes-" in r.stderr and "failed its check" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@needs_cc
def test_stale_build_directories_are_cleaned_but_live_ones_kept(pristine, tmp_path):
    cache = tmp_path / "cache"
    shutil.copytree(pristine, cache)
    dead = cache / ".build-dead"  # a killed compile: its lock file, held by nobody
    dead.mkdir()
    (dead / ".lock").touch()
    (dead / "docking_engine-x.c").write_text("int x;\n")
    old = cache / ".build-old"  # no lock file (an older version's build), an hour old
    old.mkdir()
    os.utime(old, (os.path.getmtime(old) - 3600,) * 2)
    os.utime(dead / ".lock", (os.path.getmtime(dead) - 3600,) * 2)
    live = cache / ".build-live"  # a compile in progress: its lock is held
    live.mkdir()
    fd = os.open(live / ".lock", os.O_CREAT | os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        r = _child(cache)
        assert r.returncode == 0, r.stderr
        assert not dead.exists() and not old.exists()
        assert live.is_dir()
    finally:
        os.close(fd)


@needs_cc
def test_concurrent_compiles_of_one_library_both_succeed(tmp_path):
    cache = tmp_path / "cache"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD],
            env=_env(cache),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        for _ in range(2)
    ]
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0 and out.strip() == "ok", err
    assert not list(cache.glob(".build-*"))
    assert len(list(cache.glob("*.so"))) == len(list(cache.glob("*.ports"))) == 2


SWEEP = """
[dispersions]
"main.mass" = { distribution = "uniform", low = 58000, high = 62000 }
"""


@needs_cc
def test_cli_sweep_after_truncating_the_engine_library(tmp_path, compiled_cache):
    """The issue's reproducer: every library truncated to half, then the same
    sweep.  The first run uses the session's cache (whatever it compiles is
    there for the other tests, and what they compiled it loads); the
    truncation and the second run happen in a copy of it."""
    from docking.io.scenario import builtin_path

    spec = tmp_path / "sweep.toml"
    spec.write_text(builtin_path("paper-example-1").read_text() + SWEEP)
    cmd = [sys.executable, "-m", "docking", "sweep", str(spec), "-n", "20", "--workers", "1"]
    first = subprocess.run(cmd, env=_env(compiled_cache), capture_output=True, text=True, cwd=ROOT)
    assert first.returncode == 0, first.stderr
    cache = tmp_path / "cache"
    shutil.copytree(compiled_cache, cache, ignore=shutil.ignore_patterns(".build-*"))
    libs = list(cache.glob("*.so"))
    assert libs
    for lib in libs:
        _truncate(lib)
    second = subprocess.run(cmd, env=_env(cache), capture_output=True, text=True, cwd=ROOT)
    assert second.returncode == 0, (second.returncode, second.stderr)
    assert second.stdout == first.stdout  # the same table: the same numbers
    assert "failed its check" in second.stderr


# --------------------------------------------------------------------------
# Writes that respect what is there
# --------------------------------------------------------------------------


def _docking(*args: str, cwd: Path, stdout=subprocess.PIPE, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "docking", *args],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        cwd=cwd,
        stdout=stdout,
        stderr=subprocess.PIPE,
        text=True,
        timeout=120,
        **kw,
    )


@pytest.fixture
def scenario(tmp_path) -> Path:
    from docking.io.scenario import builtin_path

    p = tmp_path / "s.toml"
    p.write_text(builtin_path("paper-example-1").read_text())
    return p


def test_json_over_the_scenario_is_refused_before_computing(scenario, tmp_path):
    text = scenario.read_text()
    (tmp_path / "alias.toml").symlink_to(scenario.name)
    (tmp_path / "runs.csv").symlink_to(scenario.name)
    for args in (
        ["run", "s.toml", "--json", "s.toml"],
        ["run", "s.toml", "--json", "alias.toml"],  # the same file by another name
        ["sensitivity", "s.toml", "--json", "./s.toml"],
        ["optimize", "s.toml", "--objective", "peak-torque", "--out", "s.toml"],
        ["sweep", "s.toml", "-n", "10", "--out", "runs.csv"],
    ):
        r = _docking(*args, cwd=tmp_path)
        assert r.returncode == 2, (args, r.stderr)
        (line,) = r.stderr.strip().splitlines()
        assert "is the input file" in line and "s.toml" in line, line
        assert scenario.read_text() == text


def test_symlink_fifo_and_stdout_are_written_through(scenario, tmp_path):
    (tmp_path / "real.json").write_text("old\n")
    (tmp_path / "link.json").symlink_to("real.json")
    r = _docking("run", "s.toml", "--json", "link.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "link.json").is_symlink()  # the link stays, its file is new
    import json

    d = json.loads((tmp_path / "real.json").read_text())
    assert d["contact"]["V0"][0] == pytest.approx(0.49666666666666665, rel=1e-12)
    # '-' and /dev/stdout are the same
    a = _docking("run", "s.toml", "--json", "-", cwd=tmp_path)
    b = _docking("run", "s.toml", "--json", "/dev/stdout", cwd=tmp_path)
    assert a.returncode == b.returncode == 0
    assert json.loads(a.stdout) == json.loads(b.stdout) == json.loads(json.dumps(d))
    # a FIFO is written through (to its reader), not replaced by a regular file
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    reader = subprocess.Popen(["cat", str(fifo)], stdout=subprocess.PIPE, text=True)
    r = _docking("run", "s.toml", "--json", "pipe.json", cwd=tmp_path)
    got, _ = reader.communicate(timeout=60)
    assert r.returncode == 0, r.stderr
    assert json.loads(got) == json.loads(a.stdout)
    assert fifo.is_fifo()
    assert not [p.name for p in tmp_path.iterdir() if p.name.endswith(".part")]


def test_device_node_is_written_through_not_replaced(scenario, tmp_path):
    import stat

    dev = tmp_path / "null"
    try:
        os.mknod(dev, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("mknod needs privileges (CAP_MKNOD): tested with a FIFO instead")
    r = _docking("run", "s.toml", "--json", "null", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert stat.S_ISCHR(dev.lstat().st_mode)  # still /dev/null's device, not a 133 kB file
    assert not list(tmp_path.glob(".*part"))


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full on this system")
def test_full_device_on_stdout_or_json_is_exit_2_naming_it(scenario, tmp_path):
    with open("/dev/full", "w") as full:
        r = _docking("run", "s.toml", cwd=tmp_path, stdout=full)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == "error: 'standard output': cannot write: No space left on device"
    r = _docking("run", "s.toml", "--json", "/dev/full", cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1] == (
        "error: '/dev/full': cannot write: No space left on device"
    )


def test_full_disk_while_plotting_leaves_no_figure_and_no_directory(
    scenario, tmp_path, monkeypatch, capsys
):
    """ENOSPC at the second figure: exit 2 naming the directory, nothing left."""
    import errno

    import matplotlib.figure

    from docking.io import cli

    real = matplotlib.figure.Figure.savefig
    calls = []

    def savefig(self, path, *a, **kw):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(self, path, *a, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    plots = tmp_path / "figs"
    code = cli.main(["run", str(scenario), "--plot", str(plots)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"error: '{plots}': cannot write: No space left on device" in err
    assert not plots.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
    # into an existing directory: its earlier content stays, nothing is added
    plots.mkdir()
    (plots / "mine.txt").write_text("keep\n")
    calls.clear()
    assert cli.main(["run", str(scenario), "--plot", str(plots)]) == 2
    assert sorted(p.name for p in plots.iterdir()) == ["mine.txt"]


def test_dead_writers_partial_file_is_removed_on_the_next_write(scenario, tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    part = tmp_path / f".out.json.{dead.pid}-abc123.part"
    part.write_text("half")
    live = tmp_path / f".out.json.{os.getpid()}-def456.part"  # a live writer's: kept
    live.write_text("half")
    r = _docking("run", "s.toml", "--json", "out.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert not part.exists() and live.exists()
    assert (tmp_path / "out.json").stat().st_size > 1000


# --------------------------------------------------------------------------
# Interrupts are interrupts everywhere
# --------------------------------------------------------------------------

needs_proc = pytest.mark.skipif(
    not Path("/proc/self/stat").exists(), reason="needs /proc (Linux) to see a child's CPU time"
)


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _signal_when(proc: subprocess.Popen, cpu: float, sig: int) -> None:
    """Send ``sig`` once ``proc`` has used ``cpu`` seconds (whatever the load)."""
    import time

    while proc.poll() is None and _cpu_seconds(proc.pid) < cpu:
        time.sleep(0.05)
    assert proc.poll() is None, "the child finished before the signal"
    proc.send_signal(sig)


def _long_cvodes(tmp_path: Path, duration: str) -> Path:
    """idss-3d with CVODES: T = 1e7 s runs for tens of seconds into its step
    limit (an InputError without an interrupt), T = 60 s in a moment."""
    from docking.io.scenario import builtin_path

    text = builtin_path("idss-3d").read_text()
    text = text.replace("duration = 60.0", f"duration = {duration}")
    text = text.replace("samples = 201", 'samples = 201\nmethod = "cvodes"')
    p = tmp_path / f"cvodes-{duration}.toml"
    p.write_text(text)
    return p


#: Warms the engine up on the short scenario (its graph is the long one's),
#: says "ready", then runs the long one: the interrupt lands inside CVODES.
API_CHILD = textwrap.dedent(
    """
    import sys
    import docking
    fn = {"simulate": docking.simulate, "sensitivity": docking.sensitivity}[sys.argv[1]]
    def call(path):
        if sys.argv[1] == "sensitivity":
            return fn(path, ["maneuver.Omega_T"], ["rendezvous.velocity"])
        return fn(path)
    call(sys.argv[2])
    print("ready", flush=True)
    try:
        call(sys.argv[3])
    except KeyboardInterrupt:
        print("KeyboardInterrupt", flush=True)
        import resource
        ru = resource.getrusage(resource.RUSAGE_SELF)
        print(ru.ru_utime + ru.ru_stime, file=sys.stderr, flush=True)
    except BaseException as exc:
        print(type(exc).__name__, exc, flush=True)
    else:
        print("finished", flush=True)
    """
)


@needs_proc
@pytest.mark.parametrize("function", ["simulate", "sensitivity"])
def test_ctrl_c_inside_cvodes_raises_keyboard_interrupt_from_python(tmp_path, function):
    import signal

    short, long = _long_cvodes(tmp_path, "60.0"), _long_cvodes(tmp_path, "1.0e7")
    proc = subprocess.Popen(
        [sys.executable, "-c", API_CHILD, function, str(short), str(long)],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
        start = _cpu_seconds(proc.pid)
        _signal_when(proc, start + 1.0, signal.SIGINT)  # a second into the integration
        t0 = _cpu_seconds(proc.pid)
        out, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert out.strip() == "KeyboardInterrupt", (out, err)
    # CasADi stopped at the interrupt, and nothing re-ran the integration
    # (to name a failure) afterwards: no more than a second of CPU (the
    # uninterrupted run takes tens of seconds)
    assert float(err.strip().splitlines()[-1]) - t0 < 5.0, err


@needs_proc
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_cli_run_interrupted_exits_130_and_writes_nothing(tmp_path, sig):
    import signal

    long = _long_cvodes(tmp_path, "1.0e7")
    proc = subprocess.Popen(
        [sys.executable, "-m", "docking", "run", long.name, "--json", "out.json"],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    try:
        _signal_when(proc, 2.5, getattr(signal, sig))  # building the graph, or integrating
        out, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "interrupted"
    assert sorted(p.name for p in tmp_path.iterdir()) == [long.name]


@needs_cc
@needs_proc
def test_cli_sweep_interrupted_during_its_first_compile(tmp_path):
    """SIGINT while the C compiler runs: exit 130, no library, no build directory."""
    import signal
    import time

    from docking.io.scenario import builtin_path

    spec = tmp_path / "sweep.toml"
    spec.write_text(builtin_path("paper-example-1").read_text() + SWEEP)
    cache = tmp_path / "cache"
    proc = subprocess.Popen(
        [sys.executable, "-m", "docking", "sweep", "sweep.toml", "-n", "20", "--workers", "1"],
        env=_env(cache),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    try:
        deadline = time.monotonic() + 120
        while not list(cache.glob(".build-*/*.c")) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "interrupted"
    assert not list(cache.iterdir())  # no library, no record, no build directory


# --------------------------------------------------------------------------
# SIGKILL: the workers die with their parent, its debris is removed later
# --------------------------------------------------------------------------


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        with open(task / "children") as f:
            kids += [int(x) for x in f.read().split()]
    return kids


@needs_proc
@pytest.mark.skipif(
    not Path(f"/proc/{os.getpid()}/task/{os.getpid()}/children").exists(),
    reason="needs /proc/PID/task/TID/children",
)
def test_sweep_workers_die_with_a_killed_parent_and_its_part_file_goes(tmp_path):
    import signal
    import time

    from docking.io.scenario import builtin_path

    spec = tmp_path / "sweep.toml"
    spec.write_text(builtin_path("paper-example-1").read_text() + SWEEP)
    cmd = [sys.executable, "-m", "docking", "sweep", "sweep.toml", "-n", "2000000"]
    cmd += ["--workers", "2", "--out", "runs.csv"]
    workers: list[int] = []
    proc = subprocess.Popen(
        cmd,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=tmp_path,
    )
    try:
        deadline = time.monotonic() + 120
        while len(workers) < 2 and time.monotonic() < deadline:
            assert proc.poll() is None
            workers = [k for k in _children(proc.pid) if _cpu_seconds(k) > 0.2]
            time.sleep(0.05)
        assert len(workers) >= 2, "the workers did not start"
        assert list(tmp_path.glob(".runs.csv.*.part"))
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 10
        while any(Path(f"/proc/{k}").exists() for k in workers) and time.monotonic() < deadline:
            for k in workers:  # reap what init would: the test process is not their parent
                try:
                    os.waitpid(k, os.WNOHANG)
                except ChildProcessError:
                    pass
            time.sleep(0.1)
        alive = [k for k in workers if Path(f"/proc/{k}").exists()]
        states = [Path(f"/proc/{k}/stat").read_text().rsplit(")", 1)[1].split()[0] for k in alive]
        assert all(s == "Z" for s in states), f"orphaned workers still running: {alive}"
    finally:
        proc.kill()
        for k in workers:  # a failing run must not leave orphans computing
            try:
                os.kill(k, signal.SIGKILL)
            except OSError:
                pass
    # the next run's write of the same records removes the dead sweep's .part
    r = _docking(
        "sweep", "sweep.toml", "-n", "10", "--workers", "1", "--out", "runs.csv", cwd=tmp_path
    )
    assert r.returncode == 0, r.stderr
    assert not list(tmp_path.glob(".runs.csv.*.part"))
    assert (tmp_path / "runs.csv").read_text().count("\n") == 11


# --------------------------------------------------------------------------
# Values a sweep's spec cannot carry: a named error, not a TypeError
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "value", ["date", "decimal", "complex"], ids=["TOML date", "Decimal", "complex"]
)
def test_sweep_refuses_non_number_values_naming_the_key(value):
    import datetime
    import decimal

    from docking import InputError
    from docking.io.scenario import builtin_dict
    from docking.studies import sweep as sw

    d = builtin_dict("paper-example-1")
    d["dispersions"] = {"main.mass": {"distribution": "uniform", "low": 900, "high": 1100}}
    d["main"]["mass"] = {
        "date": datetime.date(1979, 5, 27),
        "decimal": decimal.Decimal("1000"),
        "complex": 1000 + 0j,
    }[value]
    with pytest.raises(InputError, match=r"main\.mass: .* is a (date|Decimal|complex)"):
        sw.sweep(d, 10, workers=1)


def test_cli_sweep_with_a_toml_date_is_exit_2(tmp_path):
    from docking.io.scenario import builtin_path

    text = builtin_path("paper-example-1").read_text() + SWEEP
    (tmp_path / "s.toml").write_text(text.replace("[latch]", "[latch]\nwhen = 1979-05-27", 1))
    r = _docking("sweep", "s.toml", "-n", "10", "--workers", "1", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == (
        "error: latch.when: datetime.date(1979, 5, 27) is a date: expected a number, "
        "a string, a boolean, an array or a table"
    )


def test_an_interrupt_made_a_failure_inside_is_a_keyboard_interrupt():
    """What CasADi does with Ctrl-C (the handler's KeyboardInterrupt caught and
    a RuntimeError or a failed status returned) comes out as KeyboardInterrupt,
    and every public function that runs CasADi is guarded so."""
    import signal

    import docking
    from docking import InputError
    from docking.model.interrupts import keeps_interrupts

    def casadi_like(then):
        try:
            os.kill(os.getpid(), signal.SIGINT)  # handled at the next bytecode
            for _ in range(10_000):
                pass
        except KeyboardInterrupt:
            if then == "error":
                raise RuntimeError("Error in Function::call: KeyboardInterrupt") from None
            if then == "input":
                raise InputError("maneuver.duration", "needs more than 500,000 steps") from None
            return "a result made anyway"
        raise AssertionError("no interrupt")

    for then in ("error", "input", "result"):
        with pytest.raises(KeyboardInterrupt):
            keeps_interrupts(casadi_like)(then)
    with pytest.raises(InputError):  # without an interrupt, errors stay what they are
        keeps_interrupts(lambda: (_ for _ in ()).throw(InputError("x", "bad")))()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    from docking.studies import sweep as sw

    for fn in (docking.simulate, docking.sensitivity, docking.lincov, docking.optimize, sw.sweep):
        assert getattr(fn, "__wrapped__", None) is not None, fn.__name__


def test_cache_location_is_absolute_whatever_home_and_xdg_say(monkeypatch, tmp_path):
    import pwd

    from docking.engine import compiled as cc

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DOCKING_CACHE_DIR", raising=False)
    home = Path(pwd.getpwuid(os.getuid()).pw_dir)
    want = home / ".cache" / "docking" if str(home) != "/" else None
    for env in ({"HOME": ""}, {"HOME": "/"}, {"HOME": "relative/home"}):
        monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
        monkeypatch.setenv("HOME", env["HOME"])
        got = cc.cache_dir()
        assert got.is_absolute() and got != Path("/.cache/docking"), (env, got)
        if want is not None:
            assert got == want, env
    monkeypatch.setenv("HOME", str(tmp_path / "h"))
    monkeypatch.setenv("XDG_CACHE_HOME", "rel-cache")  # relative: ignored (XDG rule)
    assert cc.cache_dir() == tmp_path / "h" / ".cache" / "docking"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert cc.cache_dir() == tmp_path / "x" / "docking"
    monkeypatch.setenv("DOCKING_CACHE_DIR", "mine")  # explicit: kept, made absolute
    assert cc.cache_dir() == tmp_path / "mine"


def test_a_fifo_whose_reader_leaves_is_exit_2_naming_it(scenario, tmp_path):
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    reader = subprocess.Popen(["head", "-c", "1", str(fifo)], stdout=subprocess.DEVNULL)
    r = _docking("run", "s.toml", "--json", "pipe.json", cwd=tmp_path)
    reader.wait(timeout=60)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines()[-1] == "error: 'pipe.json': cannot write: Broken pipe"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe.json", "s.toml"]


# --------------------------------------------------------------------------
# CVODES at the step limit (item 11): the time to the error does not grow
# with the samples, and CasADi's own lines stay off stderr.

#: The CLI in a child with a step budget of 3,000 (the real one, 500,000,
#: takes seconds of CVODES steps to exhaust: the verdict is the same).
BUDGET_CLI = textwrap.dedent(
    """
    import runpy, sys
    import docking.phases.maneuver as mv
    mv._MAX_STEPS = 3000
    sys.argv = ["docking", *sys.argv[1:]]
    runpy.run_module("docking", run_name="__main__")
    """
)


@pytest.mark.parametrize("samples", [2, 20000])
def test_cli_cvodes_step_limit_is_one_line_naming_the_key(tmp_path, samples):
    """Exit 2 with our one line, naming maneuver.duration, CVODES's own reason
    folded into it; no "mxstep" line, no WARNING, no dump of inputs."""
    path = _long_cvodes(tmp_path, "1.0e7")
    path.write_text(path.read_text().replace("samples = 201", f"samples = {samples}"))
    proc = subprocess.run(
        [sys.executable, "-c", BUDGET_CLI, "run", str(path)],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: maneuver.duration: "), lines
    assert "needs more than 3,000 integrator steps in total" in lines[0]
    assert "CVODES used up the step budget at t = " in lines[0]
    for raw in ("mxstep", "WARNING", "Input 0", "Function maneuver"):
        assert raw not in proc.stderr, proc.stderr
    assert proc.stdout == ""


@pytest.fixture
def small_budget(monkeypatch):
    """A step budget of 3,000 for the test, every cached integrator rebuilt."""
    import docking.phases.maneuver as mv
    from docking.engine import build as eng

    def clear():
        eng.graph.cache_clear()
        eng.split.cache_clear()

    monkeypatch.setattr(mv, "_MAX_STEPS", 3000)
    monkeypatch.setattr(mv, "_CACHE", {})
    monkeypatch.setattr(eng, "_LOADED", {})
    clear()
    yield 3000
    clear()


@pytest.mark.parametrize("path", ["engine", "integrate"])
def test_cvodes_step_limit_is_found_before_the_sampled_run(
    tmp_path, monkeypatch, small_budget, path
):
    """At samples = 2 and 20,000 the same single integration runs, on the
    two-point grid, and stops at the budget: the sampled integration (whose
    per-interval ``max_num_steps`` would let it go on for 19,999 budgets) is
    never started, so the work to the error does not depend on ``samples``."""
    import docking
    import docking.phases.maneuver as mv
    from docking import InputError
    from docking.engine import api as eng

    if path == "integrate":
        monkeypatch.setattr(eng, "supports", lambda scenario: False)
    calls: list[int] = []
    real = mv.counted_call

    def spy(integ, *args, **kwargs):
        calls.append(integ.size2_out(0))  # output times of the integrator called
        return real(integ, *args, **kwargs)

    monkeypatch.setattr(mv, "counted_call", spy)
    said = {}
    for samples in (2, 20000):
        calls.clear()
        sc = _long_cvodes(tmp_path, "1.0e7")
        sc.write_text(sc.read_text().replace("samples = 201", f"samples = {samples}"))
        with pytest.raises(InputError) as err:
            docking.simulate(str(sc))
        assert str(err.value).startswith("maneuver.duration: "), err.value
        assert calls == [2], calls  # one integration, on the grid {0, T}
        said[samples] = str(err.value)
    # CVODES stopped at the same time, its budget used up: the same steps
    assert said[2] == said[20000], said
    assert "CVODES used up the step budget at t = " in said[2]


# --------------------------------------------------------------------------
# Accuracy of the Eq. (16) path (item 14): any [[maneuver.force]], even with
# zero gains, integrates Ω from Eq. (16); against the independent two-body
# formulation (independent/, no product code) at rtol 1e-13.


def _with_gains(d: dict, zero: bool) -> dict:
    import copy

    d = copy.deepcopy(d)
    if zero:
        for f in d["maneuver"]["force"]:
            f["k_attitude"] = f["k_rate"] = 0.0
    return d


def _errors(d: dict, ref: dict, rtol: float, forces: bool = True) -> dict[str, float]:
    """Global errors of the product's maneuver against ``ref``, relative to
    each quantity's scale, and the drift of H^c about the CMC (meaningful
    with zero gains: then H^c is constant)."""
    import copy

    from docking import simulate

    d = copy.deepcopy(d)
    d["maneuver"]["rtol"] = rtol
    if not forces:
        d["maneuver"]["force"] = []  # Eq. (17), the first integral
    r = simulate(Scenario.from_dict(d)).maneuver
    rel = lambda a, b: float(np.max(np.abs(a - b)) / np.max(np.abs(b)))  # noqa: E731
    return {
        "Omega": rel(r.Omega, ref["Omega"]),
        "attitude": float(np.max(np.abs(r.attitude - ref["attitude"]))),
        "VC": rel(r.VC, ref["VC"]),
        "Hc drift": float(np.max(np.linalg.norm(r.Hc - r.Hc[0], axis=1)) / np.linalg.norm(r.Hc[0])),
    }


@pytest.mark.parametrize("zero", [True, False], ids=["zero-gains", "real-gains"])
def test_eq16_path_global_error_is_about_rtol(zero):
    """Seeded random 3-D scenarios (two attitude controllers, gravity, both
    profiles minimum-jerk): Ω, the attitude and V^c within 2 rtol of the
    independent formulation at rtol 1e-6 and 1e-9 (measured: under 0.9), and
    with zero gains H^c about the CMC conserved to 2 rtol (it used to be
    claimed, not tested)."""
    import independent as ind

    for seed in (2500, 2501, 2502):
        d = _with_gains(ind.random_scenario(np.random.default_rng(seed), *MJ, samples=21), zero)
        ref = ind.simulate(ind.from_scenario(d), samples=21, rtol=1e-13, atol=1e-15)
        for rtol in (1e-6, 1e-9):
            err = _errors(d, ref, rtol)
            if not zero:
                del err["Hc drift"]  # the controllers' torque changes H^c
            bad = {k: e / rtol for k, e in err.items() if e > 2 * rtol}
            assert not bad, (seed, rtol, bad)


MJ = ("minimum-jerk", "minimum-jerk")


def _tumbling(seed: int) -> dict:
    """A random scenario whose M tumbles: |Ω0| T about 50 rad (150 under
    DOCKING_SLOW_TESTS), a rod-like inertia of principal-moment condition 1e5
    (the kind of case the fuzzing found 35-45 rtol on), zero-gain controllers."""
    import independent as ind

    rng = np.random.default_rng(seed)
    d = _with_gains(ind.random_scenario(rng, *MJ, n_forces=1, samples=41), True)
    a = 1e-5
    R = ind.random_rotation(rng)
    J = R @ np.diag(np.array([a, 1.0, 1.0 + a / 2]) * d["main"]["mass"] * 4.0) @ R.T
    d["main"]["inertia"] = ((J + J.T) / 2).tolist()
    d["main"]["angular_velocity"] = (rng.normal(size=3) * 0.6).tolist()
    d["maneuver"]["duration"] = 150.0 if os.environ.get("DOCKING_SLOW_TESTS") == "1" else 50.0
    return d


def test_eq16_path_is_no_less_accurate_than_eq17_on_a_tumbling_body():
    """On a tumbling, ill-conditioned body the global error in Ω grows past
    rtol for both formulations (the attitude error is amplified by J's
    condition through Ω = J⁻¹ Rᵀ H^c): the Eq. (16) path (zero-gain forces)
    stays within twice the first integral's (Eq. 17) error, and its H^c within
    5 rtol (measured at 50 rad: Ω 13 and 3 rtol against 27 and 30 for Eq. 17,
    H^c 1.6 and 0.6 rtol, at rtol 1e-6 and 1e-9); docs/accuracy.md states it."""
    import independent as ind

    d = _tumbling(7)
    ref = ind.simulate(ind.from_scenario(d), samples=41, rtol=1e-12, atol=1e-15)
    for rtol in (1e-6, 1e-9):
        e16, e17 = _errors(d, ref, rtol), _errors(d, ref, rtol, forces=False)
        assert e16["Omega"] <= 2 * e17["Omega"] + 3 * rtol, (rtol, e16, e17)
        assert e16["Hc drift"] <= 5 * rtol, (rtol, e16)


def test_compliant_contact_at_its_step_limit_names_a_key(monkeypatch):
    """The compliant contact past its step budget (the fuzz test found it with
    a rendezvous inertia of 1e-3 times probe-drogue's) is the scenario's, an
    InputError naming contact.stiffness (CLI exit 2), not a RuntimeError
    ("internal error", exit 1)."""
    from docking import InputError, simulate
    from docking.io.scenario import builtin_dict
    from docking.phases import compliant_integration as ci

    monkeypatch.setattr(ci, "MAX_STEPS", 20)
    with pytest.raises(InputError) as err:
        simulate(Scenario.from_dict(builtin_dict("probe-drogue")))
    assert err.value.field == "contact.stiffness", err.value
    assert "more than 20 integrator steps" in str(err.value)


def test_solver_output_is_captured_per_thread():
    """What the capturing thread writes to sys.stderr is kept (and summarised
    on one line, input dumps dropped); another thread's lines pass through,
    and sys.stderr is given back after the block."""
    import contextlib
    import io
    import threading

    from docking.model import solver_output

    outer = io.StringIO()
    with contextlib.redirect_stderr(outer):
        with solver_output.captured() as pieces:
            print("At t = 0.5, mxstep steps taken before reaching tout.", file=sys.stderr)
            print("Function maneuver (0x55d0)\nInput 0 (x0): [1, 0]", file=sys.stderr)
            t = threading.Thread(target=lambda: print("docking: a notice", file=sys.stderr))
            t.start()
            t.join()
        assert sys.stderr is outer
    assert outer.getvalue() == "docking: a notice\n"
    assert "Input 0" in "".join(pieces)
    assert solver_output.last(10.0) == "CVODES used up the step budget at t = 5 s"
    assert solver_output.last() == ""  # taken by the error that reported it
