"""The maneuver integrator inside its documented envelope (issue 9, README
"Numerical envelope"): every valid scenario either succeeds or raises a named
error (InputError/ScenarioError, CLI exit 2) -- never a bare RuntimeError --
and success does not depend on the number of output samples.

``python -m tests.test_integrator_envelope [N]`` runs the full sweep (N = 1200
by default) and prints the tally; the test suite runs a reduced one.
"""

from __future__ import annotations

import sys

import casadi as ca
import numpy as np
import pytest

from docking.io.cli import main as cli_main
from docking.io.scenario import Scenario
from docking.model.validate import InputError
from docking.phases.simulate import simulate
from independent import random_rotation

TRANSLATIONS = ("constant-velocity", "minimum-jerk", "none")
ROTATIONS = ("constant-rate", "minimum-jerk", "none")


def _inertia(rng: np.random.Generator, mass: float) -> list:
    """A valid tensor: principal-moment condition number up to 1e8 (log-uniform),
    rod-, plate- or box-like, triangle inequality kept, random principal axes."""
    kappa = 10 ** rng.uniform(0, 8)
    shape = rng.integers(3)
    if shape == 0:  # rod: (1/kappa, 1, 1 + small)
        mom = np.array([1 / kappa, 1.0, 1.0 + rng.uniform() / kappa])
    elif shape == 1:  # plate: (a, b, a + b), condition (a + b)/a
        a = 1.0 / max(kappa - 1.0, 1e-12) if kappa > 2 else rng.uniform(0.5, 1.0)
        mom = np.array([a, 1.0, a + 1.0])
    else:
        x, y = rng.uniform(0.5, 2.0, 2)
        mom = np.array([x, y, rng.uniform(abs(x - y), x + y)])
    rg = 10 ** rng.uniform(-2, 1.5)
    Q = random_rotation(rng)
    J = Q @ np.diag(mom * mass * rg**2) @ Q.T
    return ((J + J.T) / 2).tolist()


def random_valid_scenario(rng: np.random.Generator) -> dict:
    """A random scenario inside the envelope: masses 1e-3..1e7 kg (m/M 1e-10..1e10),
    inertia condition <= 1e8, durations 1 s..1e5 s, any profile, 0-2 forces."""
    M, m = 10 ** rng.uniform(-3, 7), 10 ** rng.uniform(-3, 7)
    size = 10 ** rng.uniform(-1, 1)
    T = 10 ** rng.uniform(0, 5)
    tr, ro = TRANSLATIONS[rng.integers(3)], ROTATIONS[rng.integers(3)]
    main_point = size * rng.uniform(-1, 1, 3)
    n_forces = int(rng.integers(3)) if rng.uniform() < 0.3 else 0
    d = {
        "main": {
            "mass": M,
            "inertia": _inertia(rng, M),
            "velocity": rng.uniform(-0.5, 0.5, 3).tolist(),
            "angular_velocity": rng.uniform(-0.01, 0.01, 3).tolist(),
        },
        "rendezvous": {
            "mass": m,
            "inertia": _inertia(rng, m),
            "attitude": random_rotation(rng).tolist(),
            "velocity": rng.uniform(-0.5, 0.5, 3).tolist(),
            "angular_velocity": rng.uniform(-0.01, 0.01, 3).tolist(),
        },
        "contact": {
            "main_point": main_point.tolist(),
            "rendezvous_point": (size * rng.uniform(-1, 1, 3)).tolist(),
            "model": "prescribed",  # torque-free contact needs nu(0+) to match: not random
        },
        "maneuver": {
            "duration": T,
            "translation": tr,
            "rotation": ro,
            "samples": int(rng.integers(2, 60)),
            "rtol": float(10 ** rng.uniform(-12, -6)),
            "force": [
                {
                    "lever_arm": (size * rng.uniform(-1, 1, 3)).tolist(),
                    "direction": rng.normal(size=3).tolist(),
                    "axis": rng.normal(size=3).tolist(),
                    "k_attitude": rng.uniform(0, 1) * M * size**2 / T**2,
                    "k_rate": rng.uniform(0, 1) * M * size**2 / T,
                }
                for _ in range(n_forces)
            ],
        },
        "latch": {"main_point": (size * rng.uniform(-1, 1, 3)).tolist()},
    }
    if tr != "none":
        d["latch"]["port_position"] = (main_point + size * rng.uniform(-0.3, 0.3, 3)).tolist()
    if ro != "none":
        d["latch"]["relative_attitude"] = (
            random_rotation(rng, 0.5) @ np.asarray(d["rendezvous"]["attitude"])
        ).tolist()
    return d


