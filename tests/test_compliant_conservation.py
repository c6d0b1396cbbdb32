"""Conservation over whole multi-bump runs of ``docking.capture``.

No external force acts on the two bodies, and every contact force acts on m
and, opposite, on M at the same point: linear momentum and angular momentum
about any inertial point are conserved (1e-10 relative to the sum of the
magnitudes of their terms).  The clipped Kelvin-Voigt law dissipates c
delta_dot^2 while it pushes and nothing when it is clipped (then
d(k delta^2/2)/dt = k delta delta_dot < 0 already), and the regularised friction
only dissipates: kinetic plus spring energy never increases.  Without damping
and friction it is conserved (1e-9).

The energy is read from the final state of the runtime's runs stopped at a
grid of horizons (each a fresh run: the final state is the contract's
output), the spring energy from the gaps of that state (independent/
compliant.py's geometry).
"""

from __future__ import annotations

import numpy as np
import pytest

from independent import compliant as ic
from tests.test_compliant_independent import have_capture, run_product

pytestmark = pytest.mark.skipif(not have_capture(), reason="docking.capture is not in this build")

#: Multi-bump random cases ((kind, seed) of independent.compliant.random_case):
#: three bumps in a cone with friction (damping as e); a plane and a cone, two
#: probes, four bumps, friction; three bumps in a cone, frictionless.
CASES = (("cone", 28), ("mixed", 19), ("cone", 22))


def _scales(case: dict, state: dict, point: np.ndarray) -> tuple[float, float]:
    """Sums of the magnitudes of the terms of P and of H about ``point``."""
    M, m = case["main"]["mass"], case["rendezvous"]["mass"]
    I, i = np.asarray(case["main"]["inertia"]), np.asarray(case["rendezvous"]["inertia"])
    V, v = state["main_velocity"], state["rendezvous_velocity"]
    sP = M * np.linalg.norm(V) + m * np.linalg.norm(v)
    sH = np.linalg.norm(I @ state["main_angular_velocity"])
    sH += np.linalg.norm(i @ state["rendezvous_angular_velocity"])
    sH += M * np.linalg.norm(state["main_position"] - point) * np.linalg.norm(V)
    sH += m * np.linalg.norm(state["rendezvous_position"] - point) * np.linalg.norm(v)
    return float(sP), float(sH)


def _final(res) -> dict:
    return {k: np.asarray(v, float) for k, v in res.final.items()}


@pytest.mark.parametrize("kind,seed", CASES)
def test_momentum_and_angular_momentum_are_conserved(kind, seed):
    case = ic.random_case(np.random.default_rng(seed), kind)
    res = run_product(case)
    assert res.bumps >= 3
    y0, y1 = ic.initial_state(case), _final(res)
    for point in np.random.default_rng(seed).normal(0, 20, (3, 3)):
        sP, sH = _scales(case, y0, point)
        P0, H0 = ic.momenta(case, y0, point)
        P1, H1 = ic.momenta(case, y1, point)
        assert np.linalg.norm(P1 - P0) <= 1e-10 * sP, (P1 - P0, sP)
        assert np.linalg.norm(H1 - H0) <= 1e-10 * sH, (H1 - H0, sH)


def _energies(case: dict, horizons) -> np.ndarray:
    out = []
    for T in horizons:
        res = run_product(dict(case, duration=float(T)), samples=3)
        assert res.t_end == pytest.approx(T, abs=1e-12) or res.captured
        out.append(sum(ic.energy(case, _final(res))))
    return np.array(out)


def _horizons(case: dict, n: int = 24) -> np.ndarray:
    """A grid over the run, plus instants inside every episode and just after each."""
    res = run_product(case)
    ts = list(np.linspace(0, res.t_end, n)[1:])
    for ep in res.episodes:
        end = ep.end if np.isfinite(ep.end) else res.t_end
        ts += list(np.linspace(ep.start, end, 6)[1:-1]) + [min(end + 1e-3, res.t_end)]
    return np.unique(np.clip(ts, 1e-6, res.t_end))


@pytest.mark.parametrize("kind,seed", CASES[:2])
def test_energy_never_increases(kind, seed):
    case = ic.random_case(np.random.default_rng(seed), kind)
    E0 = sum(ic.energy(case, ic.initial_state(case)))
    E = np.concatenate([[E0], _energies(case, _horizons(case))])
    assert np.all(np.diff(E) <= 1e-10 * E0), np.diff(E).max() / E0
    assert E[-1] < (1 - 1e-3) * E0  # the bumps dissipate


@pytest.mark.parametrize("kind,seed", CASES)
def test_energy_is_conserved_without_damping_and_friction(kind, seed):
    case = ic.random_case(np.random.default_rng(seed), kind)
    case.pop("restitution", None)
    case.update(damping=0.0, friction=0.0)
    E0 = sum(ic.energy(case, ic.initial_state(case)))
    E = _energies(case, _horizons(case, 12))
    assert np.max(np.abs(E - E0)) <= 1e-9 * E0, np.max(np.abs(E - E0)) / E0
