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
the step length), and the mode re-evaluated there.  Maxima are recorded
without cutting the step.  The time histories come from the same dense
output of each accepted step.
"""

from __future__ import annotations

import functools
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
        self.buf, self.run = fn.buffer()
        for i, a in enumerate(self.ins):
            self.buf.set_arg(i, memoryview(a))
        for i, a in enumerate(self.outs):
            self.buf.set_res(i, memoryview(a))

    def __call__(self, *args) -> list[np.ndarray]:
        """The outputs (views, overwritten by the next call), for ``args`` in
        port order (None: keep the array given at construction)."""
        for dst, a in zip(self.ins, args, strict=True):
            if a is not None:
                dst[:] = a  # a scalar, or as many entries (mapped: C-ordered, raveled)
        self.run()
        return self.outs


def _trial(step, t, y, mode, ev, out: int, j: int):
    """x -> entry j of output ``out`` of the step of length x from (t, y)."""

    def value(x: float) -> float:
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
    """The parameter array and the buffered step, outputs, dense, interpolant
    and locate functions of a structure, made once (every buffer reads the
    one parameter array, which :func:`integrate` fills: runs of one process
    are sequential)."""
    step_fn, outputs_fn = functions(st, compiled)
    p = np.zeros(st.n_param)
    return (
        p,
        Fast(step_fn, (3, p)),
        Fast(outputs_fn, (1, p)),
        Fast(mapped("dense", st, 1, compiled), (2, p)),
        Fast(mapped("interpolant", st, 1, compiled), (3, p)),
        Fast(mapped("locate", st, 1, compiled), (10, p)),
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
    p, step, outputs, dense, interp, locate = _callers(st, compiled)
    p[:] = params
    sel = np.zeros(st.n_events)

    def root(F, y_start, h, hi, j, f0, f1, kind, tol):
        """The bracket's far end of the event function j's first root on the
        interpolant (compiled Illinois, resumed from its bracket if not closed)."""
        sel[:] = 0.0
        sel[j] = 1.0
        a, b, fa, fb = 0.0, hi, f0, f1
        for _ in range(8):
            r = locate(F, y_start, h, a, b, sel, fa, fb, _ZERO_SIDE[kind], tol, None, mode)
            a, b, fa, fb = (float(v[0]) for v in r)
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
        return r[0].copy(), r[1].copy(), float(np.linalg.norm(r[2])), r[6] > 0.5, r[7].copy()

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
        np.maximum(peak_pair, np.where(mode[0::2] > 0.5, fn, 0.0), out=peak_pair)

    track(fn, mode)
    peak = Fn
    times, states, modes, pars = [t], [y.copy()], [], []
    captured = bool((ev[E.capture] >= 0).any())
    cap_probe = int(np.argmax(ev[E.capture] >= 0)) if captured else -1
    h = min(1e-2, duration)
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
        if cut or (res[10][0] > 0 and mode[0::2].any()):
            # the step's dense output: trials on its interpolant cost an
            # evaluation of the event functions, not a step
            F = dense(y, h, None, mode)[0].copy()
            y_start = y
        if cut:
            changed = np.flatnonzero(res[7] > 0.5)
            ev_end = res[2].copy()  # (the step's outputs are overwritten by the trials)
            best = h
            for c in changed:
                j, kind = index_of[c], kind_of[c]
                b = root(F, y_start, h, h, j, ev[j], float(ev_end[j]), kind, EVENT_TOL)
                best = min(best, b)
            trial = step(t, y, best, None, mode, ev)
            if trial[8][0] == 0:  # the interpolant's root is not the step's: exact trials
                best = h
                for c in changed:
                    j, kind = index_of[c], kind_of[c]
                    value = _trial(step, t, y, mode, ev, 2, j)
                    _, b = _illinois(value, ev[j], float(ev_end[j]), h, _PREDICATES[kind])
                    best = min(best, b)
                trial = step(t, y, best, None, mode, ev)
            h_used = best
            res = trial
        y1, ev1 = res[0].copy(), res[2].copy()
        if mode[0::2].any():
            track(res[3], mode)
            peak = max(peak, float(res[4][0]))
            if res[10][0] > 0:  # maxima of the forces inside the step (not cut there)
                for k in np.flatnonzero(res[9] > 0.5):
                    j = E.rate.start + k if k < P else E.total_rate
                    x = root(F, y_start, h, h_used, j, ev[j], ev1[j], "rate", PEAK_TOL)
                    r = interp(F, y_start, x / h, None, mode)
                    track(r[1], mode)
                    peak = max(peak, float(np.linalg.norm(r[2])))
        modes.append(mode)
        pars.append(p.copy())
        t += h_used
        y = y1
        times.append(t)
        states.append(y)
        ev = ev1
        if cut:
            _, _, _, contact1, mode1 = at(y, mode)
            for k in np.flatnonzero(contact & ~contact1):
                close(int(k), y, t)
            for k in np.flatnonzero(~contact & contact1):
                onset(int(k), y)
            # the events under the new mode (their rates depend on it; an onset may set c)
            ev, fn, Fn, contact, mode = at(y, mode1)
            ev, fn, Fn, _, _ = at(y, mode)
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
    if len(T) == 1:
        ys = np.repeat(Y[:1], n, axis=0)
        seg = np.zeros(n, dtype=int)
    else:
        seg = np.clip(np.searchsorted(T, ts, side="right") - 1, 0, len(T) - 2)
        used = np.unique(seg)
        m = len(used)
        hs = T[used + 1] - T[used]
        dense = _fast("dense", st, m, compiled)
        args = (Y[used], hs, Pa[used], Mo[used])
        F = dense(*(x.ravel() for x in args))[0].reshape(m, 7, st.n_state)
        where = np.searchsorted(used, seg)
        x = ((ts - T[seg]) / hs[where])[:, None]
        Fs = F[where]
        ys = np.zeros((n, st.n_state))
        for i in range(6, -1, -1):  # Hairer's nested form (scipy's Dop853DenseOutput)
            ys += Fs[:, i]
            ys *= x if (6 - i) % 2 == 0 else 1 - x
        ys += Y[seg]
    args = (ys, Pa[seg], Mo[seg])
    res = _fast("loads", st, n, compiled)(*(x.ravel() for x in args))
    return {
        "time": ts,
        "states": ys,
        "centers": res[0].reshape(n, st.probes, 3).copy(),
        "force": res[1].reshape(n, 3).copy(),
        "moment": res[2].reshape(n, 3).copy(),
    }
