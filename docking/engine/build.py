"""The engine's graph: the whole docking as one differentiable CasADi function.

For a :class:`~docking.engine.core.Structure`, :func:`function` is
``docking_engine(p) -> outputs``: contact, Eqs. (1)-(10), V^c_0 by Eq. (12),
the maneuver, Eqs. (11)-(22), as a ``casadi.integrator`` node inside the same
graph, and latch, Eqs. (23)-(33).  It is built once per structure and cached
in the process; with ``compiled=True`` it is code-generated to C, compiled
once and kept on disk (:mod:`docking.engine.compiled`).  :func:`split` cuts it
at its integrator, for variational equations.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import casadi as ca
import numpy as np

from docking.engine import compiled as cc
from docking.engine import loader as _loader
from docking.engine.core import (
    FLAGS,
    IMPACT_STARTS,
    Structure,
    contact_generated,
    contact_ports,
    layout,
)
from docking.phases import forces as fz
from docking.phases import maneuver as mv
from docking.phases import profiles as pf


def _norm(v):
    """|v|, with a finite derivative at v = 0 (``norm_2``'s is 0/0 there, and
    a NaN in any directional derivative spoils the whole sensitivity)."""
    s2 = ca.sumsqr(v)
    return ca.if_else(s2 > 0, ca.sqrt(ca.if_else(s2 > 0, s2, 1)), 0)


class _GraphOps:
    """:func:`docking.phases.maneuver.velocity_scale`'s operations on the graph."""

    norm = staticmethod(_norm)
    max = staticmethod(ca.fmax)
    where = staticmethod(ca.if_else)


#: Sampled outputs of the maneuver (one column per sample), as ``maneuver_<name>``.
SAMPLED = (
    "Omega",
    "attitude",
    "rotation_vector",
    "control_force",
    "mechanism_force",
    "mechanism_torque",
    "VC",
    "hc",
    "Hc",
    "port_position",
    "q",
    "qdot_rel",
    "C",
    "nu",
)
#: Outputs of the latch closed form reported as ``latch_<name>``.
LATCH = ("OmegaC_T", "V_T", "U_T", "R_T", "qdot_T", "impulse", "torque", "energy_loss", "HcT")


def _restricted(fn: ca.Function, names: Sequence[str], name: str) -> ca.Function:
    """``fn`` with only the outputs ``names``: an SX function of the same
    expressions (the same operations, so the same numbers), pruned."""
    args = [ca.SX.sym(fn.name_in(k), fn.sparsity_in(k)) for k in range(fn.n_in())]
    res = fn.call(dict(zip(fn.name_in(), args, strict=True)))
    return ca.Function(name, args, [res[k] for k in names], fn.name_in(), list(names))


#: Most samples whose compiled engine has one call per sample (:func:`graph`,
#: ``unrolled``): the compile time grows faster than the calls (every output,
#: once per machine: 1.8 s with the map, 6.3 s unrolled at 201 samples, 49 s
#: at 1024), so longer grids keep the map.
UNROLL_SAMPLES = 256

#: What the latch and the end-of-maneuver outputs take from the state at T.
_END = ("Omega", "attitude", "rotation_vector", "VC", "C", "q", "qdot_rel", "nu")


