"""Optimal maneuver design: shape the prescribed relative motion to minimise a load.

:func:`optimize` replaces a scenario's translation and rotation profiles by
Bézier profiles of a chosen degree (:class:`docking.phases.profiles.Bezier`: the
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
import json
import math
import re
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from docking.engine import api as engine
from docking.io import report
from docking.io.scenario import Scenario, builtin, builtin_dict, builtin_names, read_toml
from docking.model.validate import InputError, scalar, short
from docking.phases import profiles as pf

#: Objective name -> (formula, unit).
OBJECTIVES: dict[str, tuple[str, str]] = {
    "force-l2": ("integral over [0, T] of |f_M|^2 dt (mechanism force on M)", "N^2 s"),
    "torque-l2": ("integral over [0, T] of |n_M|^2 dt (mechanism torque on M)", "N^2 m^2 s"),
    "peak-force": ("max over t of |f_M(t)| (epigraph over the samples)", "N"),
    "peak-torque": ("max over t of |n_M(t)| (epigraph over the samples)", "N m"),
    "attitude": ("|theta_T|, M's rotation at T", "rad"),
    "latch-impulse": ("|I_L|, latch impulse on M, Eq. (31)", "N s"),
    "latch-torque": ("|tau_L|, concentrated latch torque on M, Eq. (32)", "N m s"),
}

#: Limit name -> (quantity, unit).
LIMITS: dict[str, tuple[str, str]] = {
    "stroke": ("|s(t) - s(0)|, port travel from the contact point", "m"),
    "speed": ("|sdot(t)|, port speed relative to M", "m/s"),
    "rate": ("|nu(t)|, angular rate of m relative to M", "rad/s"),
    "acceleration": ("|sddot(t)|, port acceleration relative to M", "m/s^2"),
    "angular-acceleration": ("|nudot(t)|, relative angular acceleration", "rad/s^2"),
    "force": ("|f_M(t)|, mechanism force on M", "N"),
    "torque": ("|n_M(t)|, mechanism torque on M", "N m"),
}
_LOAD_OBJECTIVES = ("force-l2", "torque-l2", "peak-force", "peak-torque")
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


class OptimizationError(InputError):
    """The solver did not find an optimum; ``status`` holds its return."""

    def __init__(self, field_: str, reason: str, status: Mapping[str, Any] | None = None):
        super().__init__(field_, reason)
        self.status = dict(status or {})


@dataclass(frozen=True)
class OptimizationResult:
    """The optimised maneuver.

    ``objective`` and ``baseline`` are the objective (unit :attr:`unit`) of the
    optimised profile and of the scenario's own profile; ``scenario`` is the
    scenario with the optimised Bézier profiles (``simulate`` runs it);
    ``status`` is the solver's return (``return_status``, ``success``,
    ``iterations``, ``time`` [s], ``solver``); ``limits`` maps each given limit
    to ``{limit, peak, t, holds}`` checked on a fine grid after the solve.
    """

    name: str
    unit: str
    objective: float
    baseline: float
    scenario: Scenario
    baseline_scenario: Scenario
    status: dict
    limits: dict
    degree: int
    keep_ends: bool
    source: dict | None = dataclasses.field(default=None, repr=False, compare=False)

    @property
    def reduction(self) -> float:
        """1 - objective / baseline (0 when the baseline is 0)."""
        return 1.0 - self.objective / self.baseline if self.baseline > 0 else 0.0

    def to_dict(self) -> dict:
        """JSON-ready."""
        mv = self.scenario.maneuver
        profile = {}
        for key in ("translation", "rotation"):
            val = getattr(mv, key)
            profile[key] = val.to_dict() if isinstance(val, pf.Bezier) else val
        return {
            "objective": {
                "name": self.name,
                "formula": OBJECTIVES[self.name][0],
                "unit": self.unit,
                "value": self.objective,
                "baseline": self.baseline,
                "reduction": self.reduction,
            },
            "degree": self.degree,
            "keep_ends": self.keep_ends,
            "status": dict(self.status),
            "limits": {k: dict(v) for k, v in self.limits.items()},
            "profile": profile,
        }

    def to_toml(self) -> str:
        """:attr:`scenario` as a TOML scenario file (the input file's tables and
        keys, with the optimised profiles), headed by a comment on the design."""
        d = _scenario_dict(self.scenario, self.source)
        if not self.keep_ends:
            for k in ("relative_velocity", "relative_angular_velocity"):
                d["contact"].pop(k, None)  # implied by the new start rates
        head = [
            f"# Written by docking optimize: objective {self.name} "
            f"({OBJECTIVES[self.name][0]}) [{self.unit}]",
            f"# baseline {self.baseline:.6g}, optimised {self.objective:.6g} "
            f"({-100 * self.reduction:+.1f} %); Bezier degree {self.degree}, "
            f"keep_ends = {str(self.keep_ends).lower()}",
        ]
        for k, c in self.limits.items():
            head.append(
                f"# limit {k} {c['limit']:g} {LIMITS[k][1]}: peak {c['peak']:.6g} "
                f"at t = {c['t']:.4g} s"
            )
        return "\n".join(head) + "\n\n" + dumps_toml(d)

    def write(self, path: str | Path) -> Path:
        """Write :meth:`to_toml` to ``path``."""
        path = Path(path)
        path.write_text(self.to_toml())
        return path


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
        return pf.bezier_blend_points(kind, degree)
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
    B = np.array(pf.bernstein(n, tau)).T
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
        if isinstance(val, pf.Bezier):
            if val.degree > degree:
                raise InputError(
                    "degree",
                    f"the scenario's {key} is a degree-{val.degree} Bezier: "
                    f"give --degree {val.degree} or more",
                )
            pts = pf.elevate(val.points, degree)
        else:
            f = _blend_fit(val, degree)
            pts = s0 + np.outer(f, sT - s0) if key == "translation" else angle * f
        out.append(pf.Bezier(pts) if key == "translation" else pf.Bezier(pts, axis))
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
    if name in ("peak-force", "peak-torque"):
        key = "maneuver_mechanism_force" if name == "peak-force" else "maneuver_mechanism_torque"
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
        if not isinstance(b, pf.Bezier) or slot_name not in slots:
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
    IPOPT.  See the module
    docstring.  Raises :class:`OptimizationError` (an ``InputError``) when the
    solver fails, naming the reason.
    """
    sc, source = _as_scenario(scenario)
    if objective not in OBJECTIVES:
        raise InputError("objective", f"must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)):
        raise InputError("degree", f"expected an integer, got {degree!r}")
    degree = int(degree)
    low = 3 if keep_ends else 2
    if not low <= degree <= pf.MAX_BEZIER_DEGREE:
        raise InputError("degree", f"must lie in [{low}, {pf.MAX_BEZIER_DEGREE}], got {degree}")
    lim = _check_limits_arg(limits)
    if hessian not in ("auto", "exact", "limited-memory"):
        raise InputError("hessian", f"must be 'auto', 'exact' or 'limited-memory', got {hessian!r}")
    if hessian == "auto":
        hessian = "exact" if objective in _LOAD_OBJECTIVES else "limited-memory"
    if sc.maneuver is None:
        raise InputError("maneuver", "the scenario has no maneuver to design")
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
    if isinstance(tr, pf.Bezier) and "translation_points" in slots:
        sl = slots["translation_points"]
        pts = tr.points.copy()
        pts[1:-1] = p[sl.start : sl.stop].reshape(-1, 3)
        tr = pf.Bezier(pts)
    if isinstance(ro, pf.Bezier) and "rotation_points" in slots:
        sl = slots["rotation_points"]
        phi = ro.points.copy()
        phi[1:-1] = p[sl.start : sl.stop]
        ro = pf.Bezier(phi, ro.axis)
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


# --------------------------------------------------------------------------
# scenario files
# --------------------------------------------------------------------------


def _scenario_dict(sc: Scenario, source: Mapping | None = None) -> dict:
    """The scenario-file dict of ``sc``: ``source`` (the file it was read
    from) with its maneuver profiles replaced, else built from the fields."""
    mv = sc.maneuver

    def profile(val):
        return val.to_dict() if isinstance(val, pf.Bezier) else val

    if source is not None:
        d = json.loads(json.dumps(source))  # a deep copy of plain data
        d["maneuver"]["translation"] = profile(mv.translation)
        d["maneuver"]["rotation"] = profile(mv.rotation)
        return d

    d = sc.to_dict()
    if d is None:
        raise InputError("scenario", "holds Python functions: it cannot be written to a file")
    return d


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if not math.isfinite(x):
            raise ValueError(f"cannot write a non-finite number {x!r} to a scenario file")
        return repr(x)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        if v and all(isinstance(x, (list, tuple, np.ndarray)) for x in v):
            rows = ",\n".join("    " + _toml_value(x) for x in v)
            return "[\n" + rows + ",\n]"
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to a scenario file")


def _is_tables(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, Mapping) for x in v)


