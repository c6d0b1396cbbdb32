"""Latching (impulsive): the public ``latch`` function.

Evaluates the generated closed form of Eqs. (23)-(33): the two vehicles, in
the state the continuous maneuver leaves them at t = T-, are locked into one
rigid body.  All vectors are in main axes at T.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike

from docking import _validate as v
from docking import engine
from docking.vehicle import Vehicle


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
    energy_loss: np.ndarray  #: kinetic energy before minus after latching [J]
    HcT: np.ndarray  #: system angular momentum about the CMC, Eq. (27) [kg m^2/s]

    def to_dict(self) -> dict:
        """Plain JSON-ready dict with exactly the result's fields."""
        return {f.name: np.asarray(getattr(self, f.name)).tolist() for f in fields(self)}


def latch(
    main: Vehicle,
    rendezvous: Vehicle,
    *,
    relative_attitude: ArrayLike,
    q: ArrayLike,
    qdot_rel: ArrayLike,
    nu: ArrayLike,
    Omega_T: ArrayLike,
    VC_T: ArrayLike,
    latch_point: ArrayLike,
) -> LatchResult:
    """Solve the latching phase, Eqs. (23)-(33).

    Parameters
    ----------
    main, rendezvous : the vehicles M and m; only their masses and inertia
        tensors (each in its own axes) are used.
    relative_attitude : C_T, DCM from rendezvous axes to main axes at T.
    q : q_T, m's mass centre relative to M's, main axes at T [m].
    qdot_rel : q̇'_T, velocity of m's mass centre relative to M's as seen in
        main axes, just before latching [m/s].
    nu : ν_T, angular velocity of m relative to M just before latching, main
        axes [rad/s].
    Omega_T : Ω_T, angular velocity of M just before latching, main axes at T
        [rad/s].
    VC_T : V_T^c, velocity of the combined mass centre, main axes at T [m/s]
        (continuous across the latch).
    latch_point : latching point on M from M's mass centre, main axes [m]
        (so P_L = -latch_point).

    Every argument may carry one leading batch axis N.
    """
    if not isinstance(main, Vehicle):
        raise v.InputError("main", f"expected a Vehicle, got {type(main).__name__}")
    if not isinstance(rendezvous, Vehicle):
        raise v.InputError("rendezvous", f"expected a Vehicle, got {type(rendezvous).__name__}")
    named = {
        "relative_attitude": v.rotation(relative_attitude, "relative_attitude"),
        "q": v.vector(q, "q"),
        "qdot_rel": v.vector(qdot_rel, "qdot_rel"),
        "nu": v.vector(nu, "nu"),
        "Omega_T": v.vector(Omega_T, "Omega_T"),
        "VC_T": v.vector(VC_T, "VC_T"),
        "latch_point": v.vector(latch_point, "latch_point"),
    }
    fields_ = [
        (f"{main.name}.mass", main.mass, 0),
        (f"{main.name}.inertia", main.inertia, 2),
        (f"{rendezvous.name}.mass", rendezvous.mass, 0),
        (f"{rendezvous.name}.inertia", rendezvous.inertia, 2),
        *((name, a, 2 if name == "relative_attitude" else 1) for name, a in named.items()),
    ]
    batch = v.batch_size(fields_)
    args = {
        "M": main.mass,
        "I": main.inertia,
        "m": rendezvous.mass,
        "i": rendezvous.inertia,
        "C_T": named["relative_attitude"],
        "q_T": named["q"],
        "qdot_rel_T": named["qdot_rel"],
        "nu_T": named["nu"],
        "Omega_T": named["Omega_T"],
        "VC_T": named["VC_T"],
        "latch_point": named["latch_point"],
    }
    out = engine.closed_form("latch", args, batch)
    v.check_finite("latch", out, fields_, batch)
    return LatchResult(**out)
