"""The compliant contact's equations of motion, per structure (one CasADi graph).

One CasADi graph per structure (the number of probes P and the guides'
shapes), assembled from the generated functions of :mod:`derive.compliant`:

- the state ``y``: R, V, Q, Omega of M and r, v, q, omega of m (26 entries:
  positions and velocities inertial, quaternions own axes -> inertial,
  rates in own axes), then per probe-guide pair the impulse of its contact
  force on M (3, inertial), a quadrature for the episodes' impulses;
- the mode: per pair, whether the Kelvin-Voigt force acts (``push``: the probe
  is in contact, g < 0 within the guide's extent, and k delta + c delta_dot >
  0) and whether it slips (|u_t| > v_s, so the friction is mu F_n u_t/|u_t|
  rather than mu F_n u_t/v_s).  With the mode held, the right-hand side is
  smooth; the mode changes only at events;
- the event functions, each a smooth function of the state: per pair the
  gap g, the cone's axial range (s, L cos(alpha) - s), the unclipped normal
  force and |u_t|^2 - v_s^2; per probe the capture function min(radius -
  |c - point|, max_speed - |w|); and, for the peaks, the rates of each pair's
  normal force and of |F|^2 (F the total force on M), by forward
  differentiation along the right-hand side.

:mod:`docking.phases.compliant_integration` integrates them (DOP853 steps
with the mode held, events located inside the steps); the dense output, the
compiled root search and the histories' loads are in
:mod:`docking.phases.compliant_dense`.

Every function is compiled to C once per machine and structure
(:func:`docking.engine.compiled.compile_keyed`, keyed by :func:`source_key`),
else run by the CasADi virtual machine.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from docking.engine import compiled as _compiled
from docking.engine import loader as _loader
from docking.phases import compliant_tableau as tab

#: Entries of the rigid-body state.
N_BODY = 26
#: Step-size control: relative and absolute tolerance per step (positions in m,
#: velocities in m/s, quaternions, rates in rad/s).
RTOL = 1e-11
ATOL = 1e-12
#: Events are located to this bracket [s].
EVENT_TOL = 1e-10
#: Maxima of the forces are located to this bracket [s]: a force is flat at its
#: maximum, so the error in its value is of order (omega PEAK_TOL)^2.
PEAK_TOL = 1e-7
#: Floor of the cone's radial distance (the normal on the axis) [m].
RHO_FLOOR = 1e-150
#: Steps per run before giving up (a guard; runs take hundreds).
MAX_STEPS = 200_000

#: Event functions per pair, in order.
PAIR_EVENTS = ("gap", "axial_from_apex", "axial_to_mouth", "push", "slip")
#: Options of a function that the step and the root searches call per stage or
#: per trial: kept as a call in the caller's SX graph (never inlined), so that
#: its C is generated once, not once per DOP853 stage or Illinois iteration.
#: Inlined, the step and the searches were 0.3-0.8 MB of C each, most of a
#: structure's one-time gcc -O3 compile (about a minute).
CALLED = {"cse": True, "never_inline": True}


@dataclass(frozen=True)
class Structure:
    """What the graph is built for: probe count and guide shapes."""

    probes: int
    shapes: tuple[str, ...]

    @property
    def pairs(self) -> int:
        return self.probes * len(self.shapes)

    @property
    def tag(self) -> str:
        return f"p{self.probes}_" + "".join("c" if s == "cone" else "p" for s in self.shapes)

    @property
    def n_state(self) -> int:
        return N_BODY + 3 * self.pairs

    @property
    def n_param(self) -> int:
        P, G = self.probes, len(self.shapes)
        return 20 + 4 * P + 8 * G + 1 + self.pairs + 2 + 5

    @property
    def n_events(self) -> int:
        # pair events, capture per probe, force-rate per pair, |F|^2 rate
        return len(PAIR_EVENTS) * self.pairs + self.probes + self.pairs + 1


def pack_params(
    st: Structure,
    M,
    I,  # noqa: E741 (the paper's name)
    m,
    i,
    rho,
    radius,
    point,
    axis,
    half_angle,
    length,
    k,
    c_pairs,
    mu,
    v_s,
    cap_point,
    cap_radius,
    cap_speed,
) -> np.ndarray:
    """The parameter vector of a structure (guide axes unit, angles in rad)."""
    return np.concatenate(
        [
            [M],
            np.ravel(I),
            [m],
            np.ravel(i),
            np.ravel(rho),
            np.ravel(radius),
            np.ravel(point),
            np.ravel(axis),
            np.ravel(half_angle),
            np.ravel(length),
            [k],
            np.ravel(c_pairs),
            [mu, v_s],
            np.ravel(cap_point),
            [cap_radius, cap_speed],
        ]
    ).astype(float)


def _unpack(st: Structure, p):
    P, G = st.probes, len(st.shapes)
    out = {}
    at = 0

    def take(name, n):
        nonlocal at
        out[name] = p[at : at + n]
        at += n

    take("M", 1)
    take("I", 9)
    take("m", 1)
    take("i", 9)
    take("rho", 3 * P)
    take("radius", P)
    take("point", 3 * G)
    take("axis", 3 * G)
    take("half_angle", G)
    take("length", G)
    take("k", 1)
    take("c", st.pairs)
    take("mu", 1)
    take("v_s", 1)
    take("cap_point", 3)
    take("cap_radius", 1)
    take("cap_speed", 1)
    assert at == st.n_param
    return out


def _fn(name: str) -> ca.Function:
    return _loader.load(name).function


def _m33(flat):
    return ca.reshape(flat, 3, 3).T


def _bodies(y):
    return {
        "R": y[0:3],
        "V": y[3:6],
        "Q": y[6:10],
        "Omega": y[10:13],
        "r": y[13:16],
        "v": y[16:19],
        "q": y[19:23],
        "omega": y[23:26],
    }


def _safe_norm(v):
    s2 = ca.sumsqr(v)
    return ca.sqrt(ca.if_else(s2 > 0, s2, 0))


def pair_terms(st: Structure, y, p) -> list[dict]:
    """Per pair (probe-major): geometry, relative velocity and the unclipped law."""
    q = _unpack(st, p)
    b = _bodies(y)
    probe_state = _fn("compliant_probe_state")
    slip_velocity = _fn("compliant_slip_velocity")
    plane, cone = _fn("compliant_gap_plane"), _fn("compliant_gap_cone")
    out = []
    for j in range(st.probes):
        ps = probe_state.call({**b, "rho": q["rho"][3 * j : 3 * j + 3]})
        for g, shape in enumerate(st.shapes):
            common = {
                "center": ps["center"],
                "center_velocity": ps["center_velocity"],
                "radius": q["radius"][j],
                "axis": q["axis"][3 * g : 3 * g + 3],
            }
            if shape == "plane":
                gp = plane.call({**common, "point": q["point"][3 * g : 3 * g + 3]})
                lo = hi = ca.SX(1.0)
            else:
                gp = cone.call(
                    {
                        **common,
                        "apex": q["point"][3 * g : 3 * g + 3],
                        "half_angle": q["half_angle"][g],
                        "length": q["length"][g],
                        "epsilon": RHO_FLOOR,
                    }
                )
                lo, hi = gp["axial_from_apex"], gp["axial_to_mouth"]
            u = slip_velocity.call({**b, "x": gp["contact_point"]})["relative_velocity"]
            n = gp["normal"]
            ut = u - ca.dot(u, n) * n
            k_ = q["k"]
            c_ = q["c"][len(out)]
            fn = -k_ * gp["gap"] - c_ * gp["gap_rate"]
            out.append(
                {
                    "probe": j,
                    "guide": g,
                    "center": ps["center"],
                    "center_velocity": ps["center_velocity"],
                    "CM": _m33(ps["CM"]),
                    "gap": gp["gap"],
                    "gap_rate": gp["gap_rate"],
                    "normal": n,
                    "point": gp["contact_point"],
                    "lo": lo,
                    "hi": hi,
                    "u": u,
                    "ut": ut,
                    "fn": fn,
                    "k": k_,
                    "c": c_,
                }
            )
    return out


def wrench(st: Structure, y, p, mode):
    """Per-pair contact force on m (main axes) under ``mode`` (push, slip per pair),
    and the total force and moment on each body (inertial; moments about their
    mass centres)."""
    q = _unpack(st, p)
    b = _bodies(y)
    law = _fn("compliant_contact_force")
    terms = pair_terms(st, y, p)
    F_M = ca.SX.zeros(3)
    T_M = ca.SX.zeros(3)
    T_m = ca.SX.zeros(3)
    forces = []
    for k, t in enumerate(terms):
        push, slip = mode[2 * k], mode[2 * k + 1]
        s = ca.if_else(slip > 0.5, _safe_norm(t["ut"]), q["v_s"])
        f = law.call(
            {
                "gap": t["gap"],
                "gap_rate": t["gap_rate"],
                "normal": t["normal"],
                "relative_velocity": t["u"],
                "stiffness": t["k"],
                "damping": t["c"],
                "friction": q["mu"],
                "slip_scale": ca.if_else(s > 0, s, 1),
            }
        )["force"]
        f = ca.if_else(push > 0.5, f, ca.SX.zeros(3))
        fI = t["CM"] @ f
        xI = t["CM"] @ t["point"] + b["R"]
        F_M -= fI
        T_M += ca.cross(xI - b["R"], -fI)
        T_m += ca.cross(xI - b["r"], fI)
        forces.append((f, -fI))
    return terms, forces, F_M, T_M, T_m


def rhs(st: Structure, y, p, mode):
    """dy/dt under a held mode."""
    q = _unpack(st, p)
    b = _bodies(y)
    rates = _fn("compliant_body_rates")
    _, forces, F_M, T_M, T_m = wrench(st, y, p, mode)
    dM = rates.call(
        {"mass": q["M"], "inertia": q["I"], "quat": b["Q"], "omega": b["Omega"],
         "force": F_M, "moment": T_M}
    )  # fmt: skip
    dm = rates.call(
        {"mass": q["m"], "inertia": q["i"], "quat": b["q"], "omega": b["omega"],
         "force": -F_M, "moment": T_m}
    )  # fmt: skip
    parts = [b["V"], dM["acceleration"], dM["quat_dot"], dM["omega_dot"]]
    parts += [b["v"], dm["acceleration"], dm["quat_dot"], dm["omega_dot"]]
    parts += [fM for _, fM in forces]
    return ca.vertcat(*parts)


def events(st: Structure, y, p, mode):
    """The event functions (see the module docstring) and the recorded loads."""
    q = _unpack(st, p)
    terms, forces, F_M, T_M, _ = wrench(st, y, p, mode)
    f = rhs(st, y, p, mode)
    ev = []
    for t in terms:
        ev += [t["gap"], t["lo"], t["hi"], t["fn"], ca.sumsqr(t["ut"]) - q["v_s"] ** 2]
    for j in range(st.probes):
        t = terms[j * len(st.shapes)]
        dist = _safe_norm(t["center"] - q["cap_point"])
        speed = _safe_norm(t["center_velocity"])
        ev.append(ca.fmin(q["cap_radius"] - dist, q["cap_speed"] - speed))
    for t in terms:
        ev.append(ca.jtimes(t["fn"], y, f))
    CM = terms[0]["CM"]
    F_main = CM.T @ F_M
    ev.append(ca.jtimes(ca.sumsqr(F_M), y, f))
    loads = {
        "normal_force": ca.vertcat(*[t["fn"] for t in terms]),
        "force": CM.T @ F_M,
        "moment": CM.T @ T_M,
        "centers": ca.vertcat(*[terms[j * len(st.shapes)]["center"] for j in range(st.probes)]),
    }
    del F_main
    return ca.vertcat(*ev), loads


def _combination(y, h, coefficients, ks):
    """y + h a_1 k_1 + h a_2 k_2 + ... (left to right, zero coefficients
    skipped): a stage's argument or the step's end (SX or MX alike: the same
    operations on each entry)."""
    for a, kj in zip(coefficients, ks, strict=False):
        if a:
            y = y + h * a * kj
    return y


def _error(y, y8, h, ks):
    """The DOP853 step's scaled error (SX), from its stages ``ks``."""
    e5 = sum((e * kj for e, kj in zip(tab.E5, ks, strict=False) if e), ca.SX.zeros(y.shape[0]))
    e3 = sum((e * kj for e, kj in zip(tab.E3, ks, strict=False) if e), ca.SX.zeros(y.shape[0]))
    n = N_BODY
    scale = ATOL + RTOL * ca.fmax(ca.fabs(y[:n]), ca.fabs(y8[:n]))
    err5 = ca.sumsqr(e5[:n] / scale)
    err3 = ca.sumsqr(e3[:n] / scale)
    den = err5 + 0.01 * err3
    # den is NaN when the trial step overflowed: the error is then NaN (rejected)
    err = ca.fabs(h) * err5 / ca.sqrt(ca.if_else(den == 0, 1, den) * n)
    return ca.if_else(den == 0, 0, err)


