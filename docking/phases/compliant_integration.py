"""The compliant contact's integration: DOP853 steps with the mode held, events
located inside the steps (see :mod:`docking.phases.compliant_equations` for the
state, the mode and the event functions).

Each step is a Dormand-Prince 8(5,3) step (DOP853's tableau and error
estimate) of the compiled step function.  When an event function that can
change the mode changes sign in a step, its first root is located by the
Illinois method on the step length (each trial an exact DOP853 step of that
length from the step's start, so the root is one of the integrated solution,
not of an interpolant) to EVENT_TOL s; the step is cut at the bracket's far
end, where the function has its new sign, and the mode re-evaluated there.
Maxima of the forces (roots of their rates) are located the same way, without
cutting the step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from docking.phases.compliant_equations import (
    EVENT_TOL,
    MAX_STEPS,
    N_BODY,
    PAIR_EVENTS,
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

    def predicates(self, ev: np.ndarray) -> np.ndarray:
        """The sign predicate of each mode-changing event function (as in :meth:`bits`)."""
        P = self.st.pairs
        e = ev[: len(PAIR_EVENTS) * P].reshape(P, len(PAIR_EVENTS))
        pr = np.column_stack([e[:, 0] < 0, e[:, 1] >= 0, e[:, 2] >= 0, e[:, 3] > 0, e[:, 4] > 0])
        return np.concatenate([pr.ravel(), ev[self.capture] >= 0])

    def relevant(self, contact0, contact1, push0, push1, mu) -> np.ndarray:
        P = self.st.pairs
        r = np.zeros((P, len(PAIR_EVENTS)), dtype=bool)
        r[:, 0:3] = True
        r[:, 3] = contact0 | contact1
        r[:, 4] = (push0 | push1) & (mu > 0)
        return np.concatenate([r.ravel(), np.ones(self.st.probes, dtype=bool)])


def _illinois(value, f0: float, f1: float, h: float, pred) -> tuple[float, float]:
    """Bracket [a, b] (b - a <= EVENT_TOL) of the first change of ``pred(value(x))``
    on (0, h], given the values at 0 and h; ``pred(f1) != pred(f0)``."""
    a, fa, b, fb = 0.0, f0, h, f1
    side = 0
    p0 = pred(f0)
    for it in range(200):
        if b - a <= EVENT_TOL:
            break
        if it % 4 == 3 or fb == fa:
            x = 0.5 * (a + b)
        else:
            x = (a * fb - b * fa) / (fb - fa)
            if not a < x < b:
                x = 0.5 * (a + b)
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


def _trial(step, t, y, p, mode, out: int, j: int):
    """x -> entry j of output ``out`` of the step of length x from (t, y)."""

    def value(x: float) -> float:
        return float(_flat(step(t, y, x, p, mode)[out])[j])

    return value


def _rising_down(v: float) -> bool:
    """The predicate of a rate's maximum: still rising."""
    return v > 0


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
    step, outputs = functions(st, compiled)
    E = EventIndex(st)
    p = np.array(params, dtype=float)
    P = st.pairs
    c_at = N_BODY + 0  # impulse quadratures start after the bodies
    c_slot = 20 + 4 * st.probes + 8 * len(st.shapes) + 1  # p index of c[0]

    def at(y, mode):
        res = outputs(y, p, mode)
        return _flat(res[0]), _flat(res[1]), _flat(res[2])

    y = np.array(y0, dtype=float)
    t = 0.0
    ev, _, _ = at(y, np.zeros(2 * P))
    contact, mode = E.bits(ev, mu)
    episodes: list[dict] = []
    open_ep: dict[int, dict] = {}

    def onset(k: int, y: np.ndarray) -> None:
        if damping_at_onset is not None:
            p[c_slot + k] = damping_at_onset(k, y)
        open_ep[k] = {
            "probe": k // len(st.shapes),
            "guide": k % len(st.shapes),
            "start": t,
            "end": float("nan"),
            "peak_normal_force": 0.0,
            "_impulse0": y[c_at + 3 * k : c_at + 3 * k + 3].copy(),
        }
        episodes.append(open_ep[k])

    for k in np.flatnonzero(contact):
        onset(int(k), y)
    if damping_at_onset is not None and contact.any():
        ev, _, _ = at(y, np.zeros(2 * P))
        contact, mode = E.bits(ev, mu)
    ev, fn, F = at(y, mode)
    peak = float(np.linalg.norm(F))

    def track(fn, mode) -> None:
        push = mode[0::2] > 0.5
        for k in np.flatnonzero(push):
            if k in open_ep:
                open_ep[k]["peak_normal_force"] = max(open_ep[k]["peak_normal_force"], fn[k])

    track(fn, mode)
    times, states, modes = [t], [y.copy()], []
    captured = bool((ev[E.capture] >= 0).any())
    cap_probe = int(np.argmax(ev[E.capture] >= 0)) if captured else -1
    h = min(1e-2, duration)
    steps = rejected = 0
    while not captured and t < duration:
        if steps + rejected > MAX_STEPS:
            raise RuntimeError(f"compliant contact: more than {MAX_STEPS} steps")
        h = min(h, duration - t)
        res = step(t, y, h, p, mode)
        err = float(res[1])
        if not np.isfinite(err) or err > 1.0:
            rejected += 1
            h *= 0.2 if not np.isfinite(err) else max(0.2, 0.9 * err ** (-1 / 8))
            continue
        steps += 1
        y1, ev1 = _flat(res[0]), _flat(res[2])
        push0 = mode[0::2] > 0.5
        contact1, mode1 = E.bits(ev1, mu)
        pr0, pr1 = E.predicates(ev), E.predicates(ev1)
        changed = (pr0 != pr1) & E.relevant(contact, contact1, push0, mode1[0::2] > 0.5, mu)
        h_used = h
        cut = False
        if changed.any():
            idx_map = np.concatenate(
                [np.arange(len(PAIR_EVENTS) * P), np.arange(st.probes) + E.capture.start]
            )
            best = None
            for c in np.flatnonzero(changed):
                j = int(idx_map[c])
                kind = c % len(PAIR_EVENTS) if c < len(PAIR_EVENTS) * P else -1

                def pred(v, kind=kind):
                    return v < 0 if kind == 0 else (v > 0 if kind in (3, 4) else v >= 0)

                value = _trial(step, t, y, p, mode, 2, j)
                a, b = _illinois(value, ev[j], ev1[j], h, pred)
                if best is None or b < best:
                    best = b
            h_used = best
            cut = True
            res = step(t, y, h_used, p, mode)
            y1, ev1 = _flat(res[0]), _flat(res[2])
        # maxima of the forces inside the step (not cut there)
        fn1, F1 = _flat(res[3]), _flat(res[4])
        track(fn1, mode)
        peak = max(peak, float(np.linalg.norm(F1)))
        rate0, rate1 = ev[E.rate], ev1[E.rate]
        for k in np.flatnonzero(push0 & (rate0 > 0) & (rate1 <= 0)):
            value = _trial(step, t, y, p, mode, 2, E.rate.start + k)
            x = _illinois(value, rate0[k], rate1[k], h_used, _rising_down)[1]
            track(_flat(step(t, y, x, p, mode)[3]), mode)
        j = E.total_rate
        if push0.any() and ev[j] > 0 and ev1[j] <= 0:
            value = _trial(step, t, y, p, mode, 2, j)
            x = _illinois(value, ev[j], ev1[j], h_used, _rising_down)[1]
            peak = max(peak, float(np.linalg.norm(_flat(step(t, y, x, p, mode)[4]))))
        modes.append(mode.copy())
        t += h_used
        y = y1
        times.append(t)
        states.append(y.copy())
        ev = ev1
        if cut:
            contact1, mode1 = E.bits(ev, mu)
            for k in np.flatnonzero(contact & ~contact1):
                ep = open_ep.pop(int(k))
                ep["end"] = t
                ep["impulse_on_main"] = y[c_at + 3 * k : c_at + 3 * k + 3] - ep.pop("_impulse0")
            for k in np.flatnonzero(~contact & contact1):
                onset(int(k), y)
            contact, mode = contact1, mode1
            if damping_at_onset is not None:
                ev, _, _ = at(y, mode)
                contact, mode = E.bits(ev, mu)
            ev, fn, F = at(y, mode)
            track(fn, mode)
            peak = max(peak, float(np.linalg.norm(F)))
            cap = ev[E.capture] >= 0
            if cap.any():
                captured = True
                cap_probe = int(np.argmax(cap))
        else:
            err = max(err, 1e-30)
            h = h * min(10.0, max(0.2, 0.9 * err ** (-1 / 8)))
    modes.append(mode.copy())
    for k, ep in open_ep.items():
        ep["impulse_on_main"] = y[c_at + 3 * k : c_at + 3 * k + 3] - ep.pop("_impulse0")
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
        p,
        steps,
        rejected,
    )


