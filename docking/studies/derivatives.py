"""The derivatives behind :func:`docking.studies.sensitivities.sensitivity`:
the engine's Jacobian, and for an integrated maneuver the forward variational
equations or, when fewer outputs than inputs, the adjoint equations on a grid
of intervals, each as a CasADi function (VM, or compiled to C once).

Everything here is exact algorithmic differentiation of the one engine
function (:mod:`docking.engine.build`): nothing of the physics is written again.
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from docking.engine import api as engine
from docking.engine import compiled as cc
from docking.phases import maneuver as mv

# --------------------------------------------------------------------------
# the Jacobian
# --------------------------------------------------------------------------


@functools.lru_cache(maxsize=32)
def _jacobian_function(st: engine.Structure, outputs: tuple, nz: int) -> ca.Function:
    """(z, p0, D) -> (y, dy/dz) of y = the outputs at p = p0 + D z (MX, VM)."""
    fn = engine.function(st)
    n_p = engine.size(st)
    z = ca.MX.sym("z", nz)
    p0 = ca.MX.sym("p0", n_p)
    D = ca.MX.sym("D", n_p, nz)
    res = fn.call({"p": p0 + ca.mtimes(D, z)})
    parts = []
    for o in outputs:
        e = res[o.engine_name]
        parts.append(e[:, -1] if o.last_column else ca.vec(e))
    y = ca.vertcat(*parts)
    return ca.Function(
        "docking_sensitivity", [z, p0, D], [y, ca.jacobian(y, z)], ["z", "p0", "D"], ["y", "J"]
    )


@functools.lru_cache(maxsize=32)
def _compiled_jacobian(st: engine.Structure, outputs: tuple, nz: int, build: bool):
    if st.method == "cvodes":
        return None
    fn, ok = cc.compile_keyed(
        "docking_sensitivity",
        [repr(st), repr(outputs), str(nz), engine.sources_digest((__name__,))],
        lambda: _jacobian_function(st, outputs, nz),
        flags=engine.FLAGS,
        build=build,
    )
    return fn if ok else None


# The maneuver's derivatives by the variational equations.  The engine is cut
# at its integrator (engine.split): x0, P = pre(p) and y = post(p, xs).  The
# state sensitivity S = dx/dz (nx x nd) obeys S' = A S + B W, A = df/dx,
# B = df/dP restricted to the parameters the inputs move, W = dP/dz, with
# S(0) = dx0/dz; it is integrated with the state by the same integrator (the
# same method and step budget) at the sensitivity tolerance, the error control
# covering both (keeping S in it costs few steps: 261 against 248 at 1e-10 on
# the benchmark).  The state itself, for the values and the closed forms'
# Jacobians, comes from the engine's integrator at the scenario's tolerance.
# A and B are one SX Jacobian of the right-hand side, evaluated once per stage
# and multiplied by all directions (B by W's structural non-zeros only; and
# only the state entries the outputs need, with those they depend on, carry
# S): far fewer operations, and far smaller C,
# than CasADi's generic forward derivative of the integrator, which repeats
# the right-hand side's derivative for every direction.  Then, by the chain
# rule, dy/dz = dy/dp D + dy/dxs dxs/dz.


@functools.lru_cache(maxsize=64)
def _pre_pattern(st: engine.Structure) -> np.ndarray:
    """Structural non-zeros of d(x0, P)/dp (ones, (nx + nP) x n_p)."""
    sp = engine.split(st)
    p = ca.MX.sym("p", engine.size(st))
    J = ca.jacobian(ca.vertcat(*sp.pre(p)), p)
    return np.array(ca.DM(J.sparsity(), 1), dtype=float)


def _directions(
    st: engine.Structure, D: np.ndarray
) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]:
    """(P entries the inputs move, columns of D that reach the integrator, the
    structural non-zeros of W = dP_active/dz over those columns as column-major
    indices), from the structure and the slots D touches (not from its numbers,
    so that a compiled function serves every scenario of the structure and
    inputs)."""
    starts = np.array([sl.start for sl in engine.layout(st)])
    per_slot = np.logical_or.reduceat(D != 0, starts, axis=0)  # slots x columns
    return _reach(st, per_slot.tobytes(), per_slot.shape[1])


@functools.lru_cache(maxsize=256)
def _reach(st: engine.Structure, per_slot: bytes, nz: int):
    pattern, slot = _pre_pattern(st), _slot_index(st)
    touched = np.frombuffer(per_slot, dtype=bool).reshape(-1, nz)[slot]
    reach = (pattern @ touched) != 0  # (nx + nP) x nz
    nx = _state_size(st)
    active = tuple(int(i) for i in np.flatnonzero(np.any(reach[nx:], axis=1)))
    cols = tuple(int(j) for j in np.flatnonzero(np.any(reach, axis=0)))
    W = reach[nx:][list(active)][:, list(cols)]
    wnz = tuple(int(k) for k in np.flatnonzero(W.reshape(-1, order="F")))
    return active, cols, wnz


@functools.lru_cache(maxsize=64)
def _slot_index(st: engine.Structure) -> np.ndarray:
    """The slot number of every entry of p."""
    return np.concatenate([np.full(s.size, k) for k, s in enumerate(engine.layout(st))])


def _state_size(st: engine.Structure) -> int:
    return engine.split(st).ode.size1_in(1)


@functools.lru_cache(maxsize=32)
def _variational_integrator(
    st: engine.Structure,
    active: tuple[int, ...],
    nd: int,
    wnz: tuple[int, ...],
    rtol: float,
    rows: tuple[int, ...],
) -> ca.Function:
    """The integrator of (x_R, S_R), the state's entries ``rows`` (closed under
    the right-hand side's dependence) and their sensitivities: x_R(0), P ->
    x_R and S_R = dx_R/dz on the grid {0, 1}, by the scenario's method and
    step budget at the sensitivity tolerance ``rtol`` (the abstol of
    :func:`docking.phases.maneuver.integrator_options`).  Its parameters are P and the
    entries ``wnz`` of W = dP_active/dz, the others being structural zeros:
    the products with them are not formed."""
    sp = engine.split(st)
    nx, nP = sp.ode.size1_in(1), sp.ode.size1_in(2)
    nr = len(rows)
    tau, xr, P = ca.SX.sym("tau"), ca.SX.sym("x", nr), ca.SX.sym("P", nP)
    x = ca.SX.zeros(nx)
    for k, r in enumerate(rows):
        x[r] = xr[k]  # the other entries do not reach these rows' right-hand side
    f = sp.ode(tau, x, P)[list(rows)]
    S, w = ca.SX.sym("S", nr, nd), ca.SX.sym("w", len(wnz))
    na = len(active)
    rc = [(k % na, k // na) for k in wnz]
    W = ca.SX(ca.Sparsity.triplet(na, nd, [r for r, _ in rc], [c for _, c in rc]), w)
    AB = ca.jacobian(f, ca.vertcat(xr, P[list(active)]))
    ode = ca.densify(ca.vertcat(f, ca.vec(ca.mtimes(AB, ca.vertcat(S, W)))))
    none = ca.SX(0, 1)
    dae = ca.Function(
        "docking_variational_ode",
        [tau, ca.vertcat(xr, ca.vec(S)), none, ca.vertcat(P, w), none],
        [ode, none, none, none],
        ca.dyn_in(),
        ca.dyn_out(),
        {"cse": True},
    )
    opts = mv.integrator_options(st.method, rtol)
    return ca.integrator("maneuver_variational", st.method, dae, 0.0, [0.0, 1.0], opts)


@functools.lru_cache(maxsize=64)
def _state_rows(st: engine.Structure, needed: tuple[int, ...]) -> tuple[int, ...]:
    """The state entries whose sensitivities the entries ``needed`` of x(T)
    depend on: ``needed`` closed under the structural non-zeros of df/dx."""
    sp = engine.split(st)
    nx = sp.ode.size1_in(1)
    tau, x, P = ca.SX.sym("tau"), ca.SX.sym("x", nx), ca.SX.sym("P", sp.ode.size1_in(2))
    A = np.array(ca.DM(ca.jacobian(sp.ode(tau, x, P), x).sparsity(), 1)) != 0
    rows = set(needed)
    while True:
        more = {int(j) for i in rows for j in np.flatnonzero(A[i])} - rows
        if not more:
            return tuple(sorted(rows))
        rows |= more


@functools.lru_cache(maxsize=32)
def _nominal_integrator(st: engine.Structure, intervals: int = 1) -> ca.Function:
    """The engine's integrator (its right-hand side, method and options) on the
    grid j/intervals, j = 0..intervals: the nominal state at the scenario's own
    tolerance (erk's steps do not depend on the grid: x(T) is the engine's)."""
    sp = engine.split(st)
    nx, nP = sp.ode.size1_in(1), sp.ode.size1_in(2)
    tau, x, P = ca.SX.sym("tau"), ca.SX.sym("x", nx), ca.SX.sym("P", nP)
    dae = {"t": tau, "x": x, "p": P, "ode": sp.ode(tau, x, P)}
    grid = np.linspace(0.0, 1.0, intervals + 1).tolist()
    return ca.integrator("maneuver", st.method, dae, 0.0, grid, sp.options)


@functools.lru_cache(maxsize=32)
def _closed_forms(
    st: engine.Structure, outputs: tuple
) -> tuple[ca.Function, ca.Function, tuple[int, ...], tuple[int, ...]]:
    """The closed forms before and after the integrator with their Jacobians:
    ``pre(p) -> (x0; P), d(x0; P)/dp`` and ``post(p, P, xs) -> y, dy/dp,
    dy/dP, dy/dxs``; and the entries of x(T) the outputs read, with those
    entries closed under the right-hand side's dependence (the state rows that
    need sensitivities)."""
    sp = engine.split(st)
    nx = _state_size(st)
    # SX: one flat graph with common subexpressions shared (a small C file;
    # CasADi's MX Jacobians of the generated functions made 3 MB of it).  The
    # MX sparsity of d(x0, P)/dp masks the SX one: V_s is declared without
    # derivatives (engine), which the expanded graph does not keep in every
    # AD mode.
    # The point impact's integration (hundreds of steps, a mapaccum) stays MX:
    # expanded, its SX Jacobian with respect to every slot of p is hundreds of
    # times the size of the MX one.
    flat = st.model != "impact"
    pre = sp.pre.expand() if flat else sp.pre
    pp = pre.sx_in(0) if flat else pre.mx_in(0)
    v = ca.vertcat(*pre.call([pp]))
    mask = ca.DM(_pre_pattern(st))
    Jpre_sx = ca.jacobian(v, pp) * mask
    pre_fn = ca.Function("pre", [pp], [v, Jpre_sx], {"cse": True} if flat else {})
    post = sp.post.expand() if flat else sp.post
    pp, PP, xx = post.sx_in() if flat else post.mx_in()
    res = post.call({"p": pp, "P": PP, "xs": xx})
    parts = []
    for o in outputs:
        e = res[o.engine_name]
        parts.append(e[:, -1] if o.last_column else ca.vec(e))
    yy = ca.vertcat(*parts)
    post_fn = ca.Function(
        "post",
        [pp, PP, xx],
        [yy, ca.jacobian(yy, pp), ca.jacobian(yy, PP), ca.jacobian(yy, xx)],
        {"cse": True} if flat else {},
    )
    # Only the entries of x(T) that the outputs read, and those they depend
    # on, need sensitivities (e.g. not the CMC velocity's for the loads and rates).
    JX_T = np.array(ca.DM(post_fn.sparsity_out(3), 1))[:, nx:] != 0
    needed = tuple(int(r) for r in np.flatnonzero(JX_T.any(axis=0)))
    return pre_fn, post_fn, needed, _state_rows(st, needed)


@functools.lru_cache(maxsize=32)
def _variational_function(
    st: engine.Structure,
    outputs: tuple,
    nz: int,
    active: tuple[int, ...],
    cols: tuple[int, ...],
    wnz: tuple[int, ...],
    rtol: float,
) -> ca.Function:
    """(p0, D) -> (y, dy/dz) at z = 0 of y = the outputs at p = p0 + D z, by the
    variational equations at the sensitivity tolerance ``rtol`` (MX;
    ``st.samples`` must be 2).  y, and the closed forms' Jacobians after the
    integrator, are evaluated at the nominal state integrated at the
    scenario's tolerance ``st.rtol``, as the engine does; only S = dx/dz
    comes from the run at ``rtol``."""
    n_p, nx, nd = engine.size(st), _state_size(st), len(cols)
    pre_fn, post_fn, _, rows = _closed_forms(st, outputs)
    p0 = ca.MX.sym("p0", n_p)
    D = ca.MX.sym("D", n_p, nz)
    v, Jpre = pre_fn(p0)
    x0, P = v[:nx], v[nx:]
    W = ca.mtimes(Jpre, D)  # d(x0, P)/dz
    Wd = W[:, list(cols)] if nd else ca.MX(nx + P.numel(), 0)
    Wa = Wd[[nx + i for i in active], :] if active else ca.MX(0, nd)
    if nd and rows:
        integ = _variational_integrator(st, active, nd, wnz, rtol, rows)
        S0 = Wd[list(rows), :]
        x0r = x0[list(rows)]
        w = ca.vec(Wa)[list(wnz)] if wnz else ca.MX(0, 1)
        xf = integ(x0=ca.vertcat(x0r, ca.vec(S0)), p=ca.vertcat(P, w))["xf"]
    # the engine's state (S is out of its error control), even at rtol = st.rtol
    xs = _nominal_integrator(st)(x0=x0, p=P)["xf"]
    y, Jp, JP, JX = post_fn(p0, P, xs)
    J = ca.mtimes(Jp, D) + ca.mtimes(JP, W[nx:, :]) + ca.mtimes(JX[:, :nx], W[:nx, :])
    if nd and rows:
        nr = len(rows)
        ST = ca.reshape(xf[nr:, 1], nr, nd)
        E = np.zeros((nd, nz))
        E[np.arange(nd), list(cols)] = 1.0  # the integrator's directions -> columns of D
        JXr = JX[:, [nx + r for r in rows]]
        J = J + ca.mtimes(ca.mtimes(JXr, ST), ca.DM(E))
    return ca.Function(
        "docking_sensitivity_variational",
        [p0, D],
        [ca.densify(y), ca.densify(J)],
        ["p0", "D"],
        ["y", "J"],
    )


# The adjoint on a fixed grid.  Where the outputs read fewer entries of x(T)
# (k: 3 for M's rate, the benchmark's) than there are input directions (18),
# the adjoint is cheaper: L' = -A^T L with L(T) = e_i, one column per entry
# read, and dx_i(T)/dz = L(0)^T S(0) + (int_0^1 B^T L dtau)^T W.  The
# right-hand side's Jacobian [A B] is evaluated on the nominal state at the
# 2K + 1 points tau = j/(2K), from the dense output of the engine's integrator
# (its steps do not depend on the grid), and the linear adjoint equations are
# integrated backward by the classical Runge-Kutta method on the K intervals
# (its middle stages share their point; the Jacobian depends on tau alone).
# Richardson: the same on K/2 and K/4 intervals (every other point, every
# fourth) gives the extrapolations R = (16 G_K - G_K/2)/15 and R' = (16 G_K/2 -
# G_K/4)/15; the result is R, with the error estimate E = |R - R'|/31 (the
# next term of the error, h^5), as an embedded Runge-Kutta pair propagates its
# higher order.  sensitivity() takes it only where E <= rtol |G| column by
# column, else it integrates the forward variational equations under error
# control.  (On the benchmark: 193 evaluations of [A B], against 73 steps of 6
# stages for the forward run, and 3 directions instead of 18.  Integrating the
# state backward with L instead is unstable for a damped, controlled maneuver,
# and CasADi's taped adjoint of erk, a vector-Jacobian product per stage, cost
# as much as the forward run.)

#: Adjoint intervals K at the default sensitivity tolerance (``default_tol`` of
#: :func:`evaluate`); K grows as
#: rtol^(-1/4), the order of the method.
_ADJOINT_INTERVALS = 96


@functools.lru_cache(maxsize=64)
def _needed(st: engine.Structure, outputs: tuple) -> tuple[int, ...]:
    """The entries of x(T) the outputs read (the sparsity of the engine's
    post-integrator graph: no derivative is built)."""
    sp, nx = engine.split(st), _state_size(st)
    xs = sp.post.index_in("xs")
    read = np.zeros(2 * nx, dtype=bool)
    for o in outputs:
        pattern = np.array(ca.DM(sp.post.sparsity_jac(xs, sp.post.index_out(o.engine_name)), 1))
        if o.last_column:
            pattern = pattern[-o.size :]
        read |= pattern.any(axis=0) != 0
    return tuple(int(r) for r in np.flatnonzero(read[nx:]))


def _adjoint_applies(st: engine.Structure, outputs: tuple, nd: int) -> bool:
    """Whether the adjoint is the cheaper: fewer entries of x(T) read than directions."""
    needed = _needed(st, outputs)
    return bool(nd and needed and len(needed) < nd)


def _adjoint_intervals(rtol: float, default_rtol: float) -> int:
    k = math.ceil(_ADJOINT_INTERVALS * (default_rtol / rtol) ** 0.25)
    return k + (-k) % 4


@functools.lru_cache(maxsize=32)
def _coefficients(
    st: engine.Structure, active: tuple[int, ...], rows: tuple[int, ...]
) -> ca.Function:
    """(tau, x_R, P) -> [A B] = d f_R / d(x_R, P_active), the state's entries
    ``rows`` (closed under the right-hand side's dependence): one SX Jacobian."""
    sp = engine.split(st)
    nx, nP = sp.ode.size1_in(1), sp.ode.size1_in(2)
    tau, xr, P = ca.SX.sym("tau"), ca.SX.sym("x", len(rows)), ca.SX.sym("P", nP)
    x = ca.SX.zeros(nx)
    for k, r in enumerate(rows):
        x[r] = xr[k]  # the other entries do not reach these rows' right-hand side
    f = sp.ode(tau, x, P)[list(rows)]
    AB = ca.jacobian(f, ca.vertcat(xr, P[list(active)]))
    return ca.Function(
        "docking_adjoint_coefficients",
        [tau, xr, P],
        [AB],
        ["tau", "x", "P"],
        ["AB"],
        {"cse": True},
    )


def _adjoint_step(sparsity: ca.Sparsity, nr: int, k: int) -> ca.Function:
    """One backward step of length h of the classical Runge-Kutta method for
    dL/ds = A^T L, dQ/ds = B^T L (s = 1 - tau), from [A B] at the start, the
    middle and the end of the step: (L, Q, M0, M1, M2, h) -> (L, Q)."""
    na = sparsity.size2() - nr
    L, Q, h = ca.SX.sym("L", nr, k), ca.SX.sym("Q", na, k), ca.SX.sym("h")
    M = [ca.SX.sym(f"M{j}", sparsity) for j in range(3)]

    def rate(Mj, Lj):
        return ca.mtimes(Mj.T, Lj)  # (A^T L; B^T L)

    k1 = rate(M[0], L)
    k2 = rate(M[1], L + h / 2 * k1[:nr, :])
    k3 = rate(M[1], L + h / 2 * k2[:nr, :])
    k4 = rate(M[2], L + h * k3[:nr, :])
    inc = h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function(
        "adjoint_step", [L, Q, *M, h], [L + inc[:nr, :], Q + inc[nr:, :]], {"cse": True}
    )


@functools.lru_cache(maxsize=32)
def _adjoint_function(
    st: engine.Structure,
    outputs: tuple,
    nz: int,
    active: tuple[int, ...],
    cols: tuple[int, ...],
    K: int,
) -> ca.Function | None:
    """(p0, D) -> (y, dy/dz, G, E) as :func:`_variational_function`, by the
    adjoint on the fixed grid of K intervals (above): G = d x_needed(T)/dz
    over the columns ``cols`` (extrapolated) and E its error estimate, both
    k x nd.  None where the forward equations are not dearer (as many
    directions as entries read)."""
    n_p, nx, nd = engine.size(st), _state_size(st), len(cols)
    if not _adjoint_applies(st, outputs, nd):
        return None
    pre_fn, post_fn, _, _ = _closed_forms(st, outputs)
    needed = _needed(st, outputs)
    rows = _state_rows(st, needed)
    k, nr, na = len(needed), len(rows), len(active)
    p0 = ca.MX.sym("p0", n_p)
    D = ca.MX.sym("D", n_p, nz)
    v, Jpre = pre_fn(p0)
    x0, P = v[:nx], v[nx:]
    W = ca.mtimes(Jpre, D)  # d(x0, P)/dz
    Wd = W[:, list(cols)]
    S0, Wa = Wd[list(rows), :], Wd[[nx + i for i in active], :]
    xg = _nominal_integrator(st, 2 * K)(x0=x0, p=P)["xf"]  # the engine's state at j/(2K)
    y, Jp, JP, JX = post_fn(p0, P, ca.horzcat(xg[:, 0], xg[:, 2 * K]))
    J = ca.mtimes(Jp, D) + ca.mtimes(JP, W[nx:, :]) + ca.mtimes(JX[:, :nx], W[:nx, :])
    coef = _coefficients(st, active, rows)
    sp_ab = coef.sparsity_out(0)
    # [A B] at tau = 1 - j/(2K), j = 0..2K (backward in time, so that the
    # points of the steps are regular slices and the C code stays small)
    back = list(range(2 * K, -1, -1))
    taus = ca.DM(np.linspace(1.0, 0.0, 2 * K + 1)).T
    AB = coef.map(2 * K + 1)(taus, xg[list(rows), back], ca.repmat(P, 1, 2 * K + 1))
    w = sp_ab.size2()
    ABv = ca.reshape(AB, nr * w, 2 * K + 1)  # one column per point

    def blocks(start, step, n):  # [A B] at the points start + step m, m < n, side by side
        return ca.reshape(ABv[:, ca.Slice(start, start + step * (n - 1) + 1, step)], nr, w * n)

    L0 = np.zeros((nr, k))
    L0[[rows.index(r) for r in needed], np.arange(k)] = 1.0
    G = []
    for step in (1, 2, 4):  # K intervals, K/2 (every other point), K/4
        n = K // step
        Ls, Qs = _adjoint_step(sp_ab, nr, k).mapaccum("adjoint_steps", n, 2)(
            ca.DM(L0),
            ca.DM.zeros(na, k),
            blocks(0, 2 * step, n),
            blocks(step, 2 * step, n),
            blocks(2 * step, 2 * step, n),
            ca.DM.ones(1, n) * (step / K),
        )
        L, Q = Ls[:, (n - 1) * k :], Qs[:, (n - 1) * k :]
        G.append(ca.mtimes(L.T, S0) + ca.mtimes(Q.T, Wa))  # d x_needed(T)/dz, k x nd
    R = [G[j] + (G[j] - G[j + 1]) / 15 for j in range(2)]
    Gx, E = R[0], ca.fabs(R[0] - R[1]) / 31
    cols_to_z = np.zeros((nd, nz))
    cols_to_z[np.arange(nd), list(cols)] = 1.0
    J = J + ca.mtimes(ca.mtimes(JX[:, [nx + r for r in needed]], Gx), ca.DM(cols_to_z))
    return ca.Function(
        "docking_sensitivity_adjoint",
        [p0, D],
        [ca.densify(y), ca.densify(J), ca.densify(Gx), ca.densify(E)],
        ["p0", "D"],
        ["y", "J", "G", "E"],
    )


def _adjoint_accurate(G: np.ndarray, E: np.ndarray, rtol: float) -> bool:
    """Whether the adjoint's error estimate is within ``rtol`` of every column."""
    return bool(np.all(E.max(axis=0) <= rtol * np.abs(G).max(axis=0)))


@functools.lru_cache(maxsize=32)
def _compiled_adjoint(
    st: engine.Structure,
    outputs: tuple,
    nz: int,
    active: tuple[int, ...],
    cols: tuple[int, ...],
    K: int,
    build: bool,
):
    if st.method == "cvodes" or not _adjoint_applies(st, outputs, len(cols)):
        return None
    fn, ok = cc.compile_keyed(
        "docking_sensitivity_adjoint",
        [
            repr(st),
            repr(outputs),
            str(nz),
            repr(active),
            repr(cols),
            str(K),
            engine.sources_digest((__name__,)),
        ],
        lambda: _adjoint_function(st, outputs, nz, active, cols, K),
        flags=engine.FLAGS,
        build=build,
    )
    return fn if ok else None


def _call(fn: ca.Function, p0: np.ndarray, D: np.ndarray) -> list[np.ndarray]:
    """The outputs (y, J, ...) of a sensitivity function, as 2-D arrays,
    through a zero-copy buffer (column-major: each comes back transposed in
    row-major memory)."""
    p0 = np.ascontiguousarray(p0, dtype=float)
    Dt = np.ascontiguousarray(np.asarray(D, dtype=float).T)
    res = [np.empty((fn.size2_out(j), fn.size1_out(j))) for j in range(fn.n_out())]
    buf, trigger = fn.buffer()
    buf.set_arg(0, memoryview(p0))
    buf.set_arg(1, memoryview(Dt.reshape(-1)))
    for j, r in enumerate(res):
        buf.set_res(j, memoryview(r.reshape(-1)))
    trigger()
    if buf.ret() != 0:
        raise RuntimeError("sensitivity: the integrator failed (step limit or step size underflow)")
    return [r.T for r in res]


@functools.lru_cache(maxsize=32)
def _compiled_variational(
    st: engine.Structure,
    outputs: tuple,
    nz: int,
    active: tuple[int, ...],
    cols: tuple[int, ...],
    wnz: tuple[int, ...],
    rtol: float,
    build: bool,
):
    if st.method == "cvodes":
        return None
    fn, ok = cc.compile_keyed(
        "docking_sensitivity_variational",
        [
            repr(st),
            repr(outputs),
            str(nz),
            repr(active),
            repr(cols),
            repr(wnz),
            repr(rtol),
            engine.sources_digest((__name__,)),
        ],
        lambda: _variational_function(st, outputs, nz, active, cols, wnz, rtol),
        flags=engine.FLAGS,
        build=build,
    )
    return fn if ok else None


def evaluate(st: engine.Structure, outs: tuple, p0, D, tol: float, compiled, default_tol: float):
    """(y, dy/dz) of the outputs ``outs`` (:class:`docking.studies.sensitivities.Output`
    records) at p = p0 + D z, z = 0: the variational or adjoint equations of
    the maneuver at ``tol`` (the engine's Jacobian without a maneuver, or with
    CVODES); the adjoint grid has :data:`_ADJOINT_INTERVALS` intervals at
    ``default_tol``, more at a tighter ``tol``.  ``compiled``: ``"cached"`` uses a
    compiled function if it is on disk, True compiles it once (C compiler;
    falls back to the VM), False runs the CasADi VM."""
    nz = D.shape[1]
    if st.maneuver and st.method != "cvodes":
        # (CVODES has its own staggered sensitivities, with Newton iterations on
        # the state's Jacobian alone: its generic derivative is used as it stands.)
        active, cols, wnz = _directions(st, D)
        y = J = fn = None
        K = _adjoint_intervals(tol, default_tol)
        if compiled:
            fn = _compiled_adjoint(st, outs, nz, active, cols, K, compiled is True)
        if fn is None:
            fn = _adjoint_function(st, outs, nz, active, cols, K)
        if fn is not None:
            y, J, G, E = _call(fn, p0, D)
            if not _adjoint_accurate(G, E, tol):
                y = J = None  # the grid is too coarse for this maneuver: error control
        if J is None:
            fn = None
            if compiled:
                fn = _compiled_variational(st, outs, nz, active, cols, wnz, tol, compiled is True)
            if fn is None:
                fn = _variational_function(st, outs, nz, active, cols, wnz, tol)
            y, J = _call(fn, p0, D)
    else:
        fn = None
        if compiled:
            fn = _compiled_jacobian(st, outs, nz, compiled is True)
        if fn is None:
            fn = _jacobian_function(st, outs, nz)
        y, J = fn(np.zeros(nz), p0, D)
    return y, J


__all__ = ["evaluate"]
