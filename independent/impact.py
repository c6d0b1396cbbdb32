"""An independent point impact: Stronge's energetic restitution with Coulomb friction.

Written for the tests and the benchmarks of the ``impact`` contact model from
the rigid-body momentum balances alone, sharing nothing with ``derive`` or
the runtime beyond the numbers:

- the two bodies are one 12-degree-of-freedom system with generalised velocity
  q = [V, Ω, v, ω] (main axes at contact) and block-diagonal mass matrix
  diag(M E, I, m E, C i Cᵀ); the velocity of m's contact point relative to M's
  is u = J q.  An impulse Π on m at the contact point (-Π on M) changes q by
  Δq = 𝕄⁻¹ Jᵀ Π, hence u by K Π with K = J 𝕄⁻¹ Jᵀ, formed numerically (no
  closed form of K);
- the impact is integrated in normal-impulse space P_n with scipy's stiff
  integrators (LSODA; Radau for a phase that starts stuck), rtol 1e-12, in the
  contact basis [t1, t2, n]: du/dP_n = K (n - μ ĝ), dΠ/dP_n = n - μ ĝ, with the
  *regularised* Coulomb law ĝ = u_t / √(|u_t|² + δ²), so stick, slip and slip
  reversal need no switching logic; the states carry the work of the normal
  impulse W = ∫ u_n dP_n and the friction dissipation μ ∫ u_t·ĝ dP_n;
- compression ends at the event u_n = 0 (W = W_c), and the impact at the event
  W = (1 - e²) W_c (Stronge's energetic coefficient of restitution e).

The regularisation leaves a residual creep |u_t| ~ δ |B⁻¹a| / μ while
sticking; it is resolved to ~δ/|u⁻| relative except where the friction cone is
marginal (|B⁻¹a| ≈ μ, :func:`cone_ratio`), where the creep grows as
δ / √(1 - ratio²).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

#: Default regularisation δ relative to |u⁻|.
DELTA = 1e-9
#: |u_t| / |u⁻| below which the contact counts as sticking (mode inference only).
STICK_THRESHOLD = 1e-6
#: scipy's stiff integrator (LSODA: Adams while slipping, BDF while sticking;
#: Radau when a phase starts stuck, see ``_integrate``).
METHOD = "LSODA"
#: Mode names, as in the runtime's ``modes``.
MODES = ("slip", "stick", "reversal")


def _skew(w) -> np.ndarray:
    w = np.asarray(w, dtype=float)
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _geometry(M, I, m, i, C, main_point, rendezvous_point):
    """The 12x12 mass matrix 𝕄 and the 3x12 contact Jacobian J (u = J q)."""
    C = np.asarray(C, dtype=float)
    r_M = np.asarray(main_point, dtype=float)  # C_M from M's mass centre
    r_m = C @ np.asarray(rendezvous_point, dtype=float)  # C_m from m's, main axes
    E = np.eye(3)
    mass = np.zeros((12, 12))
    mass[0:3, 0:3] = float(M) * E
    mass[3:6, 3:6] = np.asarray(I, dtype=float)
    mass[6:9, 6:9] = float(m) * E
    mass[9:12, 9:12] = C @ np.asarray(i, dtype=float) @ C.T
    # u = (v + ω x r_m) - (V + Ω x r_M) = -V + [r_M]x Ω + v - [r_m]x ω
    J = np.hstack([-E, _skew(r_M), E, -_skew(r_m)])
    return mass, J, r_M, r_m


def _state(U0, Lambda0, u0, lambda0) -> np.ndarray:
    return np.concatenate([np.asarray(x, dtype=float) for x in (U0, Lambda0, u0, lambda0)])


def collision_matrix(M, I, m, i, C, main_point, rendezvous_point) -> np.ndarray:
    """K = J 𝕄⁻¹ Jᵀ [1/kg]: u = u⁻ + K Π for an impulse Π on m at the contact point."""
    mass, J, _, _ = _geometry(M, I, m, i, C, main_point, rendezvous_point)
    K = J @ np.linalg.solve(mass, J.T)
    return 0.5 * (K + K.T)


def pre_contact_velocity(
    M, I, U0, Lambda0, m, i, C, u0, lambda0, main_point, rendezvous_point
) -> np.ndarray:
    """u⁻ = J q⁻: velocity of m's contact point relative to M's before impact [m/s]."""
    _, J, _, _ = _geometry(M, I, m, i, C, main_point, rendezvous_point)
    return J @ _state(U0, Lambda0, u0, lambda0)


def cone_ratio(K: np.ndarray, normal, friction: float) -> float:
    """|B⁻¹a| / μ (B = Tᵀ K T, a = Tᵀ K n, T a tangent basis): stick holds when ≤ 1.

    inf for μ = 0 (unless a = 0); the regularised law is inaccurate near 1.
    """
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    T = _tangent_basis(n)
    B, a = T.T @ K @ T, T.T @ K @ n
    x = np.linalg.norm(np.linalg.solve(B, a))
    if friction == 0:
        return math.inf if x > 0 else 0.0
    return float(x / friction)


def _tangent_basis(n: np.ndarray) -> np.ndarray:
    """3x2, orthonormal columns perpendicular to n."""
    k = int(np.argmin(np.abs(n)))
    t1 = np.cross(n, np.eye(3)[k])
    t1 /= np.linalg.norm(t1)
    return np.column_stack([t1, np.cross(n, t1)])


class _Rates:
    """Right-hand side and Jacobian in scaled units (u / |u⁻|, P / P0), components
    in the contact basis Q = [t1, t2, n]: y = [u_t1, u_t2, u_n, Π_t1, Π_t2, Π_n, W, W_f].

    u_t is a state of its own (not T u): while sticking it is ~δ, and projecting
    it out of u each step would bury it in the roundoff of u_n, which makes the
    stiff solver crawl.
    """

    def __init__(self, Kq: np.ndarray, mu: float, delta: float):
        self.Kq, self.mu, self.d2 = Kq, mu, delta * delta

    def rhs(self, _p, y):
        s = math.sqrt(y[0] * y[0] + y[1] * y[1] + self.d2)
        dPi = np.array([-self.mu * y[0] / s, -self.mu * y[1] / s, 1.0])
        slip = y[0] * y[0] + y[1] * y[1]
        return np.concatenate([self.Kq @ dPi, dPi, [y[2], self.mu * slip / s]])

    def jac(self, _p, y):
        s = math.sqrt(y[0] * y[0] + y[1] * y[1] + self.d2)
        ut = np.array([y[0], y[1], 0.0])
        G = np.diag([1.0 / s, 1.0 / s, 0.0]) - np.outer(ut, ut) / s**3  # d(u_t/s)/du
        Jm = np.zeros((8, 8))
        Jm[0:3, 0:3] = -self.mu * self.Kq @ G
        Jm[3:6, 0:3] = -self.mu * G
        Jm[6, 2] = 1.0
        Jm[7, 0:3] = self.mu * (2.0 / s - (ut @ ut) / s**3) * ut
        return Jm


def _integrate(rates, y0, events, span, rtol, atol, threshold):
    """solve_ivp from P = span[0] until a terminal event, extending the span as needed.

    LSODA, except from a stuck state (|u_t| in the stick band): started there,
    LSODA begins with its non-stiff method and can crawl at steps of ~δ before
    it switches, so Radau (stiff only) takes that start.
    """
    p0, length = span
    steps_p, steps_y, crossings = [], [], []
    for _ in range(80):
        stuck = math.hypot(y0[0], y0[1]) <= threshold
        sol = solve_ivp(
            rates.rhs,
            (p0, p0 + length),
            y0,
            method="Radau" if stuck else METHOD,
            jac=rates.jac,
            events=events,
            rtol=rtol,
            atol=atol,
        )
        if sol.status < 0:
            raise RuntimeError(f"impulse-space integration failed: {sol.message}")
        steps_p.append(sol.t)
        steps_y.append(sol.y)
        for k in range(1, len(events)):
            crossings += [(float(p), k) for p in sol.t_events[k]]
        if sol.status == 1 and len(sol.t_events[0]):
            end_p, end_y = float(sol.t_events[0][0]), sol.y_events[0][0]
            steps_p.append(np.array([end_p]))
            steps_y.append(end_y[:, None])
            return end_p, end_y, np.concatenate(steps_p), np.hstack(steps_y), crossings
        p0, y0, length = float(sol.t[-1]), sol.y[:, -1], 2.0 * length
    raise RuntimeError("impulse-space integration: the impact did not end")


def _modes(p, y, crossings, threshold) -> tuple[tuple[str, ...], tuple[float, ...]]:
    """slip / stick / reversal from where |u_t| enters and leaves the stick band,
    and the (scaled) normal impulse where each starts."""
    moving = math.hypot(y[0, 0], y[1, 0]) > threshold  # at the start
    seq, starts = ["slip" if moving else "stick"], [0.0]
    for q, kind in sorted(crossings):
        if kind == 1 and moving:  # |u_t| falls into the band
            moving = False
            seq.append("stick")
            starts.append(q)
        elif kind == 2 and not moving:  # |u_t| leaves it: slip resumes, reversed
            moving = True
            seq[-1] = "reversal"
    # a stick of no length at the very end of the impact is the slip just reaching 0
    if len(seq) > 1 and seq[-1] == "stick" and p[-1] - starts[-1] <= 1e-9 * p[-1]:
        seq.pop()
        starts.pop()
    return tuple(seq), tuple(starts)


def impact(
    M,
    I,
    U0,
    Lambda0,
    m,
    i,
    C,
    u0,
    lambda0,
    main_point,
    rendezvous_point,
    normal,
    restitution: float,
    friction: float,
    *,
    delta: float | None = None,
    rtol: float = 1e-12,
    atol: float = 1e-14,
) -> dict:
    """Stronge's energetic impact with regularised Coulomb friction, one case.

    ``delta`` [m/s] is the regularisation (default ``DELTA`` |u⁻| max(1, μ));
    μ must be finite (use a large μ, up to ~1e9, for a rough contact).  Returns the runtime's output
    names (all vectors in main axes at contact) plus ``K``, ``u_minus``,
    ``compression_work`` W_c [J], ``energy_loss_normal`` (1 - e²)|W_c| [J],
    ``energy_loss_work`` (the loss from the integrated works), ``modes`` and
    ``separating``.
    """
    e, mu = float(restitution), float(friction)
    if not (0.0 <= e <= 1.0) or not (0.0 <= mu < math.inf):
        raise ValueError(f"need 0 <= e <= 1 and finite mu >= 0, got e={e}, mu={mu}")
    mass, J, r_M, r_m = _geometry(M, I, m, i, C, main_point, rendezvous_point)
    K = collision_matrix(M, I, m, i, C, main_point, rendezvous_point)
    q_minus = _state(U0, Lambda0, u0, lambda0)
    u_minus = J @ q_minus
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    if not u_minus @ n < 0:
        raise ValueError(f"the contact points do not approach (u.n = {u_minus @ n:g})")

    # scales: |u⁻| for velocities, P0 = |u⁻| / nᵀKn for impulses
    us = float(np.linalg.norm(u_minus))
    kn = float(n @ K @ n)
    P0 = us / kn
    # the stiffness of the regularised law while sticking is ~μ|K| / δ: δ grows
    # with μ > 1 so that it stays within double precision (the creep while
    # sticking, ~δ|B⁻¹a| / μ, does not)
    d = DELTA * max(1.0, mu) if delta is None else float(delta) / us
    Q = np.column_stack([_tangent_basis(n), n])  # contact basis [t1, t2, n]
    rates = _Rates(Q.T @ K @ Q / kn, mu, d)
    thr = max(STICK_THRESHOLD, 100.0 * d)

    def into(_p, y):
        return math.hypot(y[0], y[1]) - thr

    def out_of(_p, y):
        return math.hypot(y[0], y[1]) - thr

    into.direction, out_of.direction = -1, 1

    def compressed(_p, y):
        return y[2]

    compressed.terminal, compressed.direction = True, 1
    y0 = np.concatenate([Q.T @ u_minus / us, np.zeros(5)])
    # |Π| <= |u⁺ - u⁻| / λmin(K) and u⁺ᵀK⁻¹u⁺ <= u⁻ᵀK⁻¹u⁻ (T never exceeds T⁻):
    # a span that holds the impact, so that the integration is not restarted
    lam = np.linalg.eigvalsh(rates.Kq)
    span = 1.5 * (1.0 + math.sqrt(lam[-1] / lam[0])) / lam[0]
    p_c, y_c, ps, ys, cross = _integrate(
        rates, y0, [compressed, into, out_of], (0.0, span), rtol, atol, thr
    )
    W_c = float(y_c[6])
    p_f, y_f = p_c, y_c
    if e > 0:

        def restituted(_p, y):
            return y[6] - (1.0 - e * e) * W_c

        restituted.terminal, restituted.direction = True, 1
        p_f, y_f, ps2, ys2, cross2 = _integrate(
            rates, y_c, [restituted, into, out_of], (p_c, span), rtol, atol, thr
        )
        ps, ys, cross = np.concatenate([ps, ps2]), np.hstack([ys, ys2]), cross + cross2

    Pi = Q @ y_f[3:6] * P0  # impulse on m, main axes
    q_plus = q_minus + np.linalg.solve(mass, J.T @ Pi)
    u_plus = J @ q_plus
    V0, Omega0, v0, omega0 = q_plus[0:3], q_plus[3:6], q_plus[6:9], q_plus[9:12]
    P_n = float(y_f[5]) * P0
    friction_impulse = -(Q[:, 0:2] @ y_f[3:5]) * P0  # on M, from the tangential states
    # ΔT = (q⁺ - q⁻)ᵀ 𝕄 (q⁺ + q⁻) / 2 = Π·(u⁺ + u⁻) / 2 (no cancellation of large T)
    loss = -0.5 * float(Pi @ (u_plus + u_minus))
    # H about the combined mass centre, after impact (conserved)
    Mf, mf = float(M), float(m)
    x_M, x_m = np.zeros(3), r_M - r_m  # mass centres, from M's
    x_c = (Mf * x_M + mf * x_m) / (Mf + mf)
    H0c = (
        mass[3:6, 3:6] @ Omega0
        + mass[9:12, 9:12] @ omega0
        + Mf * np.cross(x_M - x_c, V0)
        + mf * np.cross(x_m - x_c, v0)
    )
    scale_W = us * P0
    modes, starts = _modes(ps, ys, cross, thr)
    return {
        "V0": V0,
        "v0": v0,
        "Omega0": Omega0,
        "omega0": omega0,
        "impulse": -Pi,
        "torque": np.zeros(3),
        "energy_loss": loss,
        "H0c": H0c,
        "normal_impulse": P_n,
        "friction_impulse": friction_impulse,
        "separation_velocity": u_plus,
        "relative_velocity": u_plus,
        "relative_angular_velocity": omega0 - Omega0,
        "energy_loss_friction": float(y_f[7]) * scale_W,
        "energy_loss_normal": (1.0 - e * e) * abs(W_c) * scale_W,
        "energy_loss_work": (float(y_f[7]) - float(y_f[6])) * scale_W,
        "compression_work": W_c * scale_W,
        "integrated_velocity": Q @ y_f[0:3] * us,
        "modes": modes,
        "mode_impulses": tuple(q * P0 for q in starts),  # P_n where each mode starts
        "cone_ratio": cone_ratio(K, n, mu),
        "separating": bool(u_plus @ n > 0),
        "K": K,
        "u_minus": u_minus,
        "steps": int(ps.size),
    }


def impact_case(case: dict, **kwargs) -> dict:
    """:func:`impact` on a dict of the runtime's argument names (one case)."""
    return impact(*(case[k] for k in ARGUMENTS), **kwargs)


