"""The results of the impulsive phases (contact, Eqs. (1)-(10); latch,
Eqs. (23)-(33)): plain frozen records, shared by the public functions and the
engine that fills them."""

from __future__ import annotations

from dataclasses import dataclass, fields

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

    def to_dict(self) -> dict:
        """Plain JSON-ready dict with exactly the result's fields."""
        return {f.name: np.asarray(getattr(self, f.name)).tolist() for f in fields(self)}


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
