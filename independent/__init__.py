"""An independent formulation of the whole docking, for the tests and the benchmarks.

A top-level package of the repository (``import independent``), so that
``tests/`` and ``benchmarks/`` both use it without importing each other; it is
not part of the wheel (``pyproject.toml`` lists the runtime packages only).
It shares nothing with ``derive`` or the runtime beyond the scenario's numbers:

- the prescribed motion is written in closed form (profiles differentiated by
  hand, rotations by Rodrigues' formula and quaternions written out);
- contact and latch are plain linear systems of the momentum balances of each
  body, with the unknown impulse and impulsive torque between them;
- the maneuver treats M and m as two free rigid bodies (Newton-Euler, each in
  its own body axes) held by an unknown constraint wrench that enforces the
  prescribed relative motion at acceleration level.  The 18 accelerations and
  wrench components are solved each step and the 20 states integrated with
  scipy's DOP853.
- control forces act on M, or on m (``body = "rendezvous"``: Eq. (44) read in
  m's axes), each in its own body's Newton-Euler equations;
- :mod:`independent.mechanism` is the impedance mechanism (issue 23): the two
  bodies free, held by a spring-damper wrench instead of the constraint.

All inputs are numpy arrays in main axes at contact (the inertial frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation


def cross_matrix(w: np.ndarray) -> np.ndarray:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def cross(a, b) -> np.ndarray:
    """a x b of two 3-vectors: written out, as ``np.cross`` costs about 20 times
    more per call and the right-hand side takes a dozen of them per evaluation."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def rotvec_matrix(r) -> np.ndarray:
    """exp([r]x), Rodrigues' formula (series below 1e-4 rad, where 1 - cos loses digits)."""
    r = np.asarray(r, dtype=float)
    th2 = float(r @ r)
    if th2 < 1e-8:
        a, b = 1.0 - th2 / 6.0 + th2 * th2 / 120.0, 0.5 - th2 / 24.0 + th2 * th2 / 720.0
    else:
        th = math.sqrt(th2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    K = cross_matrix(r)
    return np.eye(3) + a * K + b * (K @ K)


# ---------------------------------------------------------------- profiles
def blend(kind: str, tau: float) -> tuple[float, float, float]:
    """f, df/dτ, d²f/dτ² of a profile."""
    if kind in ("constant-velocity", "constant-rate"):
        return tau, 1.0, 0.0
    if kind == "minimum-jerk":
        return (
            10 * tau**3 - 15 * tau**4 + 6 * tau**5,
            30 * tau**2 - 60 * tau**3 + 30 * tau**4,
            60 * tau - 180 * tau**2 + 120 * tau**3,
        )
    if kind == "none":
        return 0.0, 0.0, 0.0
    raise ValueError(kind)


@dataclass
class Prescribed:
    """s(t), C(t) and their rates in closed form."""

    T: float
    rho: np.ndarray
    s0: np.ndarray
    sT: np.ndarray
    C0: np.ndarray
    CT: np.ndarray
    translation: str
    rotation: str
    rotvec: np.ndarray = field(init=False)

    def __post_init__(self):
        self.rotvec = Rotation.from_matrix(self.CT @ self.C0.T).as_rotvec()

    def at(self, t: float) -> dict:
        tau = t / self.T
        f, f1, f2 = blend(self.translation, tau)
        g, g1, g2 = blend(self.rotation, tau)
        ds = self.sT - self.s0
        s, sd, sdd = self.s0 + ds * f, ds * f1 / self.T, ds * f2 / self.T**2
        C = rotvec_matrix(self.rotvec * g) @ self.C0
        nu, nud = self.rotvec * g1 / self.T, self.rotvec * g2 / self.T**2
        c = C @ self.rho  # port from m's mass centre, main axes
        q = s - c
        qd = sd - cross(nu, c)
        qdd = sdd - cross(nud, c) - cross(nu, cross(nu, c))
        return dict(s=s, sdot=sd, C=C, nu=nu, nudot=nud, q=q, qdot=qd, qddot=qdd)


# ---------------------------------------------------------------- contact
def solve_contact(M, I, m, i, C0, U0, Lam0, u0, lam0, main_point, rho, qdot_c, nu0):
    """Eqs. (1)-(10) as 18 linear equations: V0, v0, Ω0, ω0, I_c, τ_c (inertial)."""
    iM = C0 @ i @ C0.T
    P = -np.asarray(main_point)
    p = -C0 @ rho
    A = np.zeros((18, 18))
    b = np.zeros(18)
    E = np.eye(3)
    V, v, Om, om, Ic, tc = (slice(3 * k, 3 * k + 3) for k in range(6))
    r = [slice(3 * k, 3 * k + 3) for k in range(6)]
    A[r[0], V], A[r[0], Ic], b[r[0]] = M * E, -E, M * U0  # M V0 = M U0 + I_c
    A[r[1], v], A[r[1], Ic], b[r[1]] = m * E, E, m * u0  # m v0 = m u0 - I_c
    # I(Ω0 - Λ0) = I_c x P + τ_c
    A[r[2], Om], A[r[2], Ic], A[r[2], tc], b[r[2]] = I, cross_matrix(P), -E, I @ Lam0
    # iM(ω0 - λ0) = (-p) x (-I_c) - τ_c = p x I_c - τ_c
    A[r[3], om], A[r[3], Ic], A[r[3], tc], b[r[3]] = iM, -cross_matrix(p), E, iM @ lam0
    # (v0 + p x ω0) - (V0 + P x Ω0) = q̇_c
    A[r[4], v], A[r[4], om], A[r[4], V], A[r[4], Om] = E, cross_matrix(p), -E, -cross_matrix(P)
    b[r[4]] = qdot_c
    A[r[5], om], A[r[5], Om], b[r[5]] = E, -E, nu0
    z = np.linalg.solve(A, b)
    return dict(V0=z[V], v0=z[v], Omega0=z[Om], omega0=z[om], impulse=z[Ic], torque=z[tc])


# ---------------------------------------------------------------- maneuver
def qmul(a, b):
    """Hamilton product of scalar-first quaternions."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array(
        [
            a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
        ]
    )


def qmat(q):
    """The rotation matrix of scalar-first quaternion q (normalised first): the
    textbook formula, as scipy's Rotation costs tens of microseconds a call."""
    w, x, y, z = np.asarray(q, dtype=float) / math.sqrt(float(q @ q))
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotvec(q):
    """The rotation vector (angle in [0, pi]) of scalar-first quaternion q."""
    q = np.asarray(q, dtype=float) / math.sqrt(float(q @ q))
    if q[0] < 0:
        q = -q  # the same rotation, the half angle in [0, pi/2]
    v = q[1:]
    n = math.sqrt(float(v @ v))
    w = float(q[0])
    # |rotvec| / n = 2 atan2(n, w) / n; below n = 1e-6 its series, 2/w (1 - n²/(3w²)),
    # as the quotient would lose digits
    scale = 2.0 * math.atan2(n, w) / n if n > 1e-6 else 2.0 / w * (1.0 - n * n / (3 * w * w))
    return scale * v


@dataclass
class Force:
    lever_arm: np.ndarray
    direction: np.ndarray
    axis: np.ndarray
    k_attitude: float
    k_rate: float
    #: "main" (L, d, a in M's main axes) or "rendezvous" (in m's rendezvous axes)
    body: str = "main"


class TwoBodies:
    """M and m as free rigid bodies held by the constraint wrench (f, n) on M.

    Control forces act on M, or on m (``body = "rendezvous"``): for those the
    law of Eq. (44) reads m's rotation since contact θ_m = rotvec(C0ᵀ A_m) and
    its body rate ω, and L, d, a are in rendezvous axes; the force enters m's
    Newton-Euler equations, so the constraint wrench (the mechanism's load on
    M) follows from Newton's law for each body as for forces on M.
    """

    def __init__(self, M, I, m, i, motion: Prescribed, forces, g):
        self.M, self.I, self.m, self.i = M, I, m, i
        self.motion, self.g = motion, np.asarray(g, dtype=float)
        self.forces = [
            Force(
                np.asarray(f.lever_arm, float),
                _unit(f.direction),
                _unit(f.axis),
                f.k_attitude,
                f.k_rate,
                getattr(f, "body", "main"),
            )
            for f in forces
        ]
        for f in self.forces:
            if f.body not in ("main", "rendezvous"):
                raise ValueError(f"force body {f.body!r}")
        self.Iinv = np.linalg.inv(I)
        self.on_m = any(f.body != "main" for f in self.forces)
        self.qC0_conj = mat_to_quat(motion.C0) * np.array([1.0, -1.0, -1.0, -1.0])

    def control(self, qM, Om, qm=None, om=None):
        """Per-force vectors in the axes of the body each acts on, Eq. (44) in 3-D."""
        th = rotvec(qM)
        th_m = None
        if qm is not None and self.on_m:
            # C0ᵀ A_m as a quaternion product, conj(q(C0)) ⊗ q_m
            th_m = rotvec(qmul(self.qC0_conj, qm))
        out = []
        for f in self.forces:
            if f.body == "main":
                out.append(-(f.k_attitude * th @ f.axis + f.k_rate * Om @ f.axis) * f.direction)
            else:
                out.append(-(f.k_attitude * th_m @ f.axis + f.k_rate * om @ f.axis) * f.direction)
        return out

    def accelerations(self, t, y):
        qM, Om, qm, om = y[6:10], y[10:13], y[13:17], y[17:20]  # velocities do not enter
        RM, Rm = qmat(qM), qmat(qm)
        pr = self.motion.at(t)
        q, qd, qdd, nu, nud = pr["q"], pr["qdot"], pr["qddot"], pr["nu"], pr["nudot"]
        Fk = self.control(qM, Om, qm, om)
        on_M = [(f, F) for f, F in zip(self.forces, Fk, strict=True) if f.body == "main"]
        on_m = [(f, F) for f, F in zip(self.forces, Fk, strict=True) if f.body != "main"]
        Ftot = RM @ np.sum([F for _, F in on_M], axis=0) if on_M else np.zeros(3)
        Nb = sum(cross(f.lever_arm, F) for f, F in on_M) if on_M else np.zeros(3)
        # m's forces: inertial force, moment about m's centre in m's axes
        Fm = Rm @ np.sum([F for _, F in on_m], axis=0) if on_m else np.zeros(3)
        Nm = sum(cross(f.lever_arm, F) for f, F in on_m) if on_m else np.zeros(3)
        # every force in main axes at t, in the order given
        C = RM.T @ Rm
        Fb = [F if f.body == "main" else C @ F for f, F in zip(self.forces, Fk, strict=True)]
        q_in = RM @ q
        E = np.eye(3)
        A = np.zeros((18, 18))
        b = np.zeros(18)
        Vd, vd, Omd, omd, f, n = (slice(3 * k, 3 * k + 3) for k in range(6))
        r = [slice(3 * k, 3 * k + 3) for k in range(6)]
        A[r[0], Vd], A[r[0], f], b[r[0]] = self.M * E, -E, Ftot + self.M * self.g
        A[r[1], vd], A[r[1], f], b[r[1]] = self.m * E, E, self.m * self.g + Fm
        A[r[2], Omd], A[r[2], n], b[r[2]] = self.I, -RM.T, -cross(Om, self.I @ Om) + Nb
        # m: torque about its centre -n + q x f (inertial), in m's axes
        A[r[3], omd], A[r[3], n], A[r[3], f] = self.i, Rm.T, -Rm.T @ cross_matrix(q_in)
        b[r[3]] = -cross(om, self.i @ om) + Nm
        A[r[4], vd], A[r[4], Vd], A[r[4], Omd] = E, -E, RM @ cross_matrix(q)
        b[r[4]] = RM @ (qdd + 2 * cross(Om, qd) + cross(Om, cross(Om, q)))
        A[r[5], omd], A[r[5], Omd], b[r[5]] = Rm, -RM, RM @ (nud + cross(Om, nu))
        z = np.linalg.solve(A, b)
        return z, RM, Fb

    def rhs(self, t, y):
        z, _, _ = self.accelerations(t, y)
        qM, Om, qm, om = y[6:10], y[10:13], y[13:17], y[17:20]
        return np.concatenate(
            [
                z[0:3],
                z[3:6],
                0.5 * qmul(qM, (0.0, *Om)),
                z[6:9],
                0.5 * qmul(qm, (0.0, *om)),
                z[9:12],
            ]
        )


def _unit(a):
    a = np.asarray(a, dtype=float)
    return a / np.linalg.norm(a)


def mat_to_quat(C):
    x, y, z, w = Rotation.from_matrix(C).as_quat()
    return np.array([w, x, y, z])


def simulate(s: dict, *, samples=201, rtol=1e-12, atol=1e-14, method="DOP853") -> dict:
    """The whole docking from a plain parameter dict (see :func:`from_scenario`)."""
    mo = Prescribed(
        s["T"],
        s["rho"],
        s["main_point"],
        s["sT"],
        s["C0"],
        s["CT"],
        s["translation"],
        s["rotation"],
    )
    start = mo.at(0.0)
    c = solve_contact(
        s["M"],
        s["I"],
        s["m"],
        s["i"],
        s["C0"],
        s["U0"],
        s["Lambda0"],
        s["u0"],
        s["lambda0"],
        s["main_point"],
        s["rho"],
        start["sdot"],
        start["nu"],
    )
    bodies = TwoBodies(s["M"], s["I"], s["m"], s["i"], mo, s["forces"], s["g"])
    y0 = np.concatenate(
        [c["V0"], c["v0"], [1, 0, 0, 0], c["Omega0"], mat_to_quat(s["C0"]), s["C0"].T @ c["omega0"]]
    )
    t = np.linspace(0.0, s["T"], samples)
    sol = solve_ivp(bodies.rhs, (0.0, s["T"]), y0, method=method, t_eval=t, rtol=rtol, atol=atol)
    assert sol.success, sol.message
    Y = sol.y.T
    quat = Y[:, 6:10] / np.linalg.norm(Y[:, 6:10], axis=1, keepdims=True)
    yT = Y[-1]
    RM, Rm = qmat(yT[6:10]), qmat(yT[13:17])
    end = mo.at(s["T"])
    latch = solve_latch(
        s["M"],
        s["I"],
        s["m"],
        s["i"],
        RM.T @ Rm,
        end["q"],
        RM.T @ yT[0:3],
        RM.T @ yT[3:6],
        yT[10:13],
        RM.T @ Rm @ yT[17:20],
        s["latch_point"],
    )
    # The constraint wrench on M (the docking mechanism's load) and the control
    # forces at the samples, in main axes at t.
    wrench, control, arms = [], [], []
    for tk, yk in zip(t, Y, strict=True):
        z, RMk, Fb = bodies.accelerations(tk, yk)
        wrench.append(np.concatenate([RMk.T @ z[12:15], RMk.T @ z[15:18]]))
        control.append(np.array(Fb).reshape(len(Fb), 3))
        # points of application from M's mass centre, main axes at t (m's: q + C L)
        Ck = RMk.T @ qmat(yk[13:17])
        qk = mo.at(tk)["q"]
        arms.append(
            np.array(
                [f.lever_arm if f.body == "main" else qk + Ck @ f.lever_arm for f in bodies.forces]
            ).reshape(len(bodies.forces), 3)
        )
    wrench = np.array(wrench)
    return dict(
        contact=c,
        t=t,
        mechanism_force=wrench[:, :3],
        mechanism_torque=wrench[:, 3:],
        control_force=np.array(control),
        lever_arm=np.array(arms),
        Omega=Y[:, 10:13],
        attitude=quat,
        rotation_vector=np.array([rotvec(qq) for qq in quat]),
        latch=latch,
        VC=(s["M"] * Y[:, 0:3] + s["m"] * Y[:, 3:6]) / (s["M"] + s["m"]),
        C_drift=float(np.max(np.abs(RM.T @ Rm - end["C"]))),
        # the state just before latching, main axes at T (the latch's inputs)
        V_T=RM.T @ yT[0:3],
        v_T=RM.T @ yT[3:6],
        omega_T=RM.T @ Rm @ yT[17:20],
        C_T=RM.T @ Rm,
        nfev=sol.nfev,
    )


# ---------------------------------------------------------------- latch
def solve_latch(M, I, m, i, C_T, q_T, V_T, v_T, Omega_T, omega_T, latch_point):
    """Eqs. (29)-(33) as 15 linear equations, main axes at T.

    Unknowns: U_T, u_T, Ω_T^c, I_L (on M), τ_L (on M, about its mass centre).
    """
    iM = C_T @ i @ C_T.T
    PL = -np.asarray(latch_point)
    E = np.eye(3)
    A = np.zeros((15, 15))
    b = np.zeros(15)
    U, u, Oc, IL, tL = (slice(3 * k, 3 * k + 3) for k in range(5))
    r = [slice(3 * k, 3 * k + 3) for k in range(5)]
    A[r[0], U], A[r[0], IL], b[r[0]] = M * E, -E, M * V_T
    A[r[1], u], A[r[1], IL], b[r[1]] = m * E, E, m * v_T
    # I(Ωc - Ω_T) = I_L x P_L + τ_L  (Eq. 32)
    A[r[2], Oc], A[r[2], IL], A[r[2], tL], b[r[2]] = I, cross_matrix(PL), -E, I @ Omega_T
    # m: force -I_L at the latch point, which is at -P_L - q_T from m's centre
    A[r[3], Oc], A[r[3], IL], A[r[3], tL] = iM, -cross_matrix(PL + q_T), E
    b[r[3]] = iM @ omega_T
    # rigid after latching: u_T = U_T + Ωc x q_T
    A[r[4], u], A[r[4], U], A[r[4], Oc] = E, -E, cross_matrix(q_T)
    z = np.linalg.solve(A, b)
    return dict(U_T=z[U], u_T=z[u], OmegaC_T=z[Oc], impulse=z[IL], torque=z[tL])


def from_scenario(d: dict) -> dict:
    """Plain parameters from a scenario dict of the runtime's schema."""

    def att(x):
        if isinstance(x, dict):
            return Rotation.from_rotvec(_unit(x["axis"]) * x["angle"]).as_matrix()
        return np.asarray(x, dtype=float)

    mn, rd, ct, mv, la = d["main"], d["rendezvous"], d["contact"], d["maneuver"], d["latch"]
    C0 = att(rd.get("attitude", np.eye(3).tolist()))
    return dict(
        M=float(mn["mass"]),
        I=np.asarray(mn["inertia"], float),
        m=float(rd["mass"]),
        i=np.asarray(rd["inertia"], float),
        C0=C0,
        U0=np.asarray(mn.get("velocity", [0, 0, 0]), float),
        Lambda0=np.asarray(mn.get("angular_velocity", [0, 0, 0]), float),
        u0=np.asarray(rd.get("velocity", [0, 0, 0]), float),
        lambda0=np.asarray(rd.get("angular_velocity", [0, 0, 0]), float),
        main_point=np.asarray(ct["main_point"], float),
        rho=np.asarray(ct["rendezvous_point"], float),
        T=float(mv["duration"]),
        translation=mv.get("translation", "none"),
        rotation=mv.get("rotation", "none"),
        g=np.asarray(mv.get("gravity", [0, 0, 0]), float),
        forces=[
            Force(
                np.asarray(f["lever_arm"], float),
                np.asarray(f["direction"], float),
                np.asarray(f["axis"], float),
                float(f.get("k_attitude", 0.0)),
                float(f.get("k_rate", 0.0)),
                f.get("body", "main"),
            )
            for f in mv.get("force", [])
        ],
        sT=np.asarray(la.get("port_position", ct["main_point"]), float),
        CT=att(la["relative_attitude"]) if "relative_attitude" in la else C0,
        latch_point=np.asarray(la["main_point"], float),
    )


# ---------------------------------------------------------------- random scenarios
def random_rotation(rng: np.random.Generator, max_angle: float = math.pi) -> np.ndarray:
    axis = rng.normal(size=3)
    return Rotation.from_rotvec(axis / np.linalg.norm(axis) * rng.uniform(0, max_angle)).as_matrix()


def random_inertia(rng: np.random.Generator, scale: float) -> np.ndarray:
    """A non-principal tensor of a real body: principal moments obey the triangle inequality."""
    a, b = rng.uniform(0.5, 1.0, size=2)
    c = rng.uniform(abs(a - b) + 0.1, a + b - 0.05)
    R = random_rotation(rng)
    return scale * R @ np.diag([a, b, c]) @ R.T


def random_scenario(
    rng: np.random.Generator,
    translation: str,
    rotation: str,
    *,
    n_forces: int = 2,
    gravity: bool = True,
    samples: int = 41,
) -> dict:
    """A random 3-D scenario in the runtime's schema (plain lists)."""
    M = rng.uniform(2000, 20000)
    m = rng.uniform(500, 5000)
    C0 = random_rotation(rng)
    CT = random_rotation(rng, 0.5) @ C0
    main_point = rng.uniform(-2, 2, size=3)
    rho = rng.uniform(-1.5, 1.5, size=3)
    T = rng.uniform(5, 30)
    U0 = rng.uniform(-0.5, 0.5, 3)
    d = {
        "main": {
            "mass": M,
            "inertia": random_inertia(rng, M * 1.5).tolist(),
            "velocity": U0.tolist(),
            "angular_velocity": rng.uniform(-0.003, 0.003, 3).tolist(),
        },
        "rendezvous": {
            "mass": m,
            "inertia": random_inertia(rng, m * 1.0).tolist(),
            "attitude": C0.tolist(),
            "velocity": (U0 + rng.uniform(-0.1, 0.1, 3)).tolist(),
            "angular_velocity": rng.uniform(-0.005, 0.005, 3).tolist(),
        },
        "contact": {"main_point": main_point.tolist(), "rendezvous_point": rho.tolist()},
        "maneuver": {
            "duration": T,
            "translation": translation,
            "rotation": rotation,
            "gravity": (rng.uniform(-10, 10, 3) if gravity else np.zeros(3)).tolist(),
            "samples": samples,
            "force": [
                {
                    "lever_arm": rng.uniform(-4, 4, 3).tolist(),
                    "direction": rng.normal(size=3).tolist(),
                    "axis": rng.normal(size=3).tolist(),
                    "k_attitude": rng.uniform(0, 20) * M / 1000,
                    "k_rate": rng.uniform(0, 100) * M / 1000,
                }
                for _ in range(n_forces)
            ],
        },
        "latch": {
            "main_point": rng.uniform(-3, 3, 3).tolist(),
            "port_position": (main_point + rng.uniform(-0.5, 0.5, 3)).tolist(),
            "relative_attitude": CT.tolist(),
        },
    }
    if translation == "none":
        del d["latch"]["port_position"]
    if rotation == "none":
        del d["latch"]["relative_attitude"]
    return d


def random_contact_args(n: int, rng, distinct: int | None = None) -> dict:
    """Seeded random 3-D inputs of the ``contact_*`` functions for ``n`` cases.

    ``distinct`` (benchmarks) limits how many different inertias and attitudes
    are drawn, then repeats them, to keep set-up time out of the measurement.
    """
    M, m = rng.uniform(2e3, 2e4, n), rng.uniform(5e2, 5e3, n)
    k = n if distinct is None else min(n, distinct)
    pick = np.arange(n) % k
    I = np.array([random_inertia(rng, s) for s in 1.5 * M[:k]])[pick]
    i = np.array([random_inertia(rng, s) for s in m[:k]])[pick]
    C = np.array([random_rotation(rng) for _ in range(k)])[pick]

    def vec(s):
        return rng.uniform(-s, s, (n, 3))

    return {
        "M": M,
        "I": I,
        "U0": vec(0.5),
        "Lambda0": vec(0.01),
        "m": m,
        "i": i,
        "C": C,
        "u0": vec(0.5),
        "lambda0": vec(0.02),
        "main_point": vec(3),
        "rendezvous_point": vec(2),
        "qdot_c": vec(0.1),
        "nu0": vec(0.02),
    }
