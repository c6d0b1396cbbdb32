"""Optimal maneuver design: shape the prescribed relative motion to minimise a load.

:func:`optimize` replaces a scenario's translation and rotation profiles by
Bézier profiles of a chosen degree (:class:`docking.phases.bezier.Bezier`: the
port path s(t) per axis, and the rotation angle about the fixed axis of
C(T) C(0)^T) and chooses their control points with IPOPT (``casadi.nlpsol``)
on the docking engine's differentiable function (:mod:`docking.engine.core`): the
decision variables are slots of the engine's parameter vector p, and the
gradients go through the integrator's sensitivities.  Nothing of the docking
is rebuilt here.

Objectives (the value reported is in the unit given; the solver minimises
the square of the norms, which has the same minimiser and is smooth):

=================  =======================================================  ==========
``force-l2``       ∫₀ᵀ |f_M|² dt, f_M the mechanism force on M               N² s
``torque-l2``      ∫₀ᵀ |n_M|² dt, n_M the mechanism torque on M about its   N² m² s
                   mass centre
``peak-force``     max_t |f_M(t)|, as the epigraph min z s.t.               N
                   |f_M(t_k)|² <= z at every sample (smooth, not a max)
``peak-torque``    max_t |n_M(t)|, likewise                                 N m
``peak-port-force`` max_t |port_force(t)| = |C_pᵀ f_M(t)| = |f_M(t)|        N
                   (with ``[maneuver.mechanism]``: over the six dampings,
                   :mod:`docking.studies.mechanism_optimize`)
``attitude``       |θ_T|, M's rotation at T (its rotation vector since      rad
                   contact)
``latch-impulse``  |I_L|, the latch impulse on M, Eq. (31)                  N s
``latch-torque``   |τ_L|, the concentrated latch torque on M, Eq. (32)      N m s
=================  =======================================================  ==========

The integrals are composite Simpson sums on the engine's output grid (its
sample count made odd), exact for the polynomial integrands of a 1-D docking
up to degree 3 and accurate to the integrator's tolerance otherwise.

``keep_ends=True`` (default) keeps the first two and the last two control
points of each profile at their baseline values: the start and end positions
and attitudes, and the velocities and rates at 0+ and T-, so the contact and
latch prescriptions (q̇_c = ṡ(0+), ν0 = ν(0+); q_T, q̇'_T, ν_T, C_T) are the
scenario's and only the maneuver in between is designed.  With
``keep_ends=False`` only the end positions and attitudes are kept (with a
torque-free contact the start rate stays, since it follows from the contact).
A profile ``"none"`` stays ``"none"``.

``limits`` (magnitudes, SI units): ``stroke`` |s(t) - s(0)| [m], ``speed``
|ṡ(t)| [m/s], ``rate`` |ν(t)| [rad/s], ``acceleration`` |s̈(t)| [m/s²],
``angular-acceleration`` |ν̇(t)| [rad/s²] (kinematic, constrained on a grid
of :data:`KINEMATIC_POINTS` instants), ``force`` |f_M(t)| [N] and ``torque``
|n_M(t)| [N m] (constrained at the engine's samples, at least
:data:`LOAD_LIMIT_SAMPLES` of them).  Each is imposed with a
relative margin :data:`LIMIT_MARGIN`, and checked after the fact on a grid
:data:`CHECK_FACTOR` times finer (``OptimizationResult.limits``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from docking.engine import api as engine
from docking.io.scenario import Scenario, builtin, builtin_dict, builtin_names, read_toml
from docking.model import notices, solver_output
from docking.model.interrupts import keeps_interrupts
from docking.model.validate import InputError, choice, scalar, short
from docking.phases import bezier as bz
from docking.phases import profiles as pf
from docking.studies.optimization_result import (
    LIMITS,
    OBJECTIVES,
    OptimizationError,
    OptimizationResult,
)

_LOAD_OBJECTIVES = ("force-l2", "torque-l2", "peak-force", "peak-torque", "peak-port-force")
_KINEMATIC = ("stroke", "speed", "rate", "acceleration", "angular-acceleration")

#: Instants of the kinematic limit constraints over [0, T].
KINEMATIC_POINTS = 401
#: Limits are imposed as (1 - LIMIT_MARGIN) * limit, so that they hold between
#: the constrained instants too.
LIMIT_MARGIN = 1e-3
#: Least number of engine samples on which force and torque limits are imposed.
LOAD_LIMIT_SAMPLES = 201
#: The after-the-fact check uses a grid this many times finer.
CHECK_FACTOR = 4

_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_INFEASIBLE = (
    "Infeasible_Problem_Detected",
    "Restoration_Failed",
    "Search_Direction_Becomes_Too_Small",
    "Error_In_Step_Computation",
)
_REASONS = {
    "Infeasible_Problem_Detected": "the limits cannot all be met (infeasible)",
    "Maximum_Iterations_Exceeded": "the solver reached its iteration limit",
    "Restoration_Failed": "the solver could not restore feasibility (limits too tight?)",
    "Invalid_Number_Detected": "the docking became non-finite during the search",
    "Error_In_Step_Computation": "the solver could not compute a step",
    "Maximum_CpuTime_Exceeded": "the solver reached its time limit",
}


# --------------------------------------------------------------------------
# the design space
# --------------------------------------------------------------------------


def _as_scenario(scenario) -> tuple[Scenario, dict | None]:
    if isinstance(scenario, Scenario):
        return scenario, None
    if isinstance(scenario, str) and scenario in builtin_names():
        return builtin(scenario), builtin_dict(scenario)
    if isinstance(scenario, (str, Path)):
        raw = read_toml(scenario)
        return Scenario.from_dict(raw, name=Path(scenario).stem), raw
    raise InputError(
        "scenario", f"expected a Scenario, a built-in name or a TOML path, got {scenario!r}"
    )


def _motion_slot(name: str) -> slice:
    k = 0
    for nm, size, _, _ in pf.PARAMETERS:
        if nm == name:
            return slice(k, k + size)
        k += size
    raise KeyError(name)


def _blend_fit(kind: str, degree: int) -> np.ndarray:
    """Bernstein coefficients of a built-in blend at ``degree``: exact when the
    degree allows it, else the end values and slopes kept and the interior
    fitted by least squares."""
    try:
        return bz.bezier_blend_points(kind, degree)
    except ValueError:
        pass
    n = degree
    tau = np.linspace(0.0, 1.0, 201)
    f = pf.blend(kind, tau)
    h = 1e-6
    d0 = (pf.blend(kind, h) - pf.blend(kind, 0.0)) / h
    d1 = (pf.blend(kind, 1.0) - pf.blend(kind, 1.0 - h)) / h
    c = np.zeros(n + 1)
    c[0], c[-1] = pf.blend(kind, 0.0), pf.blend(kind, 1.0)
    if n >= 3:
        c[1], c[-2] = c[0] + d0 / n, c[-1] - d1 / n
    B = np.array(bz.bernstein(n, tau)).T
    fixed = [0, n] if n < 3 else [0, 1, n - 1, n]
    free = [k for k in range(n + 1) if k not in fixed]
    if free:
        rhs = f - B[:, fixed] @ c[fixed]
        c[free] = np.linalg.lstsq(B[:, free], rhs, rcond=None)[0]
    return c


def _bezier_profiles(sc: Scenario, degree: int) -> tuple[object, object]:
    """The scenario's profiles as Bézier profiles of ``degree`` (``"none"`` kept)."""
    mv = sc.maneuver
    params = sc.motion().params
    s0, sT = params[_motion_slot("main_point")], params[_motion_slot("port_position")]
    axis, angle = params[_motion_slot("axis")], float(params[_motion_slot("angle")][0])
    out = []
    for key, val in (("translation", mv.translation), ("rotation", mv.rotation)):
        if isinstance(val, str) and val == "none":
            out.append("none")
            continue
        if isinstance(val, bz.Bezier):
            if val.degree > degree:
                raise InputError(
                    "degree",
                    f"the scenario's {key} is a degree-{val.degree} Bezier: "
                    f"give --degree {val.degree} or more",
                )
            pts = bz.elevate(val.points, degree)
        else:
            f = _blend_fit(val, degree)
            pts = s0 + np.outer(f, sT - s0) if key == "translation" else angle * f
        out.append(bz.Bezier(pts) if key == "translation" else bz.Bezier(pts, axis))
    return out[0], out[1]