def run_one(d: dict) -> str:
    """'ok', 'named: <field>' or the name of the unexpected exception."""
    try:
        simulate(Scenario.from_dict(d))
    except InputError as exc:  # includes ScenarioError
        return f"named: {exc.field}"
    except Exception as exc:  # noqa: BLE001 - that is what is being counted
        return f"{type(exc).__name__}: {str(exc)[:160]}"
    return "ok"


def sweep(n: int, seed: int = 1200, progress: int = 0) -> dict[str, int]:
    rng = np.random.default_rng(seed)
    tally: dict[str, int] = {}
    for k in range(n):
        d = random_valid_scenario(rng)
        outcome = run_one(d)
        key = outcome if not outcome.startswith("named") else outcome.split(" (")[0]
        tally[key] = tally.get(key, 0) + 1
        if not (outcome == "ok" or outcome.startswith("named")):
            print(f"case {k}: {outcome}", file=sys.stderr)
        if progress and (k + 1) % progress == 0:
            print(f"{k + 1} cases: {tally}", file=sys.stderr, flush=True)
    return tally


def test_random_valid_scenarios_succeed_or_name_the_cause():
    tally = sweep(60, seed=7)
    unexpected = {k: c for k, c in tally.items() if not (k == "ok" or k.startswith("named"))}
    assert not unexpected, tally
    assert tally.get("ok", 0) >= 50, tally  # the envelope is not just a list of errors


def _held(samples: int) -> dict:
    """The issue's case: M = 0.0025 kg, m = 1e6 kg with a near-rod inertia
    (condition 1e8), held pose, 236 s (about 4,500 adaptive steps)."""
    rng = np.random.default_rng(3)
    Q = random_rotation(rng)
    rod = Q @ np.diag([1e-8, 1.0, 1.0]) @ Q.T
    return {
        "main": {
            "mass": 0.0025,
            "inertia": (0.0025 * 0.01 * np.eye(3)).tolist(),
            "velocity": [0.01, 0.0, 0.0],
            "angular_velocity": [0.001, -0.002, 0.003],
        },
        "rendezvous": {
            "mass": 1e6,
            "inertia": (4e6 * (rod + rod.T) / 2).tolist(),
            "attitude": random_rotation(rng).tolist(),
            "velocity": [0.0, 0.0, 0.0],
            "angular_velocity": [0.0, 0.0, 0.0005],
        },
        "contact": {"main_point": [0.1, 0.05, 0.0], "rendezvous_point": [3.0, 1.0, 0.5]},
        "maneuver": {
            "duration": 236.0,
            "translation": "none",
            "rotation": "none",
            "samples": samples,
        },
        "latch": {"main_point": [0.1, 0.0, 0.0]},
    }


@pytest.fixture
def budget(monkeypatch):
    """``budget(steps)`` sets the step budget for the test: the caches holding
    built integrators (maneuver models, engine graphs, loaded libraries) are
    emptied, so every graph of the test is built with it, and none survives."""
    import docking.phases.maneuver as mv  # noqa: PLC0415
    from docking.engine import build as eng  # noqa: PLC0415

    def set_budget(steps: int) -> None:
        monkeypatch.setattr(mv, "_MAX_STEPS", steps)
        monkeypatch.setattr(mv, "_CACHE", {})
        monkeypatch.setattr(eng, "_LOADED", {})
        eng.graph.cache_clear()
        eng.split.cache_clear()

    yield set_budget
    eng.graph.cache_clear()
    eng.split.cache_clear()


def _verdict(samples: int, method: str = "erk", **run) -> str:
    d = _held(samples)
    d["maneuver"]["method"] = method
    try:
        if run:
            from docking.engine import api as engine

            engine.run(Scenario.from_dict(d), **run)
        else:
            simulate(Scenario.from_dict(d))
    except InputError as exc:
        return exc.field
    return "ok"


