"""The results of the three phases (contact, Eqs. (1)-(10); the maneuver,
Eqs. (11)-(22); latch, Eqs. (23)-(33)): plain frozen records, shared by the
public functions and the engine that fills them."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import ClassVar

import numpy as np


@dataclass(frozen=True)
class ContactResult:
    """State just after contact, and the loads on M.  Arrays carry a leading
    batch axis when the inputs did."""

    V0: np.ndarray  #: velocity of M after contact [m/s]
    v0: np.ndarray  #: velocity of m after contact [m/s]
    Omega0: np.ndarray  #: angular velocity of M after contact [rad/s]
    omega0: np.ndarray  #: angular velocity of m after contact [rad/s]
    impulse: np.ndarray  #: contact impulse I_c on M, Eq. (9) [N s]
    torque: np.ndarray  #: concentrated contact torque tau_c on M, Eq. (10) [N m s]
    energy_loss: float | np.ndarray  #: kinetic energy before minus after [J]; (N,) for a batch

    def __post_init__(self) -> None:
        # one case: a plain float, not a 0-d array (whichever path built the result)
        e = np.asarray(self.energy_loss)
        if e.ndim == 0:
            object.__setattr__(self, "energy_loss", float(e))

    H0c: np.ndarray  #: system angular momentum about the CMC [kg m^2/s]
    # The point impact (model "impact") only; None for the other models.
    normal_impulse: float | np.ndarray | None = None  #: P_n = Pi.n >= 0 [N s]
    friction_impulse: np.ndarray | None = None  #: tangential part of the impulse on M [N s]
    separation_velocity: np.ndarray | None = None  #: u+, contact points after impact [m/s]
    relative_velocity: np.ndarray | None = None  #: qdot_c after impact (= u+) [m/s]
    relative_angular_velocity: np.ndarray | None = None  #: nu0 = omega0 - Omega0 [rad/s]
    energy_loss_friction: float | np.ndarray | None = None  #: dissipated by friction [J]
    modes: tuple[str, ...] | list[tuple[str, ...]] | None = None  #: "slip", "stick", "reversal"
    separating: bool | np.ndarray | None = None  #: u+.n > 0

    def to_dict(self) -> dict:
        """Plain JSON-ready dict with the result's fields (the impact's only
        for an impact): ``modes`` as lists of strings, ``separating`` as bools."""
        out = {}
        for f in fields(self):
            val = getattr(self, f.name)
            if val is None:
                continue
            if f.name == "modes":
                out[f.name] = list(val) if isinstance(val, tuple) else [list(m) for m in val]
            else:
                out[f.name] = np.asarray(val).tolist()
        return out


@dataclass(frozen=True)
class LatchResult:
    """State after latching and the latch loads on M, all in main axes at T.
    Arrays carry a leading batch axis when the inputs did."""

    OmegaC_T: np.ndarray  #: Ω_T^c, angular velocity of the latched vehicle, Eq. (29) [rad/s]
    V_T: np.ndarray  #: velocity of M just before latching, Eq. (24) [m/s]
    U_T: np.ndarray  #: velocity of M just after latching, Eq. (30) [m/s]
    R_T: np.ndarray  #: M's mass centre from the CMC, Eq. (15) [m]
    qdot_T: np.ndarray  #: q̇_T, inertial velocity of m relative to M, Eq. (25) [m/s]
    impulse: np.ndarray  #: latch impulse I_L on M, Eq. (31) [N s]
    torque: np.ndarray  #: concentrated latch torque τ_L on M, Eq. (32) [N m s]
    energy_loss: float | np.ndarray  #: kinetic energy lost at latching [J]; (N,) for a batch

    def __post_init__(self) -> None:
        # one case: a plain float, not a 0-d array (whichever path built the result)
        e = np.asarray(self.energy_loss)
        if e.ndim == 0:
            object.__setattr__(self, "energy_loss", float(e))

    HcT: np.ndarray  #: system angular momentum about the CMC, Eq. (27) [kg m^2/s]

    def to_dict(self) -> dict:
        """Plain JSON-ready dict with exactly the result's fields."""
        return {f.name: np.asarray(getattr(self, f.name)).tolist() for f in fields(self)}


