"""Sensitivities of the compliant contact's capture (issue 22): central differences
of the event-located run, holding while the sequence of episodes does not change.

The compliant run (:func:`docking.phases.compliant.capture`) is an integration
with located events driven from Python, not a CasADi graph: the engine's
algorithmic derivatives do not reach it.  Its scalar outputs

- ``capture.peak_contact_force`` [N], the largest |total contact force on M|
  over the run (a maximum located inside its episode, where its rate is zero),
- ``capture.t_capture`` [s], the first instant the capture condition holds,

are smooth functions of the inputs as long as the *sequence of episodes* stays
the same: the same number of episodes, each of the same probe on the same
guide, still open or closed at the end, the same outcome (captured, by the
same probe, or escaped) and the same episode holding the peak force.  Where
that sequence changes (a bump more or less, a graze that becomes a contact,
the peak moving to another bump) the outputs have a kink or a jump and no
derivative.  ``captured`` and ``bumps`` are integers: no derivative.

The derivative is computed by central differences of the whole run,
Richardson-extrapolated over two steps h and h/2,

    D(h) = (y(x + h) - y(x - h)) / 2h,    y' = D(h/2) + (D(h/2) - D(h)) / 3,

an O(h^4) estimate; |D(h/2) - D(h)| / 3 is kept as its error estimate
(``sens.errors``).  Each step is :data:`REL_STEP` times the input's scale
(:func:`step`): a mass its value, an inertia tensor its smallest principal
moment, a velocity the relative speed, an angular velocity the larger of the
rates and the relative speed over the distance, a position the smallest probe
radius, an attitude that radius over the probe's lever arm, k, c and e their
values.  Each of the four perturbed runs of an input component must have the
nominal sequence of episodes; if one does not, or if D(h) and D(h/2) disagree
by more than :data:`SMOOTH_TOL` beyond the runs' scatter (a kink the sequence
does not show), the entry is NaN and ``sens.notes`` names the input and the reason ("the sequence of
episodes changes within ±h ...").  Never a silent number.

Inputs are the scenario's keys (:data:`INPUTS`, units from the schema), with
the conventions of :mod:`docking.studies.sensitivities`: an inertia's
derivative is the symmetric gradient (column (j, k) along dI = (E_jk +
E_kj)/2), ``rendezvous.attitude`` is a small rotation δθ in main axes, C =
exp([δθ]x) C0.  Keys of [maneuver] and [latch] act only after the capture:
their derivatives of the capture's outputs are exactly zero (no runs).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from docking.io import schema
from docking.io.scenario import Scenario
from docking.model.compliant_result import CaptureResult
from docking.model.rotations import axis_angle_matrix
from docking.model.validate import InputError
from docking.model.vehicle import Vehicle
from docking.studies.sensitivity_result import Sensitivity

#: Differentiable outputs of the compliant contact: key -> (unit, description).
OUTPUTS: dict[str, tuple[str, str]] = {
    "capture.peak_contact_force": ("N", "max over the run of |total contact force on M|"),
    "capture.t_capture": ("s", "capture instant (first time the capture condition holds)"),
}

#: Inputs of the compliant contact (``contact.damping`` or ``contact.restitution``:
#: the one the scenario gives).
INPUTS: tuple[str, ...] = (
    "main.mass",
    "main.inertia",
    "main.velocity",
    "main.angular_velocity",
    "rendezvous.mass",
    "rendezvous.inertia",
    "rendezvous.attitude",
    "rendezvous.velocity",
    "rendezvous.angular_velocity",
    "rendezvous.position",
    "contact.stiffness",
    "contact.damping",
    "contact.restitution",
    "contact.friction",
)
#: Inputs perturbed by a small rotation δθ (main axes).
ROTATIONS = ("rendezvous.attitude",)
#: The larger central-difference step, relative to the input's scale (:func:`step`).
REL_STEP = 1e-3
#: D(h) and D(h/2) further apart than this relative to |D| (beyond the runs'
#: scatter, :data:`NOISE`) mark a kink: no derivative.
SMOOTH_TOL = 1e-3
#: The runs' relative scatter budget (integrated at rtol 1e-11, events to 1e-10 s):
#: a difference of D(h) and D(h/2) within NOISE |y| / h is scatter, not a kink.
NOISE = 1e-9
#: The note every compliant Sensitivity and LinCov carries.
VALIDITY = (
    "compliant contact: derivatives by central differences of the event-located run "
    "(Richardson, steps h and h/2); they hold while the sequence of episodes does not change"
)

_AXES = "xyz"
_SCALARS = {"contact.stiffness", "contact.damping", "contact.restitution", "contact.friction"}


@dataclass(frozen=True)
class _Case:
    """A compliant run's inputs: the two vehicles and the keyword arguments of capture()."""

    main: Vehicle
    rendezvous: Vehicle
    kw: dict