#: The held case takes about 4,500 adaptive steps (roughly even in time), so
#: budgets around it put the step floor 1/budget near its smallest step.
NEAR = (4300, 4450, 4550, 4650, 4800)


@pytest.mark.parametrize("steps", [3000, *NEAR, 20000])
def test_verdict_does_not_depend_on_samples(budget, monkeypatch, steps):
    """With any step budget, the held case succeeds for every number of samples
    or fails for every one with the same named error (the budget used to be per
    output interval, so fewer samples meant fewer steps allowed), through
    docking.phases.maneuver.integrate (user functions, force laws, the (q, nu) form),
    which this test forces."""
    from docking.engine import api as eng  # noqa: PLC0415

    budget(steps)
    monkeypatch.setattr(eng, "supports", lambda scenario: False)
    verdicts = {_verdict(samples) for samples in (2, 3, 11)}
    assert len(verdicts) == 1, verdicts
    if steps in (3000, 20000):
        assert verdicts == ({"ok"} if steps > 10000 else {"maneuver.duration"})


@pytest.mark.parametrize("steps", [3000, *NEAR, 20000])
def test_engine_verdict_does_not_depend_on_samples(budget, steps):
    """The same through docking.simulate on the engine path (built-in profiles:
    the integrator is a node of the engine's graph, which reports no step
    count; the budget is global there through the step floor, see
    docking.phases.maneuver._MAX_STEPS)."""
    from docking.engine import api as engine

    assert engine.supports(Scenario.from_dict(_held(3)))
    budget(steps)
    verdicts = {_verdict(samples) for samples in (2, 3, 11, 40)}
    assert len(verdicts) == 1, verdicts
    if steps in (3000, 20000):
        assert verdicts == ({"ok"} if steps > 10000 else {"maneuver.duration"})


#: Output grids of the CVODES tests.
CVODES_SAMPLES = (2, 3, 11, 41)


def _cvodes_steps(samples: int) -> tuple[int, np.ndarray]:
    """CVODES's own step count on the held case at ``samples``, and the end
    state, through the engine cut at its integrator (``engine.split``)."""
    import docking.phases.maneuver as mv  # noqa: PLC0415
    from docking.engine import api as engine

    d = _held(samples)
    d["maneuver"]["method"] = "cvodes"
    sc = Scenario.from_dict(d)
    st = engine.structure(sc)
    sp = engine.split(st)
    integ = ca.integrator("maneuver", "cvodes", _dae(sp.ode), 0.0, mv.grid(samples), sp.options)
    x0, P = sp.pre(engine.pack(sc, st))
    xs = np.asarray(integ(x0=x0, p=P)["xf"], dtype=float)
    return mv.step_count(integ), xs[:, -1]


def _dae(ode: ca.Function) -> dict:
    tau, x, P = ode.sx_in()
    return {"t": tau, "x": x, "p": P, "ode": ode(tau, x, P)}


def test_cvodes_steps_do_not_depend_on_samples():
    """CVODES's first step is fixed (it would otherwise be estimated from the
    first output time): the same steps for every output grid, so the same
    step count and the same end state, bit for bit (these used to be 159, 188,
    275 and 230 steps at 2, 3, 11 and 41 samples)."""
    runs = [_cvodes_steps(samples) for samples in CVODES_SAMPLES]
    assert len({steps for steps, _ in runs}) == 1, [steps for steps, _ in runs]
    for _, end in runs[1:]:
        np.testing.assert_array_equal(end, runs[0][1])


