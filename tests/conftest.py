import os
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


import pytest  # noqa: E402

#: Environment variable naming the run's scratch directory: set by the
#: controlling process, inherited by pytest-xdist workers and by the
#: subprocesses tests start, so that all of them share one cache.
_RUN_DIR = "DOCKING_TEST_RUN_DIR"

#: Caches redirected into the run's directory, so a test run never writes into
#: the user's ~/.cache: the compiled libraries and the LaTeX parses
#: (docking.engine.compiled, derive.emit.roundtrip; kept in pytest's cache
#: directory when there is one, see pytest_configure), and every XDG cache
#: (pip's in the packaging test, matplotlib's font list).
_CACHE_VARS = {
    "DOCKING_CACHE_DIR": "docking",
    "XDG_CACHE_HOME": "xdg-cache",
    "MPLCONFIGDIR": "matplotlib",
}
_SAVED_ENV: dict[str, str | None] = {}
_OWNED: list[Path] = []


def pytest_configure(config: pytest.Config) -> None:
    # At configure time, before any test module is imported and before xdist
    # starts its workers (they inherit os.environ), so that nothing a test does
    # at import, in a worker or in a subprocess reaches the user's cache.
    run_dir = os.environ.get(_RUN_DIR)
    if run_dir is not None and Path(run_dir).is_dir():
        return  # an xdist worker (or a nested run): the controller's caches
    run_dir = tempfile.mkdtemp(prefix="docking-tests-")
    _OWNED.append(Path(run_dir))
    paths = {_RUN_DIR: run_dir, **{k: str(Path(run_dir) / v) for k, v in _CACHE_VARS.items()}}
    cache = getattr(config, "cache", None)
    if cache is not None:
        # The compiled libraries and LaTeX parses are keyed by everything they
        # depend on (source hash, compiler, flags, casadi/sympy versions), so
        # they can be kept between runs: in pytest's own cache directory
        # (.pytest_cache/, git-ignored), like the one the runtime keeps in
        # ~/.cache.  A fresh checkout (CI) starts it empty.
        paths["DOCKING_CACHE_DIR"] = str(cache.mkdir("docking"))
    # Bytecode of the sources, in the run's cache too: a shell with
    # PYTHONDONTWRITEBYTECODE would make each of the suite's ~100 `python -m
    # docking` subprocesses compile the package's sources again (about 0.25
    # CPU-s a start, as no installed package does); with the prefix the tree
    # still gets no __pycache__ directories.
    paths["PYTHONPYCACHEPREFIX"] = str(Path(paths["DOCKING_CACHE_DIR"]).parent / "pycache")
    # The compiled libraries at -O1 (docking.engine.compiled.effective_flags):
    # gcc built the libraries measured 1.4 to 3.6 times faster than at their
    # own -O3 (the suite's compile time fell by a third), with the same
    # numbers bit for bit, which
    # tests/test_opt_level.py shows by building at the shipped flags too.  A
    # level set by the caller is kept (DOCKING_OPT_LEVEL=3 make test runs the
    # whole suite on the shipped optimisation).
    if not os.environ.get("DOCKING_OPT_LEVEL"):
        paths["DOCKING_OPT_LEVEL"] = "1"
    _SAVED_ENV["PYTHONDONTWRITEBYTECODE"] = os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
    for name, value in paths.items():
        _SAVED_ENV[name] = os.environ.get(name)
        os.environ[name] = value


def pytest_unconfigure(config: pytest.Config) -> None:
    for name, value in _SAVED_ENV.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    for path in _OWNED:  # only the process that made it (not an xdist worker)
        shutil.rmtree(path, ignore_errors=True)


def loaded_idss_text() -> str:
    """idss-3d with constant-velocity/constant-rate profiles: relative motion
    remains at T, so the latch carries loads."""
    from docking.io.scenario import builtin_path

    return (
        builtin_path("idss-3d")
        .read_text()
        .replace('translation = "minimum-jerk"', 'translation = "constant-velocity"')
        .replace('rotation = "minimum-jerk"', 'rotation = "constant-rate"')
    )


@pytest.fixture(scope="session")
def compiled_cache() -> Path:
    """The run's compiled-library cache (pytest_configure points
    $DOCKING_CACHE_DIR at it; spawned workers inherit it), shared by the
    pytest-xdist workers: a library is built into a private directory and
    renamed into place, so concurrent builds of one library are safe."""
    return Path(os.environ["DOCKING_CACHE_DIR"])


def c_compiler() -> str | None:
    """The C compiler the runtime would use ($DOCKING_CC, $CC, else cc), if on
    PATH: the one condition of every compiled-only test."""
    import shutil

    from docking.engine.compiled import compiler_command

    return shutil.which(compiler_command())


#: Whether a C compiler is there (the compiled paths can be tested).
HAVE_CC = c_compiler() is not None

#: Marks a test of the compiled path only: skipped, with the reason, without a
#: C compiler (everything else runs on the CasADi virtual machine).
needs_cc = pytest.mark.skipif(
    not HAVE_CC,
    reason="no C compiler ($DOCKING_CC, $CC or cc on PATH): the compiled path is not tested",
)


# --------------------------------------------------------------------------
# One derivation shared by the tests that read it (each is a full sympy
# derivation of every closed form: about a minute).


@pytest.fixture(scope="session")
def derived_forms():
    """Every registered closed form, derived once for the session
    (``derive.emit.build_all()``).  Read only: nothing may change them."""
    from derive.emit import build_all

    return build_all()


@pytest.fixture(scope="session")
def rendered_tree(derived_forms) -> dict[str, str]:
    """``render(derived_forms)``: every emitted file of that derivation."""
    from derive.emit import render

    return render(derived_forms)


#: The xdist group of the modules that use the shared derivation: one worker
#: runs them all, so it is derived once per run, not once per worker.
SHARED_DERIVATION_GROUP = "derived-forms"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Group tests for ``--dist loadgroup`` (the Makefile's): a module's tests
    stay on one worker (its module-scoped fixtures are computed once), and
    every module that uses the shared derivation goes to the same worker."""
    shared = {
        item.module.__name__
        for item in items
        if isinstance(item, pytest.Function)
        and {"derived_forms", "rendered_tree"} & set(item.fixturenames)
    }
    for item in items:
        module = getattr(item, "module", None)
        name = module.__name__ if module is not None else item.nodeid.split("::")[0]
        if any(m.name == "xdist_group" for m in item.iter_markers()):
            continue  # a test's own grouping wins
        group = SHARED_DERIVATION_GROUP if name in shared else name
        item.add_marker(pytest.mark.xdist_group(group))
