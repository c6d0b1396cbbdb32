"""Sensitivities of an impedance-mechanism docking (issue 23) with respect to
its stiffness and damping: ``maneuver.mechanism.stiffness`` (k_t, k_r) and
``maneuver.mechanism.damping`` (c_t, c_r), six entries each, port axes.

The impedance maneuver (:mod:`docking.phases.mechanism`) is not a node of the
engine graph (:mod:`docking.engine.build`), so this module builds its own
small graph: contact (no derivative: the contact precedes the mechanism and
does not depend on it) -> the mechanism's integrator -> the latch at the
actual state (Eqs. 23-33, the generated ``latch``).  The derivatives are
exact algorithmic differentiation of that graph, as in
:mod:`docking.studies.sensitivities`: the forward variational equations
S' = A S + B W (A = ∂f/∂x, B = ∂f/∂P on the mechanism's twelve entries of the
integrator's parameter vector P, W their scaling) are integrated with the
state by the scenario's own integrator and step budget, under error control
at the sensitivity tolerance (default
:data:`docking.studies.sensitivities.SENSITIVITY_RTOL`, or ``maneuver.rtol``
when looser); the closed forms at T are then differentiated on the nominal
state, which is integrated at ``maneuver.rtol`` as in ``simulate()``.  The
columns of S are taken per unit *relative* change of each entry (W = its
nominal value, or 1 where it is zero), so that one absolute tolerance means
the same for every column; the result is per unit of the entry.

Outputs (all at T): ``maneuver.Omega_T``, ``maneuver.VC_T``,
``maneuver.theta_T`` (as for the prescribed model), the tracking error at T
``maneuver.tracking_position_T`` [m] and ``maneuver.tracking_angle_T`` [rad]
(port axes; their norms are the report's ``latch_misalignment_position`` and
``latch_misalignment_angle``), and the latch's ``OmegaC_T``, ``V_T``,
``U_T``, ``impulse``, ``torque``, ``energy_loss``.  Peaks (maxima over time)
have no derivative.  Inputs other than the mechanism's are refused, naming
the key: the contact inputs would need the contact in this graph too.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from docking.engine import loader as _loader
from docking.io import schema
from docking.io.scenario import Scenario
from docking.model.rotations import quaternion_matrix
from docking.model.validate import InputError
from docking.phases import maneuver as mn
from docking.phases import mechanism as mech
from docking.phases.simulate import LATCH_KEYS
from docking.studies.scenarios import checked_scenario
from docking.studies.sensitivity_result import Sensitivity

#: The differentiable inputs -> their unit (three translational, three rotational entries).
INPUTS: dict[str, str] = {
    k: schema.INPUTS[k] for k in ("maneuver.mechanism.stiffness", "maneuver.mechanism.damping")
}
_SLICES = {
    "maneuver.mechanism.stiffness": mech.STIFFNESS,
    "maneuver.mechanism.damping": mech.DAMPING,
}

#: Default relative tolerance of the variational equations (as the prescribed model's).
SENSITIVITY_RTOL = 1e-7


@functools.cache
def _outputs() -> dict[str, tuple[tuple[int, ...], str, str]]:
    """key -> (shape, unit, description)."""
    out = {
        "maneuver.Omega_T": ((3,), "rad/s", "angular velocity of M at T-, main axes at T"),
        "maneuver.VC_T": ((3,), "m/s", "CMC velocity at T, main axes at T"),
        "maneuver.theta_T": (
            (3,),
            "rad",
            "M's rotation vector at T (rotation since contact), main axes at contact",
        ),
        "maneuver.tracking_position_T": (
            (3,),
            "m",
            "tracking error of m's port at T, s - s_ref, port axes (latch misalignment)",
        ),
        "maneuver.tracking_angle_T": (
            (3,),
            "rad",
            "tracking angle at T, rotvec(C C_ref^T), port axes (latch misalignment)",
        ),
    }
    latch = _loader.ports("latch")
    for name in LATCH_KEYS:
        port = latch.port(name)
        sh = () if port.shape == (1, 1) else (port.shape[0],)
        out[f"latch.{name}"] = (sh, port.unit, port.description)
    return out


def has_mechanism(scenario) -> bool:
    """Whether ``scenario`` (anything :func:`load` takes) has ``[maneuver.mechanism]``."""
    if isinstance(scenario, Mapping):
        mv = scenario.get("maneuver")
        return isinstance(mv, Mapping) and mv.get("mechanism") is not None
    sc = load(scenario)
    return sc.maneuver is not None and getattr(sc.maneuver, "mechanism", None) is not None


def load(scenario: Scenario | str | Path | Mapping) -> Scenario:
    """A checked :class:`~docking.Scenario` from itself, a built-in name, a TOML path or a dict."""
    return checked_scenario(scenario)


def output_keys(scenario) -> tuple[str, ...]:
    """The differentiable outputs of an impedance-mechanism scenario."""
    sc = load(scenario)
    keys = tuple(_outputs())
    return keys if sc.latch is not None else tuple(k for k in keys if not k.startswith("latch."))


def input_keys(scenario=None) -> tuple[str, ...]:
    """The differentiable inputs (the mechanism's stiffness and damping)."""
    return tuple(INPUTS)


def _keys(given, default: tuple[str, ...], known: Mapping, what: str) -> list[str]:
    if given is None:
        return list(default)
    keys = list(dict.fromkeys([given] if isinstance(given, str) else given))
    for k in keys:
        if not isinstance(k, str):
            raise InputError("keys", f"expected dotted keys (strings), got {k!r}")
        if k not in known:
            raise InputError(
                k,
                f"with maneuver.mechanism, {what} are {', '.join(known)} "
                "(peaks and time histories have no derivative; the contact's inputs are not "
                "in the mechanism's graph)",
            )
    return keys


def _rtol(sc: Scenario, rtol) -> float:
    if rtol is None:
        return float(max(SENSITIVITY_RTOL, sc.maneuver.rtol))
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float, np.floating, np.integer)):
        raise InputError("rtol", f"expected a number, got {rtol!r}")
    tol = float(rtol)
    if not (np.isfinite(tol) and tol in schema.RTOL_RANGE):
        raise InputError("rtol", schema.RTOL_RANGE.reason(rtol))
    return tol


