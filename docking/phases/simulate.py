"""The whole docking: contact -> maneuver -> latch (:func:`simulate`).

1. Contact (impulsive, Eqs. 1-10), with the prescriptions implied by the
   maneuver at t = 0+ (q̇_c = ṡ(0+), ν0 = ν(0+)); or an ``impact`` (restitution
   and friction), decided by the states before it, whose q̇_c and ν0 start the
   ``from-contact`` profiles of the maneuver (the only profiles allowed after
   it).  Without [maneuver] the impact is reported alone.
2. Maneuver (Eqs. 11-22), integrated from Ω0 and V^c_0 (Eq. 12).
3. Latch (impulsive, Eqs. 23-33) at T, from the prescribed q_T, q̇'_T, ν_T,
   C_T and the integrated Ω_T, V^c_T, all in main axes at T.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from docking.engine import api as engine
from docking.engine.batch import evaluate
from docking.engine.loader import load
from docking.io import report
from docking.io.scenario import Scenario, ScenarioError, builtin, builtin_names, load_scenario
from docking.model import validate as v
from docking.model.interrupts import keeps_interrupts
from docking.phases.contact import ContactResult
from docking.phases.latch import LatchResult, latch
from docking.phases.maneuver import ManeuverResult, integrate
from docking.phases.profiles import CONSISTENCY_TOL

#: Keys of the ``latch`` part of :meth:`SimulationResult.to_dict` (the scenario output).
LATCH_KEYS = ("OmegaC_T", "V_T", "U_T", "impulse", "torque", "energy_loss")


@dataclass(frozen=True)
class SimulationResult:
    """Result of :func:`simulate`; ``maneuver`` and ``latch`` are None when the
    scenario has no such phase."""

    scenario: Scenario
    contact: ContactResult
    maneuver: ManeuverResult | None
    latch: LatchResult | None

    def to_dict(self) -> dict:
        """JSON-ready: ``contact`` and, when present, ``maneuver`` and ``latch``;
        then ``peaks``, ``limits`` and ``meta`` (:mod:`docking.io.report`).

        Units and frames: ``docs/json-output.md``."""
        out: dict[str, Any] = {"contact": self.contact.to_dict()}
        if self.maneuver is not None:
            out["maneuver"] = self.maneuver.to_dict()
        if self.latch is not None:
            d = self.latch.to_dict()
            out["latch"] = {k: d[k] for k in LATCH_KEYS}
        return report.extend(out, self)


def _latch(scenario: Scenario, maneuver: ManeuverResult) -> LatchResult:
    """The latch at the end of ``maneuver``: prescribed q_T, q̇'_T, ν_T, C_T
    (t -> T-) and the integrated Ω_T, V^c_T, all in main axes at T."""
    return latch(
        scenario.main,
        scenario.rendezvous,
        relative_attitude=maneuver.C[-1],
        q=maneuver.q[-1],
        qdot_rel=maneuver.qdot_rel[-1],
        nu=maneuver.nu[-1],
        Omega_T=maneuver.Omega_T,
        VC_T=maneuver.VC_T,
        latch_point=scenario.latch.main_point,
    )


@keeps_interrupts
def simulate(scenario: Scenario | str | Path) -> SimulationResult:
    """Run a scenario: contact, then (if present) the maneuver and the latch.

    ``scenario`` is a :class:`~docking.Scenario`, the name of a built-in
    scenario, or the path of a TOML file.

    Returns
    -------
    SimulationResult
        ``contact`` (a :class:`~docking.ContactResult`: V0, v0 [m/s], Omega0,
        omega0 [rad/s], impulse I_c [N s] and torque τ_c [N m s] on M,
        energy_loss [J], H0c [kg m²/s]; main axes at contact); ``maneuver`` (a
        :class:`~docking.ManeuverResult`, sample index first: t [s], Omega
        [rad/s] and the mechanism_force [N] and mechanism_torque [N m] on M
        about its mass centre, in main axes at t; attitude quaternion and
        rotation_vector θ [rad] relative to the main axes at contact) and
        ``latch`` (a LatchResult: OmegaC_T [rad/s], V_T, U_T [m/s], impulse I_L
        [N s] and torque τ_L [N m s] on M, energy_loss [J]; main axes at T),
        each None when the scenario has no such phase.  For an ``impact``
        contact, ``contact`` also has normal_impulse [N s], friction_impulse
        [N s] (on M), separation_velocity u+, relative_velocity q̇_c [m/s],
        relative_angular_velocity ν0 [rad/s], energy_loss_friction [J], modes
        and separating; a maneuver after it starts from q̇_c and ν0, and
        without [maneuver] the impact is the whole result.  ``to_dict()`` adds the
        loads in port axes about the interface point, ``peaks``, ``limits`` and
        ``meta`` (:mod:`docking.io.report`; key by key in ``docs/json-output.md``).
        Loads act **on M**; on m they are the negatives.

    Raises
    ------
    InputError
        A bad scenario, naming the dotted key (:class:`~docking.ScenarioError`
        with every problem found).
    """
    sc = _as_scenario(scenario)
    problems = sc.problems()
    if problems:
        raise ScenarioError(problems)
    if engine.supports(sc):
        # The engine at N = 1: one function from p to every output (compiled
        # when its library is already in the disk cache).
        # (engine.run checks every output for finiteness, naming the inputs)
        res_c, res_m, res_l = engine.run(sc, compiled="cached")
        return SimulationResult(sc, res_c, res_m, res_l)
    res_c = sc.solve_contact()
    _finite("contact", res_c.to_dict())
    if sc.maneuver is None:
        return SimulationResult(sc, res_c, None, None)

    mv = sc.maneuver
    M, m = float(sc.main.mass), float(sc.rendezvous.mass)
    res_m = integrate(
        main_mass=M,
        main_inertia=sc.main.inertia,
        rendezvous_mass=m,
        rendezvous_inertia=sc.rendezvous.inertia,
        Omega0=res_c.Omega0,
        VC0=cmc_velocity(M, res_c.V0, m, res_c.v0),
        H0c=res_c.H0c,
        motion=sc.motion(),
        forces=mv.forces,
        gravity=mv.gravity,
        samples=mv.samples,
        rtol=mv.rtol,
        method=mv.method,
    )
    _finite("maneuver", res_m.to_dict())
    if sc.relative_form and sc.latch is not None:
        _check_relative_end(sc, res_m)
    res_l = None
    if sc.latch is not None:
        res_l = _latch(sc, res_m)
        _finite("latch", res_l.to_dict())
    return SimulationResult(sc, res_c, res_m, res_l)


def cmc_velocity(M, V, m, v) -> np.ndarray:
    """V^c, Eq. (12), from the generated ``cmc_velocity`` (batched over a leading axis)."""
    gen = load("cmc_velocity")
    args = {
        "M": np.asarray(M, float),
        "V": np.asarray(V, float),
        "m": np.asarray(m, float),
        "v": np.asarray(v, float),
    }
    batch = None if args["V"].ndim == 1 else args["V"].shape[0]
    return evaluate(gen, args, batch)["VC"]


def _check_relative_end(sc: Scenario, res: ManeuverResult) -> None:
    # With q(t) and nu(t) the end of the path is known only after integrating C(t).
    la = sc.latch
    for key, want, got in (
        ("port_position", la.port_position, res.port_position[-1]),
        ("relative_attitude", la.relative_attitude, res.C[-1]),
    ):
        if want is not None:
            scale = max(1.0, float(np.max(np.abs(want))))
            if np.max(np.abs(got - want)) > CONSISTENCY_TOL * scale:
                raise v.InputError(
                    f"latch.{key}",
                    f"differs from the end of the prescribed q(t), nu(t) maneuver: {got.tolist()}",
                )


def _as_scenario(scenario) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, str) and scenario in builtin_names():
        return builtin(scenario)
    if isinstance(scenario, (str, Path)):
        return load_scenario(scenario)
    raise v.InputError(
        "scenario", f"expected a Scenario, a built-in name or a TOML path, got {scenario!r}"
    )


def _finite(phase: str, d: dict) -> None:
    for key, val in d.items():
        if not np.all(np.isfinite(np.asarray(val, dtype=float))):
            raise v.InputError(
                "scenario",
                f"the {phase} phase produced non-finite values in {key!r}: the "
                "scenario is numerically degenerate",
            )