@functools.cache
def graph(
    st: Structure, outputs: tuple[str, ...] | None = None, unrolled: bool = False
) -> ca.Function:
    """The engine's graph (only ``outputs``, if given).  ``unrolled``: the
    sampled outputs as one call per sample instead of one mapped call (for C
    code generation, up to :data:`UNROLL_SAMPLES` samples: a map copies P into
    a column per sample, a tenth of the samples' cost; the VM and the
    derivatives keep the compact map).  The same operations either way, so the
    same numbers."""
    L = layout(st)
    p = ca.MX.sym("p", L[-1].stop)
    x = {s.name: p[s.start : s.stop] for s in L}
    cgen = contact_generated(st.model)
    outs: dict[str, ca.MX] = {}
    impact = st.model == "impact"
    if impact:
        # the impact depends on the states before it alone; a maneuver after it
        # starts from its state (from-contact profiles: core.check_chain)
        c = cgen.function.call({name: x[name] for name, _, _ in cgen.inputs})
        if st.maneuver:
            x.update(zip(IMPACT_STARTS, _start_parameters(c), strict=True))
    if st.maneuver:
        motion_fn = pf.profile_function(st.translation, st.rotation)
        pm = ca.vertcat(*[x[name] for name, *_ in pf.parameters(st.translation, st.rotation)])
        mo0 = motion_fn.call({"t": 0.0, "p": pm, "c": ca.MX(0, 1)})
        x["qdot_c"] = mo0["sdot"]
        x["nu0"] = mo0["nu"]
    if not impact:
        c = cgen.function.call({name: x[name] for name, _, _ in cgen.inputs})
    for name, _, _ in cgen.outputs:
        outs[f"contact_{name}"] = c[name]
    if st.maneuver:
        T = x["T"]
        VC0 = _loader.load("cmc_velocity").function.call(
            {"M": x["M"], "V": c["V0"], "m": x["m"], "v": c["v0"]}
        )["VC"]
        # V_s only scales a state (VC = VC0 + ΔV V_s is exact for any V_s), so
        # its derivatives are zero; declaring them so keeps the norms' 0/0 at
        # g = 0 or ṡ(0) = 0 out of the sensitivities (docking.sensitivities).
        vs = mv.velocity_scale(mo0["q"], mo0["sdot"], x["g"], T, VC0, _GraphOps)
        vs = ca.stop_diff(vs, 1)
        forces = [x[f"force[{k}].{name}"] for k in range(st.n_forces) for name, *_ in fz.PARAMETERS]
        P = mv.parameter_vector(
            M=x["M"],
            I=x["I"],
            m=x["m"],
            i=x["i"],
            g=x["g"],
            T=T,
            vs=vs,
            VC0=VC0,
            H0c=c["H0c"],
            motion=pm,
            forces=ca.vertcat(*forces) if forces else ca.MX(0, 1),
        )
        model = mv.model(
            profile_motion(st), st.forces, st.samples, st.rtol, st.method, st.first_integral
        )
        x0 = mv.initial_state(c["Omega0"], T, st.first_integral)
        xs = model.integrator(x0=x0, p=P)["xf"]
        grid = ca.DM(mv.grid(st.samples)).T
        names = [k for k in SAMPLED if outputs is None or f"maneuver_{k}" in outputs]
        if names:
            sampled_fn = _restricted(model.per_sample, names, "maneuver_sampled")
            how = "unroll" if unrolled and st.samples <= UNROLL_SAMPLES else "serial"
            sampled = sampled_fn.map(st.samples, how).call({"tau": grid, "x": xs, "P": P})
            for name in names:
                outs[f"maneuver_{name}"] = sampled[name]
        end = _restricted(model.per_sample, _END, "maneuver_end").call(
            {"tau": grid[-1], "x": xs[:, -1], "P": P}
        )
        Omega_T = end["Omega"]
        R_T = pf.from_row_major(_loader.load("quaternion_dcm").function(end["attitude"]))
        VC_T = R_T.T @ end["VC"]  # main axes at T
        outs["maneuver_Omega_T"] = Omega_T
        outs["maneuver_VC_T"] = VC_T
        # θ(T) alone, for who needs no other sample (the sweep's θ_T): the
        # same expression at the same state as the last sample of the map
        outs["maneuver_rotation_vector_T"] = end["rotation_vector"]
        if st.latch:
            lat = _loader.load("latch").function.call(
                {
                    "M": x["M"],
                    "I": x["I"],
                    "m": x["m"],
                    "i": x["i"],
                    "C_T": end["C"],
                    "q_T": end["q"],
                    "qdot_rel_T": end["qdot_rel"],
                    "nu_T": end["nu"],
                    "Omega_T": Omega_T,
                    "VC_T": VC_T,
                    "latch_point": x["latch_point"],
                }
            )
            for name in LATCH:
                outs[f"latch_{name}"] = lat[name]
    if outputs is None and tuple(outs) != output_names(st):
        raise AssertionError(f"engine outputs {list(outs)} != output_names {output_names(st)}")
    if outputs is not None:
        unknown = sorted(set(outputs) - set(outs))
        if unknown:
            raise KeyError(f"no engine output(s) {unknown}; known: {list(outs)}")
        outs = {k: v for k, v in outs.items() if k in outputs}
    # dense ports: an identically zero output (the torque-free torque) stays a port of zeros
    outs = {k: ca.densify(v) for k, v in outs.items()}
    return ca.Function("docking_engine", [p], list(outs.values()), ["p"], list(outs))