def sensitivity_rtol(scenario, rtol: float | None = None) -> float:
    """The tolerance of the variational equations (as
    :func:`docking.studies.sensitivities.sensitivity_rtol`)."""
    return _rtol(load(scenario), rtol)


def _end_values(pb: mech.Problem, latch_point: np.ndarray | None) -> ca.Function:
    """(x_T, P) -> every output at T (SX): the sampled outputs at τ = 1, V^c_T
    in main axes at T, and the latch's closed form at the actual state."""
    x = ca.SX.sym("x", pb.x0.size)
    P = ca.SX.sym("P", pb.P.size)
    o = pb.sample.call({"tau": 1.0, "x": x, "P": P})
    q = o["attitude"] / ca.norm_2(o["attitude"])
    AM = quaternion_matrix(q)
    VC = ca.DM(pb.VC0 + pb.gravity * pb.T) + o["dVC"]
    VC_T = AM.T @ VC
    y = {
        "maneuver.Omega_T": o["Omega"],
        "maneuver.VC_T": VC_T,
        "maneuver.theta_T": o["rotation_vector"],
        "maneuver.tracking_position_T": o["tracking_position"],
        "maneuver.tracking_angle_T": o["tracking_angle"],
    }
    if latch_point is not None:
        b = {k: P[s] for k, s in _BASE.items()}
        lat = _loader.load("latch").function.call(
            {
                "M": b["M"],
                "I": b["I"],
                "m": b["m"],
                "i": b["i"],
                "C_T": o["C"],
                "q_T": o["q"],
                "qdot_rel_T": o["qdot_rel"],
                "nu_T": o["nu"],
                "Omega_T": o["Omega"],
                "VC_T": VC_T,
                "latch_point": ca.DM(latch_point),
            }
        )
        for name in LATCH_KEYS:
            y[f"latch.{name}"] = lat[name]
    names = list(y)
    return ca.Function("mechanism_end", [x, P], [ca.vec(y[k]) for k in names], ["x", "P"], names)


#: The masses and inertias at the head of the mechanism's P (row-major inertias,
#: as the generated ``latch`` takes them; so is ``C``).
_BASE = {"M": 0, "I": slice(1, 10), "m": 10, "i": slice(11, 20)}


def _variational(pb: mech.Problem, cols: np.ndarray, W: np.ndarray, tol: float) -> ca.Function:
    """(x0, P) -> (x_T, S_T): the state and S = dx/dζ (ζ the relative change of
    the entries ``cols`` of P) by the forward variational equations, at ``tol``."""
    n, nz = pb.x0.size, cols.size
    tau = ca.SX.sym("tau")
    x = ca.SX.sym("x", n)
    S = ca.SX.sym("S", n, nz)
    P = ca.SX.sym("P", pb.P.size)
    f = pb.ode.call({"tau": tau, "x": x, "P": P})["ode"]
    A = ca.jacobian(f, x)
    B = ca.jacobian(f, P)[:, cols.tolist()] @ ca.diag(ca.DM(W))
    dS = A @ S + B
    dae = {"t": tau, "x": ca.vertcat(x, ca.vec(S)), "p": P, "ode": ca.vertcat(f, ca.vec(dS))}
    return ca.integrator(
        "mechanism_variational", pb.method, dae, 0.0, 1.0, mn.integrator_options(pb.method, tol)
    )