def sample(run: Run, n: int, compiled: bool = True) -> dict[str, np.ndarray]:
    """The run at ``n`` equally spaced times on [0, t_end]: cubic Hermite
    interpolation of the state between accepted points (the mode of each
    step), then the loads there."""
    st = run.structure
    _, outputs = functions(st, compiled)
    T, Y, Mo = run.times, run.states, run.modes
    ts = np.linspace(0.0, run.t_end, n)
    seg = np.clip(np.searchsorted(T, ts, side="right") - 1, 0, max(len(T) - 2, 0))
    out_y = np.empty((n, st.n_state))
    if len(T) == 1:
        out_y[:] = Y[0]
        seg[:] = 0
    else:
        mp = outputs.map(2 * (len(T) - 1), "serial")
        ya = np.concatenate([Y[:-1], Y[1:]]).T
        ma = np.concatenate([Mo[:-1], Mo[:-1]]).T
        pa = np.repeat(run.params[:, None], ya.shape[1], axis=1)
        yd = np.asarray(mp(ya, pa, ma)[5]).T
        d0, d1 = yd[: len(T) - 1], yd[len(T) - 1 :]
        for i, (tk, s) in enumerate(zip(ts, seg, strict=True)):
            h = T[s + 1] - T[s]
            x = (tk - T[s]) / h if h > 0 else 0.0
            h00, h10 = 2 * x**3 - 3 * x**2 + 1, x**3 - 2 * x**2 + x
            h01, h11 = -2 * x**3 + 3 * x**2, x**3 - x**2
            out_y[i] = h00 * Y[s] + h10 * h * d0[s] + h01 * Y[s + 1] + h11 * h * d1[s]
    for sl in (slice(6, 10), slice(19, 23)):
        out_y[:, sl] /= np.linalg.norm(out_y[:, sl], axis=1, keepdims=True)
    mp = outputs.map(n, "serial")
    ms = Mo[seg].T
    res = mp(out_y.T, np.repeat(run.params[:, None], n, axis=1), ms)
    return {
        "time": ts,
        "states": out_y,
        "centers": np.asarray(res[4]).T.reshape(n, st.probes, 3),
        "force": np.asarray(res[2]).T,
        "moment": np.asarray(res[3]).T,
    }
