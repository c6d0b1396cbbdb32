"""Initial contact (impulsive): the public ``contact`` function.

Evaluates the generated closed forms of Eqs. (1)-(10) (``prescribed``) or of
the appendix (``torque-free``, zero contact torque).  All vectors are in main
axes at the instant of contact.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from docking.engine import api as engine
from docking.model import validate as v
from docking.model.results import ContactResult
from docking.model.vehicle import Vehicle

Model = Literal["prescribed", "torque-free"]
_FUNCTIONS = {"prescribed": "contact_prescribed", "torque-free": "contact_torque_free"}


def contact(
    main: Vehicle,
    rendezvous: Vehicle,
    *,
    main_point: ArrayLike,
    rendezvous_point: ArrayLike,
    relative_velocity: ArrayLike,
    relative_angular_velocity: ArrayLike | None = None,
    model: Model = "prescribed",
) -> ContactResult:
    """Solve the initial-contact phase.

    Parameters
    ----------
    main, rendezvous : the vehicles M and m before contact.
    main_point : contact point C_M from M's mass centre, main axes [m]
        (so P = -main_point).
    rendezvous_point : contact point C_m from m's mass centre, rendezvous axes
        [m] (so p = -C rendezvous_point).
    relative_velocity : q̇_c, velocity of C_m relative to C_M just after
        contact, main axes [m/s], Eq. (3).
    relative_angular_velocity : ν0 = ω0 - Ω0, main axes [rad/s], Eq. (4).
        Required for ``prescribed``; not allowed for ``torque-free``, where it
        is an output (``omega0 - Omega0``).
    model : ``"prescribed"`` (Eqs. 1-10) or ``"torque-free"`` (appendix).

    Every argument may carry one leading batch axis N.

    Returns
    -------
    ContactResult
        All vectors in **main axes at the instant of contact** (the inertial
        reference), shape (3,) or (N, 3):

        - ``V0``, ``v0`` [m/s]: mass-centre velocities of M and m just after contact;
        - ``Omega0``, ``omega0`` [rad/s]: angular velocities Ω0, ω0 just after;
        - ``impulse`` [N s]: the contact impulse I_c **on M**, Eq. (9) (on m: -I_c);
        - ``torque`` [N m s]: the concentrated contact torque τ_c on M, Eq. (10)
          (zero for ``torque-free``);
        - ``energy_loss`` [J]: kinetic energy before minus after (negative when
          the mechanism adds energy); a float, or (N,) for a batch;
        - ``H0c`` [kg m²/s]: system angular momentum about the CMC.

    Raises
    ------
    InputError
        Naming the argument (and, in a batch, the first failing sample).
    """
    if not isinstance(model, str) or model not in _FUNCTIONS:
        raise v.InputError("model", f"must be 'prescribed' or 'torque-free', got {v.short(model)}")
    if not isinstance(main, Vehicle):
        raise v.InputError("main", f"expected a Vehicle, got {type(main).__name__}")
    if not isinstance(rendezvous, Vehicle):
        raise v.InputError("rendezvous", f"expected a Vehicle, got {type(rendezvous).__name__}")
    if np.any(np.abs(main.attitude - np.eye(3)) > v.ROTATION_TOL):
        bad = np.abs(main.attitude - np.eye(3)).reshape(-1, 9).max(axis=1) > v.ROTATION_TOL
        where = f"batch sample {int(np.argmax(bad))}: " if main.attitude.ndim == 3 else ""
        raise v.InputError(
            "main.attitude",
            f"{where}main axes are the reference frame; the main vehicle's attitude "
            "must be the identity (give the rendezvous vehicle's attitude relative to M)",
        )
    args = {
        "M": main.mass,
        "I": main.inertia,
        "U0": main.velocity,
        "Lambda0": main.angular_velocity,
        "m": rendezvous.mass,
        "i": rendezvous.inertia,
        "C": rendezvous.attitude,
        "u0": rendezvous.velocity,
        "lambda0": rendezvous.angular_velocity,
        # shapes now; NaN and inf after the solve (see below), which reads them anyway
        "main_point": v.vector(main_point, "main_point", finite=False),
        "rendezvous_point": v.vector(rendezvous_point, "rendezvous_point", finite=False),
        "qdot_c": v.vector(relative_velocity, "relative_velocity", finite=False),
    }
    extra = [
        ("main_point", args["main_point"], 1),
        ("rendezvous_point", args["rendezvous_point"], 1),
        ("relative_velocity", args["qdot_c"], 1),
    ]
    if model == "prescribed":
        if relative_angular_velocity is None:
            raise v.InputError(
                "relative_angular_velocity",
                "required by the prescribed model (pass [0, 0, 0] for no relative rotation)",
            )
        args["nu0"] = v.vector(relative_angular_velocity, "relative_angular_velocity", finite=False)
        extra.append(("relative_angular_velocity", args["nu0"], 1))
    elif relative_angular_velocity is not None:
        raise v.InputError(
            "relative_angular_velocity",
            "not allowed with model='torque-free': the relative rate follows from zero contact "
            "torque (it is omega0 - Omega0 of the result)",
        )
    fields_ = [*main.batch_fields(), *rendezvous.batch_fields(), *extra]
    batch = v.batch_size(fields_)
    out, finite = engine.closed_form_checked(_FUNCTIONS[model], args, batch)
    if not finite:
        # The compiled kernel tests every input and output of every case as it
        # goes (one pass over memory); only when it flags one, or without it,
        # are the arguments checked for NaN and inf here, naming the first bad
        # case, before the results themselves.
        for name, a, nd in extra:
            v.indexed(v.vector, a, name, nd)
        v.check_finite("contact", out, fields_, batch)
    if batch is None:  # one case: a plain float, not a 0-d array
        out["energy_loss"] = float(np.asarray(out["energy_loss"]).reshape(()))
    return ContactResult(**out)
