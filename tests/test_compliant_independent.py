"""The compliant capture phase against its independent formulation (independent/compliant.py).

First the reference is held to the physics on its own, without the runtime:
e(zeta) of the clipped Kelvin-Voigt contact against the integrated
oscillator, a head-on sphere-plane bounce against the closed-form half-sine
(and its damped versions), and its own conservation laws.

Then ``docking.capture`` (the public API) on seeded random 3-D approaches
(random masses, inertias, attitudes and rates, probes off the mass centre,
plane and cone guides, friction on and off, damping given as c or as a
restitution): the same captures, the same episodes (probe, guide, start and
end within 1e-6 s, peak normal force within 1e-6 relative, impulse on M), the
same peak contact force, and the final states within 1e-7.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize, minimize_scalar

from independent import compliant as ic

#: The random cases compared with the runtime: (kind, seed) of
#: :func:`independent.compliant.random_case`, each 1-3 episodes, none at a
#: cone's rim, cheap to integrate; chosen for variety (friction on and off,
#: damping as c and as e, a capture, two probes on two guides).
CASES = (
    ("cone", 1),
    ("cone", 7),
    ("cone", 28),
    ("cone", 29),
    ("cone", 33),
    ("plane", 6),
    ("plane", 8),
    ("mixed", 5),
    ("mixed", 18),
)


def run_product(case: dict, **kwargs):
    """``docking.capture`` of a case of :func:`independent.compliant.random_case` 's form."""
    from docking import Vehicle, capture

    mn, rd = case["main"], case["rendezvous"]
    main = Vehicle(mn["mass"], mn["inertia"], mn["velocity"], mn["angular_velocity"], name="main")
    rdv = Vehicle(
        rd["mass"],
        rd["inertia"],
        rd["velocity"],
        rd["angular_velocity"],
        rd["attitude"],
        name="rendezvous",
    )
    opts = {k: case[k] for k in ("damping", "restitution") if k in case}
    opts.update(kwargs)
    return capture(
        main,
        rdv,
        position=case["position"],
        probes=case["probes"],
        guides=case["guides"],
        capture=case["capture"],
        stiffness=case["stiffness"],
        friction=case["friction"],
        friction_velocity=case["friction_velocity"],
        duration=case["duration"],
        **opts,
    )


def have_capture() -> bool:
    import docking

    try:
        docking.capture  # noqa: B018
    except AttributeError:
        return False
    return True


# ---------------------------------------------------------------- e(zeta)
def _oscillator_restitution(zeta: float) -> float:
    """delta'' + 2 zeta delta' + delta = 0 from (0, 1), integrated until the force
    delta + 2 zeta delta' (= -delta'') returns to 0: e = -delta'."""

    def rhs(_t, y):
        return [y[1], -2 * zeta * y[1] - y[0]]

    def force(_t, y):
        return y[0] + 2 * zeta * y[1]

    force.terminal, force.direction = True, -1
    sol = solve_ivp(rhs, (0, 50), [0.0, 1.0], method="DOP853", rtol=1e-13, atol=1e-15, events=force)
    return -float(sol.y_events[0][0][1])


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.3, 0.5, 1 / math.sqrt(2), 0.9, 1.0, 1.5, 4.0])
def test_restitution_closed_form_is_the_integrated_oscillator(zeta):
    e = ic.restitution(zeta)
    if zeta == 0:
        assert e == 1.0
        return
    assert e == pytest.approx(_oscillator_restitution(zeta), rel=1e-10)
    assert ic.damping_ratio(e) == pytest.approx(zeta, rel=1e-9)


def test_restitution_decreases_from_one_to_zero():
    z = np.linspace(0, 20, 400)
    e = np.array([ic.restitution(x) for x in z])
    assert e[0] == 1.0 and np.all(np.diff(e) < 0) and 0 < e[-1] < 0.01
    # continuous through the critical damping (both closed forms meet)
    assert ic.restitution(1 - 1e-7) == pytest.approx(math.exp(-2), rel=1e-6)
    assert ic.restitution(1 + 1e-7) == pytest.approx(math.exp(-2), rel=1e-6)
    for bad in (0.0, -0.1, 1.1):
        with pytest.raises(ValueError, match="restitution"):
            ic.damping_ratio(bad)


