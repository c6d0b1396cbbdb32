"""Control forces given as a Python force law ``law(t, state)`` (in place of
the Eq. (44) forces, :func:`docking.phases.maneuver.integrate`): the state the
law sees, its resultant, and the CasADi callback that puts it in the ODE."""

from __future__ import annotations

import casadi as ca
import numpy as np

from docking.model.rotations import rotation_vector_np
from docking.phases import forces as fz


class LawCallback(ca.Callback):
    """F and N of a user force law, as a CasADi node (numeric only; finite
    differences if a Jacobian is asked for)."""

    def __init__(self, law, T: float, vs: float, VC0, nx: int):
        ca.Callback.__init__(self)
        self.law = law
        self.T, self.vs, self.VC0 = T, vs, np.asarray(VC0, dtype=float)
        self.nx = nx
        self.construct("force_law", {"enable_fd": True})

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 2

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(1, 1) if i == 0 else ca.Sparsity.dense(self.nx, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(3, 1)

    def eval(self, arg):
        tau = float(arg[0])
        x = np.asarray(arg[1], dtype=float).ravel()
        _, _, F, N = apply_law(self.law, tau * self.T, state(x, self.T, self.vs, self.VC0))
        return [ca.DM(F), ca.DM(N)]


def state(x: np.ndarray, T: float, vs: float, VC0: np.ndarray) -> fz.ManeuverState:
    """The state a force law sees, from the maneuver integrator's scaled state x."""
    q = x[0:4] / np.linalg.norm(x[0:4])
    return fz.ManeuverState(q, x[4:7] / T, VC0 + x[7:10] * vs, rotation_vector_np(q))


def apply_law(law, t: float, state: fz.ManeuverState):
    """(levers, forces, F, N) of ``law`` at t: each force and the resultant on M."""
    levers, forces = fz.evaluate_law(law, t, state)
    F, N = fz.resultant(levers, forces) if len(forces) else (np.zeros(3), np.zeros(3))
    return levers, forces, F, N


__all__ = ["LawCallback", "apply_law", "state"]
