"""Compiled CasADi functions: C code generation, compiled once, cached on disk.

:func:`compile_function` turns a CasADi Function (typically
``Function.map(chunk)`` of a generated closed form, or an integrator's
right-hand side) into a shared library with CasADi's C code generator and
the system C compiler, and loads it back with ``casadi.external``.  The library
is cached under the user's cache directory (``$DOCKING_CACHE_DIR``, else
``$XDG_CACHE_HOME/docking`` when absolute, else ``~/.cache/docking``: see
:func:`cache_dir`), keyed by a hash of the
generated C source, the casadi version, the compiler and its flags; a second
process (or a Dask worker) finds it there and only loads it.  Beside every
library, ``<lib>.ports`` records its size, SHA-256, symbol and port
signature; a library is loaded only when it matches its record (checked
before dlopen: a damaged library can crash the dynamic loader), else it is
rebuilt once, with a one-line notice, or the VM answers.  Build directories
of compiles that were killed are removed on the next start.

The compiler is ``compiler=`` if given, else ``$DOCKING_CC``, else ``$CC``,
else ``cc``; flags default to ``-O2`` (never ``-ffast-math``: results must stay
IEEE, within 1e-12 of the virtual machine).  ``$DOCKING_OPT_LEVEL`` (1, 2 or
3) sets the optimisation level of every library instead of its own
(:func:`effective_flags`): IEEE arithmetic without contraction gives the same
numbers at every level, so only the compile and run times change (any other
value is ignored with a notice).  Without a working compiler the
functions fall back, with a one-line notice on stderr, to the CasADi virtual
machine: slower, same numbers.

Lane kernels (:func:`lane_kernel`) are different: their C is emitted by
derive (:mod:`derive.emit.lanes`) and committed in ``generated/c/``; the
runtime only compiles that file, keyed by its hash, and loads it.  Their
numbers are the virtual machine's, bit for bit.
"""

from __future__ import annotations

import hashlib
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from docking.model import notices

DEFAULT_FLAGS: tuple[str, ...] = ("-O2",)
#: C compiler flags of the compiled engine and the impact's integration (part
#: of their cache keys): no fast-math and no FMA contraction, so the compiled
#: numbers are the VM's IEEE numbers; ``-fno-semantic-interposition`` lets
#: CasADi's small helpers be inlined.
ENGINE_FLAGS: tuple[str, ...] = ("-O3", "-fno-semantic-interposition", "-ffp-contract=off")

#: The environment variable that sets every library's optimisation level.
OPT_LEVEL_ENV = "DOCKING_OPT_LEVEL"
_OPT_LEVELS = ("1", "2", "3")


def effective_flags(flags: Sequence[str]) -> tuple[str, ...]:
    """``flags`` with the optimisation level of ``$DOCKING_OPT_LEVEL`` when it
    is set (every ``-O`` flag replaced by ``-O<level>``; one added if there is
    none).  The flags are part of a library's cache key, so libraries of
    different levels never stand in for each other.  At ``-O1`` gcc compiled the
    libraries measured 1.4 to 3.6 times faster than at the engine's ``-O3``
    and the library runs somewhat slower; the numbers are the same bits (no
    fast-math, no FMA contraction: tests/test_opt_level.py builds both and
    compares).  A value other than 1, 2 or 3 is ignored with a one-line
    notice naming the variable (as a compiler that does not work is): it
    cannot change a number, only the time a compile takes."""
    level = os.environ.get(OPT_LEVEL_ENV, "").strip()
    if not level:
        return tuple(flags)
    if level not in _OPT_LEVELS:
        key = f"opt-level:{level}"
        if key not in _NOTIFIED:
            _NOTIFIED.add(key)
            notices.warn(
                f"{OPT_LEVEL_ENV}={level!r} is not 1, 2 or 3 (the C compiler's -O level): "
                "ignored, each library is compiled at its own level"
            )
        return tuple(flags)
    kept = [f for f in flags if not _is_opt_flag(f)]
    return (f"-O{level}", *kept)


