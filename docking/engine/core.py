"""The docking engine: the whole docking as one differentiable CasADi function.

For a scenario *structure* (:class:`Structure`: the contact model, the profile
kinds, the number of control forces, the output grid and the integrator), the
engine builds one ``casadi.Function`` ``docking_engine(p) -> outputs``:

1. contact, Eqs. (1)-(10) (generated ``contact_prescribed`` or
   ``contact_torque_free``), with q̇_c = ṡ(0+) and ν0 = ν(0+) from the
   prescribed motion when there is a maneuver;
2. V^c_0 by Eq. (12) (generated ``cmc_velocity``), then the maneuver,
   Eqs. (11)-(22): a ``casadi.integrator`` node inside the same graph
   (:mod:`docking.phases.maneuver`), its states mapped to the sampled outputs;
3. latch, Eqs. (23)-(33) (generated ``latch``), from the prescribed motion
   and the integrated Ω_T, V^c_T at T.

The function is differentiable end to end (``jacobian``, ``forward`` and
``reverse`` go through the integrator's sensitivities).  Its input p is one
flat vector laid out by :func:`layout`, which is built from the generated
functions' ports (names, shapes, descriptions and units as derive emits them)
and the parameter tables of :mod:`docking.phases.profiles` and :mod:`docking.phases.forces`;
nothing is numbered by hand.  Outputs are named ``contact_*``, ``maneuver_*``
and ``latch_*`` (:func:`output_names`); sampled maneuver outputs have one
column per sample.

The function is built once per structure and cached in the process.  With
``compiled=True`` it is code-generated to C, compiled once and kept on disk
(:mod:`docking.engine.compiled`), keyed by the structure, the casadi version, the
compiler, its flags and a hash of the generated functions and of the engine's
sources; ``compiled="cached"`` uses such a library only if it is already
there.  Without a C compiler the CasADi virtual machine runs the same graph.

Typical use::

    st = structure(scenario)
    p = pack(scenario)
    out = function(st)(p=p)          # dict of casadi.DM
    res = unpack(st, out, p)         # numpy arrays, per phase
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import re
import sys
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import casadi as ca
import numpy as np

from docking.engine import batch as _batch
from docking.engine import compiled as cc
from docking.engine import loader as _loader
from docking.model.results import ContactResult, LatchResult
from docking.model.validate import InputError, check_finite, extreme_inputs
from docking.phases import forces as fz
from docking.phases import maneuver as mv
from docking.phases import profiles as pf

#: Contact model -> generated function.
CONTACT_FUNCTIONS = {"prescribed": "contact_prescribed", "torque-free": "contact_torque_free"}

#: C compiler flags of the compiled engine (part of its cache key): no fast-math
#: and no FMA contraction, so the compiled numbers are the VM's IEEE numbers;
#: ``-fno-semantic-interposition`` lets CasADi's small helpers be inlined.
FLAGS: tuple[str, ...] = ("-O3", "-fno-semantic-interposition", "-ffp-contract=off")

#: Scenario key of each parameter that is a scenario value as it stands.
SCENARIO_KEYS: dict[str, str] = {
    "M": "main.mass",
    "I": "main.inertia",
    "U0": "main.velocity",
    "Lambda0": "main.angular_velocity",
    "m": "rendezvous.mass",
    "i": "rendezvous.inertia",
    "C": "rendezvous.attitude",
    "u0": "rendezvous.velocity",
    "lambda0": "rendezvous.angular_velocity",
    "main_point": "contact.main_point",
    "rendezvous_point": "contact.rendezvous_point",
    "qdot_c": "contact.relative_velocity",
    "nu0": "contact.relative_angular_velocity",
    "g": "maneuver.gravity",
    "T": "maneuver.duration",
    "port_position": "latch.port_position",
    "latch_point": "latch.main_point",
}


@dataclass(frozen=True)
class Structure:
    """What fixes the engine's graph: everything but the numbers in p.

    ``translation``/``rotation`` are None for a contact-only scenario;
    ``samples``, ``rtol`` and ``method`` then do not matter (0, 0.0, "").
    """

    model: Literal["prescribed", "torque-free"]
    translation: str | None = None
    rotation: str | None = None
    n_forces: int = 0
    samples: int = 0
    rtol: float = 0.0
    method: str = ""
    latch: bool = False

    @property
    def maneuver(self) -> bool:
        return self.translation is not None

    @property
    def first_integral(self) -> bool:
        """Without control forces the maneuver uses Eq. (17), as ``integrate("auto")``."""
        return self.n_forces == 0


@dataclass(frozen=True)
class Slot:
    """One parameter in p: ``p[start:stop]`` (matrices row-major)."""

    name: str  #: port name (as in ``generated/``), or ``force[k].<name>``
    shape: tuple[int, ...]  #: () scalar, (3,) vector, (3, 3) matrix
    unit: str  #: SI unit, "1" when dimensionless
    description: str
    key: str | None  #: the scenario key it comes from, when it is one as it stands
    start: int

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @property
    def stop(self) -> int:
        return self.start + self.size


_UNIT = re.compile(r"\s*\[([^\[\]]+)\]\s*$")


def _split_unit(description: str) -> tuple[str, str]:
    m = _UNIT.search(description)
    if m is None:
        return description, "1"
    return description[: m.start()], m.group(1)


def _shape(port_shape: tuple[int, int]) -> tuple[int, ...]:
    if port_shape == (1, 1):
        return ()
    if port_shape[1] == 1:
        return (port_shape[0],)
    return tuple(port_shape)


def supports(scenario) -> bool:
    """Whether a :class:`~docking.Scenario` runs through the engine: a maneuver
    given by built-in or Bezier profiles and :class:`~docking.phases.forces.ControlForce` lists
    (user functions of time, force laws and the (q, ν) form use
    :func:`docking.phases.maneuver.integrate`)."""
    mvs = scenario.maneuver
    if mvs is None:
        return True
    return (
        isinstance(mvs.translation, (str, pf.Bezier))
        and isinstance(mvs.rotation, (str, pf.Bezier))
        and not callable(mvs.forces)
        and not scenario.relative_form
    )


def structure(scenario) -> Structure:
    """The :class:`Structure` of a :class:`~docking.Scenario`."""
    if not supports(scenario):
        raise InputError(
            "maneuver",
            "the engine needs a maneuver given by profiles and ControlForces "
            "(not user functions of time, a force law or q(t), nu(t))",
        )
    model = scenario.contact.model
    mvs = scenario.maneuver
    if mvs is None:
        return Structure(model)
    return Structure(
        model,
        pf.profile_kind(mvs.translation),
        pf.profile_kind(mvs.rotation),
        len(mvs.forces),
        int(mvs.samples),
        float(mvs.rtol),
        str(mvs.method),
        scenario.latch is not None,
    )


@functools.cache
def layout(st: Structure) -> tuple[Slot, ...]:
    """Every slot of p, in order, with its unit (see ``docs/engine.md``).

    The contact ports of the generated closed form come first (without q̇_c
    and ν0 when a maneuver prescribes them), then g (a port of
    ``maneuver_rates``), the motion parameters of :func:`docking.phases.profiles.parameters`
    (:data:`~docking.phases.profiles.PARAMETERS`, then a Bezier profile's interior control
    points) not already present, each force's :data:`docking.phases.forces.PARAMETERS`, and
    the latching point (a port of ``latch``).
    """
    slots: list[Slot] = []

    def add(name, shape, unit, description, key) -> None:
        start = slots[-1].stop if slots else 0
        slots.append(Slot(name, shape, unit, description, key, start))

    def add_port(name, port_shape, text) -> None:
        desc, unit = _split_unit(text)
        add(name, _shape(port_shape), unit, desc, SCENARIO_KEYS.get(name))

    implied = {"qdot_c", "nu0"} if st.maneuver else set()
    for name, shape, text in _loader.ports(CONTACT_FUNCTIONS[st.model]).inputs:
        if name not in implied:
            add_port(name, shape, text)
    if st.maneuver:
        rates = {n: (s, t) for n, s, t in _loader.ports("maneuver_rates").inputs}
        add_port("g", *rates["g"])
        have = {s.name for s in slots}
        for name, size, unit, desc in pf.parameters(st.translation, st.rotation):
            if name not in have:
                add(name, () if size == 1 else (size,), unit, desc, SCENARIO_KEYS.get(name))
        for k in range(st.n_forces):
            for name, size, unit, desc in fz.PARAMETERS:
                key = f"maneuver.force[{k}].{name}"
                add(f"force[{k}].{name}", () if size == 1 else (size,), unit, desc, key)
        if st.latch:
            latch_in = {n: (s, t) for n, s, t in _loader.ports("latch").inputs}
            add_port("latch_point", *latch_in["latch_point"])
    return tuple(slots)


def layout_markdown(st: Structure) -> str:
    """The layout of p as a Markdown table (``docs/engine.md`` holds the one of
    :data:`REFERENCE`; a test keeps the two in step)."""
    rows = ["| slot | p[...] | shape | unit | scenario key | what |", "|---|---|---|---|---|---|"]
    for s in layout(st):
        shape = "x".join(map(str, s.shape)) if s.shape else "1"
        where = str(s.start) if s.size == 1 else f"{s.start}:{s.stop}"
        key = f"`{s.key}`" if s.key else "-"
        rows.append(f"| `{s.name}` | {where} | {shape} | {s.unit} | {key} | {s.description} |")
    return "\n".join(rows) + "\n"


def outputs_markdown(st: Structure) -> str:
    """The engine's outputs of a structure as a Markdown table (shape per case)."""
    fn = _build(st)
    rows = ["| output | rows x columns | unit | what |", "|---|---|---|---|"]
    for k, name in enumerate(fn.name_out()):
        desc, unit = _describe_output(st, name)
        rows.append(f"| `{name}` | {fn.size1_out(k)}x{fn.size2_out(k)} | {unit} | {desc} |")
    return "\n".join(rows) + "\n"