@pytest.mark.parametrize("path", ["engine", "integrate"])
@pytest.mark.parametrize("offset", [-1, 0])
def test_cvodes_verdict_does_not_depend_on_samples(budget, monkeypatch, offset, path):
    """With ``method = "cvodes"`` (through docking.simulate, on the engine path
    and on the one of docking.phases.maneuver.integrate) the budget holds in total
    and gives one verdict for every output grid, on both sides of the case's
    own step count: one step short of it is refused, exactly it succeeds.
    The total is what is checked: at samples = 41 every one of the 40 output
    intervals takes far fewer steps than the total less one.  (CasADi's
    ``max_num_steps`` counts per output interval, so samples = 2 used to fail
    at 120 steps while samples = 3 and 11 succeeded.)"""
    from docking.engine import api as eng  # noqa: PLC0415

    steps, _ = _cvodes_steps(2)
    budget(steps + offset)
    if path == "integrate":
        monkeypatch.setattr(eng, "supports", lambda scenario: False)
    verdicts = {_verdict(samples, "cvodes") for samples in CVODES_SAMPLES}
    assert verdicts == ({"ok"} if offset == 0 else {"maneuver.duration"})


def test_cvodes_engine_gives_the_one_function_numbers(budget):
    """A CVODES case inside the budget, evaluated cut at its integrator (to
    count its steps), gives the numbers of the one-function engine bit for bit,
    one case or a batch."""
    from docking.engine import api as engine

    d = _held(11)
    d["maneuver"]["method"] = "cvodes"
    sc = Scenario.from_dict(d)
    budget(2000)
    st = engine.structure(sc)
    sim = simulate(sc)
    p = engine.pack(sc, st)
    ref = engine.results(st, engine.function(st)(p=p), p)
    for got, want in zip((sim.contact, sim.maneuver, sim.latch), ref, strict=True):
        for key, val in vars(want).items():
            np.testing.assert_array_equal(getattr(got, key), val, err_msg=key)
    batch = engine.evaluate(st, np.stack([p, p]))
    one = engine.function(st)(p=p)
    for key, val in batch.items():
        want = np.asarray(one[key], dtype=float).ravel(order="F")
        np.testing.assert_array_equal(val, np.stack([want] * 2), err_msg=key)


@pytest.mark.parametrize("steps", [NEAR[0], NEAR[-1]])
def test_compiled_engine_verdict_does_not_depend_on_samples(budget, monkeypatch, tmp_path, steps):
    """The compiled engine (C code of the same graph) gives the VM's verdict,
    for any samples, on both sides of the budget."""
    from docking.engine import api as engine

    monkeypatch.setenv("DOCKING_CACHE_DIR", str(tmp_path))
    budget(steps)
    vm = {_verdict(samples, compiled=False) for samples in (3, 11)}
    compiled = {_verdict(samples, compiled=True) for samples in (3, 11)}
    if not engine.is_compiled(engine.structure(Scenario.from_dict(_held(3))), compiled="cached"):
        pytest.skip("no working C compiler")
    assert len(vm) == 1, vm
    assert compiled == vm


def test_success_does_not_depend_on_samples():
    a = simulate(Scenario.from_dict(_held(3)))
    b = simulate(Scenario.from_dict(_held(11)))
    # the same instants (t = 0, T/2, T are on both grids) agree
    np.testing.assert_allclose(a.maneuver.Omega[[0, -1]], b.maneuver.Omega[[0, -1]], rtol=1e-8,
                               atol=1e-12 * np.abs(b.maneuver.Omega).max())  # fmt: skip
    np.testing.assert_allclose(a.maneuver.Omega[1], b.maneuver.Omega[5], rtol=1e-8,
                               atol=1e-12 * np.abs(b.maneuver.Omega).max())  # fmt: skip
    np.testing.assert_allclose(a.latch.impulse, b.latch.impulse, rtol=1e-8, atol=1e-15)


def test_absurd_duration_is_a_named_error(tmp_path, capsys):
    d = _held(11)
    d["maneuver"]["duration"] = 1e9
    with pytest.raises(InputError) as err:
        simulate(Scenario.from_dict(d))
    assert "maneuver.duration" in str(err.value)
    import tomli_w  # noqa: PLC0415 - only here

    path = tmp_path / "long.toml"
    path.write_text(tomli_w.dumps(d))
    assert cli_main(["run", str(path)]) == 2
    err_text = capsys.readouterr().err
    assert "maneuver.duration" in err_text and "Traceback" not in err_text


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1200
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 1200
    result = sweep(n, seed, progress=50)
    print(result)
    sys.exit(0 if all(k == "ok" or k.startswith("named") for k in result) else 1)
