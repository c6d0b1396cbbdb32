"""Output paths: checked before any computation, written atomically.

A run or sweep that would fail to write its output must fail before it
computes anything; and a write that is interrupted must leave no partial
file, so every output goes to a temporary file in the same directory that is
renamed over the destination only when complete.

What is already there is respected: the rename applies to regular files and
new paths only.  A symbolic link is followed (the file it points to is
replaced, the link stays); a device node, FIFO or socket is written through,
as a shell's ``>`` would; ``/dev/stdout`` (and ``/dev/fd/1``,
``/proc/self/fd/1``) is the same as ``-``.  An output that is an input file
is refused, and a failed write (a full disk, an I/O error, a closed pipe) is
an :class:`InputError` naming the path and the system's reason.
"""

from __future__ import annotations

import contextlib
import errno
import importlib
import os
import stat
import sys
from collections.abc import Callable, Iterator, Sequence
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


#: Paths that name this process's standard output (written as ``-`` is).
STDOUT_NAMES = ("-", "/dev/stdout", "/dev/fd/1", "/proc/self/fd/1")

#: The errors of a write that are the system's, not ours: a full disk or
#: quota, an I/O error, a read-only or closed destination, a file too large.
IO_ERRNOS = frozenset(
    getattr(errno, n)
    for n in ("ENOSPC", "EDQUOT", "EIO", "EPIPE", "EROFS", "EFBIG")
    if hasattr(errno, n)
)


def is_stdout(path: str | Path) -> bool:
    """Whether ``path`` names the standard output (``-``, ``/dev/stdout``, ...)."""
    return str(path) in STDOUT_NAMES


def writes_through(path: str | Path) -> bool:
    """Whether ``path`` (after its symbolic links) is something other than a
    regular file or a new path: a device, FIFO or socket, written through."""
    if is_stdout(path):
        return True
    try:
        st = os.stat(path)
    except OSError:
        return False
    return not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode))


def _target(path: Path) -> Path:
    """Where a rename must land: the file a symbolic link points to."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def check_output_file(path: str | Path, option: str, inputs: Sequence = ()) -> Path:
    """A file we may create or replace: its directory exists and is writable,
    it is not itself a directory, and it is none of ``inputs`` (paths of the
    files the command reads; names that are no file are ignored).  A device,
    FIFO or standard output needs only to be writable."""
    p = Path(path)
    check_not_input(p, inputs, option)
    if writes_through(p):
        if not is_stdout(p) and not os.access(p, os.W_OK):
            raise InputError(option, f"{short(str(p))} is not writable")
        return p
    if p.is_dir():
        raise InputError(option, f"{short(str(p))} is a directory, not a file")
    parent = _target(p).absolute().parent
    if not parent.exists():
        raise InputError(option, f"directory {short(str(parent))} does not exist")
    _writable_dir(parent, option, f"for {short(p.name)}")
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(option, f"{short(str(p))} exists and is not writable")
    return p


def check_json_target(json_out: str | None, scenario: str) -> str | None:
    """``--json``'s path checked before computing: ``"-"`` for the standard
    output by any of its names, never the scenario file itself."""
    if json_out is None or is_stdout(json_out):
        return None if json_out is None else "-"
    check_output_file(json_out, "--json", inputs=[scenario])
    return json_out


def check_not_input(path: str | Path, inputs: Sequence, option: str) -> None:
    """Refuse an output that is one of the ``inputs`` (the same file, by any
    name or link): writing it would destroy what the command reads."""
    if is_stdout(path):
        return
    for src in inputs:
        if src is None:
            continue
        try:
            same = os.path.samefile(path, src)
        except (OSError, ValueError, TypeError):
            continue
        if same:
            raise InputError(
                option,
                f"{short(str(path))} is the input file {short(str(src))}: "
                "writing it would destroy the input; choose another path",
            )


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
    """A new empty temporary file in ``path``'s directory (same file system;
    for a symbolic link, the directory of the file it points to), named
    ``.<name>.<pid>-<random>.part``; what dead processes left there for the
    same name is removed first.  For a path written through (a device, FIFO
    or the standard output), the temporary file is in the system's
    temporary directory: nothing is created beside a device node."""
    import tempfile

    if writes_through(path):
        fd, tmp = tempfile.mkstemp(prefix=".docking-", suffix=".part")
        os.close(fd)
        return Path(tmp)
    target = _target(Path(path))
    directory = target.absolute().parent
    clean_stale_parts(directory, target.name)
    fd, tmp = tempfile.mkstemp(
        dir=directory, prefix=f".{target.name}.{os.getpid()}-", suffix=".part"
    )
    os.close(fd)
    return Path(tmp)


def part_owner(name: str) -> int | None:
    """The process id in a partial file's name ``.<name>.<pid>-<random>.part``."""
    if not name.endswith(".part"):
        return None
    pid = name[: -len(".part")].rsplit(".", 1)[-1].split("-", 1)[0]
    return int(pid) if pid.isdigit() else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # someone else's process: alive
        return True
    return True


