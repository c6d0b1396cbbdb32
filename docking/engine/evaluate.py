"""Evaluating the engine: batches of p, the closed forms in lanes, and results.

:func:`evaluate` runs the engine (:mod:`docking.engine.build`) on n cases,
:func:`run` one scenario into its result records, and :func:`closed_form`
one generated closed form on a batch (the compiled lane kernel of
``generated/c/`` for long batches, else the VM).
"""

from __future__ import annotations

import functools
import math
import mmap
import sys
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from docking.engine import batch as _batch
from docking.engine import compiled as cc
from docking.engine import loader as _loader
from docking.engine.build import (
    SAMPLED,
    Compiled,
    engine_function,
    function,
    output_subset,
    profile_motion,
    split,
)
from docking.engine.core import (
    FLAGS,
    MODE_NAMES,
    Structure,
    layout,
    lever_arms,
    pack,
    slot_map,
    structure,
)
from docking.model.interrupts import raise_if_interrupted
from docking.model.results import ContactResult, LatchResult
from docking.model.validate import InputError, check_finite, extreme_inputs
from docking.phases import maneuver as mv

# --------------------------------------------------------------------------
# evaluation and results
# --------------------------------------------------------------------------


#: Cases per call of the engine mapped over a batch in :func:`evaluate`
#: (``Function.map``, serial: the same compiled code per case, one call per block).
BLOCK = 32