def _describe_output(st: Structure, name: str) -> tuple[str, str]:
    phase, key = name.split("_", 1)
    if phase == "contact":
        ports = _loader.ports(CONTACT_FUNCTIONS[st.model]).outputs
    elif phase == "latch":
        ports = _loader.ports("latch").outputs
    else:
        text = _MANEUVER_DESCRIPTIONS[key]
        return _split_unit(text)
    text = next(t for n, _, t in ports if n == key)
    return _split_unit(text)


_MANEUVER_DESCRIPTIONS = {
    "Omega": "angular velocity of M, main axes at t, per sample [rad/s]",
    "attitude": "quaternion of M, scalar first, main axes at t -> at contact, per sample [1]",
    "rotation_vector": "theta, M's rotation since contact, per sample [rad]",
    "control_force": "each control force on M (3 per force), main axes at t, per sample [N]",
    "mechanism_force": "force of the docking mechanism on M, per sample [N]",
    "mechanism_torque": "mechanism torque on M about its mass centre, per sample [N m]",
    "VC": "CMC velocity, main axes at contact, per sample [m/s]",
    "hc": "system angular momentum about the CMC, main axes at t, per sample [kg m^2/s]",
    "Hc": "hc in main axes at contact, per sample [kg m^2/s]",
    "port_position": "s(t), m's port from M's mass centre, per sample [m]",
    "q": "m's mass centre from M's, main axes, per sample [m]",
    "qdot_rel": "q', rate of q as seen in main axes, per sample [m/s]",
    "C": "DCM rendezvous -> main axes (row-major), per sample [1]",
    "nu": "angular velocity of m relative to M, per sample [rad/s]",
    "Omega_T": "Omega at T, main axes at T [rad/s]",
    "VC_T": "V^c_T, CMC velocity, main axes at T [m/s]",
    "rotation_vector_T": "theta(T), M's rotation during the maneuver (the last sample) [rad]",
}

