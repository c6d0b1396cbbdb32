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

from docking.engine import loader as _loader
from docking.io import schema
from docking.model.validate import InputError
from docking.phases import forces as fz
from docking.phases import profiles as pf

#: Contact model -> generated function.
CONTACT_FUNCTIONS = {"prescribed": "contact_prescribed", "torque-free": "contact_torque_free"}

#: C compiler flags of the compiled engine (part of its cache key): no fast-math
#: and no FMA contraction, so the compiled numbers are the VM's IEEE numbers;
#: ``-fno-semantic-interposition`` lets CasADi's small helpers be inlined.
FLAGS: tuple[str, ...] = ("-O3", "-fno-semantic-interposition", "-ffp-contract=off")

#: Scenario key of each parameter that is a scenario value as it stands.
SCENARIO_KEYS: dict[str, str] = schema.SCENARIO_KEYS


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

    def add_port(port: _loader.Port) -> None:
        add(
            port.name,
            _loader.logical_shape(port.shape),
            port.unit,
            port.description,
            SCENARIO_KEYS.get(port.name),
        )

    implied = {"qdot_c", "nu0"} if st.maneuver else set()
    for port in _loader.ports(CONTACT_FUNCTIONS[st.model]).in_ports:
        if port.name not in implied:
            add_port(port)
    if st.maneuver:
        add_port(_loader.ports("maneuver_rates").port("g"))
        have = {s.name for s in slots}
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
