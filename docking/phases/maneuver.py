"""The continuous maneuver: integration of M's motion, Eqs. (11)-(22).

The right-hand side is the generated ``maneuver_rates`` function (Eq. 16 solved
for Ω̇ with Eqs. 18-22, the attitude quaternion's kinematics and Eq. 11), fed
with the prescribed relative motion (:mod:`docking.phases.profiles`) and the control
forces (:mod:`docking.phases.forces`), and integrated with ``casadi.integrator``.

Numerical set-up (why, not what):

- Without control forces the default is Eq. (17), the first integral: only
  the attitude is integrated and Ω follows algebraically from the constant
  h^c (generated ``maneuver_angular_velocity``), so h^c is conserved to
  rounding.  With forces, Ω is integrated from Eq. (16) solved for Ω̇
  (generated ``maneuver_rates``).
- Time is normalised, τ = t/T, and the state is scaled: Ω̃ = Ω T (radians per
  maneuver duration, the same scale as the quaternion's vector part) and
  ΔV = (V^c - V^c_0)/V_s.  One scalar absolute tolerance then means the same
  thing for every component, and the integrator depends on the scenario only
  through its parameter vector, so it is built once per combination of
  profiles, number of forces, samples, tolerance and method, and reused.
- The quaternion stays normalised: the generated kinematics receive q/|q|, and
  the stabilising term κ(1 - |q|²) q (κ = 1 per maneuver duration) is added to
  its rate.  It vanishes on the exact solution and damps the integrator's
  drift of |q| instead of letting it accumulate.  Outputs are renormalised.
- ``abstol = rtol * 1e-3`` on the scaled states: quaternion components and Ω̃
  pass through zero, where the relative tolerance alone would be meaningless.
- The default method is ``erk`` (adaptive Runge-Kutta 5(4)): the problem is
  smooth and, for realistic gains, not stiff, and at equal ``rtol`` it was the
  more accurate of the two (global error about ``rtol`` on the paper's
  examples and random 3-D cases, against 10-30 ``rtol`` for CVODES) at the
  same cost.  ``cvodes`` (BDF) is there for stiff cases.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from docking.engine import loader as _loader
from docking.io import schema
from docking.model import validate as v
from docking.model.results import ManeuverResult
from docking.model.rotations import (
    quaternion_matrix,
    quaternion_matrix_np,
    rotation_vector,
    rotation_vector_np,
)
from docking.phases import forces as fz
from docking.phases import profiles as pf
from docking.phases.profiles import N_PARAMS as N_MOTION_PARAMS
from docking.phases.profiles import Motion

Method = Literal["cvodes", "erk"]
METHODS: tuple[str, ...] = schema.METHODS

_KAPPA = 1.0  # quaternion norm stabilisation gain, per unit τ
_ABSTOL_FACTOR = 1e-3
#: Step budget of one integration, in total.  CasADi's ``max_num_steps``
#: counts per output interval, and the integrator inside the engine's graph
#: reports no step count, so the budget is a floor on the step instead:
#: ``min_step_size = 1/_MAX_STEPS`` in normalised time τ (``_opts``).  No more
#: than ``_MAX_STEPS`` steps then fit in [0, 1], and erk's steps do not depend
#: on the output times, so the verdict is the same for every ``samples``, in
#: ``integrate`` and in the engine (VM or compiled) alike; ``max_num_steps``
#: per interval is set above what the floor allows, so it never decides.
#: (erk only: CVODES keeps ``max_num_steps`` per interval, see ``_opts``, and
#: its total is checked from the integrator's step count, :func:`check_steps`,
#: in ``integrate`` and in the engine, which evaluates a CVODES structure cut
#: at its integrator.)
_MAX_STEPS = 500_000
#: Per output interval, attempts (accepted and rejected steps) allowed: above
#: the floor's bound on the accepted ones.
_INTERVAL_ATTEMPTS_FACTOR = 4
#: CVODES's first step in normalised time τ, per sqrt(rtol) (1e-6 at rtol = 1e-10).
_CVODES_STEP0 = 0.1
#: Adaptive RK45 steps per radian M turns, at rtol = 1e-10 (measured: 5.5 at
#: 2.9e-10 on a fast-spinning case); they scale as rtol^(-1/5).
_STEPS_PER_RAD = 7.0

# Parameter vector layout: M, I(9), m, i(9), g(3), T, Vs, VC0(3), H0c(3), motion, forces.
_P_M, _P_I, _P_m, _P_i, _P_g, _P_T, _P_VS, _P_VC0, _P_HC = (
    0,
    slice(1, 10),
    10,
    slice(11, 20),
    slice(20, 23),
    23,
    24,
    slice(25, 28),
    slice(28, 31),
)
_P_MOTION = slice(31, 31 + N_MOTION_PARAMS)
_P_FORCES0 = 31 + N_MOTION_PARAMS


_NAMES = [name for name, *_ in pf.PARAMETERS]  # C(0), row-major, is in every motion's p
_C0 = slice(sum(row[1] for row in pf.PARAMETERS[: _NAMES.index("C")]), None)


def _motion_slots(motion: Motion) -> tuple[slice, int]:
    """(motion slice, first force slot) of P: a Bézier motion carries its
    interior control points after the common motion parameters."""
    n = 31 + int(np.size(motion.params))
    return slice(31, n), n


@dataclass(frozen=True)
class _Model:
    integrator: ca.Function
    outputs: ca.Function  # mapped over the samples: (tau, x, P) -> ...
    per_sample: ca.Function  # the same, at one sample


def _generated(name: str) -> ca.Function:
    return _loader.load(name).function


def _dynamics(tau, x, P, motion: Motion, bodies, first_integral: bool, FN=None):
    """The scaled ODE right-hand side and everything the outputs need (SX).

    State: quaternion (4), then Ω̃ = Ω T (3, rates formulation only), then
    ΔV (3), then the motion's auxiliary state.  ``FN`` = (F, N) symbols when
    the forces come from outside (a force law); else the Eq. (44) forces,
    on the body ``bodies[k]`` each (:func:`docking.phases.forces.wrenches`).
    """
    T = P[_P_T]
    t = tau * T
    quat = x[0:4]
    qn = quat / ca.norm_2(quat)
    k = 4 if first_integral else 7
    c = x[k + 3 :]
    p_motion, p_forces0 = _motion_slots(motion)
    mo = dict(zip(motion.function.name_out(), motion.function(t, P[p_motion], c), strict=True))
    body = {
        "M": P[_P_M],
        "I": P[_P_I],
        "m": P[_P_m],
        "i": P[_P_i],
        "quat": qn,
        "q": mo["q"],
        "qdot_rel": mo["qdot_rel"],
        "C": mo["C"],
        "nu": mo["nu"],
    }
    if first_integral:
        # Eq. (17): without control forces h^c is constant in inertial axes,
        # and Ω follows algebraically from the attitude.
        Omega = _generated("maneuver_angular_velocity").call({**body, "Hc": P[_P_HC]})["Omega"]
    else:
        Omega = x[4:7] / T
    if FN is None:
        C0 = P[p_motion][_C0][:9]
        w, levers = fz.prescribed_wrenches(qn, Omega, mo, C0, P[p_forces0:], _bodies(bodies))
        each, F, N, f_m, n_m = w.each, w.F, w.N, w.f, w.n
    else:
        each, levers, (F, N), f_m, n_m = [], [], FN, ca.SX.zeros(3), ca.SX.zeros(3)
    r = _generated("maneuver_rates").call(
        {
            **body,
            "Omega": Omega,
            "qddot_rel": mo["qddot_rel"],
            "nudot": mo["nudot"],
            "F": F,
            "N": N,
            "g": P[_P_g],
            "f_m": f_m,
            "n_m": n_m,
        }
    )
    parts = [T * r["quat_dot"] + _KAPPA * (1 - ca.dot(quat, quat)) * quat]
    if not first_integral:
        parts.append(T * T * r["Omega_dot"])
    parts.append(T * r["VC_dot"] / P[_P_VS])
    if motion.n_aux:
        rate = motion.aux_rate(t, P[p_motion], c)
        parts.append(T * rate + _KAPPA * (1 - ca.dot(c, c)) * c)
    outs = _outputs(P, x[k : k + 3], r, mo, qn, Omega, each, levers)
    return ca.vertcat(*parts), outs


def _outputs(P, dV, r, mo, qn, Omega, each, levers) -> dict:
    R = quaternion_matrix(qn)
    return {
        "Omega": Omega,
        "attitude": qn,
        "rotation_vector": rotation_vector(qn),
        "control_force": ca.vertcat(*each) if each else ca.SX.zeros(0),
        "mechanism_force": r["mechanism_force"],
        "mechanism_torque": r["mechanism_torque"],
        "VC": P[_P_VC0] + dV * P[_P_VS],
        "hc": r["hc"],
        "Hc": R @ r["hc"],
        "port_position": mo["s"],
        "q": mo["q"],
        "qdot_rel": mo["qdot_rel"],
        "C": mo["C"],
        "nu": mo["nu"],
        "lever_arm": ca.vertcat(*levers) if levers else ca.SX.zeros(0),
    }


def _opts(method: str, rtol: float) -> dict:
    # CVODES keeps its defaults beyond the tolerances: BDF with Newton iterations
    # on the AD Jacobian (finite differences through a force-law callback).
    # erk: the step budget is global through the step floor (see _MAX_STEPS).
    # CVODES: a floor on h breaks its start-up (its first steps are far shorter
    # than T/_MAX_STEPS and fail the error test at h = hmin), so its budget stays
    # per output interval, with the total checked by check_steps (in _run, and
    # in the engine, docking.engine.evaluate.run / evaluate).
    # CVODES's own first step is estimated from the first output time, so its
    # step sequence (and count) would change with ``samples``: a fixed first
    # step makes both independent of the output grid (the outputs are
    # interpolated between the same steps).
    tol = {"abstol": rtol * _ABSTOL_FACTOR, "reltol": rtol}
    if method != "erk":
        return {**tol, "max_num_steps": _MAX_STEPS, "step0": _CVODES_STEP0 * rtol**0.5}
    return {
        **tol,
        "min_step_size": 1.0 / _MAX_STEPS,
        "max_num_steps": _INTERVAL_ATTEMPTS_FACTOR * _MAX_STEPS,
    }


def check_turns(Omega0: np.ndarray, T: float, rtol: float, method: str) -> None:
    """Refuse, before integrating, a maneuver that cannot fit the step budget.

    M turns about |Omega0| T radians, and an explicit integrator must resolve
    every turn; past the budget it would grind for minutes and then fail.
    """
    theta = float(np.linalg.norm(Omega0)) * T
    if method != "erk" or theta == 0.0:
        return
    steps = _STEPS_PER_RAD * theta * (1e-10 / rtol) ** 0.2
    if steps > _MAX_STEPS:
        raise v.InputError(
            "maneuver.duration",
            f"M would turn about {theta:.3g} rad (|Omega0| = {np.linalg.norm(Omega0):.3g} rad/s "
            f"for T = {T:.6g} s), about {steps:.2g} integrator steps at rtol = {rtol:g}; "
            f"the envelope is {_MAX_STEPS:,} steps (README: 'Numerical accuracy and "
            "envelope'): shorten the maneuver or loosen maneuver.rtol",
        )


def _grid(samples: int) -> list[float]:
    return np.linspace(0.0, 1.0, samples).tolist()


def _n_state(motion: Motion, first_integral: bool) -> int:
    return (7 if first_integral else 10) + motion.n_aux


def _bodies(forces) -> tuple[str, ...]:
    """The body of each force, from a number (all on M) or the bodies."""
    if isinstance(forces, (int, np.integer)):
        return ("main",) * int(forces)
    return tuple(forces)


def _build(
    motion: Motion, forces, samples: int, rtol: float, method: str, first_integral: bool
) -> _Model:
    tau = ca.SX.sym("tau")
    x = ca.SX.sym("x", _n_state(motion, first_integral))
    bodies = _bodies(forces)
    P = ca.SX.sym("P", _motion_slots(motion)[1] + fz.N_FORCE_PARAMS * len(bodies))
    rhs, outs = _dynamics(tau, x, P, motion, bodies, first_integral)
    dae = {"t": tau, "x": x, "p": P, "ode": rhs}
    integ = ca.integrator("maneuver", method, dae, 0.0, _grid(samples), _opts(method, rtol))
    out = ca.Function(
        "maneuver_outputs", [tau, x, P], list(outs.values()), ["tau", "x", "P"], list(outs)
    )
    return _Model(integ, out.map(samples, "serial"), out)


_CACHE: dict[tuple, _Model] = {}
_CACHE_SIZE = 32


def _forces_key(forces) -> int | tuple[str, ...]:
    """A structure's forces: their number when all act on M (the key of the
    paper's structures), else the body of each (a tuple of names)."""
    if isinstance(forces, (int, np.integer)):
        return int(forces)
    bodies = tuple(forces)
    return len(bodies) if all(b == "main" for b in bodies) else bodies