#: The structure whose layout ``docs/engine.md`` prints: the benchmark docking
#: (prescribed contact, constant-velocity/constant-rate profiles, two control
#: forces, 201 samples, rtol 1e-10, latch).
REFERENCE = Structure(
    "prescribed", "constant-velocity", "constant-rate", 2, 201, 1e-10, "erk", True
)


_MARKERS = {
    "layout": ("<!-- engine.layout: begin -->", "<!-- engine.layout: end -->"),
    "outputs": ("<!-- engine.outputs: begin -->", "<!-- engine.outputs: end -->"),
}


def document_tables(text: str) -> str:
    """``text`` (``docs/engine.md``) with its generated tables rewritten:
    between the markers, :func:`layout_markdown` and :func:`outputs_markdown`
    of :data:`REFERENCE` (``python -m docking.engine.core docs/engine.md``)."""
    for what, (begin, end) in _MARKERS.items():
        table = layout_markdown(REFERENCE) if what == "layout" else outputs_markdown(REFERENCE)
        head, sep, rest = text.partition(begin)
        _, sep2, tail = rest.partition(end)
        if not sep or not sep2:
            raise ValueError(f"the document has no {begin} ... {end} markers")
        text = f"{head}{begin}\n{table}{end}{tail}"
    return text


def size(st: Structure) -> int:
    """Length of p."""
    return layout(st)[-1].stop


