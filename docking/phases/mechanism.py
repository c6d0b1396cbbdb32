"""The maneuver with the mechanism as an impedance (issue 23).

Both vehicles fly free (6 degrees of freedom each) under the spring-damper
wrench of the generated ``mechanism_wrench`` (derive/mechanism.py), which
tracks the prescribed profile of :mod:`docking.phases.profiles` (the paper's
s(t), C(t) of Eqs. 16-22 becomes the reference s_ref, C_ref); each body's
state derivative is the generated ``compliant_body_rates`` (Newton, Euler).
The paper's prescription is the stiff limit of this model.

The pair acts at m's port point p: F on m, -F on M at the same point, a couple
N on m and -N on M, so that linear momentum and angular momentum about any
point are conserved exactly (the derivation checks it).

Numerical set-up (why, not what):

- Uniform gravity accelerates both bodies alike, and the wrench depends only
  on their relative state: the positions and velocities are integrated in
  the frame that moves with the CMC's free motion, R' = R - V^c_0 t - g t²/2
  (and V', r', v' alike).  They then stay of the size of the maneuver, so one
  absolute tolerance means the same thing for all of them, and g enters only
  the reported V^c.
- As in :mod:`docking.phases.maneuver`: τ = t/T, Ω̃ = Ω T, ω̃ = ω T, positions
  over L_s = V_s T and velocities over V_s (its velocity scale), the
  quaternions stabilised by κ(1 - |q|²) q, ``abstol = rtol * 1e-3`` and the
  same step budget; ``erk`` by default, ``cvodes`` for stiff mechanisms.
- θ = rotvec(C_ref Cᵀ) is formed from the matrix's quaternion on the branch
  w = sqrt(1 + tr)/2 > 0, valid for tracking angles below π (a mechanism
  that lets m turn half a revolution away from its reference is not tracking).
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from docking.engine import compiled as _compiled
from docking.engine import loader as _loader
from docking.io import schema
from docking.model import validate as v
from docking.model.results import ManeuverResult
from docking.model.rotations import (
    matrix_to_quaternion,
    quaternion_matrix,
    quaternion_matrix_np,
    quaternion_product,
    rotation_vector,
)
from docking.phases import forces as fz
from docking.phases import maneuver as mn
from docking.phases import profiles as pf
from docking.phases.profiles import Motion

_KAPPA = 1.0  # quaternion norm stabilisation gain, per unit τ
#: The sizes of the parameter vector's leading slots, in order.
_SLOTS = (
    ("M", 1),
    ("I", 9),
    ("m", 1),
    ("i", 9),
    ("T", 1),
    ("vs", 1),
    ("rho", 3),
    ("Cp", 9),
    ("stiffness", 6),
    ("damping", 6),
    ("qm0", 4),
)
_N_BASE = sum(n for _, n in _SLOTS)
#: The scaled state: R', V', Q, Ω̃, r', v', q, ω̃ (26), then the motion's auxiliary state.
_N_BODIES = 26


def _unpack(P) -> dict:
    out, at = {}, 0
    for name, n in _SLOTS:
        out[name] = P[at] if n == 1 else P[at : at + n]
        at += n
    return out


def _fn(name: str) -> ca.Function:
    return _loader.load(name).function


def _matrix_rotation_vector(Rm) -> ca.SX:
    """rotvec of a rotation matrix (SX), for angles below π (module docstring)."""
    tr = Rm[0, 0] + Rm[1, 1] + Rm[2, 2]
    w = ca.sqrt(ca.fmax(1 + tr, 0)) / 2
    vee = ca.vertcat(Rm[2, 1] - Rm[1, 2], Rm[0, 2] - Rm[2, 0], Rm[1, 0] - Rm[0, 1])
    return rotation_vector(ca.vertcat(w, vee / (4 * w)))


def _control_loads(p, bodies: tuple[str, ...], *, quat, Omega, quat_m, omega, C):
    """Each control force and its lever arm from its own body's mass centre,
    and the resultants and moments on M and on m about their mass centres,
    all in main axes at t (:func:`docking.phases.forces.wrenches`, Eq. 44)."""
    w = fz.wrenches(quat, Omega, quat_m, omega, C, p, bodies)
    return list(w.each), list(w.levers), w.F, w.N, w.f, w.n


def _dynamics(tau, x, P, motion: Motion, bodies: tuple[str, ...]):
    """The scaled ODE right-hand side and the sampled outputs (SX)."""
    b = _unpack(P)
    T, vs = b["T"], b["vs"]
    Ls = vs * T
    t = tau * T
    y = {
        "R": x[0:3] * Ls,
        "V": x[3:6] * vs,
        "Q": x[6:10] / ca.norm_2(x[6:10]),
        "Omega": x[10:13] / T,
        "r": x[13:16] * Ls,
        "v": x[16:19] * vs,
        "q": x[19:23] / ca.norm_2(x[19:23]),
        "omega": x[23:26] / T,
    }
    c = x[_N_BODIES:]
    p_motion = P[_N_BASE : _N_BASE + motion.params.size]
    p_forces = P[_N_BASE + motion.params.size :]
    mo = dict(zip(motion.function.name_out(), motion.function(t, p_motion, c), strict=True))
    wrench = _fn("mechanism_wrench")
    args = {
        **y,
        "rho": b["rho"],
        "Cp": b["Cp"],
        "stiffness": b["stiffness"],
        "damping": b["damping"],
        "s_ref": mo["s"],
        "sdot_ref": mo["sdot"],
        "nu_ref": mo["nu"],
    }
    C = ca.reshape(wrench.call({**args, "theta": ca.SX.zeros(3)})["C"], 3, 3).T
    C_ref = ca.reshape(mo["C"], 3, 3).T
    w = wrench.call({**args, "theta": _matrix_rotation_vector(C_ref @ C.T)})
    AM = quaternion_matrix(y["Q"])
    # the loads of the control forces: on M, and on m (about each mass centre)
    each, own, F, N, f, n = _control_loads(
        p_forces,
        bodies,
        quat=y["Q"],
        Omega=y["Omega"],
        quat_m=quaternion_product(_conjugate(b["qm0"]), y["q"]),
        omega=y["omega"],
        C=C,
    )
    F_M = w["force_M"] + AM @ F
    T_M = w["moment_M"] + AM @ N
    F_m = w["force_m"] + AM @ f
    T_m = w["moment_m"] + AM @ n
    levers = [L if body == "main" else w["qrel"] + L for body, L in zip(bodies, own, strict=True)]
    rates = _fn("compliant_body_rates")
    dM = rates.call(
        {"mass": b["M"], "inertia": b["I"], "quat": y["Q"], "omega": y["Omega"],
         "force": F_M, "moment": T_M}
    )  # fmt: skip
    dm = rates.call(
        {"mass": b["m"], "inertia": b["i"], "quat": y["q"], "omega": y["omega"],
         "force": F_m, "moment": T_m}
    )  # fmt: skip
    qM, qm = x[6:10], x[19:23]
    parts = [
        x[3:6],
        T * dM["acceleration"] / vs,
        T * dM["quat_dot"] + _KAPPA * (1 - ca.dot(qM, qM)) * qM,
        T * T * dM["omega_dot"],
        x[16:19],
        T * dm["acceleration"] / vs,
        T * dm["quat_dot"] + _KAPPA * (1 - ca.dot(qm, qm)) * qm,
        T * T * dm["omega_dot"],
    ]
    if motion.n_aux:
        rate = motion.aux_rate(t, p_motion, c)
        parts.append(T * rate + _KAPPA * (1 - ca.dot(c, c)) * c)
    outs = _outputs(b, y, w, AM, each, levers)
    return ca.vertcat(*parts), outs


def _conjugate(quat):
    return ca.vertcat(quat[0], -quat[1:4])


def _outputs(b, y, w, AM, each, levers) -> dict:
    M, m = b["M"], b["m"]
    Am = quaternion_matrix(y["q"])
    xc = (M * y["R"] + m * y["r"]) / (M + m)
    vc = (M * y["V"] + m * y["v"]) / (M + m)
    I, i = ca.reshape(b["I"], 3, 3).T, ca.reshape(b["i"], 3, 3).T
    # about the CMC: the orbital part of each body and its spin (inertial axes)
    Hc = (
        M * ca.cross(y["R"] - xc, y["V"] - vc)
        + m * ca.cross(y["r"] - xc, y["v"] - vc)
        + AM @ (I @ y["Omega"])
        + Am @ (i @ y["omega"])
    )
    return {
        "Omega": y["Omega"],
        "attitude": y["Q"],
        "rotation_vector": rotation_vector(y["Q"]),
        "control_force": ca.vertcat(*each) if each else ca.SX.zeros(0),
        "lever_arm": ca.vertcat(*levers) if levers else ca.SX.zeros(0),
        "mechanism_force": w["mechanism_force"],
        "mechanism_torque": w["mechanism_torque"],
        "dVC": vc,
        "hc": AM.T @ Hc,
        "Hc": Hc,
        "port_position": w["s"],
        "q": w["qrel"],
        "qdot_rel": w["qdot_rel"],
        "C": w["C"],
        "nu": w["nu"],
        "omega": y["omega"],
        "tracking_position": w["tracking_position"],
        "tracking_angle": w["tracking_angle"],
    }


@dataclass(frozen=True)
class _Model:
    integrator: ca.Function
    outputs: ca.Function  # mapped over the samples: (tau row, xs, P) -> ...
    sample: ca.Function  # one sample: (tau, x, P) -> the outputs


_CACHE: dict[tuple, _Model] = {}
_CACHE_SIZE = 16

Compiled = bool | Literal["cached"]


def _n_param(motion: Motion, n_forces: int) -> int:
    return _N_BASE + int(motion.params.size) + fz.N_FORCE_PARAMS * n_forces


def _build(motion: Motion, bodies, samples: int, rtol: float, method: str) -> _Model:
    tau = ca.SX.sym("tau")
    x = ca.SX.sym("x", _N_BODIES + motion.n_aux)
    P = ca.SX.sym("P", _n_param(motion, len(bodies)))
    rhs, outs = _dynamics(tau, x, P, motion, bodies)
    dae = {"t": tau, "x": x, "p": P, "ode": rhs}
    integ = ca.integrator(
        "mechanism", method, dae, 0.0, mn.grid(samples), mn.integrator_options(method, rtol)
    )
    out = ca.Function(
        "mechanism_outputs", [tau, x, P], list(outs.values()), ["tau", "x", "P"], list(outs)
    )
    return _Model(integ, out.map(samples, "serial"), out)


def _model(motion: Motion, bodies, samples: int, rtol: float, method: str) -> _Model:
    if motion.key is None:
        return _build(motion, bodies, samples, rtol, method)
    key = (motion.key, bodies, samples, rtol, method)
    model = _CACHE.get(key)
    if model is None:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        model = _CACHE[key] = _build(motion, bodies, samples, rtol, method)
    return model


def _run_function(model: _Model, samples: int) -> ca.Function:
    """(x0, P) -> the states on the grid and every sampled output: the
    integrator and the outputs in one function, for the C code generator."""
    x0 = ca.MX.sym("x0", model.integrator.size1_in("x0"))
    P = ca.MX.sym("P", model.integrator.size1_in("p"))
    xs = model.integrator(x0=x0, p=P)["xf"]
    outs = model.outputs(ca.DM(np.linspace(0.0, 1.0, samples)).T, xs, P)
    names = list(model.outputs.name_out())
    return ca.Function("mechanism_run", [x0, P], [xs, *outs], ["x0", "P"], ["xs", *names])


@functools.cache
def _source_key() -> str:
    """What the compiled maneuver is built from: the generated functions and
    the sources of the right-hand side."""
    h = hashlib.sha256(repr(sorted(_loader.manifest()["files"].items())).encode())
    for path in (__file__, mn.__file__, pf.__file__, fz.__file__):
        h.update(Path(path).read_bytes())
    return h.hexdigest()


def _compiled_run(motion: Motion, bodies, samples, rtol, method, compiled: Compiled):
    """The compiled (x0, P) -> (xs, outputs) of this structure, or None: erk
    only (CVODES is not code-generated), profiles only (a user function of
    time has no key); ``"cached"`` only loads a library already on disk."""
    if not compiled or method != "erk" or motion.key is None:
        return None
    key = [_source_key(), repr((motion.key, bodies, samples, rtol, method))]
    fn, ok = _compiled.compile_keyed(
        "mechanism_run",
        key,
        lambda: _run_function(_model(motion, bodies, samples, rtol, method), samples),
        flags=_compiled.ENGINE_FLAGS,
        build=compiled is True,
        announce="compiling the impedance maneuver to C (once per machine and structure, "
        "about a minute)...",
    )
    return fn if ok else None


def _six(value, key: str) -> np.ndarray:
    a = v.vector(value, key, size=6)
    if a.ndim != 1:
        raise v.InputError(key, "a maneuver takes one case, not a batch")
    if np.any(a < 0):
        raise v.InputError(key, f"must be >= 0, got {a.tolist()}")
    return a


def _rotation(value, key: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != (3, 3) or not np.all(np.isfinite(a)):
        raise v.InputError(key, "must be a finite 3x3 rotation matrix")
    if np.max(np.abs(a @ a.T - np.eye(3))) > 1e-9 or np.linalg.det(a) < 0:
        raise v.InputError(key, "must be a proper rotation matrix (orthonormal, det +1)")
    return a


def integrate(
    *,
    main_mass: float,
    main_inertia: ArrayLike,
    rendezvous_mass: float,
    rendezvous_inertia: ArrayLike,
    rendezvous_point: ArrayLike,
    port_attitude: ArrayLike,
    stiffness: ArrayLike,
    damping: ArrayLike,
    V0: ArrayLike,
    v0: ArrayLike,
    Omega0: ArrayLike,
    omega0: ArrayLike,
    relative_attitude0: ArrayLike,
    motion: Motion,
    forces: Sequence[fz.ControlForce] = (),
    gravity: ArrayLike = (0.0, 0.0, 0.0),
    samples: int = 201,
    rtol: float = 1e-10,
    method: mn.Method = "erk",
    compiled: Compiled = "cached",
) -> ManeuverResult:
    """Integrate both vehicles from just after contact (t = 0+) to T under
    the impedance mechanism (issue 23; the prescribed model, Eqs. 11-22, is
    its stiff limit).

    Parameters
    ----------
    main_mass, main_inertia : M and I (main axes).
    rendezvous_mass, rendezvous_inertia : m and i (rendezvous axes).
    rendezvous_point : ρ, m's port point from its mass centre, rendezvous axes [m].
    port_attitude : C_p, port axes -> main axes (the axes of the impedance).
    stiffness : k_t (3) [N/m] then k_r (3) [N m/rad], port axes, >= 0.
    damping : c_t (3) [N s/m] then c_r (3) [N m s/rad], port axes, >= 0.
    V0, v0, Omega0, omega0 : the contact's result, main axes at contact
        (omega0 is m's angular velocity in main axes, as ContactResult reports it).
    relative_attitude0 : C(0), rendezvous axes -> main axes at contact.
    motion : the reference s_ref(t), C_ref(t) (:mod:`docking.phases.profiles`).
    forces : control forces (:class:`~docking.phases.forces.ControlForce`), on
        M or on m (``force.body``).
    gravity : uniform g, main axes at contact [m/s^2], on both vehicles.
    samples, rtol, method : as for :func:`docking.phases.maneuver.integrate`.
    compiled : ``True`` runs the integrator and its outputs compiled to C
        (built once per machine and structure, then loaded; erk and profiles
        only), ``"cached"`` (default) only when that library is already on
        disk (:func:`prepare` builds it), ``False`` the CasADi virtual machine.
        The numbers are the same to rounding.

    Returns
    -------
    ManeuverResult with ``mechanism = "impedance"``: the actual relative state
    (q, qdot_rel, C, nu, port_position), the mechanism force -F and torque
    s x (-F) - N on M, ``tracking_position`` (C_pᵀ(s - s_ref)) and
    ``tracking_angle`` (rotvec(C C_refᵀ), port axes), m's ``omega``
    (rendezvous axes).
    """
    args = dict(locals())  # the keyword arguments, as problem() takes them
    if compiled not in (True, False, "cached"):
        raise v.InputError("compiled", f"must be True, False or 'cached', got {compiled!r}")
    pb = problem(**{k: val for k, val in args.items() if k != "compiled"}, build=False)
    motion, bodies, samples, rtol, method = pb.motion, pb.bodies, pb.samples, pb.rtol, pb.method
    x0, P, T, VC0, g = pb.x0, pb.P, pb.T, pb.VC0, pb.gravity
    run = _compiled_run(motion, bodies, samples, rtol, method, compiled)
    if run is not None:
        try:
            out = run(x0, P)
        except RuntimeError as exc:
            raise mn.integration_failure(T) from exc
        _finite_states(np.asarray(out[0], dtype=float))
        names = run.name_out()[1:]
        out = out[1:]
    else:
        model = _model(motion, bodies, samples, rtol, method)
        xs = _run(model.integrator, x0, P, T)
        out = model.outputs(np.linspace(0.0, 1.0, samples), xs, P)
        names = model.outputs.name_out()
    res = {k: np.asarray(val, dtype=float).T for k, val in zip(names, out, strict=True)}
    t = np.linspace(0.0, T, samples)
    res["VC"] = VC0 + g * t[:, None] + res.pop("dVC")
    return _result(res, t, len(bodies))


@dataclass(frozen=True)
class Problem:
    """The impedance maneuver of one case as the integrator sees it: the
    scaled initial state ``x0`` and parameter vector ``P`` (:data:`STIFFNESS`
    and :data:`DAMPING` are the mechanism's entries in it), and, unless built
    with ``build=False``, the CasADi functions: ``integrator`` (x0, p) -> xf on
    the grid τ = t/T of ``samples`` points, ``outputs`` (tau row, xs, P) -> the
    sampled outputs (``dVC``: the CMC velocity without V^c_0 + g t), and
    ``sample`` the outputs at one (tau, x, P), and ``ode`` (tau, x, P) -> ode,
    the right-hand side (for variational equations)."""

    motion: Motion
    bodies: tuple[str, ...]
    samples: int
    rtol: float
    method: str
    x0: np.ndarray
    P: np.ndarray
    T: float
    VC0: np.ndarray
    gravity: np.ndarray
    integrator: ca.Function | None = None
    outputs: ca.Function | None = None
    sample: ca.Function | None = None
    ode: ca.Function | None = None

    @property
    def options(self) -> dict:
        """The integrator's options (method, tolerances, step budget)."""
        return mn.integrator_options(self.method, self.rtol)


def _slot(name: str) -> slice:
    at = 0
    for n, size in _SLOTS:
        if n == name:
            return slice(at, at + size)
        at += size
    raise KeyError(name)


#: Where the stiffness (k_t then k_r, port axes) and the damping sit in ``Problem.P``.
STIFFNESS = _slot("stiffness")
DAMPING = _slot("damping")


def problem(
    *,
    main_mass: float,
    main_inertia: ArrayLike,
    rendezvous_mass: float,
    rendezvous_inertia: ArrayLike,
    rendezvous_point: ArrayLike,
    port_attitude: ArrayLike,
    stiffness: ArrayLike,
    damping: ArrayLike,
    V0: ArrayLike,
    v0: ArrayLike,
    Omega0: ArrayLike,
    omega0: ArrayLike,
    relative_attitude0: ArrayLike,
    motion: Motion,
    forces: Sequence[fz.ControlForce] = (),
    gravity: ArrayLike = (0.0, 0.0, 0.0),
    samples: int = 201,
    rtol: float = 1e-10,
    method: mn.Method = "erk",
    build: bool = True,
) -> Problem:
    """The arguments of :func:`integrate` checked (InputError naming the key)
    and packed for the integrator (:class:`Problem`), with its functions
    unless ``build=False``."""
    if method not in mn.METHODS:
        raise v.InputError(
            "maneuver.method", f"must be one of {', '.join(mn.METHODS)}, got {method!r}"
        )
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise v.InputError("maneuver.samples", f"must be an integer >= 2, got {samples!r}")
    samples = int(samples)
    rtol = float(v.scalar(rtol, "maneuver.rtol", positive=True))
    if rtol not in schema.RTOL_RANGE:
        raise v.InputError("maneuver.rtol", schema.RTOL_RANGE.reason(rtol))
    if callable(forces):
        raise v.InputError("maneuver.force", "a force law is not supported with maneuver.mechanism")
    forces = tuple(forces)
    for k, f in enumerate(forces):
        if not isinstance(f, fz.ControlForce):
            raise v.InputError(f"maneuver.force[{k}]", f"expected a ControlForce, got {f!r}")
    bodies = fz.bodies(forces)  # (ControlForce checked each body)
    k6 = _six(stiffness, "maneuver.mechanism.stiffness")
    c6 = _six(damping, "maneuver.mechanism.damping")
    Cp = _rotation(port_attitude, "port.attitude")
    C0 = _rotation(relative_attitude0, "rendezvous.attitude")
    g = v.vector(gravity, "maneuver.gravity")
    V0, v0 = v.vector(V0, "V0"), v.vector(v0, "v0")
    Om0, om0 = v.vector(Omega0, "Omega0"), v.vector(omega0, "omega0")
    rho = v.vector(rendezvous_point, "contact.rendezvous_point")
    M = float(v.scalar(main_mass, "main.mass", positive=True))
    m = float(v.scalar(rendezvous_mass, "rendezvous.mass", positive=True))
    I_M, i_m = (
        v.matrix(main_inertia, "main.inertia"),
        v.matrix(rendezvous_inertia, "rendezvous.inertia"),
    )
    T = motion.duration
    mn.check_turns(Om0, T, rtol, method)
    mn.check_turns(om0, T, rtol, method)
    VC0 = (M * V0 + m * v0) / (M + m)
    start = motion.at_start()
    vs = float(mn.velocity_scale(start["q"], start["sdot"], g, T, VC0))
    Ls = vs * T
    qm0 = matrix_to_quaternion(C0)
    P = np.concatenate(
        [
            [M],
            I_M.reshape(9),
            [m],
            i_m.reshape(9),
            [T, vs],
            rho,
            Cp.reshape(9),
            k6,
            c6,
            qm0,
            motion.params,
            fz.params(forces),
        ]
    )
    x0 = np.concatenate(
        [
            np.zeros(3),
            (V0 - VC0) / vs,
            [1.0, 0.0, 0.0, 0.0],
            Om0 * T,
            start["q"] / Ls,
            (v0 - VC0) / vs,
            qm0,
            (C0.T @ om0) * T,
            motion.aux0,
        ]
    )
    if not build:
        return Problem(motion, bodies, samples, rtol, method, x0, P, T, VC0, g)
    model = _model(motion, bodies, samples, rtol, method)
    return Problem(
        motion, bodies, samples, rtol, method, x0, P, T, VC0, g,
        model.integrator, model.outputs, model.sample, _ode_function(motion, bodies),
    )  # fmt: skip


def _ode_function(motion: Motion, bodies) -> ca.Function:
    tau = ca.SX.sym("tau")
    x = ca.SX.sym("x", _N_BODIES + motion.n_aux)
    P = ca.SX.sym("P", _n_param(motion, len(bodies)))
    rhs, _ = _dynamics(tau, x, P, motion, bodies)
    return ca.Function("mechanism_ode", [tau, x, P], [rhs], ["tau", "x", "P"], ["ode"])


def _run(integ: ca.Function, x0: np.ndarray, P: np.ndarray, T: float) -> np.ndarray:
    """Integrate; a failure on valid input is the scenario's (InputError, as
    :mod:`docking.phases.maneuver`)."""
    try:
        xf = integ(x0=x0, p=P)["xf"]
    except RuntimeError as exc:
        raise mn.integration_failure(T) from exc
    mn.check_steps(integ, T)
    return _finite_states(np.asarray(xf, dtype=float))


def _finite_states(xs: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(xs)):
        raise v.InputError(
            "maneuver.mechanism",
            "the integration produced non-finite values (a tracking angle near pi, or a "
            "stiffness too high for the method: try maneuver.method = 'cvodes')",
        )
    return xs


def _result(res: dict, t: np.ndarray, n_forces: int) -> ManeuverResult:
    samples = t.size
    att = res["attitude"]
    att = att / np.linalg.norm(att, axis=1, keepdims=True)
    R_T = quaternion_matrix_np(att[-1])
    return ManeuverResult(
        t=t,
        Omega=res["Omega"],
        attitude=att,
        rotation_vector=res["rotation_vector"],
        control_force=res["control_force"].reshape(samples, n_forces, 3),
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
        lever_arm=res["lever_arm"].reshape(samples, n_forces, 3),
        mechanism="impedance",
        tracking_position=res["tracking_position"],
        tracking_angle=res["tracking_angle"],
        omega=res["omega"],
    )


def mechanism_arguments(sc, contact) -> dict:
    """The keyword arguments of :func:`integrate` for a scenario with
    ``maneuver.mechanism`` and its contact result."""
    mv = sc.maneuver
    mech = mv.mechanism
    port = getattr(sc, "port", None)
    Cp = port.attitude if port is not None else schema.default("port.attitude")
    return {
        "main_mass": float(sc.main.mass),
        "main_inertia": sc.main.inertia,
        "rendezvous_mass": float(sc.rendezvous.mass),
        "rendezvous_inertia": sc.rendezvous.inertia,
        "rendezvous_point": sc.contact.rendezvous_point,
        "port_attitude": Cp,
        "stiffness": mech.stiffness,
        "damping": mech.damping,
        "V0": contact.V0,
        "v0": contact.v0,
        "Omega0": contact.Omega0,
        "omega0": contact.omega0,
        "relative_attitude0": sc.rendezvous.attitude,
        "motion": sc.motion(),
        "forces": mv.forces,
        "gravity": mv.gravity,
        "samples": mv.samples,
        "rtol": mv.rtol,
        "method": mv.method,
    }


def prepare(sc, contact=None, compiled: Compiled = True) -> bool:
    """Compile (once per machine) the impedance maneuver of scenario ``sc``,
    so that :func:`integrate` (and ``simulate``) with ``compiled="cached"``
    runs it compiled; returns whether it is.  ``contact``: its contact
    result (solved when not given).  ``compiled="cached"`` only asks whether
    the library is already on disk (builds nothing)."""
    if compiled not in (True, "cached"):
        raise v.InputError("compiled", f"must be True or 'cached', got {compiled!r}")
    contact = sc.solve_contact() if contact is None else contact
    kw = mechanism_arguments(sc, contact)
    forces = tuple(kw["forces"])
    motion = kw["motion"]
    rtol = float(kw["rtol"])
    return (
        _compiled_run(motion, fz.bodies(forces), int(kw["samples"]), rtol, kw["method"], compiled)
        is not None
    )


__all__ = [
    "DAMPING",
    "STIFFNESS",
    "Problem",
    "integrate",
    "mechanism_arguments",
    "prepare",
    "problem",
]