def _start_parameters(c: dict[str, ca.MX]) -> tuple[ca.MX, ca.MX, ca.MX]:
    """(start_velocity, start_axis, start_rate) of the from-contact profiles
    from an impact's outputs: q̇_c = ``relative_velocity`` and ν0 =
    ``relative_angular_velocity`` as :func:`docking.phases.profiles.motion`
    takes them (axis ν0/|ν0|, or e_z at rest)."""
    nu0 = c["relative_angular_velocity"]
    rate = _norm(nu0)
    axis = ca.if_else(rate > 0, nu0 / ca.if_else(rate > 0, rate, 1), ca.DM([0.0, 0.0, 1.0]))
    return c["relative_velocity"], axis, rate


def profile_motion(st: Structure) -> pf.Motion:
    """The maneuver's motion of a structure, without numbers: a profile
    motion is fixed by its key, and its parameters travel in p."""
    return pf.Motion(
        pf.profile_function(st.translation, st.rotation),
        None,
        np.zeros(pf.n_params(st.translation, st.rotation)),
        np.zeros(0),
        1.0,
        ("profiles", st.translation, st.rotation),
    )


@dataclass(frozen=True)
class Split:
    """The engine of a maneuver structure cut at its integrator (:func:`split`)."""

    pre: ca.Function  #: p -> (x0, P): the integrator's initial state and parameters
    post: ca.Function  #: (p, P, xs) -> the engine's outputs, xs the states on the grid
    ode: ca.Function  #: (tau, x, P) -> ode: the right-hand side the integrator integrates
    options: dict  #: the integrator's options (method ``Structure.method``)


def _integrator_call(exprs: Sequence[ca.MX], integrator: ca.Function) -> ca.MX:
    """The output node ``xf`` of the call to ``integrator`` in an MX graph."""
    seen, stack = set(), list(exprs)
    while stack:
        e = stack.pop()
        if hash(e) in seen:  # the node's identity
            continue
        seen.add(hash(e))
        if e.is_output() and e.dep(0).is_call():
            call = e.dep(0)
            if call.which_function().name() == integrator.name() and e.which_output() == 0:
                return e
        stack.extend(e.dep(k) for k in range(e.n_dep()))
    raise ValueError("engine: no call to the maneuver's integrator in the graph")


@functools.cache
def split(st: Structure) -> Split:
    """The engine of ``st`` (a maneuver) cut at its integrator node, for
    variational (sensitivity) equations built around it: ``post(p, P, xs)`` is
    the engine's graph with the integrator's parameters P and its output xs
    as inputs, so ``post(p, P, integrate(x0, P))`` with ``x0, P = pre(p)`` is
    ``function(st)(p)``, the same operations.  (P is an input of ``post`` so
    that what P holds without derivatives, V_s, stays out of its Jacobian.)"""
    if not st.maneuver:
        raise ValueError("engine.split: the structure has no maneuver")
    fn = graph(st)
    model = mv.model(
        profile_motion(st), st.forces, st.samples, st.rtol, st.method, st.first_integral
    )
    p = fn.mx_in(0)
    outs = fn.call([p], True, False)  # inlined: the integrator is one call node in it
    xf = _integrator_call(outs, model.integrator)
    call = xf.dep(0)
    names = model.integrator.name_in()
    x0, P = call.dep(names.index("x0")), call.dep(names.index("p"))
    xs, Ps = ca.MX.sym("xs", xf.sparsity()), ca.MX.sym("P", P.sparsity())
    cut = ca.graph_substitute(outs, [xf, P], [xs, Ps])
    return Split(
        ca.Function("docking_engine_pre", [p], [x0, P], ["p"], ["x0", "P"]),
        ca.Function("docking_engine_post", [p, Ps, xs], cut, ["p", "P", "xs"], fn.name_out()),
        mv.ode_function(profile_motion(st), st.forces, st.first_integral),
        mv.integrator_options(st.method, st.rtol),
    )


@functools.lru_cache(maxsize=64)
def output_names(st: Structure) -> tuple[str, ...]:
    """Names of the engine function's outputs, in order (from the generated
    ports, without building the graph; :func:`graph` checks it builds them so)."""
    names = [f"contact_{n}" for n, _, _ in contact_ports(st.model).outputs]
    if st.maneuver:
        names += [f"maneuver_{k}" for k in SAMPLED]
        names += ["maneuver_Omega_T", "maneuver_VC_T", "maneuver_rotation_vector_T"]
        if st.latch:
            names += [f"latch_{k}" for k in LATCH]
    return tuple(names)