def _motion_values(scenario, st: Structure) -> dict[str, np.ndarray]:
    params = scenario.motion().params
    return {name: params[a:b] for name, a, b in _motion_spans(st.translation, st.rotation)}


@functools.lru_cache(maxsize=64)
def _motion_spans(translation, rotation) -> tuple[tuple[str, int, int], ...]:
    out, k = [], 0
    for name, size_, _, _ in pf.parameters(translation, rotation):
        out.append((name, k, k + size_))
        k += size_
    return tuple(out)


@functools.lru_cache(maxsize=64)
def _slots(st: Structure) -> dict[str, Slot]:
    return {s.name: s for s in layout(st)}


def pack(scenario, st: Structure | None = None) -> np.ndarray:
    """p of a :class:`~docking.Scenario` (validated as it was built)."""
    st = structure(scenario) if st is None else st
    sc = scenario
    vals: dict[str, Any] = {
        "M": sc.main.mass,
        "I": sc.main.inertia,
        "U0": sc.main.velocity,
        "Lambda0": sc.main.angular_velocity,
        "m": sc.rendezvous.mass,
        "i": sc.rendezvous.inertia,
        "C": sc.rendezvous.attitude,
        "u0": sc.rendezvous.velocity,
        "lambda0": sc.rendezvous.angular_velocity,
        "main_point": sc.contact.main_point,
        "rendezvous_point": sc.contact.rendezvous_point,
    }
    if st.maneuver:
        vals.update(_motion_values(sc, st))
        vals["g"] = sc.maneuver.gravity
        for k, f in enumerate(sc.maneuver.forces):
            for name, _, _, _ in fz.PARAMETERS:
                vals[f"force[{k}].{name}"] = getattr(f, name)
        if st.latch:
            vals["latch_point"] = sc.latch.main_point
    else:
        vals["qdot_c"] = sc.contact.relative_velocity
        if st.model == "prescribed":
            nu0 = sc.contact.relative_angular_velocity
            vals["nu0"] = np.zeros(3) if nu0 is None else nu0
    return pack_values(st, vals)


def pack_values(st: Structure, values: Mapping[str, Any], n: int | None = None) -> np.ndarray:
    """p from values keyed by slot name: shape (size,), or (n, size) for n cases
    (each value then (n, *shape) or one case broadcast)."""
    spans = _spans(st)
    rows = 1 if n is None else n
    p = np.empty((rows, spans[-1][2]))
    for name, start, stop in spans:
        if name not in values:
            raise KeyError(f"no value for engine parameter {name!r}")
        a = np.asarray(values[name], dtype=float)
        size_ = stop - start
        p[:, start:stop] = a.reshape(-1, size_) if a.size != size_ else a.reshape(size_)
    return p[0] if n is None else p