def dense_coefficients(y, y1, h, ks, f, f1=None):
    """The DOP853 dense output of the step from y to y1 (stages ``ks``, f the
    right-hand side of a state; ``f1``: f(y1), if known): F (7 x n_state,
    row-major), y(t0 + x h) = y + the nested polynomial of
    :func:`docking.phases.compliant_integration.sample` (Hairer's 7th-order
    interpolant: f at the step's end and three more stages).  SX or MX alike."""
    ks = [*ks, f(y1) if f1 is None else f1]
    for row in tab.A_EXTRA:
        ks.append(f(_combination(y, h, row, ks)))
    dy = y1 - y
    F = [dy, h * ks[0] - dy, 2 * dy - h * (ks[12] + ks[0])]
    for drow in tab.D:
        acc = None  # (0 + d k is d k: the first term alone)
        for d_, kj in zip(drow, ks, strict=True):
            if d_:
                acc = d_ * kj if acc is None else acc + d_ * kj
        F.append(h * acc)
    return ca.vertcat(*F)


def _bits(st: Structure, ev, mu):
    """(contact, push, slip, predicates) of the event functions ``ev``: the
    mode they imply, and the sign predicate of each mode-changing function
    (gap < 0, s >= 0, L cos(alpha) - s >= 0, k delta + c delta_dot > 0,
    |u_t| > v_s per pair; capture >= 0 per probe)."""
    ne = len(PAIR_EVENTS)
    contact, push, slip, preds = [], [], [], []
    for k in range(st.pairs):
        g, lo, hi, fn, sl = (ev[ne * k + i] for i in range(ne))
        pr = [g < 0, lo >= 0, hi >= 0, fn > 0, sl > 0]
        c = ca.logic_and(ca.logic_and(pr[0], pr[1]), pr[2])
        pu = ca.logic_and(c, pr[3])
        contact.append(c)
        push.append(pu)
        slip.append(ca.logic_and(ca.logic_and(pu, mu > 0), pr[4]))
        preds += pr
    preds += [ev[ne * st.pairs + j] >= 0 for j in range(st.probes)]
    return contact, push, slip, preds