def evaluate(
    st: Structure,
    p: np.ndarray,
    *,
    outputs: Sequence[str] | None = None,
    compiled: Compiled = False,
    compiler: str | None = None,
    index: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The engine on n cases: p (n, size) -> {output: (n, rows * columns)}.

    The function is mapped (serially) over blocks of :data:`BLOCK` cases, one
    call per block through zero-copy buffers; each maneuver is its own
    adaptive integration, so a case's numbers do not depend on the batch.
    ``outputs`` restricts the function (:func:`function`); the outputs it
    shares with the full function have the same bits.  Column-major per
    case: a sampled output's row is its columns (samples) one after another.
    ``index`` names the cases in error messages (default 0 ... n-1).
    """
    names = output_subset(st, outputs)
    fn = engine_function(st, compiled, compiler, names)[0]
    names_, sizes = _ports_out(fn)
    p = np.ascontiguousarray(np.atleast_2d(p), dtype=float)
    n = p.shape[0]
    res = [np.empty((n, sz)) for sz in sizes]
    index = np.arange(n) if index is None else index
    if st.maneuver and st.method == "cvodes":  # one case at a time, its steps counted
        _evaluate_counted(st, p, dict(zip(names_, res, strict=True)), index)
        return dict(zip(names_, res, strict=True))
    for b0 in range(0, n, BLOCK):
        b1 = min(n, b0 + BLOCK)
        buf, trigger = _mapped(fn, b1 - b0).buffer()
        buf.set_arg(0, memoryview(p[b0:b1]))
        for k, r in enumerate(res):
            buf.set_res(k, memoryview(r[b0:b1]))
        try:
            trigger()
            failed = buf.ret() != 0
        except RuntimeError:
            failed = True
        if failed:  # find the case, one at a time (unless it was an interrupt)
            raise_if_interrupted()
            _evaluate_one_by_one(st, fn, p, res, b0, b1, index)
    return dict(zip(names_, res, strict=True))


def _evaluate_counted(st, p, res: dict[str, np.ndarray], index) -> None:
    """:func:`evaluate` of a CVODES structure: each case through
    :func:`_call_counted` (the budget checked in total), the outputs asked for
    taken from the full result."""
    plan = _plan(st, function(st))
    for j in range(p.shape[0]):
        case = f"sample {int(index[j])}: "
        try:
            flat = _call_counted(st, plan, p[j], case)
        except RuntimeError as exc:
            raise mv.integration_failure(float(p[j, plan.T]), case) from exc
        views = _views(plan, flat)
        for name, r in res.items():
            r[j] = views[name]


@functools.lru_cache(maxsize=64)
def _mapped(fn: ca.Function, n: int) -> ca.Function:
    return fn.map(n, "serial")


def _evaluate_one_by_one(st, fn, p, res, b0, b1, index) -> None:
    buf, trigger = fn.buffer()
    for j in range(b0, b1):
        buf.set_arg(0, memoryview(p[j]))
        for k, r in enumerate(res):
            buf.set_res(k, memoryview(r[j]))
        try:
            trigger()
            failed = buf.ret() != 0
        except RuntimeError as exc:
            raise RuntimeError(
                f"engine: the evaluation failed in case {int(index[j])}: {exc}"
            ) from exc
        if failed:
            T = float(p[j, slot_map(st)["T"].start]) if st.maneuver else float("nan")
            raise mv.integration_failure(T, f"sample {int(index[j])}: ")


# --------------------------------------------------------------------------
# the closed-form parts, batched (contact(), latch())
# --------------------------------------------------------------------------

#: Batches at least this long run a closed form through its compiled lane
#: kernel (:func:`docking.engine.compiled.lane_kernel`: ``generated/c/<name>_lanes.c``,
#: four cases per SIMD pass, the last block padded); shorter ones, or any
#: batch without a C compiler, through the VM path of :mod:`docking.engine.batch`.
CLOSED_FORM_BLOCK = 4096


#: The lane kernels loaded so far, by (name, compiler): finding one through
#: :func:`docking.engine.compiled.lane_kernel` hashes its C source, a
#: millisecond per call of a long closed form (a kernel not found is looked
#: for again: it may be built later).
_KERNELS: dict[tuple[str, str | None], cc.LaneKernel] = {}


def _closed_form_kernel(name: str, compiler: str | None, build: bool):
    kernel = _KERNELS.get((name, compiler))
    if kernel is None:
        kernel = cc.lane_kernel(f"{name}_lanes", compiler=compiler, flags=FLAGS, build=build)
        if kernel is not None:
            _KERNELS[(name, compiler)] = kernel
    return kernel


def closed_form(
    name: str,
    args: Mapping[str, np.ndarray],
    batch: int | None,
    *,
    compiled: Compiled = True,
    compiler: str | None = None,
) -> dict[str, np.ndarray]:
    """A generated closed form (``contact_prescribed``, ``latch``, ...) on
    validated arrays, as :func:`docking.engine.batch.evaluate` (same arguments and
    shapes): batches of at least :data:`CLOSED_FORM_BLOCK` cases run through
    the compiled lane kernel (compiled once per machine when ``compiled`` is
    True), small batches through the VM.  The caller's arrays are read in
    place (one case broadcast over the batch is read with stride 0)."""
    return closed_form_checked(name, args, batch, compiled=compiled, compiler=compiler)[0]


def closed_form_checked(
    name: str,
    args: Mapping[str, np.ndarray],
    batch: int | None,
    *,
    compiled: Compiled = True,
    compiler: str | None = None,
    extras: Sequence[str] = (),
    min_batch: int = CLOSED_FORM_BLOCK,
) -> tuple[dict[str, np.ndarray], bool]:
    """:func:`closed_form`, and whether every output is known to be finite
    (the compiled kernel checks as it writes; False means not known).

    ``extras`` names the outputs the lane kernel adds after the closed
    form's own (derive/emit/lanes.py, e.g. the impact's ``separation_rate``),
    in order: returned too when the kernel ran, absent otherwise (the VM
    path evaluates the closed form alone).  A kernel's extra outputs not
    named go to a scratch.  ``min_batch`` is the shortest batch run through
    the lane kernel (a caller that compiles C anyway may take it lower: the
    kernel's numbers are the VM's, bit for bit)."""
    gen = _loader.load(name)
    n = 0 if batch is None else batch
    kernel = None
    if compiled and n >= min_batch:
        kernel = _closed_form_kernel(name, compiler, compiled is True)
    if kernel is None:
        return _batch.evaluate(gen, args, batch), False
    ins = [np.ascontiguousarray(args[pname], dtype=float) for pname, _, _ in gen.inputs]
    sizes = [shape[0] * shape[1] for _, shape, _ in gen.outputs]
    more = kernel.sizes_out[len(sizes) :]
    if len(extras) > len(more):
        raise ValueError(f"{name}: the lane kernel has {len(more)} extra outputs, not {extras}")
    zero = _zero_outputs(name)
    kept = sum(s for s, z in zip(sizes, zero, strict=True) if not z) + sum(more[: len(extras)])
    block = _output_block(name, n * kept)
    out, into, start = {}, [], 0
    for (pname, shape, _), size, z in zip(gen.outputs, sizes, zero, strict=True):
        logical = (n, *_loader.logical_shape(shape))
        if z:
            # an output that is zero by construction (the point impact's
            # torque): the kernel writes it to a scratch of one case, and the
            # result is a fresh zero array, not n cases written to memory
            into.append(np.empty(size))
            out[pname] = _zeros(logical)
            continue
        out[pname] = block[start : start + n * size].reshape(logical)
        into.append(out[pname])
        start += n * size
    for k, size in enumerate(more):
        if k >= len(extras):
            into.append(np.empty(size))
            continue
        out[extras[k]] = block[start : start + n * size].reshape((n, size) if size > 1 else (n,))
        into.append(out[extras[k]])
        start += n * size
    return out, kernel(n, ins, into) < 0


#: Zero outputs at least this large [bytes] are fresh anonymous memory.
_MAPPED_ZEROS = 1 << 20


def _zeros(shape: tuple[int, ...]) -> np.ndarray:
    """A writable array of zeros.  A large one is fresh anonymous memory,
    whose pages the OS hands out zero-filled when first touched: calloc from
    a heap that has held large arrays before clears the memory itself, a
    write of every byte (a millisecond per output at 10^5 cases)."""
    size = math.prod(shape)
    if size * 8 < _MAPPED_ZEROS:
        return np.zeros(shape)
    return np.frombuffer(mmap.mmap(-1, size * 8), dtype=float).reshape(shape)


@functools.cache
def _zero_outputs(name: str) -> tuple[bool, ...]:
    """Which outputs of the generated function ``name`` are zero in every entry
    by construction (its expressions, not a value at some point)."""
    fn = _loader.load(name).function
    if not fn.is_a("SXFunction"):
        return (False,) * fn.n_out()
    return tuple(all(x[i].is_zero() for i in range(x.numel())) for x in fn.call(fn.sx_in()))


#: The last output block of each closed form, recycled by the next call of
#: the same size once no result array of it is alive (the arrays are views of
#: it, so its reference count says so): a fresh block of a large batch costs a
#: page fault per 4 KiB, a quarter of the kernel's time.
_BLOCKS: dict[str, np.ndarray] = {}


def _free_references() -> int:
    """What ``sys.getrefcount`` says of a block nothing else refers to, at the
    program point of the check in :func:`_output_block` (the same code shape:
    held by a dict, read into a local)."""
    blocks = {"probe": np.empty(1)}
    block = blocks.get("probe")
    return sys.getrefcount(block)


_FREE = _free_references()


def _output_block(name: str, size: int) -> np.ndarray:
    block = _BLOCKS.get(name)
    # a result array alive (a view of the block) holds one more reference
    if block is None or block.size != size or sys.getrefcount(block) > _FREE:
        block = np.empty(size)
        _BLOCKS[name] = block
    return block


def unpack(st: Structure, outputs: Mapping[str, Any], p: np.ndarray) -> dict[str, dict]:
    """One case's outputs (names -> DM or flat arrays) as numpy arrays, per phase.

    Returns ``{"contact": {...}, "maneuver": {...}, "latch": {...}}`` (phases
    the structure has): vectors (3,), sampled outputs (samples, ...), matrices
    (3, 3) or (samples, 3, 3), with ``maneuver["t"]`` and ``["lever_arm"]``.
    """
    p = np.asarray(p, dtype=float).reshape(-1)
    out: dict[str, dict] = {"contact": {}}
    for name, val in outputs.items():
        phase, key = name.split("_", 1)
        a = np.asarray(val, dtype=float)
        a = a.reshape(-1, order="F")  # a DM (rows x columns) or a column-major row
        if phase == "maneuver" and key in SAMPLED:
            a = a.reshape(st.samples, a.size // st.samples)  # column-major (rows, samples)
            if key == "C":
                a = a.reshape(st.samples, 3, 3)
            elif key == "control_force":
                a = a.reshape(st.samples, st.n_forces, 3)
        elif a.size == 1:
            a = a.reshape(())
        out.setdefault(phase, {})[key] = a
    if st.maneuver:
        L = slot_map(st)
        T = p[L["T"].start]
        m = out["maneuver"]
        m["t"] = np.linspace(0.0, T, st.samples)
        m["lever_arm"] = lever_arms(st, p, m.get("q"), m.get("C"))
    return out


def results(st: Structure, outputs: Mapping[str, Any], p: np.ndarray):
    """(ContactResult, ManeuverResult | None, LatchResult | None) of one case."""

    d = unpack(st, outputs, p)
    c = contact_result(st, d["contact"], p)
    if not st.maneuver:
        return c, None, None
    m = d["maneuver"]
    man = mv.ManeuverResult(**{k: m[k] for k in _field_names(mv.ManeuverResult) if k in m})
    lat = None
    if st.latch:
        la = d["latch"]
        lat = LatchResult(**{k: la[k] for k in _field_names(LatchResult)})
    return c, man, lat


def contact_result(st: Structure, values: Mapping[str, np.ndarray], p: np.ndarray):
    """The :class:`ContactResult` of one case's contact outputs (names without
    ``contact_``).  An impact's ``mode_codes`` become ``modes`` (the names of
    :data:`~docking.engine.core.MODE_NAMES`, in order) and ``separating`` is
    u+ . n > 0 (n the normalised ``normal`` of p); fields ContactResult does
    not have are left out."""
    d = dict(values)
    if st.model == "impact":
        codes = np.asarray(d.pop("mode_codes")).reshape(-1)
        d["modes"] = tuple(MODE_NAMES[int(k)] for k in codes if int(k) in MODE_NAMES)
        sl = slot_map(st)["normal"]
        n = np.asarray(p, dtype=float).reshape(-1)[sl.start : sl.stop]
        d["separating"] = bool(float(np.asarray(d["separation_velocity"]) @ n) > 0.0)
    names = _field_names(ContactResult)
    return ContactResult(**{k: val for k, val in d.items() if k in names})


@functools.cache
def _field_names(cls) -> tuple[str, ...]:
    """A result dataclass's field names (the keys :func:`unpack` must provide)."""
    from dataclasses import fields

    return tuple(f.name for f in fields(cls))