@functools.lru_cache(maxsize=64)
def _spans(st: Structure) -> tuple[tuple[str, int, int], ...]:
    """(name, start, stop) of every slot: :func:`layout` without the per-slot
    properties, for the per-call paths."""
    return tuple((s.name, s.start, s.stop) for s in layout(st))


def _norm(v):
    """|v|, with a finite derivative at v = 0 (``norm_2``'s is 0/0 there, and
    a NaN in any directional derivative spoils the whole sensitivity)."""
    s2 = ca.sumsqr(v)
    return ca.if_else(s2 > 0, ca.sqrt(ca.if_else(s2 > 0, s2, 1)), 0)


def _velocity_scale(q0, sdot0, g, T, VC0):
    """Symbolic twin of :func:`docking.phases.maneuver`'s velocity scale V_s (it only
    scales the integrator's state, so its value does not change the solution)."""
    span = _norm(q0) + _norm(sdot0) * T
    vs = ca.fmax(ca.fmax(_norm(g) * T, span / T), _norm(VC0) * 1e-6)
    return ca.if_else(vs > 0, vs, 1.0)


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


#: Most samples whose compiled engine has one call per sample (:func:`_build`,
#: ``unrolled``): the compile time grows faster than the calls (every output,
#: once per machine: 1.8 s with the map, 6.3 s unrolled at 201 samples, 49 s
#: at 1024), so longer grids keep the map.
UNROLL_SAMPLES = 256

#: What the latch and the end-of-maneuver outputs take from the state at T.
_END = ("Omega", "attitude", "rotation_vector", "VC", "C", "q", "qdot_rel", "nu")


@functools.cache
def _build(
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
    cgen = _loader.load(CONTACT_FUNCTIONS[st.model])
    outs: dict[str, ca.MX] = {}
    if st.maneuver:
        motion_fn = pf.profile_function(st.translation, st.rotation)
        pm = ca.vertcat(*[x[name] for name, *_ in pf.parameters(st.translation, st.rotation)])
        mo0 = motion_fn.call({"t": 0.0, "p": pm, "c": ca.MX(0, 1)})
        x["qdot_c"] = mo0["sdot"]
        x["nu0"] = mo0["nu"]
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
        vs = ca.stop_diff(_velocity_scale(mo0["q"], mo0["sdot"], x["g"], T, VC0), 1)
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
            _motion(st), st.n_forces, st.samples, st.rtol, st.method, st.first_integral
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


def _motion(st: Structure) -> pf.Motion:
    # A profile motion is fixed by its key; the numbers travel in p.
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
    fn = _build(st)
    model = mv.model(_motion(st), st.n_forces, st.samples, st.rtol, st.method, st.first_integral)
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
        mv.ode_function(_motion(st), st.n_forces, st.first_integral),
        mv.integrator_options(st.method, st.rtol),
    )


@functools.lru_cache(maxsize=64)
def output_names(st: Structure) -> tuple[str, ...]:
    """Names of the engine function's outputs, in order (from the generated
    ports, without building the graph; :func:`_build` checks it builds them so)."""
    names = [f"contact_{n}" for n, _, _ in _loader.ports(CONTACT_FUNCTIONS[st.model]).outputs]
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
        h.update(Path(sys.modules[name].__file__).read_bytes())
    return h.hexdigest()


