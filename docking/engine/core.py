"""The engine's structure and parameter layout: what fixes its graph, and p.

A scenario *structure* (:class:`Structure`: the contact model, the profile
kinds, the number of control forces, the output grid and the integrator)
fixes the engine's graph; everything else is a number in the one flat input
p, laid out by :func:`layout` from the generated functions' ports (names,
shapes, descriptions, units and frames as derive emits them) and the
parameter tables of :mod:`docking.phases.profiles` and
:mod:`docking.phases.forces`; nothing is numbered by hand.  :func:`pack`
fills p from a scenario.  The graph is :mod:`docking.engine.build`, its
evaluation :mod:`docking.engine.evaluate`, and :mod:`docking.engine.api` puts
them in one namespace.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from docking.engine import compiled as _compiled
from docking.engine import loader as _loader
from docking.io import schema
from docking.model.validate import InputError
from docking.phases import forces as fz
from docking.phases import impact_integration as _impact_modes
from docking.phases import profiles as pf

#: Contact model -> its contact function: a generated closed form
#: (``generated/casadi``), or for ``impact`` the runtime function
#: :func:`docking.phases.impact.contact_function` (``contact_impact``), given
#: the same interface by :func:`contact_ports` and :func:`contact_generated`.
CONTACT_FUNCTIONS = {
    "prescribed": "contact_prescribed",
    "torque-free": "contact_torque_free",
    "impact": "contact_impact",
}

#: Contact models whose function is built at run time, not generated.
RUNTIME_CONTACTS = frozenset({"impact"})


def _rows(ports) -> tuple[tuple[str, tuple[int, int], str, str, str], ...]:
    return tuple((q.name, q.shape, q.description, q.unit, q.frame) for q in ports)


#: The generated impact closed form whose ports ``contact_impact`` shares (it
#: adds ``friction`` and ``mode_codes``): one description of each port.
_IMPACT_CLOSED_FORM = _loader.ports("contact_impact_frictionless")
#: The impact model's own input ports, after the common ones (those of
#: ``contact_torque_free`` without q̇_c): (name, shape, description, unit, frame).
IMPACT_INPUTS: tuple[tuple[str, tuple[int, int], str, str, str], ...] = (
    *_rows(q for q in _IMPACT_CLOSED_FORM.in_ports if q.name in ("normal", "restitution")),
    ("friction", (1, 1), "Coulomb friction coefficient mu >= 0 (finite)", "1", ""),
)
#: The impact model's output ports, in the order of ``contact_impact``.
IMPACT_OUTPUTS: tuple[tuple[str, tuple[int, int], str, str, str], ...] = (
    *_rows(_IMPACT_CLOSED_FORM.out_ports),
    ("mode_codes", (3, 1), "the mode sequence: 0 none, 1 slip, 2 stick, 3 reversal (not "
     "differentiable)", "1", ""),
)  # fmt: skip

#: Impact outputs that are codes, not numbers: no derivative.
NOT_DIFFERENTIABLE = frozenset({"mode_codes"})
#: mode code -> the name in ``ContactResult.modes``.
MODE_NAMES = _impact_modes.MODE_NAMES
#: Motion parameters that an impact sets (the from-contact start), so not in p.
IMPACT_STARTS = ("start_velocity", "start_axis", "start_rate")

#: C compiler flags of the compiled engine (:data:`docking.engine.compiled.ENGINE_FLAGS`).
FLAGS: tuple[str, ...] = _compiled.ENGINE_FLAGS

#: Scenario key of each parameter that is a scenario value as it stands.
SCENARIO_KEYS: dict[str, str] = schema.SCENARIO_KEYS


@dataclass(frozen=True)
class Structure:
    """What fixes the engine's graph: everything but the numbers in p.

    ``translation``/``rotation`` are None for a contact-only scenario;
    ``samples``, ``rtol`` and ``method`` then do not matter (0, 0.0, "").
    ``force_bodies``: the body of each force when some act on m (structural:
    it fixes the graph; every force has the same parameters in p); () when
    all act on M, so the paper's structures keep their key.
    """

    model: Literal["prescribed", "torque-free", "impact"]
    translation: str | None = None
    rotation: str | None = None
    n_forces: int = 0
    samples: int = 0
    rtol: float = 0.0
    method: str = ""
    latch: bool = False
    force_bodies: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.force_bodies and len(self.force_bodies) != self.n_forces:
            raise ValueError(f"{len(self.force_bodies)} force bodies for {self.n_forces} forces")

    @property
    def maneuver(self) -> bool:
        return self.translation is not None

    @property
    def forces(self) -> int | tuple[str, ...]:
        """The forces as :func:`docking.phases.maneuver.model` takes them:
        their number when all act on M, else the body of each."""
        return self.force_bodies or self.n_forces

    @property
    def bodies(self) -> tuple[str, ...]:
        """The body of each force."""
        return self.force_bodies or ("main",) * self.n_forces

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


def _impact_common_ports() -> tuple[_loader.Port, ...]:
    # the common inputs are those of the torque-free closed form, without q̇_c
    return tuple(p for p in _loader.ports("contact_torque_free").in_ports if p.name != "qdot_c")


@functools.cache
def contact_ports(model: str) -> _loader.Generated:
    """The port metadata of a contact model's function (``function`` None),
    as :func:`docking.engine.loader.ports` gives a generated one's."""
    if model not in RUNTIME_CONTACTS:
        return _loader.ports(CONTACT_FUNCTIONS[model])
    ins = (*_impact_common_ports(), *(_loader.Port(*row) for row in IMPACT_INPUTS))
    return _loader.Generated(None, ins, tuple(_loader.Port(*row) for row in IMPACT_OUTPUTS))


