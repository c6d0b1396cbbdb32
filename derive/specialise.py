"""Specialise a phase's closed forms on the fly and print them as LaTeX.

``python -m derive.specialise --phase contact --structure planar`` prints the
contact phase re-derived for planar bodies (the paper's examples: motion in
the X1-X2 plane, rotations about X3); ``--structure diagonal`` takes principal
axes (no products of inertia); ``general`` is what ``generated/latex/`` ships.

Two routes, both exact:

- **re-derivation** from specialised body descriptions
  (:func:`derive.contact.contact_symbols` takes a structure), so that
  structural zeros never enter the elimination;
- **substitution** into the general closed form, for phases whose module
  builds general bodies only: each input port is given the structure's zeros
  (a translation loses its X3 component, a rotation its X1 and X2 components,
  an inertia tensor its products with X3, a DCM becomes a rotation about X3),
  and every named intermediate that vanishes is dropped from the later ones.
  Substituting inputs into a general closed form is always valid; which ports
  count as rotations is read from their descriptions.

This path imports sympy (it is build-time ``derive``, not the runtime).
"""

from __future__ import annotations

import argparse
import random
import sys
from collections.abc import Callable
from pathlib import Path

import sympy as sp

from derive.bodies import STRUCTURES, scalar
from derive.closed_form import Block, ClosedForm, Equation, Port
from derive.emit.latex import PHASE_TITLES, examples_fragment, phase_fragment, phase_of
from derive.registry import derivations

SPECIALISABLE = ("contact", "maneuver", "latch")
ROUTES = ("auto", "rederive", "substitute")


def _rederive_contact(structure: str) -> list[ClosedForm]:
    from derive.contact import MODELS, contact_symbols, solve

    return [solve(contact_symbols(structure), model) for model in MODELS]


#: Phases whose module re-derives from specialised body descriptions.
REDERIVE: dict[str, Callable[[str], list[ClosedForm]]] = {"contact": _rederive_contact}


# --------------------------------------------------------------------------
# Substitution


def port_kind(port: Port) -> str:
    """How a structure constrains a port: translation, rotation, inertia, dcm,
    quaternion, or other (left alone)."""
    d = port.description.lower()
    if port.shape == (3, 3):
        if "inertia" in d:
            return "inertia"
        if "dcm" in d or "direction cosine" in d or "attitude" in d:
            return "dcm"
        return "other"
    if port.shape == (4, 1):
        return "quaternion" if "quaternion" in d else "other"
    if port.shape == (3, 1):
        angular = ("angular", "torque", "rotation", "rotational")
        return "rotation" if any(w in d for w in angular) else "translation"
    return "other"


def _structure_values(port: Port, structure: str, angle: str) -> dict[sp.Symbol, sp.Expr]:
    kind = port_kind(port)
    v = port.value
    zero: list[tuple[int, int]] = []
    if kind == "inertia":
        off = [(0, 1), (1, 0), (0, 2), (2, 0), (1, 2), (2, 1)]
        zero = (
            off
            if structure == "diagonal"
            else ([(0, 2), (2, 0), (1, 2), (2, 1)] if structure == "planar" else [])
        )
    elif structure == "planar":
        zero = {
            "translation": [(2, 0)],
            "rotation": [(0, 0), (1, 0)],
            "quaternion": [(1, 0), (2, 0)],
        }.get(kind, [])
        if kind == "dcm":
            # The paper's attitude error: delta0 at contact, delta(t) later.
            theta = scalar(angle if port.name == "C" else f"{angle}_{port.name}")
            c, s = sp.cos(theta), sp.sin(theta)
            rot = sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])
            return {
                v[j, k]: rot[j, k]
                for j in range(3)
                for k in range(3)
                if isinstance(v[j, k], sp.Symbol)
            }
    return {v[j, k]: sp.Integer(0) for j, k in zero if isinstance(v[j, k], sp.Symbol)}


def _is_zero(expr: sp.Expr, rng: random.Random) -> bool:
    """Exact zero test; a cheap rational probe first rules most entries out."""
    if expr == 0:
        return True
    syms = sorted(expr.free_symbols, key=str)
    point = {s: sp.Rational(rng.randint(2, 97), rng.randint(2, 97)) for s in syms}
    probe = expr.xreplace(point)
    if probe.is_number and abs(sp.N(probe, 30)) > sp.Float("1e-20"):
        return False
    return sp.simplify(expr) == 0