#: The modules a compiled engine library is built from (its cache key hashes them).
ENGINE_SOURCES = (
    __name__,
    mv.__name__,
    pf.__name__,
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
    return _function(st, compiled, compiler, _names(st, outputs))[0]


def _names(st: Structure, outputs: Sequence[str] | None) -> tuple[str, ...] | None:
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
    return _function(st, compiled, compiler, _names(st, outputs))[1]


def _function(
    st: Structure,
    compiled: Compiled,
    compiler: str | None,
    outputs: tuple[str, ...] | None,
) -> tuple[ca.Function, bool]:
    # Loaded libraries are remembered per cache location and compiler; a failed
    # attempt is not, so a compiler or a library that appears later is used.
    if not compiled or st.method == "cvodes":
        return _build(st, outputs), False
    env = tuple(
        os.environ.get(k) for k in ("DOCKING_CACHE_DIR", "XDG_CACHE_HOME", "DOCKING_CC", "CC")
    )
    memo = (st, compiler, outputs, env)
    if memo in _LOADED:
        return _LOADED[memo], True
    fn, ok = cc.compile_keyed(
        "docking_engine",
        [*_cache_key(st), repr(outputs)],
        lambda: _build(st, outputs, True),
        compiler=compiler,
        flags=FLAGS,
        build=compiled is True,
    )
    if not ok:
        return _build(st, outputs), False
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
    return _function(st, compiled, compiler, _names(st, outputs))[1] if compiled else False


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
    names = _names(st, outputs)
    fn = _function(st, compiled, compiler, names)[0]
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
        if failed:  # find the case, one at a time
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
            T = float(p[j, _slots(st)["T"].start]) if st.maneuver else float("nan")
            raise mv.integration_failure(T, f"sample {int(index[j])}: ")


# --------------------------------------------------------------------------
# the closed-form parts, batched (contact(), latch())
# --------------------------------------------------------------------------

#: Batches at least this long run a closed form through its compiled lane
#: kernel (:func:`docking.engine.compiled.lane_kernel`: the generated per-case code,
#: LANES cases per SIMD pass, the last block padded); shorter ones, or any
#: batch without a C compiler, through the VM path of :mod:`docking.engine.batch`.
CLOSED_FORM_BLOCK = 4096


def _closed_form_kernel(name: str, compiler: str | None, build: bool):
    return cc.lane_kernel(f"{name}_lanes", compiler=compiler, flags=FLAGS, build=build)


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
) -> tuple[dict[str, np.ndarray], bool]:
    """:func:`closed_form`, and whether every output is known to be finite
    (the compiled kernel checks as it writes; False means not known)."""
    gen = _loader.load(name)
    n = 0 if batch is None else batch
    kernel = None
    if compiled and n >= CLOSED_FORM_BLOCK:
        kernel = _closed_form_kernel(name, compiler, compiled is True)
    if kernel is None:
        return _batch.evaluate(gen, args, batch), False
    ins = [np.ascontiguousarray(args[pname], dtype=float) for pname, _, _ in gen.inputs]
    sizes = [shape[0] * shape[1] for _, shape, _ in gen.outputs]
    block = _output_block(name, n * sum(sizes))
    out, start = {}, 0
    for (pname, shape, _), size in zip(gen.outputs, sizes, strict=True):
        out[pname] = block[start : start + n * size].reshape((n, *_shape(shape)))
        start += n * size
    return out, kernel(n, ins, list(out.values())) < 0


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
        L = _slots(st)
        T = p[L["T"].start]
        m = out["maneuver"]
        m["t"] = np.linspace(0.0, T, st.samples)
        levers = np.array(
            [p[L[f"force[{k}].lever_arm"].start :][:3] for k in range(st.n_forces)]
        ).reshape(st.n_forces, 3)
        m["lever_arm"] = np.broadcast_to(levers, (st.samples, st.n_forces, 3)).copy()
    return out


def results(st: Structure, outputs: Mapping[str, Any], p: np.ndarray):
    """(ContactResult, ManeuverResult | None, LatchResult | None) of one case."""

    d = unpack(st, outputs, p)
    c = ContactResult(**d["contact"])
    if not st.maneuver:
        return c, None, None
    m = d["maneuver"]
    man = mv.ManeuverResult(**{k: m[k] for k in _field_names(mv.ManeuverResult)})
    lat = None
    if st.latch:
        la = d["latch"]
        lat = LatchResult(**{k: la[k] for k in _field_names(LatchResult)})
    return c, man, lat


@functools.cache
def _field_names(cls) -> tuple[str, ...]:
    """A result dataclass's field names (the keys :func:`unpack` must provide)."""
    from dataclasses import fields

    return tuple(f.name for f in fields(cls))


