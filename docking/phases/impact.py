"""TEMPORARY STAND-IN (engine helper, branch engine-impact): NOT the lead's module.

The lead's docking/phases/impact.py replaces this file on merge; nothing else
may be added here.  It implements only ``contact_function()`` of the shared
contract, with the FRICTIONLESS closed form (friction is read and ignored):
u^- and K from the inputs, P_n = -(1 + e) u^-.n / (n^T K n), Pi = P_n n.
"""

from __future__ import annotations

import functools

import casadi as ca

from docking.model.rotations import from_row_major, skew

COMMON = (
    "M",
    "I",
    "U0",
    "Lambda0",
    "m",
    "i",
    "C",
    "u0",
    "lambda0",
    "main_point",
    "rendezvous_point",
)
OUTPUTS = (
    "V0",
    "v0",
    "Omega0",
    "omega0",
    "impulse",
    "torque",
    "energy_loss",
    "H0c",
    "normal_impulse",
    "friction_impulse",
    "separation_velocity",
    "relative_velocity",
    "relative_angular_velocity",
    "energy_loss_friction",
    "mode_codes",
)


@functools.cache
def contact_function() -> ca.Function:
    """STAND-IN: the frictionless impact as ``contact_impact`` (contract signature)."""
    sizes = {"M": 1, "m": 1, "I": 9, "i": 9, "C": 9}
    x = {k: ca.SX.sym(k, sizes.get(k, 3)) for k in COMMON}
    normal, e, mu = ca.SX.sym("normal", 3), ca.SX.sym("restitution"), ca.SX.sym("friction")
    M, m = x["M"], x["m"]
    I_, C = from_row_major(x["I"]), from_row_major(x["C"])
    i_ = C @ from_row_major(x["i"]) @ C.T
    rM, rm = x["main_point"], C @ x["rendezvous_point"]
    Iinv, iinv = ca.inv(I_), ca.inv(i_)
    u_minus = (x["u0"] + ca.cross(x["lambda0"], rm)) - (x["U0"] + ca.cross(x["Lambda0"], rM))
    K = (1 / M + 1 / m) * ca.SX.eye(3) - skew(rm) @ iinv @ skew(rm) - skew(rM) @ Iinv @ skew(rM)
    n = normal / ca.norm_2(normal)
    Pn = -(1 + e) * ca.dot(u_minus, n) / ca.dot(n, K @ n)
    Pi = Pn * n
    V0 = x["U0"] - Pi / M
    v0 = x["u0"] + Pi / m
    Omega0 = x["Lambda0"] - Iinv @ ca.cross(rM, Pi)
    omega0 = x["lambda0"] + iinv @ ca.cross(rm, Pi)

    def energy(V, W, v, w):
        return 0.5 * (M * ca.dot(V, V) + ca.dot(W, I_ @ W) + m * ca.dot(v, v) + ca.dot(w, i_ @ w))

    loss = energy(x["U0"], x["Lambda0"], x["u0"], x["lambda0"]) - energy(V0, Omega0, v0, omega0)
    q = rM - rm  # m's mass centre from M's
    H0c = I_ @ Omega0 + i_ @ omega0 + (M * m / (M + m)) * ca.cross(q, v0 - V0)
    u_plus = u_minus + K @ Pi
    outs = [
        V0,
        v0,
        Omega0,
        omega0,
        -Pi,
        ca.SX.zeros(3),
        loss,
        H0c,
        Pn,
        ca.SX.zeros(3) + 0 * mu,
        u_plus,
        u_plus,
        omega0 - Omega0,
        ca.SX(0),
        ca.SX.zeros(3),
    ]
    args = [x[k] for k in COMMON] + [normal, e, mu]
    return ca.Function(
        "contact_impact", args, outs, [*COMMON, "normal", "restitution", "friction"], list(OUTPUTS)
    )
