"""An independent compliant contact: two free rigid bodies, sphere probes, plane and cone guides.

Written for the tests and the benchmarks of ``docking.capture`` from Newton's
and Euler's equations alone, sharing nothing with ``derive`` or the runtime
beyond the numbers (the contract's conventions):

- the state is M's and m's mass-centre positions and velocities (inertial),
  their attitudes as unit quaternions (body -> inertial, scalar first) and
  their rates in body axes (Euler's equations), plus the impulse on M of
  every probe-guide pair (inertial), integrated with scipy's DOP853 at
  rtol 1e-12;
- the gap of a probe (sphere, centre c in main axes, radius r) is written
  here from elementary geometry: plane g = (c - p).a - r; cone (apex A, axis
  a, half angle alpha) g = x sin(alpha) - rho cos(alpha) - r with x the axial
  and rho the radial distance of c from the apex, valid while 0 <= x <= L
  cos(alpha); the normal is the gradient of g (so g_dot = n . c_dot, c_dot the
  probe centre's velocity relative to M as seen in M);
- the force on m is the clipped Kelvin-Voigt normal force max(0, k delta + c
  delta_dot) n (delta = -g) and the regularised Coulomb friction -mu F_n v_t /
  max(|v_t|, v_s) at the contact point c - r n, the opposite on M at the same
  point;
- every switch of the right-hand side is an event of its own (a gap crossing
  0, the clipped force reaching or leaving 0, |v_t| crossing v_s, a probe
  entering or leaving a cone's extent, and the two halves of the capture
  condition), and the integration stops at each and restarts in the new mode
  with the switched law written without max(), so that no step straddles a
  kink or a jump; the capture condition's two functions are also checked on
  every step's dense output (a long free-flight step can enter and leave, or
  enter and reach another event, with no sign change at its ends), and after
  every event both capture flags are recomputed from the state (a function on
  its root takes the side the flow goes to);
- a peak is found from the dense output (the step points, then a bounded
  Brent search around the largest).

``restitution = e`` gives the damping c = 2 zeta(e) sqrt(k m_eff) of each
episode at its onset, m_eff = 1 / n^T K n the effective mass of the collision
matrix at the contact point, zeta(e) the inverse of :func:`restitution`,
which is written here in closed form from the linear oscillator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

#: Layout of the state vector.
R_, V_, QM_, W_ = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13)
r_, v_, qm_, w_ = slice(13, 16), slice(16, 19), slice(19, 23), slice(23, 26)
NBODY = 26


# ---------------------------------------------------------------- e(zeta) of the clipped contact
def restitution(zeta: float) -> float:
    """Apparent restitution of the clipped Kelvin-Voigt contact, closed form.

    In time units of 1/omega_n (omega_n = sqrt(k / m)), delta'' + 2 zeta delta' +
    delta = 0 from delta = 0, delta' = 1; contact force ~ -delta'', and the
    contact separates where it returns to 0 (delta'' = 0 again); e =
    -delta'(t_s).
    """
    z = float(zeta)
    if not z >= 0 or not math.isfinite(z):
        raise ValueError(f"zeta must be finite and >= 0, got {zeta}")
    if z == 0:
        return 1.0
    if z < 1:
        wd = math.sqrt(1 - z * z)
        # delta'' = e^{-zt} (-2z cos wd t + (2z^2 - 1)/wd sin wd t) = 0, first t > 0
        ts = math.atan2(2 * z * wd, 2 * z * z - 1) / wd
        return -math.exp(-z * ts) * (math.cos(wd * ts) - z / wd * math.sin(wd * ts))
    if z == 1:
        return math.exp(-2.0)
    q = math.sqrt(z * z - 1)
    s1, s2 = -1.0 / (z + q), -z - q  # |s1| < |s2|, s1 s2 = 1 (no cancellation in -z + q)
    # delta = (e^{s1 t} - e^{s2 t}) / (s1 - s2); delta'' = 0 at e^{(s1 - s2) t} = s2^2 / s1^2
    ts = 2 * math.log(s2 / s1) / (s1 - s2)
    return math.exp(s1 * ts) * s1 / s2


def damping_ratio(e: float) -> float:
    """zeta with :func:`restitution` (zeta) = e, e in (0, 1] (monotone; brentq)."""
    e = float(e)
    if not 0 < e <= 1:
        raise ValueError(f"restitution must be in (0, 1], got {e}")
    if e == 1:
        return 0.0
    hi = 1.0
    while restitution(hi) > e:
        hi *= 2
    return brentq(lambda z: restitution(z) - e, 0.0, hi, xtol=1e-15, rtol=1e-15, maxiter=200)


# ---------------------------------------------------------------- small algebra
def qmat(q: np.ndarray) -> np.ndarray:
    """DCM of a quaternion (scalar first), normalised here."""
    w, x, y, z = q / math.sqrt(q @ q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat(C: np.ndarray) -> np.ndarray:
    """Quaternion (scalar first, w >= 0) of a proper rotation matrix (Shepperd)."""
    C = np.asarray(C, dtype=float)
    tr = np.trace(C)
    cands = [tr, C[0, 0], C[1, 1], C[2, 2]]
    k = int(np.argmax(cands))
    if k == 0:
        w = 0.5 * math.sqrt(1 + tr)
        q = [
            w,
            (C[2, 1] - C[1, 2]) / (4 * w),
            (C[0, 2] - C[2, 0]) / (4 * w),
            (C[1, 0] - C[0, 1]) / (4 * w),
        ]
    elif k == 1:
        x = 0.5 * math.sqrt(1 + 2 * C[0, 0] - tr)
        q = [
            (C[2, 1] - C[1, 2]) / (4 * x),
            x,
            (C[0, 1] + C[1, 0]) / (4 * x),
            (C[0, 2] + C[2, 0]) / (4 * x),
        ]
    elif k == 2:
        y = 0.5 * math.sqrt(1 + 2 * C[1, 1] - tr)
        q = [
            (C[0, 2] - C[2, 0]) / (4 * y),
            (C[0, 1] + C[1, 0]) / (4 * y),
            y,
            (C[1, 2] + C[2, 1]) / (4 * y),
        ]
    else:
        z = 0.5 * math.sqrt(1 + 2 * C[2, 2] - tr)
        q = [
            (C[1, 0] - C[0, 1]) / (4 * z),
            (C[0, 2] + C[2, 0]) / (4 * z),
            (C[1, 2] + C[2, 1]) / (4 * z),
            z,
        ]
    q = np.array(q)
    return q if q[0] >= 0 else -q


def qdot(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """q' = q (x) (0, w) / 2, w in body axes."""
    a, b = q[0], q[1:]
    return 0.5 * np.concatenate([[-b @ w], a * w + cross(b, w)])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors (np.cross costs ~10x more on one pair)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _unit(a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    n = np.linalg.norm(a)
    if not n > 0:
        raise ValueError("zero axis")
    return a / n


# ---------------------------------------------------------------- the problem
@dataclass
class Guide:
    shape: str  # "plane" or "cone"
    point: np.ndarray  # plane: a point; cone: apex (main axes, from M's mass centre)
    axis: np.ndarray  # unit: plane outward normal; cone axis (opening along +axis)
    half_angle: float = 0.0  # rad (cone)
    length: float = 0.0  # slant length (cone)

    @property
    def extent(self) -> float:
        """Axial extent of a cone, L cos(alpha)."""
        return self.length * math.cos(self.half_angle)


@dataclass
class Pair:
    """The mode of one probe-guide pair (switched by the events)."""

    probe: int
    guide: int
    inside: bool = True  # the probe centre within the guide's extent (always for a plane)
    contact: bool = False  # g < 0 (and inside)
    active: bool = False  # k delta + c delta_dot > 0 (else the clipped force is 0)
    slip: bool = False  # |v_t| > v_s
    damping: float = 0.0  # c of the current episode
    episode: dict | None = None


@dataclass
class Problem:
    M: float
    I: np.ndarray
    m: float
    i: np.ndarray
    probes: list  # [(center (3,), radius)]
    guides: list  # [Guide]
    capture_point: np.ndarray
    capture_radius: float
    capture_speed: float
    k: float
    c: float | None  # None: from the restitution per episode
    e: float | None
    mu: float
    vs: float
    Iinv: np.ndarray = field(init=False)
    iinv: np.ndarray = field(init=False)
    zeta: float = field(init=False, default=0.0)

    def __post_init__(self):
        self.Iinv, self.iinv = np.linalg.inv(self.I), np.linalg.inv(self.i)
        if self.e is not None:
            self.zeta = damping_ratio(self.e)


class Kinematics:
    """Everything the right-hand side and the events need at one (t, y)."""

    __slots__ = ("CM", "Cm", "WI", "wI", "c", "cdot", "pI", "pdotI", "pairs")

    def __init__(self, P: Problem, y: np.ndarray):
        R, V, Om = y[R_], y[V_], y[W_]
        r, v, om = y[r_], y[v_], y[w_]
        CM, Cm = qmat(y[QM_]), qmat(y[qm_])
        WI, wI = CM @ Om, Cm @ om
        self.CM, self.Cm, self.WI, self.wI = CM, Cm, WI, wI
        self.c, self.cdot, self.pI, self.pdotI = [], [], [], []
        for rho, _ in P.probes:
            arm = Cm @ rho
            p = r + arm
            pd = v + cross(wI, arm)
            self.pI.append(p)
            self.pdotI.append(pd)
            self.c.append(CM.T @ (p - R))
            # velocity relative to M's coincident point, in M's axes
            self.cdot.append(CM.T @ (pd - V - cross(WI, p - R)))
        self.pairs = {}

    def pair(self, P: Problem, j: int, gi: int) -> dict:
        """Gap, its rate, normal (main axes), axial coordinate of probe j on guide gi."""
        key = (j, gi)
        if key in self.pairs:
            return self.pairs[key]
        G = P.guides[gi]
        c, cd = self.c[j], self.cdot[j]
        rad = P.probes[j][1]
        w = c - G.point
        x = float(w @ G.axis)
        if G.shape == "plane":
            n = G.axis
            g = x - rad
        else:
            radial = w - x * G.axis
            rho = math.sqrt(radial @ radial)
            sa, ca = math.sin(G.half_angle), math.cos(G.half_angle)
            g = x * sa - rho * ca - rad
            n = sa * G.axis - ca * radial / rho if rho > 0 else G.axis
        gd = float(n @ cd)
        out = {"g": g, "gd": gd, "n": n, "x": x}
        self.pairs[key] = out
        return out

    def contact(self, P: Problem, y: np.ndarray, j: int, gi: int, damping: float):
        """Normal force value k delta + c delta_dot, the inertial normal, the contact
        point X and the relative velocity there (inertial)."""
        d = self.pair(P, j, gi)
        nI = self.CM @ d["n"]
        X = self.pI[j] - P.probes[j][1] * nI
        u = (y[v_] + cross(self.wI, X - y[r_])) - (y[V_] + cross(self.WI, X - y[R_]))
        ut = u - (u @ nI) * nI
        fn = P.k * (-d["g"]) + damping * (-d["gd"])
        return fn, nI, X, ut


class _Event:
    """One terminal switching function for solve_ivp."""

    terminal = True

    def __init__(self, model, kind, index, j, gi, damping, direction):
        self.model, self.kind, self.index = model, kind, index
        self.args = (kind, j, gi, damping)
        self.direction = direction

    def __call__(self, _t, y):
        m = self.model
        m._kin_now, m._y_now = m.kin(y), y
        return m.switch(*self.args)


class Model:
    def __init__(self, P: Problem):
        self.P = P
        self.pairs = [Pair(j, g) for j in range(len(P.probes)) for g in range(len(P.guides))]
        self.nstate = NBODY + 3 * len(self.pairs)
        self._cache_key = None
        self._cache = None
        self.nfev = 0

    def kin(self, y) -> Kinematics:
        key = y.tobytes()
        if key != self._cache_key:
            self._cache_key, self._cache = key, Kinematics(self.P, y)
        return self._cache

    def forces(self, y, K: Kinematics | None = None):
        """Per active pair: (index, F_n, force on m (inertial), X)."""
        P = self.P
        K = K or self.kin(y)
        out = []
        for idx, pr in enumerate(self.pairs):
            if not (pr.contact and pr.active):
                continue
            fn, nI, X, ut = K.contact(P, y, pr.probe, pr.guide, pr.damping)
            F = fn * nI
            if P.mu > 0:
                if pr.slip:
                    F = F - P.mu * fn * ut / math.sqrt(ut @ ut)
                else:
                    F = F - P.mu * fn * ut / P.vs
            out.append((idx, fn, F, X))
        return out

    def rhs(self, _t, y):
        self.nfev += 1
        P = self.P
        K = self.kin(y)
        FM, Fm = np.zeros(3), np.zeros(3)
        TM, Tm = np.zeros(3), np.zeros(3)
        dy = np.zeros(self.nstate)
        for idx, _fn, F, X in self.forces(y, K):
            Fm += F
            Tm += cross(X - y[r_], F)
            FM -= F
            TM -= cross(X - y[R_], F)
            dy[NBODY + 3 * idx : NBODY + 3 * idx + 3] = -F
        Om, om = y[W_], y[w_]
        dy[R_] = y[V_]
        dy[V_] = FM / P.M
        dy[QM_] = qdot(y[QM_], Om)
        dy[W_] = P.Iinv @ (K.CM.T @ TM - cross(Om, P.I @ Om))
        dy[r_] = y[v_]
        dy[v_] = Fm / P.m
        dy[qm_] = qdot(y[qm_], om)
        dy[w_] = P.iinv @ (K.Cm.T @ Tm - cross(om, P.i @ om))
        return dy

    # ------------------------------------------------------------ events
    def switch(self, kind: str, j: int, gi: int = 0, damping: float = 0.0) -> float:
        """The switching function ``kind`` of probe j (and guide gi) at the cached state."""
        P, K, y = self.P, self._kin_now, self._y_now
        if kind == "xhi":
            return K.pair(P, j, gi)["x"] - P.guides[gi].extent
        if kind == "xlo":
            return K.pair(P, j, gi)["x"]
        if kind == "gap":
            return K.pair(P, j, gi)["g"]
        if kind == "clip":
            return K.contact(P, y, j, gi, damping)[0]
        if kind == "slip":
            ut = K.contact(P, y, j, gi, damping)[3]
            return (ut @ ut) / P.vs**2 - 1.0
        if kind == "dist":
            d = K.c[j] - P.capture_point
            return (d @ d) / P.capture_radius**2 - 1.0
        s = K.cdot[j]  # "speed"
        return (s @ s) / P.capture_speed**2 - 1.0

    def events(self) -> list:
        """The switching functions of the current mode, each watched in the one
        direction that leaves the mode (so a restart at a root does not re-fire)."""
        P = self.P
        evs = []
        for idx, pr in enumerate(self.pairs):
            j, gi, c = pr.probe, pr.guide, pr.damping
            if P.guides[gi].shape == "cone":
                evs.append(_Event(self, "xhi", idx, j, gi, c, 1 if pr.inside else -1))
                evs.append(_Event(self, "xlo", idx, j, gi, c, -1 if pr.inside else 1))
            if not pr.inside:
                continue
            evs.append(_Event(self, "gap", idx, j, gi, c, 1 if pr.contact else -1))
            if not pr.contact:
                continue
            if c > 0:  # with c = 0 the force k delta reaches 0 only with the gap
                evs.append(_Event(self, "clip", idx, j, gi, c, -1 if pr.active else 1))
            if pr.active and P.mu > 0:
                evs.append(_Event(self, "slip", idx, j, gi, c, -1 if pr.slip else 1))
        for j in range(len(P.probes)):
            inside, slow = self.cap[j]
            evs.append(_Event(self, "dist", j, j, 0, 0.0, 1 if inside else -1))
            evs.append(_Event(self, "speed", j, j, 0, 0.0, 1 if slow else -1))
        return evs

    # ------------------------------------------------------------ the capture condition
    #: |f| of a capture function (dimensionless, O(1) across the sphere) at or below
    #: which the state counts as on its root: the side is then the one the flow enters
    CAP_TOL = 1e-9
    CAP_KINDS = ("dist", "speed")

    def capture_value(self, kind: str, j: int, y: np.ndarray) -> float:
        """The capture function ``kind`` ("dist" or "speed") of probe j at y (< 0: met)."""
        self._kin_now, self._y_now = self.kin(y), y
        return self.switch(kind, j)

    def flow_rate(self, kind: str, j: int, y: np.ndarray) -> float:
        """d f / dt of a capture function along the current mode's vector field at y
        (the right-sided rate at a switch: the mode is already the new one)."""
        dy = self.rhs(0.0, y)
        h = 1e-7  # s: the decision needs the sign only
        return (
            self.capture_value(kind, j, y + h * dy) - self.capture_value(kind, j, y - h * dy)
        ) / (2 * h)

    def capture_flags(self, j: int, y: np.ndarray, fired: str | None = None) -> list[bool]:
        """(inside the sphere, slow enough) of probe j, recomputed from the state.

        A function off its root by more than CAP_TOL is on its sign's side.  One
        on its root (a simultaneous root of the event that fired, or a restart a
        hair before or after the located root) takes the side the flow is going
        to, so that its event, watched in the direction leaving that side, neither
        re-fires at the restart nor misses the crossing.  ``fired`` (the kind whose
        event stopped the integration here) is left to the caller: its side is the
        event's direction, not the sign of a value ~0."""
        out = []
        for b, kind in enumerate(self.CAP_KINDS):
            if kind == fired:
                out.append(self.cap[j][b])
                continue
            f = self.capture_value(kind, j, y)
            if abs(f) > self.CAP_TOL:
                out.append(f < 0)
            else:
                rate = self.flow_rate(kind, j, y)
                out.append(rate < 0 or (rate == 0 and f <= 0))
        return out

    def missed_capture_crossing(self, sol, t0: float, t_stop: float):
        """The earliest crossing of a capture function in (t0, t_stop) that no event
        reported, as (t, kind, probe), or None.

        solve_ivp sees a root only as a sign change between the ends of a step.
        In free flight DOP853's steps grow long (the motion is nearly polynomial),
        so one step may carry the probe into the capture sphere and out again, or
        to where another event (a gap closing) stops the piece with the probe
        already inside: the entry is then never reported.  So every step of the
        piece is checked here on the dense output: a sign change of the margin m
        (f on the side of its flag, > 0 there) between its ends, or an interior
        minimum of m below 0 (m falling at the start, rising at the end: Brent)."""
        grid = [t0, *[float(x) for x in sol.t if t0 < x < t_stop], t_stop]
        dt_tol = 1e-12 * max(1.0, abs(t_stop))
        best = None
        for j in range(len(self.P.probes)):
            for b, kind in enumerate(self.CAP_KINDS):
                sgn = -1.0 if self.cap[j][b] else 1.0

                def m(t, kind=kind, j=j, sgn=sgn):
                    return sgn * self.capture_value(kind, j, sol.sol(t))

                ma = m(grid[0])
                for a, bb in zip(grid[:-1], grid[1:], strict=True):
                    if best is not None and a >= best[0]:
                        break
                    mb = m(bb)
                    root = None
                    if ma >= 0 > mb:
                        root = (a, bb)
                    elif ma >= 0 and mb >= 0 and bb - a > 2 * dt_tol:
                        d = 1e-6 * (bb - a)
                        if m(a + d) < ma and m(bb - d) < mb:
                            res = minimize_scalar(
                                m, bounds=(a, bb), method="bounded", options={"xatol": dt_tol}
                            )
                            if res.fun < 0:
                                root = (a, float(res.x))
                    ma = mb
                    if root is None:
                        continue
                    tc = brentq(m, *root, xtol=1e-15, rtol=1e-15, maxiter=200)
                    if t0 + dt_tol < tc < t_stop - dt_tol and (best is None or tc < best[0]):
                        best = (tc, kind, j)
                    break
        return best

    # ------------------------------------------------------------ episode bookkeeping
    def effective_mass(self, y, pr: Pair) -> float:
        """1 / n^T K n at the contact point (K the collision matrix)."""
        P = self.P
        K = self.kin(y)
        _, nI, X, _ = K.contact(P, y, pr.probe, pr.guide, 0.0)
        aM = cross(X - y[R_], nI)
        am = cross(X - y[r_], nI)
        IiI = K.CM @ P.Iinv @ K.CM.T
        iiI = K.Cm @ P.iinv @ K.Cm.T
        return 1.0 / (1 / P.M + 1 / P.m + aM @ IiI @ aM + am @ iiI @ am)

    def start_contact(self, t, y, idx, edge=False):
        P = self.P
        pr = self.pairs[idx]
        pr.contact = True
        if P.c is not None:
            pr.damping = P.c
        else:
            pr.damping = 2 * P.zeta * math.sqrt(P.k * self.effective_mass(y, pr))
        self.set_active(t, y, pr, onset=not edge)
        pr.episode = {
            "probe": pr.probe,
            "guide": pr.guide,
            "start": t,
            "end": math.nan,
            "peak_normal_force": 0.0,
            "impulse0": y[NBODY + 3 * idx : NBODY + 3 * idx + 3].copy(),
            "edge": edge,
            "damping": pr.damping,
        }
        self.episodes.append(pr.episode)

    def set_active(self, t, y, pr: Pair, onset=False):
        K = self.kin(y)
        fn, _, _, ut = K.contact(self.P, y, pr.probe, pr.guide, pr.damping)
        # at a gap crossing delta = 0 and delta_dot > 0: the force grows from there
        pr.active = True if onset else fn > 0
        pr.slip = bool(ut @ ut > self.P.vs**2)

    def end_contact(self, t, y, idx):
        pr = self.pairs[idx]
        pr.contact = pr.active = False
        ep = pr.episode
        ep["end"] = t
        ep["impulse_on_main"] = y[NBODY + 3 * idx : NBODY + 3 * idx + 3] - ep["impulse0"]
        pr.episode = None

    # ------------------------------------------------------------ the run
    def run(self, y0: np.ndarray, duration: float, rtol=1e-12, atol=None, max_events=10000):
        P = self.P
        self.episodes = []
        self._y = y0
        scale = np.ones(self.nstate)
        L = max(1.0, float(np.max(np.abs(y0[r_]))))
        vel = max(1e-3, float(np.max(np.abs(y0[V_]))), float(np.max(np.abs(y0[v_]))))
        scale[R_] = scale[r_] = L
        scale[V_] = scale[v_] = vel
        scale[W_] = scale[w_] = vel / L
        scale[NBODY:] = max(P.M, P.m) * vel
        atol = 1e-14 * scale if atol is None else atol
        # the modes at t = 0
        K = self.kin(y0)
        for pr in self.pairs:
            G = P.guides[pr.guide]
            d = K.pair(P, pr.probe, pr.guide)
            pr.inside = G.shape == "plane" or 0 <= d["x"] <= G.extent
            if pr.inside and d["g"] <= 0:
                raise ValueError(
                    f"probe {pr.probe} starts inside guide {pr.guide} (g = {d['g']:g})"
                )
        self.pieces = []  # (t0, t1, OdeSolution, mode snapshot)
        t, y = 0.0, y0.copy()
        captured, t_capture = False, math.nan
        self.cap = [self.capture_flags(j, y) for j in range(len(P.probes))]
        if any(a and b for a, b in self.cap):
            captured, t_capture = True, 0.0
        n_events = 0
        self.log = []
        while not captured and t < duration:
            self._y = y
            evs = self.events()
            fns = evs
            sol = solve_ivp(
                self.rhs,
                (t, duration),
                y,
                method="DOP853",
                rtol=rtol,
                atol=atol,
                events=fns,
                dense_output=True,
            )
            if sol.status < 0:
                raise RuntimeError(sol.message)
            snapshot = [(p.contact, p.active, p.slip) for p in self.pairs]
            t1 = float(sol.t[-1])
            missed = self.missed_capture_crossing(sol, t, t1)
            if missed is not None:
                # a capture crossing before the stop: the earliest event, the piece ends there
                te, kind, idx = missed
                ye = sol.sol(te)
                direction = 1 if self.cap[idx][self.CAP_KINDS.index(kind)] else -1
            elif sol.status == 0:
                self.pieces.append((t, t1, sol, snapshot))
                self._peaks(sol, t, t1)
                t, y = t1, sol.y[:, -1]
                break
            else:
                # the terminal event: the earliest root
                hits = [(float(te[0]), k) for k, te in enumerate(sol.t_events) if len(te)]
                te, k = min(hits)
                ye = sol.y_events[k][0]
                kind, idx, direction = evs[k].kind, evs[k].index, evs[k].direction
            self.pieces.append((t, te, sol, snapshot))
            self._peaks(sol, t, te)
            t, y = te, ye
            if kind in ("xhi", "xlo"):
                kind = "extent"
            self.log.append((te, kind, idx))
            n_events += 1
            if n_events > max_events:
                raise RuntimeError("too many events")
            fired = kind if kind in self.CAP_KINDS else None
            if fired:
                # the crossing sets its own flag from its direction (its function is ~0
                # here: its sign is not read)
                self.cap[idx][self.CAP_KINDS.index(kind)] = direction < 0
            pr = None if fired else self.pairs[idx]
            if fired:
                pass  # no mode of a pair changes
            elif kind == "extent":
                pr.inside = not pr.inside
                if pr.inside:
                    if self.kin(y).pair(P, pr.probe, pr.guide)["g"] < 0:
                        self.start_contact(te, y, idx, edge=True)
                elif pr.contact:
                    self.end_contact(te, y, idx)
                    self.episodes[-1]["edge"] = True
            elif kind == "gap":
                if pr.contact:
                    self.end_contact(te, y, idx)
                else:
                    self.start_contact(te, y, idx)
            elif kind == "clip":
                pr.active = not pr.active
                if pr.active:
                    self.set_active(te, y, pr)
                    pr.active = True
            elif kind == "slip":
                pr.slip = not pr.slip
            # after any event, every other capture flag from the state in the new mode:
            # a root shared with this event (or one a hair away) lands on the side the
            # flow goes to
            for j in range(len(P.probes)):
                self.cap[j] = self.capture_flags(j, y, fired if j == idx else None)
            if any(a and b for a, b in self.cap):
                captured, t_capture = True, te
        # open episodes at the end
        for idx, pr in enumerate(self.pairs):
            if pr.contact:
                ep = pr.episode
                ep["impulse_on_main"] = y[NBODY + 3 * idx : NBODY + 3 * idx + 3] - ep["impulse0"]
        self.t_end = t
        self.y_end = y
        return captured, t_capture

    def _peaks(self, sol, t0, t1):
        """Peak normal force of each active pair and peak |total force| over the piece."""
        if t1 <= t0:
            return
        actives = [i for i, p in enumerate(self.pairs) if p.contact and p.active]
        if not actives:
            return

        def fn_of(t, idx):
            y = sol.sol(t)
            pr = self.pairs[idx]
            return self.kin(y).contact(self.P, y, pr.probe, pr.guide, pr.damping)[0]

        def total(t):
            y = sol.sol(t)
            F = np.zeros(3)
            for _, _, Fk, _ in self.forces(y):
                F += Fk
            return math.sqrt(F @ F)

        ts = np.array([t0, *[x for x in sol.t if t0 < x < t1], t1])  # the piece may end early
        for idx in actives:
            val = _peak(lambda t, idx=idx: fn_of(t, idx), ts)
            ep = self.pairs[idx].episode
            ep["peak_normal_force"] = max(ep["peak_normal_force"], val)
        self.peak_force = max(self.peak_force, _peak(total, ts))

    peak_force = 0.0


def _peak(f, ts) -> float:
    """max of f over [ts[0], ts[-1]]: the step points, then Brent around the best."""
    vals = np.array([f(t) for t in ts])
    k = int(np.argmax(vals))
    best = float(vals[k])
    lo, hi = ts[max(k - 1, 0)], ts[min(k + 1, len(ts) - 1)]
    if hi > lo:
        res = minimize_scalar(
            lambda t: -f(t), bounds=(lo, hi), method="bounded", options={"xatol": 1e-14 * (1 + hi)}
        )
        best = max(best, -float(res.fun))
    return best


# ---------------------------------------------------------------- public entry
def capture(
    M: float,
    I,
    U0,
    Lambda0,
    m: float,
    i,
    C0,
    u0,
    lambda0,
    position,
    probes,
    guides,
    capture,
    *,
    stiffness: float,
    damping: float | None = None,
    restitution: float | None = None,
    friction: float = 0.0,
    friction_velocity: float = 1e-3,
    duration: float,
    samples: int = 401,
    times=None,
    rtol: float = 1e-12,
) -> dict:
    """The compliant capture phase, one case, from plain numbers (the contract's conventions).

    ``U0``, ``Lambda0`` (M's velocity and rate) and ``u0``, ``lambda0`` (m's)
    are in main axes at t = 0 (``lambda0`` too: m's body rate is C0^T lambda0);
    ``C0`` takes rendezvous axes to main axes; ``position`` is m's mass centre
    from M's.  ``probes`` are dicts (center, radius), ``guides`` dicts (shape,
    point, axis, half_angle_deg, length), ``capture`` a dict (point, radius,
    max_speed), as ``docking.capture`` takes them.  Exactly one of ``damping``
    and ``restitution``.

    Returns the fields of the runtime's ``CaptureResult`` (episodes as dicts),
    the histories at ``times`` (default ``samples`` points over [0, t_end]), and
    ``log`` (every event: time, kind, index), ``nfev``.
    """
    if (damping is None) == (restitution is None):
        raise ValueError("give exactly one of damping and restitution")
    gl = []
    for g in guides:
        gl.append(
            Guide(
                g["shape"],
                np.asarray(g["point"], float),
                _unit(g["axis"]),
                math.radians(float(g.get("half_angle_deg", 0.0))),
                float(g.get("length", 0.0)),
            )
        )
    P = Problem(
        float(M),
        np.asarray(I, float),
        float(m),
        np.asarray(i, float),
        [(np.asarray(p["center"], float), float(p["radius"])) for p in probes],
        gl,
        np.asarray(capture["point"], float),
        float(capture["radius"]),
        float(capture["max_speed"]),
        float(stiffness),
        None if damping is None else float(damping),
        None if restitution is None else float(restitution),
        float(friction),
        float(friction_velocity),
    )
    C0 = np.asarray(C0, float)
    y0 = np.zeros(NBODY + 3 * len(P.probes) * len(P.guides))
    y0[V_] = U0
    y0[QM_] = [1, 0, 0, 0]
    y0[W_] = Lambda0
    y0[r_] = position
    y0[v_] = u0
    y0[qm_] = quat(C0)
    y0[w_] = C0.T @ np.asarray(lambda0, float)
    model = Model(P)
    model.peak_force = 0.0
    captured, t_capture = model.run(y0, float(duration), rtol=rtol)
    y = model.y_end
    episodes = []
    for ep in model.episodes:
        episodes.append(
            {
                "probe": ep["probe"],
                "guide": ep["guide"],
                "start": ep["start"],
                "end": ep["end"],
                "peak_normal_force": ep["peak_normal_force"],
                "impulse_on_main": ep["impulse_on_main"],
                "edge": ep["edge"],
                "damping": ep["damping"],
            }
        )
    CM, Cm = qmat(y[QM_]), qmat(y[qm_])
    final = {
        "main_position": y[R_].copy(),
        "main_velocity": y[V_].copy(),
        "main_attitude": CM,
        "main_angular_velocity": y[W_].copy(),
        "rendezvous_position": y[r_].copy(),
        "rendezvous_velocity": y[v_].copy(),
        "rendezvous_attitude": Cm,
        "rendezvous_angular_velocity": y[w_].copy(),
    }
    out = {
        "captured": captured,
        "t_capture": t_capture,
        "t_end": model.t_end,
        "episodes": episodes,
        "bumps": len(episodes),
        "peak_contact_force": model.peak_force,
        "final": final,
        "log": model.log,
        "nfev": model.nfev,
        "model": model,
    }
    out.update(histories(model, np.linspace(0, model.t_end, samples) if times is None else times))
    return out


def histories(model: Model, times) -> dict:
    """probe_centers, contact_force and contact_moment on M (main axes at t), M's rate."""
    times = np.asarray(times, float)
    P = model.P
    nP = len(P.probes)
    pc = np.zeros((len(times), nP, 3))
    F = np.zeros((len(times), 3))
    T = np.zeros((len(times), 3))
    W = np.zeros((len(times), 3))
    saved = [(p.contact, p.active, p.slip, p.damping) for p in model.pairs]
    damping = {}  # per pair and piece: the episode's c, from the episodes in order
    for ep in model.episodes:
        damping.setdefault((ep["probe"], ep["guide"]), []).append((ep["start"], ep["damping"]))
    for n, t in enumerate(times):
        t = min(max(t, 0.0), model.t_end)  # another side's last sample may lie a hair beyond
        t0, _, sol, snap = next(p for p in model.pieces if p[0] <= t <= p[1])
        y = sol.sol(t)
        for pr, (con, act, sl) in zip(model.pairs, snap, strict=True):
            pr.contact, pr.active, pr.slip = con, act, sl
            cs = [c for s, c in damping.get((pr.probe, pr.guide), []) if s <= t0]
            pr.damping = cs[-1] if cs else 0.0
        K = model.kin(y)
        for j in range(nP):
            pc[n, j] = K.c[j]
        for _, _, Fk, X in model.forces(y, K):
            F[n] -= K.CM.T @ Fk
            T[n] -= K.CM.T @ cross(X - y[R_], Fk)
        W[n] = y[W_]
    for pr, (con, act, sl, c) in zip(model.pairs, saved, strict=True):
        pr.contact, pr.active, pr.slip, pr.damping = con, act, sl, c
    return {
        "time": times,
        "probe_centers": pc,
        "contact_force": F,
        "contact_moment": T,
        "main_angular_velocity": W,
    }


def state_at(model: Model, t: float) -> np.ndarray:
    """The state vector at time t (dense output of the piece holding t)."""
    for t0, t1, sol, _ in model.pieces:
        if t0 <= t <= t1:
            return sol.sol(t)
    raise ValueError(f"t = {t} outside the run")


# ---------------------------------------------------------------- random cases
def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q


def _inertia(rng: np.random.Generator, mass: float, gyration: float) -> np.ndarray:
    """A non-principal tensor of a real body (principal moments obey the triangle inequality)."""
    a, b = rng.uniform(0.4, 1.0, 2)
    c = rng.uniform(abs(a - b) + 0.05, a + b - 0.05)
    R = _rotation(rng)
    return R @ np.diag([a, b, c]) @ R.T * mass * gyration**2


def _perpendicular(rng: np.random.Generator, a: np.ndarray) -> np.ndarray:
    t = np.cross(a, rng.standard_normal(3))
    return t / np.linalg.norm(t)


def initial_gaps(case: dict) -> list[tuple[int, int, float | None]]:
    """(probe, guide, g at t = 0) of every pair; g None outside a cone's extent."""
    C0 = np.asarray(case["rendezvous"]["attitude"], float)
    out = []
    for j, p in enumerate(case["probes"]):
        c = np.asarray(case["position"], float) + C0 @ np.asarray(p["center"], float)
        for gi, g in enumerate(case["guides"]):
            a = _unit(g["axis"])
            w = c - np.asarray(g["point"], float)
            x = float(w @ a)
            if g["shape"] == "plane":
                out.append((j, gi, x - p["radius"]))
                continue
            al = math.radians(g["half_angle_deg"])
            if not 0 <= x <= g["length"] * math.cos(al):
                out.append((j, gi, None))
                continue
            rho = float(np.linalg.norm(w - x * a))
            out.append((j, gi, x * math.sin(al) - rho * math.cos(al) - p["radius"]))
    return out


def random_case(rng: np.random.Generator, kind: str = "cone") -> dict:
    """:func:`draw_case` until every initial gap exceeds 1 cm."""
    for _ in range(1000):
        case = draw_case(rng, kind)
        if all(g is None or g > 0.01 for _, _, g in initial_gaps(case)):
            return case
    raise RuntimeError("no valid case drawn")


def draw_case(rng: np.random.Generator, kind: str = "cone") -> dict:
    """A seeded random 3-D approach (plain lists, ``docking.capture``'s argument names
    plus the vehicles as ``main``/``rendezvous`` dicts), aimed so that probe 0 meets
    guide 0 within the horizon.

    ``kind``: ``"cone"`` (probe 0 inside a funnel, moving into it with a lateral
    drift: bumps off its wall), ``"plane"`` (probe 0 towards a plane, two probes on
    m: the rebound's spin may bring the other down) or ``"mixed"`` (a cone and a
    plane).  Masses 300..3e4 kg, random inertias and attitudes, rates ~0.01
    rad/s, k log-uniform 3e4..1e6 N/m, damping from zeta in [0, 1.2] or a
    restitution in [0.2, 0.95], mu 0 (a third of the draws) or up to 0.4.  The
    initial gaps are positive (checked).
    """
    M, m = 10 ** rng.uniform(3.0, 4.5), 10 ** rng.uniform(2.5, 4.0)
    gM, gm = rng.uniform(1.0, 3.0), rng.uniform(0.5, 2.0)
    C0 = _rotation(rng)
    main = {
        "mass": M,
        "inertia": _inertia(rng, M, gM),
        "velocity": rng.normal(0, 0.02, 3),
        "angular_velocity": rng.normal(0, 0.004, 3),
    }
    lam = rng.normal(0, 0.01, 3)
    probes = [
        {
            "center": _unit(rng.normal(size=3)) * rng.uniform(1.0, 3.0) * gm,
            "radius": rng.uniform(0.03, 0.12),
        }
    ]
    a = _unit(rng.normal(size=3))
    if kind != "cone":
        # probe 1 beside probe 0 (main axes at t = 0), on the free side of a plane
        # through probe 0 normal to a
        d = _perpendicular(rng, a) * rng.uniform(1.0, 3.0) * gm + rng.uniform(0.05, 1.0) * a
        probes.append(
            {
                "center": np.asarray(probes[0]["center"]) + C0.T @ d,
                "radius": rng.uniform(0.03, 0.12),
            }
        )
    A = rng.normal(0, 1.5, 3)
    t_hat = _perpendicular(rng, a)
    r0 = probes[0]["radius"]
    if kind in ("cone", "mixed"):
        alpha = math.radians(rng.uniform(20, 45))
        L = rng.uniform(0.5, 1.2)
        x0 = rng.uniform(0.5, 0.9) * L * math.cos(alpha)
        rho_max = x0 * math.tan(alpha) - r0 / math.cos(alpha)
        if rho_max <= 0.05:
            x0 = (r0 / math.cos(alpha) + 0.1) / math.tan(alpha)
            L = x0 / math.cos(alpha) / 0.8
            rho_max = 0.1
        c0 = A + x0 * a + rng.uniform(0.0, 0.6) * rho_max * t_hat
        guides = [
            {
                "shape": "cone",
                "point": A,
                "axis": a,
                "half_angle_deg": math.degrees(alpha),
                "length": L,
            }
        ]
        rel = -rng.uniform(0.05, 0.2) * a + rng.uniform(0.02, 0.1) * _perpendicular(rng, a)
        x_cap = r0 / math.sin(alpha) + rng.uniform(0.0, 0.05)
        capture = {
            "point": A + x_cap * a,
            "radius": rng.uniform(0.03, 0.1),
            "max_speed": rng.uniform(0.03, 0.1),
        }
        duration = rng.uniform(4.0, 8.0)
    else:
        gap0 = rng.uniform(0.05, 0.3)
        c0 = A + (gap0 + r0) * a
        guides = [{"shape": "plane", "point": A, "axis": a}]
        rel = -rng.uniform(0.05, 0.2) * a + rng.uniform(0.0, 0.1) * t_hat
        capture = {"point": A + r0 * a + 0.1 * t_hat, "radius": 0.05, "max_speed": 0.05}
        duration = rng.uniform(3.0, 6.0)
    if kind == "mixed":
        # a plane behind probe 1, facing it
        b = _unit(rng.normal(size=3) + a)
        guides.append({"shape": "plane", "point": None, "axis": b})
    # place m so that probe 0's centre is c0 moving at rel relative to M (t = 0: main = inertial)
    arm = C0 @ probes[0]["center"]
    position = c0 - arm
    p_dot = main["velocity"] + np.cross(main["angular_velocity"], c0) + rel
    velocity = p_dot - np.cross(lam, arm)
    if kind == "mixed":
        c1 = position + C0 @ probes[1]["center"]
        guides[1]["point"] = c1 - (probes[1]["radius"] + rng.uniform(0.05, 0.3)) * guides[1]["axis"]
    k = 10 ** rng.uniform(4.5, 6.0)
    mu = 0.0 if rng.uniform() < 1 / 3 else rng.uniform(0.05, 0.4)
    case = {
        "main": main,
        "rendezvous": {
            "mass": m,
            "inertia": _inertia(rng, m, gm),
            "attitude": C0,
            "velocity": velocity,
            "angular_velocity": lam,
        },
        "position": position,
        "probes": probes,
        "guides": guides,
        "capture": capture,
        "stiffness": k,
        "friction": mu,
        "friction_velocity": 10 ** rng.uniform(-3.5, -2.0),
        "duration": duration,
    }
    if rng.uniform() < 0.5:
        mr = M * m / (M + m)
        case["damping"] = 2 * rng.uniform(0.0, 1.2) * math.sqrt(k * mr)
    else:
        case["restitution"] = rng.uniform(0.2, 0.95)
    return _plain(case)


def _plain(x):
    """Nested lists and floats (numpy arrays converted)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.floating):
        return float(x)
    return x


def capture_case(case: dict, **kwargs) -> dict:
    """:func:`capture` of a :func:`random_case` dict (or any dict of those names)."""
    mn, rd = case["main"], case["rendezvous"]
    opts = {
        k: case[k] for k in ("damping", "restitution", "friction", "friction_velocity") if k in case
    }
    return capture(
        mn["mass"],
        mn["inertia"],
        mn.get("velocity", [0, 0, 0]),
        mn.get("angular_velocity", [0, 0, 0]),
        rd["mass"],
        rd["inertia"],
        rd.get("attitude", np.eye(3)),
        rd.get("velocity", [0, 0, 0]),
        rd.get("angular_velocity", [0, 0, 0]),
        case["position"],
        case["probes"],
        case["guides"],
        case["capture"],
        stiffness=case["stiffness"],
        duration=case["duration"],
        **opts,
        **kwargs,
    )


# ---------------------------------------------------------------- invariants
def _gap(case: dict, final: dict, j: int, gi: int) -> float | None:
    """g of probe j on guide gi in the state ``final`` (None outside a cone's extent)."""
    C_M = np.asarray(final["main_attitude"], float)
    p = np.asarray(final["rendezvous_position"], float) + np.asarray(
        final["rendezvous_attitude"], float
    ) @ np.asarray(case["probes"][j]["center"], float)
    c = C_M.T @ (p - np.asarray(final["main_position"], float))
    G = case["guides"][gi]
    a = _unit(G["axis"])
    w = c - np.asarray(G["point"], float)
    x = float(w @ a)
    rad = float(case["probes"][j]["radius"])
    if G["shape"] == "plane":
        return x - rad
    al = math.radians(G["half_angle_deg"])
    if not 0 <= x <= G["length"] * math.cos(al):
        return None
    return x * math.sin(al) - float(np.linalg.norm(w - x * a)) * math.cos(al) - rad


def energy(case: dict, final: dict) -> tuple[float, float]:
    """(kinetic energy of both bodies, spring energy k delta^2 / 2 of every pair with
    delta > 0) [J] of a state in the contract's names (``CaptureResult.final``)."""
    M, m = float(case["main"]["mass"]), float(case["rendezvous"]["mass"])
    I, i = (
        np.asarray(case["main"]["inertia"], float),
        np.asarray(case["rendezvous"]["inertia"], float),
    )
    V, v = np.asarray(final["main_velocity"]), np.asarray(final["rendezvous_velocity"])
    W, w = (
        np.asarray(final["main_angular_velocity"]),
        np.asarray(final["rendezvous_angular_velocity"]),
    )
    kinetic = 0.5 * (M * V @ V + m * v @ v + W @ I @ W + w @ i @ w)
    spring = 0.0
    for j in range(len(case["probes"])):
        for gi in range(len(case["guides"])):
            g = _gap(case, final, j, gi)
            if g is not None and g < 0:
                spring += 0.5 * float(case["stiffness"]) * g * g
    return float(kinetic), spring


def momenta(case: dict, final: dict, point=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """(linear momentum, angular momentum about the inertial ``point``) of both
    bodies, inertial components, of a state in the contract's names."""
    M, m = float(case["main"]["mass"]), float(case["rendezvous"]["mass"])
    I, i = (
        np.asarray(case["main"]["inertia"], float),
        np.asarray(case["rendezvous"]["inertia"], float),
    )
    O = np.asarray(point, float)
    R, V = np.asarray(final["main_position"]), np.asarray(final["main_velocity"])
    r, v = np.asarray(final["rendezvous_position"]), np.asarray(final["rendezvous_velocity"])
    CM, Cm = np.asarray(final["main_attitude"]), np.asarray(final["rendezvous_attitude"])
    W, w = (
        np.asarray(final["main_angular_velocity"]),
        np.asarray(final["rendezvous_angular_velocity"]),
    )
    P = M * V + m * v
    H = CM @ I @ W + Cm @ i @ w + M * np.cross(R - O, V) + m * np.cross(r - O, v)
    return P, H


def initial_state(case: dict) -> dict:
    """The state at t = 0 in the contract's names (``CaptureResult.final`` 's)."""
    mn, rd = case["main"], case["rendezvous"]
    C0 = np.asarray(rd.get("attitude", np.eye(3)), float)
    return {
        "main_position": np.zeros(3),
        "main_velocity": np.asarray(mn.get("velocity", [0, 0, 0]), float),
        "main_attitude": np.eye(3),
        "main_angular_velocity": np.asarray(mn.get("angular_velocity", [0, 0, 0]), float),
        "rendezvous_position": np.asarray(case["position"], float),
        "rendezvous_velocity": np.asarray(rd.get("velocity", [0, 0, 0]), float),
        "rendezvous_attitude": C0,
        "rendezvous_angular_velocity": C0.T
        @ np.asarray(rd.get("angular_velocity", [0, 0, 0]), float),
    }


def state_dict(y: np.ndarray) -> dict:
    """A state vector of :class:`Model` in the contract's names."""
    return {
        "main_position": y[R_],
        "main_velocity": y[V_],
        "main_attitude": qmat(y[QM_]),
        "main_angular_velocity": y[W_],
        "rendezvous_position": y[r_],
        "rendezvous_velocity": y[v_],
        "rendezvous_attitude": qmat(y[qm_]),
        "rendezvous_angular_velocity": y[w_],
    }
