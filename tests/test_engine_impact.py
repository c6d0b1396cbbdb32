"""The engine and its studies with the ``impact`` contact model.

- the engine's contact outputs are those of the runtime contact function
  (:func:`docking.phases.impact.contact_function`) and of the public
  ``contact(model="impact")``; frictionless, the closed form of P_n;
- the sensitivity blocks with respect to restitution, friction and the normal
  are central differences of the engine itself (the acceptance test against
  the independent integration is ``tests/test_impact_*``);
- a maneuver after an impact starts from it: q̇_c = the impact's separation
  velocity, ν0 = its relative_angular_velocity; other profiles are refused.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from docking import InputError
from docking.engine import api as engine
from docking.io import schema
from docking.io.scenario import Scenario, builtin_dict
from docking.phases import impact
from docking.studies import sensitivities as sn

NORMAL = [1.0, 0.25, -0.15]  # tilted from M's port axis; u^- . n < 0 (approach)


def _dict(maneuver: bool, friction: float = 0.3, restitution: float = 0.4) -> dict:
    d = copy.deepcopy(builtin_dict("idss-3d"))
    d.pop("dispersions", None)
    d["contact"] = {
        "main_point": d["contact"]["main_point"],
        "rendezvous_point": d["contact"]["rendezvous_point"],
        "model": "impact",
        "normal": NORMAL,
        "restitution": restitution,
        "friction": friction,
    }
    d.pop("limits", None)
    if maneuver:
        d["maneuver"].update(
            translation="from-contact", rotation="from-contact", samples=5, rtol=1e-12
        )
    else:
        d.pop("maneuver", None)
        d.pop("latch", None)
        d.pop("port", None)
    return d


def _scenario(maneuver: bool, **kw) -> Scenario:
    return Scenario.from_dict(_dict(maneuver, **kw))


def _values(rng) -> dict[str, np.ndarray]:
    """One random impact's engine inputs (slot name -> value), approaching."""

    def spd(scale):
        A = rng.normal(size=(3, 3))
        return scale * (A @ A.T + 3 * np.eye(3))

    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    C = q * np.sign(np.linalg.det(q))
    vals = {
        "M": 5.0 + rng.random(),
        "I": spd(2.0),
        "U0": 0.1 * rng.normal(size=3),
        "Lambda0": 0.05 * rng.normal(size=3),
        "m": 2.0 + rng.random(),
        "i": spd(1.0),
        "C": C,
        "u0": 0.1 * rng.normal(size=3),
        "lambda0": 0.05 * rng.normal(size=3),
        "main_point": rng.normal(size=3),
        "rendezvous_point": rng.normal(size=3),
        "restitution": 0.5,
        "friction": 0.0,
    }
    rm = C @ vals["rendezvous_point"]
    u = (vals["u0"] + np.cross(vals["lambda0"], rm)) - (
        vals["U0"] + np.cross(vals["Lambda0"], vals["main_point"])
    )
    n = rng.normal(size=3)
    vals["normal"] = -np.sign(u @ n) * n * 2.0  # approaching, and not of unit length
    return vals


def _collision(vals) -> tuple[np.ndarray, np.ndarray]:
    """(K, u^-) in numpy, from the contract's formulas."""

    def sk(w):
        return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])

    C = vals["C"]
    rM, rm = vals["main_point"], C @ vals["rendezvous_point"]
    i_ = C @ vals["i"] @ C.T
    K = (
        (1 / vals["M"] + 1 / vals["m"]) * np.eye(3)
        - sk(rm) @ np.linalg.inv(i_) @ sk(rm)
        - sk(rM) @ np.linalg.inv(vals["I"]) @ sk(rM)
    )
    u = (vals["u0"] + np.cross(vals["lambda0"], rm)) - (vals["U0"] + np.cross(vals["Lambda0"], rM))
    return K, u


# ------------------------------------------------------------------ the engine
def test_layout_has_the_impact_ports_and_no_prescriptions():
    names = [s.name for s in engine.layout(engine.Structure("impact"))]
    assert names[-3:] == ["normal", "restitution", "friction"]
    assert "qdot_c" not in names and "nu0" not in names
    st = engine.Structure("impact", "from-contact", "from-contact", 1, 5, 1e-10, "erk", True)
    names = [s.name for s in engine.layout(st)]
    assert not set(engine.IMPACT_STARTS) & set(names)  # set by the impact, not in p
    units = {s.name: s.unit for s in engine.layout(st)}
    assert units["normal"] == units["restitution"] == units["friction"] == "1"