def _with_profiles(sc: Scenario, translation, rotation, samples: int | None = None) -> Scenario:
    mv = dataclasses.replace(
        sc.maneuver,
        translation=translation,
        rotation=rotation,
        samples=sc.maneuver.samples if samples is None else samples,
    )
    return dataclasses.replace(sc, maneuver=mv)


@functools.cache
def _kinematics(translation: str, rotation: str) -> ca.Function:
    """s, ṡ, s̈, ν, ν̇ of a profile pair at one instant (AD in t of the profile function)."""
    fn = pf.profile_function(translation, rotation)
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", pf.n_params(translation, rotation))
    o = fn.call({"t": t, "p": p, "c": ca.SX(0, 1)})
    sddot = ca.jacobian(o["sdot"], t)
    return ca.Function(
        "kinematics",
        [t, p],
        [o["s"], o["sdot"], sddot, o["nu"], o["nudot"]],
        ["t", "p"],
        ["s", "sdot", "sddot", "nu", "nudot"],
    )


def _simpson(n: int) -> np.ndarray:
    """Composite Simpson weights on n (odd) points over [0, 1]."""
    w = np.ones(n)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    return w / (3.0 * (n - 1))


def _sq(v):
    return ca.sum1(v * v)


def _loads(name: str, out: Mapping[str, Any], T) -> Any:
    """The squared objective (integral, squared peak samples or squared norm)."""
    if name in ("force-l2", "torque-l2"):
        key = "maneuver_mechanism_force" if name == "force-l2" else "maneuver_mechanism_torque"
        v = out[key]
        return T * ca.mtimes(_sq(v), ca.DM(_simpson(v.shape[1])))
    if name in ("peak-force", "peak-torque", "peak-port-force"):
        # |port_force| = |C_p^T f_M| = |f_M|: the port's axes do not change the norm
        key = "maneuver_mechanism_torque" if name == "peak-torque" else "maneuver_mechanism_force"
        return _sq(out[key])  # one row: |load|^2 at each sample
    if name == "attitude":
        return _sq(out["maneuver_rotation_vector"][:, -1])
    if name == "latch-impulse":
        return _sq(out["latch_impulse"])
    if name == "latch-torque":
        return _sq(out["latch_torque"])
    raise AssertionError(name)