def substitute(cf: ClosedForm, structure: str) -> ClosedForm:
    """The closed form ``cf`` with its inputs restricted to ``structure``."""
    if structure not in STRUCTURES:
        raise ValueError(f"structure must be one of {STRUCTURES}, got {structure!r}")
    rng = random.Random(20240607)
    sub: dict[sp.Symbol, sp.Expr] = {}
    angle = "delta0" if phase_of(cf) == "contact" else "delta"
    for port in cf.inputs:
        sub.update(_structure_values(port, structure, angle))

    def fix(m: sp.Matrix) -> sp.Matrix:
        return sp.Matrix(m).xreplace(sub)

    inputs = [Port(p.name, fix(p.value), p.description, p.latex) for p in cf.inputs]
    blocks: list[Block] = []
    for blk in cf.blocks:
        value = fix(blk.value)
        symbols = sp.Matrix(blk.symbols)
        for n, (s, e) in enumerate(zip(blk.symbols, value, strict=True)):
            if isinstance(s, sp.Symbol):
                if s in sub:
                    symbols[n] = sub[s]
                    value[n] = sub[s]
                elif _is_zero(e, rng):
                    sub[s] = sp.Integer(0)
                    symbols[n] = 0
                    value[n] = 0
        blocks.append(Block(blk.name, symbols, value, blk.description, blk.latex, blk.tag))
    outputs = [Port(p.name, fix(p.value), p.description, p.latex) for p in cf.outputs]
    equations = [
        Equation(
            e.tag,
            fix(e.lhs) if isinstance(e.lhs, sp.MatrixBase) else sp.sympify(e.lhs).xreplace(sub),
            fix(e.rhs) if isinstance(e.rhs, sp.MatrixBase) else sp.sympify(e.rhs).xreplace(sub),
            e.description,
        )
        for e in cf.equations
    ]
    return ClosedForm(
        cf.name, cf.module, f"{cf.summary} [{structure}]", inputs, outputs, blocks, equations
    )


# --------------------------------------------------------------------------
# Entry points


def specialised(
    phase: str, structure: str, only: str | None = None, route: str = "auto"
) -> list[ClosedForm]:
    """The closed forms of ``phase`` for bodies of the given structure.

    ``route``: ``rederive`` (from specialised body descriptions), ``substitute``
    (into the general closed form) or ``auto`` (re-derive where the phase's
    module can, else substitute).
    """
    if phase not in SPECIALISABLE:
        raise ValueError(f"phase must be one of {SPECIALISABLE}, got {phase!r}")
    if structure not in STRUCTURES:
        raise ValueError(f"structure must be one of {STRUCTURES}, got {structure!r}")
    if route not in ROUTES:
        raise ValueError(f"route must be one of {ROUTES}, got {route!r}")
    if route == "rederive" and phase not in REDERIVE:
        raise ValueError(f"phase {phase!r} cannot be re-derived for a structure; use substitution")
    forms: list[ClosedForm] = []
    if route in ("auto", "rederive") and phase in REDERIVE:
        try:
            forms = REDERIVE[phase](structure)
        except (ValueError, TypeError) as exc:
            if route == "rederive":
                raise
            # The module's own specialised derivation failed; substituting into
            # the general closed form gives the same functions, so say so and
            # take that route.
            print(
                f"derive.specialise: re-deriving {phase} for {structure} bodies failed ({exc}); "
                "substituting into the general closed form instead",
                file=sys.stderr,
            )
    if not forms:
        regs = derivations()
        general = [regs[name]() for name in regs]
        general = [cf for cf in general if phase_of(cf) == phase]
        forms = general if structure == "general" else [substitute(cf, structure) for cf in general]
    if only is not None:
        forms = [cf for cf in forms if cf.name == only]
    if not forms:
        known = ", ".join(sorted(derivations()))
        raise ValueError(
            f"no derivation for phase {phase!r}{f' named {only!r}' if only else ''}; "
            f"registered: {known}"
        )
    return forms


def specialised_latex(
    phase: str, structure: str, only: str | None = None, route: str = "auto"
) -> str:
    """LaTeX fragment of :func:`specialised` (amsmath)."""
    if phase == "examples":
        frag = examples_fragment()
        if frag is None:
            raise ValueError("derive.examples defines no example results")
        return frag.text
    forms = specialised(phase, structure, only, route)
    title = f"{PHASE_TITLES[phase]}, {structure} bodies"
    return phase_fragment(phase, forms, title).text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m derive.specialise",
        description="Specialise a phase's closed forms and print them as LaTeX.",
    )
    ap.add_argument("--phase", choices=[*SPECIALISABLE, "examples"], default="contact")
    ap.add_argument("--structure", choices=STRUCTURES, default="planar")
    ap.add_argument(
        "--derivation", help="only this registered derivation (e.g. contact_prescribed)"
    )
    ap.add_argument(
        "--route",
        choices=ROUTES,
        default="auto",
        help="re-derive from specialised bodies, or substitute into the general form",
    )
    ap.add_argument("--standalone", action="store_true", help="a complete article document")
    ap.add_argument("-o", "--output", type=Path, help="write here instead of stdout")
    args = ap.parse_args(argv)
    try:
        text = specialised_latex(args.phase, args.structure, args.derivation, args.route)
    except ValueError as exc:
        ap.error(str(exc))
    if args.standalone:
        from docking.io.latex import document

        text = document(text)
    if args.output:
        args.output.write_text(text, encoding="utf-8")
        print(f"wrote {args.output}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