def test_engine_outputs_are_the_contact_function():
    rng = np.random.default_rng(21)
    st = engine.Structure("impact")
    vals = [_values(rng) for _ in range(5)]
    for v in vals:
        v["friction"] = 0.2
    P = np.stack([engine.pack_values(st, v) for v in vals])
    out = engine.evaluate(st, P)
    fn = impact.contact_function()
    for k, v in enumerate(vals):
        args = {name: np.asarray(v[name], dtype=float).reshape(-1) for name in fn.name_in()}
        ref = fn(**args)
        for name in fn.name_out():
            got = out[f"contact_{name}"][k]
            want = np.asarray(ref[name], dtype=float).reshape(-1)
            assert np.array_equal(got, want) or np.allclose(got, want, rtol=1e-14, atol=0), name


def test_frictionless_engine_is_the_closed_form():
    rng = np.random.default_rng(3)
    st = engine.Structure("impact")
    for _ in range(20):
        v = _values(rng)
        v["restitution"] = rng.random()
        v["friction"] = 0.0
        out = engine.evaluate(st, engine.pack_values(st, v)[None, :])
        K, u = _collision(v)
        n = v["normal"] / np.linalg.norm(v["normal"])
        k = n @ K @ n
        Pn = -(1 + v["restitution"]) * (u @ n) / k
        # the engine integrates in impulse space even at mu = 0 (one graph for
        # every mu): the integration's tolerance, not roundoff
        assert abs(out["contact_normal_impulse"][0, 0] - Pn) <= 1e-10 * abs(Pn)
        loss = 0.5 * (1 - v["restitution"] ** 2) * (u @ n) ** 2 / k
        assert abs(out["contact_energy_loss"][0, 0] - loss) <= 1e-10 * loss
        assert np.allclose(out["contact_impulse"][0], -Pn * n, rtol=0, atol=1e-10 * Pn)
        u_plus = u + K @ (Pn * n)
        assert np.allclose(out["contact_separation_velocity"][0], u_plus, atol=1e-12)
        assert np.array_equal(
            out["contact_relative_velocity"][0], out["contact_separation_velocity"][0]
        )
        nu0 = out["contact_omega0"][0] - out["contact_Omega0"][0]
        assert np.allclose(out["contact_relative_angular_velocity"][0], nu0, atol=1e-15)


def test_engine_matches_public_contact():
    """The engine's impact is the public contact(model="impact") (once merged)."""
    import docking

    sc = _scenario(False)
    ct = sc.contact
    try:
        ref = docking.contact(
            sc.main,
            sc.rendezvous,
            main_point=ct.main_point,
            rendezvous_point=ct.rendezvous_point,
            model="impact",
            normal=ct.normal,
            restitution=ct.restitution,
            friction=ct.friction,
        )
    except (InputError, TypeError) as exc:  # the public impact is not in this tree
        pytest.skip(f"docking.contact has no impact model here: {exc}")
    res = engine.run(sc, compiled=False)[0]
    for name in ("V0", "v0", "Omega0", "omega0", "impulse", "torque", "H0c", "normal_impulse"):
        a, b = np.asarray(getattr(res, name)), np.asarray(getattr(ref, name))
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b).max())), name
    assert res.modes == ref.modes and res.separating == ref.separating


def test_simulate_without_maneuver_reports_the_impact_alone():
    from docking import simulate

    res = simulate(_scenario(False))
    assert res.maneuver is None and res.latch is None
    d = res.to_dict()["contact"]
    for name in ("V0", "impulse", "energy_loss"):
        assert name in d
    assert res.contact.energy_loss >= 0.0