def _value(name: str, sq) -> float:
    """The reported objective from the squared form of :func:`_loads`."""
    a = np.asarray(ca.DM(sq), dtype=float).ravel()
    if name.endswith("-l2"):
        return float(a[0])
    return float(math.sqrt(max(float(np.max(a)), 0.0)))


@dataclass
class _Problem:
    st: engine.Structure
    p0: np.ndarray
    free: np.ndarray  # indices into p
    scale: np.ndarray  # of each decision variable
    kin_index: list[slice]  # motion parameters within p, in profile order


def _problem(sc_b: Scenario, keep_ends: bool) -> _Problem:
    st = engine.structure(sc_b)
    p0 = engine.pack(sc_b, st)
    slots = {s.name: s for s in engine.layout(st)}
    free: list[int] = []
    scale: list[float] = []
    mv = sc_b.maneuver
    s0 = p0[slots["main_point"].start : slots["main_point"].stop]
    sT = p0[slots["port_position"].start : slots["port_position"].stop]
    length = max(float(np.linalg.norm(sT - s0)), 1e-3 * max(float(np.linalg.norm(s0)), 1.0))
    for key, slot_name in (("translation", "translation_points"), ("rotation", "rotation_points")):
        b = getattr(mv, key)
        if not isinstance(b, bz.Bezier) or slot_name not in slots:
            continue
        n = b.degree
        first = 2 if (keep_ends or (key == "rotation" and st.model == "torque-free")) else 1
        last = n - 2 if keep_ends else n - 1
        width = 3 if key == "translation" else 1
        sl = slots[slot_name]
        if key == "translation":
            unit = length
        else:
            unit = max(abs(float(b.points[-1])), float(np.max(np.abs(b.points))), 1e-3)
        for j in range(first, last + 1):  # control point j is interior index j - 1
            for c in range(width):
                free.append(sl.start + (j - 1) * width + c)
                scale.append(unit)
    kin = [
        slice(slots[name].start, slots[name].stop)
        for name, *_ in pf.parameters(st.translation, st.rotation)
    ]
    return _Problem(st, p0, np.array(free, dtype=int), np.array(scale), kin)


