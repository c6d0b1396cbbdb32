"""Compliant contact (``model = "compliant"``, issue 22): free flight and bumps
until capture or escape.

Both vehicles fly freely in full 6-DOF; forces act only where a probe (a
sphere fixed in m) touches a guide (a plane or the inside of a funnel, fixed
in M).  Per probe-guide pair, while delta = -g > 0, the normal force on m is
max(0, k delta + c delta_dot) along the surface normal and the friction
-mu F_n u_t / max(|u_t|, v_s); both act at the contact point, equal and
opposite on M, so momentum and angular momentum are conserved.  The run ends
at capture (a probe centre within ``capture["radius"]`` of
``capture["point"]``, M-fixed, at a speed relative to M of at most
``capture["max_speed"]``) or at ``duration`` (escape).

Frames (the contract of issue 22): the inertial frame is M's main axes at
t = 0, its origin M's mass centre at t = 0.  Scenario angular velocities are
in main axes; m's rate is integrated in its own (rendezvous) axes.

``restitution = e`` instead of ``damping``: at each episode's onset the pair's
c is 2 zeta(e) sqrt(k m_eff), with m_eff = 1/(n^T K n), K the collision matrix
of the two bodies at the contact point (as in the impulsive impact) and
zeta(e) the clipped Kelvin-Voigt contact's damping ratio of apparent
restitution e (:func:`docking.phases.compliant_restitution.damping_ratio_from_restitution`).

The equations: :mod:`docking.phases.compliant_equations`; their integration:
:mod:`docking.phases.compliant_integration`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence

import numpy as np

from docking.model import validate as v
from docking.model.compliant_result import CaptureEpisode, CaptureResult
from docking.model.rotations import quaternion_matrix_np
from docking.model.validate import InputError
from docking.model.vehicle import Vehicle
from docking.phases import compliant_equations as ce
from docking.phases import compliant_integration as ci

SHAPES = ("plane", "cone")
_EYE = np.eye(3)
#: Plain numbers (bool excluded: it is an error, which the general checks name).
_PLAIN = (float, int)


def _finite_scalar(value, field: str, *, low=None, low_open=True, high=None, high_open=True):
    if value is None:
        raise InputError(field, "is required")
    if type(value) in _PLAIN and math.isfinite(value):
        a = float(value)  # (the common case, without the general checks' numpy calls)
    else:
        a = float(v.scalar(value, field))
    if low is not None and (a <= low if low_open else a < low):
        raise InputError(field, f"must be {'>' if low_open else '>='} {low}, got {a}")
    if high is not None and (a >= high if high_open else a > high):
        raise InputError(field, f"must be {'<' if high_open else '<='} {high}, got {a}")
    return a


def _vec3(value, field: str) -> np.ndarray:
    if value is None:
        raise InputError(field, "is required")
    if (
        type(value) in (list, tuple)
        and len(value) == 3
        and all(type(x) in _PLAIN and math.isfinite(x) for x in value)
    ):
        return np.array(value, dtype=float)  # (as _finite_scalar)
    a = v.vector(value, field)
    if a.shape != (3,):
        raise InputError(field, f"expected 3 components, got shape {a.shape}")
    return a.astype(float)


def _entry(item, field: str, key: str):
    if not isinstance(item, Mapping):
        raise InputError(field, f"expected a table (dict), got {type(item).__name__}")
    if key not in item:
        raise InputError(f"{field}.{key}", "is required")
    return item[key]


def _one(vehicle: Vehicle, name: str) -> None:
    if np.ndim(vehicle.mass) != 0:
        raise InputError(f"{name}.mass", "the compliant contact takes one case, not a batch")


def validate(
    main: Vehicle,
    rendezvous: Vehicle,
    position,
    probes: Sequence,
    guides: Sequence,
    capture: Mapping,
    stiffness,
    damping,
    restitution,
    friction,
    friction_velocity,
    duration,
) -> dict:
    """Every input checked, with the scenario key in each error; returns the
    normalised inputs (guide axes unit, angles in rad)."""
    _one(main, "main")
    _one(rendezvous, "rendezvous")
    att = np.asarray(main.attitude, dtype=float)
    if not (np.array_equal(att, _EYE) or np.allclose(att, _EYE, atol=1e-12)):
        raise InputError("main.attitude", "must be identity (M's axes define the frame)")
    out: dict = {"position": _vec3(position, "rendezvous.position")}
    if isinstance(probes, (str, bytes, Mapping)) or not isinstance(probes, Sequence):
        raise InputError("contact.probe", "expected a list of probes")
    if len(probes) == 0:
        raise InputError("contact.probe", "at least one probe is required")
    if isinstance(guides, (str, bytes, Mapping)) or not isinstance(guides, Sequence):
        raise InputError("contact.guide", "expected a list of guides")
    if len(guides) == 0:
        raise InputError("contact.guide", "at least one guide is required")
    out["rho"] = np.array(
        [_vec3(_entry(p, f"contact.probe[{j}]", "center"), f"contact.probe[{j}].center")
         for j, p in enumerate(probes)]
    )  # fmt: skip
    out["radius"] = np.array(
        [_finite_scalar(_entry(p, f"contact.probe[{j}]", "radius"), f"contact.probe[{j}].radius",
                        low=0.0) for j, p in enumerate(probes)]
    )  # fmt: skip
    shapes, points, axes, halves, lengths = [], [], [], [], []
    for g, gd in enumerate(guides):
        f = f"contact.guide[{g}]"
        shape = _entry(gd, f, "shape")
        if shape not in SHAPES:
            raise InputError(f"{f}.shape", f"must be one of {', '.join(SHAPES)}, got {shape!r}")
        shapes.append(shape)
        points.append(_vec3(_entry(gd, f, "point"), f"{f}.point"))
        a = _vec3(_entry(gd, f, "axis"), f"{f}.axis")
        na = float(np.linalg.norm(a))
        if not na > 0:
            raise InputError(f"{f}.axis", "must not be the zero vector")
        axes.append(a / na)
        if shape == "cone":
            deg = _finite_scalar(
                _entry(gd, f, "half_angle_deg"), f"{f}.half_angle_deg", low=0.0, high=90.0
            )
            halves.append(math.radians(deg))
            lengths.append(_finite_scalar(_entry(gd, f, "length"), f"{f}.length", low=0.0))
        else:
            halves.append(0.0)
            lengths.append(0.0)
    out.update(
        shapes=tuple(shapes),
        point=np.array(points),
        axis=np.array(axes),
        half_angle=np.array(halves),
        length=np.array(lengths),
    )
    if not isinstance(capture, Mapping):
        raise InputError("contact.capture", "expected a table with point, radius, max_speed")
    out["cap_point"] = _vec3(_entry(capture, "contact.capture", "point"), "contact.capture.point")
    out["cap_radius"] = _finite_scalar(
        _entry(capture, "contact.capture", "radius"), "contact.capture.radius", low=0.0
    )
    out["cap_speed"] = _finite_scalar(
        _entry(capture, "contact.capture", "max_speed"), "contact.capture.max_speed",
        low=0.0, low_open=False,
    )  # fmt: skip
    out["k"] = _finite_scalar(stiffness, "contact.stiffness", low=0.0)
    if damping is not None and restitution is not None:
        raise InputError("contact.damping", "give damping or restitution, not both")
    if damping is None and restitution is None:
        raise InputError("contact.damping", "one of damping or restitution is required")
    if damping is not None:
        out["c"] = _finite_scalar(damping, "contact.damping", low=0.0, low_open=False)
        out["e"] = None
    else:
        out["e"] = _finite_scalar(
            restitution, "contact.restitution", low=0.0, high=1.0, low_open=False,
            high_open=False,
        )  # fmt: skip
        out["c"] = 0.0
    out["mu"] = _finite_scalar(friction, "contact.friction", low=0.0, low_open=False)
    out["v_s"] = _finite_scalar(friction_velocity, "contact.friction_velocity", low=0.0)
    out["duration"] = _finite_scalar(duration, "contact.duration", low=0.0)
    return out


def _quaternion(R: np.ndarray) -> np.ndarray:
    """:func:`docking.model.rotations.matrix_to_quaternion` of one matrix, in
    scalar arithmetic (the same branches and operations, so the same bits; the
    vectorised one costs ~0.1 ms of masks for a single case)."""
    R = R.tolist()
    tr = R[0][0] + R[1][1] + R[2][2]
    cands = (tr, R[0][0], R[1][1], R[2][2])
    best = cands.index(max(cands))
    q = [0.0] * 4
    if best == 0:
        w = math.sqrt(max(1.0 + tr, 0.0)) / 2
        q = [w, (R[2][1] - R[1][2]) / (4 * w), (R[0][2] - R[2][0]) / (4 * w),
             (R[1][0] - R[0][1]) / (4 * w)]  # fmt: skip
    else:
        i = best - 1
        j, l = (i + 1) % 3, (i + 2) % 3  # noqa: E741 (rotations' names)
        x = math.sqrt(max(1.0 + 2 * R[i][i] - tr, 0.0)) / 2
        q[0] = (R[l][j] - R[j][l]) / (4 * x)
        q[1 + i] = x
        q[1 + j] = (R[j][i] + R[i][j]) / (4 * x)
        q[1 + l] = (R[l][i] + R[i][l]) / (4 * x)
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    out = np.array(q) / norm
    return -out if out[0] < 0 else out


def initial_state(main: Vehicle, rendezvous: Vehicle, position: np.ndarray, pairs: int):
    """y0 (see :mod:`docking.phases.compliant_integration`) at t = 0."""
    C = np.asarray(rendezvous.attitude, dtype=float)
    y = np.zeros(ce.N_BODY + 3 * pairs)
    y[3:6] = np.asarray(main.velocity, dtype=float)
    y[6] = 1.0
    y[10:13] = np.asarray(main.angular_velocity, dtype=float)
    y[13:16] = position
    y[16:19] = np.asarray(rendezvous.velocity, dtype=float)
    y[19:23] = _quaternion(C)
    y[23:26] = C.T @ np.asarray(rendezvous.angular_velocity, dtype=float)
    return y


def effective_mass(main: Vehicle, rendezvous: Vehicle, y, normal, point, CM=None, Cm=None) -> float:
    """1/(n^T K n) at a contact point (main axes), K the two bodies' collision
    matrix (Stronge; as in the impulsive impact) at the current attitudes
    (``CM``, ``Cm``: the DCMs of y's quaternions, if known).

    With K = (1/M + 1/m) 1 - [r_m]x I_m^-1 [r_m]x - [r_M]x I_M^-1 [r_M]x (inertial
    inverse inertias) and n^T [r]x = -(r x n)^T, n^T K n = 1/M + 1/m + the two
    quadratic forms of r x n in the inverse inertias, each taken in its body's
    own axes (one 3x3 solve per body, not two)."""
    CM = quaternion_matrix_np(y[6:10]) if CM is None else CM
    Cm = quaternion_matrix_np(y[19:23]) if Cm is None else Cm
    n = CM @ normal
    rM = CM @ point  # the contact point from M's mass centre (inertial)
    rm = rM + (y[0:3] - y[13:16])  # ... and from m's
    wM = CM.T @ _cross(rM, n)
    wm = Cm.T @ _cross(rm, n)
    I = np.asarray(main.inertia, dtype=float)  # noqa: E741 (the paper's name)
    i = np.asarray(rendezvous.inertia, dtype=float)
    nKn = 1 / float(main.mass) + 1 / float(rendezvous.mass)
    nKn += float(wM @ _solve3(I, wM)) + float(wm @ _solve3(i, wm))
    return 1.0 / nKn


def _cross(a, b) -> np.ndarray:
    """a x b of two 3-vectors (np.cross costs ~20 us of broadcasting set-up)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _solve3(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A^-1 b for a symmetric positive-definite 3x3 A (an inertia), by Cramer's
    rule (np.linalg.solve costs ~10 us of set-up for a 3x3)."""
    (a, b_, c), (_, d, e), (_, _, f) = A.tolist()
    x, y, z = b.tolist()
    # cofactors of the symmetric matrix [[a, b_, c], [b_, d, e], [c, e, f]]
    A00, A01, A02 = d * f - e * e, c * e - b_ * f, b_ * e - c * d
    A11, A12, A22 = a * f - c * c, b_ * c - a * e, a * d - b_ * b_
    det = a * A00 + b_ * A01 + c * A02
    return (
        np.array(
            [A00 * x + A01 * y + A02 * z, A01 * x + A11 * y + A12 * z, A02 * x + A12 * y + A22 * z]
        )
        / det
    )


def capture(
    main: Vehicle,
    rendezvous: Vehicle,
    *,
    position,
    probes: Sequence[Mapping],
    guides: Sequence[Mapping],
    capture: Mapping,
    stiffness: float,
    damping: float | None = None,
    restitution: float | None = None,
    friction: float = 0.0,
    friction_velocity: float = 1e-3,
    duration: float,
    samples: int = 401,
    compiled: bool = True,
) -> CaptureResult:
    """Free flight and compliant contact of the two vehicles until capture or
    ``duration`` (see the module docstring).

    ``probes``: dicts ``center`` (3, rendezvous axes from m's mass centre, m),
    ``radius`` (m); ``guides``: dicts ``shape`` ("plane" | "cone"), ``point``
    (plane point or cone apex, main axes from M's mass centre, m), ``axis``
    (plane outward normal or cone axis), ``half_angle_deg`` and ``length``
    (cone: half angle, slant length); ``capture``: dict ``point`` (main
    axes, m), ``radius`` (m), ``max_speed`` (m/s).  ``stiffness`` k (N/m),
    ``damping`` c (N s/m) or ``restitution`` e (one of the two), ``friction``
    mu, ``friction_velocity`` v_s (m/s), ``duration`` (s), ``samples`` of the
    time histories.
    """
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise InputError("samples", f"must be an integer >= 2, got {samples!r}")
    z = validate(
        main, rendezvous, position, probes, guides, capture, stiffness, damping, restitution,
        friction, friction_velocity, duration,
    )  # fmt: skip
    st = ce.Structure(len(z["rho"]), z["shapes"])
    G = len(st.shapes)
    params = ce.pack_params(
        st, float(main.mass), main.inertia, float(rendezvous.mass), rendezvous.inertia,
        z["rho"], z["radius"], z["point"], z["axis"], z["half_angle"], z["length"], z["k"],
        np.full(st.pairs, z["c"]), z["mu"], z["v_s"], z["cap_point"], z["cap_radius"],
        z["cap_speed"],
    )  # fmt: skip
    y0 = initial_state(main, rendezvous, z["position"], st.pairs)
    ev0 = ci.events_at(st, y0, params, compiled)
    contact0, _ = ci.EventIndex(st).bits(ev0, z["mu"])
    for k in np.flatnonzero(contact0):
        j, g = divmod(int(k), G)
        gap = ev0[len(ce.PAIR_EVENTS) * k]
        raise InputError(
            f"contact.probe[{j}]",
            f"starts inside contact.guide[{g}] (gap {gap:.6g} m < 0): the vehicles must start "
            "apart",
        )
    damping_at_onset = None
    if z["e"] is not None:
        damping_at_onset = _restitution_damping(st, main, rendezvous, params, z)
    run = ci.integrate(
        st, y0, params, z["duration"], z["mu"], damping_at_onset=damping_at_onset,
        compiled=compiled,
    )  # fmt: skip
    hist = ci.sample(run, int(samples), compiled)
    y = run.states[-1]
    _, _, CM, Cm = ci.geometry_at(st, y, run.params, compiled)
    final = {
        "main_position": y[0:3].copy(),
        "main_velocity": y[3:6].copy(),
        "main_attitude": CM,
        "main_angular_velocity": y[10:13].copy(),
        "rendezvous_position": y[13:16].copy(),
        "rendezvous_velocity": y[16:19].copy(),
        "rendezvous_attitude": Cm,
        "rendezvous_angular_velocity": y[23:26].copy(),
    }
    episodes = tuple(
        CaptureEpisode(
            e["probe"], e["guide"], float(e["start"]), float(e["end"]),
            float(e["peak_normal_force"]), np.asarray(e["impulse_on_main"], dtype=float),
        )
        for e in sorted(run.episodes, key=lambda e: (e["start"], e["probe"], e["guide"]))
    )  # fmt: skip
    return CaptureResult(
        captured=run.captured,
        t_capture=run.t_end if run.captured else float("nan"),
        t_end=run.t_end,
        episodes=episodes,
        peak_contact_force=run.peak_contact_force,
        time=hist["time"],
        probe_centers=hist["centers"],
        contact_force=hist["force"],
        contact_moment=hist["moment"],
        main_angular_velocity=hist["states"][:, 10:13],
        final=final,
        capture_probe=run.capture_probe,
    )


@functools.lru_cache(maxsize=256)
def _damping_ratio(e: float) -> float:
    from docking.phases.compliant_restitution import damping_ratio_from_restitution

    return float(damping_ratio_from_restitution(e))


def _restitution_damping(st, main, rendezvous, params, z):
    zeta = _damping_ratio(float(z["e"]))

    def at_onset(k: int, y: np.ndarray) -> float:
        normals, points, CM, Cm = ci.geometry_at(st, y, params)
        m_eff = effective_mass(main, rendezvous, y, normals[k], points[k], CM, Cm)
        return 2.0 * zeta * math.sqrt(z["k"] * m_eff)

    return at_onset