def dumps_toml(d: Mapping) -> str:
    """A scenario dict as TOML (top-level tables as sections; a table value
    holding multi-line arrays as a sub-section; lists of tables as ``[[...]]``).
    ``tomllib.loads`` of the text gives ``d`` back."""
    lines: list[str] = []

    def section(name: str, sec: Mapping, header: str) -> None:
        lines.append(header)
        subs, arrays = [], []
        for k, v in sec.items():
            if _is_tables(v):
                arrays.append((k, v))
            elif isinstance(v, Mapping) and "\n" in _toml_value(v):
                subs.append((k, v))
            else:
                lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        lines.append("")
        for k, v in subs:
            full = f"{name}.{_toml_key(k)}"
            section(full, v, f"[{full}]")
        for k, items in arrays:
            full = f"{name}.{_toml_key(k)}"
            for item in items:
                section(full, item, f"[[{full}]]")

    for k, val in d.items():
        if not isinstance(val, Mapping):
            lines.insert(0, f"{_toml_key(k)} = {_toml_value(val)}")
    for k, val in d.items():
        if isinstance(val, Mapping):
            section(_toml_key(k), val, f"[{_toml_key(k)}]")
    return "\n".join(lines).rstrip("\n") + "\n"


# --------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------


def write_plots(result: OptimizationResult, outdir: str | Path, fmt: str = "png") -> list[Path]:
    """Two figures into ``outdir``: the baseline and optimised profiles (port
    displacement s(t) - s(0) per axis, rotation angle of C(t) C(0)^T) and their
    mechanism loads |f_M|, |n_M|, each pair on shared axes."""
    from docking.phases.simulate import simulate

    if fmt not in ("png", "svg"):
        raise InputError("--format", f"must be png or svg, got {fmt!r}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    runs = (
        ("baseline", simulate(result.baseline_scenario).maneuver, "--"),
        ("optimised", simulate(result.scenario).maneuver, "-"),
    )
    name = result.baseline_scenario.name or "scenario"
    colors = ("tab:blue", "tab:orange", "tab:green")
    written = []

    fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for label, m, style in runs:
        ds = m.port_position - m.port_position[0]
        for k in range(3):
            axes[0].plot(m.t, ds[:, k], style, color=colors[k], label=f"{label}, axis {k + 1}")
        C0 = m.C[0]
        angle = np.degrees([pf.axis_angle(C @ C0.T)[1] for C in m.C])
        axes[1].plot(m.t, angle, style, color="k", label=label)
    axes[0].set_ylabel("port travel s(t) - s(0) [m]")
    axes[1].set_ylabel("angle of C(t) C(0)$^T$ [deg]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="x-small", ncol=2)
    axes[0].set_title(f"{name}: baseline and optimised ({result.name}) profiles")
    fig.tight_layout()
    path = out / f"{name}-optimized-profiles.{fmt}"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(path)

    fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for label, m, style in runs:
        axes[0].plot(m.t, np.linalg.norm(m.mechanism_force, axis=1), style, label=label)
        axes[1].plot(m.t, np.linalg.norm(m.mechanism_torque, axis=1), style, label=label)
    axes[0].set_ylabel("|f_M|, mechanism force on M [N]")
    axes[1].set_ylabel("|n_M|, mechanism torque on M [N m]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[0].set_title(
        f"{name}: {result.name} {result.baseline:.4g} -> {result.objective:.4g} {result.unit}"
    )
    fig.tight_layout()
    path = out / f"{name}-optimized-loads.{fmt}"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(path)
    return written


def comparison(result: OptimizationResult) -> str:
    """A text table: the objective and the main loads, baseline against optimised."""
    from docking.phases.simulate import simulate

    rows = [(result.name, result.unit, result.baseline, result.objective)]
    sims = [simulate(result.baseline_scenario), simulate(result.scenario)]

    def peaks(r):
        # round-off shown as 0, by the run summary's rule (report.clean, report.scales)
        m, la, s = r.maneuver, r.latch, report.scales(r)
        vals = [
            (m.mechanism_force, "force"),
            (m.mechanism_torque, "moment"),
            (m.rotation_vector[-1:], None),
        ]
        if la is not None:
            vals += [(la.impulse[None], "impulse"), (la.torque[None], "angular_impulse")]
        out = []
        for x, kind in vals:
            mag = np.linalg.norm(np.asarray(x, dtype=float), axis=-1)
            out.append(float(np.max(report.clean(mag, s[kind]) if kind else mag)))
        return out

    labels = [
        ("peak mechanism force |f_M|", "N"),
        ("peak mechanism torque |n_M|", "N m"),
        ("M rotation at T, |theta_T|", "rad"),
        ("latch impulse |I_L|", "N s"),
        ("latch torque |tau_L|", "N m s"),
    ]
    for (lab, unit), b, o in zip(labels, peaks(sims[0]), peaks(sims[1]), strict=False):
        rows.append((lab, unit, b, o))
    out = [f"{'':32s} {'unit':10s} {'baseline':>13s} {'optimised':>13s} {'change':>9s}"]
    for lab, unit, b, o in rows:
        change = f"{100 * (o / b - 1):+8.1f}%" if abs(b) > 1e-12 else f"{'':9s}"
        out.append(f"{lab:32s} {unit:10s} {b:13.6g} {o:13.6g} {change}")
    st = result.status
    out.append(
        f"solver: IPOPT {st['return_status']}, {st['iterations']} iterations, "
        f"{st['time']:.2f} s; Bezier degree {result.degree}"
    )
    for k, c in result.limits.items():
        verdict = "holds" if c["holds"] else "EXCEEDED"
        out.append(
            f"limit {k} {c['limit']:g} {LIMITS[k][1]}: peak {c['peak']:.6g} at t = "
            f"{c['t']:.4g} s ({verdict}, checked on a fine grid)"
        )
    return "\n".join(out)