def _case(sc: Scenario) -> _Case:
    return _Case(sc.main, sc.rendezvous, dict(sc.capture_arguments()))


def _unit(key: str) -> str:
    return "rad" if key in ROTATIONS else schema.UNITS[key]


def output_keys(sc: Scenario) -> tuple[str, ...]:
    """The differentiable outputs of a compliant scenario."""
    return tuple(OUTPUTS)


def input_keys(sc: Scenario) -> tuple[str, ...]:
    """The default inputs of a compliant scenario: :data:`INPUTS` less the one of
    damping and restitution it does not give."""
    kw = sc.capture_arguments()
    skip = "contact.restitution" if kw.get("damping") is not None else "contact.damping"
    return tuple(k for k in INPUTS if k != skip)


def _check_input(key: str, sc: Scenario, kw: dict) -> str:
    """``"run"`` for an input of the capture, ``"zero"`` for a key read only after
    it; InputError naming the key otherwise."""
    if key in INPUTS:
        name = key.split(".", 1)[1]
        if name in ("damping", "restitution") and kw.get(name) is None:
            other = "restitution" if name == "damping" else "damping"
            raise InputError(key, f"the scenario gives contact.{other}, not contact.{name}")
        return "run"
    section = key.split(".", 1)[0]
    if key in schema.INPUTS and section in ("maneuver", "latch"):
        if section == "maneuver" and sc.maneuver is None:
            raise InputError(key, "the scenario has no [maneuver]")
        if section == "latch" and sc.latch is None:
            raise InputError(key, "the scenario has no [latch]")
        return "zero"  # the capture precedes the maneuver and the latch
    if key == "contact.model":
        raise InputError(key, "a structural key (it fixes the equations, not a number in them)")
    raise InputError(
        key,
        "not a differentiable input of a compliant contact (differentiable: "
        f"{', '.join(INPUTS)}; keys of [maneuver] and [latch] act after the capture)",
    )


def _check_output(key: str, sc: Scenario) -> None:
    if key in OUTPUTS:
        return
    if key in ("capture.captured", "capture.bumps", "captured", "bumps"):
        raise InputError(key, "an integer of the episode sequence: not differentiable")
    raise InputError(
        key,
        "not a differentiable output of a compliant contact (differentiable: "
        f"{', '.join(OUTPUTS)}; the phases after the capture are not differentiated)",
    )


def _nominal(key: str, case: _Case) -> np.ndarray:
    section, name = key.split(".", 1)
    if key in ROTATIONS:
        return np.zeros(3)
    if key == "rendezvous.position":
        return np.asarray(case.kw["position"], dtype=float)
    if section in ("main", "rendezvous"):
        return np.asarray(getattr(getattr(case, section), name), dtype=float)
    return np.asarray(case.kw[name], dtype=float)


def _components(key: str, shape: tuple[int, ...]) -> list[tuple[int, ...]]:
    """The components of an input that are perturbed (symmetric tensors: j <= k)."""
    if shape == ():
        return [()]
    if len(shape) == 1:
        return [(j,) for j in range(shape[0])]
    return [(j, k) for j in range(3) for k in range(j, 3)]


