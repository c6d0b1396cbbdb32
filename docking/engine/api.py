"""The docking engine: the whole docking as one differentiable CasADi function.

For a scenario *structure* (:class:`Structure`: the contact model, the profile
kinds, the number of control forces, the output grid and the integrator), the
engine builds one ``casadi.Function`` ``docking_engine(p) -> outputs``:

1. contact, Eqs. (1)-(10) (generated ``contact_prescribed`` or
   ``contact_torque_free``), with q̇_c = ṡ(0+) and ν0 = ν(0+) from the
   prescribed motion when there is a maneuver; or an ``impact`` (the runtime
   ``contact_impact`` of :mod:`docking.phases.impact`: restitution and
   friction), computed first, whose q̇_c and ν0 start the ``from-contact``
   profiles of a maneuver after it;
2. V^c_0 by Eq. (12) (generated ``cmc_velocity``), then the maneuver,
   Eqs. (11)-(22): a ``casadi.integrator`` node inside the same graph
   (:mod:`docking.phases.maneuver`), its states mapped to the sampled outputs;
3. latch, Eqs. (23)-(33) (generated ``latch``), from the prescribed motion
   and the integrated Ω_T, V^c_T at T.

The function is differentiable end to end (``jacobian``, ``forward`` and
``reverse`` go through the integrator's sensitivities).  Its input p is one
flat vector laid out by :func:`layout`, which is built from the generated
functions' ports (names, shapes, descriptions, units and frames as derive emits them)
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

This module puts the engine's public names in one namespace
(``from docking.engine import api as engine``): the structure and layout of
p from :mod:`docking.engine.core`, the graph from :mod:`docking.engine.build`,
the evaluation from :mod:`docking.engine.evaluate`; it also writes the tables
of ``docs/engine.md`` (``python -m docking.engine.api docs/engine.md``).

Typical use::

    st = structure(scenario)
    p = pack(scenario)
    out = function(st)(p=p)          # dict of casadi.DM
    res = unpack(st, out, p)         # numpy arrays, per phase
"""

from __future__ import annotations

from pathlib import Path

from docking.engine import loader as _loader
from docking.engine.build import (
    ENGINE_SOURCES,
    LATCH,
    SAMPLED,
    UNROLL_SAMPLES,
    Compiled,
    Split,
    function,
    graph,
    is_compiled,
    output_names,
    prepare,
    sources_digest,
    split,
)
from docking.engine.core import (
    CONTACT_FUNCTIONS,
    FLAGS,
    IMPACT_INPUTS,
    IMPACT_OUTPUTS,
    IMPACT_STARTS,
    MODE_NAMES,
    NOT_DIFFERENTIABLE,
    RUNTIME_CONTACTS,
    SCENARIO_KEYS,
    Slot,
    Structure,
    check_chain,
    contact_generated,
    contact_ports,
    layout,
    pack,
    pack_values,
    refuse_mechanism,
    size,
    structure,
    supports,
)
from docking.engine.evaluate import (
    BLOCK,
    CLOSED_FORM_BLOCK,
    closed_form,
    closed_form_checked,
    evaluate,
    results,
    run,
    run_many,
    unpack,
)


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
    fn = graph(st)
    rows = ["| output | rows x columns | unit | what |", "|---|---|---|---|"]
    for k, name in enumerate(fn.name_out()):
        desc, unit = _describe_output(st, name)
        rows.append(f"| `{name}` | {fn.size1_out(k)}x{fn.size2_out(k)} | {unit} | {desc} |")
    return "\n".join(rows) + "\n"


def _describe_output(st: Structure, name: str) -> tuple[str, str]:
    phase, key = name.split("_", 1)
    if phase == "maneuver":
        return _MANEUVER_DESCRIPTIONS[key]
    gen = contact_ports(st.model) if phase == "contact" else _loader.ports("latch")
    port = gen.port(key)
    return port.description, port.unit


#: (description, unit) of each maneuver output of the engine.
_MANEUVER_DESCRIPTIONS = {
    "Omega": ("angular velocity of M, main axes at t, per sample", "rad/s"),
    "attitude": ("quaternion of M, scalar first, main axes at t -> at contact, per sample", "1"),
    "rotation_vector": ("theta, M's rotation since contact, per sample", "rad"),
    "control_force": ("each control force on M (3 per force), main axes at t, per sample", "N"),
    "mechanism_force": ("force of the docking mechanism on M, per sample", "N"),
    "mechanism_torque": ("mechanism torque on M about its mass centre, per sample", "N m"),
    "VC": ("CMC velocity, main axes at contact, per sample", "m/s"),
    "hc": ("system angular momentum about the CMC, main axes at t, per sample", "kg m^2/s"),
    "Hc": ("hc in main axes at contact, per sample", "kg m^2/s"),
    "port_position": ("s(t), m's port from M's mass centre, per sample", "m"),
    "q": ("m's mass centre from M's, main axes, per sample", "m"),
    "qdot_rel": ("q', rate of q as seen in main axes, per sample", "m/s"),
    "C": ("DCM rendezvous -> main axes (row-major), per sample", "1"),
    "nu": ("angular velocity of m relative to M, per sample", "rad/s"),
    "Omega_T": ("Omega at T, main axes at T", "rad/s"),
    "VC_T": ("V^c_T, CMC velocity, main axes at T", "m/s"),
    "rotation_vector_T": ("theta(T), M's rotation during the maneuver (the last sample)", "rad"),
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
    of :data:`REFERENCE` (``python -m docking.engine.api docs/engine.md``)."""
    for what, (begin, end) in _MARKERS.items():
        table = layout_markdown(REFERENCE) if what == "layout" else outputs_markdown(REFERENCE)
        head, sep, rest = text.partition(begin)
        _, sep2, tail = rest.partition(end)
        if not sep or not sep2:
            raise ValueError(f"the document has no {begin} ... {end} markers")
        text = f"{head}{begin}\n{table}{end}{tail}"
    return text


if __name__ == "__main__":  # python -m docking.engine.api docs/engine.md
    import sys

    for _path in sys.argv[1:]:
        _doc = Path(_path)
        _doc.write_text(document_tables(_doc.read_text()))


__all__ = [
    "BLOCK",
    "ENGINE_SOURCES",
    "LATCH",
    "UNROLL_SAMPLES",
    "Compiled",
    "graph",
    "sources_digest",
    "unpack",
    "CLOSED_FORM_BLOCK",
    "CONTACT_FUNCTIONS",
    "IMPACT_INPUTS",
    "IMPACT_OUTPUTS",
    "IMPACT_STARTS",
    "MODE_NAMES",
    "NOT_DIFFERENTIABLE",
    "RUNTIME_CONTACTS",
    "check_chain",
    "contact_generated",
    "contact_ports",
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
    "refuse_mechanism",
    "results",
    "run",
    "run_many",
    "size",
    "split",
    "Split",
    "structure",
    "supports",
]