# ------------------------------------------------------------------ the chain
def test_maneuver_starts_from_the_impact():
    sc = _scenario(True)
    st = engine.structure(sc)
    out = engine.function(st)(p=engine.pack(sc, st))
    u_plus = np.asarray(out["contact_separation_velocity"]).reshape(-1)
    nu0 = np.asarray(out["contact_relative_angular_velocity"]).reshape(-1)
    assert np.array_equal(u_plus, np.asarray(out["contact_relative_velocity"]).reshape(-1))
    nu = np.asarray(out["maneuver_nu"])[:, 0]
    assert np.allclose(nu, nu0, rtol=1e-12, atol=1e-15)
    # q̇_c = ṡ(0+) = q̇'(0+) - ν0 x p, p = -C(0) ρ (Eqs. 3, 4, 21)
    C0 = np.asarray(out["maneuver_C"])[:, 0].reshape(3, 3)
    p = -C0 @ sc.contact.rendezvous_point
    qdot_c = np.asarray(out["maneuver_qdot_rel"])[:, 0] - np.cross(nu, p)
    assert np.allclose(qdot_c, u_plus, rtol=1e-12, atol=1e-15)
    # the maneuver integrates from the impact's state
    Omega = np.asarray(out["maneuver_Omega"])[:, 0]
    assert np.allclose(Omega, np.asarray(out["contact_Omega0"]).reshape(-1), atol=1e-15)
    assert np.linalg.norm(u_plus) > 1e-3 and np.linalg.norm(nu0) > 1e-6  # not trivial


def test_simulate_chain_latches():
    from docking import simulate

    res = simulate(_scenario(True))
    assert res.maneuver is not None and res.latch is not None
    assert np.all(np.isfinite(res.latch.impulse))


@pytest.mark.parametrize("which", ["translation", "rotation"])
def test_other_profiles_after_an_impact_are_refused(which):
    d = _dict(True)
    d["maneuver"][which] = "minimum-jerk"
    with pytest.raises(InputError) as exc:
        engine.structure(Scenario.from_dict(d))
    assert exc.value.field == f"maneuver.{which}"
    with pytest.raises(InputError, match=f"maneuver.{which}"):
        engine.layout(
            engine.Structure(
                "impact",
                "minimum-jerk" if which == "translation" else "from-contact",
                "minimum-jerk" if which == "rotation" else "from-contact",
            )
        )


# ------------------------------------------------------------------ sensitivities
def _engine_fd(sc, key: str, out_keys, h_rel: float = 1e-5) -> dict[str, np.ndarray]:
    """d outputs / d key by central differences of the engine itself, per column."""
    st = engine.structure(sc)
    p0 = engine.pack(sc, st)
    slot = {s.name: s for s in engine.layout(st)}[schema.SLOTS[key]]
    fn = engine.function(st)
    outs = {o: sn.describe(o) for o in out_keys}
    cols: dict[str, list] = {o: [] for o in out_keys}
    for j in range(slot.size):
        h = h_rel * max(1.0, abs(p0[slot.start + j]))
        ys = []
        for sgn in (1, -1):
            p = p0.copy()
            p[slot.start + j] += sgn * h
            r = fn(p=p)
            ys.append(
                {
                    o: np.asarray(r[d.engine_name])[:, -1]
                    if d.last_column
                    else np.asarray(r[d.engine_name]).reshape(-1, order="F")
                    for o, d in outs.items()
                }
            )
        for o in out_keys:
            cols[o].append((ys[0][o] - ys[1][o]) / (2 * h))
    return {o: np.stack(c, axis=-1).reshape(outs[o].shape + slot.shape) for o, c in cols.items()}


def _check(J, fd, what, tol=1e-6, noise=0.0):
    """|J - fd| within ``tol`` of the block's largest entry, or of the central
    difference's rounding ``noise`` (a block that is zero, H0c's)."""
    scale = max(np.max(np.abs(fd)), np.max(np.abs(J)), 1e-300)
    assert np.max(np.abs(J - fd)) <= max(tol * scale, noise), (what, J, fd)


def _noise(sens, o, h_rel):
    """The rounding of a central difference of output ``o`` at step h_rel."""
    return 1e3 * np.finfo(float).eps * max(np.max(np.abs(sens.nominal[o])), 1e-300) / h_rel


WRT = ["contact.restitution", "contact.normal", "contact.friction"]


def test_contact_sensitivities_are_engine_central_differences():
    sc = _scenario(False)
    outs = sn.output_keys(sc)
    assert set(sn.IMPACT_OUTPUTS) <= set(outs)
    sens = sn.sensitivity(sc, outs, WRT, compiled=False)
    for key in WRT:
        fd = _engine_fd(sc, key, outs)
        for o in outs:
            _check(sens[o][key], fd[o], f"d {o} / d {key}", noise=_noise(sens, o, 1e-5))
    # n is normalised: no derivative along it
    n = np.asarray(NORMAL) / np.linalg.norm(NORMAL)
    J = sens["contact.normal_impulse"]["contact.normal"]
    assert abs(J @ n) <= 1e-12 * np.abs(J).max()