def _label(key: str, idx: tuple[int, ...]) -> str:
    if idx == ():
        return key
    if len(idx) == 1:
        part = "rotation." if key in ROTATIONS else ""
        return f"{key}.{part}{_AXES[idx[0]]}"
    return f"{key}.{idx[0] + 1}{idx[1] + 1}"


def step(key: str, case: _Case) -> float:
    """The larger central-difference step h of input ``key`` (module docstring):
    :data:`REL_STEP` times the input's scale."""
    kw, M, m = case.kw, case.main, case.rendezvous
    radius = min(float(p["radius"]) for p in kw["probes"])
    r = np.asarray(kw["position"], dtype=float)
    v_rel = float(np.linalg.norm(np.asarray(m.velocity) - np.asarray(M.velocity)))
    section, name = key.split(".", 1)
    if name == "mass":
        scale = float(getattr(case, section).mass)
    elif name == "inertia":
        scale = float(np.linalg.eigvalsh(np.asarray(getattr(case, section).inertia)).min())
    elif name == "velocity":
        scale = v_rel
    elif name == "angular_velocity":
        rates = [float(np.linalg.norm(x.angular_velocity)) for x in (M, m)]
        scale = max(*rates, v_rel / max(float(np.linalg.norm(r)), radius))
    elif key == "rendezvous.position":
        scale = radius
    elif key in ROTATIONS:
        arm = max(float(np.linalg.norm(p["center"])) for p in kw["probes"])
        scale = radius / max(arm, radius)
    else:
        scale = abs(float(kw[name]))
    if not (np.isfinite(scale) and scale > 0):
        raise InputError(
            key,
            f"its scale is {scale:g} (the end of its range, or no motion): no central difference",
        )
    return REL_STEP * scale


def _perturbed(case: _Case, key: str, idx: tuple[int, ...], d: float) -> _Case:
    """``case`` with component ``idx`` of ``key`` moved by ``d`` (an inertia
    symmetrically, an attitude by the rotation exp([d e_idx]x))."""
    section, name = key.split(".", 1)
    kw = dict(case.kw)
    if section in ("main", "rendezvous") and key != "rendezvous.position":
        veh = getattr(case, section)
        f = {
            n: np.array(getattr(veh, n), dtype=float)
            for n in ("mass", "inertia", "velocity", "angular_velocity", "attitude")
        }
        if key in ROTATIONS:
            f["attitude"] = axis_angle_matrix(np.eye(3)[idx[0]], d) @ f["attitude"]
        elif name == "inertia":
            j, k = idx
            f["inertia"][j, k] += 0.5 * d
            f["inertia"][k, j] += 0.5 * d
        else:
            f[name][idx] += d
        new = Vehicle(
            float(f["mass"]), f["inertia"], f["velocity"], f["angular_velocity"],
            f["attitude"], name=veh.name,
        )  # fmt: skip
        return _Case(new, case.rendezvous, kw) if section == "main" else _Case(case.main, new, kw)
    if key == "rendezvous.position":
        x = np.array(kw["position"], dtype=float)
        x[idx] += d
        kw["position"] = x
    else:
        kw[name] = float(kw[name]) + d
    return _Case(case.main, case.rendezvous, kw)


def _run(case: _Case, compiled: bool) -> CaptureResult:
    from docking.phases.compliant import capture  # local: compiled on first use

    return capture(case.main, case.rendezvous, **case.kw, samples=2, compiled=compiled)


def sequence(result: CaptureResult) -> tuple:
    """The sequence of episodes of a run: (captured, capturing probe, per episode
    (probe, guide, still open at the end), the episode of the largest normal force)."""
    eps = result.episodes
    peak = int(np.argmax([e.peak_normal_force for e in eps])) if eps else -1
    pairs = tuple((int(e.probe), int(e.guide), bool(math.isnan(e.end))) for e in eps)
    return (bool(result.captured), int(result.capture_probe), pairs, peak)


