import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


import pytest  # noqa: E402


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
def compiled_cache(tmp_path_factory):
    """One compiled-library cache for the session (spawned workers inherit it)."""
    path = tmp_path_factory.getbasetemp() / "docking-cache"
    old = os.environ.get("DOCKING_CACHE_DIR")
    os.environ["DOCKING_CACHE_DIR"] = str(path)
    yield path
    if old is None:
        os.environ.pop("DOCKING_CACHE_DIR", None)
    else:
        os.environ["DOCKING_CACHE_DIR"] = old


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
