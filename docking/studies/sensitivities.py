"""Exact sensitivities of the docking's loads and final state (automatic differentiation).

:func:`sensitivity` differentiates the engine (:mod:`docking.engine.core`: the
whole docking as one CasADi function of a flat parameter vector p) with
CasADi's algorithmic differentiation: through the generated closed forms of
contact (Eqs. 1-10) and latch (Eqs. 23-33), and through the maneuver
(Eqs. 11-22) by its sensitivity equations, adjoint or forward (variational).
No finite differences are involved.  With a maneuver, the engine is cut at
its integrator (:func:`docking.engine.build.split`) and the Jacobian is assembled by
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

The ``impact`` contact (:mod:`docking.phases.impact`, in the engine as the
runtime ``contact_impact``) adds the inputs ``contact.normal``,
``contact.restitution`` and ``contact.friction``, and the outputs
``contact.normal_impulse``, ``contact.friction_impulse``,
``contact.separation_velocity``, ``contact.relative_velocity``,
``contact.relative_angular_velocity`` and ``contact.energy_loss_friction``
(:data:`IMPACT_OUTPUTS`) to the usual contact outputs; with a maneuver the
from-contact profiles start from the impact's q̇_c and ν0, so every later
output depends on e, μ and n too.  There ``contact.relative_velocity`` and
``contact.relative_angular_velocity`` are outputs, not inputs.  The normal is
normalised by the model: its derivative is with respect to the vector as
given, and the radial direction (dn parallel to n) has none.

A change of mode is a kink.  The impact's outputs are continuous in the
inputs, but the sequence of slip, stick and reversal (``modes``, and
``separating``: no derivative) is piecewise constant, and the derivative jumps
where it changes (a slip that stops just as the impact ends, |B⁻¹a| crossing
μ between stick and reversal, ...).  The derivative returned is that of the
mode sequence that holds at the point: the exact derivative of the smooth
branch the nominal impact lies on.  At a switch it is the one-sided
derivative of that branch, and a finite difference across the switch mixes
the two; so is it at the ends of the ranges (μ = 0, e = 0 or 1).  A
linearisation (LinCov) holds as long as the dispersion stays on one branch.

The ``compliant`` contact has no engine graph: its capture's peak force and
capture time are differentiated by central differences of the event-located
run, valid while the sequence of episodes does not change
(:mod:`docking.studies.compliant_sensitivity`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np

from docking.engine import api as engine
from docking.engine import loader as _loader
from docking.io import schema
from docking.io.scenario import Scenario
from docking.model import solver_output
from docking.model.interrupts import keeps_interrupts, raise_if_interrupted
from docking.model.rotations import skew, vee
from docking.model.validate import InputError, compiled_flag
from docking.phases import maneuver as mv
from docking.phases.simulate import LATCH_KEYS
from docking.studies import derivatives as dv
from docking.studies.scenarios import checked_scenario
from docking.studies.sensitivity_result import Sensitivity, table, to_dict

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
    for port in engine.contact_ports("impact").out_ports:
        key = f"contact.{port.name}"
        if key in out or port.name in engine.NOT_DIFFERENTIABLE:
            continue
        sh = () if port.shape == (1, 1) else (port.shape[0],)
        out[key] = Output(key, f"contact_{port.name}", sh, port.unit, port.description)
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


#: Contact outputs of the ``impact`` model alone (not of the other models).
IMPACT_OUTPUTS: tuple[str, ...] = tuple(
    f"contact.{port.name}"
    for port in engine.contact_ports("impact").out_ports
    if port.name not in engine.NOT_DIFFERENTIABLE
    and port.name not in {q.name for q in _loader.ports("contact_prescribed").out_ports}
)
#: Inputs of the ``impact`` model alone.
IMPACT_INPUTS: tuple[str, ...] = ("contact.normal", "contact.restitution", "contact.friction")


def output_keys(scenario=None) -> tuple[str, ...]:
    """The differentiable outputs (of ``scenario``'s phases and contact model when given)."""
    keys = tuple(_outputs())
    if scenario is None:
        return keys
    sc = as_scenario(scenario)
    if sc.contact.model == "compliant":  # central differences of the capture (issue 22)
        return _compliant().output_keys(sc)
    phases = {"contact"}
    if sc.maneuver is not None:
        phases.add("maneuver")
        if sc.latch is not None:
            phases.add("latch")
    impact = sc.contact.model == "impact"
    return tuple(
        k for k in keys if k.split(".")[0] in phases and (impact or k not in IMPACT_OUTPUTS)
    )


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
        if key in IMPACT_OUTPUTS and sc.contact.model != "impact":
            raise InputError(key, "an output of contact.model = 'impact' only")
        return o
    if key == "contact.mode_codes" or key == "contact.modes" or key == "contact.separating":
        raise InputError(key, "the impact's mode sequence is not differentiable (a kink)")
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
INPUTS: dict[str, str] = schema.INPUTS
#: Inputs perturbed by a small rotation δθ, C = exp([δθ]x) C0 (three columns).
ROTATIONS = ("rendezvous.attitude", "latch.relative_attitude")
FORCE_INPUTS: dict[str, str] = schema.FORCE_INPUTS

#: Scenario keys that fix the engine's structure: no derivative.
STRUCTURAL = (
    "contact.model",
    "maneuver.translation",
    "maneuver.rotation",
    "maneuver.samples",
    "maneuver.rtol",
    "maneuver.method",
)

_SLOT = schema.SLOTS  # scenario key -> engine slot, where the key is the slot as it stands
_FORCE_KEY = re.compile(r"^maneuver\.force\[(\d+)\]\.(\w+)$")


def input_keys(scenario) -> tuple[str, ...]:
    """The differentiable inputs of ``scenario`` (every key :func:`sensitivity` accepts)."""
    sc = as_scenario(scenario)
    if sc.contact.model == "compliant":
        return _compliant().input_keys(sc)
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
_GENERATORS = skew(np.eye(3))


def _log_jacobian(A: np.ndarray, B: np.ndarray) -> tuple[float, np.ndarray]:
    """The angle of R0 = A B and d(axis, angle)/dδθ (4 x 3) of R(δθ) =
    A exp([δθ]x) B at δθ = 0: the engine's axis-angle parameters of the
    maneuver's rotation.  Exact first derivatives of axis = w/|w|, angle =
    atan2(|w|, (tr R - 1)/2), w = vee(R), by the chain rule (dR_j = A [e_j]x B)."""
    R = A @ B
    w = vee(R)
    s, c = math.sqrt(float(w @ w)), (float(np.trace(R)) - 1.0) / 2.0
    if s == 0.0:  # a null or half turn: no axis (the caller refuses it by its angle)
        return math.atan2(s, c), np.full((4, 3), np.nan)
    dR = A @ _GENERATORS @ B  # (j, 3, 3)
    dw = vee(dR).T  # (3, j)
    ds, dc = (w @ dw) / s, np.trace(dR, axis1=1, axis2=2) / 2.0
    J = np.empty((4, 3))
    J[0:3] = dw / s - np.outer(w, ds) / s**2
    J[3] = (c * ds - s * dc) / (s**2 + c**2)
    return math.atan2(s, c), J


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
    if key.startswith("maneuver.mechanism."):  # docking.studies.mechanism_sensitivity
        raise InputError(key, "an input of the impedance mechanism: needs [maneuver.mechanism]")
    if section in ("maneuver", "latch") and sc.maneuver is None:
        raise InputError(key, "the scenario has no [maneuver]")
    if section == "latch" and sc.latch is None:
        raise InputError(key, "the scenario has no [latch]")
    impact = st.model == "impact"
    if key in IMPACT_INPUTS and not impact:
        raise InputError(key, "an input of contact.model = 'impact' only")
    if impact and key in ("contact.relative_velocity", "contact.relative_angular_velocity"):
        raise InputError(
            key,
            "an output of the impact model, not an input; differentiate with respect to the "
            "velocities, the geometry, contact.normal, contact.restitution or contact.friction",
        )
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
    (a ``[dispersions]`` table in it is ignored here), that the engine differentiates."""
    sc = checked_scenario(scenario)
    if sc.contact.model == "impact":
        engine.structure(sc)  # a finite friction and from-contact profiles (InputError)
    engine.refuse_mechanism(sc, "sensitivities and LinCov")
    if not engine.supports(sc):
        raise InputError(
            "maneuver",
            "sensitivities need a maneuver given by profiles and ControlForces "
            "(not user functions of time, a force law or q(t), nu(t))",
        )
    return sc


#: Default relative tolerance of the sensitivity equations (``rtol=None``):
#: the state and S = dx/dz are integrated together at this tolerance, or at
#: ``maneuver.rtol`` when that is looser (README: "Sensitivities").  The
#: nominal outputs stay at ``maneuver.rtol``.
SENSITIVITY_RTOL = 1e-7


def sensitivity_rtol(scenario, rtol: float | None = None) -> float:
    """The relative tolerance of the sensitivity equations for ``scenario``:
    ``rtol`` checked (a number in the range of ``maneuver.rtol``;
    else InputError naming ``rtol``), or by default the looser of
    :data:`SENSITIVITY_RTOL` and the scenario's ``maneuver.rtol``."""
    from docking.studies import mechanism_sensitivity as ms  # local: impedance scenarios only

    if ms.has_mechanism(scenario):
        return ms.sensitivity_rtol(scenario, rtol)
    return _rtol(as_scenario(scenario), rtol)


def _rtol(sc: Scenario, rtol) -> float:
    if rtol is None:
        base = sc.maneuver.rtol if sc.maneuver is not None else SENSITIVITY_RTOL
        return float(max(SENSITIVITY_RTOL, base))
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float, np.floating, np.integer)):
        raise InputError("rtol", f"expected a number, got {rtol!r}")
    tol = float(rtol)
    if not (np.isfinite(tol) and tol in schema.RTOL_RANGE):
        raise InputError("rtol", schema.RTOL_RANGE.reason(rtol))
    return tol