# ---------------------------------------------------------------- the cone's gap
@pytest.mark.parametrize("seed", range(8))
def test_cone_gap_is_the_distance_to_the_surface_and_its_normal_the_gradient(seed):
    """g + r of a point inside a funnel is its distance to the (infinite) cone
    surface, found here by brute force over the surface's generators; the
    normal is the gradient of g (central differences)."""
    rng = np.random.default_rng(seed)
    a = ic._unit(rng.normal(size=3))
    alpha = math.radians(rng.uniform(10, 80))
    G = ic.Guide("cone", rng.normal(size=3), a, alpha, 2.0)
    P = ic.Problem(
        1.0, np.eye(3), 1.0, np.eye(3), [(np.zeros(3), 0.05)], [G],
        np.zeros(3), 1.0, 1.0, 1.0, 0.0, None, 0.0, 1e-3,
    )  # fmt: skip
    t1 = np.cross(a, [1.0, 0.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(a, t1)
    x = rng.uniform(0.1, 1.5)
    phi = rng.uniform(0, 2 * math.pi)
    rho = rng.uniform(0, 0.95) * x * math.tan(alpha)
    c = G.point + x * a + rho * (math.cos(phi) * t1 + math.sin(phi) * t2)

    def gap(c):
        y = np.zeros(ic.NBODY + 3)
        y[ic.QM_] = y[ic.qm_] = [1, 0, 0, 0]
        y[ic.r_] = c
        return ic.Kinematics(P, y).pair(P, 0, 0)

    def distance(s, psi):
        """|c - the surface point at slant s on the generator at angle psi|."""
        u = np.multiply.outer(np.cos(psi), t1) + np.multiply.outer(np.sin(psi), t2)
        axial = np.multiply.outer(s * math.cos(alpha), a)
        return np.linalg.norm(c - (G.point + axial + (s * math.sin(alpha))[..., None] * u), axis=-1)

    d = gap(c)
    S, PSI = np.meshgrid(np.linspace(0, 4, 401), np.linspace(0, 2 * math.pi, 361))
    k = np.unravel_index(np.argmin(distance(S, PSI)), S.shape)
    res = minimize(
        lambda q: float(distance(np.array(q[0]), np.array(q[1]))),
        [S[k], PSI[k]],
        method="Nelder-Mead",
        options={"xatol": 1e-12, "fatol": 1e-14},
    )
    assert res.fun == pytest.approx(d["g"] + 0.05, rel=1e-8)
    h = 1e-6
    grad = [(gap(c + h * e)["g"] - gap(c - h * e)["g"]) / (2 * h) for e in np.eye(3)]
    assert np.allclose(grad, d["n"], atol=1e-8)
    assert d["x"] == pytest.approx(x, rel=1e-12)


# ---------------------------------------------------------------- head-on bounce
M_, m_ = 2.0e4, 7.0e3
MU = M_ * m_ / (M_ + m_)
K_ = 2.0e5
V_IN = 0.1


def head_on(zeta: float, **kwargs) -> dict:
    """m's probe (on the line of both mass centres) onto a plane of M, 0.1 m away,
    closing at 0.1 m/s: a one-dimensional oscillator of the reduced mass."""
    return ic.capture(
        M_,
        np.diag([1e5, 2e5, 2.5e5]),
        [0, 0, 0],
        [0, 0, 0],
        m_,
        np.diag([2e4, 3e4, 4e4]),
        np.eye(3),
        [-V_IN, 0, 0],
        [0, 0, 0],
        [7.2, 0, 0],
        [{"center": [-2, 0, 0], "radius": 0.1}],
        [{"shape": "plane", "point": [5, 0, 0], "axis": [1, 0, 0]}],
        {"point": [0, 50, 0], "radius": 0.01, "max_speed": 0.01},
        stiffness=K_,
        damping=2 * zeta * math.sqrt(K_ * MU),
        duration=4.0,
        **kwargs,
    )


def test_undamped_head_on_bounce_is_the_half_sine():
    out = head_on(0.0)
    w = math.sqrt(K_ / MU)
    (ep,) = out["episodes"]
    assert ep["start"] == pytest.approx(1.0, abs=1e-12)
    assert ep["end"] - ep["start"] == pytest.approx(math.pi / w, rel=1e-10)
    assert ep["peak_normal_force"] == pytest.approx(V_IN * math.sqrt(K_ * MU), rel=1e-10)
    assert out["peak_contact_force"] == pytest.approx(ep["peak_normal_force"], rel=1e-12)
    assert np.allclose(
        ep["impulse_on_main"], [-2 * MU * V_IN, 0, 0], rtol=0, atol=1e-10 * MU * V_IN
    )
    f = out["final"]
    assert np.allclose(f["rendezvous_velocity"] - f["main_velocity"], [V_IN, 0, 0], atol=1e-12)
    assert np.allclose(f["main_angular_velocity"], 0, atol=1e-15)
    assert not out["captured"] and math.isnan(out["t_capture"]) and out["t_end"] == 4.0


def _damped(zeta: float):
    """delta(t), delta'(t) [m, m/s] of the head-on contact in closed form (zeta != 1)."""
    w = math.sqrt(K_ / MU)
    q = np.sqrt(complex(zeta * zeta - 1))
    s1, s2 = w * (-zeta + q), w * (-zeta - q)

    def delta(t):
        return (V_IN * (np.exp(s1 * t) - np.exp(s2 * t)) / (s1 - s2)).real

    def rate(t):
        return (V_IN * (s1 * np.exp(s1 * t) - s2 * np.exp(s2 * t)) / (s1 - s2)).real

    return delta, rate


@pytest.mark.parametrize("zeta", [0.3, 0.8, 2.0])
def test_damped_head_on_bounce_is_the_closed_form(zeta):
    out = head_on(zeta)
    (ep,) = out["episodes"]
    c = 2 * zeta * math.sqrt(K_ * MU)
    delta, rate = _damped(zeta)

    def force(t):
        return K_ * delta(t) + c * rate(t)

    # the force returns to 0 (the first root after the start), then free flight back to g = 0
    w = math.sqrt(K_ / MU)
    grid = np.linspace(1e-9, 10 / w, 20001)
    k = int(np.argmax(force(grid) < 0))
    ts = brentq(force, grid[k - 1], grid[k], xtol=1e-15)
    e = -rate(ts) / V_IN
    assert e == pytest.approx(ic.restitution(zeta), rel=1e-9)
    assert ep["end"] - ep["start"] == pytest.approx(ts + delta(ts) / (e * V_IN), rel=1e-9)
    peak = -minimize_scalar(lambda t: -force(t), bounds=(0, ts), method="bounded").fun
    assert ep["peak_normal_force"] == pytest.approx(max(peak, c * V_IN), rel=1e-8)
    assert np.allclose(
        ep["impulse_on_main"], [-(1 + e) * MU * V_IN, 0, 0], rtol=0, atol=1e-9 * MU * V_IN
    )
    f = out["final"]
    assert f["rendezvous_velocity"][0] - f["main_velocity"][0] == pytest.approx(e * V_IN, rel=1e-9)


# ---------------------------------------------------------------- its own conservation
def _scales(case, state) -> tuple[float, float]:
    """Sums of the magnitudes of the terms of P and of H about 0 (the relative scale)."""
    M, m = case["main"]["mass"], case["rendezvous"]["mass"]
    sP = M * np.linalg.norm(state["main_velocity"]) + m * np.linalg.norm(
        state["rendezvous_velocity"]
    )
    sH = np.linalg.norm(np.asarray(case["main"]["inertia"]) @ state["main_angular_velocity"])
    sH += np.linalg.norm(
        np.asarray(case["rendezvous"]["inertia"]) @ state["rendezvous_angular_velocity"]
    )
    sH += (
        m
        * np.linalg.norm(state["rendezvous_position"])
        * np.linalg.norm(state["rendezvous_velocity"])
    )
    return float(sP), float(sH)


def _energies(out: dict, case: dict, n: int = 400) -> np.ndarray:
    model = out["model"]
    ts = np.linspace(0, out["t_end"], n)
    ts = np.union1d(ts, [t for t, _, _ in out["log"]])
    return np.array([sum(ic.energy(case, ic.state_dict(ic.state_at(model, t)))) for t in ts])


def test_reference_conserves_momentum_and_dissipates_energy():
    case = ic.random_case(np.random.default_rng(6), "cone")
    assert case["friction"] > 0
    # its capture sphere off the path: captured in the first bump, the case has
    # one episode (the runtime too); without it the probe bumps on
    case["capture"]["point"] = [100.0, 0.0, 0.0]
    out = ic.capture_case(case, samples=11)
    assert len(out["episodes"]) >= 2
    y0, yT = ic.initial_state(case), out["final"]
    point = np.random.default_rng(1).normal(0, 10, 3)
    sP, sH = _scales(case, y0)
    (P0, H0), (P1, H1) = ic.momenta(case, y0, point), ic.momenta(case, yT, point)
    assert np.linalg.norm(P1 - P0) <= 1e-11 * sP
    assert np.linalg.norm(H1 - H0) <= 1e-10 * (sH + np.linalg.norm(point) * sP)
    E = _energies(out, case)
    assert np.all(np.diff(E) <= 1e-11 * E[0])
    assert E[-1] < E[0] * (1 - 1e-4)  # it does dissipate


def test_reference_conserves_energy_without_damping_and_friction():
    case = ic.random_case(np.random.default_rng(0), "cone")  # four bumps
    case.pop("restitution", None)
    case.update(damping=0.0, friction=0.0)
    out = ic.capture_case(case, samples=11)
    assert len(out["episodes"]) >= 2
    E = _energies(out, case)
    assert np.max(np.abs(E - E[0])) <= 1e-10 * E[0]


# ---------------------------------------------------------------- the runtime against it
@pytest.fixture(scope="module")
def pairs():
    if not have_capture():
        pytest.skip("docking.capture is not in this build")
    out = []
    for kind, seed in CASES:
        case = ic.random_case(np.random.default_rng(seed), kind)
        out.append((kind, seed, case, ic.capture_case(case), run_product(case)))
    return out


def test_the_cases_are_what_they_say(pairs):
    """1-3 episodes each, none starting or ending at a cone's rim; both damping
    inputs, friction on and off, a capture and an escape, both guide shapes."""
    kinds = set()
    for _kind, _seed, case, ref, _ in pairs:
        assert 1 <= len(ref["episodes"]) <= 3
        assert not any(ep["edge"] for ep in ref["episodes"])
        kinds |= {g["shape"] for g in case["guides"]}
    assert kinds == {"plane", "cone"}
    assert {("restitution" in c) for _, _, c, _, _ in pairs} == {True, False}
    assert {c["friction"] > 0 for _, _, c, _, _ in pairs} == {True, False}
    assert {r["captured"] for _, _, _, r, _ in pairs} == {True, False}
    assert any(len({(e["probe"], e["guide"]) for e in r["episodes"]}) > 1 for *_, r, _ in pairs)


def _close_time(a: float, b: float, tol: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= tol


@pytest.mark.parametrize("index", range(len(CASES)))
def test_capture_agrees_with_the_independent_formulation(pairs, index):
    kind, seed, case, ref, res = pairs[index]
    where = f"{kind} seed {seed}"
    assert res.captured == ref["captured"], where
    assert _close_time(res.t_capture, ref["t_capture"], 1e-6), where
    assert res.t_end == pytest.approx(ref["t_end"], abs=1e-6), where
    assert res.bumps == len(ref["episodes"]) == len(res.episodes), where
    for ep, er in zip(res.episodes, ref["episodes"], strict=True):
        assert (ep.probe, ep.guide) == (er["probe"], er["guide"]), where
        assert abs(ep.start - er["start"]) <= 1e-6, (where, ep.start, er["start"])
        assert _close_time(ep.end, er["end"], 1e-6), (where, ep.end, er["end"])
        assert ep.peak_normal_force == pytest.approx(er["peak_normal_force"], rel=1e-6), where
        imp = np.asarray(er["impulse_on_main"])
        assert np.linalg.norm(np.asarray(ep.impulse_on_main) - imp) <= 1e-6 * np.linalg.norm(imp)
    assert res.peak_contact_force == pytest.approx(ref["peak_contact_force"], rel=1e-6), where
    # final states: 1e-7 relative to each vector's size (with a floor of the case's scale)
    floors = {"position": 1.0, "velocity": 1e-2, "attitude": 1.0, "angular_velocity": 1e-3}
    for key, mine in ref["final"].items():
        theirs = np.asarray(res.final[key], float)
        floor = floors[key.split("_", 1)[1]]
        tol = 1e-7 * max(np.linalg.norm(mine), floor)
        assert np.max(np.abs(theirs - mine)) <= tol, (where, key, theirs - mine)


def _histories_agree(pairs, index):
    kind, seed, case, ref, res = pairs[index]
    t = np.asarray(res.time, float)
    assert t[0] == 0 and t[-1] == pytest.approx(res.t_end, abs=1e-9) and np.all(np.diff(t) >= 0)
    mine = ic.histories(ref["model"], t)
    assert np.allclose(res.probe_centers, mine["probe_centers"], rtol=0, atol=1e-7)
    assert np.allclose(res.main_angular_velocity, mine["main_angular_velocity"], rtol=0, atol=1e-9)
    # away from the switching instants, where the two sides may take either mode
    switches = np.array([s for s, _, _ in ref["log"]])
    away = np.min(np.abs(t[:, None] - switches[None, :]), axis=1) > 1e-6
    force = ref["peak_contact_force"]
    d = np.asarray(res.contact_force) - mine["contact_force"]
    assert np.max(np.abs(d[away])) <= 1e-6 * force
    arm = max(np.linalg.norm(p["center"]) for p in case["probes"]) + np.linalg.norm(
        case["position"]
    )
    d = np.asarray(res.contact_moment) - mine["contact_moment"]
    assert np.max(np.abs(d[away])) <= 1e-6 * force * arm


def test_histories_agree_at_the_runtimes_samples(pairs):
    """The probe centres, the contact force and moment on M and M's rate at the
    runtime's own sample times (the reference's dense output there): two probes,
    two guides, damping given as c."""
    assert CASES[7] == ("mixed", 5)
    _histories_agree(pairs, 7)


def test_histories_agree_when_each_episode_has_its_own_damping(pairs):
    """As above with restitution = e: c = 2 zeta(e) sqrt(k m_eff) differs from
    episode to episode (m_eff at each onset), three episodes here."""
    assert CASES[3] == ("cone", 29)
    _histories_agree(pairs, 3)


# ---------------------------------------------------------------- the capture decision
def test_a_pass_through_the_capture_sphere_in_free_flight_is_captured_at_the_entry():
    """m drifts at 0.02 m/s (below the capture speed 0.05 m/s) straight through
    the capture sphere, 3 m away, with no guide in reach: captured when the probe
    centre enters the sphere, t = (3 - 0.05) / 0.02 s.  The motion is linear, so
    DOP853's free-flight steps grow far longer than the 5 s spent inside: both
    sign changes of the distance function fall in one step, which reports none."""
    out = ic.capture(
        M_, np.diag([1e5, 2e5, 2.5e5]), [0, 0, 0], [0, 0, 0],
        m_, np.diag([2e4, 3e4, 4e4]), np.eye(3), [0, -0.02, 0], [0, 0, 0], [7.2, 0, 0],
        [{"center": [-2, 0, 0], "radius": 0.1}],
        [{"shape": "plane", "point": [-5, 0, 0], "axis": [1, 0, 0]}],
        {"point": [5.2, -3.0, 0.0], "radius": 0.05, "max_speed": 0.05},
        stiffness=K_, damping=0.0, duration=400.0, samples=2,
    )  # fmt: skip
    assert out["captured"] and out["bumps"] == 0
    assert out["t_capture"] == pytest.approx((3.0 - 0.05) / 0.02, abs=1e-9)
    assert [kind for _, kind, _ in out["log"]] == ["dist"]


def _perturbed_drogue(key: str, d: float):
    """The built-in probe-drogue with contact.stiffness or rendezvous.mass moved by
    d: (the reference's capture, the runtime's), from the scenario's numbers."""
    from docking import Vehicle, capture
    from docking.io.scenario import builtin

    sc = builtin("probe-drogue")
    kw = sc.capture_arguments()
    M, m = sc.main, sc.rendezvous
    mass = float(m.mass) + (d if key == "rendezvous.mass" else 0.0)
    if key == "contact.stiffness":
        kw["stiffness"] = float(kw["stiffness"]) + d
    ref = ic.capture(
        M.mass, M.inertia, M.velocity, M.angular_velocity,
        mass, m.inertia, m.attitude, m.velocity, m.angular_velocity,
        kw["position"], kw["probes"], kw["guides"], kw["capture"],
        stiffness=kw["stiffness"], damping=kw["damping"], restitution=kw["restitution"],
        friction=kw["friction"], friction_velocity=kw["friction_velocity"],
        duration=kw["duration"], samples=2,
    )  # fmt: skip
    rdv = Vehicle(mass, m.inertia, m.velocity, m.angular_velocity, m.attitude, name="rendezvous")
    return ref, capture(M, rdv, **kw)


@pytest.mark.parametrize(("key", "d"), [("contact.stiffness", -200.0), ("rendezvous.mass", 7.0)])
def test_the_perturbed_probe_drogue_captures_as_the_runtime_does(key, d):
    """Regression: with k - 200 N/m or m + 7 kg the free-flight step after the
    second bump carried the probe from outside the capture sphere to the third
    contact, inside it; the entry was never reported, the reference missed the
    capture at the speed crossing and escaped after 6 bumps.  Now the same
    capture, instant and bumps as the runtime."""
    if not have_capture():
        pytest.skip("docking.capture is not in this build")
    ref, res = _perturbed_drogue(key, d)
    assert ref["captured"] and res.captured, (key, d)
    assert abs(ref["t_capture"] - res.t_capture) <= 1e-6, (key, d, ref["t_capture"], res.t_capture)
    assert ref["bumps"] == res.bumps == 3, (key, d)
    assert [k for _, k, _ in ref["log"]].count("dist") == 1  # entered once, never left