def _model(
    motion: Motion, forces, samples: int, rtol: float, method: str, first_integral: bool
) -> _Model:
    forces = _forces_key(forces)
    if motion.key is None:
        return _build(motion, forces, samples, rtol, method, first_integral)
    key = (motion.key, forces, samples, rtol, method, first_integral)
    model = _CACHE.get(key)
    if model is None:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        model = _CACHE[key] = _build(motion, forces, samples, rtol, method, first_integral)
    return model


def model(motion: Motion, forces, samples: int, rtol: float, method: str, first_integral: bool):
    """The integrator and the sampled-output function of a maneuver structure
    (cached by ``motion.key``): ``.integrator`` maps (x0, p) to the states on
    the grid of :func:`grid`; ``.outputs`` maps (τ row, states, p) to the
    sampled outputs, ``.per_sample`` is the same at one sample.  p is laid out
    by :func:`parameter_vector`.  ``forces``: their number when all act on M,
    or the body of each (:func:`docking.phases.forces.bodies`)."""
    return _model(motion, forces, samples, rtol, method, first_integral)


def ode_function(motion: Motion, forces, first_integral: bool) -> ca.Function:
    """The scaled right-hand side ``maneuver_ode(tau, x, P) -> ode`` (SX) that the
    integrator of :func:`model` integrates: for variational equations built on it
    (``forces`` as in :func:`model`)."""
    tau = ca.SX.sym("tau")
    x = ca.SX.sym("x", _n_state(motion, first_integral))
    bodies = _bodies(forces)
    P = ca.SX.sym("P", _motion_slots(motion)[1] + fz.N_FORCE_PARAMS * len(bodies))
    rhs, _ = _dynamics(tau, x, P, motion, bodies, first_integral)
    return ca.Function("maneuver_ode", [tau, x, P], [rhs], ["tau", "x", "P"], ["ode"])


