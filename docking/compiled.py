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
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import casadi as ca

DEFAULT_FLAGS: tuple[str, ...] = ("-O2",)

_NOTIFIED: set[str] = set()
_LOADED: dict[tuple, ca.Function] = {}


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
        exe = shutil.which(cc)
        if exe is None:
            _notice(cc, f"C compiler {cc!r} not found")
            return fn, False
        try:
            _build(source, lib, exe, flags)
        except (OSError, subprocess.CalledProcessError) as exc:
            detail = getattr(exc, "stderr", "") or str(exc)
            first = (detail.strip().splitlines() or [""])[0][:200]
            _notice(cc, f"compiling with {cc!r} failed ({first})")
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


def _build(source: str, lib: Path, exe: str, flags: Sequence[str]) -> None:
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


__all__ = [
    "DEFAULT_FLAGS",
    "cache_dir",
    "compile_function",
    "compile_keyed",
    "compiler_command",
    "mapped",
]