def _check_limits_arg(limits) -> dict[str, float]:
    if limits is None:
        return {}
    if not isinstance(limits, Mapping):
        raise InputError("limits", f"expected a mapping name -> magnitude, got {short(limits)}")
    out = {}
    for k, val in limits.items():
        if k not in LIMITS:
            raise InputError(f"limits.{k}", f"unknown limit (known: {', '.join(LIMITS)})")
        x = scalar(val, f"limits.{k}", positive=True)  # the one coercion rule
        if x.ndim:
            raise InputError(f"limits.{k}", f"expected one number, got shape {x.shape}")
        out[k] = float(x)
    return out


def _kinematic_values(kin: ca.Function, pm, T, points: int) -> dict[str, Any]:
    """Magnitudes squared of the kinematic limit quantities on ``points`` instants."""
    tau = np.linspace(0.0, 1.0, points)
    o = kin.map(points).call({"t": ca.DM(tau).T * T, "p": pm})
    s0 = pm[_motion_slot("main_point")]
    return {
        "stroke": _sq(o["s"] - ca.repmat(s0, 1, points)),
        "speed": _sq(o["sdot"]),
        "rate": _sq(o["nu"]),
        "acceleration": _sq(o["sddot"]),
        "angular-acceleration": _sq(o["nudot"]),
    }


# --------------------------------------------------------------------------
# optimize
# --------------------------------------------------------------------------


