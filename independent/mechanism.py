"""An independent formulation of the impedance mechanism (issue 23), for the tests and benchmarks.

The docking mechanism is a spring-damper in port axes that tracks the
prescribed profile of the paper's model (Eqs. (11)-(22) prescribe s(t), C(t)
exactly; here they are only the reference).  M and m are two free rigid
bodies in the inertial frame N (M's main axes at contact, origin M's mass
centre at contact), 26 states::

    R, V        M's mass centre and velocity (N)
    r, v        m's mass centre and velocity (N)
    q_M, Omega  M's attitude quaternion (scalar first, main axes -> N) and body rate
    q_m, omega  m's attitude quaternion (rendezvous axes -> N) and body rate

integrated with scipy's DOP853 at tight tolerances.  It is written without the
product's code: the reference is :class:`independent.Prescribed` (profiles
differentiated by hand), contact and latch are :func:`independent.solve_contact`
and :func:`independent.solve_latch` (plain linear momentum balances), and the
wrench, the control forces and the kinematics are written out here.

The wrench law (main axes at t, on m; C_p the port attitude, K_t, C_t, K_r, C_r
diagonal in port axes)::

    F = C_p K_t C_pᵀ (s_ref − s) + C_p C_t C_pᵀ (ṡ_ref − ṡ)
    N = C_p K_r C_pᵀ θ + C_p C_r C_pᵀ (ν_ref − ν),   θ = rotvec(C_ref Cᵀ)

F acts on m at its port point p = r + A_m ρ and −F on M at the same point p;
N is a couple on m and −N on M.  The pair is collinear, so momentum about any
point is conserved exactly.

Control forces: on M, Eq. (44) in 3-D (θ_M = rotvec of q_M, Ω); on m the same
law in rendezvous axes with m's rotation since contact θ_m = rotvec(C0ᵀ A_m)
and its body rate ω.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

import independent as ind


def unit(a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return a / np.linalg.norm(a)


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """The rotation matrix of a scalar-first quaternion (normalised here), written out."""
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_rate(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """q̇ = ½ q ⊗ (0, w), w the body rate."""
    a, b = q[0], q[1:]
    return 0.5 * np.concatenate([[-b @ w], a * w + cross(b, w)])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross is an order of magnitude slower on single 3-vectors
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def rotation_vector(C: np.ndarray) -> np.ndarray:
    """The axis-angle vector of a rotation matrix, through its quaternion
    (Shepperd's choice of the largest component, so no angle loses precision)."""
    tr = C[0, 0] + C[1, 1] + C[2, 2]
    diag = (tr, C[0, 0], C[1, 1], C[2, 2])
    k = max(range(4), key=diag.__getitem__)  # the first of equals, as np.argmax
    if k == 0:
        w = 0.5 * np.sqrt(1 + tr)
        v = np.array([C[2, 1] - C[1, 2], C[0, 2] - C[2, 0], C[1, 0] - C[0, 1]]) / (4 * w)
    else:
        a = k - 1
        b, c = (a + 1) % 3, (a + 2) % 3
        v = np.zeros(3)
        v[a] = 0.5 * np.sqrt(1 + C[a, a] - C[b, b] - C[c, c])
        v[b] = (C[b, a] + C[a, b]) / (4 * v[a])
        v[c] = (C[c, a] + C[a, c]) / (4 * v[a])
        w = (C[c, b] - C[b, c]) / (4 * v[a])
    if w < 0:
        w, v = -w, -v
    n = np.sqrt(v @ v)
    if n < 1e-300:
        return np.zeros(3)
    return 2 * np.arctan2(n, w) * v / n


def rotation_matrix(th: np.ndarray) -> np.ndarray:
    """Rodrigues' formula."""
    a = np.sqrt(th @ th)
    K = np.array([[0, -th[2], th[1]], [th[2], 0, -th[0]], [-th[1], th[0], 0]])
    if a < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(a) / a * K + (1 - np.cos(a)) / a**2 * K @ K


class Reference:
    """s_ref, ṡ_ref, C_ref, ν_ref of :class:`independent.Prescribed` (its
    profile formulas, :func:`independent.blend`), without the accelerations."""

    def __init__(self, motion: ind.Prescribed):
        self.p = motion

    def at(self, t: float) -> dict:
        p = self.p
        f, f1, _ = ind.blend(p.translation, t / p.T)
        g, g1, _ = ind.blend(p.rotation, t / p.T)
        ds = p.sT - p.s0
        C = rotation_matrix(p.rotvec * g) @ p.C0
        return dict(s=p.s0 + ds * f, sdot=ds * f1 / p.T, C=C, nu=p.rotvec * g1 / p.T)


@dataclass
class BodyForce:
    """A control force of Eq. (44) in 3-D on ``body`` ("main" or "rendezvous"),
    everything in that body's axes."""

    lever_arm: np.ndarray
    direction: np.ndarray
    axis: np.ndarray
    k_attitude: float
    k_rate: float
    body: str = "main"


class Impedance:
    """Right-hand side of the 26 states, and the loads at a state."""

    def __init__(self, s: dict, motion: ind.Prescribed):
        self.M, self.I, self.m, self.i = s["M"], s["I"], s["m"], s["i"]
        self.Iinv, self.iinv = np.linalg.inv(self.I), np.linalg.inv(self.i)
        self.rho, self.g, self.C0 = s["rho"], np.asarray(s["g"], float), s["C0"]
        Cp = s["port_attitude"]
        k, c = np.asarray(s["stiffness"], float), np.asarray(s["damping"], float)
        self.Kt, self.Ct = Cp @ np.diag(k[:3]) @ Cp.T, Cp @ np.diag(c[:3]) @ Cp.T
        self.Kr, self.Cr = Cp @ np.diag(k[3:]) @ Cp.T, Cp @ np.diag(c[3:]) @ Cp.T
        self.Cp = Cp
        self.motion = Reference(motion)
        self.forces = [
            BodyForce(
                np.asarray(f.lever_arm, float),
                unit(f.direction),
                unit(f.axis),
                float(f.k_attitude),
                float(f.k_rate),
                getattr(f, "body", "main"),
            )
            for f in s["forces"]
        ]
        for f in self.forces:
            if f.body not in ("main", "rendezvous"):
                raise ValueError(f"force body {f.body!r}")
        self.on_M = any(f.body == "main" for f in self.forces)
        self.on_m = any(f.body == "rendezvous" for f in self.forces)

    def relative(self, y: np.ndarray) -> dict:
        """The relative state, main axes at t."""
        R, V, r, v = y[0:3], y[3:6], y[6:9], y[9:12]
        qM, Om, qm, om = y[12:16], y[16:19], y[19:23], y[23:26]
        AM, Am = quat_matrix(qM), quat_matrix(qm)
        C = AM.T @ Am
        q = AM.T @ (r - R)
        c = C @ self.rho  # port point from m's mass centre
        s = q + c
        w = C @ om  # m's rate in main axes
        # rates as seen in main axes
        qdot = AM.T @ (v - V) - cross(Om, q)
        sdot = qdot + cross(w - Om, c)
        return dict(AM=AM, Am=Am, C=C, q=q, s=s, qdot=qdot, sdot=sdot, nu=w - Om, Om=Om, om=om)

    def loads(self, t: float, y: np.ndarray) -> dict:
        st = self.relative(y)
        ref = self.motion.at(t)
        C = st["C"]
        theta = rotation_vector(ref["C"] @ C.T)
        F = self.Kt @ (ref["s"] - st["s"]) + self.Ct @ (ref["sdot"] - st["sdot"])
        N = self.Kr @ theta + self.Cr @ (ref["nu"] - st["nu"])
        # the attitudes of Eq. (44), only for a body with forces (the
        # right-hand side's costliest part after the impedance's own)
        th_M = rotation_vector(st["AM"]) if self.on_M else None
        th_m = rotation_vector(self.C0.T @ st["Am"]) if self.on_m else None
        # per force: magnitude vector in its body's axes, then main axes and the point
        control, points, forces_M, moment_M, forces_m, moment_m = [], [], [], [], [], []
        for f in self.forces:
            if f.body == "main":
                mag = -(f.k_attitude * th_M @ f.axis + f.k_rate * st["Om"] @ f.axis)
                fb = mag * f.direction
                control.append(fb)
                points.append(f.lever_arm)
                forces_M.append(fb)
                moment_M.append(cross(f.lever_arm, fb))
            else:
                mag = -(f.k_attitude * th_m @ f.axis + f.k_rate * st["om"] @ f.axis)
                fb = mag * f.direction
                control.append(C @ fb)
                points.append(st["q"] + C @ f.lever_arm)
                forces_m.append(fb)
                moment_m.append(cross(f.lever_arm, fb))
        z = np.zeros(3)
        return dict(
            st=st,
            ref=ref,
            F=F,
            N=N,
            theta=theta,
            control=np.array(control).reshape(len(control), 3),
            points=np.array(points).reshape(len(points), 3),
            fM=np.sum(forces_M, axis=0) if forces_M else z,  # main axes
            nM=np.sum(moment_M, axis=0) if moment_M else z,
            fm=np.sum(forces_m, axis=0) if forces_m else z,  # rendezvous axes
            nm=np.sum(moment_m, axis=0) if moment_m else z,
        )

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        L = self.loads(t, y)
        st, F, N = L["st"], L["F"], L["N"]
        AM, Am, C, Om, om = st["AM"], st["Am"], st["C"], st["Om"], st["om"]
        # on M: -F at p (s from M's centre), -N, its own control forces
        Vd = (AM @ (L["fM"] - F)) / self.M + self.g
        tau_M = -cross(st["s"], F) - N + L["nM"]
        Omd = self.Iinv @ (tau_M - cross(Om, self.I @ Om))
        # on m: F at p (C ρ from m's centre), N, its own control forces; m's axes
        Ft = C.T @ F
        vd = (Am @ L["fm"] + AM @ F) / self.m + self.g
        tau_m = cross(self.rho, Ft) + C.T @ N + L["nm"]
        omd = self.iinv @ (tau_m - cross(om, self.i @ om))
        return np.concatenate(
            [
                y[3:6],
                Vd,
                y[9:12],
                vd,
                quat_rate(y[12:16], Om),
                Omd,
                quat_rate(y[19:23], om),
                omd,
            ]
        )

    # ------------------------------------------------------------ invariants
    def momentum(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Linear momentum and angular momentum about the CMC, both in N."""
        R, V, r, v = y[0:3], y[3:6], y[6:9], y[9:12]
        AM, Am = quat_matrix(y[12:16]), quat_matrix(y[19:23])
        mt = self.M + self.m
        Rc, Vc = (self.M * R + self.m * r) / mt, (self.M * V + self.m * v) / mt
        H = (
            AM @ self.I @ y[16:19]
            + Am @ self.i @ y[23:26]
            + self.M * cross(R - Rc, V - Vc)
            + self.m * cross(r - Rc, v - Vc)
        )
        return self.M * V + self.m * v, H

    def energy(self, t: float, y: np.ndarray) -> float:
        """Kinetic energy plus the spring energy ½eᵀK_t e + ½θᵀK_rθ (e = s − s_ref).

        Conserved without damping, with a constant reference, when K_r is
        isotropic (then K_r θ is the gradient of ½θᵀK_rθ)."""
        st, ref = self.relative(y), self.motion.at(t)
        e = st["s"] - ref["s"]
        th = rotation_vector(ref["C"] @ st["C"].T)
        Om, om = y[16:19], y[23:26]
        V, v = y[3:6], y[9:12]
        kin = 0.5 * (self.M * V @ V + self.m * v @ v + Om @ self.I @ Om + om @ self.i @ om)
        return float(kin + 0.5 * e @ self.Kt @ e + 0.5 * th @ self.Kr @ th)


def motion_of(s: dict) -> ind.Prescribed:
    keys = ("T", "rho", "main_point", "sT", "C0", "CT", "translation", "rotation")
    return ind.Prescribed(*(s[k] for k in keys))


def contact_of(s: dict, motion: ind.Prescribed) -> dict:
    """The contact (Eqs. (1)-(10)) with the reference's rates at t = 0."""
    start = motion.at(0.0)
    return ind.solve_contact(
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


def initial_state(s: dict, contact: dict) -> np.ndarray:
    """R = 0, r = main_point − C0 ρ, q_M = 1, q_m of C0; the contact's rates."""
    C0 = s["C0"]
    x, y, z, w = Rotation.from_matrix(C0).as_quat()
    return np.concatenate(
        [
            np.zeros(3),
            contact["V0"],
            s["main_point"] - C0 @ s["rho"],
            contact["v0"],
            [1.0, 0.0, 0.0, 0.0],
            contact["Omega0"],
            [w, x, y, z],
            C0.T @ contact["omega0"],
        ]
    )


def simulate(
    s: dict,
    *,
    samples: int | None = None,
    rtol: float = 1e-12,
    atol: float = 1e-14,
    method: str = "DOP853",
    y0: np.ndarray | None = None,
) -> dict:
    """Contact, the impedance maneuver and the latch from :func:`from_scenario`'s dict.

    Everything the product's ``ManeuverResult`` reports is returned under the
    same name (main axes at t unless noted), plus the raw states ``y``
    (samples, 26), the ``contact`` and ``latch`` dicts, ``nfev`` and the
    :class:`Impedance` ``model``.  ``y0`` replaces the state after contact
    (the conservation tests start from a perturbed one).
    """
    motion = motion_of(s)
    model = Impedance(s, motion)
    c = contact_of(s, motion)
    if y0 is None:
        y0 = initial_state(s, c)
    n = samples or s.get("samples", 201)
    t = np.linspace(0.0, s["T"], n)
    sol = solve_ivp(model.rhs, (0.0, s["T"]), y0, method=method, t_eval=t, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(sol.message)
    Y = sol.y.T
    out = {k: [] for k in (
        "Omega", "attitude", "rotation_vector", "mechanism_force", "mechanism_torque",
        "control_force", "lever_arm", "q", "qdot_rel", "C", "nu", "port_position",
        "tracking_position", "tracking_angle", "omega", "VC", "Hc", "P",
    )}  # fmt: skip
    Cp = s["port_attitude"]
    for tk, yk in zip(t, Y, strict=True):
        L = model.loads(tk, yk)
        st = L["st"]
        qM = yk[12:16] / np.linalg.norm(yk[12:16])
        P, H = model.momentum(yk)
        row = {
            "Omega": yk[16:19],
            "attitude": qM,
            "rotation_vector": rotation_vector(st["AM"]),
            "mechanism_force": -L["F"],
            "mechanism_torque": -cross(st["s"], L["F"]) - L["N"],
            "control_force": L["control"],
            "lever_arm": L["points"],
            "q": st["q"],
            "qdot_rel": st["qdot"],
            "C": st["C"],
            "nu": st["nu"],
            "port_position": st["s"],
            "tracking_position": Cp.T @ (st["s"] - L["ref"]["s"]),
            "tracking_angle": Cp.T @ rotation_vector(st["C"] @ L["ref"]["C"].T),
            "omega": yk[23:26],
            "VC": P / (s["M"] + s["m"]),
            "Hc": H,
            "P": P,
        }
        for k, val in row.items():
            out[k].append(val)
    res = {k: np.array(val) for k, val in out.items()}
    yT = Y[-1]
    stT = model.relative(yT)
    AM = stT["AM"]
    latch = ind.solve_latch(
        s["M"],
        s["I"],
        s["m"],
        s["i"],
        stT["C"],
        stT["q"],
        AM.T @ yT[3:6],
        AM.T @ yT[9:12],
        yT[16:19],
        stT["C"] @ yT[23:26],
        s["latch_point"],
    )
    res.update(
        t=t,
        y=Y,
        contact=c,
        latch=latch,
        Omega_T=yT[16:19],
        VC_T=AM.T @ res["VC"][-1],
        V_T=AM.T @ yT[3:6],
        v_T=AM.T @ yT[9:12],
        nfev=sol.nfev,
        model=model,
    )
    return res


def from_scenario(d: dict) -> dict:
    """Plain parameters from a scenario dict of the runtime's schema, with
    ``[maneuver.mechanism]`` (stiffness, damping), ``[port].attitude`` and each
    force's ``body``."""
    s = ind.from_scenario(d)
    mv = d["maneuver"]
    mech = mv["mechanism"]
    s["stiffness"] = np.asarray(mech["stiffness"], float)
    s["damping"] = np.asarray(mech["damping"], float)
    att = (d.get("port") or {}).get("attitude")
    if isinstance(att, dict):
        att = Rotation.from_rotvec(unit(att["axis"]) * att["angle"]).as_matrix()
    s["port_attitude"] = np.eye(3) if att is None else np.asarray(att, float)
    s["forces"] = [
        BodyForce(
            np.asarray(f["lever_arm"], float),
            np.asarray(f["direction"], float),
            np.asarray(f["axis"], float),
            float(f.get("k_attitude", 0.0)),
            float(f.get("k_rate", 0.0)),
            f.get("body", "main"),
        )
        for f in mv.get("force", [])
    ]
    s["samples"] = int(mv.get("samples", 201))
    return s


def random_mechanism(
    rng: np.random.Generator, d: dict, *, omega_n=(0.3, 1.2), zeta=(0.2, 0.9)
) -> dict:
    """A random ``[maneuver.mechanism]`` and ``[port].attitude`` for scenario ``d``:
    stiffness from natural frequencies ``omega_n`` [rad/s] on m's mass and
    inertia scale, damping from the damping ratios ``zeta``."""
    m = float(d["rendezvous"]["mass"])
    j = float(np.trace(np.asarray(d["rendezvous"]["inertia"], float)) / 3)
    wn = rng.uniform(*omega_n, 6)
    z = rng.uniform(*zeta, 6)
    scale = np.array([m] * 3 + [j] * 3)
    k = scale * wn**2
    c = 2 * z * scale * wn
    return {
        "mechanism": {"stiffness": k.tolist(), "damping": c.tolist()},
        "port_attitude": ind.random_rotation(rng).tolist(),
    }


def random_force(rng: np.random.Generator, mass: float, body: str) -> dict:
    """A ``[[maneuver.force]]`` table on ``body`` with gains on the scale of ``mass``."""
    return {
        "body": body,
        "lever_arm": rng.uniform(-3, 3, 3).tolist(),
        "direction": rng.normal(size=3).tolist(),
        "axis": rng.normal(size=3).tolist(),
        "k_attitude": rng.uniform(0, 20) * mass / 1000,
        "k_rate": rng.uniform(0, 100) * mass / 1000,
    }


def random_case(
    rng: np.random.Generator,
    translation: str,
    rotation: str,
    *,
    main_forces: int = 1,
    rendezvous_forces: int = 1,
    gravity: bool = True,
    samples: int = 21,
    duration: tuple[float, float] = (5.0, 15.0),
    omega_n: tuple[float, float] = (0.3, 1.2),
    zeta: tuple[float, float] = (0.2, 0.9),
) -> dict:
    """A random 3-D impedance scenario (the runtime's schema, plain lists):
    :func:`independent.random_scenario` (random inertias obeying the triangle
    inequality, attitudes, port geometry) with ``main_forces`` control forces
    on M, ``rendezvous_forces`` on m, a random mechanism and port attitude."""
    d = ind.random_scenario(
        rng, translation, rotation, n_forces=main_forces, gravity=gravity, samples=samples
    )
    d["maneuver"]["duration"] = float(rng.uniform(*duration))
    m = float(d["rendezvous"]["mass"])
    d["maneuver"]["force"] += [random_force(rng, m, "rendezvous") for _ in range(rendezvous_forces)]
    mech = random_mechanism(rng, d, omega_n=omega_n, zeta=zeta)
    d["maneuver"]["mechanism"] = mech["mechanism"]
    d["port"] = {"attitude": mech["port_attitude"]}
    return d
