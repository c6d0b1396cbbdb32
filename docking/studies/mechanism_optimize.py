"""``optimize`` of an impedance-mechanism docking (issue 23): the six dampings
(c_t then c_r, port axes) that minimise the peak port force, within bounds.

The objective ``peak-port-force`` is max over the samples of |port_force| =
|C_pᵀ f_M| = |f_M| (the mechanism force on M; a rotation keeps the norm), the
report's ``peak_port_force`` on the same grid.  It is solved as the epigraph

    min z  s.t.  |f_M(t_k)|² / F0² <= z  at every sample t_k,  lower <= c <= upper

(F0 the scenario's own peak, so z is about 1), by IPOPT with a limited-memory
Hessian; the constraints' Jacobian is exact algorithmic differentiation
through the mechanism's integrator (CasADi's forward sensitivities of
:mod:`docking.phases.mechanism`'s integrator, in the VM).  The maneuver's
profiles, the stiffness and everything else stay as given.  The dampings are
scaled by their nominal values (1 N s/m or N m s/rad where a nominal is 0).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import casadi as ca
import numpy as np

from docking.io.scenario import Scenario
from docking.model import notices
from docking.model.validate import InputError, short
from docking.phases import mechanism as mech
from docking.studies.optimization_result import OptimizationError, OptimizationResult

#: The objectives this module solves (|port_force| = |f_M|, so both are the same number).
OBJECTIVES = ("peak-port-force", "peak-force")
#: Default bounds on each damping, as factors of its nominal value.
DEFAULT_FACTORS = (0.1, 10.0)
_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def _bounds(bounds, c0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper), each 6 dampings [SI]; ``bounds`` None (DEFAULT_FACTORS
    times the nominal) or (lower, upper), each a number or 6 numbers >= 0."""
    if bounds is None:
        return DEFAULT_FACTORS[0] * c0, DEFAULT_FACTORS[1] * c0
    if not isinstance(bounds, Sequence) or isinstance(bounds, str) or len(bounds) != 2:
        raise InputError("damping_bounds", f"expected (lower, upper), got {short(bounds)}")
    out = []
    for name, b in zip(("lower", "upper"), bounds, strict=True):
        try:
            a = np.broadcast_to(np.asarray(b, dtype=float), (6,)).copy()
        except (TypeError, ValueError):
            raise InputError(
                f"damping_bounds.{name}", f"expected a number or 6 numbers, got {short(b)}"
            ) from None
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise InputError(f"damping_bounds.{name}", f"must be finite and >= 0, got {a.tolist()}")
        out.append(a)
    lo, hi = out
    if np.any(lo > hi):
        raise InputError("damping_bounds", f"lower {lo.tolist()} exceeds upper {hi.tolist()}")
    return lo, hi


def with_damping(sc: Scenario, c: np.ndarray) -> Scenario:
    mv = sc.maneuver
    mechanism = dataclasses.replace(mv.mechanism, damping=np.asarray(c, dtype=float))
    return dataclasses.replace(sc, maneuver=dataclasses.replace(mv, mechanism=mechanism))


def peak_port_force(sc: Scenario) -> float:
    """max over the samples of |port_force| (= |f_M|) of ``simulate(sc)``."""
    from docking.phases.simulate import simulate

    return float(np.max(np.linalg.norm(simulate(sc).maneuver.mechanism_force, axis=1)))


def optimize_damping(
    sc: Scenario,
    objective: str = "peak-port-force",
    *,
    bounds=None,
    verbose: bool = False,
    max_iter: int = 100,
    tol: float = 1e-6,
) -> OptimizationResult:
    """The dampings of ``sc`` (with ``[maneuver.mechanism]``) minimising the
    peak port force (module docstring).  ``bounds``: (lower, upper) dampings
    [N s/m x3, N m s/rad x3], each a number or 6 numbers (default 0.1 and 10
    times the scenario's).  Raises :class:`OptimizationError` when IPOPT fails."""
    if objective not in OBJECTIVES:
        raise InputError(
            "objective",
            f"with maneuver.mechanism, optimize tunes the dampings for "
            f"{' or '.join(OBJECTIVES)}, got {objective!r}",
        )
    kw = mech.mechanism_arguments(sc, sc.solve_contact())
    pb = mech.problem(**kw)
    c0 = np.asarray(pb.P[mech.DAMPING], dtype=float)
    lo, hi = _bounds(bounds, c0)
    scale = np.where(c0 > 0, c0, 1.0)
    notices.say(
        "building the peak-port-force problem over the six dampings (the impedance "
        "maneuver and its sensitivities as one CasADi graph) before IPOPT starts..."
    )
    w = ca.MX.sym("w", 6)
    P = ca.vertcat(pb.P[: mech.DAMPING.start], scale * w, pb.P[mech.DAMPING.stop :])
    xs = pb.integrator(x0=pb.x0, p=P)["xf"]
    grid = ca.DM(np.linspace(0.0, 1.0, pb.samples)).T
    F = pb.outputs.call({"tau": grid, "x": xs, "P": P})["mechanism_force"]
    sq = ca.sum1(F * F).T  # |f_M|² at every sample
    F0 = peak_port_force(sc)
    F0 = F0 if F0 > 0 else 1.0
    z = ca.MX.sym("z")
    nlp = {"x": ca.vertcat(w, z), "f": z, "g": sq / F0**2 - z}
    opts = {
        "ipopt.hessian_approximation": "limited-memory",
        "ipopt.max_iter": int(max_iter),
        "ipopt.tol": float(tol),
        # the Jacobian is the adaptive integrator's forward sensitivity, exact
        # to about its tolerance, not to the last bit of the computed peak: a
        # floor on the dual infeasibility, so an acceptable level ends the search
        "ipopt.acceptable_tol": 1e-3,
        "ipopt.acceptable_iter": 5,
        "ipopt.acceptable_obj_change_tol": 1e-6,
        "ipopt.print_level": 5 if verbose else 0,
        "print_time": False,
        "ipopt.sb": "yes",
    }
    solver = ca.nlpsol("mechanism_damping", "ipopt", nlp, opts)
    w0 = np.clip(c0, lo, hi) / scale
    t0 = time.perf_counter()
    sol = solver(
        x0=np.concatenate([w0, [1.0]]),
        lbx=np.concatenate([lo / scale, [-np.inf]]),
        ubx=np.concatenate([hi / scale, [np.inf]]),
        ubg=0.0,
    )
    stats = solver.stats()
    status = {
        "return_status": stats.get("return_status"),
        "success": stats.get("return_status") in _SUCCESS,
        "iterations": int(stats.get("iter_count", 0)),
        "time": time.perf_counter() - t0,
        "solver": "ipopt (limited-memory Hessian), the six dampings",
    }
    if not status["success"]:
        raise OptimizationError(
            "objective",
            f"IPOPT did not converge on the dampings ({status['return_status']})",
            status,
        )
    c = np.clip(scale * np.asarray(sol["x"], dtype=float)[:6, 0], lo, hi)
    best = with_damping(sc, c)
    return OptimizationResult(
        name=objective,
        unit="N",
        objective=peak_port_force(best),
        baseline=peak_port_force(sc),
        scenario=best,
        baseline_scenario=sc,
        status=status,
        limits={},
        degree=0,
        keep_ends=True,
    )


__all__ = ["DEFAULT_FACTORS", "OBJECTIVES", "optimize_damping", "peak_port_force", "with_damping"]
