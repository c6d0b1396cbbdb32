"""Issue 21, derivatives: ``docking.sensitivity`` blocks of the impact outputs with
respect to e, mu and n equal central differences of the independent impulse-space
integration (``independent.impact``, scipy, regularised friction), to 1e-6 of each
block's largest entry, at points away from mode changes.

The differences are Richardson-extrapolated (steps h and h/2): the independent
integration is accurate to ~1e-12, so its plain central differences at a step
small enough for 1e-6 truncation are noise; extrapolation removes the h^2 term.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from docking.io.scenario import Scenario, builtin_dict
from docking.studies import sensitivities as sn
from independent import impact as ind

WRT = ("contact.restitution", "contact.friction", "contact.normal")
OUTPUTS = {
    "contact.normal_impulse": "normal_impulse",
    "contact.impulse": "impulse",
    "contact.separation_velocity": "separation_velocity",
    "contact.omega0": "omega0",
    "contact.Omega0": "Omega0",
    "contact.energy_loss": "energy_loss",
    "contact.energy_loss_friction": "energy_loss_friction",
}
#: Relative step, Richardson with STEP/2: small enough not to reach a mode change
#: (the impact-bounce stick starts near the compression end, a kink 1e-3 away in n)
STEP = 2e-4


def scenario(friction: float, normal) -> dict:
    d = copy.deepcopy(builtin_dict("impact-bounce"))
    d["contact"]["friction"] = friction
    d["contact"]["normal"] = list(normal)
    return d


def independent_outputs(d: dict) -> dict:
    m, r, c = d["main"], d["rendezvous"], d["contact"]
    out = ind.impact(
        d["main"]["mass"],
        np.asarray(m["inertia"]),
        np.asarray(m.get("velocity", [0, 0, 0])),
        np.asarray(m.get("angular_velocity", [0, 0, 0])),
        r["mass"],
        np.asarray(r["inertia"]),
        np.asarray(r["attitude"]),
        np.asarray(r["velocity"]),
        np.asarray(r["angular_velocity"]),
        np.asarray(c["main_point"]),
        np.asarray(c["rendezvous_point"]),
        np.asarray(c["normal"]),
        c["restitution"],
        c["friction"],
    )
    return out


def perturbed(d: dict, key: str, k: int | None, h: float) -> dict:
    e = copy.deepcopy(d)
    name = key.split(".")[1]
    if k is None:
        e["contact"][name] = e["contact"][name] + h
    else:
        e["contact"][name][k] = e["contact"][name][k] + h
    return e


def central(d: dict, key: str, k: int | None, h: float) -> dict:
    plus, minus = (
        independent_outputs(perturbed(d, key, k, h)),
        independent_outputs(perturbed(d, key, k, -h)),
    )
    return {o: (np.asarray(plus[o]) - np.asarray(minus[o])) / (2 * h) for o in OUTPUTS.values()}


def richardson(d: dict, key: str, k: int | None) -> dict:
    base = d["contact"][key.split(".")[1]]
    scale = abs(base if k is None else np.linalg.norm(base)) or 1.0
    h = STEP * scale
    coarse, fine = central(d, key, k, h), central(d, key, k, h / 2)
    return {o: (4 * fine[o] - coarse[o]) / 3 for o in OUTPUTS.values()}


CASES = {
    # slip, then stick in compression (the built-in): modes away from the ends
    "slip-stick": (0.3, [0.9659258262890683, 0.25881904510252074, 0.0]),
    # low friction: slides throughout
    "slip": (0.05, [0.9659258262890683, 0.25881904510252074, 0.0]),
    # a normal out of the X1-X2 plane: a 3-D slip path
    "slip-stick-3d": (0.4, [0.95, 0.2, 0.12]),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_sensitivities_match_independent_central_differences(name):
    friction, normal = CASES[name]
    d = scenario(friction, normal)
    ref = independent_outputs(d)
    P = ref["normal_impulse"]
    # away from mode changes: every mode starts well inside (0, P_n)
    assert all(0.02 * P < q < 0.98 * P for q in ref["mode_impulses"][1:]), ref["mode_impulses"]
    sc = Scenario.from_dict(d)
    sens = sn.sensitivity(sc, list(OUTPUTS), list(WRT), compiled=False)
    for key in WRT:
        cols = (
            [richardson(d, key, None)]
            if key != "contact.normal"
            else [richardson(d, key, k) for k in range(3)]
        )
        for out_key, ref_name in OUTPUTS.items():
            J = np.asarray(sens[out_key][key], dtype=float)
            fd = np.stack([np.asarray(c[ref_name], dtype=float) for c in cols], axis=-1)
            fd = fd.reshape(J.shape)
            scale = max(np.abs(fd).max(), np.abs(J).max())
            # a block that is zero (friction's loss does not depend on e when the
            # contact sticks before compression ends) is zero to the differences'
            # rounding: the output's size times 1e-8 per unit of the input
            floor = 1e-8 * max(np.abs(np.asarray(sens.nominal[out_key])).max(), 1e-300)
            if scale <= floor:
                continue
            err = np.abs(J - fd).max() / scale
            assert err <= 1e-6, f"{name}: d {out_key} / d {key}: {err:.2e} of the block's largest"