def _mode_vector(push, slip):
    return ca.vertcat(*[x for pair in zip(push, slip, strict=True) for x in pair])


def step_function(st: Structure) -> ca.Function:
    """``compliant_step_<tag>``: (t, y, h, p, mode, ev0) -> the DOP853 step's
    end state and scaled error; the event functions, normal forces and |F| at
    its end; the mode they imply; which mode-changing event functions changed
    sign over the step (``changed``, counted in ``n_changed``) and which force
    maxima lie in it (``peaks``, per pair and for |F|, counted in ``n_peaks``);
    its dense output ``F`` (:func:`dense_coefficients`).
    ``ev0``: the event functions at the step's start under ``mode``."""
    # The step is MX over SX pieces: its stage combinations are vector
    # operations (loops in C) and the right-hand side, the outputs and the
    # step's logic are calls; inline SX, the stages alone were ~10^4 lines of
    # C.  Each entry gets the same operations in the same order either way.
    ys = ca.SX.sym("ys", st.n_state)
    ps = ca.SX.sym("p", st.n_param)
    ms = ca.SX.sym("mode", 2 * st.pairs)
    f = ca.Function("f", [ys, ps, ms], [rhs(st, ys, ps, ms)], CALLED)
    logic = _step_logic(st)
    y = ca.MX.sym("y", st.n_state)
    p = ca.MX.sym("p", st.n_param)
    mode = ca.MX.sym("mode", 2 * st.pairs)
    ev0 = ca.MX.sym("ev0", st.n_events)
    t = ca.MX.sym("t")
    h = ca.MX.sym("h")
    ks = [f(y, p, mode)]
    for s in range(1, tab.N_STAGES):
        ks.append(f(_combination(y, h, tab.A[s], ks), p, mode))
    y1 = _combination(y, h, tab.B, ks)
    at_end = outputs_function(st, called=True)(y=y1, p=p, mode=mode)
    ev1 = at_end["events"]
    names = ["err", "force_norm", "contact", "mode1", "changed", "n_changed", "peaks", "n_peaks"]
    K = ca.horzcat(*ks)
    out = dict(zip(names, logic(y, y1, K, h, p, mode, ev0, ev1, at_end["force"]), strict=True))
    outs = {
        "y1": y1,
        "err": out["err"],
        "events": ev1,
        "normal_force": at_end["normal_force"],
        **{k: out[k] for k in names[1:]},
        # the step's dense output (three more stages; f at its end is the
        # events' already): the event search and the histories need no other
        "F": dense_coefficients(y, y1, h, ks, lambda z: f(z, p, mode), at_end["ydot"]),
    }
    return ca.Function(
        f"compliant_step_{st.tag}",
        [t, y, h, p, mode, ev0],
        list(outs.values()),
        ["t", "y", "h", "p", "mode", "ev0"],
        list(outs),
    )