@functools.cache
def sources_digest(extra: tuple[str, ...] = ()) -> str:
    """The generated functions and the engine's sources (plus the ``extra``
    modules, dotted names, that build on it): what a graph is made of, for
    the keys of compiled libraries."""
    h = hashlib.sha256()
    h.update(repr(sorted(_loader.manifest()["files"].items())).encode())
    for name in (*ENGINE_SOURCES, *extra):
        mod = sys.modules.get(name) or importlib.import_module(name)
        h.update(Path(mod.__file__).read_bytes())
    # the runtime impact contact and the modules it is built from (impact*.py)
    for path in sorted(Path(pf.__file__).parent.glob("impact*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


#: The modules a compiled engine library is built from (its cache key hashes them).
ENGINE_SOURCES = (
    "docking.engine.core",
    __name__,
    mv.__name__,
    pf.__name__,
    "docking.phases.bezier",
    "docking.model.rotations",
    fz.__name__,
    cc.__name__,
)


def _cache_key(st: Structure) -> list[str]:
    # The integrator's options (tolerances, step budget) are baked into the library.
    opts = mv.integrator_options(st.method, st.rtol) if st.maneuver else {}
    return [repr(st), sources_digest(), repr(sorted(opts.items()))]


Compiled = bool | Literal["cached"]


def function(
    st: Structure,
    compiled: Compiled = False,
    compiler: str | None = None,
    outputs: Sequence[str] | None = None,
) -> ca.Function:
    """The engine ``docking_engine(p) -> outputs`` of a structure.

    ``compiled``: False, the CasADi VM; True, C code generated and compiled
    once (disk-cached; the VM when no C compiler works); ``"cached"``, the
    compiled library if it is already on disk, else the VM.  CVODES cannot be
    code-generated, so ``method="cvodes"`` always runs in the VM.
    ``outputs``: only these outputs (in the order of :func:`output_names`);
    what they do not need is not computed.
    """
    return engine_function(st, compiled, compiler, output_subset(st, outputs))[0]


def output_subset(st: Structure, outputs: Sequence[str] | None) -> tuple[str, ...] | None:
    """``outputs`` checked and in the order of :func:`output_names` (None: all)."""
    if outputs is None:
        return None
    want = set(outputs)
    unknown = sorted(want - set(output_names(st)))
    if unknown:
        raise KeyError(f"no engine output(s) {unknown}; known: {output_names(st)}")
    return tuple(k for k in output_names(st) if k in want)


def is_compiled(
    st: Structure,
    compiled: Compiled = True,
    compiler: str | None = None,
    outputs: Sequence[str] | None = None,
) -> bool:
    """Whether :func:`function` returns a compiled library for these arguments
    (builds and compiles it if ``compiled`` is True)."""
    return engine_function(st, compiled, compiler, output_subset(st, outputs))[1]


def engine_function(
    st: Structure,
    compiled: Compiled,
    compiler: str | None,
    outputs: tuple[str, ...] | None,
) -> tuple[ca.Function, bool]:
    # Loaded libraries are remembered per cache location and compiler; a failed
    # attempt is not, so a compiler or a library that appears later is used.
    if not compiled or st.method == "cvodes":
        return graph(st, outputs), False
    env = tuple(
        os.environ.get(k)
        for k in ("DOCKING_CACHE_DIR", "XDG_CACHE_HOME", "DOCKING_CC", "CC", cc.OPT_LEVEL_ENV)
    )
    memo = (st, compiler, outputs, env)
    if memo in _LOADED:
        return _LOADED[memo], True
    fn, ok = cc.compile_keyed(
        "docking_engine",
        [*_cache_key(st), repr(outputs)],
        lambda: graph(st, outputs, True),
        compiler=compiler,
        flags=FLAGS,
        build=compiled is True,
    )
    if not ok:
        return graph(st, outputs), False
    _LOADED[memo] = fn
    return fn, True


_LOADED: dict[tuple, ca.Function] = {}


def prepare(
    st: Structure,
    outputs: Sequence[str] | None = None,
    compiled: Compiled = True,
    compiler: str | None = None,
) -> bool:
    """Build (and with ``compiled=True`` compile, once per machine) the function
    :func:`evaluate` runs for these outputs; returns whether it is compiled."""
    return (
        engine_function(st, compiled, compiler, output_subset(st, outputs))[1]
        if compiled
        else False
    )