def sensitivity(
    scenario: Scenario | str | Path | Mapping,
    outputs: Sequence[str] | str | None = None,
    wrt: Sequence[str] | str | None = None,
    *,
    rtol: float | None = None,
) -> Sensitivity:
    """Exact derivatives of ``outputs`` at T of an impedance-mechanism docking
    with respect to its stiffness and damping (module docstring).

    Returns a :class:`~docking.studies.sensitivity_result.Sensitivity`,
    ``sens[output][input]`` of shape (*output shape, 6), SI units.  A key with
    no derivative raises :class:`~docking.InputError` naming it.
    """
    sc = load(scenario)
    if sc.maneuver is None or getattr(sc.maneuver, "mechanism", None) is None:
        raise InputError("maneuver.mechanism", "the scenario has no [maneuver.mechanism]")
    tol = _rtol(sc, rtol)
    outs = _outputs()
    out_keys = _keys(outputs, output_keys(sc), outs, "the differentiable outputs")
    for k in out_keys:
        if k.startswith("latch.") and sc.latch is None:
            raise InputError(k, "the scenario has no [latch]")
    in_keys = _keys(wrt, input_keys(sc), INPUTS, "the differentiable inputs")
    if not out_keys:
        raise InputError("outputs", "no outputs given")
    if not in_keys:
        raise InputError("wrt", "no inputs given")
    contact = sc.solve_contact()
    kw = mech.mechanism_arguments(sc, contact)
    kw["samples"] = 2  # every output is at T; erk's steps do not depend on the grid
    pb = mech.problem(**kw)
    cols = np.concatenate([np.arange(_SLICES[k].start, _SLICES[k].stop) for k in in_keys])
    nominal_entries = pb.P[cols]
    W = np.where(nominal_entries != 0.0, nominal_entries, 1.0)
    try:
        xs = np.asarray(pb.integrator(x0=pb.x0, p=pb.P)["xf"], dtype=float)
        x0 = np.concatenate([pb.x0, np.zeros(pb.x0.size * cols.size)])  # S(0) = 0
        var = _variational(pb, cols, W, tol)(x0=x0, p=pb.P)["xf"]
    except RuntimeError as exc:
        raise InputError(
            "maneuver.mechanism", f"the sensitivity equations could not be integrated ({exc})"
        ) from exc
    xT = xs[:, -1]
    n = pb.x0.size
    S = np.asarray(var, dtype=float)[n:, 0].reshape(cols.size, n).T  # ca.vec is column-major
    end = _end_values(pb, None if sc.latch is None else np.asarray(sc.latch.main_point, float))
    x_sym, P_sym = ca.MX.sym("x", n), ca.MX.sym("P", pb.P.size)
    ys = end.call({"x": x_sym, "P": P_sym})
    sens = Sensitivity()
    sens.nominal, sens.inputs, sens.scenario, sens.rtol = {}, {}, sc, tol
    sens.output_units = {k: outs[k][1] for k in out_keys}
    sens.descriptions = {k: outs[k][2] for k in out_keys}
    sens.input_units = {k: INPUTS[k] for k in in_keys}
    sens.rotations = frozenset()
    for k in in_keys:
        sens.inputs[k] = np.asarray(pb.P[_SLICES[k]], dtype=float).copy()
    for k in out_keys:
        e = ys[k]
        fn = ca.Function("d", [x_sym, P_sym], [e, ca.jacobian(e, x_sym), ca.jacobian(e, P_sym)])
        y, Hx, HP = (np.asarray(a, dtype=float) for a in fn(xT, pb.P))
        J = (Hx @ S + HP[:, cols] * W) / W  # per unit of each entry
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(J))):
            raise InputError("scenario", "sensitivity: the derivatives are not finite")
        shape = outs[k][0]
        sens.nominal[k] = y.reshape(shape)
        block, c = {}, 0
        for i in in_keys:
            block[i] = J[:, c : c + 6].reshape(shape + (6,))
            c += 6
        sens[k] = block
    return sens


__all__ = [
    "INPUTS",
    "SENSITIVITY_RTOL",
    "has_mechanism",
    "input_keys",
    "load",
    "output_keys",
    "sensitivity",
    "sensitivity_rtol",
]
