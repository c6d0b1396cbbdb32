"""Batched evaluation of a generated function through zero-copy buffers.

Every port of a generated function is a column of ``n`` numbers (matrices are
flattened row-major).  ``Function.map(N)`` then takes an ``n x N`` column-major
block, which is byte-for-byte a C-ordered numpy array of shape ``(N, n)``: the
caller's arrays are handed to casadi without copying (``Function.buffer()``),
and results are written straight into preallocated numpy arrays.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping

import casadi as ca
import numpy as np

from docking._loader import Generated


@functools.lru_cache(maxsize=32)
def _mapped(fn: ca.Function, n: int) -> ca.Function:
    return fn.map(n, "serial")


def evaluate(
    gen: Generated, args: Mapping[str, np.ndarray], batch: int | None
) -> dict[str, np.ndarray]:
    """Evaluate ``gen`` on validated arrays.

    ``args[name]`` has shape ``(batch, *shape)`` or ``shape`` (broadcast over the
    batch).  Returns arrays of shape ``(batch, *shape)``, or ``shape`` when
    ``batch`` is None.
    """
    fn = gen.function
    n = 1 if batch is None else batch
    mapped = _mapped(fn, n)
    buf, trigger = mapped.buffer()
    keep: list[np.ndarray] = []
    for k, (name, shape, _) in enumerate(gen.inputs):
        size = shape[0] * shape[1]
        a = np.asarray(args[name], dtype=float)
        if batch is not None and a.ndim == len(_logical(shape)) + 1:
            a = a.reshape(n, size)
        else:
            a = np.broadcast_to(a.reshape(1, size), (n, size))
        a = np.ascontiguousarray(a)  # a no-op for C-ordered float64 input
        keep.append(a)
        buf.set_arg(k, memoryview(a))
    out: dict[str, np.ndarray] = {}
    for k, (name, shape, _) in enumerate(gen.outputs):
        res = np.empty((n, shape[0] * shape[1]))
        buf.set_res(k, memoryview(res))
        out[name] = res
    trigger()
    for name, shape, _ in gen.outputs:
        logical = _logical(shape)
        out[name] = out[name].reshape((n, *logical)) if batch is not None else out[name].reshape(logical)
    return out


def _logical(shape: tuple[int, int]) -> tuple[int, ...]:
    """(1, 1) -> (), (3, 1) -> (3,), (3, 3) -> (3, 3)."""
    if shape == (1, 1):
        return ()
    if shape[1] == 1:
        return (shape[0],)
    return shape