def run(scenario, compiled: Compiled = "cached"):
    """One scenario through the engine: (ContactResult, ManeuverResult, LatchResult)."""
    st = structure(scenario)
    p = pack(scenario, st)
    fn, is_compiled = engine_function(st, compiled, None, None)  # a warm start builds no graph
    if not is_compiled:
        _count_vm_run(st)
    plan = _plan(st, fn)
    try:
        if st.maneuver and st.method == "cvodes":
            flat = _call_counted(st, plan, p)
        else:
            flat = _call_flat(fn, plan, p)
    except RuntimeError as exc:
        raise_if_interrupted()
        extreme = extreme_inputs(_named_inputs(st, p), None)
        if extreme:
            raise InputError(
                extreme[0].split(":", 1)[0],
                f"drives the maneuver out of floating-point range ({exc}): " + "; ".join(extreme),
            ) from exc
        if st.maneuver:
            raise mv.integration_failure(float(p[plan.T])) from exc
        raise
    return _checked_results(st, plan, flat, p)


def _checked_results(st: Structure, plan, flat: np.ndarray, p: np.ndarray):
    """:func:`_results_of` after the checks every engine result gets: finite
    outputs (naming the inputs), and the maneuver's step-budget verdict."""
    # a finite sum has finite terms; only a non-finite one needs the element test
    if not math.isfinite(flat.sum()) and not np.all(np.isfinite(flat)):
        check_finite("docking", _views(plan, flat), _named_inputs(st, p), None)
    if st.maneuver:
        # the step-budget verdict of maneuver.integrate, whatever the output samples
        mv.check_turns(flat[plan.Omega0], float(p[plan.T]), st.rtol, st.method)
    return _results_of(st, plan, flat, p)