def integrator_options(method: str, rtol: float) -> dict:
    """Options of the maneuver's ``casadi.integrator`` for ``method`` and ``rtol``."""
    return _opts(method, rtol)


def grid(samples: int) -> list[float]:
    """The output grid in normalised time τ = t/T."""
    return _grid(samples)


def state_size(motion: Motion, first_integral: bool) -> int:
    """Length of the scaled integrator state."""
    return _n_state(motion, first_integral)


def parameter_vector(*, M, I, m, i, g, T, vs, VC0, H0c, motion, forces):
    """The integrator's parameter vector (SX, MX or numbers, via ``casadi.vertcat``)
    in the layout of the right-hand side: masses, inertias (row-major), g, T, the
    velocity scale V_s, V^c_0 (Eq. 12), H^c_0, the motion's and the forces' parameters."""
    return ca.vertcat(M, I, m, i, g, T, vs, VC0, H0c, motion, forces)


def initial_state(Omega0, T, first_integral: bool, aux0=()):
    """The scaled initial state: identity attitude, Ω̃ = Ω0 T (rates only), ΔV = 0."""
    parts = [ca.DM([1.0, 0.0, 0.0, 0.0])]
    if not first_integral:
        parts.append(Omega0 * T)
    parts.append(ca.DM.zeros(3))
    if len(aux0):
        parts.append(ca.DM(np.asarray(aux0, dtype=float)))
    return ca.vertcat(*parts)