@keeps_interrupts
def optimize(
    scenario: Scenario | str | Path,
    objective: str,
    *,
    degree: int = 7,
    limits: Mapping[str, float] | None = None,
    keep_ends: bool = True,
    verbose: bool = False,
    hessian: str = "auto",
    max_iter: int = 300,
    tol: float = 1e-9,
    damping_bounds=None,
) -> OptimizationResult:
    """Design the maneuver of ``scenario`` that minimises ``objective``.

    ``scenario`` is a :class:`~docking.Scenario`, a built-in name or a TOML
    path, with a [maneuver] given by profiles (and ControlForces).
    ``objective`` is one of :data:`OBJECTIVES`; ``degree`` the Bézier degree
    (>= 3 with ``keep_ends``); ``limits`` a mapping of :data:`LIMITS` to
    magnitudes; ``verbose`` shows the solver's iterations; ``hessian`` is
    ``"exact"`` (second-order sensitivities through the integrator: few
    iterations), ``"limited-memory"`` (L-BFGS: cheap iterations, more of
    them) or ``"auto"``: exact for the load objectives (on ``idss-3d``
    torque-l2 took 7 iterations against 179 with L-BFGS), L-BFGS for the
    end-state ones (attitude: 9 cheap iterations, where the exact Hessian of
    the final state cost 20 times more); ``max_iter`` and ``tol`` go to
    IPOPT.  With ``[maneuver.mechanism]`` the design is the six dampings
    instead, for ``peak-port-force`` (or ``peak-force``), within
    ``damping_bounds`` = (lower, upper) (default 0.1 and 10 times the
    scenario's): :func:`docking.studies.mechanism_optimize.optimize_damping`.
    See the module docstring.  Raises :class:`OptimizationError` (an ``InputError``) when the
    solver fails, naming the reason.
    """
    sc, source = _as_scenario(scenario)
    choice(objective, "objective", OBJECTIVES)
    if sc.contact.model == "compliant":
        # (its peak force comes from an event-located run, not the differentiable engine)
        raise InputError(
            "contact.model",
            "optimize of a compliant contact is not implemented; use docking sweep to map it",
        )
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise InputError("max_iter", f"must be an integer >= 1, got {short(max_iter)}")
    if (
        isinstance(tol, bool)
        or not isinstance(tol, (int, float, np.integer, np.floating))
        or not (0 < tol < 1)
    ):
        raise InputError("tol", f"must be a number in (0, 1), got {short(tol)}")
    if not isinstance(verbose, bool) or not isinstance(keep_ends, bool):
        name = "verbose" if not isinstance(verbose, bool) else "keep_ends"
        raise InputError(name, f"must be True or False, got {short(locals()[name])}")
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)):
        raise InputError("degree", f"expected an integer, got {degree!r}")
    degree = int(degree)
    low = 3 if keep_ends else 2
    if not low <= degree <= bz.MAX_BEZIER_DEGREE:
        raise InputError("degree", f"must lie in [{low}, {bz.MAX_BEZIER_DEGREE}], got {degree}")
    lim = _check_limits_arg(limits)
    choice(hessian, "hessian", ("auto", "exact", "limited-memory"))
    if hessian == "auto":
        hessian = "exact" if objective in _LOAD_OBJECTIVES else "limited-memory"
    if sc.maneuver is None:
        raise InputError("maneuver", "the scenario has no maneuver to design")
    if getattr(sc.maneuver, "mechanism", None) is not None:
        from docking.studies import mechanism_optimize as mo  # local: impedance scenarios only

        return mo.optimize_damping(
            sc, objective, bounds=damping_bounds, verbose=verbose, max_iter=max_iter, tol=tol
        )
    if not engine.supports(sc):
        raise InputError(
            "maneuver", "optimize needs a maneuver given by profiles (not user functions)"
        )
    if objective.startswith("latch") and sc.latch is None:
        raise InputError("objective", f"{objective!r} needs a [latch]")
    problems = sc.problems()
    if problems:
        from docking.io.scenario import ScenarioError

        raise ScenarioError(problems)
    notices.say(
        f"building the {objective} problem (the maneuver and its sensitivities as one "
        "CasADi graph) before IPOPT starts..."
    )

    samples = sc.maneuver.samples | 1  # Simpson needs an odd count
    if "force" in lim or "torque" in lim:
        # Sampled load limits: a grid fine enough that the margin covers the
        # load's excursion between the constrained samples.
        samples = max(samples, LOAD_LIMIT_SAMPLES)
    base = _with_profiles(sc, sc.maneuver.translation, sc.maneuver.rotation, samples)
    tr, ro = _bezier_profiles(sc, degree)
    start = _with_profiles(sc, tr, ro, samples)
    prob = _problem(start, keep_ends)
    if prob.free.size == 0:
        raise InputError(
            "degree", f"a degree-{degree} profile with these kept ends leaves nothing to design"
        )

    fn = engine.function(prob.st)
    st_base = engine.structure(base)
    out_base = engine.function(st_base)(p=engine.pack(base, st_base))
    T = float(sc.maneuver.duration)
    sq_base = _loads(objective, out_base, T)
    baseline = _value(objective, sq_base)

    # The scaled problem: p = p0 + S (scale * y), y0 = 0 (the baseline's own
    # profile when the degree reproduces it).
    n = prob.free.size
    y = ca.MX.sym("y", n)
    # Structurally sparse: the adjoints of fixed slots never reach y (0 * NaN).
    S = ca.DM(
        ca.Sparsity.triplet(prob.p0.size, n, [int(i) for i in prob.free], list(range(n))),
        prob.scale,
    )
    p = ca.DM(prob.p0) + ca.mtimes(S, y)
    out = fn(p=p)
    sq = _loads(objective, out, T)
    norm = max(float(np.max(np.asarray(ca.DM(sq_base)))), _floor(objective, out_base, sc))
    g, lbg, ubg = [], [], []
    if objective.startswith("peak"):
        z = ca.MX.sym("z")
        x = ca.vertcat(y, z)
        f = z
        g.append(ca.vec(sq / norm) - z)
        lbg.append(-np.inf * np.ones(sq.shape[1]))
        ubg.append(np.zeros(sq.shape[1]))
        x0 = np.concatenate([np.zeros(n), [float(np.max(np.asarray(ca.DM(sq_base)))) / norm]])
    else:
        x, f, x0 = y, sq / norm, np.zeros(n)
    kin_fn = _kinematics(prob.st.translation, prob.st.rotation)
    pm = ca.vertcat(*[p[s] for s in prob.kin_index])
    if any(k in _KINEMATIC for k in lim):
        kv = _kinematic_values(kin_fn, pm, T, KINEMATIC_POINTS)
        kv0 = _kinematic_values(
            kin_fn, ca.DM(prob.p0[np.r_[tuple(prob.kin_index)]]), T, KINEMATIC_POINTS
        )
        for k in _KINEMATIC:
            if k not in lim:
                continue
            bound = (lim[k] * (1 - LIMIT_MARGIN)) ** 2
            ends = np.asarray(ca.DM(kv0[k]), dtype=float).ravel()[[0, -1]]
            _check_kept_ends(k, lim[k], ends, keep_ends, sc)
            # Values fixed at the ends (the stroke; speed and rate with kept
            # ends) were checked above against the limit itself: constrain the
            # instants in between.  Accelerations are free at the ends.
            fixed = k == "stroke" or (keep_ends and k in ("speed", "rate"))
            inner = slice(1, -1) if fixed else slice(None)
            rows = ca.vec(kv[k])[inner]
            g.append(rows / bound)
            lbg.append(-np.inf * np.ones(rows.shape[0]))
            ubg.append(np.ones(rows.shape[0]))
    for k, key in (("force", "maneuver_mechanism_force"), ("torque", "maneuver_mechanism_torque")):
        if k in lim:
            bound = (lim[k] * (1 - LIMIT_MARGIN)) ** 2
            g.append(ca.vec(_sq(out[key])) / bound)
            lbg.append(-np.inf * np.ones(samples))
            ubg.append(np.ones(samples))
    nlp = {"x": x, "f": f}
    if g:
        nlp["g"] = ca.vertcat(*g)
    opts = {
        "ipopt.hessian_approximation": hessian,
        "ipopt.tol": tol,
        "ipopt.acceptable_tol": 1e-6,
        "ipopt.acceptable_iter": 5,
        "ipopt.max_iter": int(max_iter),
        "ipopt.print_level": 5 if verbose else 0,
        "ipopt.sb": "yes",
        "print_time": bool(verbose),
    }
    solver = ca.nlpsol("maneuver_design", "ipopt", nlp, opts)
    args: dict[str, Any] = {"x0": x0}
    if g:
        args["lbg"], args["ubg"] = np.concatenate(lbg), np.concatenate(ubg)
    if objective.startswith("peak"):
        args["lbx"] = np.concatenate([-np.inf * np.ones(n), [0.0]])
    t0 = time.perf_counter()
    try:
        with solver_output.captured():  # CasADi's WARNING lines: off stderr
            sol = solver(**args)
    except RuntimeError as exc:
        raise OptimizationError("objective", f"the solver failed: {exc}") from exc
    stats = solver.stats()
    status = {
        "solver": "ipopt",
        "return_status": str(stats.get("return_status", "")),
        "success": bool(stats.get("success", False)),
        "iterations": int(stats.get("iter_count", -1)),
        "time": time.perf_counter() - t0,
    }
    if status["return_status"] not in _SUCCESS:
        reason = _REASONS.get(status["return_status"], "the solver did not converge")
        infeasible = status["return_status"] in _INFEASIBLE
        field_ = "limits" if lim and infeasible else "objective"
        raise OptimizationError(field_, f"{reason} (IPOPT: {status['return_status']})", status)
    y_opt = np.asarray(sol["x"], dtype=float).ravel()[:n]
    p_opt = prob.p0.copy()
    p_opt[prob.free] += prob.scale * y_opt
    result_sc = _scenario_from_p(sc, start, prob, p_opt)
    # The objective of the scenario as written (packed afresh, not p_opt).
    again = _with_profiles(
        result_sc, result_sc.maneuver.translation, result_sc.maneuver.rotation, samples
    )
    st_again = engine.structure(again)
    out_opt = engine.function(st_again)(p=engine.pack(again, st_again))
    value = _value(objective, _loads(objective, out_opt, T))
    checked = check_limits(result_sc, lim) if lim else {}
    return OptimizationResult(
        objective,
        OBJECTIVES[objective][1],
        value,
        baseline,
        result_sc,
        sc,
        status,
        checked,
        degree,
        bool(keep_ends),
        source,
    )