def _step_logic(st: Structure) -> ca.Function:
    """(y, y1, K, h, p, mode, ev0, ev1, force) -> the step's scaled error (K:
    its stages as columns), |F| at its end, the contact and mode there, which
    mode-changing event functions changed sign and which force maxima lie in
    it (with their counts): the scalar logic of :func:`step_function`, called."""
    y = ca.SX.sym("y", st.n_state)
    y1 = ca.SX.sym("y1", st.n_state)
    K = ca.SX.sym("K", st.n_state, tab.N_STAGES)
    h = ca.SX.sym("h")
    p = ca.SX.sym("p", st.n_param)
    mode = ca.SX.sym("mode", 2 * st.pairs)
    ev0 = ca.SX.sym("ev0", st.n_events)
    ev1 = ca.SX.sym("ev1", st.n_events)
    force = ca.SX.sym("force", 3)
    err = _error(y, y1, h, [K[:, i] for i in range(tab.N_STAGES)])
    mu = _unpack(st, p)["mu"]
    c0, _, _, pr0 = _bits(st, ev0, mu)
    c1, u1, s1, pr1 = _bits(st, ev1, mu)
    ne = len(PAIR_EVENTS)
    changed = []
    for k in range(st.pairs):
        push0 = mode[2 * k] > 0.5
        relevant = [
            1,
            1,
            1,
            ca.logic_or(c0[k], c1[k]),
            ca.logic_and(ca.logic_or(push0, u1[k]), mu > 0),
        ]
        changed += [
            ca.logic_and(pr0[ne * k + i] != pr1[ne * k + i], relevant[i]) for i in range(ne)
        ]
    changed += [pr0[ne * st.pairs + j] != pr1[ne * st.pairs + j] for j in range(st.probes)]
    rate = ne * st.pairs + st.probes
    peaks = [
        ca.logic_and(ca.logic_and(mode[2 * k] > 0.5, ev0[rate + k] > 0), ev1[rate + k] <= 0)
        for k in range(st.pairs)
    ]
    any_push = ca.sum1(mode[0::2]) > 0.5
    j = st.n_events - 1
    peaks.append(ca.logic_and(ca.logic_and(any_push, ev0[j] > 0), ev1[j] <= 0))
    changed_v, peaks_v = ca.vertcat(*changed), ca.vertcat(*peaks)
    return ca.Function(
        "step_logic",
        [y, y1, K, h, p, mode, ev0, ev1, force],
        [err, ca.norm_2(force), ca.vertcat(*c1), _mode_vector(u1, s1), changed_v,
         ca.sum1(changed_v), peaks_v, ca.sum1(peaks_v)],
        CALLED,
    )  # fmt: skip