class _Numbers:
    """The operations of :func:`velocity_scale` on numbers."""

    norm = staticmethod(lambda x: float(np.linalg.norm(x)))
    max = staticmethod(max)
    where = staticmethod(lambda c, a, b: a if c else b)


def velocity_scale(q0, sdot0, g, T, VC0, ops=_Numbers):
    """V_s, the scale of the integrator's velocity state, from the port's
    offset q0 and rate sdot0 at t = 0, gravity g, the duration T and V^c_0
    (Eq. 12): one formula for numbers and, with casadi ``ops``
    (``norm``, ``max``, ``where``), for the engine's graph.  It only scales a
    state, so its value does not change the solution."""
    span = ops.norm(q0) + ops.norm(sdot0) * T
    vs = ops.max(ops.max(ops.norm(g) * T, span / T), ops.norm(VC0) * 1e-6)
    return ops.where(vs > 0, vs, 1.0)


def _velocity_scale(motion: Motion, gravity: np.ndarray, VC0: np.ndarray) -> float:
    start = motion.at_start()
    return velocity_scale(start["q"], start["sdot"], gravity, motion.duration, VC0)


Formulation = Literal["auto", "rates", "first-integral"]


def integrate(
    *,
    main_mass: float,
    main_inertia: ArrayLike,
    rendezvous_mass: float,
    rendezvous_inertia: ArrayLike,
    Omega0: ArrayLike,
    VC0: ArrayLike,
    H0c: ArrayLike,
    motion: Motion,
    forces: Sequence[fz.ControlForce] | fz.ForceLaw = (),
    gravity: ArrayLike = (0.0, 0.0, 0.0),
    samples: int = 201,
    rtol: float = 1e-10,
    method: Method = "erk",
    formulation: Formulation = "auto",
) -> ManeuverResult:
    """Integrate M's motion from just after contact (t = 0+) to T.

    Parameters
    ----------
    main_mass, main_inertia : M and I (main axes).
    rendezvous_mass, rendezvous_inertia : m and i (rendezvous axes).
    Omega0 : M's angular velocity just after contact (main axes) [rad/s].
    VC0 : CMC velocity, main axes at contact, Eq. (12) [m/s].
    H0c : system angular momentum about the CMC after contact, main axes at
        contact [kg m^2/s] (the constant of Eq. 17).
    motion : the prescribed relative motion (:mod:`docking.phases.profiles`).
    forces : control forces (:class:`~docking.phases.forces.ControlForce`, on M or on m,
        ``body``), or a force law ``law(t, state)`` on M (integrated through a
        Python callback: slower).  Forces on m enter Eqs. (11), (16) and the
        mechanism wrench through f_m and n_m (generated ``maneuver_rates``).
    gravity : uniform g, main axes at contact [m/s^2] (acts at the CMC, Eq. 11).
    samples : number of output times, evenly spaced over [0, T], >= 2.
    rtol : relative tolerance of the integrator.
    method : ``"erk"`` (default: CasADi's adaptive explicit Runge-Kutta 5(4);
        the global error of the results is about ``rtol``) or ``"cvodes"``
        (Sundials CVODES, BDF with Newton iterations on the AD Jacobian: for
        stiff cases such as very high feedback gains; at equal ``rtol`` its
        global error is typically 10-30 times larger).
    formulation : ``"rates"`` integrates Ω from Eq. (16) solved for Ω̇
        (generated ``maneuver_rates``); ``"first-integral"`` integrates only
        the attitude and takes Ω from Eq. (17) (generated
        ``maneuver_angular_velocity``), which holds only without control
        forces and conserves h^c exactly (forces on m change h^c too, by
        n_m + r x f_m).  ``"auto"`` (default) uses the first integral when
        there are no control forces on either body.
    """
    if method not in METHODS:
        raise v.InputError(
            "maneuver.method", f"must be one of {', '.join(METHODS)}, got {method!r}"
        )
    if formulation not in ("auto", "rates", "first-integral"):
        raise v.InputError(
            "formulation", f"must be 'auto', 'rates' or 'first-integral', got {formulation!r}"
        )
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise v.InputError("maneuver.samples", f"must be an integer >= 2, got {samples!r}")
    samples = int(samples)
    rtol = float(v.scalar(rtol, "maneuver.rtol", positive=True))
    if rtol not in schema.RTOL_RANGE:
        raise v.InputError("maneuver.rtol", schema.RTOL_RANGE.reason(rtol))
    g = v.vector(gravity, "maneuver.gravity")
    Om0, VC0, H0c = (v.vector(a, n) for a, n in ((Omega0, "Omega0"), (VC0, "VC0"), (H0c, "H0c")))
    law = callable(forces)
    if not law:
        forces = tuple(forces)
        for k, f in enumerate(forces):
            if not isinstance(f, fz.ControlForce):
                raise v.InputError(f"maneuver.force[{k}]", f"expected a ControlForce, got {f!r}")
    forced = law or len(forces) > 0
    if formulation == "first-integral" and forced:
        raise v.InputError(
            "formulation", "the first integral (Eq. 17) holds only without control forces"
        )
    first_integral = formulation == "first-integral" or (formulation == "auto" and not forced)
    T = motion.duration
    check_turns(Om0, T, rtol, method)
    vs = _velocity_scale(motion, g, VC0)
    base = np.concatenate(
        [
            [float(main_mass)],
            np.asarray(main_inertia, dtype=float).reshape(9),
            [float(rendezvous_mass)],
            np.asarray(rendezvous_inertia, dtype=float).reshape(9),
            g,
            [T, vs],
            VC0,
            H0c,
            motion.params,
        ]
    )
    x0 = np.concatenate(
        [[1.0, 0.0, 0.0, 0.0], [] if first_integral else Om0 * T, np.zeros(3), motion.aux0]
    )
    if law:
        res = _integrate_law(base, x0, motion, forces, samples, rtol, method)
    else:
        P = np.concatenate([base, fz.params(forces)])
        model = _model(motion, fz.bodies(forces), samples, rtol, method, first_integral)
        xs = _run(model.integrator, x0, P)
        out = model.outputs(np.linspace(0.0, 1.0, samples), xs, P)
        res = {
            k: np.asarray(val, dtype=float).T
            for k, val in zip(model.outputs.name_out(), out, strict=True)
        }
        if all(f.body == "main" for f in forces):  # L itself, not L + 0 through the graph
            levers = np.array([f.lever_arm for f in forces]).reshape(len(forces), 3)
            res["lever_arm"] = np.broadcast_to(levers, (samples, len(forces), 3)).copy()
        else:  # m's forces move with m: q + C L
            res["lever_arm"] = res["lever_arm"].reshape(samples, len(forces), 3)
        res["control_force"] = res["control_force"].reshape(samples, len(forces), 3)
    return _result(res, T, samples)