def _floor(objective: str, out, sc: Scenario) -> float:
    """A natural scale of the squared objective, so that a baseline of (almost)
    zero, e.g. a trivial latch, does not make the scaled problem noise."""
    imp = float(np.sum(np.asarray(out["contact_impulse"]) ** 2))
    tor = float(np.sum(np.asarray(out["contact_torque"]) ** 2))
    if objective == "latch-impulse":
        return 1e-6 * max(imp, 1e-300)
    if objective == "latch-torque":
        arm = float(np.sum(np.asarray(sc.contact.main_point) ** 2))
        return 1e-6 * max(tor + imp * arm, 1e-300)
    if objective == "attitude":
        th = np.asarray(out["maneuver_rotation_vector"])
        om = float(np.sum(np.asarray(out["contact_Omega0"]) ** 2)) * sc.maneuver.duration**2
        return 1e-6 * max(float(np.max(np.sum(th * th, axis=0))), om, 1e-300)
    return 1e-300


def _check_kept_ends(
    name: str, limit: float, ends_sq: np.ndarray, keep_ends: bool, sc: Scenario
) -> None:
    """Limits no profile can meet, reported before any solve: below what the
    kept ends impose, or below the mean speed or rate of the whole travel."""
    unit = LIMITS[name][1]
    ends = np.sqrt(np.maximum(ends_sq, 0.0))
    worst = 0.0
    if name == "stroke":
        worst = float(ends[-1])
    elif name in ("speed", "rate") and keep_ends:
        worst = float(np.max(ends))
    if worst > limit:
        raise OptimizationError(
            f"limits.{name}",
            f"the limit {limit:g} {unit} is below the value the kept ends impose "
            f"({worst:.6g} {unit}): infeasible",
        )
    params = sc.motion().params
    T = float(sc.maneuver.duration)
    if name == "speed":
        travel = params[_motion_slot("port_position")] - params[_motion_slot("main_point")]
        mean = float(np.linalg.norm(travel)) / T
    elif name == "rate":
        mean = abs(float(params[_motion_slot("angle")][0])) / T
    else:
        return
    if sc.maneuver.rotation == "none" and name == "rate":
        return
    if mean > limit * (1 - LIMIT_MARGIN):
        raise OptimizationError(
            f"limits.{name}",
            f"the limit {limit:g} {unit} is below the mean {name} the travel needs in "
            f"T = {T:g} s ({mean:.6g} {unit}): infeasible",
        )


