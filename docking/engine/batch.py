"""Batched evaluation of a generated function through zero-copy buffers.

Every port of a generated function is a column of ``n`` numbers (matrices are
flattened row-major).  ``Function.map(N)`` then takes an ``n x N`` column-major
block, which is byte-for-byte a C-ordered numpy array of shape ``(N, n)``: the
caller's arrays are handed to casadi without copying (``Function.buffer()``),
and results are written straight into preallocated numpy arrays.  A batch is
evaluated in a few pieces (see :func:`_pieces`), each a slice of those arrays.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping

import casadi as ca
import numpy as np

from docking.engine.loader import Generated, logical_shape

#: Cases per virtual-machine call: the generated function is unrolled this many
#: times (``Function.map(CHUNK, "unroll").expand()``, still an SX function run by
#: the casadi VM), which spreads the fixed cost of one call (about 10 ns per
#: port and case) over CHUNK cases.
CHUNK = 16
#: Unrolled calls per serial map: a batch is evaluated in blocks of
#: CHUNK * BLOCK cases, then the rest in power-of-two pieces, so only a few
#: maps are ever built (building a map of N cases costs ~3 us per case).
BLOCK = 256


@functools.lru_cache(maxsize=64)
def unrolled(fn: ca.Function) -> ca.Function:
    return fn.map(CHUNK, "unroll").expand()


@functools.lru_cache(maxsize=256)
def _mapped(fn: ca.Function, n: int) -> ca.Function:
    return fn.map(n, "serial")


def _pieces(fn: ca.Function, n: int) -> list[tuple[ca.Function, int]]:
    """Cover ``n`` cases with maps of the unrolled function (blocks of BLOCK
    chunks, then power-of-two numbers of chunks) and of ``fn`` (the last
    ``n % CHUNK`` cases, in power-of-two pieces)."""
    out: list[tuple[ca.Function, int]] = []
    chunks, tail = divmod(n, CHUNK)
    if chunks:
        flat = unrolled(fn)
        blocks, rest = divmod(chunks, BLOCK)
        out += [(_mapped(flat, BLOCK), BLOCK * CHUNK)] * blocks
        bit = BLOCK
        while rest:
            bit //= 2
            if rest >= bit:
                out.append((_mapped(flat, bit), bit * CHUNK))
                rest -= bit
    bit = CHUNK
    while tail:
        bit //= 2
        if tail >= bit:
            out.append((_mapped(fn, bit), bit))
            tail -= bit
    return out


def evaluate(
    gen: Generated, args: Mapping[str, np.ndarray], batch: int | None
) -> dict[str, np.ndarray]:
    """Evaluate ``gen`` on validated arrays.

    ``args[name]`` has shape ``(batch, *shape)`` or ``shape`` (broadcast over the
    batch).  Returns arrays of shape ``(batch, *shape)``, or ``shape`` when
    ``batch`` is None.  Batched arguments and results are handed to casadi as
    slices of the caller's arrays (no copies); a broadcast argument is tiled
    once to the largest piece.
    """
    n = 1 if batch is None else batch
    pieces = _pieces(gen.function, n)
    widest = max(cases for _, cases in pieces)
    ins: list[tuple[np.ndarray, bool]] = []
    for name, shape, _ in gen.inputs:
        size = shape[0] * shape[1]
        a = np.asarray(args[name], dtype=float)
        if batch is not None and a.ndim == len(logical_shape(shape)) + 1:
            ins.append((np.ascontiguousarray(a.reshape(n, size)), True))  # no-op if C-ordered
        else:
            ins.append(
                (np.ascontiguousarray(np.broadcast_to(a.reshape(1, size), (widest, size))), False)
            )
    out = {name: np.empty((n, shape[0] * shape[1])) for name, shape, _ in gen.outputs}
    outs = list(out.values())
    buffers: dict[int, tuple] = {}
    start = 0
    for mapped, cases in pieces:
        key = id(mapped)
        if key not in buffers:
            buffers[key] = mapped.buffer()
        buf, trigger = buffers[key]
        stop = start + cases
        for k, (a, batched) in enumerate(ins):
            buf.set_arg(k, memoryview(a[start:stop] if batched else a[:cases]))
        for k, res in enumerate(outs):
            buf.set_res(k, memoryview(res[start:stop]))
        trigger()
        start = stop
    for name, shape, _ in gen.outputs:
        logical = logical_shape(shape)
        out[name] = (
            out[name].reshape((n, *logical)) if batch is not None else out[name].reshape(logical)
        )
    return out
