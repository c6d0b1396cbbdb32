"""Output paths: checked before any computation, written atomically.

A run or sweep that would fail to write its output must fail before it
computes anything; and a write that is interrupted must leave no partial
file, so every output goes to a temporary file in the same directory that is
renamed over the destination only when complete.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import sys
from pathlib import Path

from docking.model.validate import InputError, short


def package_file(package: str, *parts: str):
    """A data file shipped in ``package`` (a ``Path``, or a resources
    ``Traversable`` when the package is not a directory on disk, e.g. zipped).

    A package on disk is read directly: ``importlib.resources`` imports
    zipfile and the compression modules, milliseconds of every cold start.
    """
    mod = sys.modules.get(package) or importlib.import_module(package)
    init = getattr(mod, "__file__", None)
    if init and os.path.isfile(init):
        return Path(init).parent.joinpath(*parts)
    from importlib import resources

    return resources.files(package).joinpath(*parts)


def _existing_ancestor(p: Path) -> Path:
    q = p.absolute()
    while not q.exists() and q != q.parent:
        q = q.parent
    return q


def _writable_dir(d: Path, option: str, what: str) -> None:
    if not d.is_dir():
        raise InputError(option, f"{short(str(d))} is not a directory ({what})")
    # os.access says yes to root on a read-only mount: really create a file
    try:
        import tempfile  # not on a cold start's path

        fd, probe = tempfile.mkstemp(dir=d, prefix=".docking-probe-")
    except OSError as exc:
        reason = exc.strerror or "cannot create a file"
        raise InputError(
            option, f"directory {short(str(d))} is not writable: {reason.lower()} ({what})"
        ) from exc
    os.close(fd)
    os.unlink(probe)


def check_output_file(path: str | Path, option: str) -> Path:
    """A file we may create or replace: its directory exists and is writable,
    and it is not itself a directory."""
    p = Path(path)
    if p.is_dir():
        raise InputError(option, f"{short(str(p))} is a directory, not a file")
    parent = p.absolute().parent
    if not parent.exists():
        raise InputError(option, f"directory {short(str(parent))} does not exist")
    _writable_dir(parent, option, f"for {short(p.name)}")
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(option, f"{short(str(p))} exists and is not writable")
    return p


def check_output_dir(path: str | Path, option: str) -> Path:
    """A directory we may create (with its parents) and write into."""
    p = Path(path)
    if p.exists():
        _writable_dir(p, option, "figures go there")
        return p
    anc = _existing_ancestor(p)
    if not anc.is_dir():
        raise InputError(option, f"{short(str(anc))} is a file, so {short(str(p))} cannot be made")
    _writable_dir(anc, option, f"to create {short(str(p))}")
    return p


def temporary_beside(path: Path) -> Path:
    """A new empty temporary file in ``path``'s directory (same file system)."""
    import tempfile

    fd, tmp = tempfile.mkstemp(dir=path.absolute().parent, prefix=f".{path.name}.", suffix=".part")
    os.close(fd)
    return Path(tmp)


def commit(tmp: Path, path: Path) -> None:
    """Give ``tmp`` the usual permissions and rename it onto ``path``."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)


def discard(tmp: Path) -> None:
    with contextlib.suppress(OSError):
        tmp.unlink()


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    p = Path(path)
    tmp = temporary_beside(p)
    try:
        tmp.write_text(text)
        commit(tmp, p)
    except BaseException:
        discard(tmp)
        raise
