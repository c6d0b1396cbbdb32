"""The paper's two examples as 3-D inputs to :func:`docking.contact`.

Run ``python -m docking.examples`` (``make demo``) to print their contact
results next to the paper's closed forms.

Example 1 (Figs. 4-5): two identical vehicles side by side, drawn together.
Example 2 (Figs. 6-7): front-to-back, m misaligned by delta0 and rotated in.
Parameter values are ours (the paper gives none); the geometry is the paper's.
"""

from __future__ import annotations

import math

import numpy as np

from docking.contact import contact
from docking.vehicle import Vehicle

EXAMPLE_1 = dict(
    M=1000.0,  # kg, each vehicle
    I=2000.0,  # kg m^2 about the mass centre, normal to the plane (I_33)
    a=1.0,  # m, along X1 from each mass centre to the clamp
    b=2.0,  # m, along X2 from each mass centre to the clamp
    U0=0.5,  # m/s, common velocity along E1
    lambda0=0.01,  # rad/s, rate of the lower vehicle m
    closing_rate=0.1,  # m/s, the paper's nu in Eq. (35b)
)
EXAMPLE_2 = dict(
    M=5000.0,
    I=20000.0,
    m=1000.0,
    i=1500.0,
    a=3.0,  # m, M's mass centre to the contact point along E1
    b=2.0,  # m, m's mass centre to its tip
    delta0=math.radians(10.0),
    U0=0.2,
    u0=0.25,
    rotation_rate=0.02,  # rad/s, the paper's mu0: nu0 = [-mu0]
)


def _planar_inertia(i33: float) -> np.ndarray:
    # In-plane moments chosen so the tensor is a valid rigid body; only I_33
    # enters the planar motion.
    return np.diag([0.6 * i33, 0.6 * i33, i33])


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def example_1_contact():
    p = EXAMPLE_1
    main = Vehicle(p["M"], _planar_inertia(p["I"]), [p["U0"], 0, 0], name="main")
    rdv = Vehicle(
        p["M"], _planar_inertia(p["I"]), [p["U0"], 0, 0], [0, 0, p["lambda0"]], name="rendezvous"
    )
    # P = [-a, b] and p = [-a, -b] (Eq. 35a) from the contact point.
    return contact(
        main,
        rdv,
        main_point=[p["a"], -p["b"], 0],
        rendezvous_point=[p["a"], p["b"], 0],
        relative_velocity=[0, p["closing_rate"], 0],
        relative_angular_velocity=[0, 0, 0],
    )


def example_2_contact():
    p = EXAMPLE_2
    d = p["delta0"]
    main = Vehicle(p["M"], _planar_inertia(p["I"]), [p["U0"], 0, 0], name="main")
    rdv = Vehicle(
        p["m"],
        _planar_inertia(p["i"]),
        [p["u0"] * math.cos(d), p["u0"] * math.sin(d), 0],
        attitude=_rz(d),
        name="rendezvous",
    )
    # P = [a, 0]; p = [-b cos d0, -b sin d0] = -C [b, 0, 0] (Eq. 49a).
    return contact(
        main,
        rdv,
        main_point=[-p["a"], 0, 0],
        rendezvous_point=[p["b"], 0, 0],
        relative_velocity=[0, 0, 0],
        relative_angular_velocity=[0, 0, -p["rotation_rate"]],
    )


def main() -> None:
    np.set_printoptions(precision=6, suppress=True)
    for title, res in (
        ("Paper example 1 (side-by-side, Eq. 37)", example_1_contact()),
        ("Paper example 2 (front-to-back, Eq. 51)", example_2_contact()),
    ):
        print(title)
        for key, val in res.to_dict().items():
            print(f"  {key:12s} {np.asarray(val)}")
        print()


if __name__ == "__main__":
    main()