def describe_change(a: tuple, b: tuple) -> str:
    """What differs between two :func:`sequence` tuples, in words."""
    if a[0] != b[0]:
        return f"{'captured' if a[0] else 'escaped'} -> {'captured' if b[0] else 'escaped'}"
    if a[1] != b[1]:
        return f"captured by probe {a[1]} -> probe {b[1]}"
    if len(a[2]) != len(b[2]):
        return f"{len(a[2])} episodes -> {len(b[2])}"
    for n, (x, y) in enumerate(zip(a[2], b[2], strict=True)):
        if x[:2] != y[:2]:
            return f"episode {n + 1}: probe {x[0]} on guide {x[1]} -> probe {y[0]} on guide {y[1]}"
        if x[2] != y[2]:
            return f"episode {n + 1} {'open' if x[2] else 'closed'} at the end -> the opposite"
    return f"the peak force's episode {a[3] + 1} -> {b[3] + 1}"


def _values(result: CaptureResult) -> np.ndarray:
    return np.array([float(getattr(result, k.split(".", 1)[1])) for k in OUTPUTS])


def sensitivity(
    sc: Scenario,
    outputs: Sequence[str] | None = None,
    wrt: Sequence[str] | None = None,
    *,
    rtol: float | None = None,
    compiled: bool | str = "cached",
) -> Sensitivity:
    """∂outputs/∂wrt of a compliant scenario's capture (module docstring).

    ``outputs``, ``wrt``: lists of dotted keys (default every one of
    :func:`output_keys`, :func:`input_keys`).  Returns a
    :class:`~docking.studies.sensitivity_result.Sensitivity`; an entry with no
    derivative is NaN, and ``sens.notes`` says which and why.  Also
    ``sens.errors[output][input]`` (the Richardson error estimates) and
    ``sens.steps[input]`` (h of each component); ``sens.rtol`` is the runs'
    integration tolerance.  ``rtol`` does not apply (the runs are at the
    integrator's own tolerances): InputError if given.
    """
    if rtol is not None:
        raise InputError(
            "rtol",
            "a compliant contact's derivatives are central differences of the run at the "
            "integrator's own tolerances (no sensitivity equations): rtol does not apply",
        )
    from docking.phases.compliant_equations import RTOL

    case = _case(sc)
    out_keys = list(output_keys(sc)) if outputs is None else list(outputs)
    in_keys = list(input_keys(sc)) if wrt is None else list(wrt)
    for k in out_keys:
        _check_output(k, sc)
    kinds = {k: _check_input(k, sc, case.kw) for k in in_keys}
    if not out_keys:
        raise InputError("outputs", "no outputs given")
    if not in_keys:
        raise InputError("wrt", "no inputs given")
    fast = compiled is not False
    nominal_run = _run(case, fast)
    seq0 = sequence(nominal_run)
    y0 = _values(nominal_run)
    rows = [list(OUTPUTS).index(k) for k in out_keys]
    notes = [VALIDITY]
    if not nominal_run.captured and "capture.t_capture" in out_keys:
        notes.append("capture.t_capture: the nominal run escapes (no capture time)")

    nom_in, J, err, steps = {}, {}, {}, {}
    for key in in_keys:
        x0 = _nominal(key, case) if kinds[key] == "run" else _zero_nominal(key, sc)
        nom_in[key] = x0
        J[key] = np.zeros((len(rows), *x0.shape))
        err[key] = np.zeros((len(rows), *x0.shape))
        steps[key] = np.full(x0.shape, np.nan)
        if kinds[key] == "zero":
            continue
        try:
            h = step(key, case)
        except InputError as exc:  # (mu = 0, c = 0: the end of the range)
            J[key][...], err[key][...] = np.nan, np.nan
            notes.append(f"{key} [{_unit(key)}]: {exc.reason}; derivatives undefined")
            continue
        for idx in _components(key, x0.shape):
            d, e, reason = _difference(case, key, idx, h, seq0, y0, rows, fast)
            where = (slice(None), *idx)
            J[key][where], err[key][where] = d, e
            if len(idx) == 2:  # the symmetric gradient: G_kj = G_jk
                J[key][(slice(None), idx[1], idx[0])] = d
                err[key][(slice(None), idx[1], idx[0])] = e
                steps[key][idx[1], idx[0]] = h
            steps[key][idx] = h
            if reason:
                notes.append(f"{_label(key, idx)} [{_unit(key)}]: {reason}; derivatives undefined")
    sens = Sensitivity()
    sens.scenario, sens.rtol = sc, float(RTOL)
    sens.nominal = {o: np.asarray(y0[r]) for o, r in zip(out_keys, rows, strict=True)}
    sens.inputs = nom_in
    sens.output_units = {o: OUTPUTS[o][0] for o in out_keys}
    sens.descriptions = {o: OUTPUTS[o][1] for o in out_keys}
    sens.input_units = {i: _unit(i) for i in in_keys}
    sens.rotations = frozenset(i for i in in_keys if i in ROTATIONS)
    sens.notes = notes
    sens.steps = steps
    sens.errors = {o: {i: np.asarray(err[i][n]) for i in in_keys} for n, o in enumerate(out_keys)}
    for n, o in enumerate(out_keys):
        sens[o] = {i: np.asarray(J[i][n]) for i in in_keys}
    return sens