def run_many(scenarios: Sequence, compiled: Compiled = True) -> list[tuple]:
    """Scenarios of ONE structure through the engine mapped over the batch
    (:func:`evaluate`): one (ContactResult, ManeuverResult, LatchResult) each,
    the same numbers as :func:`run` of each.  ``compiled=True`` compiles the
    engine once per machine (announced on stderr)."""
    st = structure(scenarios[0])
    P = np.stack([pack(sc, st) for sc in scenarios])
    fn, _ = engine_function(st, compiled, None, None)
    plan = _plan(st, fn)
    out = evaluate(st, P, compiled=compiled)
    flat = np.concatenate([out[name] for name in _ports_out(fn)[0]], axis=1)
    return [_checked_results(st, plan, flat[j], P[j]) for j in range(P.shape[0])]


#: VM runs of one structure by :func:`run` after which it suggests the compiled engine.
VM_HINT_AFTER = 20
_VM_RUNS: dict[Structure, int] = {}


def _count_vm_run(st: Structure) -> None:
    """The N-th VM run of one structure in a process says, once, how to get the
    compiled engine (a loop over ``simulate()`` never compiles by itself: a
    silent multi-second compile inside a user's loop would be a surprise)."""
    n = _VM_RUNS[st] = _VM_RUNS.get(st, 0) + 1
    if n == VM_HINT_AFTER:
        print(
            f"docking: simulate() has run this scenario structure {n} times on the CasADi "
            "virtual machine; docking.simulate_many(scenarios) runs many at once on the "
            "compiled engine, and `docking compile SCENARIO` builds it ahead of time "
            "(once per machine)",
            file=sys.stderr,
        )