def run(scenario, compiled: Compiled = "cached"):
    """One scenario through the engine: (ContactResult, ManeuverResult, LatchResult)."""
    st = structure(scenario)
    p = pack(scenario, st)
    fn = function(st, compiled)  # named outputs: a warm start builds no graph
    plan = _plan(st, fn)
    try:
        if st.maneuver and st.method == "cvodes":
            flat = _call_counted(st, plan, p)
        else:
            flat = _call_flat(fn, plan, p)
    except RuntimeError as exc:
        extreme = extreme_inputs(_named_inputs(st, p), None)
        if extreme:
            raise InputError(
                extreme[0].split(":", 1)[0],
                f"drives the maneuver out of floating-point range ({exc}): " + "; ".join(extreme),
            ) from exc
        if st.maneuver:
            raise mv.integration_failure(float(p[plan.T])) from exc
        raise
    # a finite sum has finite terms; only a non-finite one needs the element test
    if not math.isfinite(flat.sum()) and not np.all(np.isfinite(flat)):
        check_finite("docking", _views(plan, flat), _named_inputs(st, p), None)
    if st.maneuver:
        # the step-budget verdict of maneuver.integrate, whatever the output samples
        mv.check_turns(flat[plan.Omega0], float(p[plan.T]), st.rtol, st.method)
    return _results_of(st, plan, flat, p)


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
    L = _slots(st)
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
    integ = mv.model(
        _motion(st), st.n_forces, st.samples, st.rtol, st.method, st.first_integral
    ).integrator
    x0, P = sp.pre(p)
    xs = integ(x0=x0, p=P)["xf"]
    mv.check_steps(integ, float(p[plan.T]), case)
    out = sp.post(p=p, P=P, xs=xs)
    return np.concatenate([np.asarray(out[k], dtype=float).ravel(order="F") for k in plan.names])


def _results_of(st: Structure, plan: _Plan, flat: np.ndarray, p: np.ndarray):
    """(ContactResult, ManeuverResult | None, LatchResult | None) from a flat
    result (the arrays are views of it), as :func:`results` of :func:`unpack`."""

    d: dict[str, dict] = {"contact": {}, "maneuver": {}, "latch": {}}
    for phase, key, a, b, shape in plan.fields:
        d[phase][key] = flat[a:b].reshape(shape)
    c = ContactResult(**d["contact"])
    if not st.maneuver:
        return c, None, None
    m = d["maneuver"]
    m["t"] = np.linspace(0.0, p[plan.T], st.samples)
    levers = np.empty((st.n_forces, 3))
    for k, a in enumerate(plan.levers):
        levers[k] = p[a : a + 3]
    m["lever_arm"] = np.broadcast_to(levers, (st.samples, st.n_forces, 3)).copy()
    man = mv.ManeuverResult(**{k: m[k] for k in _field_names(mv.ManeuverResult)})
    lat = LatchResult(**d["latch"]) if st.latch else None
    return c, man, lat


@functools.lru_cache(maxsize=64)
def _ports_out(fn: ca.Function) -> tuple[list[str], list[int]]:
    return fn.name_out(), [fn.numel_out(k) for k in range(fn.n_out())]


if __name__ == "__main__":  # python -m docking.engine.core docs/engine.md
    import sys

    for _path in sys.argv[1:]:
        _doc = Path(_path)
        _doc.write_text(document_tables(_doc.read_text()))


__all__ = [
    "BLOCK",
    "CLOSED_FORM_BLOCK",
    "CONTACT_FUNCTIONS",
    "closed_form",
    "closed_form_checked",
    "document_tables",
    "FLAGS",
    "SAMPLED",
    "SCENARIO_KEYS",
    "REFERENCE",
    "Slot",
    "Structure",
    "evaluate",
    "function",
    "is_compiled",
    "layout",
    "layout_markdown",
    "output_names",
    "outputs_markdown",
    "pack",
    "pack_values",
    "prepare",
    "results",
    "run",
    "size",
    "split",
    "Split",
    "structure",
    "supports",
]
