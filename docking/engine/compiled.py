"""Compiled CasADi functions: C code generation, compiled once, cached on disk.

:func:`compile_function` turns a CasADi Function (typically
``Function.map(chunk)`` of a generated closed form, or an integrator's
right-hand side) into a shared library with CasADi's C code generator and
the system C compiler, and loads it back with ``casadi.external``.  The library
is cached under the user's cache directory (``$DOCKING_CACHE_DIR``, else
``$XDG_CACHE_HOME/docking``, else ``~/.cache/docking``), keyed by a hash of the
generated C source, the casadi version, the compiler and its flags; a second
process (or a Dask worker) finds it there and only loads it.

The compiler is ``compiler=`` if given, else ``$DOCKING_CC``, else ``$CC``,
else ``cc``; flags default to ``-O2`` (never ``-ffast-math``: results must stay
IEEE, within 1e-12 of the virtual machine).  Without a working compiler the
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

DEFAULT_FLAGS: tuple[str, ...] = ("-O2",)
#: C compiler flags of the compiled engine and the impact's integration (part
#: of their cache keys): no fast-math and no FMA contraction, so the compiled
#: numbers are the VM's IEEE numbers; ``-fno-semantic-interposition`` lets
#: CasADi's small helpers be inlined.
ENGINE_FLAGS: tuple[str, ...] = ("-O3", "-fno-semantic-interposition", "-ffp-contract=off")

_NOTIFIED: set[str] = set()
_LOADED: dict[tuple, ca.Function | LaneKernel] = {}  # lane kernels keyed ('lanes', ...)


def cache_dir() -> Path:
    """Where compiled libraries are kept (created on demand)."""
    env = os.environ.get("DOCKING_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "docking"


def compiler_command(compiler: str | None = None) -> str:
    """The C compiler that would be used (not checked)."""
    return compiler or os.environ.get("DOCKING_CC") or os.environ.get("CC") or "cc"


def _notice(key: str, text: str) -> None:
    if key not in _NOTIFIED:
        _NOTIFIED.add(key)
        print(f"docking: {text}; using the CasADi virtual machine (slower)", file=sys.stderr)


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
    source = _source(fn)
    h = hashlib.sha256()
    for part in (source, ca.__version__, cc, "\0".join(flags), sys.platform):
        h.update(part.encode() + b"\0")
    digest = h.hexdigest()[:24]
    key = (fn.name(), digest)
    if key in _LOADED:
        return _LOADED[key], True
    lib = cache_dir() / f"{fn.name()}-{digest}.so"
    if not lib.exists():
        if not _built(source, lib, cc, flags):
            return fn, False
    loaded = ca.external(fn.name(), str(lib))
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
) -> tuple[ca.Function, bool]:
    """Like :func:`compile_function`, but the library is found by ``key`` (a
    description of what ``make()`` builds) without building the function:
    a warm start only loads the library.  ``build=False`` never compiles
    (returns ``(None, False)`` when the library is not on disk).
    """
    cc = compiler_command(compiler)
    h = hashlib.sha256()
    for part in (*key, ca.__version__, cc, "\0".join(flags), sys.platform):
        h.update(part.encode() + b"\0")
    digest = h.hexdigest()[:24]
    lib = cache_dir() / f"{name}-{digest}.so"
    if (name, digest) in _LOADED:
        return _LOADED[(name, digest)], True
    if not lib.exists():
        if not build:
            return None, False
        import shutil  # only when building: not on a cold start's path
        import subprocess

        exe = shutil.which(cc)
        if exe is None:
            _notice(cc, f"C compiler {cc!r} not found")
            return None, False
        fn = make()
        if fn.name() != name:
            raise ValueError(f"function {fn.name()!r} built for the library {name!r}")
        try:
            _build(_source(fn), lib, exe, flags)
        except (OSError, subprocess.CalledProcessError) as exc:
            detail = getattr(exc, "stderr", "") or str(exc)
            first = (detail.strip().splitlines() or [""])[0][:200]
            _notice(cc, f"compiling with {cc!r} failed ({first})")
            return None, False
    loaded = ca.external(name, str(lib))
    _LOADED[(name, digest)] = loaded
    return loaded, True


def _built(source: str, lib: Path, cc: str, flags: Sequence[str]) -> bool:
    """Compile ``source`` into ``lib`` with ``cc``; False (after a one-line
    notice) when there is no such compiler or it fails."""
    import shutil  # only when building: not on a cold start's path
    import subprocess

    exe = shutil.which(cc)
    if exe is None:
        _notice(cc, f"C compiler {cc!r} not found")
        return False
    try:
        _build(source, lib, exe, flags)
    except (OSError, subprocess.CalledProcessError) as exc:
        detail = getattr(exc, "stderr", "") or str(exc)
        first = (detail.strip().splitlines() or [""])[0][:200]
        _notice(cc, f"compiling with {cc!r} failed ({first})")
        return False
    return True


def _build(source: str, lib: Path, exe: str, flags: Sequence[str]) -> None:
    import subprocess
    import tempfile

    lib.parent.mkdir(parents=True, exist_ok=True)
    # Build in a private temporary directory, then rename: concurrent workers
    # compiling the same function never see a half-written library.
    with tempfile.TemporaryDirectory(dir=lib.parent, prefix=".build-") as tmp:
        c_file = Path(tmp) / (lib.stem + ".c")
        c_file.write_text(source)
        out = Path(tmp) / lib.name
        subprocess.run(
            [exe, *flags, "-fPIC", "-shared", str(c_file), "-o", str(out), "-lm"],
            check=True,
            capture_output=True,
            text=True,
        )
        os.replace(out, lib)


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
        """Evaluate ``n`` cases; returns the first case with a non-finite input or
        output, or -1.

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
    h = hashlib.sha256()
    for part in ("lanes", source, cc, "\0".join(flags), sys.platform):
        h.update(part.encode() + b"\0")
    digest = h.hexdigest()[:24]
    cached = _LOADED.get(("lanes", name, digest))
    if cached is not None:
        return cached
    lib = cache_dir() / f"{name}-{digest}.so"
    if not lib.exists():
        if not build:
            return None
        if not _built(source, lib, cc, flags):
            return None
    kernel = LaneKernel(lib, name)
    _LOADED[("lanes", name, digest)] = kernel
    return kernel


__all__ = [
    "DEFAULT_FLAGS",
    "cache_dir",
    "compile_function",
    "compile_keyed",
    "compiler_command",
    "LaneKernel",
    "compile_lanes",
    "lane_kernel",
    "lane_source",
    "mapped",
]
