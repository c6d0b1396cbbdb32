"""Port loads, peaks, limits and margins, CSV, self-describing JSON, round-off
(docking.report) and the rough edges of issue 15."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

import docking
import independent as ind
from docking.io import report
from docking.io.cli import main
from docking.io.scenario import Scenario, builtin, builtin_dict, builtin_path
from docking.model.rotations import axis_angle_matrix
from docking.phases.simulate import simulate


def _rel(a, b, scale=None):
    a, b = np.asarray(a, float), np.asarray(b, float)
    s = float(np.max(np.abs(b))) if scale is None else scale
    return float(np.max(np.abs(a - b)) / max(s, 1e-300))


def _write(tmp_path, d, name="case"):
    import tomli_w

    p = tmp_path / f"{name}.toml"
    p.write_bytes(tomli_w.dumps(d).encode())
    return p


# ------------------------------------------------------------------ port loads
def test_port_loads_are_the_transform_of_the_mechanism_loads_for_a_rotated_offset_port():
    d = builtin_dict("paper-example-2")
    C_p = axis_angle_matrix([0.3, -0.5, 0.8], 0.7)
    r_p = np.array([1.3, -0.4, 0.25])
    d["port"] = {"point": r_p.tolist(), "attitude": C_p.tolist()}
    res = simulate(Scenario.from_dict(d))
    out = res.to_dict()
    m = res.maneuver
    f_p, n_p = np.array(out["maneuver"]["port_force"]), np.array(out["maneuver"]["port_moment"])
    f, n = m.mechanism_force, m.mechanism_torque
    assert np.max(np.linalg.norm(f, axis=1)) > 0.1  # a loaded maneuver
    # Back to main axes about M's mass centre: f = C_p f_p, n = C_p n_p + r_p x f.
    fs = np.max(np.abs(f))
    assert _rel(f_p @ C_p.T, f, fs) < 1e-12
    assert _rel(n_p @ C_p.T + np.cross(r_p, f_p @ C_p.T), n, np.max(np.abs(n)) + fs) < 1e-12
    # Contact: the angular impulse about the interface point is I(Ω0 - Λ0) - r_p x I_c (Eq. 10)
    # and the impulse is M (V0 - U0) (Eq. 9), both in port axes.
    c, sc = res.contact, res.scenario
    I_c = float(sc.main.mass) * (c.V0 - sc.main.velocity)
    ang = sc.main.inertia @ (c.Omega0 - sc.main.angular_velocity) - np.cross(r_p, I_c)
    assert _rel(C_p @ out["contact"]["port_impulse"], I_c) < 1e-12
    assert _rel(C_p @ out["contact"]["port_torque"], ang) < 1e-12
    # Latch likewise (Eqs. 31-32): M (U_T - V_T) and I (Ω_T^c - Ω_T) - r_p x I_L.
    la = res.latch
    I_L = float(sc.main.mass) * (la.U_T - la.V_T)
    ang = sc.main.inertia @ (la.OmegaC_T - m.Omega_T) - np.cross(r_p, I_L)
    assert _rel(C_p @ out["latch"]["port_impulse"], I_L) < 1e-12
    assert _rel(C_p @ out["latch"]["port_torque"], ang) < 1e-12
    # Peaks are the maxima of the magnitudes over the samples.
    pk = out["peaks"]
    mag = np.linalg.norm(n_p, axis=1)
    k = int(np.argmax(mag))
    assert pk["port_moment"] == {"value": float(mag[k]), "t": float(m.t[k])}
    assert pk["latch_impulse"]["t"] == m.t[-1] and pk["contact_impulse"]["t"] == 0.0


# ------------------------------------------------------------------ limits
def test_limit_at_half_the_peak_exits_3_naming_it_and_twice_the_peak_exits_0(tmp_path, capsys):
    d = builtin_dict("paper-example-1")
    peak = simulate("paper-example-1").to_dict()["peaks"]
    d["limits"] = {"port_force": 0.5 * peak["port_force"]["value"]}
    path = _write(tmp_path, d, "half")
    assert main(["run", str(path)]) == 3
    err = capsys.readouterr().err
    assert "port_force" in err and "margin -0.5" in err
    assert "Traceback" not in err

    d["limits"] = {
        "port_force": 2 * peak["port_force"]["value"],
        "latch_impulse": 2 * peak["latch_impulse"]["value"],
    }
    path = _write(tmp_path, d, "twice")
    out = tmp_path / "out.json"
    assert main(["run", str(path), "--json", str(out)]) == 0
    lim = json.loads(out.read_text())["limits"]
    assert set(lim) == {"port_force", "latch_impulse"}
    for r in lim.values():
        assert r["margin"] == pytest.approx(1.0, abs=1e-15)
    text = capsys.readouterr().out
    assert re.search(r"port_force\s+N\s+\S+\s+\S+\s+\S+\s+1\b", text)


def test_limits_are_validated(tmp_path):
    d = builtin_dict("paper-example-1")
    d["limits"] = {"port_forse": 1.0, "latch_impulse": -2.0}
    fields = {e.field for e in Scenario.validate(d)}
    assert fields == {"limits.port_forse", "limits.latch_impulse"}
    d = {k: builtin_dict("paper-example-1")[k] for k in ("main", "rendezvous", "contact")}
    d["limits"] = {"latch_impulse": 1.0}
    assert [e.field for e in Scenario.validate(d)] == ["limits.latch_impulse"]


def test_wilson_interval_covers_and_matches_its_definition():
    lo, hi = report.wilson(0, 100)
    assert lo == 0.0 and 0.03 < hi < 0.04  # the "rule of three" region
    # Wilson's interval is where |p̂ - p| = z sqrt(p(1-p)/n).
    z, k, n = 1.959963984540054, 7, 40
    for p in report.wilson(k, n):
        assert abs(k / n - p) == pytest.approx(z * math.sqrt(p * (1 - p) / n), rel=1e-12)


# ------------------------------------------------------------------ CSV and JSON
def test_csv_has_one_row_per_sample_and_a_header_with_units(tmp_path):
    assert main(["run", "paper-example-2", "--csv", str(tmp_path)]) == 0
    path = tmp_path / "paper-example-2-maneuver.csv"
    rows = list(csv.reader(path.open()))
    res = simulate("paper-example-2")
    head, body = rows[0], np.array(rows[1:], dtype=float)
    assert head[:4] == ["t [s]", "Omega_1 [rad/s]", "Omega_2 [rad/s]", "Omega_3 [rad/s]"]
    assert all(h.endswith("]") and " [" in h for h in head)
    assert body.shape == (len(res.maneuver.t), len(head))
    assert np.array_equal(body[:, 0], res.maneuver.t)
    j = head.index("port_moment_3 [N m]")
    assert np.array_equal(body[:, j], np.array(res.to_dict()["maneuver"]["port_moment"])[:, 2])


@pytest.mark.parametrize("name", ["idss-3d", "torque-free-capture"])
def test_json_round_trips_through_meta_scenario(name):
    out = simulate(name).to_dict()
    meta = out["meta"]
    assert meta["version"] == docking.__version__ and meta["name"] == name
    again = simulate(Scenario.from_dict(json.loads(json.dumps(meta["scenario"])), name=name))
    assert again.to_dict() == out


# ------------------------------------------------------------------ round-off
def test_roundoff_prints_as_zero_and_the_json_keeps_it(capsys):
    # The latch carries no load: I_L is round-off (idss-3d's is exactly 0, its
    # minimum-jerk rates being closed-form; torque-free-capture's from-contact
    # profile is differentiated by AD, so round-off remains).
    res = simulate("torque-free-capture")
    raw = np.asarray(res.to_dict()["latch"]["impulse"])
    assert 0 < np.linalg.norm(raw) < 1e-9 * np.linalg.norm(res.contact.impulse)
    assert main(["run", "torque-free-capture"]) == 0
    text = capsys.readouterr().out
    assert re.search(r"latch impulse on M, I_L\s+N s\s+\[ 0,  0,  0\]", text)
    assert "e-1" not in text  # no 1e-14-sized numbers anywhere


# ------------------------------------------- torque-free contact, then a maneuver
def test_torque_free_capture_contact_satisfies_the_appendix_equations():
    res = simulate("torque-free-capture")
    sc, c = res.scenario, res.contact
    M, m = float(sc.main.mass), float(sc.rendezvous.mass)
    C0 = sc.rendezvous.attitude
    P, p = -sc.contact.main_point, -C0 @ sc.contact.rendezvous_point
    iM = C0 @ sc.rendezvous.inertia @ C0.T
    Ic = np.asarray(c.impulse)
    s = np.linalg.norm(Ic)
    assert np.max(np.abs(c.torque)) == 0.0  # τ_c = 0
    assert _rel(M * (c.V0 - sc.main.velocity), Ic, s) < 1e-12  # Eq. (9)
    assert _rel(m * (c.v0 - sc.rendezvous.velocity), -Ic, s) < 1e-12
    L = s * np.linalg.norm(P)
    assert _rel(sc.main.inertia @ (c.Omega0 - sc.main.angular_velocity), np.cross(Ic, P), L) < 1e-12
    assert _rel(iM @ (c.omega0 - sc.rendezvous.angular_velocity), np.cross(p, Ic), L) < 1e-12
    # Eq. (3): the contact points separate at the prescribed q̇_c ...
    qdot_c = (c.v0 + np.cross(p, c.omega0)) - (c.V0 + np.cross(P, c.Omega0))
    assert _rel(qdot_c, sc.contact.relative_velocity) < 1e-12
    # ... and the maneuver starts from the contact's rates: ṡ(0+) = q̇_c, ν(0+) = ω0 - Ω0.
    start = sc.motion().at_start()
    assert _rel(start["sdot"], sc.contact.relative_velocity) < 1e-12
    assert _rel(start["nu"], c.omega0 - c.Omega0) < 1e-12
    assert np.linalg.norm(c.omega0 - c.Omega0) > 1e-3  # a real relative rate, not zero
    end = sc.motion().at(sc.maneuver.duration)  # ends at rest, where the latch says
    assert np.max(np.abs(end["sdot"])) < 1e-15 and np.max(np.abs(end["nu"])) < 1e-15
    assert _rel(end["C"], sc.latch.relative_attitude) < 1e-12


class _FromContact(ind.Prescribed):
    """The from-contact profiles in closed form (scipy rotations), independent of AD."""

    sdot0 = np.zeros(3)
    nu0 = np.zeros(3)

    def at(self, t):
        T, tau = self.T, t / self.T
        f, f1, f2 = ind.blend("minimum-jerk", tau)
        h, h1, h2 = t * (1 - tau) ** 2, (1 - tau) * (1 - 3 * tau), (6 * tau - 4) / T
        ds = self.sT - self.s0
        s = self.s0 + ds * f + self.sdot0 * h
        sd = ds * f1 / T + self.sdot0 * h1
        sdd = ds * f2 / T**2 + self.sdot0 * h2
        from scipy.spatial.transform import Rotation

        R1 = Rotation.from_rotvec(self.rotvec * f).as_matrix()
        R2 = Rotation.from_rotvec(self.nu0 * h).as_matrix()
        C = R1 @ R2 @ self.C0
        w1, w1d = self.rotvec * f1 / T, self.rotvec * f2 / T**2
        w2, w2d = R1 @ (self.nu0 * h1), R1 @ (self.nu0 * h2)
        nu = w1 + w2
        nud = w1d + np.cross(w1, w2) + w2d
        c = C @ self.rho
        q = s - c
        qd = sd - np.cross(nu, c)
        qdd = sdd - np.cross(nud, c) - np.cross(nu, np.cross(nu, c))
        return dict(s=s, sdot=sd, C=C, nu=nu, nudot=nud, q=q, qdot=qd, qddot=qdd)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_from_contact_profiles_match_their_closed_form(seed):
    from docking.phases.profiles import motion

    rng = np.random.default_rng(seed)
    C0 = ind.random_rotation(rng)
    CT = ind.random_rotation(rng, 2.5) @ C0
    s0 = rng.uniform(-3, 3, 3)
    kw = dict(
        duration=rng.uniform(2, 50),
        rendezvous_point=rng.uniform(-2, 2, 3),
        main_point=s0,
        attitude=C0,
        translation="from-contact",
        rotation="from-contact",
        port_position=s0 + rng.uniform(-1, 1, 3),
        relative_attitude=CT,
        start_velocity=rng.uniform(-0.1, 0.1, 3),
        start_angular_velocity=rng.uniform(-0.05, 0.05, 3),
    )
    mo = motion(**kw)
    ref = _FromContact(
        kw["duration"], kw["rendezvous_point"], s0, kw["port_position"], C0, CT, "x", "x"
    )
    ref.sdot0, ref.nu0 = kw["start_velocity"], kw["start_angular_velocity"]
    T = kw["duration"]
    for t in np.linspace(0, T, 7):
        got, want = mo.at(t), ref.at(t)
        for name, wname in (("s", "s"), ("sdot", "sdot"), ("C", "C"), ("q", "q")):
            assert _rel(got[name], want[wname], max(1.0, np.abs(want[wname]).max())) < 1e-12
        for name, wname in (("qdot_rel", "qdot"), ("qddot_rel", "qddot"), ("nu", "nu")):
            assert _rel(got[name], want[wname], max(1.0, np.abs(want[wname]).max())) < 1e-12
        assert _rel(got["nudot"], want["nudot"], max(1.0, np.abs(want["nudot"]).max())) < 1e-12
    a, b = mo.at(0.0), mo.at(T)
    assert _rel(a["sdot"], kw["start_velocity"]) < 1e-13
    assert _rel(a["nu"], kw["start_angular_velocity"]) < 1e-13
    assert np.abs(b["sdot"]).max() < 1e-14 and np.abs(b["nu"]).max() < 1e-14
    assert np.abs(b["C"] - CT).max() < 1e-12 and np.abs(b["s"] - kw["port_position"]).max() < 1e-12
    with pytest.raises(docking.InputError, match="contact.relative_velocity"):
        motion(**{**kw, "start_velocity": None})


def test_torque_free_capture_maneuver_matches_the_independent_formulation(monkeypatch):
    res = simulate("torque-free-capture")
    sc, c = res.scenario, res.contact
    d = builtin_dict("torque-free-capture")
    d["rendezvous"]["attitude"] = sc.rendezvous.attitude.tolist()
    params = ind.from_scenario(d)
    monkeypatch.setattr(_FromContact, "sdot0", np.asarray(sc.contact.relative_velocity))
    monkeypatch.setattr(_FromContact, "nu0", np.asarray(c.omega0) - np.asarray(c.Omega0))
    monkeypatch.setattr(ind, "Prescribed", _FromContact)
    ref = ind.simulate(params, samples=sc.maneuver.samples)
    # The independent contact (prescribed model with ν0 = ω0 - Ω0) needs no torque.
    assert np.max(np.abs(ref["contact"]["torque"])) < 1e-9 * np.linalg.norm(c.impulse)
    m = res.maneuver
    assert _rel(m.Omega, ref["Omega"]) < 1e-8
    assert _rel(m.mechanism_force, ref["mechanism_force"]) < 1e-6
    assert _rel(m.mechanism_torque, ref["mechanism_torque"]) < 1e-6
    assert _rel(res.latch.OmegaC_T, ref["latch"]["OmegaC_T"]) < 1e-8


# ------------------------------------------------------------------ section 7
def test_attitude_forms_mated_misalignment_and_angle_deg():
    d = builtin_dict("idss-3d")
    C = builtin("idss-3d").rendezvous.attitude
    d["rendezvous"]["attitude"] = {
        "mated": [[-1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]],
        "misalignment": {"axis": [0.3, 0.8, 0.52], "angle_deg": 4.0},
    }
    assert np.max(np.abs(Scenario.from_dict(d).rendezvous.attitude - C)) < 1e-15
    d["rendezvous"]["attitude"]["misalignment"] = {"axis": [0.3, 0.8, 0.52], "angle": 4.0}
    warnings = Scenario.from_dict(d).warnings()
    assert [w.field for w in warnings] == ["rendezvous.attitude.misalignment.angle"]
    assert "angle_deg" in warnings[0].reason
    d["rendezvous"]["attitude"] = {"axis": [0, 0, 1], "angle": 0.1, "angle_deg": 5.0}
    assert [e.field for e in Scenario.validate(d)] == ["rendezvous.attitude.angle"]


def test_speed_beyond_the_envelope_warns(tmp_path, capsys):
    d = builtin_dict("paper-example-1")
    d["rendezvous"]["velocity"] = [80.0, 0.0, 0.0]  # cm/s typed as m/s
    path = _write(tmp_path, d)
    assert main(["check", str(path)]) == 0
    err = capsys.readouterr().err
    assert "warning: rendezvous.velocity" in err and "envelope" in err


def test_check_warns_of_an_unstable_control_law_with_its_eigenvalue(tmp_path, capsys):
    d = builtin_dict("idss-3d")
    d["maneuver"]["force"] = [
        {
            "lever_arm": [-8.0, 2.0, 0.0],
            "direction": [0.0, 0.0, 1.0],
            "axis": [0.0, 1.0, 0.0],
            "k_attitude": 2.0e3,
            "k_rate": 8.0e4,
        }
    ]
    assert report.stability_warning(Scenario.from_dict(d)) is None
    eig = report.closed_loop_eigenvalues(Scenario.from_dict(d))
    assert np.max(eig.real) < 1e-12
    # A weaker, correctly signed rate gain: a slow drift (~1e-5 e-folds), no warning;
    # the rule is growth over the maneuver beyond UNSTABLE_EFOLDS.
    d["maneuver"]["force"][0]["k_rate"] = 2.0e4
    sc = Scenario.from_dict(d)
    growth = float(np.max(report.closed_loop_eigenvalues(sc).real)) * sc.maneuver.duration
    assert growth < report.UNSTABLE_EFOLDS and report.stability_warning(sc) is None
    d["maneuver"]["force"][0]["k_rate"] = 8.0e4
    # The wrong sign: the torque L x F then pushes θ2 further (Eq. 44).
    d["maneuver"]["force"][0]["k_attitude"] = -2.0e3
    sc = Scenario.from_dict(d)
    eig = report.closed_loop_eigenvalues(sc)
    lam = float(np.max(eig.real))
    # Pure θ2 loop: I_22 θ̈ = -(L x d)_2 k θ with the CMC inertia, so λ = sqrt(8 k / I_22) roughly.
    assert lam > 0
    path = _write(tmp_path, d)
    assert main(["check", str(path)]) == 0
    err = capsys.readouterr().err
    assert "warning: maneuver.force" in err and f"{lam:.4g}" in err
    # And it does drive M away: the same gain with either sign, over the maneuver.
    angles = []
    for k in (1.0e4, -1.0e4):
        d["maneuver"]["force"][0]["k_attitude"] = k
        res = simulate(Scenario.from_dict(d))
        angles.append(np.linalg.norm(res.maneuver.rotation_vector[-1]))
    assert angles[1] > 3 * angles[0]


def _loop_by_hand(sc, Omega0):
    """The attitude loop written out independently: both vehicles one rigid body
    with the inertia about the CMC, I_c = I + C i Cᵀ + μ(|q|² E - q qᵀ), each
    force's moment about the CMC (lever arm L - m q/(M + m)), Euler's equations
    I_c Ω̇ = -Ω × I_c Ω + Σ (L_k - r_c) × F_k linearised by hand at θ = 0, Ω0."""
    M, mm = float(sc.main.mass), float(sc.rendezvous.mass)
    C = np.asarray(sc.rendezvous.attitude, dtype=float)
    q = sc.contact.main_point - C @ sc.contact.rendezvous_point
    mu = M * mm / (M + mm)
    Ic = sc.main.inertia + C @ sc.rendezvous.inertia @ C.T
    Ic = Ic + mu * (q @ q * np.eye(3) - np.outer(q, q))
    r_c = mm / (M + mm) * q
    Ka, Kr = np.zeros((3, 3)), np.zeros((3, 3))
    for f in sc.maneuver.forces:
        b = np.cross(f.lever_arm - r_c, f.direction)
        Ka += f.k_attitude * np.outer(b, f.axis)
        Kr += f.k_rate * np.outer(b, f.axis)

    def cross(w):
        return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])

    gyro = cross(Omega0) @ Ic - cross(Ic @ Omega0)
    Iinv = np.linalg.inv(Ic)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-Iinv @ Ka, -Iinv @ (gyro + Kr)]])
    return np.linalg.eigvals(A)


def test_closed_loop_eigenvalues_match_euler_equations_linearised_by_hand():
    """The stability check differentiates the maneuver's right-hand side: its
    eigenvalues are those of the hand linearisation (random 3-D cases, two
    forces, spinning and at rest)."""
    rng = np.random.default_rng(20)
    d = builtin_dict("idss-3d")
    for case in range(4):
        d["maneuver"]["force"] = [
            {
                "lever_arm": rng.uniform(-9, 9, 3).tolist(),
                "direction": rng.normal(size=3).tolist(),
                "axis": rng.normal(size=3).tolist(),
                "k_attitude": float(rng.uniform(-3e3, 3e3)),
                "k_rate": float(rng.uniform(-1e5, 1e5)),
            }
            for _ in range(2)
        ]
        sc = Scenario.from_dict(d)
        for Omega0 in (np.zeros(3), rng.uniform(-0.02, 0.02, 3)):
            got = report.closed_loop_eigenvalues(sc, Omega0)
            ref = _loop_by_hand(sc, Omega0)
            scale = float(np.max(np.abs(ref)))
            # the characteristic polynomials (well conditioned where a repeated
            # eigenvalue of an uncontrolled axis is not), in units of the largest
            p_got, p_ref = np.poly(got / scale), np.poly(ref / scale)
            assert np.max(np.abs(p_got - p_ref)) < 1e-12, (case, Omega0, got, ref)


def test_energy_loss_label_says_what_a_negative_value_means(capsys):
    assert main(["run", "paper-example-1"]) == 0
    text = capsys.readouterr().out
    assert "energy dissipated" not in text
    assert "kinetic energy lost at contact" in text and "mechanism adds energy" in text


import re  # noqa: E402


# ------------------------------------------------------------------ sweeps
@pytest.mark.usefixtures("compiled_cache")
def test_sweep_exceedance_fraction_agrees_with_counting_the_records(tmp_path, capsys):
    from docking.studies import sweep as sw
    from tests.conftest import loaded_idss_text
    from tests.test_sweep import DISPERSIONS

    path = tmp_path / "limits.toml"
    nominal = simulate(Scenario.from_dict(builtin_dict("idss-3d"))).to_dict()["peaks"]
    text = (
        loaded_idss_text()
        + f"\n[limits]\ncontact_impulse = {nominal['contact_impulse']['value']}\n"
    )
    path.write_text(text + DISPERSIONS)
    out = tmp_path / "r.parquet"
    argv = ["sweep", str(path), "-n", "200", "--seed", "3", "--workers", "1", "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    cols = sw.read_records(out)
    k = int(np.count_nonzero(cols["contact_impulse"] > nominal["contact_impulse"]["value"]))
    assert 0 < k < 200
    line = re.search(
        r"contact_impulse\s+>\s+\S+\s+N s\s+(\d+) / (\d+)\s+= (\S+)\s+\[(\S+), (\S+)\]", printed
    )
    assert line, printed
    assert int(line.group(1)) == k and int(line.group(2)) == 200
    assert float(line.group(3)) == pytest.approx(k / 200, rel=1e-3)
    lo, hi = report.wilson(k, 200)
    assert float(line.group(4)) == pytest.approx(lo, rel=1e-3) and lo < k / 200 < hi
    # Parquet metadata: scenario, seed, version, units.
    import pyarrow.parquet as pq

    md = pq.read_schema(out).metadata
    info, units = json.loads(md[b"docking"]), json.loads(md[b"units"])
    assert info["seed"] == 3 and info["version"] == docking.__version__
    assert info["scenario"]["limits"] == {"contact_impulse": nominal["contact_impulse"]["value"]}
    assert units["contact_impulse"] == "N s" and units["rendezvous.velocity.x"] == "m/s"
    assert set(units) == set(cols)


@pytest.mark.usefixtures("compiled_cache")
def test_sweep_prints_roundoff_as_zero_and_does_not_plot_it(tmp_path, capsys):
    from docking.studies import sweep as sw
    from tests.test_sweep import DISPERSIONS

    # idss-3d: the latch carries no load (exactly none: the minimum-jerk rates
    # are closed-form and zero at T; nonzero round-off: the test below)
    path = tmp_path / "unloaded.toml"
    path.write_text(builtin_path("idss-3d").read_text() + DISPERSIONS)
    out, plots = tmp_path / "r.csv", tmp_path / "plots"
    argv = ["sweep", str(path), "-n", "64", "--workers", "1", "--out", str(out)]
    assert main([*argv, "--plot", str(plots)]) == 0
    text = capsys.readouterr().out
    cols = sw.read_records(out)
    assert np.max(cols["latch_impulse"]) < 1e-9 * np.min(cols["contact_impulse"])
    assert re.search(r"^latch_impulse\s+N s(\s+0){5}$", text, re.M)
    names = {p.name for p in plots.iterdir()}
    assert "hist_latch_impulse.png" not in names and "hist_latch_torque.png" not in names
    assert "hist_contact_impulse.png" in names and "hist_theta_T.png" in names


def test_sweep_roundoff_is_relative_to_the_family_scale():
    # Round-off of the momenta (1e-14 of an 800 N s contact impulse) in every
    # sample is flagged; a small but real load, and every other column, is not.
    rng = np.random.default_rng(5)
    n = 50
    cols = {
        "contact_impulse": rng.uniform(700, 900, n),
        "contact_torque": rng.uniform(100, 200, n),
        "latch_impulse": rng.uniform(1e-15, 5e-14, n),
        "latch_torque": rng.uniform(1e-15, 5e-14, n),
        "peak_mechanism_force": rng.uniform(10, 20, n),
        "peak_mechanism_torque": rng.uniform(1e-3, 2e-3, n),
    }
    scenario = {"contact": {"main_point": [9.3, 0.46, -0.26]}, "maneuver": {"duration": 60.0}}
    assert report.sweep_roundoff(cols, scenario) == ["latch_impulse", "latch_torque"]
    cols["latch_impulse"][7] = 1e-3  # one sample with a real latch load
    assert report.sweep_roundoff(cols, scenario) == ["latch_torque"]


def test_dispersion_max_angle_deg_is_max_angle_in_degrees():
    from docking.studies import dispersions as ds

    sc = builtin("idss-3d")
    a = ds.parse({"rendezvous.attitude": {"distribution": "rotation", "max_angle_deg": 2.0}}, sc)
    b = ds.parse({"rendezvous.attitude": {"distribution": "rotation", "max_angle": 2.0}}, sc)
    assert a[0].max_angle == math.radians(2.0) and b[0].max_angle == 2.0


def test_run_plots_skip_control_forces_without_any_and_draw_port_loads(tmp_path):
    from docking.io.plots import write_plots
    from docking.io.scenario import builtin_dict

    res = simulate("paper-example-1")
    names = [p.name for p in write_plots(res, tmp_path / "a")]
    assert "paper-example-1-control-forces.png" not in names
    assert "paper-example-1-port-loads.png" in names
    d = builtin_dict("idss-3d")
    # one thruster pair on M holding attitude about E2 (Eq. 44 in 3-D)
    d["maneuver"]["force"] = [
        {
            "lever_arm": [-8.0, 2.0, 0.0],
            "direction": [0.0, 0.0, 1.0],
            "axis": [0.0, 1.0, 0.0],
            "k_attitude": 2.0e3,
            "k_rate": 8.0e4,
        }
    ]
    forced = simulate(Scenario.from_dict(d, name="forced"))
    names = [p.name for p in write_plots(forced, tmp_path / "b")]
    assert "forced-control-forces.png" in names


def test_api_docs_have_returns_with_units_and_frames():
    import pydoc

    for fn in (docking.contact, docking.simulate):
        text = pydoc.render_doc(fn, renderer=pydoc.plaintext)
        assert "Returns" in text and "main axes" in text
        assert "[N s]" in text and "[rad/s]" in text


def test_energy_loss_is_a_float_and_batch_errors_name_the_sample():
    res = simulate("paper-example-1")
    assert type(res.contact.energy_loss) is float
    inertia = np.stack([np.eye(3), np.eye(3), np.diag([1.0, 1.0, 3.0])])
    with pytest.raises(docking.InputError, match="batch sample 2") as err:
        docking.Vehicle(mass=[1.0, 1.0, 1.0], inertia=inertia, name="main")
    assert err.value.field == "main.inertia"
    with pytest.raises(docking.InputError, match="batch sample 1"):
        docking.Vehicle(mass=[1.0, -1.0, 1.0], inertia=np.eye(3)[None].repeat(3, 0), name="main")
    two = docking.Vehicle(mass=[1.0, 1.0], inertia=np.eye(3)[None].repeat(2, 0))
    with pytest.raises(docking.InputError, match="batch sample 1: contains NaN") as err:
        docking.contact(
            two,
            two,
            main_point=[[1.0, 0, 0], [np.nan, 0, 0]],
            rendezvous_point=[1.0, 0, 0],
            relative_velocity=[0.0, 0, 0],
            relative_angular_velocity=[0.0, 0, 0],
        )
    assert err.value.field == "main_point"


def test_error_text_has_plain_numbers_and_option_names(capsys):
    from docking.io.scenario import ManeuverSpec

    with pytest.raises(docking.InputError) as err:
        ManeuverSpec(duration=1.0, samples=np.float64(3.5))
    assert "np.float64" not in str(err.value) and "3.5" in str(err.value)
    assert main(["sweep", "idss-3d", "-n", "2", "--seed", "-1"]) == 2
    assert "--seed" in capsys.readouterr().err


@pytest.mark.usefixtures("compiled_cache")
def test_sweep_port_and_control_force_limits_count_the_records_of_simulate(tmp_path, capsys):
    import tomllib

    from docking.studies import sweep as sw
    from tests.conftest import loaded_idss_text
    from tests.test_sweep import DISPERSIONS

    d = tomllib.loads(loaded_idss_text())
    d["maneuver"]["samples"] = 51
    d["maneuver"]["force"] = [  # two attitude controllers (pitch and yaw)
        {"lever_arm": [-8.0, 2.0, 0.0], "direction": [0.0, 0.0, 1.0], "axis": [0.0, 1.0, 0.0],
         "k_attitude": 2.0e3, "k_rate": 8.0e4},
        {"lever_arm": [-8.0, 0.0, 1.5], "direction": [0.0, 1.0, 0.0], "axis": [0.0, 0.0, 1.0],
         "k_attitude": -1.5e3, "k_rate": -6.0e4},
    ]  # fmt: skip
    C_p = axis_angle_matrix([0.2, 0.9, -0.4], 0.6)
    r_p = np.array([8.7, 0.9, -0.6])  # off M's mass centre and off the latch point
    d["port"] = {"point": r_p.tolist(), "attitude": C_p.tolist()}
    nominal = simulate(Scenario.from_dict(d)).to_dict()["peaks"]
    names = ("port_force", "port_moment", "control_force")
    d["limits"] = {k: nominal[k]["value"] for k in names}
    d.update(tomllib.loads(DISPERSIONS))
    path, out = _write(tmp_path, d, "ported"), tmp_path / "r.parquet"
    argv = ["sweep", str(path), "-n", "200", "--seed", "4", "--workers", "1", "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "not in the sweep records" not in printed
    cols = sw.read_records(out)
    for k in names:
        col = report.SWEEP_COLUMNS[k]
        count = int(np.count_nonzero(cols[col] > d["limits"][k]))
        assert 0 < count < 200, k
        line = re.search(rf"^\s+{k}\s+>\s+\S+\s+\S+( m)?\s+(\d+) / 200\s", printed, re.M)
        assert line and int(line.group(2)) == count, (k, printed)
        assert report.exceedance(cols, d["limits"])[k]["count"] == count
    # Each record's peaks: the port transform of simulate()'s loads, same dispersed sample.
    spec = sw.load_spec(path, seed=4)
    for j in (0, 57, 199):
        res = simulate(sw.dispersed_scenario(spec, j))
        m, mine = res.maneuver, sw.records(res)
        f, n = m.mechanism_force, m.mechanism_torque
        f_p = f @ C_p  # rows of C_pᵀ f
        n_p = (n - np.cross(r_p, f)) @ C_p
        want = {
            "peak_port_force": np.linalg.norm(f_p, axis=1).max(),
            "peak_port_moment": np.linalg.norm(n_p, axis=1).max(),
            "peak_control_force": np.linalg.norm(m.control_force, axis=2).max(),
        }
        assert want["peak_control_force"] > 1.0  # the controllers do work
        for col, x in want.items():
            assert cols[col][j] == pytest.approx(x, rel=1e-12, abs=0), (col, j)
            assert cols[col][j] == mine[col][0], (col, j)  # simulate() and sweep: same bits
    units = {k: report.column_unit(k) for k in want}
    assert units == {"peak_port_force": "N", "peak_port_moment": "N m", "peak_control_force": "N"}


def test_a_huge_latch_lever_does_not_round_the_contact_torque_to_zero():
    """Issue 25: the display's round-off rule is per impulsive phase, so a huge
    latch lever arm (1e8 m) scales the latch's figures, never the contact's:
    the contact rows print as they do with the real lever (the contact does
    not depend on the latch point at all)."""
    from docking.io.summary import summary

    d = builtin_dict("idss-3d")
    rows = []
    for scale in (1.0, 1e8):
        d["latch"]["main_point"] = [scale * float(x) for x in d["latch"]["main_point"]]
        d.get("port", {}).pop("point", None)
        text = summary(simulate(Scenario.from_dict(d)))
        rows.append([ln for ln in text.splitlines() if "contact torque on M" in ln])
        d = builtin_dict("idss-3d")
    assert rows[0] == rows[1] and rows[0]
    assert "[ 0,  0,  0]" not in rows[1][0]