def _scenario_from_p(sc: Scenario, start: Scenario, prob: _Problem, p: np.ndarray) -> Scenario:
    slots = {s.name: s for s in engine.layout(prob.st)}
    mv = start.maneuver
    tr, ro = mv.translation, mv.rotation
    if isinstance(tr, bz.Bezier) and "translation_points" in slots:
        sl = slots["translation_points"]
        pts = tr.points.copy()
        pts[1:-1] = p[sl.start : sl.stop].reshape(-1, 3)
        tr = bz.Bezier(pts)
    if isinstance(ro, bz.Bezier) and "rotation_points" in slots:
        sl = slots["rotation_points"]
        phi = ro.points.copy()
        phi[1:-1] = p[sl.start : sl.stop]
        ro = bz.Bezier(phi, ro.axis)
    return _with_profiles(sc, tr, ro)


def check_limits(scenario: Scenario, limits: Mapping[str, float]) -> dict[str, dict]:
    """Each limit's peak on a fine grid of ``scenario`` (CHECK_FACTOR times the
    constraint grids): ``{name: {limit, peak, t, holds}}``."""
    lim = _check_limits_arg(limits)
    out: dict[str, dict] = {}
    if not lim:
        return out
    mv = scenario.maneuver
    T = float(mv.duration)
    kt, kr = pf.profile_kind(mv.translation), pf.profile_kind(mv.rotation)
    if any(k in _KINEMATIC for k in lim):
        points = CHECK_FACTOR * (KINEMATIC_POINTS - 1) + 1
        kv = _kinematic_values(_kinematics(kt, kr), ca.DM(scenario.motion().params), T, points)
        t = np.linspace(0.0, T, points)
        for k in _KINEMATIC:
            if k in lim:
                a = np.sqrt(np.maximum(np.asarray(ca.DM(kv[k]), dtype=float).ravel(), 0.0))
                j = int(np.argmax(a))
                out[k] = {
                    "limit": lim[k],
                    "peak": float(a[j]),
                    "t": float(t[j]),
                    "holds": bool(a[j] <= lim[k]),
                }
    if "force" in lim or "torque" in lim:
        from docking.phases.simulate import simulate

        n = max(mv.samples | 1, LOAD_LIMIT_SAMPLES)
        fine = _with_profiles(scenario, mv.translation, mv.rotation, CHECK_FACTOR * (n - 1) + 1)
        m = simulate(fine).maneuver
        for k, arr in (("force", m.mechanism_force), ("torque", m.mechanism_torque)):
            if k in lim:
                a = np.linalg.norm(arr, axis=1)
                j = int(np.argmax(a))
                out[k] = {
                    "limit": lim[k],
                    "peak": float(a[j]),
                    "t": float(m.t[j]),
                    "holds": bool(a[j] <= lim[k]),
                }
    return out


__all__ = [
    "CHECK_FACTOR",
    "KINEMATIC_POINTS",
    "LIMITS",
    "LIMIT_MARGIN",
    "LOAD_LIMIT_SAMPLES",
    "OBJECTIVES",
    "OptimizationError",
    "OptimizationResult",
    "check_limits",
    "optimize",
]