def clean_stale_parts(directory: Path, name: str) -> None:
    """Remove ``.<name>.<pid>-*.part`` files (and staged directories) in
    ``directory`` whose process is gone (a writer killed by SIGKILL); never fails."""
    prefix = f".{name}."
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return
    for e in entries:
        if not (e.name.startswith(prefix) and e.name.endswith(".part")):
            continue
        pid = part_owner(e.name)
        if pid is None or pid == os.getpid() or _alive(pid):
            continue
        with contextlib.suppress(OSError):
            if e.is_file(follow_symlinks=False):
                os.unlink(e.path)
            elif e.is_dir(follow_symlinks=False):  # a staged directory (write_dir)
                import shutil

                shutil.rmtree(e.path, ignore_errors=True)


def user_path(filename: str | os.PathLike | None) -> str | None:
    """The output a temporary file stands for (``d/.x.json.123-ab.part`` ->
    ``d/x.json``), else ``filename`` itself."""
    if filename is None:
        return None
    p = Path(os.fsdecode(filename))
    if part_owner(p.name) is not None and p.name.startswith("."):
        stem = p.name[1 : -len(".part")].rsplit(".", 1)[0]
        return str(p.parent / stem)
    return str(p)


def io_error(path: str | Path, exc: OSError) -> InputError:
    """The one-line error of a failed write of ``path`` (exit 2)."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    return InputError(short(str(path)), f"cannot write: {reason}")


def as_input_error(exc: BaseException) -> BaseException:
    """An OSError of a refused write (full disk, I/O error, closed pipe) as
    the InputError naming its path (a temporary file's output; with no file
    named, the standard output: every file output is named where it is
    written); any other exception as it is."""
    if not isinstance(exc, OSError) or exc.errno not in IO_ERRNOS:
        return exc
    return io_error(user_path(exc.filename) or "standard output", exc)


@contextlib.contextmanager
def naming_failures(path: str | Path | None) -> Iterator[None]:
    """A refused write inside the block is the InputError naming ``path``."""
    try:
        yield
    except OSError as exc:
        if path is None or exc.errno not in IO_ERRNOS:
            raise
        raise io_error(path, exc) from exc


def commit(tmp: Path, path: Path) -> None:
    """Give ``tmp`` the usual permissions and rename it onto ``path`` (onto
    the file a symbolic link points to); a device, FIFO or the standard
    output gets ``tmp``'s content written through, and ``tmp`` is removed.
    A failed write raises :func:`io_error` (the temporary file removed)."""
    try:
        if writes_through(path):
            _copy_through(tmp, path)
            discard(tmp)
            return
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, _target(Path(path)))
    except OSError as exc:
        discard(tmp)
        if isinstance(exc, BrokenPipeError) and is_stdout(path):
            raise  # the reader's choice (`| head`): not a failure
        raise io_error(path, exc) from exc


def _copy_through(tmp: Path, path: str | Path) -> None:
    import shutil

    with open(tmp, "rb") as src:
        if is_stdout(path):
            sys.stdout.flush()
            shutil.copyfileobj(src, sys.stdout.buffer)
            sys.stdout.buffer.flush()
        else:
            with open(path, "wb") as dst:
                shutil.copyfileobj(src, dst)


def discard(tmp: Path) -> None:
    with contextlib.suppress(OSError):
        tmp.unlink()


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (a
    device, FIFO or the standard output: written through, once complete)."""
    p = Path(path)
    if is_stdout(path):
        try:
            sys.stdout.write(text)
            sys.stdout.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise io_error("standard output", exc) from exc
        return
    try:
        tmp = temporary_beside(p)
    except OSError as exc:
        raise io_error(p, exc) from exc
    try:
        tmp.write_text(text)
    except OSError as exc:
        discard(tmp)
        raise io_error(p, exc) from exc
    except BaseException:
        discard(tmp)
        raise
    commit(tmp, p)


def write_dir(outdir: str | Path, write: Callable[[Path], Sequence[Path]]) -> list[Path]:
    """Run ``write(stage)``, which writes files into the directory ``stage``,
    and move them into ``outdir`` as a whole: a new ``outdir`` is the stage
    renamed; an existing one receives each file by a rename.  A failure (or
    an interrupt) removes the stage: no partial set of files is left.
    Returns the written paths, in ``outdir``."""
    import shutil
    import tempfile

    out = Path(outdir)
    existed = out.is_dir()
    if existed:
        clean_stale_parts(out, "stage")
    else:
        clean_stale_parts(out.absolute().parent, out.name)
    try:
        if existed:
            stage = Path(tempfile.mkdtemp(dir=out, prefix=f".stage.{os.getpid()}-", suffix=".part"))
        else:
            out.absolute().parent.mkdir(parents=True, exist_ok=True)
            stage = Path(
                tempfile.mkdtemp(
                    dir=out.absolute().parent, prefix=f".{out.name}.{os.getpid()}-", suffix=".part"
                )
            )
    except OSError as exc:
        raise io_error(out, exc) from exc
    try:
        written = [Path(p) for p in write(stage)]
        rel = [p.relative_to(stage) for p in written]
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(stage, 0o777 & ~umask)  # mkdtemp's 0700 is not what a new directory gets
        if not existed and not out.exists():
            os.rename(stage, out)
        else:
            out.mkdir(parents=True, exist_ok=True)
            for r in rel:
                os.replace(stage / r, out / r)
            shutil.rmtree(stage, ignore_errors=True)
        return [out / r for r in rel]
    except OSError as exc:
        shutil.rmtree(stage, ignore_errors=True)
        raise io_error(out, exc) from exc
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