def _is_opt_flag(flag: str) -> bool:
    """``-O``, ``-O<n>``, ``-Os``, ``-Og``, ``-Oz`` or ``-Ofast``."""
    return flag in ("-O", "-Os", "-Og", "-Oz", "-Ofast") or (
        flag.startswith("-O") and flag[2:].isdigit()
    )


_NOTIFIED: set[str] = set()
_LOADED: dict[tuple, ca.Function | LaneKernel] = {}  # lane kernels keyed ('lanes', ...)


def cache_dir() -> Path:
    """Where compiled libraries are kept (created on demand):
    ``$DOCKING_CACHE_DIR`` (made absolute), else ``$XDG_CACHE_HOME/docking``
    when that is absolute (the XDG rule: a relative one is ignored), else
    ``~/.cache/docking`` of the user's home directory (from the password
    database when ``$HOME`` is empty or relative), else the system's
    temporary directory."""
    env = os.environ.get("DOCKING_CACHE_DIR")
    if env:
        return Path(env).absolute()
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg and os.path.isabs(xdg):
        return Path(xdg) / "docking"
    return _home_cache() / "docking"


def _home_cache() -> Path:
    home = os.environ.get("HOME", "")
    if not os.path.isabs(home) or home == "/":
        try:
            import pwd

            home = pwd.getpwuid(os.getuid()).pw_dir
        except (ImportError, KeyError, AttributeError):
            home = ""
    if home and os.path.isabs(home) and home != "/":
        return Path(home) / ".cache"
    import tempfile

    # no home: a private directory in the shared temporary one (another
    # user's directory of that name, or a writable one, is not trusted)
    uid = getattr(os, "getuid", lambda: -1)()
    d = Path(tempfile.gettempdir()) / f"docking-cache-{uid}"
    try:
        d.mkdir(mode=0o700, exist_ok=True)
        st = d.lstat()
        if uid >= 0 and (st.st_uid != uid or st.st_mode & 0o022 or d.is_symlink()):
            return Path(tempfile.mkdtemp(prefix="docking-cache-"))
    except OSError:
        return Path(tempfile.mkdtemp(prefix="docking-cache-"))
    return d


def compiler_command(compiler: str | None = None) -> str:
    """The C compiler that would be used (not checked)."""
    return compiler or os.environ.get("DOCKING_CC") or os.environ.get("CC") or "cc"


def _notice(key: str, text: str) -> None:
    if key not in _NOTIFIED:
        _NOTIFIED.add(key)
        notices.warn(f"{text}; using the CasADi virtual machine (slower)")


def _source(fn: ca.Function) -> str:
    cg = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
    cg.add(fn)
    return cg.dump()


def compile_function(
    fn: ca.Function,
    *,
    compiler: str | None = None,
    flags: Sequence[str] = DEFAULT_FLAGS,
) -> tuple[ca.Function, bool]:
    """``fn`` compiled to C and loaded, or ``fn`` itself when that is impossible.

    Returns ``(function, compiled)``.  The compiled function has the same
    name, ports and port names as ``fn``.
    """
    cc = compiler_command(compiler)
    flags = effective_flags(flags)
    source = _source(fn)
    h = hashlib.sha256()
    for part in (source, ca.__version__, cc, "\0".join(flags), sys.platform):
        h.update(part.encode() + b"\0")
    digest = h.hexdigest()[:24]
    key = (fn.name(), digest)
    if key in _LOADED:
        return _LOADED[key], True
    lib = cache_dir() / f"{fn.name()}-{digest}.so"
    loaded = _cached_or_built(
        fn.name(), lib, lambda: fn, cc, flags, build=True, signature=_signature(fn)
    )
    if loaded is None:
        return fn, False
    _LOADED[key] = loaded
    return loaded, True