#: Argument order of :func:`impact` (the generated functions' common inputs first).
ARGUMENTS = (
    "M",
    "I",
    "U0",
    "Lambda0",
    "m",
    "i",
    "C",
    "u0",
    "lambda0",
    "main_point",
    "rendezvous_point",
    "normal",
    "restitution",
    "friction",
)


# ---------------------------------------------------------------- random cases
def _rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """n uniformly random proper rotations (QR of Gaussian matrices)."""
    q, r = np.linalg.qr(rng.standard_normal((n, 3, 3)))
    q = q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]
    q[np.linalg.det(q) < 0, :, 0] *= -1
    return q


def _inertias(rng: np.random.Generator, mass: np.ndarray, gyration: np.ndarray) -> np.ndarray:
    """Principal moments obeying the triangle inequality, in random axes."""
    n = mass.shape[0]
    a, b = rng.uniform(0.3, 1.0, (2, n))
    c = rng.uniform(np.abs(a - b) + 0.02, a + b - 0.02)
    moments = np.stack([a, b, c], axis=1) * (mass * gyration**2)[:, None]
    R = _rotations(rng, n)
    return np.einsum("nij,nj,nkj->nik", R, moments, R)


def random_impacts(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """n seeded random 3-D impacts, arrays with a leading axis n (runtime's names).

    Masses log-uniform in 10..1e4 kg, radii of gyration 0.3..3 m, random
    inertias and attitude, contact points about a body size from the mass
    centres, velocities ~0.5 m/s and rates ~0.05 rad/s.  The normal makes an
    angle θ with -u⁻, tan θ log-uniform in 0.01..10 (nearly head-on to
    grazing: stick, slip and reversal all occur), so u⁻·n < 0.  e and μ are
    uniform in [0, 1], with the end points 0 and 1 drawn 5 % of the time each.
    """
    M, m = 10 ** rng.uniform(1, 4, (2, n))
    gM, gm = 10 ** rng.uniform(-0.5, 0.5, (2, n))
    d = {
        "M": M,
        "I": _inertias(rng, M, gM),
        "U0": rng.normal(0, 0.5, (n, 3)),
        "Lambda0": rng.normal(0, 0.05, (n, 3)),
        "m": m,
        "i": _inertias(rng, m, gm),
        "C": _rotations(rng, n),
        "u0": rng.normal(0, 0.5, (n, 3)),
        "lambda0": rng.normal(0, 0.05, (n, 3)),
        "main_point": rng.normal(0, 1, (n, 3)) * gM[:, None],
        "rendezvous_point": rng.normal(0, 1, (n, 3)) * gm[:, None],
    }
    u = batch_pre_contact_velocity(d)
    uh = u / np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(uh, rng.normal(size=(n, 3)))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    theta = np.arctan(10 ** rng.uniform(-2, 1, n))
    d["normal"] = -uh * np.cos(theta)[:, None] + w * np.sin(theta)[:, None]

    def coefficient():
        x = rng.uniform(0, 1, n)
        pick = rng.uniform(0, 1, n)
        return np.where(pick < 0.05, 0.0, np.where(pick > 0.95, 1.0, x))

    d["restitution"], d["friction"] = coefficient(), coefficient()
    return d


def random_impact(rng: np.random.Generator) -> dict:
    """One case of :func:`random_impacts` (scalars and unbatched arrays)."""
    d = random_impacts(rng, 1)
    return {k: (float(a[0]) if a.ndim == 1 else a[0]) for k, a in d.items()}


def case(d: dict, k: int) -> dict:
    """Case k of a batch from :func:`random_impacts`."""
    return {key: (float(a[k]) if a.ndim == 1 else a[k]) for key, a in d.items()}


def batch_pre_contact_velocity(d: dict) -> np.ndarray:
    """u⁻ of a batch (N, 3): (v + ω x r_m) - (V + Ω x r_M)."""
    r_m = np.einsum("nij,nj->ni", d["C"], d["rendezvous_point"])
    return (d["u0"] + np.cross(d["lambda0"], r_m)) - (
        d["U0"] + np.cross(d["Lambda0"], d["main_point"])
    )
