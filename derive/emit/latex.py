"""LaTeX export of the derivations: one fragment per phase in ``generated/latex/``.

Each fragment (``contact.tex``, ``maneuver.tex``, ``latch.tex``,
``examples.tex``) needs only amsmath.  For every registered derivation of the
phase it prints

- the governing equations in the paper's vector notation
  (:mod:`derive.governing`), each checked against the equations as assembled
  from the body descriptions (:attr:`ClosedForm.equations`), with the paper's
  number as ``\\tag{}``;
- the closed-form solution as the chain of named intermediates
  (:attr:`ClosedForm.blocks`: epsilon, mu_r, I_0^c, H_0^c, ...), each defined in
  terms of the inputs and the intermediates before it, never expanded;
- the outputs in terms of those intermediates.

``examples.tex`` is :mod:`derive.emit.paper_form`'s.  The pieces live in
:mod:`derive.emit.printer` (symbol names, the printer),
:mod:`derive.emit.layout` (line breaking, displays) and
:mod:`derive.emit.roundtrip` (the check every fragment passes before it is
written).  Output is deterministic: sympy's canonical term order, ports and
blocks in declared order.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Sequence

import sympy as sp

from derive.closed_form import ClosedForm
from derive.emit.impact_tex import impact_section
from derive.emit.layout import (
    HEADER,
    PHASE_EQUATIONS,
    PHASE_TITLES,
    PHASES,
    Display,
    Fragment,
    Row,
    Writer,
)
from derive.emit.paper_form import examples_fragment
from derive.emit.printer import (
    DockingLatexPrinter,
    component_latex,
    describe,
    escape_text,
    fallback_latex,
    inline_math,
    sentence,
    symbol_names,
)
from derive.emit.restitution_tex import RESTITUTION_FUNCTIONS, restitution_section
from derive.emit.roundtrip import require_round_trip
from derive.governing import VectorForms, vector_forms
from derive.impact import IMPACT_FUNCTIONS


def _equation_tag(description: str) -> str:
    m = re.search(r"Eq\. \((\d+[a-z]?)\)", description)
    return m.group(1) if m else ""


def _key(latex: str, value) -> tuple[str, str]:
    """What a definition shows: its symbol and its value (as printed)."""
    if hasattr(value, "latex"):  # a vector form
        return latex, value.latex(str)
    return latex, sp.srepr(value)


def _is_own_symbols(value: sp.Matrix) -> bool:
    return all(isinstance(e, sp.Symbol) or e == 0 for e in value)


def _rows_of(symbols: sp.Matrix, value: sp.Matrix, printer: DockingLatexPrinter) -> list[Row]:
    seen: set[sp.Symbol] = set()
    rows = []
    for s, v in zip(symbols, value, strict=True):
        if isinstance(s, sp.Symbol) and s not in seen:
            seen.add(s)
            rows.append(Row(printer.spell(s), v, symbol=s))
    return rows


#: Code names without a digit or underscore that descriptions use ("determinant of Jc").
CODE_NAMES = {"eps", "Jc", "iM", "J", "I", "K0"}


def _known_names(cf: ClosedForm) -> dict[str, str]:
    """Port and block names worth typesetting in prose."""
    known: dict[str, str] = {}
    for item in [*cf.inputs, *cf.outputs, *cf.blocks]:
        # English words ("impulse", "torque") stay words; code names have a
        # digit or an underscore in them.
        code_like = re.search(r"[0-9_]", item.name) or item.name in CODE_NAMES
        if item.latex and code_like and item.name not in known:
            known[item.name] = item.latex
    return known


VECTOR_NOTATION = (
    "in the paper's vector notation: components in main axes, $\\times$ the cross product, "
    "$\\mathbf{A} \\cdot \\mathbf{b}$ a tensor applied to a vector (or a scalar product), "
    "$\\mathbf{C} \\, \\mathbf{i} \\, \\mathbf{C}^{T}$ a matrix product, "
    "$\\left[\\mathbf{a}\\right]_{\\times}$ the matrix of $\\mathbf{a} \\times$ and "
    "$\\mathbf{1}$ the unit tensor; products read left to right"
)


def closed_form_section(
    cf: ClosedForm, w: Writer, level: str = "subsection", vector: bool = False
) -> None:
    """One derivation: inputs, governing equations, intermediates, outputs.

    With ``vector``, the governing equations and every intermediate and output
    that has one are printed in vector form (:func:`derive.governing.vector_forms`,
    checked equal to the components); the rest, the solutions of the 3x3
    systems, in components.
    """
    forms = vector_forms(cf) if vector else VectorForms()
    p = w.printer
    # A description may name a quantity another derivation of the fragment
    # defines ("nu0" in the impact's): typeset it as that one does.
    known = {**w.known, **_known_names(cf)}
    # The solved unknowns are blocks without typesetting of their own; the
    # output port that carries the same symbols names them.
    by_symbols = {tuple(port.value): port for port in cf.outputs}
    w.text(f"\\{level}{{{escape_text(cf.summary)}}}")
    w.text(
        f"Derivation \\texttt{{{escape_text(cf.name)}}} "
        f"(module \\texttt{{{escape_text(cf.module)}}})."
    )
    # Each symbol is defined once per fragment: inputs and intermediates that
    # an earlier derivation of the fragment defined alike are not repeated.
    fresh = [port for port in cf.inputs if _key(port.latex, port.value) not in w.seen]
    if vector and len(fresh) < len(cf.inputs):
        w.text("Inputs as above" + ("." if not fresh else ", and:"))
    items = [
        f"  \\item[{inline_math(port.latex) or escape_text(port.name)}] "
        f"{describe(port.description, known)}"
        for port in (fresh if vector else cf.inputs)
    ]
    w.seen |= {_key(port.latex, port.value) for port in cf.inputs}
    if items:
        w.text(
            "\\paragraph{Inputs.}\n\\begin{description}\n"
            + "\n".join(items)
            + "\n\\end{description}"
        )
    if cf.equations and forms.equations:
        w.text(
            f"\\paragraph{{Governing equations,}} {VECTOR_NOTATION}.  Each is checked "
            "against its components as assembled from the body descriptions; symbols "
            "not yet defined are defined under the solution below."
        )
        for name, (_vec, what) in forms.defined.items():
            w.text(f"Here ${name}$ is {what}.")
    elif cf.equations:
        w.text(
            "\\paragraph{Governing equations,} as assembled from the body descriptions "
            "(components along $\\mathbf{E}_1$, $\\mathbf{E}_2$, $\\mathbf{E}_3$)."
        )
    if cf.equations:
        for eq in cf.equations:
            if eq.tag in forms.equations:
                veq = forms.equations[eq.tag]
                row = Row(
                    veq.lhs,
                    veq.rhs,
                    source=sp.Matrix(eq.rhs),
                    lhs_source=sp.Matrix(eq.lhs),
                    blocks=forms.expand[("equation", eq.tag)],
                )
                intro = describe(sentence(eq.description), known) + f", Eq.~({eq.tag}):"
                w.display(Display((row,), eq.tag, intro, governing=True))
                continue
            lhs = eq.lhs if isinstance(eq.lhs, sp.MatrixBase) else sp.Matrix([eq.lhs])
            rhs = eq.rhs if isinstance(eq.rhs, sp.MatrixBase) else sp.Matrix([eq.rhs])
            rows = tuple(
                Row(a, b) for a, b in zip(lhs, rhs, strict=True) if not (a == 0 and b == 0)
            )
            if rows:
                intro = describe(sentence(eq.description), known) + f", Eq.~({eq.tag}):"
                w.display(Display(rows, eq.tag, intro, governing=True))
    if cf.blocks:
        w.text("\\paragraph{Closed-form solution,} through named intermediates, in order.")
        shown = {
            blk.name: _key(blk.latex, forms.blocks.get(blk.name, blk.value)) for blk in cf.blocks
        }
        again = [blk for blk in cf.blocks if vector and blk.latex and shown[blk.name] in w.seen]
        if again:
            w.text("As above: " + ", ".join(inline_math(blk.latex) for blk in again) + ".")
        for blk in cf.blocks:
            if blk.name in {b.name for b in again}:
                continue
            w.seen.add(shown[blk.name])
            port = by_symbols.get(tuple(blk.symbols))
            # A solved unknown has no typesetting of its own: its port's
            # symbol is the left side ("= Omega_0 + nu_0" alone reads as nothing).
            latex = blk.latex or (port.latex if port else "")
            if blk.name in forms.blocks:
                rows = [
                    Row(
                        latex,
                        forms.blocks[blk.name],
                        source=blk.value,
                        blocks=forms.expand[("block", blk.name)],
                    )
                ]
            else:
                rows = _rows_of(blk.symbols, blk.value, p)
            if not rows:
                continue
            description = port.description if (port and not blk.latex) else blk.description
            label = inline_math(latex) or escape_text(blk.name)
            tag = blk.tag or _equation_tag(description)
            w.display(Display(tuple(rows), tag, f"{label}: {describe(description, known)}."))
    outs = [port for port in cf.outputs if not _is_own_symbols(port.value)]
    if outs:
        w.text("\\paragraph{Outputs} in terms of the intermediates.")
        for port in outs:
            if port.name in forms.outputs:
                value = port.value if port.size > 1 else port.value[0]
                rows = [
                    Row(
                        port.latex,
                        forms.outputs[port.name],
                        source=value,
                        blocks=forms.expand[("output", port.name)],
                    )
                ]
                label = inline_math(port.latex) or escape_text(port.name)
                w.display(
                    Display(
                        tuple(rows),
                        _equation_tag(port.description),
                        f"{label}: {describe(port.description, known)}.",
                    )
                )
                continue
            rows = []
            r, c = port.shape
            for k, value in enumerate(port.flat()):
                index = f"{k // c + 1}{k % c + 1}" if c > 1 else f"{k + 1}"
                if port.size == 1:
                    lhs = port.latex or escape_text(port.name)
                elif port.latex:
                    lhs = component_latex(port.latex, index)
                else:
                    lhs = fallback_latex(f"{port.name}_{index}")
                rows.append(Row(lhs, value))
            rows = [row for row in rows if row.rhs != 0]
            if rows:
                label = inline_math(port.latex) or escape_text(port.name)
                w.display(
                    Display(
                        tuple(rows),
                        _equation_tag(port.description),
                        f"{label}: {describe(port.description, known)}.",
                    )
                )


#: Derivation modules whose phase their name does not say: the impact is a contact model.
MODULE_PHASES = {"impact": "contact", "compliant_restitution": "contact"}


def phase_of(cf: ClosedForm) -> str:
    """The paper phase a derivation belongs to, from its module or name."""
    module = cf.module.rsplit(".", 1)[-1]
    if module in MODULE_PHASES:
        return MODULE_PHASES[module]
    for phase in PHASES:
        if module == phase or cf.name.startswith(phase):
            return phase
    return ""


def phase_fragment(
    phase: str,
    forms: Sequence[ClosedForm],
    title: str = "",
    vector: bool = False,
    numbered: set[str] | None = None,
    owned: set[str] | None = None,
) -> Fragment:
    """The fragment of one phase from its derivations (in the given order);
    ``vector`` as in :func:`closed_form_section` (the emitted fragments; a
    specialisation, planar say, reads best in components).  ``numbered``: the
    paper equation numbers that earlier fragments of the document already
    showed (updated); ``owned``: the numbers this fragment may print (the
    others another fragment prints); a display under any other is marked
    "cf. (N)", as is one read out of a governing equation under its number."""
    w = Writer(symbol_names(forms))
    w.reserved = {eq.tag for cf in forms for eq in cf.equations if eq.tag}
    if numbered is not None:
        w.numbered = numbered
    if owned is not None:
        w.owned = owned
    for cf in forms:
        for name, tex in _known_names(cf).items():
            w.known.setdefault(name, tex)
    w.text(HEADER.rstrip())
    w.text(f"\\section{{{title or PHASE_TITLES[phase]}}}")
    w.text(
        f"Paper {PHASE_EQUATIONS.get(phase, '')}, derived by \\texttt{{derive}} from the body "
        "descriptions.  A component of a vector along $\\mathbf{E}_k$ carries the index "
        "after its subscript ($\\Omega_{0,k}$ of $\\boldsymbol{\\Omega}_0$), an entry of a "
        "tensor two ($I_{jk}$ of $\\mathbf{I}$); $\\mathbf{I}$ and $\\mathbf{i}$ are the "
        "ordinary positive-definite inertia tensors."
    )
    impact = [cf for cf in forms if cf.name in IMPACT_FUNCTIONS]
    restitution = [cf for cf in forms if cf.name in RESTITUTION_FUNCTIONS]
    for cf in forms:
        if cf not in impact and cf not in restitution:
            closed_form_section(cf, w, vector=vector)
    if impact:
        impact.sort(key=lambda cf: IMPACT_FUNCTIONS.index(cf.name))
        impact_section(w, impact, closed_form_section, vector=vector)
    if restitution:
        restitution_section(w, restitution)
    return w.fragment()


# --------------------------------------------------------------------------
# Emitter


def home_phase(tag: str) -> str:
    """The phase of the paper whose section holds Eq. (``tag``)
    (:data:`~derive.emit.layout.PHASE_EQUATIONS`): (1)-(10) and the appendix's
    (I.n) contact, (C.n) compliant, (11)-(22) maneuver, (23)-(33) latch, the rest
    the examples."""
    if tag.startswith("I."):
        return "contact"
    if tag.startswith("C."):
        return "compliant"
    m = re.match(r"\d+", tag)
    n = int(m.group(0)) if m else 0
    return "contact" if n <= 10 else "maneuver" if n <= 22 else "latch" if n <= 33 else "examples"


def _mentioned_tags(cf: ClosedForm) -> set[str]:
    """The equation numbers the displays of ``cf`` are printed under."""
    tags = {eq.tag for eq in cf.equations}
    tags |= {blk.tag or _equation_tag(blk.description) for blk in cf.blocks}
    tags |= {_equation_tag(port.description) for port in [*cf.blocks, *cf.outputs]}
    return tags - {""}


def number_owners(by_phase: dict[str, list[ClosedForm]]) -> dict[str, str]:
    """equation number -> the fragment that prints it as a number: the paper
    section's own (:func:`home_phase`) when it shows the equation (the maneuver
    fragment prints Eq. (16), which the contact fragment borrows mu_r from),
    else the first fragment that shows it."""
    shown: dict[str, list[str]] = {}
    for phase in PHASES:
        for cf in by_phase.get(phase, []):
            for tag in _mentioned_tags(cf):
                if phase not in shown.setdefault(tag, []):
                    shown[tag].append(phase)
    return {
        tag: home_phase(tag) if home_phase(tag) in phases else phases[0]
        for tag, phases in shown.items()
    }


def iter_fragments(forms: dict[str, ClosedForm]) -> Iterator[tuple[str, Fragment]]:
    """(phase, fragment) for every phase that has content, in :data:`PHASES`
    order, each made only when asked for (the examples fragment last: it may
    still be computing in a worker, :func:`derive.emit.paper_form.prefetch_examples`)."""
    by_phase: dict[str, list[ClosedForm]] = {}
    for name in sorted(forms):
        phase = phase_of(forms[name])
        if phase:
            by_phase.setdefault(phase, []).append(forms[name])
    # One equation number labels one display in the whole document (the
    # fragments in this order, docking.io.latex): the others read "cf. (N)".
    numbered: set[str] = set()
    owners = number_owners(by_phase)
    for phase in PHASES:
        if phase == "examples":
            frag = examples_fragment()
            if frag is not None:
                yield phase, frag
        elif phase in by_phase:
            owned = {tag for tag, owner in owners.items() if owner == phase}
            yield (
                phase,
                phase_fragment(phase, by_phase[phase], vector=True, numbered=numbered, owned=owned),
            )


def fragments(forms: dict[str, ClosedForm]) -> dict[str, Fragment]:
    """Every phase fragment that has content, keyed by phase."""
    return dict(iter_fragments(forms))


def emit_latex(forms: dict[str, ClosedForm]) -> dict[str, str]:
    """``latex/<phase>.tex`` for every phase with derivations (an EXTRA_EMITTER).

    Refuses (:class:`~derive.emit.roundtrip.RoundTripError`) to emit a fragment
    with a display that does not read back as what it was printed from; each
    is checked as soon as it is made.
    """
    out = {}
    for phase, frag in iter_fragments(forms):
        path = f"latex/{phase}.tex"
        require_round_trip(path, frag.text, frag)
        out[path] = frag.text
    return out