def outputs_function(st: Structure, called: bool = False) -> ca.Function:
    """(y, p, mode) -> events, loads, dy/dt at a state (not stepped), and the
    contact and mode the events imply (``called``: kept as one call where a
    function of SX calls it, see :data:`CALLED`)."""
    y = ca.SX.sym("y", st.n_state)
    p = ca.SX.sym("p", st.n_param)
    mode = ca.SX.sym("mode", 2 * st.pairs)
    ev, loads = events(st, y, p, mode)
    c, u, sl, _ = _bits(st, ev, _unpack(st, p)["mu"])
    return ca.Function(
        f"compliant_outputs_{st.tag}",
        [y, p, mode],
        [ev, loads["normal_force"], loads["force"], loads["moment"], loads["centers"],
         rhs(st, y, p, mode), ca.vertcat(*c), _mode_vector(u, sl)],
        ["y", "p", "mode"],
        ["events", "normal_force", "force", "moment", "centers", "ydot", "contact", "mode_implied"],
        CALLED if called else {"cse": True},
    )  # fmt: skip


@functools.cache
def source_key() -> str:
    h = hashlib.sha256(repr(sorted(_loader.manifest()["files"].items())).encode())
    for path in (__file__, tab.__file__):
        h.update(Path(path).read_bytes())
    return h.hexdigest()