@functools.cache
def contact_generated(model: str) -> _loader.Generated:
    """A contact model's function with its ports, as
    :func:`docking.engine.loader.load` gives a generated one: for ``impact`` the
    runtime :func:`docking.phases.impact.contact_function`, checked against
    :data:`IMPACT_INPUTS`/:data:`IMPACT_OUTPUTS` (names and sizes)."""
    if model not in RUNTIME_CONTACTS:
        return _loader.load(CONTACT_FUNCTIONS[model])
    from docking.phases import impact  # local: it may build on the engine's modules

    fn = impact.contact_function()
    ports = contact_ports(model)
    for kind, names, have, size in (
        ("inputs", [q.name for q in ports.in_ports], fn.name_in(), fn.numel_in),
        ("outputs", [q.name for q in ports.out_ports], fn.name_out(), fn.numel_out),
    ):
        if list(have) != names:
            raise AssertionError(f"{fn.name()}: {kind} {list(have)} != the engine's {names}")
        rows = ports.in_ports if kind == "inputs" else ports.out_ports
        for k, q in enumerate(rows):
            if size(k) != q.shape[0] * q.shape[1]:
                raise AssertionError(f"{fn.name()}: {q.name} has {size(k)} entries, not {q.shape}")
    return _loader.Generated(fn, ports.in_ports, ports.out_ports)


def check_chain(model: str, translation, rotation) -> None:
    """After an ``impact`` the maneuver must start from the impact's state:
    only ``from-contact`` profiles take q̇_c and ν0 from it (InputError naming
    the profile otherwise)."""
    if model != "impact" or translation is None:
        return
    for key, kind in (("maneuver.translation", translation), ("maneuver.rotation", rotation)):
        if not (isinstance(kind, str) and kind == pf.FROM_CONTACT):
            raise InputError(
                key,
                f"after an impact contact the maneuver starts from the impact's state: only "
                f"'{pf.FROM_CONTACT}' starts from its qdot_c and nu0, got {kind!r}",
            )


def _finite_friction(scenario) -> bool:
    mu = getattr(scenario.contact, "friction", 0.0)
    return mu is not None and math.isfinite(float(mu))


