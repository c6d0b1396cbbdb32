"""The compliant contact's integration: DOP853 steps with the mode held, events
located inside the steps (see :mod:`docking.phases.compliant_equations` for the
state, the mode and the event functions).

Each step is a Dormand-Prince 8(5,3) step (DOP853's tableau and error
estimate) of the compiled step function, which also says which mode-changing
event functions changed sign over it and which force maxima lie in it.  Such
a root is located on the step's dense output (its 7th-order interpolant) by
Illinois steps to EVENT_TOL s (PEAK_TOL for a maximum, where the force is
flat), compiled; a step changing the mode is then re-taken exactly to the
bracket's far end, where the function has its new sign (if the exact step
shows no change there, the root is located again by exact DOP853 trials of
the step length, seeded at the interpolant's root: secant steps, then one
trial each side of the estimate), and the mode re-evaluated there.  Maxima
are recorded without cutting the step.  After an onset the step starts from
a fifth of the contact's time scale sqrt(m_r/k) rather than the flight's.
The time histories come from the same dense output of each accepted step.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from docking.model.validate import InputError
from docking.phases.compliant_dense import mapped
from docking.phases.compliant_equations import (
    EVENT_TOL,
    MAX_STEPS,
    N_BODY,
    PAIR_EVENTS,
    PEAK_TOL,
    Structure,
    functions,
)


def _flat(x) -> np.ndarray:
    return np.asarray(x, dtype=float).ravel()


class EventIndex:
    """Index helpers over the event vector of a structure."""

    def __init__(self, st: Structure):
        self.st = st
        n = len(PAIR_EVENTS) * st.pairs
        self.capture = slice(n, n + st.probes)
        self.rate = slice(n + st.probes, n + st.probes + st.pairs)
        self.total_rate = n + st.probes + st.pairs

    def bits(self, ev: np.ndarray, mu: float) -> tuple[np.ndarray, np.ndarray]:
        """(contact, mode) from the event functions: mode = (push, slip) per pair."""
        P = self.st.pairs
        e = ev[: len(PAIR_EVENTS) * P].reshape(P, len(PAIR_EVENTS))
        contact = (e[:, 0] < 0) & (e[:, 1] >= 0) & (e[:, 2] >= 0)
        push = contact & (e[:, 3] > 0)
        slip = push & (mu > 0) & (e[:, 4] > 0)
        return contact, np.column_stack([push, slip]).astype(float).ravel()


def _illinois(
    value, f0: float, f1: float, h: float, pred, tol: float = EVENT_TOL
) -> tuple[float, float]:
    """Bracket [a, b] (b - a <= tol) of the first change of ``pred(value(x))``
    on (0, h], given the values at 0 and h; ``pred(f1) != pred(f0)``.

    Illinois steps (regula falsi, the retained end's value halved); once an
    estimate moves less than tol, the next trial is tol/2 inside the end that
    moved, which closes the bracket when the root lies between."""
    a, fa, b, fb = 0.0, f0, h, f1
    side = 0
    p0 = pred(f0)
    last = None
    for _ in range(200):
        if b - a <= tol:
            break
        x = (a * fb - b * fa) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not a < x < b:
            x = 0.5 * (a + b)
        if last is not None and abs(x - last) < tol:
            x = b - 0.5 * tol if side == -1 else a + 0.5 * tol
        last = x
        fx = value(x)
        if pred(fx) == p0:
            a, fa = x, fx
            if side == 1:
                fb *= 0.5
            side = 1
        else:
            b, fb = x, fx
            if side == -1:
                fa *= 0.5
            side = -1
    return a, b


def _seeded(
    value, f0: float, f1: float, h: float, x0: float, pred, f_x0=None, tol: float = EVENT_TOL
) -> tuple[float, float]:
    """Bracket [a, b] (b - a <= tol) of a change of ``pred(value(x))`` on (0, h]
    (values f0, f1 at 0 and h, ``pred(f1) != pred(f0)``), starting at the
    estimate x0 (``f_x0``: the value there, if known).

    Secant steps through the last two trials (regula falsi on the bracket when
    the secant leaves it); once the estimate r is within tol/2 of an end of
    the bracket, the next trial is tol/4 on the other side of r, which closes
    the bracket when the estimate is good.  From a seed within ~1e-9 s of the
    root (the interpolant's), three or four trials, where bracketing from
    (0, h] takes eight or nine."""
    a, fa, b, fb = 0.0, f0, h, f1
    p0 = pred(f0)
    x, fx = x0, f_x0
    prev = None
    for _ in range(200):
        if fx is None:
            if not a < x < b:
                x = 0.5 * (a + b)
            fx = value(x)
        if pred(fx) == p0:
            a, fa = x, fx
        else:
            b, fb = x, fx
        if b - a <= tol:
            break
        r = None
        if prev is not None and prev[1] != fx:
            r = x - fx * (x - prev[0]) / (fx - prev[1])
        if r is None or not a < r < b:
            r = (a * fb - b * fa) / (fb - fa) if fb != fa else 0.5 * (a + b)
            if not a < r < b:
                r = 0.5 * (a + b)
        prev = (x, fx)
        x = r - 0.25 * tol if b - r <= 0.5 * tol else r + 0.25 * tol
        fx = None
    return a, b


class Fast:
    """A CasADi function called through its buffer: preallocated numpy inputs
    and outputs, so that a call costs the evaluation and a few copies, not the
    conversion of every argument (the integration makes hundreds of calls)."""

    def __init__(self, fn, *fixed: tuple[int, np.ndarray]):
        self.fn = fn
        self.ins = [np.zeros(fn.sparsity_in(i).numel()) for i in range(fn.n_in())]
        self.outs = [np.zeros(fn.sparsity_out(i).numel()) for i in range(fn.n_out())]
        for i, arr in fixed:  # arrays the caller keeps and changes in place
            self.ins[i] = arr
        self.scalar = [a.size == 1 for a in self.ins]
        self.buf, self.run = fn.buffer()
        for i, a in enumerate(self.ins):
            self.buf.set_arg(i, memoryview(a))
        for i, a in enumerate(self.outs):
            self.buf.set_res(i, memoryview(a))

    def __call__(self, *args) -> list[np.ndarray]:
        """The outputs (views, overwritten by the next call), for ``args`` in
        port order (None: keep the array given at construction)."""
        ins, scalar = self.ins, self.scalar
        if len(args) != len(ins):
            raise TypeError(f"{self.fn.name()}: {len(ins)} inputs, got {len(args)}")
        for i, a in enumerate(args):
            if a is None:
                continue
            if scalar[i] and isinstance(a, float):  # an element write: a tenth of a slice's
                ins[i][0] = a
            else:
                ins[i][...] = a  # as many entries (mapped: C-ordered, raveled)
        self.run()
        return self.outs


def _trial(step, t, y, mode, ev, out: int, j: int, last: list | None = None):
    """x -> entry j of output ``out`` of the step of length x from (t, y)
    (``last[0]``: the last x tried, if given)."""

    def value(x: float) -> float:
        if last is not None:
            last[0] = x
        return float(step(t, y, x, None, mode, ev)[out][j])

    return value


def _on_dense(interp, F, y0, h, mode, out: int, j: int):
    """x -> entry j of output ``out`` of the outputs at the interpolant at t0 + x."""

    def value(x: float) -> float:
        return float(interp(F, y0, x / h, None, mode)[out][j])

    return value


def _rising_down(v: float) -> bool:
    """The predicate of a rate's maximum: still rising."""
    return v > 0


@functools.lru_cache(maxsize=32)
def _callers(st: Structure, compiled: bool):
    """The parameter array and the buffered step, outputs, interpolant
    and locate functions (of a force rate; of the other event functions) of a
    structure, made once (every buffer reads the one parameter array, which
    :func:`integrate` fills: runs of one process are sequential)."""
    step_fn, outputs_fn = functions(st, compiled)
    p = np.zeros(st.n_param)
    return (
        p,
        Fast(step_fn, (3, p)),
        Fast(outputs_fn, (1, p)),
        Fast(mapped("interpolant", st, 1, compiled), (3, p)),
        Fast(mapped("locate", st, 1, compiled), (10, p)),
        Fast(mapped("locate_events", st, 1, compiled), (10, p)),
    )


def events_at(
    st: Structure, y: np.ndarray, params: np.ndarray, compiled: bool = True
) -> np.ndarray:
    """The event functions at ``y`` with no force acting (a copy)."""
    p, _, outputs, *_ = _callers(st, compiled)
    p[:] = params
    return outputs(y, None, np.zeros(2 * st.pairs))[0].copy()


def geometry_at(
    st: Structure, y: np.ndarray, params: np.ndarray, compiled: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per pair the unit normal and the contact point (main axes; (pairs, 3)),
    and the DCMs of M and m at ``y`` (:func:`docking.phases.compliant_equations.geometry_function`,
    compiled, through its buffers)."""
    res = _fast("geometry", st, 1, compiled)(y, params)
    return (
        res[0].reshape(-1, 3).copy(),  # (3, pairs) column-major: pair k's 3 entries
        res[1].reshape(-1, 3).copy(),
        res[2].reshape(3, 3).T.copy(),
        res[3].reshape(3, 3).T.copy(),
    )


@dataclass
class Run:
    """The raw record of :func:`integrate` (all times in s)."""

    structure: Structure
    times: np.ndarray  #: accepted points (n,)
    states: np.ndarray  #: (n, n_state)
    modes: np.ndarray  #: mode held over the step from each point (n, 2 * pairs)
    captured: bool
    capture_probe: int
    t_end: float
    episodes: list[dict]
    peak_contact_force: float
    params: np.ndarray
    steps: int
    rejected: int
    #: the parameters each step from each point ran with (n, size): an onset
    #: with ``restitution = e`` sets its pair's damping from there on
    step_params: np.ndarray | None = None
    #: the dense output of each accepted step (n - 1, 7 n_state; the step
    #: function's F); None: :func:`sample` evaluates it again
    dense: np.ndarray | None = None


def integrate(
    st: Structure,
    y0: np.ndarray,
    params: np.ndarray,
    duration: float,
    mu: float,
    damping_at_onset=None,
    compiled: bool = True,
) -> Run:
    """Integrate from ``y0`` until capture or ``duration`` (see the module docstring).

    ``damping_at_onset(pair, y)``, when given, returns the damping c of a pair
    at the onset of each of its episodes (``restitution = e``); ``params``
    then carries it in place.
    """
    E = EventIndex(st)
    p, step, outputs, interp, locate_rates, locate_events = _callers(st, compiled)
    p[:] = params
    first_rate = EventIndex(st).rate.start
    sel = np.zeros(st.n_events)

    def root(F, y_start, h, hi, j, f0, f1, kind, tol):
        """The bracket's far end of the event function j's first root on the
        interpolant (compiled Illinois, resumed from its bracket if not closed)."""
        sel[:] = 0.0
        sel[j] = 1.0
        a, b, fa, fb = 0.0, hi, f0, f1
        locate = locate_events if j < first_rate else locate_rates
        for _ in range(8):
            r = locate(F, y_start, h, a, b, sel, fa, fb, _ZERO_SIDE[kind], tol, None, mode)
            a, b, fa, fb = r[0][0], r[1][0], r[2][0], r[3][0]
            if b - a <= tol:
                return b
        value = _on_dense(interp, F, y_start, h, mode, 0, j)
        return _illinois(value, f0, f1, hi, _PREDICATES.get(kind, _rising_down), tol)[1]

    P = st.pairs
    ne = len(PAIR_EVENTS)
    c_slot = 20 + 4 * st.probes + 8 * len(st.shapes) + 1  # p index of c[0]
    kind_of = [i % ne if i < ne * P else -1 for i in range(ne * P + st.probes)]
    index_of = [*range(ne * P), *range(E.capture.start, E.capture.stop)]

    def at(y, mode):
        """(events, normal forces, |F|, contact, mode) at a state under ``mode``."""
        r = outputs(y, None, mode)
        f = r[2]
        return r[0].copy(), r[1].copy(), math.hypot(f[0], f[1], f[2]), r[6] > 0.5, r[7].copy()

    y = np.array(y0, dtype=float)
    t = 0.0
    zero = np.zeros(2 * P)
    ev, _, _, contact, mode = at(y, zero)
    episodes: list[dict] = []
    open_ep: dict[int, dict] = {}
    peak_pair = np.zeros(P)  # the open episodes' peak normal forces

    def onset(k: int, y: np.ndarray) -> None:
        if damping_at_onset is not None:
            p[c_slot + k] = damping_at_onset(k, y)
        peak_pair[k] = 0.0
        open_ep[k] = {
            "probe": k // len(st.shapes),
            "guide": k % len(st.shapes),
            "start": t,
            "end": float("nan"),
            "_impulse0": y[N_BODY + 3 * k : N_BODY + 3 * k + 3].copy(),
        }
        episodes.append(open_ep[k])

    def close(k: int, y: np.ndarray, end: float) -> None:
        ep = open_ep.pop(k)
        ep["end"] = end
        ep["peak_normal_force"] = float(peak_pair[k])
        ep["impulse_on_main"] = y[N_BODY + 3 * k : N_BODY + 3 * k + 3] - ep.pop("_impulse0")

    for k in np.flatnonzero(contact):
        onset(int(k), y)
    ev, fn, Fn, contact, mode = at(y, zero)  # (the onsets may have set c)
    ev, fn, Fn, _, _ = at(y, mode)

    def track(fn, mode) -> None:
        for k in range(P):  # (a loop: P is small, and numpy's calls cost more)
            if mode[2 * k] > 0.5 and fn[k] > peak_pair[k]:
                peak_pair[k] = fn[k]

    track(fn, mode)
    peak = Fn
    pushing = bool(mode[0::2].any())
    times, states, modes, pars, dense_out = [t], [y.copy()], [], [], []
    captured = bool((ev[E.capture] >= 0).any())
    cap_probe = int(np.argmax(ev[E.capture] >= 0)) if captured else -1
    h = min(1e-2, duration)
    # a fifth of the contact's time scale sqrt(m_r / k) (m_r the reduced mass, an
    # upper bound of the effective mass at any point): the step from an onset
    h_contact = 0.2 * math.sqrt(p[0] * p[10] / (p[0] + p[10]) / p[c_slot - 1])
    steps = rejected = 0
    while not captured and t < duration:
        if steps + rejected > MAX_STEPS:
            raise InputError(  # valid input the method cannot resolve: the scenario's
                "contact.stiffness",
                f"the compliant contact needs more than {MAX_STEPS:,} integrator steps before "
                "capture or contact.duration (its contact frequency is far too high for the "
                "horizon): lower contact.stiffness or shorten contact.duration",
            )
        h = min(h, duration - t)
        res = step(t, y, h, None, mode, ev)
        err = float(res[1][0])
        if not err <= 1.0:  # NaN too
            rejected += 1
            h *= 0.2 if not np.isfinite(err) else max(0.2, 0.9 * err ** (-1 / 8))
            continue
        steps += 1
        h_used = h
        cut = res[8][0] > 0
        if cut or (pushing and res[10][0] > 0):
            # the step's dense output (the step function's): trials on its
            # interpolant cost an evaluation of the event functions, not a step
            F = res[11].copy()
            y_start = y
        if cut:
            changed = np.nonzero(res[7] > 0.5)[0].tolist()
            ev_end = res[2].copy()  # (the step's outputs are overwritten by the trials)
            seeds_of = []
            for c in changed:
                j, kind = index_of[c], kind_of[c]
                seeds_of.append(root(F, y_start, h, h, j, ev[j], float(ev_end[j]), kind, EVENT_TOL))
            best = seeds_min = min([h, *seeds_of])
            trial = step(t, y, best, None, mode, ev)
            if trial[8][0] == 0:
                # the interpolant's root is not the step's (its error, O(h^8), can
                # exceed EVENT_TOL): exact trials, seeded at the interpolant's root
                at_best, best, last = trial[2].copy(), h, [None]
                for b0, c in sorted(zip(seeds_of, changed, strict=True)):
                    if b0 > best + 1e-3 * h:
                        # far beyond the root found (the interpolant's error is
                        # ~1e-9 of the step): this function changes later
                        continue
                    j, kind = index_of[c], kind_of[c]
                    value = _trial(step, t, y, mode, ev, 2, j, last)
                    known = float(at_best[j]) if b0 == seeds_min else None
                    _, b = _seeded(value, ev[j], float(ev_end[j]), h, b0, _PREDICATES[kind], known)
                    best = min(best, b)
                # the search's last trial, if it was the step to best (its outputs are current)
                trial = step.outs if last[0] == best else step(t, y, best, None, mode, ev)
            h_used = best
            res = trial
        y1, ev1 = res[0].copy(), res[2].copy()
        dense_out.append(res[11].copy())  # the accepted step's, for the histories
        if pushing:
            track(res[3], mode)
            peak = max(peak, float(res[4][0]))
            if res[10][0] > 0:  # maxima of the forces inside the step (not cut there)
                for k in np.nonzero(res[9] > 0.5)[0].tolist():
                    j = E.rate.start + k if k < P else E.total_rate
                    x = root(F, y_start, h, h_used, j, ev[j], ev1[j], "rate", PEAK_TOL)
                    r = interp(F, y_start, x / h, None, mode)
                    track(r[1], mode)
                    f = r[2]
                    peak = max(peak, math.hypot(f[0], f[1], f[2]))
        modes.append(mode)
        pars.append(p.copy())
        t += h_used
        y = y1
        times.append(t)
        states.append(y)
        ev = ev1
        if cut:
            # the contact and the mode at the step's end, as the step found them
            # (neither depends on the mode held: gaps, extents, k delta + c delta_dot, |u_t|)
            contact1, mode1 = res[5] > 0.5, res[6].copy()
            was, now = contact.tolist(), contact1.tolist()
            for k in range(P):
                if was[k] and not now[k]:
                    close(k, y, t)
            for k in range(P):
                if now[k] and not was[k]:
                    onset(k, y)
            # the events under the new mode (their rates depend on it; an onset may set c)
            pushed = mode[0::2]
            ev, fn, Fn, contact, mode = at(y, mode1)
            if mode.tolist() != mode1.tolist():  # (else the same call again)
                ev, fn, Fn, _, _ = at(y, mode)
            pushing = max(mode[0::2].tolist()) > 0.5
            if (mode[0::2] > pushed).any():
                # a force starts: the step that suited the flight before is far too
                # long for the contact (rejections at err ~1e10), so start near its scale
                h = min(h, h_contact)
            track(fn, mode)
            peak = max(peak, Fn)
            cap = ev[E.capture] >= 0
            if cap.any():
                captured = True
                cap_probe = int(np.argmax(cap))
        else:
            h = h * min(10.0, max(0.2, 0.9 * max(err, 1e-30) ** (-1 / 8)))
    modes.append(mode)
    pars.append(p.copy())
    for k in list(open_ep):
        close(k, y, float("nan"))  # still in contact at the end
    return Run(
        st,
        np.array(times),
        np.array(states),
        np.array(modes),
        captured,
        cap_probe,
        t,
        episodes,
        peak,
        p.copy(),
        steps,
        rejected,
        np.array(pars),
        np.array(dense_out).reshape(len(dense_out), 7 * st.n_state),
    )


#: The side an exact zero of each kind of event function counts on (as the
#: predicates below; "rate": a force's rate at a maximum).
_ZERO_SIDE = {0: 1.0, 1: 1.0, 2: 1.0, 3: -1.0, 4: -1.0, -1: 1.0, "rate": -1.0}

#: The sign predicate of each kind of mode-changing event function (by its
#: index in PAIR_EVENTS; -1 the capture), as the step function computes them.
_PREDICATES = {
    0: lambda v: v < 0,
    1: lambda v: v >= 0,
    2: lambda v: v >= 0,
    3: lambda v: v > 0,
    4: lambda v: v > 0,
    -1: lambda v: v >= 0,
}


@functools.lru_cache(maxsize=128)
def _fast(kind: str, st: Structure, n: int, compiled: bool) -> Fast:
    """A mapped function through its buffers: column j of a port is row j of a
    C-ordered (n, size) array (CasADi's column-major (size, n))."""
    return Fast(mapped(kind, st, n, compiled))


def sample(run: Run, n: int, compiled: bool = True) -> dict[str, np.ndarray]:
    """The run at ``n`` equally spaced times on [0, t_end]: the DOP853 dense
    output of each accepted step (its 7th-order interpolant, under the step's
    mode), then the loads there."""
    st = run.structure
    T, Y, Mo = run.times, run.states, run.modes
    ts = np.linspace(0.0, run.t_end, n)
    ts[-1] = run.t_end
    # each sample under the parameters of its own step (the damping of its episode)
    Pa = run.step_params if run.step_params is not None else np.repeat(run.params[None], len(T), 0)
    loads = _fast("loads", st, n, compiled)
    # the inputs are gathered straight into the functions' buffers (each a
    # C-ordered (count, size) block; mode="clip" gathers without a temporary)
    ys = loads.ins[0].reshape(n, st.n_state)
    if len(T) == 1:
        ys[...] = Y[:1]
        seg = np.zeros(n, dtype=int)
    else:
        seg = np.clip(np.searchsorted(T, ts, side="right") - 1, 0, len(T) - 2)
        used = np.unique(seg)
        m = len(used)
        hs = T[used + 1] - T[used]
        if run.dense is not None and len(run.dense) == len(T) - 1:
            F = run.dense[used].reshape(m, 7, st.n_state)  # the steps' own
        else:
            dense = _fast("dense", st, m, compiled)
            for port, src in ((0, Y), (2, Pa), (3, Mo)):
                np.take(src, used, axis=0, out=dense.ins[port].reshape(m, -1), mode="clip")
            dense.ins[1][...] = hs
            dense.run()
            F = dense.outs[0].reshape(m, 7, st.n_state)
        where = np.searchsorted(used, seg)
        x = ((ts - T[seg]) / hs[where])[:, None]
        ys[...] = 0.0
        for i in range(6, -1, -1):  # Hairer's nested form (scipy's Dop853DenseOutput)
            ys += F[where, i]
            ys *= x if (6 - i) % 2 == 0 else 1 - x
        ys += Y[seg]
    for port, src in ((1, Pa), (2, Mo)):
        np.take(src, seg, axis=0, out=loads.ins[port].reshape(n, -1), mode="clip")
    loads.run()
    res = loads.outs
    ys = ys.copy()  # (the buffer is the next call's)
    return {
        "time": ts,
        "states": ys,
        "centers": res[0].reshape(n, st.probes, 3).copy(),
        "force": res[1].reshape(n, 3).copy(),
        "moment": res[2].reshape(n, 3).copy(),
    }