@functools.cache
def functions(st: Structure, compiled: bool = True) -> tuple[ca.Function, ca.Function]:
    """The step and outputs functions of ``st``: compiled to C once per machine
    and structure when a compiler works, else the virtual machine."""
    if compiled:
        name = f"compliant_step_{st.tag}"
        key = [source_key(), repr(st)]
        fn, ok = _compiled.compile_keyed(
            name, key, lambda: step_function(st), flags=_compiled.ENGINE_FLAGS, build=False
        )
        if not ok:  # one line for the whole structure: its other pieces follow silently
            fn, ok = _compiled.compile_keyed(
                name,
                key,
                lambda: step_function(st),
                flags=_compiled.ENGINE_FLAGS,
                announce=f"compiling the compliant contact ({st.probes} probe(s), "
                f"{len(st.shapes)} guide(s)) to C (once per machine, about 10 s)...",
            )
        if ok:
            out, ok2 = _compiled.compile_keyed(
                f"compliant_outputs_{st.tag}",
                key,
                lambda: outputs_function(st),
                flags=_compiled.ENGINE_FLAGS,
                announce="",
            )
            return fn, (out if ok2 else outputs_function(st))
    return step_function(st), outputs_function(st)


@functools.cache
def geometry_function(st: Structure) -> ca.Function:
    """(y, p) -> per pair the unit normal and the contact point (main axes), and
    the DCMs of M and m (row-major): what the restitution's effective mass needs."""
    y = ca.SX.sym("y", st.n_state)
    p = ca.SX.sym("p", st.n_param)
    terms = pair_terms(st, y, p)
    b = _bodies(y)
    CM = _m33(_fn("quaternion_dcm").call({"quat": b["Q"]})["R"])
    Cm = _m33(_fn("quaternion_dcm").call({"quat": b["q"]})["R"])
    return ca.Function(
        f"compliant_geometry_{st.tag}",
        [y, p],
        [ca.horzcat(*[t["normal"] for t in terms]), ca.horzcat(*[t["point"] for t in terms]),
         CM, Cm],
        ["y", "p"],
        ["normals", "points", "CM", "Cm"],
        {"cse": True},
    )  # fmt: skip