def supports(scenario) -> bool:
    """Whether a :class:`~docking.Scenario` runs through the engine: a maneuver
    given by built-in or Bezier profiles and :class:`~docking.phases.forces.ControlForce` lists,
    on either body (``Structure.force_bodies``) (user functions of time, force laws
    and the (q, ν) form use :func:`docking.phases.maneuver.integrate`).  An
    ``impact`` contact needs a finite friction coefficient (μ = inf, a rough contact, is solved by
    :func:`docking.contact` outside the engine)."""
    if scenario.contact.model == "impact" and not _finite_friction(scenario):
        return False  # mu = inf (rough): the sticking closed form, outside the engine
    mvs = scenario.maneuver
    if mvs is None:
        return True
    if getattr(mvs, "mechanism", None) is not None:
        return False  # the impedance mechanism: docking.phases.mechanism, outside the engine
    return (
        isinstance(mvs.translation, (str, pf.Bezier))
        and isinstance(mvs.rotation, (str, pf.Bezier))
        and not callable(mvs.forces)
        and not scenario.relative_form
    )


def refuse_mechanism(scenario, what: str) -> None:
    """Refuse a scenario with the impedance mechanism (``maneuver.mechanism``,
    issue 23) for ``what`` (sensitivities, LinCov, optimize, sweeps): the
    engine does not build its integrator yet, so no derivative or batch of it
    exists.  Its ``simulate()`` runs outside the engine."""
    mvs = scenario.maneuver
    if mvs is not None and getattr(mvs, "mechanism", None) is not None:
        raise InputError(
            "maneuver.mechanism",
            f"{what} do not support the impedance mechanism yet (only simulate() does); "
            "remove [maneuver.mechanism] for the prescribed model",
        )


def structure(scenario) -> Structure:
    """The :class:`Structure` of a :class:`~docking.Scenario`."""
    refuse_mechanism(scenario, "the docking engine and the studies built on it")
    if not supports(scenario):
        raise InputError(
            "maneuver",
            "the engine needs a maneuver given by profiles and ControlForces "
            "(not user functions of time, a force law or q(t), nu(t))",
        )
    model = scenario.contact.model
    if model == "impact" and not _finite_friction(scenario):
        raise InputError(
            "contact.friction",
            "the engine needs a finite friction coefficient (mu = inf, a rough contact, is "
            "the sticking closed form of docking.contact)",
        )
    mvs = scenario.maneuver
    if mvs is None:
        return Structure(model)
    translation, rotation = pf.profile_kind(mvs.translation), pf.profile_kind(mvs.rotation)
    check_chain(model, translation, rotation)
    bodies = fz.bodies(mvs.forces)
    return Structure(
        model,
        translation,
        rotation,
        len(mvs.forces),
        int(mvs.samples),
        float(mvs.rtol),
        str(mvs.method),
        scenario.latch is not None,
        bodies if "rendezvous" in bodies else (),
    )


@functools.cache
def layout(st: Structure) -> tuple[Slot, ...]:
    """Every slot of p, in order, with its unit (see ``docs/engine.md``).

    The contact ports of the generated closed form come first (without q̇_c
    and ν0 when a maneuver prescribes them; for ``impact`` the common ports and
    normal, restitution, friction, never q̇_c or ν0), then g (a port of
    ``maneuver_rates``), the motion parameters of :func:`docking.phases.profiles.parameters`
    (:data:`~docking.phases.profiles.PARAMETERS`, then a Bezier profile's interior control
    points) not already present, each force's :data:`docking.phases.forces.PARAMETERS`, and
    the latching point (a port of ``latch``).
    """
    slots: list[Slot] = []

    def add(name, shape, unit, description, key) -> None:
        start = slots[-1].stop if slots else 0
        slots.append(Slot(name, shape, unit, description, key, start))

    def add_port(port: _loader.Port) -> None:
        add(
            port.name,
            _loader.logical_shape(port.shape),
            port.unit,
            port.description,
            SCENARIO_KEYS.get(port.name),
        )

    check_chain(st.model, st.translation, st.rotation)
    implied = {"qdot_c", "nu0"} if st.maneuver else set()
    for port in contact_ports(st.model).in_ports:
        if port.name not in implied:
            add_port(port)
    if st.maneuver:
        add_port(_loader.ports("maneuver_rates").port("g"))
        # an impact sets the from-contact start (q̇_c, ν0): not parameters
        have = {s.name for s in slots} | (set(IMPACT_STARTS) if st.model == "impact" else set())
        for name, size, unit, desc in pf.parameters(st.translation, st.rotation):
            if name not in have:
                add(name, () if size == 1 else (size,), unit, desc, SCENARIO_KEYS.get(name))
        for k in range(st.n_forces):
            for name, size, unit, desc in fz.PARAMETERS:
                key = f"maneuver.force[{k}].{name}"
                add(f"force[{k}].{name}", () if size == 1 else (size,), unit, desc, key)
        if st.latch:
            add_port(_loader.ports("latch").port("latch_point"))
    return tuple(slots)


