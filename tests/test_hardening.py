"""Every failure a clean answer (issue 12): each user mistake exits 2 with one
message naming the file, key or option and no traceback; an interrupt exits
130, promptly, leaving no partial output and no worker behind."""

from __future__ import annotations

import datetime
import os
import pickle
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from docking import Vehicle, contact
from docking.io.cli import main
from docking.io.scenario import ContactSpec, Scenario, ScenarioError, builtin_dict, builtin_path
from docking.model.validate import InputError
from docking.studies import sweep as sw
from tests.conftest import ROOT

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

BAD = ROOT / "tests" / "data" / "bad"
CORPUS = tomllib.loads((BAD / "expected.toml").read_text())
I = np.diag([1000.0, 1200.0, 1500.0])

#: idss-3d (a scenario that sweeps well) with a small dispersion.
SWEEP_TEXT = (
    builtin_path("idss-3d").read_text()
    + '\n[dispersions]\n"rendezvous.velocity" = { distribution = "normal", sigma = 0.005 }\n'
)


def run_main(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def assert_clean(code: int, err: str, pattern: str, want: int = 2) -> None:
    assert code == want, err
    assert "Traceback" not in err and "internal error" not in err, err
    assert re.search(pattern, err), (pattern, err)


def docking(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "docking", *args],
        cwd=kw.get("cwd", ROOT),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


# ---------------------------------------------------------------- the corpus


def test_corpus_has_one_entry_per_file():
    files = {p.name for p in BAD.iterdir() if p.name != "expected.toml"}
    assert files == {c["file"] for c in CORPUS.values()}


@pytest.mark.parametrize("kind", sorted(CORPUS))
@pytest.mark.parametrize("command", ["check", "run"])
def test_bad_scenario_corpus(capsys, monkeypatch, kind, command):
    case = CORPUS[kind]
    monkeypatch.chdir(BAD)  # the messages name the file as given
    code, out, err = run_main(capsys, command, case["file"])
    for pattern in case["expect"]:
        assert_clean(code, err, pattern)
    assert max(map(len, err.splitlines())) < 500, "a message line echoes too much"
    assert "OK" not in out


def test_check_dev_zero_is_refused_quickly():
    t0 = time.monotonic()
    p = docking("check", "/dev/zero")
    _, err = p.communicate(timeout=60)
    assert p.returncode == 2 and "/dev/zero: is a device, not a scenario file" in err, err
    assert time.monotonic() - t0 < 30


# ------------------------------------------------------------- output paths


@pytest.fixture()
def unwritable_dir(tmp_path):
    """A directory this process cannot create files in (root ignores modes)."""
    if os.geteuid() == 0:
        for d in (Path("/sys"), Path("/proc")):
            try:
                (d / ".docking-probe").touch()
            except OSError:
                yield d
                return
        pytest.skip("no unwritable directory for root here")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    yield d
    d.chmod(0o755)


@pytest.fixture()
def sweep_file(tmp_path):
    p = tmp_path / "sweep.toml"
    p.write_text(SWEEP_TEXT)
    return p


def test_output_paths_are_checked_before_computing(capsys, tmp_path, unwritable_dir, sweep_file):
    a_file = tmp_path / "a-file"
    a_file.write_text("")
    missing = tmp_path / "no" / "such"
    cases = [
        (
            ("run", "paper-example-1", "--json", str(missing / "x.json")),
            r"--json: directory .* does not exist",
        ),
        (("run", "paper-example-1", "--json", str(tmp_path)), r"--json: .* is a directory"),
        (("run", "paper-example-1", "--plot", str(a_file)), r"--plot: .* is not a directory"),
        (("run", "paper-example-1", "--plot", str(a_file / "sub")), r"--plot: .* is a file"),
        (
            ("run", "paper-example-1", "--json", str(unwritable_dir / "x.json")),
            r"--json: directory .* is not writable",
        ),
        (
            ("sweep", str(sweep_file), "-n", "10", "--out", str(missing / "x.csv")),
            r"--out: directory .* does not exist",
        ),
        (
            ("sweep", str(sweep_file), "-n", "10", "--out", str(unwritable_dir / "x.parquet")),
            r"--out: directory .* is not writable",
        ),
        (
            ("sweep", str(sweep_file), "-n", "10", "--plot", str(a_file)),
            r"--plot: .* is not a directory",
        ),
        (("latex", "-o", str(missing / "x.tex")), r"--output: directory .* does not exist"),
        (("latex", "-o", str(unwritable_dir / "x.tex")), r"--output: directory .* is not writable"),
    ]
    for argv, pattern in cases:
        code, out, err = run_main(capsys, *argv)
        assert_clean(code, err, pattern)
        # nothing was computed: no summary, no progress
        assert out == "" and "samples" not in err and "sim/s" not in err, (argv, out, err)


def test_outputs_are_written_whole(capsys, tmp_path, sweep_file):
    j, t, r = tmp_path / "r.json", tmp_path / "x.tex", tmp_path / "r.csv"
    assert run_main(capsys, "run", "paper-example-1", "--json", str(j))[0] == 0
    assert run_main(capsys, "latex", "-o", str(t))[0] == 0
    assert (
        run_main(capsys, "sweep", str(sweep_file), "-n", "150", "--workers", "1", "--out", str(r))[
            0
        ]
        == 0
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv", "r.json", "sweep.toml", "x.tex"]
    assert sw.read_records(r)["sample"].tolist() == list(range(150))


# ------------------------------------------------------------ sweep options


def test_sweep_option_errors(capsys, sweep_file):
    n = sw.cores()
    cases = [
        (("--scheduler", "foo bar"), r"--scheduler: expected a Dask scheduler address"),
        (("--samples", "1000000000"), r"--samples: must be an integer in \[1, 10,000,000\]"),
        (("--workers", str(4 * n + 1)), rf"--workers: {4 * n + 1} processes on {n} core"),
        (("--workers", "0"), r"--workers: must be an integer >= 1"),
    ]
    for extra, pattern in cases:
        argv = ["sweep", str(sweep_file), "-n", "10", *extra]
        if "--samples" in extra:
            argv = ["sweep", str(sweep_file), *extra]
        code, _, err = run_main(capsys, *argv)
        assert_clean(code, err, pattern)


def test_more_workers_than_cores_warns_in_one_line(capsys, sweep_file):
    n = sw.cores()
    code, out, err = run_main(
        capsys, "sweep", str(sweep_file), "-n", "8", "--workers", str(n + 1), "--seed", "1"
    )
    assert code == 0, err
    assert re.search(rf"^warning: --workers {n + 1} is more than the {n} core", err, re.M), err
    assert "8 samples" in out


def test_sweep_without_dispersions_is_refused_with_a_hint(capsys):
    code, _, err = run_main(capsys, "sweep", "paper-example-1", "-n", "10")
    assert_clean(code, err, r"dispersions: paper-example-1 has no \[dispersions\] table.*add one")


def test_one_bad_sample_in_a_pool_exits_2_naming_key_and_sample(capsys, tmp_path):
    p = tmp_path / "bad-sample.toml"
    p.write_text(
        builtin_path("idss-3d").read_text()
        + '\n[dispersions]\n"main.mass" = { distribution = "normal", sigma = 1e6 }\n'
    )
    code, _, err = run_main(
        capsys, "sweep", str(p), "-n", "600", "--workers", "2", "--out", str(tmp_path / "x.csv")
    )
    assert_clean(code, err, r"dispersions\.main\.mass: sample \d+ gives .* <= 0")
    assert "BrokenProcessPool" not in err
    assert sorted(q.name for q in tmp_path.iterdir()) == ["bad-sample.toml"]


def test_input_errors_survive_pickling_with_their_fields():
    e = pickle.loads(pickle.dumps(InputError("main.mass", "must be positive")))
    assert type(e) is InputError and (e.field, e.reason) == ("main.mass", "must be positive")
    s = ScenarioError([InputError("a.b", "bad"), InputError("c", "worse")])
    s2 = pickle.loads(pickle.dumps(s))
    assert type(s2) is ScenarioError and [x.field for x in s2.errors] == ["a.b", "c"]
    assert str(s2) == str(s)


# ------------------------------------------------------------------ signals


def _children(pid: int) -> list[int]:
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(d.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupting_a_pool_sweep_is_prompt_and_leaves_nothing(tmp_path, sweep_file, sig):
    out = tmp_path / "records.csv"
    p = docking("sweep", str(sweep_file), "-n", "2000000", "--workers", "2", "--out", str(out))
    try:
        deadline = time.monotonic() + 120
        # wait until the workers compute and records are being written
        while time.monotonic() < deadline:
            parts = list(tmp_path.glob(".records.csv.*.part"))
            if parts and parts[0].stat().st_size > 0 and len(_children(p.pid)) >= 2:
                break
            assert p.poll() is None, p.communicate()
            time.sleep(0.2)
        else:
            pytest.fail("the sweep never started writing")
        workers = _children(p.pid)
        t0 = time.monotonic()
        os.kill(p.pid, sig)  # the main process only, as `kill -INT pid`
        _, err = p.communicate(timeout=30)
        elapsed = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err
    assert elapsed < 5, elapsed
    assert "interrupted" in err and "Traceback" not in err, err
    assert "should take about" in err  # the estimate after the first chunk
    assert sorted(q.name for q in tmp_path.iterdir()) == ["sweep.toml"]  # no file, no .part
    time.sleep(0.5)
    assert not [w for w in workers if _alive(w)], "orphan workers"


# -------------------------------------------------------- the coercion rule


REFUSED = {
    "bool": True,
    "numpy bool": np.bool_(True),
    "str": "1.5",
    "bytes": b"1",
    "complex": 1 + 2j,
    "complex array": np.array([1 + 0j]),
    "datetime64": np.datetime64("2020-01-01"),
    "datetime": datetime.datetime(2020, 1, 1),
    "object": object(),
    "None": None,
    "dict": {"a": 1},
    "beyond float": 10**400,
    "bool in a list": [1.0, True],
}


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_api_refuses_non_real_numbers_naming_the_field(name):
    bad = REFUSED[name]
    with pytest.raises(InputError) as e:
        Vehicle(mass=bad, inertia=I, name="main")
    assert e.value.field == "main.mass" and len(str(e.value)) < 160
    vec = [bad, 0.0, 0.0] if not isinstance(bad, list) else [bad, bad, bad]
    with pytest.raises(InputError) as e:
        Vehicle(mass=1.0, inertia=I, velocity=vec, name="main")
    assert e.value.field == "main.velocity"


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_scenario_dicts_refuse_non_real_numbers_naming_the_key(name):
    d = builtin_dict("paper-example-1")
    d["main"]["mass"] = REFUSED[name]
    d["rendezvous"]["velocity"] = [REFUSED[name], 0.0, 0.0]
    errors = Scenario.validate(d)
    assert {e.field for e in errors} == {"main.mass", "rendezvous.velocity"}, errors
    with pytest.raises(ScenarioError):
        Scenario.from_dict(d)


def test_numpy_numbers_are_numbers_in_the_api_and_in_scenario_dicts():
    v = Vehicle(mass=np.float32(2.0), inertia=I.astype(np.int64), velocity=np.array([1, 0, 0]))
    assert v.mass.dtype == float and float(v.mass) == 2.0
    d = builtin_dict("paper-example-1")
    plain = Scenario.from_dict(d)
    d["main"]["mass"] = np.float64(d["main"]["mass"])
    d["rendezvous"]["mass"] = np.int64(d["rendezvous"]["mass"])
    d["main"]["inertia"] = np.array(d["main"]["inertia"])
    d["contact"]["main_point"] = np.asarray(d["contact"]["main_point"], dtype=np.float32)
    d["maneuver"]["samples"] = np.int64(d["maneuver"]["samples"])
    sc = Scenario.from_dict(d)
    assert float(sc.main.mass) == float(plain.main.mass)
    assert np.array_equal(sc.main.inertia, plain.main.inertia)


def test_model_must_be_a_name():
    a, b = Vehicle(1.0, I, name="main"), Vehicle(1.0, I, name="rendezvous")
    with pytest.raises(InputError, match="model"):
        contact(
            a,
            b,
            main_point=[1, 0, 0],
            rendezvous_point=[0, 0, 0],
            relative_velocity=[0, 0, 0],
            relative_angular_velocity=[0, 0, 0],
            model=["prescribed"],
        )
    with pytest.raises(InputError, match="contact.model"):
        ContactSpec([1, 0, 0], [0, 0, 0], model=["prescribed"])


def test_a_huge_value_is_echoed_in_about_80_characters():
    d = builtin_dict("paper-example-1")
    # a million entries (ten times a scenario file's MAX_ARRAY; its repr would be
    # 5 MB): the dict is walked in Python for bools, about 0.6 s per million
    d["main"]["velocity"] = [0.5] * 1_000_000
    (e,) = Scenario.validate(d)
    assert e.field == "main.velocity" and len(e.reason) < 120, e.reason
    with pytest.raises(InputError) as exc:
        Vehicle(mass=1.0, inertia=I, velocity=np.zeros((10_000_000, 2)))
    assert len(str(exc.value)) < 120


def test_load_spec_takes_numpy_values():
    d = builtin_dict("idss-3d")
    d["main"]["mass"] = np.float64(d["main"]["mass"])
    d["main"]["inertia"] = np.array(d["main"]["inertia"])
    d["dispersions"] = {
        "rendezvous.velocity": {"distribution": "normal", "sigma": np.array([0.01, 0.0, 0.0])}
    }
    spec = sw.load_spec(d, seed=np.int64(3))
    ref = sw.load_spec(
        {
            **builtin_dict("idss-3d"),
            "dispersions": {
                "rendezvous.velocity": {"distribution": "normal", "sigma": [0.01, 0.0, 0.0]}
            },
        },
        seed=3,
    )
    assert spec.digest() == ref.digest()
    d["main"]["velocity"] = np.array(["a", "b", "c"])
    with pytest.raises(InputError, match="main.velocity"):
        sw.load_spec(d)


def test_check_reports_scenario_and_dispersion_problems_together(capsys, tmp_path):
    text = (
        (BAD / "three-bad-dispersions.toml")
        .read_text()
        .replace("[main]\nmass = 1000.0", "[main]\nmass = -1000.0", 1)
    )
    assert "mass = -1000.0" in text
    f = tmp_path / "both.toml"
    f.write_text(text)
    code, _, err = run_main(capsys, "check", str(f))
    for key in (r"main\.mass", r"dispersions\.main\.colour", r"dispersions\.rendezvous\.mass"):
        assert_clean(code, err, key)
    assert "4 problem(s)" in err


def test_pool_loop_holds_interrupts_until_a_safe_point():
    """An interrupt during the pool loop is held (it could otherwise land
    inside a lock of concurrent.futures) and delivered between steps through
    the handler that was there before: KeyboardInterrupt for SIGINT."""
    from docking.studies.pool import DeferredSignals  # noqa: PLC0415

    before = signal.getsignal(signal.SIGINT)
    held = DeferredSignals()
    with held:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)  # the handler has run: nothing was raised
        assert held.pending == [signal.SIGINT]
        with pytest.raises(KeyboardInterrupt):
            held.deliver()
            time.sleep(0.01)
    assert signal.getsignal(signal.SIGINT) is before


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_a_closed_stdout_pipe_exits_0(command, sweep_file):
    """`docking ... | head -1`: the reader closing the pipe is not our failure
    (click exits 1 for it on its own; we say 0, as for a BrokenPipeError)."""
    args = ["run", "paper-example-1"]
    if command == "sweep":
        args = ["sweep", str(sweep_file), "-n", "40"]
    p = docking(*args)
    p.stdout.close()  # before the command writes anything: every write fails
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert "Traceback" not in err and "internal error" not in err, err