def compile_keyed(
    name: str,
    key: Sequence[str],
    make: Callable[[], ca.Function],
    *,
    compiler: str | None = None,
    flags: Sequence[str] = DEFAULT_FLAGS,
    build: bool = True,
    announce: str | None = None,
) -> tuple[ca.Function, bool]:
    """Like :func:`compile_function`, but the library is found by ``key`` (a
    description of what ``make()`` builds) without building the function:
    a warm start only loads the library.  ``build=False`` never compiles
    (returns ``(None, False)`` when the library is not on disk).  A build says
    so first (``announce``, else a line naming the library; ``""``: the caller
    has said it).
    """
    cc = compiler_command(compiler)
    flags = effective_flags(flags)
    h = hashlib.sha256()
    for part in (*key, ca.__version__, cc, "\0".join(flags), sys.platform):
        h.update(part.encode() + b"\0")
    digest = h.hexdigest()[:24]
    if (name, digest) in _LOADED:
        return _LOADED[(name, digest)], True
    lib = cache_dir() / f"{name}-{digest}.so"
    loaded = _cached_or_built(name, lib, make, cc, flags, build=build, announce=announce)
    if loaded is None:
        return None, False
    _LOADED[(name, digest)] = loaded
    return loaded, True


# --------------------------------------------------------------------------
# The cache's integrity: every library is checked before it is loaded
# --------------------------------------------------------------------------
#
# A library in the cache is only trusted with its record ``<lib>.ports``
# (JSON, written after the library by the process that compiled it): the
# file name, the exported symbol, the size and SHA-256 of the library, and
# the port signature of its function.  The hash is checked BEFORE dlopen:
# a truncated library can raise SIGBUS inside the dynamic loader, and a
# bit-flipped one SIGILL in the first call, and neither can be caught once
# the library is mapped.  A library that fails is rebuilt once (with a
# one-line notice); if the rebuilt one fails too, the VM answers.

#: Version of the record's layout (a record of another version is stale).
RECORD_FORMAT = 1

#: A ``.build-*`` directory without a lock file is a dead build's after this long (s).
STALE_AFTER = 60.0

_CLEANED: set[Path] = set()


def record_path(lib: Path) -> Path:
    """The integrity record of the library ``lib`` (``<stem>.ports`` beside it)."""
    return lib.with_suffix(".ports")


def _signature(fn: ca.Function) -> dict:
    """A CasADi function's port signature, as JSON gives it back."""

    def ports(n, name, sp):
        return [[name(k), sp(k).size1(), sp(k).size2(), sp(k).nnz()] for k in range(n)]

    return {
        "name": fn.name(),
        "in": ports(fn.n_in(), fn.name_in, fn.sparsity_in),
        "out": ports(fn.n_out(), fn.name_out, fn.sparsity_out),
    }


def _file_digest(path: Path) -> tuple[int, str]:
    data = path.read_bytes()
    return len(data), hashlib.sha256(data).hexdigest()


def _record_problem(lib: Path, symbol: str, signature) -> str | None:
    """Why ``lib`` may not be loaded (None: its record vouches for it)."""
    import json

    rec_path = record_path(lib)
    try:
        rec = json.loads(rec_path.read_text())
    except FileNotFoundError:
        return "no integrity record"
    except (OSError, UnicodeError, ValueError) as exc:
        return f"unreadable integrity record ({type(exc).__name__})"
    if not isinstance(rec, dict) or rec.get("format") != RECORD_FORMAT:
        return "integrity record of another format"
    if rec.get("file") != lib.name or rec.get("symbol") != symbol:
        return "integrity record of another library"
    if signature is not None and rec.get("signature") != signature:
        return "port signature differs"
    try:
        size, digest = _file_digest(lib)
    except FileNotFoundError:
        return "library missing"
    except OSError as exc:
        return f"library unreadable ({exc.strerror or exc})"
    if size != rec.get("size") or digest != rec.get("sha256"):
        return f"content hash differs: {size} bytes, {rec.get('size')} recorded"
    return None


def _load(kind: str, lib: Path, symbol: str, signature):
    """Load a library its record vouches for; (object, None) or (None, why).
    Only ever called after :func:`_record_problem` found nothing."""
    if kind == "lanes":
        try:
            kernel = LaneKernel(lib, symbol)
        except (OSError, ValueError, AttributeError) as exc:
            return None, f"cannot load ({type(exc).__name__})"
        sizes = (*kernel.sizes_in, *kernel.sizes_out)
        if not (kernel.sizes_in and kernel.sizes_out and all(0 < n < 1 << 20 for n in sizes)):
            return None, "port table out of range"
        return kernel, None
    try:
        loaded = ca.external(symbol, str(lib))
    except RuntimeError as exc:
        first = (str(exc).strip().splitlines() or [""])[0][:120]
        return None, f"cannot load ({first})"
    if signature is not None and _signature(loaded) != signature:
        return None, "port signature differs"
    return loaded, None


