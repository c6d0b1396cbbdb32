"""Latching (impulsive): the public ``latch`` function.

Evaluates the generated closed form of Eqs. (23)-(33): the two vehicles, in
the state the continuous maneuver leaves them at t = T-, are locked into one
rigid body.  All vectors are in main axes at T.
"""

from __future__ import annotations

from numpy.typing import ArrayLike

from docking.engine import api as engine
from docking.model import validate as v
from docking.model.results import LatchResult
from docking.model.vehicle import Vehicle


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
