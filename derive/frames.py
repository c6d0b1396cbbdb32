"""Small physics and kinematics shared by every phase, emitted once.

- ``cmc_velocity``: Eq. (12), the velocity of the combined mass centre (CMC),
  solved from the definition of the CMC (the system's momentum is that of its
  total mass moving with the CMC).  The maneuver starts from it (V^c_0 from
  V0, v0 after contact).
- ``quaternion_dcm``: the DCM of M's attitude quaternion (scalar first, main
  axes at t -> main axes at contact), read off the sandwich product in
  :func:`derive.kinematics.quat_dcm`.  The runtime takes every quaternion ->
  DCM conversion from here (SX graphs and numbers alike).

Neither belongs to one paper phase, so neither is exported to LaTeX.
"""

from __future__ import annotations

import sympy as sp

from derive.bodies import RigidBody, scalar, translation
from derive.closed_form import ClosedForm, Port
from derive.kinematics import quat_dcm
from derive.registry import register


@register("cmc_velocity")
def cmc_velocity() -> ClosedForm:
    """Eq. (12): V^c from M V + m v = (M + m) V^c."""
    main = RigidBody.symbolic("M", "M", "I")
    rdv = RigidBody.symbolic("m", "m", "i")
    V, v, Vc = translation("V"), translation("v"), translation("VC")
    momentum = main.mass * V + rdv.mass * v - (main.mass + rdv.mass) * Vc
    sol = sp.solve(list(momentum), list(Vc), dict=True)[0]
    VC = sp.Matrix([sp.factor(sol[c]) for c in Vc])
    return ClosedForm(
        name="cmc_velocity",
        module=__name__,
        summary="Velocity of the combined mass centre from both vehicles' velocities, Eq. (12)",
        inputs=[
            Port("M", sp.Matrix([main.mass]), "mass of M [kg]", "M"),
            Port("V", V, "velocity of M's mass centre, main axes [m/s]", r"\mathbf{V}"),
            Port("m", sp.Matrix([rdv.mass]), "mass of m [kg]", "m"),
            Port("v", v, "velocity of m's mass centre, main axes [m/s]", r"\mathbf{v}"),
        ],
        outputs=[Port("VC", VC, "velocity of the CMC, Eq. (12) [m/s]", r"\mathbf{V}^c")],
    )


@register("quaternion_dcm")
def quaternion_dcm() -> ClosedForm:
    """DCM of a unit quaternion (scalar first): v_contact = R v_t."""
    quat = sp.Matrix([scalar(f"quat_{k}") for k in (1, 2, 3, 4)])
    return ClosedForm(
        name="quaternion_dcm",
        module=__name__,
        summary="Direction-cosine matrix of a unit attitude quaternion (scalar first)",
        inputs=[Port("quat", quat, "unit quaternion, scalar first", r"\mathbf{q}")],
        outputs=[
            Port(
                "R",
                quat_dcm(quat),
                "DCM, main axes at t -> main axes at contact (row-major)",
                r"\mathbf{R}",
            )
        ],
    )