def _named_inputs(st: Structure, p: np.ndarray) -> list[tuple[str, np.ndarray, int]]:
    """The slots of p as (field, value, ndim), for the error messages."""
    return [
        (s.key or s.name, p[s.start : s.stop].reshape(s.shape), len(s.shape)) for s in layout(st)
    ]


@dataclass(frozen=True)
class _Plan:
    """Where each output of one engine function lies in its flat result, and
    the shape :func:`unpack` gives it: computed once per function, so a call
    only slices."""

    names: tuple[str, ...]
    sizes: tuple[int, ...]
    total: int
    #: (phase, key, start, stop, shape) per output
    fields: tuple[tuple[str, str, int, int, tuple[int, ...]], ...]
    T: int  #: index of T in p (-1 without a maneuver)
    Omega0: slice  #: contact_Omega0 in the flat result
    levers: tuple[int, ...]  #: start of each force's lever arm in p


_PLANS: dict[tuple, tuple[ca.Function, _Plan]] = {}


def _plan(st: Structure, fn: ca.Function) -> _Plan:
    key = (st, id(fn))
    hit = _PLANS.get(key)
    if hit is not None and hit[0] is fn:  # (an id is unique only while fn lives)
        return hit[1]
    names, sizes = _ports_out(fn)
    fields, k0 = [], 0
    for name, sz in zip(names, sizes, strict=True):
        phase, key_ = name.split("_", 1)
        if phase == "maneuver" and key_ in SAMPLED:
            shape: tuple[int, ...] = (st.samples, sz // st.samples)
            if key_ == "C":
                shape = (st.samples, 3, 3)
            elif key_ == "control_force":
                shape = (st.samples, st.n_forces, 3)
        else:
            shape = () if sz == 1 else (sz,)
        fields.append((phase, key_, k0, k0 + sz, shape))
        k0 += sz
    om = next((a, b) for ph, k_, a, b, _ in fields if (ph, k_) == ("contact", "Omega0"))
    L = slot_map(st)
    plan = _Plan(
        tuple(names),
        tuple(sizes),
        k0,
        tuple(fields),
        L["T"].start if st.maneuver else -1,
        slice(*om),
        tuple(L[f"force[{k}].lever_arm"].start for k in range(st.n_forces)),
    )
    _PLANS[key] = (fn, plan)
    return plan


def _views(plan: _Plan, flat: np.ndarray) -> dict[str, np.ndarray]:
    return {f"{phase}_{key}": flat[a:b] for phase, key, a, b, _ in plan.fields}


_TLS = threading.local()


def _call_flat(fn: ca.Function, plan: _Plan, p: np.ndarray) -> np.ndarray:
    """One case: every output, column-major, in one new flat array.

    The buffer of ``fn`` (its argument and result pointers set once) is kept
    per thread, and the result copied out of it: a copy of the outputs costs
    less than pointing the buffer at new arrays."""
    bufs = getattr(_TLS, "buffers", None)
    if bufs is None:
        bufs = _TLS.buffers = {}
    entry = bufs.get(id(fn))
    if entry is None or entry[0] is not fn:
        buf, trigger = fn.buffer()
        arg = np.empty(fn.numel_in(0))
        work = np.empty(plan.total)
        buf.set_arg(0, memoryview(arg))
        k0 = 0
        for k, sz in enumerate(plan.sizes):
            buf.set_res(k, memoryview(work[k0 : k0 + sz]))
            k0 += sz
        entry = bufs[id(fn)] = (fn, buf, trigger, arg, work)
    _, buf, trigger, arg, work = entry
    arg[:] = p
    trigger()
    if buf.ret() != 0:
        raise RuntimeError("engine: the integrator failed (step limit or step size underflow)")
    return work.copy()


def _call_counted(st: Structure, plan: _Plan, p: np.ndarray, case: str = "") -> np.ndarray:
    """One CVODES case: :func:`_call_flat`'s flat result, through the engine
    cut at its integrator (:func:`split`: the same operations, so the same
    numbers), so that the integrator's own step count can be checked against
    the budget in total (:func:`docking.phases.maneuver.check_steps`): CVODES's
    ``max_num_steps`` counts per output interval, and the integrator inside
    one graph reports no count.  A failed integration raises RuntimeError."""
    sp = split(st)
    shape = (profile_motion(st), st.forces, st.samples, st.rtol, st.method, st.first_integral)
    integ = mv.model(*shape).integrator
    x0, P = sp.pre(p)
    T = float(p[plan.T])
    mv.budget_first(shape, x0, P, T, case, named=False)
    xs = mv.counted_call(integ, x0, P, T, case, named=False)
    out = sp.post(p=p, P=P, xs=xs)
    return np.concatenate([np.asarray(out[k], dtype=float).ravel(order="F") for k in plan.names])


def _results_of(st: Structure, plan: _Plan, flat: np.ndarray, p: np.ndarray):
    """(ContactResult, ManeuverResult | None, LatchResult | None) from a flat
    result (the arrays are views of it), as :func:`results` of :func:`unpack`."""

    d: dict[str, dict] = {"contact": {}, "maneuver": {}, "latch": {}}
    for phase, key, a, b, shape in plan.fields:
        d[phase][key] = flat[a:b].reshape(shape)
    c = contact_result(st, d["contact"], p)
    if not st.maneuver:
        return c, None, None
    m = d["maneuver"]
    m["t"] = np.linspace(0.0, p[plan.T], st.samples)
    if st.force_bodies:  # forces on m move with it: q + C L
        m["lever_arm"] = lever_arms(st, p, m["q"], m["C"])
    else:
        levers = np.empty((st.n_forces, 3))
        for k, a in enumerate(plan.levers):
            levers[k] = p[a : a + 3]
        m["lever_arm"] = np.broadcast_to(levers, (st.samples, st.n_forces, 3)).copy()
    man = mv.ManeuverResult(**{k: m[k] for k in _field_names(mv.ManeuverResult) if k in m})
    lat = LatchResult(**d["latch"]) if st.latch else None
    return c, man, lat


@functools.lru_cache(maxsize=64)
def _ports_out(fn: ca.Function) -> tuple[list[str], list[int]]:
    return fn.name_out(), [fn.numel_out(k) for k in range(fn.n_out())]