def test_chain_sensitivities_are_engine_central_differences():
    sc = _scenario(True)
    outs = [
        "contact.normal_impulse",
        "contact.relative_velocity",
        "maneuver.Omega_T",
        "maneuver.theta_T",
        "latch.impulse",
        "latch.energy_loss",
    ]
    sens = sn.sensitivity(sc, outs, WRT, rtol=1e-10, compiled=False)
    for key in ("contact.restitution", "contact.normal"):
        fd = _engine_fd(sc, key, outs, h_rel=1e-4)
        for o in outs:
            _check(sens[o][key], fd[o], f"d {o} / d {key}", 1e-5, _noise(sens, o, 1e-4))


def test_impact_keys_are_refused_where_they_do_not_apply():
    sc = _scenario(False)
    with pytest.raises(InputError, match="output of the impact model"):
        sn.sensitivity(sc, ["contact.impulse"], ["contact.relative_velocity"], compiled=False)
    with pytest.raises(InputError, match="not differentiable"):
        sn.sensitivity(sc, ["contact.mode_codes"], ["contact.restitution"], compiled=False)
    d = copy.deepcopy(builtin_dict("paper-example-1"))
    d.pop("dispersions", None)
    other = Scenario.from_dict(d)
    assert not set(sn.IMPACT_OUTPUTS) & set(sn.output_keys(other))
    assert not set(sn.IMPACT_INPUTS) & set(sn.input_keys(other))
    with pytest.raises(InputError, match="impact"):
        sn.sensitivity(other, ["contact.normal_impulse"], ["main.mass"], compiled=False)
    with pytest.raises(InputError, match="impact"):
        sn.sensitivity(other, ["contact.impulse"], ["contact.restitution"], compiled=False)


def test_input_keys_of_an_impact():
    keys = sn.input_keys(_scenario(True))
    assert set(WRT) <= set(keys)
    assert "contact.relative_velocity" not in keys


# ------------------------------------------------------------------ LinCov and the sweep
@pytest.mark.parametrize("maneuver", [False, True])
def test_impact_dispersions_lincov_and_sweep(maneuver):
    from docking.studies import covariance as cv
    from docking.studies import sweep as sw

    d = _dict(maneuver)
    d["dispersions"] = {
        "contact.restitution": {"distribution": "uniform", "low": 0.3, "high": 0.5},
        "contact.normal": {"distribution": "normal", "sigma": 0.02},
        "contact.friction": {"distribution": "uniform", "low": 0.25, "high": 0.35},
    }
    lc = cv.lincov(d, ["contact.normal_impulse", "contact.energy_loss"], compiled=False)
    assert lc.sigma["contact.normal_impulse"] > 0
    labels = set(lc.contributions["contact.energy_loss"])
    assert {"contact.restitution", "contact.friction", "contact.normal.y"} <= labels
    res = sw.sweep(d, samples=8, seed=1, workers=1, compiled=False)
    c = res.columns
    assert np.all((c["contact.restitution"] >= 0.3) & (c["contact.restitution"] <= 0.5))
    assert np.all(np.isfinite(c["contact_energy_loss"]))
    assert set(np.unique(c["contact_separating"])) <= {0.0, 1.0}
    assert np.all(c["contact_normal_impulse"] > 0)
    assert np.all(c["contact_friction_impulse"] >= 0)
    assert "separating:" in sw.summary_table(c, res.outputs)
    # each case is the engine at its own dispersed inputs
    st = engine.structure(Scenario.from_dict(_dict(maneuver)))
    assert st.model == "impact"


def test_wilson_interval():
    from docking.studies import sweep as sw

    lo, hi = sw.wilson(8, 10)
    assert abs(lo - 0.4901625) < 1e-6 and abs(hi - 0.9433178) < 1e-6
    assert sw.wilson(0, 20)[0] == 0.0 and sw.wilson(20, 20)[1] == 1.0


def test_dispersed_restitution_must_stay_in_range():
    from docking.studies import dispersions as ds

    sc = _scenario(False)
    disp = ds.parse({"contact.restitution": {"distribution": "normal", "sigma": 5.0}}, sc)
    with pytest.raises(InputError, match="contact.restitution"):
        ds.sample(disp, 0, np.arange(100))
    d = copy.deepcopy(builtin_dict("paper-example-1"))
    d.pop("dispersions", None)
    with pytest.raises(InputError, match="impact"):
        ds.parse(
            {"contact.restitution": {"distribution": "normal", "sigma": 0.1}},
            Scenario.from_dict(d),
        )