def integration_failure(T: float, case: str = "") -> v.InputError:
    """The error for an integrator that failed on valid input: the scenario is
    too long, too fast or too stiff for the method (CLI exit 2, naming the keys
    to change), never a bare casadi error.  ``case`` names a sweep sample."""
    return v.InputError(
        "maneuver.duration",
        f"{case}the maneuver (T = {T:.6g} s) needs more than {_MAX_STEPS:,} integrator steps "
        f"in total (with erk: a step shorter than T/{_MAX_STEPS:,}) (README: 'Numerical "
        "accuracy and envelope'): shorten maneuver.duration or loosen maneuver.rtol; with "
        "erk, stiff control gains may need maneuver.method = 'cvodes'",
    )


def step_count(integ: ca.Function) -> int:
    """The steps the last call of a maneuver integrator took, over all its
    output intervals (erk reports ``n_steps``, CVODES ``nsteps``)."""
    stats = integ.stats()
    return int(stats.get("n_steps", stats.get("nsteps", 0)))


def check_steps(integ: ca.Function, T: float, case: str = "") -> None:
    """Refuse an integration that took more steps in total than the budget:
    CasADi's ``max_num_steps`` counts per output interval, so without this
    check fewer ``samples`` would allow fewer steps (CVODES, whose budget
    cannot be the step floor of erk, see ``_opts``)."""
    if step_count(integ) > _MAX_STEPS:
        raise integration_failure(T, case)