def _zero_nominal(key: str, sc: Scenario) -> np.ndarray:
    section, name = key.split(".", 1)
    if key == "latch.relative_attitude":
        return np.zeros(3)
    if section == "maneuver":
        return np.asarray(getattr(sc.maneuver, name), dtype=float)
    la = sc.latch
    if name == "port_position" and la.port_position is None:
        return np.asarray(sc.contact.main_point, dtype=float)
    return np.asarray(getattr(la, name), dtype=float)


def _difference(case, key, idx, h, seq0, y0, rows, fast):
    """(Richardson derivative, error estimate, reason or "") of the outputs ``rows``
    along component ``idx`` of ``key``: four runs at ±h and ±h/2."""
    nan = np.full(len(rows), np.nan)
    label = f"±{h:.3g} {_unit(key)}"
    ys = {}
    for d in (h, -h, h / 2, -h / 2):
        try:
            r = _run(_perturbed(case, key, idx, d), fast)
        except InputError as exc:
            return nan, nan, f"a perturbed run within {label} is invalid ({exc})"
        s = sequence(r)
        if s != seq0:
            why = describe_change(seq0, s)
            return nan, nan, f"the sequence of episodes changes within {label} ({why})"
        ys[d] = _values(r)[rows]
    D1 = (ys[h] - ys[-h]) / (2 * h)
    D2 = (ys[h / 2] - ys[-h / 2]) / h
    D = D2 + (D2 - D1) / 3.0
    error = np.abs(D2 - D1) / 3.0
    # the runs' own scatter (adaptive steps, located events) over h: below it, no kink shows
    floor = NOISE * np.abs(y0[rows]) / h
    if not np.all(np.isfinite(D) | ~np.isfinite(y0[rows])):  # (an escape has no t_capture)
        return nan, nan, "a perturbed run's output is not finite"
    with np.errstate(invalid="ignore"):
        bad = np.abs(D2 - D1) > SMOOTH_TOL * np.abs(D) + floor
    if bad.any():
        which = ", ".join(k for k, b in zip(np.array(list(OUTPUTS))[rows], bad, strict=True) if b)
        return (
            nan,
            nan,
            (
                f"the central differences at h and h/2 ({label}) disagree for {which}: "
                "not smooth within ±h (a kink the sequence of episodes does not show)"
            ),
        )
    return D, error, ""


__all__ = [
    "INPUTS",
    "OUTPUTS",
    "REL_STEP",
    "ROTATIONS",
    "NOISE",
    "SMOOTH_TOL",
    "VALIDITY",
    "describe_change",
    "input_keys",
    "output_keys",
    "sensitivity",
    "sequence",
    "step",
]
