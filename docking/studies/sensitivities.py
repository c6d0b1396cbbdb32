"""Exact sensitivities of the docking's loads and final state (automatic differentiation).

:func:`sensitivity` differentiates the engine (:mod:`docking.engine.core`: the
whole docking as one CasADi function of a flat parameter vector p) with
CasADi's algorithmic differentiation: through the generated closed forms of
contact (Eqs. 1-10) and latch (Eqs. 23-33), and through the maneuver
(Eqs. 11-22) by its sensitivity equations, adjoint or forward (variational).
No finite differences are involved.  With a maneuver, the engine is cut at
its integrator (:func:`docking.engine.core.split`) and the Jacobian is assembled by
the chain rule around it:

- where the outputs read fewer entries of x(T) than there are input
  directions (M's rate at T: 3 entries, against 18 directions on the
  benchmark), by the adjoint equations L' = -A^T L, one column per entry read,
  on a fixed grid: the right-hand side's AD Jacobian [A B] on the nominal
  state at 2K + 1 points, the classical Runge-Kutta method backward on K
  intervals, Richardson extrapolation against K/2 and K/4 intervals, whose
  difference is the error estimate;
- else, or where that estimate exceeds ``rtol`` in some column, by the
  forward variational equations S' = A S + B W, integrated with the state by
  the scenario's own integrator and step budget under error control.

``compiled=True`` code-generates and compiles each of these functions once
(libraries of about 0.5 MB), keyed by the structure, the outputs, the inputs'
slots and the sensitivity tolerance, and keeps them on disk like the engine.

Sensitivity tolerance.  As CVODES does with its separate sensitivity
tolerances, the sensitivity equations have their own relative tolerance
``rtol`` (default :data:`SENSITIVITY_RTOL`, or ``maneuver.rtol`` when that is
looser).  The nominal outputs ``values`` are the engine's: the state is
integrated at the scenario's ``maneuver.rtol`` as in :func:`docking.phases.simulate`,
and the closed forms after the integrator and their Jacobians are evaluated on
it.  Only the state's sensitivity comes from the sensitivity equations at
``rtol``: the adjoint's grid has K = 96 (rtol/1e-7)^(-1/4) intervals (the
method's order) and its error estimate must be within ``rtol`` of every
column's largest entry; the forward run integrates the state and S together
at ``rtol`` (absolute tolerance scaled as the state's), S inside the error
control (its steps scale about as rtol^(-1/5)).  The derivatives are the exact
derivatives of the sensitivity equations, solved to that tolerance; README
"Sensitivities and linear covariance" gives their measured accuracy.  With
``method = "cvodes"`` the derivative is CVODES's own at the scenario's
tolerances and ``rtol`` is only checked.

Inputs are dotted scenario keys (:data:`INPUTS`), outputs dotted keys of
``simulate(...).to_dict()`` with a fixed shape (:data:`OUTPUTS`).  The map from
scenario keys to p is linear at the nominal point, with three exceptions
handled here, all to first order exactly:

- ``rendezvous.attitude`` and ``latch.relative_attitude`` are perturbed by a
  small rotation δθ (main axes), C = exp([δθ]x) C0: three columns.  The
  engine describes the maneuver's rotation C(T) C(0)^T by an axis and an angle
  (``docking.phases.profiles``), so their derivatives come from the rotation's
  logarithm, differentiated here;
- inertia tensors stay symmetric: ``sens[y]["main.inertia"][..., j, k]`` is
  the symmetric gradient G with dy = Σ_jk G_jk dI_jk for every symmetric dI;
- defaults follow their source, as in :meth:`Scenario.motion` and the sweeps:
  without ``latch.port_position`` the port ends at ``contact.main_point``,
  without ``latch.relative_attitude`` C(T) = C(0).

Units are SI, frames those of the output (contact results in main axes at
contact, latch results and M's final state in main axes at T).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from docking.engine import api as engine
from docking.engine import compiled as cc
from docking.engine import loader as _loader
from docking.io.scenario import Scenario, ScenarioError, builtin, builtin_names, load_scenario
from docking.model.validate import InputError
from docking.phases import maneuver as mv
from docking.phases.simulate import LATCH_KEYS

# --------------------------------------------------------------------------
# outputs
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Output:
    """A differentiable output: ``key`` of ``simulate().to_dict()``."""

    key: str
    engine_name: str  #: output of the engine function
    shape: tuple[int, ...]
    unit: str
    description: str
    last_column: bool = False  #: a sampled engine output taken at t = T

    @property
    def size(self) -> int:
        return math.prod(self.shape)


@functools.cache
def _outputs() -> dict[str, Output]:
    out: dict[str, Output] = {}
    for port in _loader.ports("contact_prescribed").out_ports:
        name, sh = port.name, () if port.shape == (1, 1) else (port.shape[0],)
        out[f"contact.{name}"] = Output(
            f"contact.{name}", f"contact_{name}", sh, port.unit, port.description
        )
    latch = _loader.ports("latch")
    for name in LATCH_KEYS:
        port = latch.port(name)
        sh = () if port.shape == (1, 1) else (port.shape[0],)
        out[f"latch.{name}"] = Output(
            f"latch.{name}", f"latch_{name}", sh, port.unit, port.description
        )
    out["maneuver.Omega_T"] = Output(
        "maneuver.Omega_T",
        "maneuver_Omega_T",
        (3,),
        "rad/s",
        "angular velocity of M at T-, Eq. (24), main axes at T",
    )
    out["maneuver.VC_T"] = Output(
        "maneuver.VC_T", "maneuver_VC_T", (3,), "m/s", "CMC velocity at T, main axes at T"
    )
    out["maneuver.theta_T"] = Output(
        "maneuver.theta_T",
        "maneuver_rotation_vector",
        (3,),
        "rad",
        "M's rotation vector at T (rotation since contact), main axes at contact",
        last_column=True,
    )
    return out


#: Maxima over time (the sweep's records): not differentiable.
_MAXIMA = (
    "peak_mechanism_force",
    "peak_mechanism_torque",
    "peak_port_force",
    "peak_port_moment",
    "peak_control_force",
)


def output_keys(scenario=None) -> tuple[str, ...]:
    """The differentiable outputs (of ``scenario``'s phases when given)."""
    keys = tuple(_outputs())
    if scenario is None:
        return keys
    sc = as_scenario(scenario)
    phases = {"contact"}
    if sc.maneuver is not None:
        phases.add("maneuver")
        if sc.latch is not None:
            phases.add("latch")
    return tuple(k for k in keys if k.split(".")[0] in phases)


def resolve_output(key: str, sc: Scenario) -> Output:
    """The :class:`Output` of ``key``; InputError naming it if it has no derivative."""
    outs = _outputs()
    if key in outs:
        o = outs[key]
        phase = key.split(".")[0]
        if phase == "maneuver" and sc.maneuver is None:
            raise InputError(key, "the scenario has no [maneuver]")
        if phase == "latch" and sc.latch is None:
            raise InputError(key, "the scenario has no [latch]")
        return o
    section, _, name = key.partition(".")
    if name in _MAXIMA or key in _MAXIMA:
        raise InputError(key, "a maximum over time is not differentiable")
    # the maneuver's keys that are not outputs here are its sampled time histories
    if section == "maneuver" and name in mv.ManeuverResult.KEYS:
        raise InputError(
            key,
            "a time history has no fixed shape; differentiable: maneuver.Omega_T, "
            "maneuver.VC_T, maneuver.theta_T",
        )
    raise InputError(key, f"not a differentiable output (known: {', '.join(outs)})")


# --------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------

#: Differentiable scenario keys -> unit.  ``maneuver.force[k].<name>`` for
#: every force k as well (:data:`FORCE_INPUTS`).
INPUTS: dict[str, str] = {
    "main.mass": "kg",
    "main.inertia": "kg m^2",
    "main.velocity": "m/s",
    "main.angular_velocity": "rad/s",
    "rendezvous.mass": "kg",
    "rendezvous.inertia": "kg m^2",
    "rendezvous.attitude": "rad",
    "rendezvous.velocity": "m/s",
    "rendezvous.angular_velocity": "rad/s",
    "contact.main_point": "m",
    "contact.rendezvous_point": "m",
    "contact.relative_velocity": "m/s",
    "contact.relative_angular_velocity": "rad/s",
    "maneuver.duration": "s",
    "maneuver.gravity": "m/s^2",
    "latch.main_point": "m",
    "latch.port_position": "m",
    "latch.relative_attitude": "rad",
}
#: Inputs perturbed by a small rotation δθ, C = exp([δθ]x) C0 (three columns).
ROTATIONS = ("rendezvous.attitude", "latch.relative_attitude")
FORCE_INPUTS: dict[str, str] = {"k_attitude": "N/rad", "k_rate": "N s/rad", "lever_arm": "m"}

#: Scenario keys that fix the engine's structure: no derivative.
STRUCTURAL = (
    "contact.model",
    "maneuver.translation",
    "maneuver.rotation",
    "maneuver.samples",
    "maneuver.rtol",
    "maneuver.method",
)

_SLOT = {  # scenario key -> engine slot, where the key is the slot as it stands
    "main.mass": "M",
    "main.inertia": "I",
    "main.velocity": "U0",
    "main.angular_velocity": "Lambda0",
    "rendezvous.mass": "m",
    "rendezvous.inertia": "i",
    "rendezvous.velocity": "u0",
    "rendezvous.angular_velocity": "lambda0",
    "contact.main_point": "main_point",
    "contact.rendezvous_point": "rendezvous_point",
    "contact.relative_velocity": "qdot_c",
    "contact.relative_angular_velocity": "nu0",
    "maneuver.duration": "T",
    "maneuver.gravity": "g",
    "latch.main_point": "latch_point",
    "latch.port_position": "port_position",
}
_FORCE_KEY = re.compile(r"^maneuver\.force\[(\d+)\]\.(\w+)$")


def input_keys(scenario) -> tuple[str, ...]:
    """The differentiable inputs of ``scenario`` (every key :func:`sensitivity` accepts)."""
    sc = as_scenario(scenario)
    st = engine.structure(sc)
    out = []
    for key in INPUTS:
        try:
            _tangent(key, sc, st)
        except InputError:
            continue
        out.append(key)
    for k in range(st.n_forces):
        out += [f"maneuver.force[{k}].{name}" for name in FORCE_INPUTS]
    return tuple(out)


@dataclass(frozen=True)
class Input:
    """A differentiable input: p = p0 + D z to first order, z of ``shape``."""

    key: str
    shape: tuple[int, ...]
    unit: str
    nominal: np.ndarray
    D: np.ndarray  #: (len(p), size): the columns of dp/dz

    @property
    def size(self) -> int:
        return math.prod(self.shape)


@functools.lru_cache(maxsize=64)
def _slots(st: engine.Structure) -> dict[str, engine.Slot]:
    return {s.name: s for s in engine.layout(st)}


# The columns of a slot depend on the structure alone: built once (read-only,
# shared by every call; sensitivity() is called in loops, e.g. by lincov).
@functools.lru_cache(maxsize=1024)
def _unit_columns(slot: engine.Slot, n_p: int) -> np.ndarray:
    D = np.zeros((n_p, slot.size))
    D[slot.start + np.arange(slot.size), np.arange(slot.size)] = 1.0
    D.setflags(write=False)
    return D


@functools.lru_cache(maxsize=256)
def _symmetric_columns(slot: engine.Slot, n_p: int) -> np.ndarray:
    # column (j, k): dI = (E_jk + E_kj)/2, so J D is the symmetric gradient
    D = np.zeros((n_p, 9))
    for j in range(3):
        for k in range(3):
            D[slot.start + 3 * j + k, 3 * j + k] += 0.5
            D[slot.start + 3 * k + j, 3 * j + k] += 0.5
    D.setflags(write=False)
    return D


#: [e_j]x, j = 0, 1, 2: the generators of rotations (the derivatives of exp([δθ]x)).
_GENERATORS = np.array(
    [
        [[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
        [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],
        [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
    ]
)


def _log_jacobian(A: np.ndarray, B: np.ndarray) -> tuple[float, np.ndarray]:
    """The angle of R0 = A B and d(axis, angle)/dδθ (4 x 3) of R(δθ) =
    A exp([δθ]x) B at δθ = 0: the engine's axis-angle parameters of the
    maneuver's rotation.  Exact first derivatives of axis = w/|w|, angle =
    atan2(|w|, (tr R - 1)/2), w = vee(R), by the chain rule (dR_j = A [e_j]x B)."""
    R = A @ B
    w = _vee(R)
    s, c = math.sqrt(float(w @ w)), (float(np.trace(R)) - 1.0) / 2.0
    if s == 0.0:  # a null or half turn: no axis (the caller refuses it by its angle)
        return math.atan2(s, c), np.full((4, 3), np.nan)
    dR = A @ _GENERATORS @ B  # (j, 3, 3)
    dw = _vee(dR)  # (3, j)
    ds, dc = (w @ dw) / s, np.trace(dR, axis1=1, axis2=2) / 2.0
    J = np.empty((4, 3))
    J[0:3] = dw / s - np.outer(w, ds) / s**2
    J[3] = (c * ds - s * dc) / (s**2 + c**2)
    return math.atan2(s, c), J


def _vee(W: np.ndarray) -> np.ndarray:
    """:func:`docking.phases.profiles.vee` on numpy, over the last two axes (the
    components first): sin(angle) axis of a rotation."""
    W = W.reshape(-1, 9)
    return 0.5 * (W[:, [7, 2, 3]] - W[:, [5, 6, 1]]).T.squeeze()


#: Below this angle (or this close to a half turn) the axis of C(T) C(0)^T is
#: ill-defined and so is the engine's derivative by axis and angle.
_ANGLE_TOL = 1e-6


def _rotation_columns(key: str, sc: Scenario, st: engine.Structure, L, n_p: int) -> np.ndarray:
    """dp/dδθ for C0 -> exp([δθ]x) C0 (``rendezvous.attitude``) or CT ->
    exp([δθ]x) CT (``latch.relative_attitude``)."""
    D = np.zeros((n_p, 3))
    C0 = np.asarray(sc.rendezvous.attitude, dtype=float)
    la = sc.latch
    explicit_CT = la is not None and la.relative_attitude is not None
    if key == "rendezvous.attitude":
        s = L["C"]
        D[s.start : s.stop, :] = (_GENERATORS @ C0).reshape(3, 9).T
    moving = st.maneuver and st.rotation != "none"
    if key == "rendezvous.attitude" and not (moving and explicit_CT):
        return D  # C(T) follows C(0) (or does not matter): the axis and angle stay
    CT = np.asarray(la.relative_attitude, dtype=float)
    # R = CT C0^T; rendezvous.attitude: R(δθ) = CT C0^T exp(-[δθ]x), so A = R0,
    # B = I with δθ -> -δθ; latch.relative_attitude: R(δθ) = exp([δθ]x) CT C0^T.
    R0 = CT @ C0.T
    if key == "rendezvous.attitude":
        angle, J = _log_jacobian(R0, np.eye(3))
        J = -J
    else:
        angle, J = _log_jacobian(np.eye(3), R0)
    if not _ANGLE_TOL < angle < np.pi - _ANGLE_TOL:
        raise InputError(
            key,
            f"the maneuver's rotation C(T) C(0)^T turns by {angle:.3g} rad: its axis, a "
            "parameter of the engine, is not differentiable at a null or half turn",
        )
    a, t = L["axis"], L["angle"]
    D[a.start : a.stop, :] = J[0:3, :]
    D[t.start, :] = J[3, :]
    return D


def _nominal(key: str, sc: Scenario) -> np.ndarray:
    section, name = key.split(".", 1)
    if key in ROTATIONS:
        return np.zeros(3)  # δθ
    if section in ("main", "rendezvous"):
        return np.asarray(getattr(getattr(sc, section), name), dtype=float)
    if section == "contact":
        return np.asarray(getattr(sc.contact, name), dtype=float)
    m = _FORCE_KEY.match(key)
    if m:
        return np.asarray(getattr(sc.maneuver.forces[int(m.group(1))], m.group(2)), dtype=float)
    if section == "maneuver":
        return np.asarray(getattr(sc.maneuver, name), dtype=float)
    la = sc.latch
    if name == "port_position":
        return np.asarray(
            sc.contact.main_point if la.port_position is None else la.port_position, dtype=float
        )
    return np.asarray(la.main_point, dtype=float)


def _tangent(key: str, sc: Scenario, st: engine.Structure) -> Input:
    """The :class:`Input` of ``key``; InputError naming it when it has no derivative."""
    L = _slots(st)
    n_p = engine.size(st)
    section = key.split(".", 1)[0]
    m = _FORCE_KEY.match(key)
    if m:
        k, name = int(m.group(1)), m.group(2)
        if sc.maneuver is None or k >= st.n_forces:
            raise InputError(key, f"the scenario has no force {k} ([[maneuver.force]])")
        if name not in FORCE_INPUTS:
            raise InputError(
                key,
                f"not a differentiable input of a force (differentiable: "
                f"{', '.join(FORCE_INPUTS)}; direction and axis are unit vectors)",
            )
        slot = L[f"force[{k}].{name}"]
        return Input(
            key, slot.shape, FORCE_INPUTS[name], _nominal(key, sc), _unit_columns(slot, n_p)
        )
    if key in STRUCTURAL or (section == "maneuver" and key.startswith("maneuver.force")):
        raise InputError(key, "a structural key (it fixes the equations, not a number in them)")
    if key not in INPUTS:
        raise InputError(key, f"not a differentiable input (known: {', '.join(INPUTS)})")
    if section in ("maneuver", "latch") and sc.maneuver is None:
        raise InputError(key, "the scenario has no [maneuver]")
    if section == "latch" and sc.latch is None:
        raise InputError(key, "the scenario has no [latch]")
    if key in ("contact.relative_velocity", "contact.relative_angular_velocity"):
        if sc.maneuver is not None:
            raise InputError(
                key,
                "with a [maneuver] the contact prescriptions are implied by the maneuver at "
                "t = 0+; differentiate with respect to the velocities or the geometry instead",
            )
        if key.endswith("angular_velocity") and st.model == "torque-free":
            raise InputError(key, "not an input of the torque-free model")
    if key == "latch.port_position" and st.translation == "none":
        raise InputError(key, "translation 'none' holds the port at the contact point")
    if key == "latch.relative_attitude" and st.rotation == "none":
        raise InputError(key, "rotation 'none' holds m's attitude at C(0)")
    unit = INPUTS[key]
    if key in ROTATIONS:
        D = _rotation_columns(key, sc, st, L, n_p)
        return Input(key, (3,), unit, np.zeros(3), D)
    slot = L[_SLOT[key]]
    D = _symmetric_columns(slot, n_p) if key.endswith("inertia") else _unit_columns(slot, n_p)
    if key == "contact.main_point" and st.maneuver and "port_position" in L:
        la = sc.latch
        if la is None or la.port_position is None:  # the port ends where it started
            D = D + _unit_columns(L["port_position"], n_p)
    return Input(key, slot.shape, unit, _nominal(key, sc), D)


# --------------------------------------------------------------------------
# scenarios
# --------------------------------------------------------------------------


def as_scenario(scenario: Scenario | str | Path | Mapping) -> Scenario:
    """A :class:`~docking.Scenario` from itself, a built-in name, a TOML path or a dict
    (a ``[dispersions]`` table in it is ignored here)."""
    if isinstance(scenario, Scenario):
        sc = scenario
    elif isinstance(scenario, Mapping):
        sc = Scenario.from_dict(scenario)
    elif isinstance(scenario, str) and scenario in builtin_names():
        sc = builtin(scenario)
    elif isinstance(scenario, (str, Path)):
        sc = load_scenario(scenario)
    else:
        raise InputError(
            "scenario",
            f"expected a Scenario, a built-in name, a TOML path or a dict, got {scenario!r}",
        )
    problems = sc.problems()
    if problems:
        raise ScenarioError(problems)
    if not engine.supports(sc):
        raise InputError(
            "maneuver",
            "sensitivities need a maneuver given by profiles and ControlForces "
            "(not user functions of time, a force law or q(t), nu(t))",
        )
    return sc


# --------------------------------------------------------------------------
# the Jacobian
# --------------------------------------------------------------------------


@functools.lru_cache(maxsize=32)
def _jacobian_function(st: engine.Structure, outputs: tuple[Output, ...], nz: int) -> ca.Function:
    """(z, p0, D) -> (y, dy/dz) of y = the outputs at p = p0 + D z (MX, VM)."""
    fn = engine.function(st)
    n_p = engine.size(st)
    z = ca.MX.sym("z", nz)
    p0 = ca.MX.sym("p0", n_p)
    D = ca.MX.sym("D", n_p, nz)
    res = fn.call({"p": p0 + ca.mtimes(D, z)})
    parts = []
    for o in outputs:
        e = res[o.engine_name]
        parts.append(e[:, -1] if o.last_column else ca.vec(e))
    y = ca.vertcat(*parts)
    return ca.Function(
        "docking_sensitivity", [z, p0, D], [y, ca.jacobian(y, z)], ["z", "p0", "D"], ["y", "J"]
    )


@functools.lru_cache(maxsize=32)
def _compiled_jacobian(st: engine.Structure, outputs: tuple[Output, ...], nz: int, build: bool):
    if st.method == "cvodes":
        return None
    fn, ok = cc.compile_keyed(
        "docking_sensitivity",
        [repr(st), repr(outputs), str(nz), engine.sources_digest((__name__,))],
        lambda: _jacobian_function(st, outputs, nz),
        flags=engine.FLAGS,
        build=build,
    )
    return fn if ok else None


# The maneuver's derivatives by the variational equations.  The engine is cut
# at its integrator (engine.split): x0, P = pre(p) and y = post(p, xs).  The
# state sensitivity S = dx/dz (nx x nd) obeys S' = A S + B W, A = df/dx,
# B = df/dP restricted to the parameters the inputs move, W = dP/dz, with
# S(0) = dx0/dz; it is integrated with the state by the same integrator (the
# same method and step budget) at the sensitivity tolerance, the error control
# covering both (keeping S in it costs few steps: 261 against 248 at 1e-10 on
# the benchmark).  The state itself, for the values and the closed forms'
# Jacobians, comes from the engine's integrator at the scenario's tolerance.
# A and B are one SX Jacobian of the right-hand side, evaluated once per stage
# and multiplied by all directions (B by W's structural non-zeros only; and
# only the state entries the outputs need, with those they depend on, carry
# S): far fewer operations, and far smaller C,
# than CasADi's generic forward derivative of the integrator, which repeats
# the right-hand side's derivative for every direction.  Then, by the chain
# rule, dy/dz = dy/dp D + dy/dxs dxs/dz.


@functools.lru_cache(maxsize=64)
def _pre_pattern(st: engine.Structure) -> np.ndarray:
    """Structural non-zeros of d(x0, P)/dp (ones, (nx + nP) x n_p)."""
    sp = engine.split(st)
    p = ca.MX.sym("p", engine.size(st))
    J = ca.jacobian(ca.vertcat(*sp.pre(p)), p)
    return np.array(ca.DM(J.sparsity(), 1), dtype=float)


def _directions(
    st: engine.Structure, D: np.ndarray
) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]:
    """(P entries the inputs move, columns of D that reach the integrator, the
    structural non-zeros of W = dP_active/dz over those columns as column-major
    indices), from the structure and the slots D touches (not from its numbers,
    so that a compiled function serves every scenario of the structure and
    inputs)."""
    starts = np.array([sl.start for sl in engine.layout(st)])
    per_slot = np.logical_or.reduceat(D != 0, starts, axis=0)  # slots x columns
    return _reach(st, per_slot.tobytes(), per_slot.shape[1])


@functools.lru_cache(maxsize=256)
def _reach(st: engine.Structure, per_slot: bytes, nz: int):
    pattern, slot = _pre_pattern(st), _slot_index(st)
    touched = np.frombuffer(per_slot, dtype=bool).reshape(-1, nz)[slot]
    reach = (pattern @ touched) != 0  # (nx + nP) x nz
    nx = _state_size(st)
    active = tuple(int(i) for i in np.flatnonzero(np.any(reach[nx:], axis=1)))
    cols = tuple(int(j) for j in np.flatnonzero(np.any(reach, axis=0)))
    W = reach[nx:][list(active)][:, list(cols)]
    wnz = tuple(int(k) for k in np.flatnonzero(W.reshape(-1, order="F")))
    return active, cols, wnz


@functools.lru_cache(maxsize=64)
def _slot_index(st: engine.Structure) -> np.ndarray:
    """The slot number of every entry of p."""
    return np.concatenate([np.full(s.size, k) for k, s in enumerate(engine.layout(st))])


def _state_size(st: engine.Structure) -> int:
    return engine.split(st).ode.size1_in(1)


@functools.lru_cache(maxsize=32)
def _variational_integrator(
    st: engine.Structure,
    active: tuple[int, ...],
    nd: int,
    wnz: tuple[int, ...],
    rtol: float,
    rows: tuple[int, ...],
) -> ca.Function:
    """The integrator of (x_R, S_R), the state's entries ``rows`` (closed under
    the right-hand side's dependence) and their sensitivities: x_R(0), P ->
    x_R and S_R = dx_R/dz on the grid {0, 1}, by the scenario's method and
    step budget at the sensitivity tolerance ``rtol`` (the abstol of
    :func:`docking.phases.maneuver.integrator_options`).  Its parameters are P and the
    entries ``wnz`` of W = dP_active/dz, the others being structural zeros:
    the products with them are not formed."""
    sp = engine.split(st)
    nx, nP = sp.ode.size1_in(1), sp.ode.size1_in(2)
    nr = len(rows)
    tau, xr, P = ca.SX.sym("tau"), ca.SX.sym("x", nr), ca.SX.sym("P", nP)
    x = ca.SX.zeros(nx)
    for k, r in enumerate(rows):
        x[r] = xr[k]  # the other entries do not reach these rows' right-hand side
    f = sp.ode(tau, x, P)[list(rows)]
    S, w = ca.SX.sym("S", nr, nd), ca.SX.sym("w", len(wnz))
    na = len(active)
    rc = [(k % na, k // na) for k in wnz]
    W = ca.SX(ca.Sparsity.triplet(na, nd, [r for r, _ in rc], [c for _, c in rc]), w)
    AB = ca.jacobian(f, ca.vertcat(xr, P[list(active)]))
    ode = ca.densify(ca.vertcat(f, ca.vec(ca.mtimes(AB, ca.vertcat(S, W)))))
    none = ca.SX(0, 1)
    dae = ca.Function(
        "docking_variational_ode",
        [tau, ca.vertcat(xr, ca.vec(S)), none, ca.vertcat(P, w), none],
        [ode, none, none, none],
        ca.dyn_in(),
        ca.dyn_out(),
        {"cse": True},
    )
    opts = mv.integrator_options(st.method, rtol)
    return ca.integrator("maneuver_variational", st.method, dae, 0.0, [0.0, 1.0], opts)


@functools.lru_cache(maxsize=64)
def _state_rows(st: engine.Structure, needed: tuple[int, ...]) -> tuple[int, ...]:
    """The state entries whose sensitivities the entries ``needed`` of x(T)
    depend on: ``needed`` closed under the structural non-zeros of df/dx."""
    sp = engine.split(st)
    nx = sp.ode.size1_in(1)
    tau, x, P = ca.SX.sym("tau"), ca.SX.sym("x", nx), ca.SX.sym("P", sp.ode.size1_in(2))
    A = np.array(ca.DM(ca.jacobian(sp.ode(tau, x, P), x).sparsity(), 1)) != 0
    rows = set(needed)
    while True:
        more = {int(j) for i in rows for j in np.flatnonzero(A[i])} - rows
        if not more:
            return tuple(sorted(rows))
        rows |= more


@functools.lru_cache(maxsize=32)
def _nominal_integrator(st: engine.Structure, intervals: int = 1) -> ca.Function:
    """The engine's integrator (its right-hand side, method and options) on the
    grid j/intervals, j = 0..intervals: the nominal state at the scenario's own
    tolerance (erk's steps do not depend on the grid: x(T) is the engine's)."""
    sp = engine.split(st)
    nx, nP = sp.ode.size1_in(1), sp.ode.size1_in(2)
    tau, x, P = ca.SX.sym("tau"), ca.SX.sym("x", nx), ca.SX.sym("P", nP)
    dae = {"t": tau, "x": x, "p": P, "ode": sp.ode(tau, x, P)}
    grid = np.linspace(0.0, 1.0, intervals + 1).tolist()
    return ca.integrator("maneuver", st.method, dae, 0.0, grid, sp.options)


@functools.lru_cache(maxsize=32)
def _closed_forms(
    st: engine.Structure, outputs: tuple[Output, ...]
) -> tuple[ca.Function, ca.Function, tuple[int, ...], tuple[int, ...]]:
    """The closed forms before and after the integrator with their Jacobians:
    ``pre(p) -> (x0; P), d(x0; P)/dp`` and ``post(p, P, xs) -> y, dy/dp,
    dy/dP, dy/dxs``; and the entries of x(T) the outputs read, with those
    entries closed under the right-hand side's dependence (the state rows that
    need sensitivities)."""
    sp = engine.split(st)
    nx = _state_size(st)
    # SX: one flat graph with common subexpressions shared (a small C file;
    # CasADi's MX Jacobians of the generated functions made 3 MB of it).  The
    # MX sparsity of d(x0, P)/dp masks the SX one: V_s is declared without
    # derivatives (engine), which the expanded graph does not keep in every
    # AD mode.
    pre = sp.pre.expand()
    pp = pre.sx_in(0)
    v = ca.vertcat(*pre.call([pp]))
    mask = ca.DM(_pre_pattern(st))
    Jpre_sx = ca.jacobian(v, pp) * mask
    pre_fn = ca.Function("pre", [pp], [v, Jpre_sx], {"cse": True})
    post = sp.post.expand()
    pp, PP, xx = post.sx_in()
    res = post.call({"p": pp, "P": PP, "xs": xx})
    parts = []
    for o in outputs:
        e = res[o.engine_name]
        parts.append(e[:, -1] if o.last_column else ca.vec(e))
    yy = ca.vertcat(*parts)
    post_fn = ca.Function(
        "post",
        [pp, PP, xx],
        [yy, ca.jacobian(yy, pp), ca.jacobian(yy, PP), ca.jacobian(yy, xx)],
        {"cse": True},
    )
    # Only the entries of x(T) that the outputs read, and those they depend
    # on, need sensitivities (e.g. not the CMC velocity's for the loads and rates).
    JX_T = np.array(ca.DM(post_fn.sparsity_out(3), 1))[:, nx:] != 0
    needed = tuple(int(r) for r in np.flatnonzero(JX_T.any(axis=0)))
    return pre_fn, post_fn, needed, _state_rows(st, needed)


@functools.lru_cache(maxsize=32)
def _variational_function(
    st: engine.Structure,
    outputs: tuple[Output, ...],
    nz: int,
    active: tuple[int, ...],
    cols: tuple[int, ...],
    wnz: tuple[int, ...],
    rtol: float,
) -> ca.Function:
    """(p0, D) -> (y, dy/dz) at z = 0 of y = the outputs at p = p0 + D z, by the
    variational equations at the sensitivity tolerance ``rtol`` (MX;
    ``st.samples`` must be 2).  y, and the closed forms' Jacobians after the
    integrator, are evaluated at the nominal state integrated at the
    scenario's tolerance ``st.rtol``, as the engine does; only S = dx/dz
    comes from the run at ``rtol``."""
    n_p, nx, nd = engine.size(st), _state_size(st), len(cols)
    pre_fn, post_fn, _, rows = _closed_forms(st, outputs)
    p0 = ca.MX.sym("p0", n_p)
    D = ca.MX.sym("D", n_p, nz)
    v, Jpre = pre_fn(p0)
    x0, P = v[:nx], v[nx:]
    W = ca.mtimes(Jpre, D)  # d(x0, P)/dz
    Wd = W[:, list(cols)] if nd else ca.MX(nx + P.numel(), 0)
    Wa = Wd[[nx + i for i in active], :] if active else ca.MX(0, nd)
    if nd and rows:
        integ = _variational_integrator(st, active, nd, wnz, rtol, rows)
        S0 = Wd[list(rows), :]
        x0r = x0[list(rows)]
        w = ca.vec(Wa)[list(wnz)] if wnz else ca.MX(0, 1)
        xf = integ(x0=ca.vertcat(x0r, ca.vec(S0)), p=ca.vertcat(P, w))["xf"]
    # the engine's state (S is out of its error control), even at rtol = st.rtol
    xs = _nominal_integrator(st)(x0=x0, p=P)["xf"]
    y, Jp, JP, JX = post_fn(p0, P, xs)
    J = ca.mtimes(Jp, D) + ca.mtimes(JP, W[nx:, :]) + ca.mtimes(JX[:, :nx], W[:nx, :])
    if nd and rows:
        nr = len(rows)
        ST = ca.reshape(xf[nr:, 1], nr, nd)
        E = np.zeros((nd, nz))
        E[np.arange(nd), list(cols)] = 1.0  # the integrator's directions -> columns of D
        JXr = JX[:, [nx + r for r in rows]]
        J = J + ca.mtimes(ca.mtimes(JXr, ST), ca.DM(E))
    return ca.Function(
        "docking_sensitivity_variational",
        [p0, D],
        [ca.densify(y), ca.densify(J)],
        ["p0", "D"],
        ["y", "J"],
    )


# The adjoint on a fixed grid.  Where the outputs read fewer entries of x(T)
# (k: 3 for M's rate, the benchmark's) than there are input directions (18),
# the adjoint is cheaper: L' = -A^T L with L(T) = e_i, one column per entry
# read, and dx_i(T)/dz = L(0)^T S(0) + (int_0^1 B^T L dtau)^T W.  The
# right-hand side's Jacobian [A B] is evaluated on the nominal state at the
# 2K + 1 points tau = j/(2K), from the dense output of the engine's integrator
# (its steps do not depend on the grid), and the linear adjoint equations are
# integrated backward by the classical Runge-Kutta method on the K intervals
# (its middle stages share their point; the Jacobian depends on tau alone).
# Richardson: the same on K/2 and K/4 intervals (every other point, every
# fourth) gives the extrapolations R = (16 G_K - G_K/2)/15 and R' = (16 G_K/2 -
# G_K/4)/15; the result is R, with the error estimate E = |R - R'|/31 (the
# next term of the error, h^5), as an embedded Runge-Kutta pair propagates its
# higher order.  sensitivity() takes it only where E <= rtol |G| column by
# column, else it integrates the forward variational equations under error
# control.  (On the benchmark: 193 evaluations of [A B], against 73 steps of 6
# stages for the forward run, and 3 directions instead of 18.  Integrating the
# state backward with L instead is unstable for a damped, controlled maneuver,
# and CasADi's taped adjoint of erk, a vector-Jacobian product per stage, cost
# as much as the forward run.)

#: Adjoint intervals K at the default sensitivity tolerance; K grows as
#: rtol^(-1/4), the order of the method.
_ADJOINT_INTERVALS = 96


@functools.lru_cache(maxsize=64)
def _needed(st: engine.Structure, outputs: tuple[Output, ...]) -> tuple[int, ...]:
    """The entries of x(T) the outputs read (the sparsity of the engine's
    post-integrator graph: no derivative is built)."""
    sp, nx = engine.split(st), _state_size(st)
    xs = sp.post.index_in("xs")
    read = np.zeros(2 * nx, dtype=bool)
    for o in outputs:
        pattern = np.array(ca.DM(sp.post.sparsity_jac(xs, sp.post.index_out(o.engine_name)), 1))
        if o.last_column:
            pattern = pattern[-o.size :]
        read |= pattern.any(axis=0) != 0
    return tuple(int(r) for r in np.flatnonzero(read[nx:]))


def _adjoint_applies(st: engine.Structure, outputs: tuple[Output, ...], nd: int) -> bool:
    """Whether the adjoint is the cheaper: fewer entries of x(T) read than directions."""
    needed = _needed(st, outputs)
    return bool(nd and needed and len(needed) < nd)


def _adjoint_intervals(rtol: float) -> int:
    k = math.ceil(_ADJOINT_INTERVALS * (SENSITIVITY_RTOL / rtol) ** 0.25)
    return k + (-k) % 4


@functools.lru_cache(maxsize=32)
def _coefficients(
    st: engine.Structure, active: tuple[int, ...], rows: tuple[int, ...]
) -> ca.Function:
    """(tau, x_R, P) -> [A B] = d f_R / d(x_R, P_active), the state's entries
    ``rows`` (closed under the right-hand side's dependence): one SX Jacobian."""
    sp = engine.split(st)
    nx, nP = sp.ode.size1_in(1), sp.ode.size1_in(2)
    tau, xr, P = ca.SX.sym("tau"), ca.SX.sym("x", len(rows)), ca.SX.sym("P", nP)
    x = ca.SX.zeros(nx)
    for k, r in enumerate(rows):
        x[r] = xr[k]  # the other entries do not reach these rows' right-hand side
    f = sp.ode(tau, x, P)[list(rows)]
    AB = ca.jacobian(f, ca.vertcat(xr, P[list(active)]))
    return ca.Function(
        "docking_adjoint_coefficients",
        [tau, xr, P],
        [AB],
        ["tau", "x", "P"],
        ["AB"],
        {"cse": True},
    )


def _adjoint_step(sparsity: ca.Sparsity, nr: int, k: int) -> ca.Function:
    """One backward step of length h of the classical Runge-Kutta method for
    dL/ds = A^T L, dQ/ds = B^T L (s = 1 - tau), from [A B] at the start, the
    middle and the end of the step: (L, Q, M0, M1, M2, h) -> (L, Q)."""
    na = sparsity.size2() - nr
    L, Q, h = ca.SX.sym("L", nr, k), ca.SX.sym("Q", na, k), ca.SX.sym("h")
    M = [ca.SX.sym(f"M{j}", sparsity) for j in range(3)]

    def rate(Mj, Lj):
        return ca.mtimes(Mj.T, Lj)  # (A^T L; B^T L)

    k1 = rate(M[0], L)
    k2 = rate(M[1], L + h / 2 * k1[:nr, :])
    k3 = rate(M[1], L + h / 2 * k2[:nr, :])
    k4 = rate(M[2], L + h * k3[:nr, :])
    inc = h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function(
        "adjoint_step", [L, Q, *M, h], [L + inc[:nr, :], Q + inc[nr:, :]], {"cse": True}
    )


@functools.lru_cache(maxsize=32)
def _adjoint_function(
    st: engine.Structure,
    outputs: tuple[Output, ...],
    nz: int,
    active: tuple[int, ...],
    cols: tuple[int, ...],
    K: int,
) -> ca.Function | None:
    """(p0, D) -> (y, dy/dz, G, E) as :func:`_variational_function`, by the
    adjoint on the fixed grid of K intervals (above): G = d x_needed(T)/dz
    over the columns ``cols`` (extrapolated) and E its error estimate, both
    k x nd.  None where the forward equations are not dearer (as many
    directions as entries read)."""
    n_p, nx, nd = engine.size(st), _state_size(st), len(cols)
    if not _adjoint_applies(st, outputs, nd):
        return None
    pre_fn, post_fn, _, _ = _closed_forms(st, outputs)
    needed = _needed(st, outputs)
    rows = _state_rows(st, needed)
    k, nr, na = len(needed), len(rows), len(active)
    p0 = ca.MX.sym("p0", n_p)
    D = ca.MX.sym("D", n_p, nz)
    v, Jpre = pre_fn(p0)
    x0, P = v[:nx], v[nx:]
    W = ca.mtimes(Jpre, D)  # d(x0, P)/dz
    Wd = W[:, list(cols)]
    S0, Wa = Wd[list(rows), :], Wd[[nx + i for i in active], :]
    xg = _nominal_integrator(st, 2 * K)(x0=x0, p=P)["xf"]  # the engine's state at j/(2K)
    y, Jp, JP, JX = post_fn(p0, P, ca.horzcat(xg[:, 0], xg[:, 2 * K]))
    J = ca.mtimes(Jp, D) + ca.mtimes(JP, W[nx:, :]) + ca.mtimes(JX[:, :nx], W[:nx, :])
    coef = _coefficients(st, active, rows)
    sp_ab = coef.sparsity_out(0)
    # [A B] at tau = 1 - j/(2K), j = 0..2K (backward in time, so that the
    # points of the steps are regular slices and the C code stays small)
    back = list(range(2 * K, -1, -1))
    taus = ca.DM(np.linspace(1.0, 0.0, 2 * K + 1)).T
    AB = coef.map(2 * K + 1)(taus, xg[list(rows), back], ca.repmat(P, 1, 2 * K + 1))
    w = sp_ab.size2()
    ABv = ca.reshape(AB, nr * w, 2 * K + 1)  # one column per point

    def blocks(start, step, n):  # [A B] at the points start + step m, m < n, side by side
        return ca.reshape(ABv[:, ca.Slice(start, start + step * (n - 1) + 1, step)], nr, w * n)

    L0 = np.zeros((nr, k))
    L0[[rows.index(r) for r in needed], np.arange(k)] = 1.0
    G = []
    for step in (1, 2, 4):  # K intervals, K/2 (every other point), K/4
        n = K // step
        Ls, Qs = _adjoint_step(sp_ab, nr, k).mapaccum("adjoint_steps", n, 2)(
            ca.DM(L0),
            ca.DM.zeros(na, k),
            blocks(0, 2 * step, n),
            blocks(step, 2 * step, n),
            blocks(2 * step, 2 * step, n),
            ca.DM.ones(1, n) * (step / K),
        )
        L, Q = Ls[:, (n - 1) * k :], Qs[:, (n - 1) * k :]
        G.append(ca.mtimes(L.T, S0) + ca.mtimes(Q.T, Wa))  # d x_needed(T)/dz, k x nd
    R = [G[j] + (G[j] - G[j + 1]) / 15 for j in range(2)]
    Gx, E = R[0], ca.fabs(R[0] - R[1]) / 31
    cols_to_z = np.zeros((nd, nz))
    cols_to_z[np.arange(nd), list(cols)] = 1.0
    J = J + ca.mtimes(ca.mtimes(JX[:, [nx + r for r in needed]], Gx), ca.DM(cols_to_z))
    return ca.Function(
        "docking_sensitivity_adjoint",
        [p0, D],
        [ca.densify(y), ca.densify(J), ca.densify(Gx), ca.densify(E)],
        ["p0", "D"],
        ["y", "J", "G", "E"],
    )


def _adjoint_accurate(G: np.ndarray, E: np.ndarray, rtol: float) -> bool:
    """Whether the adjoint's error estimate is within ``rtol`` of every column."""
    return bool(np.all(E.max(axis=0) <= rtol * np.abs(G).max(axis=0)))


@functools.lru_cache(maxsize=32)
def _compiled_adjoint(
    st: engine.Structure,
    outputs: tuple[Output, ...],
    nz: int,
    active: tuple[int, ...],
    cols: tuple[int, ...],
    K: int,
    build: bool,
):
    if st.method == "cvodes" or not _adjoint_applies(st, outputs, len(cols)):
        return None
    fn, ok = cc.compile_keyed(
        "docking_sensitivity_adjoint",
        [
            repr(st),
            repr(outputs),
            str(nz),
            repr(active),
            repr(cols),
            str(K),
            engine.sources_digest((__name__,)),
        ],
        lambda: _adjoint_function(st, outputs, nz, active, cols, K),
        flags=engine.FLAGS,
        build=build,
    )
    return fn if ok else None


def _call(fn: ca.Function, p0: np.ndarray, D: np.ndarray) -> list[np.ndarray]:
    """The outputs (y, J, ...) of a sensitivity function, as 2-D arrays,
    through a zero-copy buffer (column-major: each comes back transposed in
    row-major memory)."""
    p0 = np.ascontiguousarray(p0, dtype=float)
    Dt = np.ascontiguousarray(np.asarray(D, dtype=float).T)
    res = [np.empty((fn.size2_out(j), fn.size1_out(j))) for j in range(fn.n_out())]
    buf, trigger = fn.buffer()
    buf.set_arg(0, memoryview(p0))
    buf.set_arg(1, memoryview(Dt.reshape(-1)))
    for j, r in enumerate(res):
        buf.set_res(j, memoryview(r.reshape(-1)))
    trigger()
    if buf.ret() != 0:
        raise RuntimeError("sensitivity: the integrator failed (step limit or step size underflow)")
    return [r.T for r in res]


@functools.lru_cache(maxsize=32)
def _compiled_variational(
    st: engine.Structure,
    outputs: tuple[Output, ...],
    nz: int,
    active: tuple[int, ...],
    cols: tuple[int, ...],
    wnz: tuple[int, ...],
    rtol: float,
    build: bool,
):
    if st.method == "cvodes":
        return None
    fn, ok = cc.compile_keyed(
        "docking_sensitivity_variational",
        [
            repr(st),
            repr(outputs),
            str(nz),
            repr(active),
            repr(cols),
            repr(wnz),
            repr(rtol),
            engine.sources_digest((__name__,)),
        ],
        lambda: _variational_function(st, outputs, nz, active, cols, wnz, rtol),
        flags=engine.FLAGS,
        build=build,
    )
    return fn if ok else None


class Sensitivity(dict):
    """``sens[output][input]``: ∂output/∂input, an ndarray of shape
    (*output shape, *input shape), SI units, the output's frame.

    Also: ``values[output]`` (nominal outputs), ``inputs[input]`` (nominal
    inputs; zeros for a rotation δθ), ``output_units``, ``input_units``,
    ``scenario``, ``rtol`` (the sensitivity tolerance the derivatives were
    integrated at).
    """

    values: dict[str, np.ndarray]
    inputs: dict[str, np.ndarray]
    output_units: dict[str, str]
    input_units: dict[str, str]
    scenario: Scenario
    rtol: float

    def unit(self, output: str, input: str) -> str:
        """Unit of ``self[output][input]``, e.g. ``"N s per kg"``."""
        return f"{self.output_units[output]} per {self.input_units[input]}"

    def elasticity(self, output: str, input: str) -> np.ndarray:
        """∂ln y/∂ln x, elementwise (NaN where y or x is zero, or x is a rotation)."""
        J = self[output][input]
        y = np.asarray(self.values[output], dtype=float)
        x = np.asarray(self.inputs[input], dtype=float)
        yy = y.reshape(y.shape + (1,) * x.ndim)
        with np.errstate(divide="ignore", invalid="ignore"):
            e = J * x / yy
        ok = (yy != 0) & (x != 0)
        if input in ROTATIONS:
            ok = np.zeros_like(ok)
        return np.where(np.broadcast_to(ok, e.shape), e, np.nan)


#: Default relative tolerance of the sensitivity equations (``rtol=None``):
#: the state and S = dx/dz are integrated together at this tolerance, or at
#: ``maneuver.rtol`` when that is looser (README: "Sensitivities").  The
#: nominal outputs stay at ``maneuver.rtol``.
SENSITIVITY_RTOL = 1e-7


def sensitivity_rtol(scenario, rtol: float | None = None) -> float:
    """The relative tolerance of the sensitivity equations for ``scenario``:
    ``rtol`` checked (a number in [1e-15, 1e-3], like ``maneuver.rtol``;
    else InputError naming ``rtol``), or by default the looser of
    :data:`SENSITIVITY_RTOL` and the scenario's ``maneuver.rtol``."""
    return _rtol(as_scenario(scenario), rtol)


def _rtol(sc: Scenario, rtol) -> float:
    if rtol is None:
        base = sc.maneuver.rtol if sc.maneuver is not None else SENSITIVITY_RTOL
        return float(max(SENSITIVITY_RTOL, base))
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float, np.floating, np.integer)):
        raise InputError("rtol", f"expected a number, got {rtol!r}")
    tol = float(rtol)
    if not (np.isfinite(tol) and 1e-15 <= tol <= 1e-3):
        raise InputError("rtol", f"must lie in [1e-15, 1e-3], got {rtol!r}")
    return tol


Compiled = bool | str


def sensitivity(
    scenario: Scenario | str | Path | Mapping,
    outputs: Sequence[str] | str | None = None,
    wrt: Sequence[str] | str | None = None,
    *,
    rtol: float | None = None,
    compiled: Compiled = "cached",
) -> Sensitivity:
    """Exact derivatives of ``outputs`` with respect to ``wrt`` (module docstring).

    ``scenario``: a :class:`~docking.Scenario`, a built-in name, a TOML path or a
    dict.  ``outputs`` (default: every one of :func:`output_keys`) and ``wrt``
    (default: every one of :func:`input_keys`) are dotted keys.  Returns a
    :class:`Sensitivity`, ``sens[output][input]`` of shape (*output shape,
    *input shape).  A key with no derivative raises :class:`~docking.InputError`
    naming it.  ``rtol``: the relative tolerance of the sensitivity equations
    (module docstring; None: :data:`SENSITIVITY_RTOL`, or ``maneuver.rtol`` when
    looser; see :func:`sensitivity_rtol`); the values stay at ``maneuver.rtol``.
    ``compiled``: ``"cached"`` uses the compiled Jacobian if it is on disk, True
    compiles it once (C compiler; falls back to the VM), False always runs the
    CasADi VM.
    """
    sc = as_scenario(scenario)
    st = engine.structure(sc)
    tol = _rtol(sc, rtol)
    out_keys = _keys(outputs, lambda: output_keys(sc))
    in_keys = _keys(wrt, lambda: input_keys(sc))
    outs = tuple(resolve_output(k, sc) for k in out_keys)
    ins = [_tangent(k, sc, st) for k in in_keys]
    if not outs:
        raise InputError("outputs", "no outputs given")
    if not ins:
        raise InputError("wrt", "no inputs given")
    D = np.concatenate([i.D for i in ins], axis=1)
    p0 = engine.pack(sc, st)
    nz = D.shape[1]
    if st.maneuver:
        # Every differentiable output is at t = T: the output grid {0, T} is
        # enough (the adaptive steps do not depend on the grid, so the numbers
        # are those of the full grid), and its sensitivities cost less.
        st = dataclasses.replace(st, samples=2)
    if st.maneuver and st.method != "cvodes":
        # (CVODES has its own staggered sensitivities, with Newton iterations on
        # the state's Jacobian alone: its generic derivative is used as it stands.)
        active, cols, wnz = _directions(st, D)
        y = J = fn = None
        K = _adjoint_intervals(tol)
        if compiled:
            fn = _compiled_adjoint(st, outs, nz, active, cols, K, compiled is True)
        if fn is None:
            fn = _adjoint_function(st, outs, nz, active, cols, K)
        if fn is not None:
            y, J, G, E = _call(fn, p0, D)
            if not _adjoint_accurate(G, E, tol):
                y = J = None  # the grid is too coarse for this maneuver: error control
        if J is None:
            fn = None
            if compiled:
                fn = _compiled_variational(st, outs, nz, active, cols, wnz, tol, compiled is True)
            if fn is None:
                fn = _variational_function(st, outs, nz, active, cols, wnz, tol)
            y, J = _call(fn, p0, D)
    else:
        fn = None
        if compiled:
            fn = _compiled_jacobian(st, outs, nz, compiled is True)
        if fn is None:
            fn = _jacobian_function(st, outs, nz)
        y, J = fn(np.zeros(nz), p0, D)
    y = np.asarray(y, dtype=float).reshape(-1)
    J = np.asarray(J, dtype=float).reshape(y.size, nz)
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(J))):
        raise RuntimeError("sensitivity: the derivatives are not finite (degenerate scenario)")
    sens = Sensitivity()
    sens.values, sens.inputs, sens.scenario, sens.rtol = {}, {}, sc, tol
    sens.output_units = {o.key: o.unit for o in outs}
    sens.input_units = {i.key: i.unit for i in ins}
    for i in ins:
        sens.inputs[i.key] = i.nominal
    r = 0
    for o in outs:
        rows = slice(r, r + o.size)
        sens.values[o.key] = y[rows].reshape(o.shape)
        block = {}
        c = 0
        for i in ins:
            block[i.key] = J[rows, c : c + i.size].reshape(o.shape + i.shape)
            c += i.size
        sens[o.key] = block
        r += o.size
    return sens


def _keys(given, default: Callable[[], tuple[str, ...]]) -> list[str]:
    if given is None:
        return list(default())
    if isinstance(given, str):
        given = [given]
    keys = list(dict.fromkeys(given))
    for k in keys:
        if not isinstance(k, str):
            raise InputError("keys", f"expected dotted keys (strings), got {k!r}")
    return keys


def tangent(scenario, key: str) -> Input:
    """The first-order map of input ``key`` into the engine's p (p = p0 + D z)."""
    sc = as_scenario(scenario)
    return _tangent(key, sc, engine.structure(sc))


def describe(out_key: str) -> Output:
    """The :class:`Output` record of a differentiable output key (unit, shape, description)."""
    outs = _outputs()
    if out_key not in outs:
        raise InputError(out_key, f"not a differentiable output (known: {', '.join(outs)})")
    return outs[out_key]


# --------------------------------------------------------------------------
# reports
# --------------------------------------------------------------------------

_AXES = "xyz"


def _components(key: str, shape: tuple[int, ...]) -> list[tuple[str, tuple[int, ...]]]:
    """Labels and indices of an input's components (symmetric tensors: j <= k)."""
    if shape == ():
        return [(key, ())]
    if len(shape) == 1:
        part = "rotation." if key in ROTATIONS else ""
        return [(f"{key}.{part}{_AXES[j]}", (j,)) for j in range(shape[0])]
    return [(f"{key}.{j + 1}{k + 1}", (j, k)) for j in range(3) for k in range(j, 3)]


def _vec(a: np.ndarray) -> str:
    a = np.atleast_1d(a)
    cells = ["-" if not np.isfinite(x) else f"{x:.4g}" for x in a]
    return cells[0] if len(cells) == 1 else "[" + ", ".join(cells) + "]"


#: Natural-scale kind (:func:`docking.io.report.scales`) of an output, by its unit.
_SCALE_KINDS = {
    "N s": "impulse",
    "N m s": "angular_impulse",
    "rad/s": "rate",
    "m/s": "velocity",
    "J": "energy",
}


def _display_scale(sens: Sensitivity, o: str, scales: Mapping[str, float]) -> float | None:
    """The natural scale (:func:`docking.io.report.scales`) of output ``o``, by its
    unit; None where it has none (an angle), so nothing is shown as round-off."""
    kind = _SCALE_KINDS.get(sens.output_units[o])
    return None if kind is None else scales[kind]


def table(sens: Sensitivity, scales: Mapping[str, float] | None = None) -> str:
    """Text: per output, ∂y/∂x with units and the elasticities ∂ln y/∂ln x
    ("-" where y or x is zero, or x is a rotation).  Round-off is shown as 0 by
    the run summary's rule (:func:`docking.io.report.clean`, against ``scales``,
    by default :func:`docking.io.report.scales` of the nominal run): the nominal
    against its phase's scale, a derivative where even a 100 % change of the
    input would move y by round-off, and a round-off nominal has no elasticity."""
    from docking.io import report

    if scales is None:
        from docking.phases.simulate import simulate

        scales = report.scales(simulate(sens.scenario))
    lines = []
    for o, block in sens.items():
        desc, y = describe(o), sens.values[o]
        scale = _display_scale(sens, o, scales)
        shown = y if scale is None else report.clean(y, scale)
        lines.append(f"{o} [{desc.unit}]: {desc.description.strip()}; nominal {_vec(shown)}")
        rows = []
        for i, J in block.items():
            E = sens.elasticity(o, i)
            if scale is not None:
                xs = 1.0 if i in ROTATIONS else float(np.linalg.norm(sens.inputs[i]))
                if xs > 0:
                    J = np.where(np.abs(J) * xs < report.ROUNDOFF * scale, 0.0, J)
                zero = (shown == 0).reshape(np.shape(y) + (1,) * (J.ndim - np.ndim(y)))
                E = np.where(np.broadcast_to(zero, E.shape), np.nan, E)
            nd = len(y.shape)
            for label, idx in _components(i, sens.inputs[i].shape):
                sel = (slice(None),) * nd + idx
                rows.append([f"  {label}", sens.unit(o, i), _vec(J[sel]), _vec(E[sel])])
        heads = ["  input", "unit", "d output / d input", "elasticity"]
        widths = [max(len(r[j]) for r in [heads, *rows]) for j in range(4)]
        for r in [heads, *rows]:
            lines.append("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def to_dict(sens: Sensitivity) -> dict:
    """JSON-ready: outputs and inputs (nominal, unit) and every block with its
    unit and elasticities (null where undefined)."""

    def clean(a):
        a = np.asarray(a, dtype=float)
        return np.where(np.isfinite(a), a, np.nan).tolist()

    def nulls(x):
        if isinstance(x, list):
            return [nulls(v) for v in x]
        return None if x != x else x  # NaN -> null

    return {
        "scenario": sens.scenario.name,
        "sensitivity_rtol": sens.rtol,
        "outputs": {
            o: {"unit": sens.output_units[o], "value": clean(sens.values[o])} for o in sens
        },
        "inputs": {
            i: {
                "unit": sens.input_units[i],
                "value": clean(sens.inputs[i]),
                "note": "a small rotation dtheta, C = exp([dtheta]x) C0"
                if i in ROTATIONS
                else None,
            }
            for i in sens.inputs
        },
        "sensitivity": {
            o: {
                i: {
                    "unit": sens.unit(o, i),
                    "value": clean(J),
                    "elasticity": nulls(clean(sens.elasticity(o, i))),
                }
                for i, J in block.items()
            }
            for o, block in sens.items()
        },
    }


__all__ = [
    "FORCE_INPUTS",
    "INPUTS",
    "ROTATIONS",
    "SENSITIVITY_RTOL",
    "STRUCTURAL",
    "Input",
    "Output",
    "Sensitivity",
    "as_scenario",
    "describe",
    "input_keys",
    "output_keys",
    "resolve_output",
    "sensitivity",
    "sensitivity_rtol",
    "table",
    "tangent",
    "to_dict",
]
