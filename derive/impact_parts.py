"""Helpers of :mod:`derive.impact`: the block chain, exact checks, and the
numerically stable arrangements with their proofs.

The arrangements emitted for CasADi never form an inverse.  Each replaces the
paper's chain (cofactor inverses, K^-1 by its adjugate) with LDL^T solves
(:func:`derive.closed_form.ldl_solve`, which proves each solve), and
:func:`prove_numeric` proves the replaced outputs equal: each solve's target is
mapped to the paper's value, which is checked (:func:`solves_like`) to solve the
same non-singular system.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from derive.bodies import skew
from derive.closed_form import (
    Block,
    BlockSpec,
    expand_blocks,
    ldl_solve,
    make_block,
    same,
    symbol_matrix,
)
from derive.zero import all_zero, polynomial_zero


class Chain:
    """Blocks appended in emission order."""

    def __init__(self, blocks: Sequence[Block] = ()):
        self.blocks = list(blocks)

    def add(self, spec: BlockSpec, value) -> Block:
        blk = make_block(spec, sp.Matrix(value) if not isinstance(value, sp.Matrix) else value)
        self.blocks.append(blk)
        return blk

    def own(self, name: str, symbols: sp.Matrix, value, description: str, latex: str = "") -> Block:
        blk = Block(name, symbols, sp.Matrix(value), description, latex)
        self.blocks.append(blk)
        return blk

    def sym(self, name: str) -> sp.Matrix:
        return next(b for b in self.blocks if b.name == name).symbols


def as_matrix(x) -> sp.Matrix:
    return x if isinstance(x, sp.MatrixBase) else sp.Matrix([x])


def check(lhs, rhs, blocks: Sequence[Block], what: str) -> None:
    """Raise unless ``lhs == rhs`` identically once ``blocks`` are expanded."""
    if not same(as_matrix(expand_blocks(lhs, blocks)), as_matrix(expand_blocks(rhs, blocks))):
        raise AssertionError(f"impact: {what} does not hold")


def light(blocks: Sequence[Block]) -> list[Block]:
    """Without C i C^T: the identities hold for any symmetric i'."""
    return [b for b in blocks if b.name != "iM"]


def block_symbols(blocks: Sequence[Block], name: str) -> sp.Matrix:
    return next(b for b in blocks if b.name == name).symbols


def prove_numeric(
    numeric: Sequence[Block],
    paper: Sequence[Block],
    solved: dict[sp.Symbol, sp.Expr],
    shared: Sequence[Block],
    what: str,
) -> None:
    """Every symbol the numeric chain defines that the paper's chain defines too
    has the same value, given the numeric solves' targets equal ``solved``
    (each proven: ldl_solve proves the solve, and the paper's value is checked
    to satisfy the same system, whose solution is unique).  ``shared`` blocks
    (the definitions) are left unexpanded on both sides."""
    skip = {b.name for b in shared}
    paper_def = {s_: v for b in paper if b.name not in skip for s_, v in b.pairs()}
    paper_blocks = [b for b in paper if b.name not in skip]
    numeric_value: dict[sp.Symbol, sp.Expr] = {}
    for blk in numeric:
        if blk.name in skip:
            continue
        for s_, v in blk.pairs():
            numeric_value[s_] = v
    targets = set(solved)
    for s_, v in numeric_value.items():
        if s_ in targets or s_ not in paper_def:
            continue
        # the numeric value in terms of the solve targets and the paper's symbols
        lhs = v
        for _ in range(len(numeric)):
            free = lhs.free_symbols & (set(numeric_value) - set(paper_def) - targets)
            if not free:
                break
            lhs = lhs.xreplace({f: numeric_value[f] for f in free})
        lhs = lhs.xreplace(solved)
        a = expand_blocks(lhs, paper_blocks)
        b = expand_blocks(paper_def[s_], paper_blocks)
        if polynomial_zero([a - b]):
            continue
        # K's symmetric block takes its lower triangle from the upper one:
        # equal once W_M, W_m are written through the (symmetric) inverses.
        d = expand_blocks(a - b, [b for b in shared if b.name in ("W_M", "W_m")])
        if not all_zero([d]):
            raise AssertionError(f"impact: {what}: {s_} differs from the paper's arrangement")


def solves_like(A: sp.Matrix, rhs: sp.Matrix, solution, blocks: Sequence[Block], what: str):
    """Check that the paper's ``solution`` (cofactor blocks expanded) solves A x = rhs."""
    gap = A * expand_blocks(solution, blocks) - rhs
    if not all_zero(gap):
        raise AssertionError(f"impact: the paper's {what} does not solve its system")