def _loaded_verified(kind: str, lib: Path, symbol: str, signature):
    problem = _record_problem(lib, symbol, signature)
    if problem is not None:
        return None, problem
    return _load(kind, lib, symbol, signature)


def _bad_library(lib: Path, why: str, then: str) -> None:
    print(f"docking: compiled library {lib.name} failed its check ({why}); {then}", file=sys.stderr)


def _cached_or_built(
    name: str,
    lib: Path,
    make: Callable[[], ca.Function | str],
    cc: str,
    flags: Sequence[str],
    *,
    build: bool,
    signature=None,
    kind: str = "casadi",
    announce: str | None = None,
):
    """The library ``lib`` loaded after its check, else (``build``) compiled
    from ``make()`` (a Function, or the C source of a lane kernel) and loaded;
    None when that is impossible (the caller uses the VM)."""
    clean_stale(lib.parent)
    why = None
    if lib.exists() or record_path(lib).exists():
        loaded, why = _loaded_verified(kind, lib, name, signature)
        if loaded is not None:
            return loaded
    if not build:  # (the VM answers; the notice comes with a rebuild)
        return None
    if why is not None:
        _bad_library(lib, why, "rebuilding it once")
        announce = ""  # (that notice says what is being done)
    import shutil  # only when building: not on a cold start's path
    import subprocess

    exe = shutil.which(cc)
    if exe is None:
        _notice(cc, f"C compiler {cc!r} not found")
        return None
    if announce is None:
        what = "lane kernels" if kind == "lanes" else "function"
        announce = f"compiling the {what} {name} to C, once per machine (seconds to a minute)..."
    if announce:
        notices.say(announce)
    made = make()
    if kind == "lanes":  # (its record has no signature: the hash and the symbol vouch)
        source = made
    else:
        if made.name() != name:
            raise ValueError(f"function {made.name()!r} built for the library {name!r}")
        source, signature = _source(made), _signature(made)
    try:
        _build(source, lib, exe, flags, name, signature)
    except (OSError, subprocess.CalledProcessError) as exc:
        detail = getattr(exc, "stderr", "") or str(exc)
        first = (detail.strip().splitlines() or [""])[0][:200]
        _notice(cc, f"compiling with {cc!r} failed ({first})")
        return None
    loaded, why = _loaded_verified(kind, lib, name, signature)
    if loaded is None:
        _bad_library(lib, why, "using the CasADi virtual machine (slower)")
    return loaded


def _build(source: str, lib: Path, exe: str, flags: Sequence[str], symbol: str, signature) -> None:
    import json
    import subprocess
    import tempfile

    lib.parent.mkdir(parents=True, exist_ok=True)
    # Build in a private temporary directory, then rename: concurrent workers
    # compiling the same function never see a half-written library.  The
    # directory's lock, held while it lives, tells clean_stale() it is in use.
    with tempfile.TemporaryDirectory(dir=lib.parent, prefix=".build-") as tmp:
        with _held_lock(Path(tmp) / ".lock"):
            c_file = Path(tmp) / (lib.stem + ".c")
            c_file.write_text(source)
            out = Path(tmp) / lib.name
            subprocess.run(
                [exe, *flags, "-fPIC", "-shared", str(c_file), "-o", str(out), "-lm"],
                check=True,
                capture_output=True,
                text=True,
            )
            size, digest = _file_digest(out)
            rec = Path(tmp) / record_path(lib).name
            record = {
                "format": RECORD_FORMAT,
                "file": lib.name,
                "symbol": symbol,
                "size": size,
                "sha256": digest,
                "signature": signature,
            }
            rec.write_text(json.dumps(record) + "\n")
            # the library first, its record last: a record vouches for a
            # library that is complete (a reader between the two renames sees
            # the old record, a mismatch, and rebuilds)
            os.replace(out, lib)
            os.replace(rec, record_path(lib))