def _run(integ: ca.Function, x0: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Integrate; a failure of the integrator on valid input is the scenario's
    (too long, too fast or too stiff for the method), reported as an
    InputError naming the keys to change (CLI exit 2), never a bare casadi error."""
    T = float(P[_P_T])
    try:
        xf = integ(x0=x0, p=P)["xf"]
    except RuntimeError as exc:
        raise integration_failure(T) from exc
    check_steps(integ, T)
    xs = np.asarray(xf, dtype=float)
    if not np.all(np.isfinite(xs)):
        raise v.InputError(
            "maneuver",
            "the integration produced non-finite values "
            "(README: 'Numerical accuracy and envelope')",
        )
    return xs


def _result(res: dict, T: float, samples: int) -> ManeuverResult:
    t = np.linspace(0.0, T, samples)
    att = res["attitude"]
    att = att / np.linalg.norm(att, axis=1, keepdims=True)
    R_T = quaternion_matrix_np(att[-1])
    return ManeuverResult(
        t=t,
        Omega=res["Omega"],
        attitude=att,
        rotation_vector=res["rotation_vector"],
        control_force=res["control_force"],
        mechanism_force=res["mechanism_force"],
        mechanism_torque=res["mechanism_torque"],
        Omega_T=res["Omega"][-1].copy(),
        VC_T=R_T.T @ res["VC"][-1],
        VC=res["VC"],
        hc=res["hc"],
        Hc=res["Hc"],
        port_position=res["port_position"],
        q=res["q"],
        qdot_rel=res["qdot_rel"],
        C=res["C"].reshape(samples, 3, 3),
        nu=res["nu"],
        lever_arm=res["lever_arm"],
    )


# --------------------------------------------------------------------------
# force laws given as Python callables
# --------------------------------------------------------------------------


class _LawCallback(ca.Callback):
    """F and N of a user force law, as a CasADi node (numeric only; finite
    differences if a Jacobian is asked for)."""

    def __init__(self, law, base: np.ndarray, nx: int):
        ca.Callback.__init__(self)
        self.law = law
        self.T = float(base[_P_T])
        self.vs = float(base[_P_VS])
        self.VC0 = np.asarray(base[_P_VC0], dtype=float)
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
        _, _, F, N = _apply_law(self.law, tau * self.T, _state(x, self.T, self.vs, self.VC0))
        return [ca.DM(F), ca.DM(N)]


def _state(x: np.ndarray, T: float, vs: float, VC0: np.ndarray) -> fz.ManeuverState:
    q = x[0:4] / np.linalg.norm(x[0:4])
    return fz.ManeuverState(q, x[4:7] / T, VC0 + x[7:10] * vs, rotation_vector_np(q))


def _apply_law(law, t: float, state: fz.ManeuverState):
    levers, forces = fz.evaluate_law(law, t, state)
    F, N = fz.resultant(levers, forces) if len(forces) else (np.zeros(3), np.zeros(3))
    return levers, forces, F, N


def _integrate_law(base, x0, motion: Motion, law, samples, rtol, method) -> dict:
    nx = _n_state(motion, False)
    tau, x = ca.SX.sym("tau"), ca.SX.sym("x", nx)
    n_p = _motion_slots(motion)[1]
    P = ca.SX.sym("P", n_p)
    F_in, N_in = ca.SX.sym("F", 3), ca.SX.sym("N", 3)
    rhs, outs = _dynamics(tau, x, P, motion, 0, False, FN=(F_in, N_in))
    ode_fn = ca.Function("ode", [tau, x, P, F_in, N_in], [rhs])
    out_fn = ca.Function(
        "maneuver_outputs",
        [tau, x, P, F_in, N_in],
        list(outs.values()),
        ["tau", "x", "P", "F", "N"],
        list(outs),
    )
    cb = _LawCallback(law, base, nx)
    # The callback cannot live in an SX graph: assemble the ODE in MX.
    tau_m, x_m, P_m = ca.MX.sym("tau"), ca.MX.sym("x", nx), ca.MX.sym("P", n_p)
    F_m, N_m = cb(tau_m, x_m)
    dae = {"t": tau_m, "x": x_m, "p": P_m, "ode": ode_fn(tau_m, x_m, P_m, F_m, N_m)}
    integ = ca.integrator("maneuver_law", method, dae, 0.0, _grid(samples), _opts(method, rtol))
    xs = _run(integ, x0, base)
    grid = np.linspace(0.0, 1.0, samples)
    T, vs, VC0 = float(base[_P_T]), float(base[_P_VS]), np.asarray(base[_P_VC0])
    rows: list[dict] = []
    levers_all, forces_all = [], []
    for k in range(samples):
        xk = xs[:, k]
        levers, forces, F, N = _apply_law(law, grid[k] * T, _state(xk, T, vs, VC0))
        vals = out_fn(grid[k], xk, base, F, N)
        rows.append(
            {
                n: np.asarray(val, dtype=float).ravel()
                for n, val in zip(out_fn.name_out(), vals, strict=True)
            }
        )
        levers_all.append(levers)
        forces_all.append(forces)
    if len({len(f) for f in forces_all}) != 1:
        raise v.InputError(
            "maneuver.force", "the force law must return the same number of forces at every time"
        )
    res = {n: np.array([row[n] for row in rows]) for n in rows[0]}
    res["control_force"] = np.array(forces_all)
    res["lever_arm"] = np.array(levers_all)
    return res


__all__ = [
    "METHODS",
    "ManeuverResult",
    "grid",
    "initial_state",
    "integrate",
    "integrator_options",
    "check_steps",
    "check_turns",
    "integration_failure",
    "model",
    "ode_function",
    "parameter_vector",
    "state_size",
    "step_count",
]