def lever_arms(st: Structure, p: np.ndarray, q=None, C=None) -> np.ndarray:
    """(samples, K, 3): each force's point of application from M's mass
    centre, main axes at t: L for a force on M, q + C L for one on m (``q``
    (samples, 3) and ``C`` (samples, 3, 3) the sampled relative motion; NaN
    for m's forces without them)."""
    L = slot_map(st)
    levers = np.array(
        [p[L[f"force[{k}].lever_arm"].start :][:3] for k in range(st.n_forces)]
    ).reshape(st.n_forces, 3)
    out = np.broadcast_to(levers, (st.samples, st.n_forces, 3)).copy()
    for k, body in enumerate(st.bodies):
        if body == "rendezvous":
            out[:, k] = np.nan if q is None or C is None else q + C @ levers[k]
    return out


def size(st: Structure) -> int:
    """Length of p."""
    return layout(st)[-1].stop


def _motion_values(scenario, st: Structure) -> dict[str, np.ndarray]:
    params = scenario.motion().params
    return {name: params[a:b] for name, a, b in _motion_spans(st.translation, st.rotation)}


def _impact_motion_values(scenario, st: Structure) -> dict[str, np.ndarray]:
    """The motion parameters after an impact: the profiles' geometry (the
    from-contact start, :data:`IMPACT_STARTS`, is the impact's, computed in
    the graph; placeholders here, not in p)."""
    sc, mvs, la = scenario, scenario.maneuver, scenario.latch
    mo = pf.motion(
        duration=mvs.duration,
        rendezvous_point=sc.contact.rendezvous_point,
        main_point=sc.contact.main_point,
        attitude=sc.rendezvous.attitude,
        translation=mvs.translation,
        rotation=mvs.rotation,
        port_position=None if la is None else la.port_position,
        relative_attitude=None if la is None else la.relative_attitude,
        start_velocity=np.zeros(3),
        start_angular_velocity=np.zeros(3),
    )
    return {name: mo.params[a:b] for name, a, b in _motion_spans(st.translation, st.rotation)}


@functools.lru_cache(maxsize=64)
def _motion_spans(translation, rotation) -> tuple[tuple[str, int, int], ...]:
    out, k = [], 0
    for name, size_, _, _ in pf.parameters(translation, rotation):
        out.append((name, k, k + size_))
        k += size_
    return tuple(out)


@functools.lru_cache(maxsize=64)
def slot_map(st: Structure) -> dict[str, Slot]:
    """The slots of p by name."""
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
    impact = st.model == "impact"
    if impact:
        ct = sc.contact
        for name in ("normal", "restitution", "friction"):
            vals[name] = getattr(ct, name)
    if st.maneuver:
        vals.update(_impact_motion_values(sc, st) if impact else _motion_values(sc, st))
        vals["g"] = sc.maneuver.gravity
        for k, f in enumerate(sc.maneuver.forces):
            for name, _, _, _ in fz.PARAMETERS:
                vals[f"force[{k}].{name}"] = getattr(f, name)
        if st.latch:
            vals["latch_point"] = sc.latch.main_point
    elif not impact:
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
