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