@dataclass(frozen=True)
class ManeuverResult:
    """M's motion during the maneuver, sampled on the output grid.

    Vectors are in main axes at the sample's instant unless noted.  Arrays have
    the sample index first.  ``to_dict()`` returns the keys of the scenario
    output (``t`` ... ``VC_T``); the other fields are for analysis.
    """

    t: np.ndarray  #: sample times [s], 0 ... T
    Omega: np.ndarray  #: angular velocity of M [rad/s]
    attitude: np.ndarray  #: quaternion, scalar-first, main axes at t -> at contact
    rotation_vector: np.ndarray  #: θ, M's rotation since contact [rad]
    control_force: np.ndarray  #: (samples, K, 3) each control force on M [N]
    mechanism_force: np.ndarray  #: force of the docking mechanism on M [N]
    mechanism_torque: np.ndarray  #: mechanism torque on M about its mass centre [N m]
    Omega_T: np.ndarray  #: Ω at T, main axes at T [rad/s]
    VC_T: np.ndarray  #: CMC velocity at T, main axes at T [m/s]
    VC: np.ndarray = field(repr=False)  #: CMC velocity, main axes at contact [m/s]
    hc: np.ndarray = field(repr=False)  #: system angular momentum about the CMC [kg m^2/s]
    Hc: np.ndarray = field(repr=False)  #: hc in main axes at contact [kg m^2/s]
    port_position: np.ndarray = field(repr=False)  #: s(t) [m]
    q: np.ndarray = field(repr=False)  #: m's mass centre from M's [m]
    qdot_rel: np.ndarray = field(repr=False)  #: q̇' [m/s]
    C: np.ndarray = field(repr=False)  #: (samples, 3, 3) m's attitude relative to M
    nu: np.ndarray = field(repr=False)  #: ν [rad/s]
    lever_arm: np.ndarray = field(repr=False)  #: (samples, K, 3) lever arms of the forces [m]
    #: "prescribed" (the paper's, Eqs. 11-22) or "impedance" (issue 23: a
    #: spring-damper tracks the prescription; q ... nu are then the actual state).
    mechanism: str = "prescribed"
    #: Impedance only: C_p^T (s - s_ref), the port's position error, port axes [m].
    tracking_position: np.ndarray | None = field(default=None, repr=False)
    #: Impedance only: rotvec(C C_ref^T), the port's angle error, port axes [rad].
    tracking_angle: np.ndarray | None = field(default=None, repr=False)
    #: Impedance only: m's angular velocity, rendezvous axes [rad/s].
    omega: np.ndarray | None = field(default=None, repr=False)

    #: The keys of the scenario output, ``to_dict()``.
    KEYS: ClassVar[tuple[str, ...]] = (
        "t",
        "Omega",
        "attitude",
        "rotation_vector",
        "control_force",
        "mechanism_force",
        "mechanism_torque",
        "Omega_T",
        "VC_T",
    )

    #: The keys ``to_dict()`` adds for the impedance mechanism.
    TRACKING_KEYS: ClassVar[tuple[str, ...]] = ("tracking_position", "tracking_angle")

    def to_dict(self) -> dict:
        """JSON-ready dict of the scenario output keys (and, for the
        impedance mechanism, the tracking errors)."""
        keys = self.KEYS + (self.TRACKING_KEYS if self.mechanism == "impedance" else ())
        return {k: np.asarray(getattr(self, k)).tolist() for k in keys}

    def __repr__(self) -> str:
        # The time histories are thousands of numbers: show their extent, not them.
        t = np.asarray(self.t)
        n = np.asarray(self.Omega).shape
        end = f"t = 0 ... {float(t[-1]):g} s" if t.size else "no samples"
        omega = np.array2string(np.asarray(self.Omega_T), precision=6)
        return f"ManeuverResult({n[0] if n else 0} samples, {end}, Omega_T = {omega} rad/s)"