Compiled = bool | str


def _named_failure(sc: Scenario, what: str) -> NoReturn:
    """Raise the InputError simulate() raises for ``sc`` (the same contract for
    the same scenario: the key that drives it out of range, or the step budget);
    if simulate() succeeds, an InputError naming the scenario with ``what``."""
    raise_if_interrupted()  # (not a failure: not worth the re-run)
    engine.run(sc, compiled="cached")  # raises the named InputError when there is one
    raise InputError("scenario", f"sensitivity: {what}")


@keeps_interrupts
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
    compiled_flag(compiled)
    from docking.studies import mechanism_sensitivity as ms  # local: impedance scenarios only

    if ms.has_mechanism(scenario):  # its own graph: docking.studies.mechanism_sensitivity
        return ms.sensitivity(scenario, outputs, wrt, rtol=rtol)
    sc = as_scenario(scenario)
    if sc.contact.model == "compliant":  # no engine graph: docking.studies.compliant_sensitivity
        outs, ins = _keys(outputs, lambda: output_keys(sc)), _keys(wrt, lambda: input_keys(sc))
        return _compliant().sensitivity(sc, outs, ins, rtol=rtol, compiled=compiled)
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
    try:
        with solver_output.captured():  # CasADi's lines: off stderr (engine.run names it)
            y, J = dv.evaluate(st, outs, p0, D, tol, compiled, SENSITIVITY_RTOL)
    except RuntimeError as exc:
        _named_failure(sc, f"the sensitivity equations could not be integrated ({exc})")
    y = np.asarray(y, dtype=float).reshape(-1)
    J = np.asarray(J, dtype=float).reshape(y.size, nz)
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(J))):
        _named_failure(sc, "the derivatives are not finite (a degenerate scenario)")
    sens = Sensitivity()
    sens.nominal, sens.inputs, sens.scenario, sens.rtol = {}, {}, sc, tol
    sens.output_units = {o.key: o.unit for o in outs}
    sens.descriptions = {o.key: o.description for o in outs}
    sens.input_units = {i.key: i.unit for i in ins}
    sens.rotations = frozenset(i.key for i in ins if i.key in ROTATIONS)
    for i in ins:
        sens.inputs[i.key] = i.nominal
    r = 0
    for o in outs:
        rows = slice(r, r + o.size)
        sens.nominal[o.key] = y[rows].reshape(o.shape)
        block = {}
        c = 0
        for i in ins:
            block[i.key] = J[rows, c : c + i.size].reshape(o.shape + i.shape)
            c += i.size
        sens[o.key] = block
        r += o.size
    return sens


def _compliant():
    from docking.studies import compliant_sensitivity  # local: compliant scenarios only

    return compliant_sensitivity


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