class _held_lock:
    """An exclusive ``flock`` on ``path`` (created), held inside the ``with``;
    nothing where there is no ``fcntl`` (the age rule of clean_stale applies)."""

    def __init__(self, path: Path):
        self.path, self.fd = path, None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:
            return self
        self.fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o600)
        fcntl.flock(self.fd, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)
        return False


def _lock_free(lock: Path) -> bool | None:
    """Whether nobody holds ``lock`` (True), someone does (False), or it is not
    there / cannot be tested (None)."""
    try:
        import fcntl
    except ImportError:
        return None
    try:
        fd = os.open(lock, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    finally:
        os.close(fd)  # (closing releases the probe's lock)
    return True


def clean_stale(directory: Path) -> None:
    """Remove what dead processes left in the cache ``directory``: build
    directories whose lock nobody holds (or, without a lock file, older than
    :data:`STALE_AFTER` s).  Once per directory per process; never fails."""
    import time

    directory = Path(directory)
    if directory in _CLEANED:
        return
    _CLEANED.add(directory)
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return
    now = time.time()
    for e in entries:
        try:
            if e.name.startswith(".build-") and e.is_dir(follow_symlinks=False):
                lock = Path(e.path) / ".lock"
                free = _lock_free(lock)
                old = now - e.stat(follow_symlinks=False).st_mtime > STALE_AFTER
                # a lock file not yet locked by its new owner is a few
                # microseconds old: a free lock counts only once it is older
                young = free and now - lock.stat().st_mtime < 5.0
                if (free and not young) or (free is None and old):
                    import shutil

                    shutil.rmtree(e.path, ignore_errors=True)
        except OSError:
            continue


def mapped(
    fn: ca.Function,
    chunk: int,
    *,
    compiled: bool = True,
    compiler: str | None = None,
    flags: Sequence[str] = DEFAULT_FLAGS,
) -> tuple[ca.Function, bool]:
    """``fn.map(chunk)``, compiled when ``compiled`` and a compiler works.

    Returns ``(function, compiled)``.
    """
    m = fn.map(chunk, "serial")
    if not compiled:
        return m, False
    return compile_function(m, compiler=compiler, flags=flags)


# --------------------------------------------------------------------------
# Lane kernels: the C that derive emits into generated/c/, compiled and loaded
# --------------------------------------------------------------------------


def lane_source(name: str) -> str | None:
    """The committed C source of the lane kernel ``name`` (``generated/c/<name>.c``,
    written by :mod:`derive.emit.lanes`), or None when none is emitted."""
    import importlib

    pkg = importlib.import_module("docking._generated")
    init = getattr(pkg, "__file__", None)
    if init and os.path.isfile(init):
        path = Path(init).parent / "c" / f"{name}.c"
        return path.read_text() if path.is_file() else None
    from importlib import resources

    res = resources.files("docking._generated").joinpath("c", f"{name}.c")
    return res.read_text() if res.is_file() else None


class LaneKernel:
    """A compiled lane kernel (``generated/c/<name>.c``), called with numpy arrays.

    ``in[k]`` points to ``n`` cases of input port k, case i at
    ``in[k] + i * in_stride[k]`` (stride 0: one case for all); outputs alike.
    The kernel evaluates its function on every case, four cases at a time (the
    last block padded with copies of the last case)."""

    def __init__(self, lib: Path, name: str):
        import ctypes

        self._ct = ctypes
        self.name = name
        dll = ctypes.CDLL(str(lib))
        # the kernel's exported port table: n_in, n_out, then every port's size
        head = (ctypes.c_longlong * 2).in_dll(dll, f"{name}_ports")
        n_in, n_out = int(head[0]), int(head[1])
        table = (ctypes.c_longlong * (2 + n_in + n_out)).in_dll(dll, f"{name}_ports")
        self.sizes_in = tuple(int(x) for x in table[2 : 2 + n_in])
        self.sizes_out = tuple(int(x) for x in table[2 + n_in :])
        self._fn = getattr(dll, name)
        self._fn.restype = ctypes.c_longlong
        self._fn.argtypes = [ctypes.c_longlong, *[ctypes.c_void_p] * 4]

    def __call__(self, n: int, inputs: Sequence, outputs: Sequence) -> int:
        """Evaluate ``n`` cases; returns the first flagged case, or -1.  A case is
        flagged when an input or output is not finite, or when the finite
        numbers' running sum overflows (only near DBL_MAX: the caller's own
        checks then decide, as for any flagged case).

        ``inputs[k]`` is a C-contiguous float64 array holding either ``n``
        cases of port k (``n * size`` numbers) or one case for all
        (``size`` numbers); ``outputs[k]`` is a C-contiguous float64 array of
        ``n * size`` numbers, or of ``size`` (every case writes there: a scratch).
        """
        ct = self._ct
        ins = (ct.c_void_p * len(inputs))()
        st = (ct.c_longlong * len(inputs))()
        for k, (a, size) in enumerate(zip(inputs, self.sizes_in, strict=True)):
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise ValueError(f"{self.name}: input {k} is not contiguous float64")
            if a.size not in (size, n * size):
                raise ValueError(f"{self.name}: input {k} has {a.size} numbers")
            ins[k] = a.ctypes.data
            st[k] = size if a.size == n * size and n > 1 else 0
        outs = (ct.c_void_p * len(outputs))()
        ost = (ct.c_longlong * len(outputs))()
        for k, (a, size) in enumerate(zip(outputs, self.sizes_out, strict=True)):
            if a.dtype != np.float64 or not a.flags.c_contiguous or not a.flags.writeable:
                raise ValueError(f"{self.name}: output {k} is not writable contiguous float64")
            if a.size not in (size, n * size):
                raise ValueError(f"{self.name}: output {k} has {a.size} numbers")
            outs[k] = a.ctypes.data
            ost[k] = size if a.size == n * size and n > 1 else 0
        return int(self._fn(n, ins, st, outs, ost))


_SOURCES: dict[str, str | None] = {}


def lane_kernel(
    name: str,
    *,
    compiler: str | None = None,
    flags: Sequence[str] = DEFAULT_FLAGS,
    build: bool = True,
) -> LaneKernel | None:
    """The lane kernel ``name`` (its C in ``generated/c/``), compiled once and
    cached on disk, keyed by a hash of the C source, the compiler, its flags
    and the platform; None when no such kernel is emitted, without a working
    compiler, or when ``build`` is False and the library is not on disk (the
    caller then uses the virtual machine)."""
    if name not in _SOURCES:  # read once per process: not a file read per call
        _SOURCES[name] = lane_source(name)
    source = _SOURCES[name]
    if source is None:
        return None
    return compile_lanes(name, source, compiler=compiler, flags=flags, build=build)


def compile_lanes(
    name: str,
    source: str,
    *,
    compiler: str | None = None,
    flags: Sequence[str] = DEFAULT_FLAGS,
    build: bool = True,
) -> LaneKernel | None:
    """The lane kernel ``name`` of the C ``source`` (as :mod:`derive.emit.lanes`
    writes it), compiled once and cached on disk like :func:`lane_kernel`."""
    cc = compiler_command(compiler)
    flags = effective_flags(flags)
    h = hashlib.sha256()
    for part in ("lanes", source, cc, "\0".join(flags), sys.platform):
        h.update(part.encode() + b"\0")
    digest = h.hexdigest()[:24]
    cached = _LOADED.get(("lanes", name, digest))
    if cached is not None:
        return cached
    lib = cache_dir() / f"{name}-{digest}.so"
    kernel = _cached_or_built(
        name,
        lib,
        lambda: source,
        cc,
        flags,
        build=build,
        kind="lanes",
    )
    if kernel is None:
        return None
    _LOADED[("lanes", name, digest)] = kernel
    return kernel


__all__ = [
    "DEFAULT_FLAGS",
    "cache_dir",
    "clean_stale",
    "record_path",
    "compile_function",
    "compile_keyed",
    "compiler_command",
    "LaneKernel",
    "compile_lanes",
    "lane_kernel",
    "lane_source",
    "mapped",
]