def opaque(defs: Sequence[Block], c: Chain) -> list[Block]:
    """The blocks a proof of a numeric arrangement leaves unexpanded: the
    definitions, the inverses, W_M, W_m and the unit normal (each solve is
    mapped to them, see :func:`prove_numeric`)."""
    keep = ("det_I", "I_inv", "det_iM", "iM_inv", "W_M", "W_m", "n")
    return [*defs, *[b for b in c.blocks if b.name in keep]]


def inverse_blocks_of(chain: Chain) -> list[Block]:
    return [b for b in chain.blocks if b.name in ("det_I", "I_inv", "det_iM", "iM_inv")]


def numeric_sticking(z, defs, chain, c, nvec, g, h, un1) -> list[Block]:
    """g = K^-1 u^- and h = K^-1 n without K^-1, through the 6x6 generalised
    inertia of the two rotations (as the torque-free contact):

        K6 Z = -mu_r B^T [u^-, n],  [g, h] = mu_r ([u^-, n] + B Z),
        K6 = diag(I, i') + mu_r B^T B,  B = [-[P]x, [p]x],

    and the changes of the angular velocities Z_M c, Z_m c for the impulse
    Pi = [g, h] c.  Proof: (a) D Z + B^T Y = K6 Z - rhs identically, so on the
    solution (ldl_solve) D Z = -B^T Y, which W Y satisfies too (W = D^-1 B'
    expanded), hence Z = W Y; (b) with Z = W Y, K Y - b = (Y - mu_r (b + B Z))/mu_r
    identically, so K Y = b: Y = [g, h] of the paper; (c) the outputs then equal
    the paper's (:func:`prove_numeric`)."""
    s = z.s
    P, p, iM = block_symbols(defs, "P"), block_symbols(defs, "p"), block_symbols(defs, "iM")
    mu_r = block_symbols(defs, "mu_r")[0]
    u_minus = block_symbols(defs, "qdot_m")
    n = Chain([b for b in c.blocks if b.name == "n"])
    B = sp.Matrix.hstack(-skew(P), skew(p))
    D = sp.diag(s.main.inertia, iM)
    b = sp.Matrix.hstack(u_minus, nvec)
    K6 = n.add(
        BlockSpec(
            "K6", "generalised inertia of the two rotations at contact, diag(I, i') + mu_r B^T B",
            symmetric=True,
        ),
        D + mu_r * B.T * B,
    )  # fmt: skip
    rhs = n.add(BlockSpec("c6s", "right-hand sides -mu_r B^T [u^-, n]"), -mu_r * B.T * b)
    Z = symbol_matrix("zs", 6, 2)
    Y = mu_r * (b + B * Z)
    # (a)
    ident = D * Z + B.T * Y - (K6.value * Z - rhs.value)
    if any(sp.expand(e) != 0 for e in ident):
        raise AssertionError("impact: D Z + B^T Y != K6 Z - rhs")
    W = sp.Matrix.vstack(chain.sym("W_M"), chain.sym("W_m"))
    Ysym = sp.Matrix.hstack(g, h)
    W_blocks = [bl for bl in chain.blocks if bl.name in ("W_M", "W_m")]
    check(D * W * Ysym, -B.T * Ysym, [*light(defs), *inverse_blocks_of(chain), *W_blocks],
           "D W Y = -B^T Y")  # fmt: skip
    # (b)
    K_form = next(bl for bl in chain.blocks if bl.name == "K").value
    check(K_form * Ysym - b, (Ysym - mu_r * (b + B * W * Ysym)) / mu_r, [], "K Y - b identity")
    n.blocks += ldl_solve("zs", K6.symbols, rhs.symbols, "K6 Z = c6s", Z, refine=False)[0]
    n.own("g", g, Y[:, 0], "K^-1 u^- through the 6x6 generalised inertia")
    n.own("h", h, Y[:, 1], "K^-1 n through the 6x6 generalised inertia")
    n.blocks += [bl for bl in c.blocks if bl.name in ("ks", "un1", "Pi", "Pn", "V0", "v0")]
    dOm = Z[:3, 0] + z.e * un1 * Z[:3, 1]
    dom = Z[3:, 0] + z.e * un1 * Z[3:, 1]
    n.own("Omega0", s.Omega0, s.Lambda0 + dOm, "Omega0 after the impact")
    n.own("omega0", s.omega0, s.lambda0 + dom, "omega0 after the impact")
    n.blocks += [bl for bl in c.blocks if bl.name == "u_p"]
    solved = dict(zip(Z, W * Ysym, strict=True)) | {x: x for x in (*g, *h)}
    kept = [*opaque(defs, c), *[bl for bl in c.blocks if bl.name in ("g", "h")]]
    prove_numeric(n.blocks, c.blocks, solved, kept, "contact_impact_sticking")
    return [*defs, *n.blocks]
