"""The whole docking: contact -> maneuver -> latch (:func:`simulate`).

1. Contact (impulsive, Eqs. 1-10), with the prescriptions implied by the
   maneuver at t = 0+ (q̇_c = ṡ(0+), ν0 = ν(0+)); or an ``impact`` (restitution
   and friction), decided by the states before it, whose q̇_c and ν0 start the
   ``from-contact`` profiles of the maneuver (the only profiles allowed after
   it).  Without [maneuver] the impact is reported alone.
2. Maneuver (Eqs. 11-22), integrated from Ω0 and V^c_0 (Eq. 12).
3. Latch (impulsive, Eqs. 23-33) at T, from the prescribed q_T, q̇'_T, ν_T,
   C_T and the integrated Ω_T, V^c_T, all in main axes at T.

A ``compliant`` contact (issue 22) puts the capture ahead of the three:
free flight and bumps until capture (:func:`docking.phases.compliant.capture`).
The probe in its socket is then a ball joint, so the capture is the
appendix's torque-free impulsive contact at the socket (main_point =
capture.point, rendezvous_point = the capturing probe's centre, no relative
velocity of the points after it), in main axes at the capture instant; the
``from-contact`` profiles, the maneuver and the latch then run as for any
contact (:func:`after_capture`).  An escape ends the run at the horizon.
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
from docking.model.compliant_result import CaptureResult
from docking.model.interrupts import keeps_interrupts
from docking.model.vehicle import Vehicle
from docking.phases.contact import ContactResult
from docking.phases.latch import LatchResult, latch
from docking.phases.maneuver import ManeuverResult, integrate
from docking.phases.profiles import CONSISTENCY_TOL

#: [limits] keys that only the compliant contact loads (checked on the capture).
COMPLIANT_LIMITS = ("contact_force",)

#: Keys of the ``latch`` part of :meth:`SimulationResult.to_dict` (the scenario output).
LATCH_KEYS = ("OmegaC_T", "V_T", "U_T", "impulse", "torque", "energy_loss")


@dataclass(frozen=True)
class SimulationResult:
    """Result of :func:`simulate`; ``maneuver`` and ``latch`` are None when the
    scenario has no such phase."""

    scenario: Scenario
    contact: ContactResult | None
    maneuver: ManeuverResult | None
    latch: LatchResult | None
    #: The compliant contact before capture (``model = "compliant"``), else None;
    #: ``contact`` is then the impulsive capture at the socket (None on escape).
    capture: CaptureResult | None = None

    def to_dict(self) -> dict:
        """JSON-ready: ``capture`` (compliant contact), ``contact`` and, when
        present, ``maneuver`` and ``latch``; then ``peaks``, ``limits`` and
        ``meta`` (:mod:`docking.io.report`).

        Units and frames: ``docs/json-output.md``."""
        out: dict[str, Any] = {}
        if self.capture is not None:
            out["capture"] = self.capture.to_dict()
        if self.contact is not None:
            out["contact"] = self.contact.to_dict()
        if self.maneuver is not None:
            out["maneuver"] = self.maneuver.to_dict()
        if self.latch is not None:
            d = self.latch.to_dict()
            out["latch"] = {k: d[k] for k in LATCH_KEYS}
        # (an escape has contact None: report.extend reads only what there is)
        return report.extend(out, self)


def _latch(scenario: Scenario, maneuver: ManeuverResult) -> LatchResult:
    """The latch at the end of ``maneuver``: q_T, q̇'_T, ν_T, C_T (t -> T-;
    prescribed, or for the impedance mechanism the actual ones) and the
    integrated Ω_T, V^c_T, all in main axes at T."""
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
    if sc.contact.model == "compliant":
        return _simulate_compliant(sc)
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
    if getattr(mv, "mechanism", None) is not None:
        return _simulate_impedance(sc, res_c)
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


def _simulate_impedance(sc: Scenario, res_c: ContactResult) -> SimulationResult:
    """The maneuver with the impedance mechanism (issue 23), then the latch
    at the ACTUAL relative state at T (q, q', nu, C integrated, not the
    prescribed ones): the latch absorbs the tracking error.  The end of the
    reference is not checked against [latch]: the actual end differs from it."""
    from docking.phases import mechanism  # local: only impedance scenarios need it

    res_m = mechanism.integrate(**mechanism.mechanism_arguments(sc, res_c))
    _finite("maneuver", res_m.to_dict())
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


# --------------------------------------------------------------------------
# The compliant contact ahead of the three phases (issue 22)


def capture_arguments(sc: Scenario) -> dict[str, Any]:
    """The keyword arguments of :func:`docking.capture` from a compliant
    scenario's [contact] (the keys of the issue's TOML: ``stiffness``,
    ``damping`` | ``restitution``, ``friction``, ``friction_velocity``,
    ``duration``, [[contact.probe]], [[contact.guide]], [contact.capture]) and
    ``rendezvous.position``."""
    if hasattr(sc, "capture_arguments"):  # the io layer's reading of the keys
        return sc.capture_arguments()
    ct = sc.contact

    def table(x):
        if x is None or isinstance(x, dict):
            return x
        if hasattr(x, "to_dict"):
            return x.to_dict()
        return {k: getattr(x, k) for k in vars(x) if not k.startswith("_")}

    position = getattr(sc, "rendezvous_position", None)
    if position is None:
        position = getattr(ct, "position", None)
    friction = getattr(ct, "friction", None)
    fv = getattr(ct, "friction_velocity", None)
    return {
        "position": position,
        "probes": [table(p) for p in (getattr(ct, "probe", None) or getattr(ct, "probes", ()))],
        "guides": [table(g) for g in (getattr(ct, "guide", None) or getattr(ct, "guides", ()))],
        "capture": table(getattr(ct, "capture", None)),
        "stiffness": getattr(ct, "stiffness", None),
        "damping": getattr(ct, "damping", None),
        "restitution": getattr(ct, "restitution", None),
        "friction": 0.0 if friction is None else friction,
        "friction_velocity": 1e-3 if fv is None else fv,
        "duration": getattr(ct, "duration", None),
    }


def _simulate_compliant(sc: Scenario) -> SimulationResult:
    from docking.phases.compliant import capture  # local: only compliant scenarios need it

    kw = capture_arguments(sc)
    samples = sc.maneuver.samples if sc.maneuver is not None else 401
    cap = capture(sc.main, sc.rendezvous, **kw, samples=samples)
    if not cap.captured:
        return SimulationResult(sc, None, None, None, cap)
    res = simulate(after_capture(sc, cap, kw))
    # the result carries the compliant scenario (its keys, its limits: the
    # report reads the capture's from it); the phases after capture are the
    # socket contact's, in main axes at the capture instant
    return SimulationResult(sc, res.contact, res.maneuver, res.latch, cap)


def after_capture(sc: Scenario, cap: CaptureResult, kw: dict[str, Any]) -> Scenario:
    """The scenario that starts at the capture instant: both vehicles' states
    in M's main axes at capture, the torque-free impulsive contact at the
    socket (main_point = capture.point, rendezvous_point = the capturing
    probe's centre, relative velocity of the points zero after it), then
    ``sc``'s maneuver and latch."""
    from docking.io.specs import ContactSpec  # local: the io layer's spec class

    f = cap.final
    CM = np.asarray(f["main_attitude"], dtype=float)
    Cm = np.asarray(f["rendezvous_attitude"], dtype=float)
    C = CM.T @ Cm  # rendezvous axes -> main axes at capture
    main = Vehicle(
        float(sc.main.mass),
        sc.main.inertia,
        velocity=CM.T @ f["main_velocity"],
        angular_velocity=np.asarray(f["main_angular_velocity"], dtype=float),
        name="main",
    )
    rendezvous = Vehicle(
        float(sc.rendezvous.mass),
        sc.rendezvous.inertia,
        velocity=CM.T @ f["rendezvous_velocity"],
        angular_velocity=C @ f["rendezvous_angular_velocity"],
        attitude=_orthonormal(C),
        name="rendezvous",
    )
    probe = kw["probes"][cap.capture_probe]
    contact = ContactSpec(
        main_point=np.asarray(kw["capture"]["point"], dtype=float),
        rendezvous_point=np.asarray(probe["center"], dtype=float),
        model="torque-free",
        relative_velocity=np.zeros(3),
    )
    return Scenario(
        main=main,
        rendezvous=rendezvous,
        contact=contact,
        maneuver=sc.maneuver,
        latch=sc.latch,
        name=sc.name,
        port=sc.port,
        # the compliant contact's own load is not the socket contact's
        limits={k: x for k, x in sc.limits.items() if k not in COMPLIANT_LIMITS}
        if sc.limits
        else sc.limits,
    )


def _orthonormal(C: np.ndarray) -> np.ndarray:
    """The nearest rotation (the product of two integrated attitudes drifts by
    roundoff only; the SVD removes it)."""
    u, _, vt = np.linalg.svd(C)
    return u @ vt
