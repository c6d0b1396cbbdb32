"""What a mechanism engineer reports from a run: loads at the docking port,
peaks, rated limits and margins, round-off, and the self-description of the
output (``meta``).

Everything here works from a finished :class:`~docking.simulate.SimulationResult`
(duck-typed: ``scenario``, ``contact``, ``maneuver``, ``latch``); nothing is
integrated again.

Port frame ([port] in a scenario): the interface point r_p on M (from M's mass
centre, main axes) and C_p, the DCM from port axes to main axes.  With f_M and
n_M the mechanism force and torque on M (n_M about M's mass centre), the loads
at the port, in port axes, are

    port_force  = C_pᵀ f_M
    port_moment = C_pᵀ (n_M - r_p × f_M)

(the moment about the interface point).  The impulsive phases likewise: an
impulse I acting at the point r (from M's mass centre) with the concentrated
torque τ has the moment τ + r × I about M's mass centre (Eqs. 10, 32, with
P = -r), hence C_pᵀ (τ + (r - r_p) × I) about the interface point.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from docking.io import capture_report, schema
from docking.io import paths as _paths
from docking.io.stability import UNSTABLE_EFOLDS, closed_loop_eigenvalues, stability_warning
from docking.model.validate import InputError
from docking.version import VERSION

#: The loads with a peak and an optional rated limit: name -> (unit, meaning, phase).
LOADS: dict[str, tuple[str, str, str]] = schema.LOADS
#: The impedance mechanism's tracking peaks (no limit): name -> (unit, meaning).
PEAKS: dict[str, tuple[str, str]] = schema.PEAKS

#: Below this fraction of its phase's natural scale a number is round-off.
ROUNDOFF = 1e-9

#: Sweep record columns of the loads (``docking.studies.sweep.OUTPUTS``).
SWEEP_COLUMNS: dict[str, str] = {
    "mechanism_force": "peak_mechanism_force",
    "mechanism_torque": "peak_mechanism_torque",
    "port_force": "peak_port_force",
    "port_moment": "peak_port_moment",
    "control_force": "peak_control_force",
    "contact_impulse": "contact_impulse",
    "contact_torque": "contact_torque",
    "latch_impulse": "latch_impulse",
    "latch_torque": "latch_torque",
    "contact_force": "peak_contact_force",
}


class LimitExceeded(Exception):
    """A rated load limit was exceeded (``docking run`` exits with code 3).

    ``exceeded`` maps each exceeded load to ``{"limit", "peak", "margin"}``.
    """

    def __init__(self, exceeded: Mapping[str, Mapping[str, float]]):
        self.exceeded = dict(exceeded)
        parts = [
            f"{k} peak {r['peak']:.6g} {LOADS[k][0]} > limit {r['limit']:.6g} {LOADS[k][0]} "
            f"(margin {r['margin']:.3g})"
            for k, r in self.exceeded.items()
        ]
        super().__init__("load limit exceeded: " + "; ".join(parts))


# --------------------------------------------------------------------------
# port loads
# --------------------------------------------------------------------------


def port_frame(
    scenario, main_points: Mapping[str, np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(r_p, C_p): the interface point [m, main axes] and port -> main DCM.

    Defaults: ``latch.main_point`` (``contact.main_point`` without a latch)
    and the identity.  ``main_points`` ({"latch.main_point": ...,
    "contact.main_point": ...}) replaces the scenario's values of those keys:
    a sweep passes its per-sample (n, 3) points, so a port point not given
    follows a dispersed latch point (the port is a fixed point of M's
    mechanism; ``port.point`` itself is not dispersible)."""
    port = getattr(scenario, "port", None)
    point = None if port is None else port.point
    if point is None:
        la = scenario.latch
        key = "latch.main_point" if la is not None else "contact.main_point"
        point = (main_points or {}).get(key)
        if point is None:
            point = la.main_point if la is not None else scenario.contact.main_point
    C_p = np.eye(3) if port is None else np.asarray(port.attitude, dtype=float)
    return np.asarray(point, dtype=float), C_p


def at_port(
    r_p: np.ndarray,
    C_p: np.ndarray | None,
    force: np.ndarray,
    moment: np.ndarray,
    point: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A force (or impulse) and its moment moved to the port, in port axes.

    ``moment`` is about ``point`` (default M's mass centre); arrays (..., 3).
    Returns (C_pᵀ f, C_pᵀ (n + (point - r_p) × f)).  ``C_p = None`` says the
    port axes are the main axes: the vectors are returned unrotated, which
    differs from C_p = 1 only in the sign of zeros (what a norm never sees:
    the sweep's peaks take this path).
    """
    f = np.asarray(force, dtype=float)
    n = np.asarray(moment, dtype=float)
    arm = -np.asarray(r_p, dtype=float) if point is None else np.asarray(point) - r_p
    n_p = n + np.cross(np.broadcast_to(arm, f.shape), f)
    return _rotate_back(C_p, f), _rotate_back(C_p, n_p)


def _rotate_back(C_p: np.ndarray | None, x: np.ndarray) -> np.ndarray:
    """C_pᵀ x for rows x (..., 3), summed in a fixed order: the same bits for
    any batch shape or memory layout (a matmul's BLAS kernel may not be), so a
    sweep record equals simulate()'s to the bit."""
    if C_p is None:
        return x
    C = np.asarray(C_p, dtype=float)
    return x[..., 0:1] * C[0] + x[..., 1:2] * C[1] + x[..., 2:3] * C[2]


def port_loads(result) -> dict[str, dict[str, np.ndarray]]:
    """Loads at the port, per phase: ``contact`` and ``latch`` {"port_impulse",
    "port_torque"}, ``maneuver`` {"port_force", "port_moment"} (samples x 3)."""
    sc = result.scenario
    r_p, C_p = port_frame(sc)
    out: dict[str, dict[str, np.ndarray]] = {}
    c = result.contact
    if c is not None:  # None: a compliant contact that escaped (no socket impulse)
        imp, tor = at_port(r_p, C_p, c.impulse, c.torque, sc.contact.main_point)
        out["contact"] = {"port_impulse": imp, "port_torque": tor}
    m = result.maneuver
    if m is not None:
        f, n = at_port(r_p, C_p, m.mechanism_force, m.mechanism_torque)
        out["maneuver"] = {"port_force": f, "port_moment": n}
    la = result.latch
    if la is not None:
        imp, tor = at_port(r_p, C_p, la.impulse, la.torque, sc.latch.main_point)
        out["latch"] = {"port_impulse": imp, "port_torque": tor}
    return out


# --------------------------------------------------------------------------
# peaks and limits
# --------------------------------------------------------------------------


def _peak(t: np.ndarray, x: np.ndarray) -> dict[str, float]:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return {"value": 0.0, "t": 0.0}
    mag = np.linalg.norm(x.reshape(len(t), -1, 3), axis=-1).max(axis=-1)
    k = int(np.argmax(mag))
    return {"value": float(mag[k]), "t": float(t[k])}


def peaks(result, ports: Mapping | None = None) -> dict[str, dict[str, float]]:
    """name -> {"value": largest magnitude, "t": its time [s]} for each load of
    :data:`LOADS` whose phase the scenario has (impulses at t = 0 and T; a
    compliant contact's ``contact_force`` at its time from the start of the run),
    then, for an impedance mechanism, the tracking peaks of :data:`PEAKS`
    (:func:`tracking_peaks`)."""
    with np.errstate(over="ignore", invalid="ignore"):  # a non-finite peak is named below
        return _peaks(result, ports)


def _peaks(result, ports: Mapping | None) -> dict[str, dict[str, float]]:
    ports = port_loads(result) if ports is None else ports
    c, m, la = result.contact, result.maneuver, result.latch
    out: dict[str, dict[str, float]] = {}
    if m is not None:
        t = np.asarray(m.t)
        out["port_force"] = _peak(t, ports["maneuver"]["port_force"])
        out["port_moment"] = _peak(t, ports["maneuver"]["port_moment"])
        out["mechanism_force"] = _peak(t, m.mechanism_force)
        out["mechanism_torque"] = _peak(t, m.mechanism_torque)
        out["control_force"] = _peak(t, m.control_force)
    if c is not None:
        out["contact_impulse"] = {"value": _norm(c.impulse), "t": 0.0}
        out["contact_torque"] = {"value": _norm(c.torque), "t": 0.0}
    capture = getattr(result, "capture", None)
    if capture is not None:  # compliant: its time is the run's, from the vehicles apart
        out["contact_force"] = capture_report.force_peak(capture)
    if la is not None:
        T = float(m.t[-1])
        out["latch_impulse"] = {"value": _norm(la.impulse), "t": T}
        out["latch_torque"] = {"value": _norm(la.torque), "t": T}
    if m is not None:
        out.update(tracking_peaks(m))
    bad = [k for k, r in out.items() if not math.isfinite(r["value"])]
    if bad:
        _out_of_range(result.scenario, f"the peak {bad[0]}")
    return {k: out[k] for k in (*LOADS, *PEAKS) if k in out}


def is_impedance(maneuver) -> bool:
    """True for a maneuver of the impedance mechanism ([maneuver.mechanism])."""
    return getattr(maneuver, "mechanism", "prescribed") == "impedance"


def tracking_peaks(maneuver) -> dict[str, dict[str, float]]:
    """The impedance mechanism's tracking error (port axes): its largest
    magnitudes over the maneuver and its values at T, where the latch takes the
    actual relative state; ``{}`` for the prescribed model (no error)."""
    if not is_impedance(maneuver):
        return {}
    t = np.asarray(maneuver.t, dtype=float)
    T = float(t[-1])
    pos = np.asarray(maneuver.tracking_position, dtype=float)
    ang = np.asarray(maneuver.tracking_angle, dtype=float)
    return {
        "peak_tracking_position": _peak(t, pos),
        "peak_tracking_angle": _peak(t, ang),
        "latch_misalignment_position": {"value": _norm(pos[-1]), "t": T},
        "latch_misalignment_angle": {"value": _norm(ang[-1]), "t": T},
    }


def _norm(x) -> float:
    # scaled by the largest component: |(5e301, 0, 0)| is 5e301, not an overflow to inf
    a = np.abs(np.asarray(x, dtype=float))
    big = float(a.max()) if a.size else 0.0
    if not 0.0 < big < math.inf:
        return big
    return big * float(np.linalg.norm(a / big))


#: The scenario's vector and scalar inputs that can carry a magnitude (for messages).
_MAGNITUDE_INPUTS = (
    ("main", ("mass", "inertia", "velocity", "angular_velocity")),
    ("rendezvous", ("mass", "inertia", "velocity", "angular_velocity")),
    ("contact", ("main_point", "rendezvous_point", "relative_velocity")),
    ("latch", ("main_point", "port_position")),
    ("port", ("point",)),
    ("maneuver", ("duration", "gravity")),
)


def _out_of_range(sc, what: str) -> NoReturn:
    """Raise the InputError of a non-finite output: the inputs whose magnitude
    is out of floating-point range, named (else the scenario)."""
    from docking.model.validate import extreme_inputs

    inputs = []
    for section, names in _MAGNITUDE_INPUTS:
        part = getattr(sc, section, None)
        for name in names:
            val = getattr(part, name, None) if part is not None else None
            if val is None or isinstance(val, str):
                continue
            try:
                a = np.asarray(val, dtype=float)
            except (TypeError, ValueError):
                continue
            inputs.append((f"{section}.{name}", a, a.ndim))
    extreme = extreme_inputs(inputs, None)
    field = extreme[0].split(":", 1)[0] if extreme else "scenario"
    why = "; ".join(extreme) if extreme else "a numerically degenerate scenario"
    raise InputError(field, f"drives {what} out of floating-point range ({why})")


def margin(limit: float, peak: float) -> float | None:
    """limit/peak - 1 (None for a zero peak: an unbounded margin)."""
    return None if peak == 0 else limit / peak - 1.0


def limits(result, pk: Mapping | None = None) -> dict[str, dict[str, Any]]:
    """name -> {"limit", "peak", "margin"} for the scenario's [limits]."""
    pk = peaks(result) if pk is None else pk
    lim = getattr(result.scenario, "limits", None) or {}
    out = {}
    for k in LOADS:
        if k in lim and k in pk:  # no peak: a phase the run did not reach (an escape)
            peak = pk[k]["value"]
            out[k] = {"limit": float(lim[k]), "peak": peak, "margin": margin(lim[k], peak)}
    return out


def exceeded(lim: Mapping[str, Mapping[str, Any]]) -> dict[str, Mapping[str, Any]]:
    """The entries of :func:`limits` whose peak is above the limit."""
    return {k: r for k, r in lim.items() if r["peak"] > r["limit"]}


def check_limits(result) -> None:
    """Raise :class:`LimitExceeded` naming every exceeded limit."""
    bad = exceeded(limits(result))
    if bad:
        raise LimitExceeded(bad)


# --------------------------------------------------------------------------
# sweeps: exceedance fractions
# --------------------------------------------------------------------------


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (95 % by default)."""
    if n <= 0:
        raise ValueError("n must be positive")
    p = k / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z / d * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


def exceedance(
    columns: Mapping[str, np.ndarray], lim: Mapping[str, float]
) -> dict[str, dict[str, Any]]:
    """name -> {"limit", "count", "samples", "fraction", "ci95": [low, high]} for
    each limit with a sweep record column (:data:`SWEEP_COLUMNS`); the interval
    is Wilson's."""
    out = {}
    for k in LOADS:
        col = SWEEP_COLUMNS.get(k)
        if k not in lim or col is None or col not in columns:
            continue
        y = np.asarray(columns[col], dtype=float)
        count = int(np.count_nonzero(y > lim[k]))
        lo, hi = wilson(count, y.size)
        out[k] = {
            "limit": float(lim[k]),
            "count": count,
            "samples": int(y.size),
            "fraction": count / y.size,
            "ci95": [lo, hi],
        }
    return out


def exceedance_table(ex: Mapping[str, Mapping[str, Any]], lim: Mapping[str, float]) -> str:
    """Text of :func:`exceedance`, one line per limit (and a note for limits
    the sweep records do not carry)."""
    lines = ["limit exceedance (fraction of samples, Wilson 95 % interval)"]
    for k, r in ex.items():
        lo, hi = r["ci95"]
        lines.append(
            f"  {k:<18s} > {r['limit']:<10.6g} {LOADS[k][0]:<6s} {r['count']:>7d} / "
            f"{r['samples']:<7d} = {r['fraction']:.4g}  [{lo:.4g}, {hi:.4g}]"
        )
    for k in lim:
        if k not in ex:
            lines.append(f"  {k:<18s} not in the sweep records (see docking run)")
    return "\n".join(lines)


#: Unit of each scenario key (``docking.io.schema``); the columns of a
#: dispersed key are "section.key[.x]".
KEY_UNITS: dict[str, str] = schema.UNITS


def column_unit(name: str) -> str:
    """The unit of a sweep record column (``"-"`` for the sample index)."""
    parts = name.split(".")
    if parts[0] in schema.OUTPUTS:  # "latch_impulse" and its components "latch_impulse.x"
        return schema.OUTPUTS[parts[0]][0]
    if "rotation" in parts[2:]:  # a dispersed rotation (its vector or angle)
        return "rad"
    return KEY_UNITS.get(".".join(parts[:2]), "-")


def parquet_metadata(spec, columns, samples: int | None) -> dict[bytes, bytes]:
    """Schema metadata of a sweep's Parquet file: ``docking`` (JSON with the
    package version, the scenario name, the nominal scenario and its dispersions,
    the seed and the sample count) and ``units`` (JSON: column -> unit).

    ``spec`` is the sweep's :class:`~docking.studies.sweep.SweepSpec` (or None) and
    ``columns`` the record column names."""
    import json

    info = {
        "version": VERSION,
        "samples": samples,
        "name": None if spec is None else spec.name,
        "seed": None if spec is None else spec.seed,
        "scenario": None if spec is None else spec.scenario,
        "dispersions": None if spec is None else spec.dispersions,
    }
    units = {k: column_unit(k) for k in columns}
    return {
        b"docking": json.dumps(info, default=repr).encode(),
        b"units": json.dumps(units).encode(),
    }


# --------------------------------------------------------------------------
# round-off
# --------------------------------------------------------------------------


def scales(result) -> dict[str, float]:
    """Natural scales of the run, per kind of quantity (for :func:`clean`).

    contact_impulse, latch_impulse, contact_angular_impulse and
    latch_angular_impulse: each impulsive phase's own (its impulse or the
    relative momentum, its torque, its lever arms times its impulse, the
    angular momentum), for that phase's figures;
    impulse: the largest of |I_c|, |I_L|; angular_impulse: of |tau_c|, |tau_L|
    and the impulse scale times the largest port lever arm; force and moment
    likewise over the maneuver (and the impulse over T); rate and velocity:
    the largest angular or linear velocity before or after the impulses;
    energy: the kinetic energy before contact (and the energies lost)."""
    sc, c, m, la = result.scenario, result.contact, result.maneuver, result.latch
    arms = [sc.contact.main_point, sc.contact.rendezvous_point]
    if sc.latch is not None:
        arms.append(sc.latch.main_point)
    L = max(max(_norm(a) for a in arms), 1e-300)
    zero = np.zeros(3)
    c_imp, c_tor = (zero, zero) if c is None else (c.impulse, c.torque)
    imp = max(_norm(c_imp), _norm(la.impulse) if la is not None else 0.0)
    ang = max(_norm(c_tor), _norm(la.torque) if la is not None else 0.0, L * imp)
    rates = [sc.main.angular_velocity, sc.rendezvous.angular_velocity]
    vels = [sc.main.velocity, sc.rendezvous.velocity]
    if c is not None:
        rates += [c.Omega0, c.omega0]
        vels += [c.V0, c.v0]
    force, moment, T = 0.0, 0.0, 1.0
    if m is not None:
        T = float(m.t[-1])
        force = max(_peak(m.t, m.mechanism_force)["value"], _peak(m.t, m.control_force)["value"])
        moment = _peak(m.t, m.mechanism_torque)["value"]
        rates += [m.Omega_T]
        vels += [m.VC_T]
    if la is not None:
        rates += [la.OmegaC_T]
        vels += [la.V_T, la.U_T]
    force = max(force, imp / T)
    M, mm = float(sc.main.mass), float(sc.rendezvous.mass)
    ke = 0.5 * M * _norm(sc.main.velocity) ** 2 + 0.5 * mm * _norm(sc.rendezvous.velocity) ** 2
    ke += 0.5 * float(sc.main.angular_velocity @ sc.main.inertia @ sc.main.angular_velocity)
    lam, C = sc.rendezvous.angular_velocity, sc.rendezvous.attitude
    ke += 0.5 * float(lam @ C @ sc.rendezvous.inertia @ C.T @ lam)
    lost = 0.0 if c is None else abs(float(c.energy_loss))
    energy = max(ke, lost, abs(float(la.energy_loss)) if la else 0.0)
    capture = getattr(result, "capture", None)
    if capture is not None:
        force = max(force, float(capture.peak_contact_force))
    # Each impulsive phase's own scales too, so a huge figure of one phase (a
    # latch lever of 1e8 m) cannot round a real load of the other to zero: the
    # relative momentum mu_r |v| and the angular momentum |I| |rate| bound
    # what that phase's impulse and torque can be made of.
    mu_r = M * mm / (M + mm)
    p_scale = mu_r * max(_norm(x) for x in vels)
    h_scale = max(np.linalg.norm(sc.main.inertia, 2), np.linalg.norm(sc.rendezvous.inertia, 2))
    h_scale *= max(_norm(r) for r in rates)
    L_c = max(_norm(sc.contact.main_point), _norm(sc.contact.rendezvous_point))
    if sc.port is not None and sc.port.point is not None:  # the port loads' lever
        L_c = max(L_c, _norm(sc.port.point))
    L_l = max(L_c, _norm(sc.latch.main_point)) if sc.latch is not None else L_c
    per_phase = {}
    for phase, res, lever in (("contact", c, L_c), ("latch", la, L_l)):
        i_ph = max(_norm(res.impulse), p_scale) if res is not None else p_scale
        t_ph = _norm(res.torque) if res is not None else 0.0
        per_phase[f"{phase}_impulse"] = i_ph
        per_phase[f"{phase}_angular_impulse"] = max(t_ph, lever * i_ph, h_scale)
    return {
        **per_phase,
        "impulse": imp,
        "angular_impulse": ang,
        "force": force,
        "moment": max(moment, L * force),
        "rate": max(_norm(r) for r in rates),
        "velocity": max(_norm(x) for x in vels),
        "energy": energy,
        "angle": math.pi,
    }


def clean(x, scale: float, rel: float = ROUNDOFF) -> np.ndarray:
    """``x`` with round-off set to zero, for display: the whole vector when its
    magnitude is below ``rel * scale``, else each component below it."""
    a = np.array(x, dtype=float)
    tol = rel * scale
    if np.linalg.norm(a) < tol:
        return np.zeros_like(a)
    a[np.abs(a) < tol] = 0.0
    return a


def is_roundoff(values, scale: float, rel: float = ROUNDOFF) -> bool:
    """True when every value is below ``rel * scale`` (round-off, not a result)."""
    a = np.abs(np.asarray(values, dtype=float))
    return bool(a.size == 0 or np.max(a) < rel * scale)


# --------------------------------------------------------------------------
# time series as CSV
# --------------------------------------------------------------------------


def maneuver_columns(result) -> dict[str, np.ndarray]:
    """The maneuver's time series as named columns with units, one row per
    sample: ``"t [s]"``, ``"Omega_1 [rad/s]"``, ... (main axes at t unless the
    name says port; the attitude quaternion is scalar first; an impedance
    mechanism adds ``tracking_position_k [m]`` and ``tracking_angle_k [rad]``,
    port axes)."""
    m = result.maneuver
    if m is None:
        raise ValueError("the scenario has no maneuver: no time series")
    ports = port_loads(result)["maneuver"]
    cols: dict[str, np.ndarray] = {"t [s]": np.asarray(m.t, dtype=float)}

    def vec(name, unit, a):
        a = np.asarray(a, dtype=float)
        for k in range(a.shape[-1]):
            cols[f"{name}_{k + 1} [{unit}]"] = a[:, k]

    vec("Omega", "rad/s", m.Omega)
    q = np.asarray(m.attitude, dtype=float)
    for k, c in enumerate("wxyz"):
        cols[f"quaternion_{c} [-]"] = q[:, k]
    vec("theta", "rad", m.rotation_vector)
    vec("mechanism_force", "N", m.mechanism_force)
    vec("mechanism_torque", "N m", m.mechanism_torque)
    vec("port_force", "N", ports["port_force"])
    vec("port_moment", "N m", ports["port_moment"])
    cf = np.asarray(m.control_force, dtype=float)
    for j in range(cf.shape[1] if cf.ndim == 3 else 0):
        vec(f"control_force{j + 1}", "N", cf[:, j])
    if is_impedance(m):  # port axes: s - s_ref and rotvec(C C_ref^T)
        vec("tracking_position", "m", m.tracking_position)
        vec("tracking_angle", "rad", m.tracking_angle)
    return cols


def write_csv(result, outdir: str | Path) -> Path:
    """Write ``outdir/<scenario>-maneuver.csv`` (:func:`maneuver_columns`, a
    header row of names with units, 17 significant digits); returns the path."""
    cols = maneuver_columns(result)
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{result.scenario.name or 'scenario'}-maneuver.csv"
    data = np.column_stack(list(cols.values())) + 0.0  # no "-0" rows
    # through a temporary file and a rename: an interrupted run leaves no partial CSV
    tmp = _paths.temporary_beside(path)
    try:
        np.savetxt(tmp, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
        _paths.commit(tmp, path)
    except BaseException:
        _paths.discard(tmp)
        raise
    return path


def sweep_roundoff(columns: Mapping[str, np.ndarray], scenario: Mapping | None = None) -> list[str]:
    """Sweep outputs that are round-off in every sample: below :data:`ROUNDOFF`
    of their family's scale (impulses: the largest contact or latch impulse;
    torques: the largest torque, or impulse times the port lever arm; energies:
    the largest energy lost; peak loads: impulse over T, times the lever arm)."""

    def top(*names):
        vals = [np.max(np.abs(columns[k])) for k in names if k in columns]
        return float(max(vals)) if vals else 0.0

    L, T = 1.0, 1.0
    if scenario:
        pts = [
            scenario.get("contact", {}).get("main_point"),
            scenario.get("latch", {}).get("main_point"),
            (scenario.get("port") or {}).get("point"),
        ]
        L = max([float(np.linalg.norm(x)) for x in pts if x is not None] + [1e-300])
        T = float(scenario.get("maneuver", {}).get("duration", 1.0))
    imp = top("contact_impulse", "latch_impulse")
    tor = max(top("contact_torque", "latch_torque"), imp * L)
    force = max(top("peak_mechanism_force", "peak_port_force", "peak_control_force"), imp / T)
    moment = max(top("peak_mechanism_torque", "peak_port_moment"), force * L)
    scale = {
        "contact_impulse": imp,
        "latch_impulse": imp,
        "contact_torque": tor,
        "latch_torque": tor,
        "contact_energy_loss": top("contact_energy_loss", "latch_energy_loss"),
        "latch_energy_loss": top("contact_energy_loss", "latch_energy_loss"),
        "contact_normal_impulse": imp,
        "contact_friction_impulse": imp,
        "contact_energy_loss_friction": top("contact_energy_loss", "latch_energy_loss"),
        "peak_mechanism_force": force,
        "peak_mechanism_torque": moment,
        "peak_port_force": force,
        "peak_port_moment": moment,
        "peak_control_force": force,
        "theta_T": math.pi,
    }
    return [k for k, sc in scale.items() if k in columns and is_roundoff(columns[k], sc)]


# --------------------------------------------------------------------------
# the to_dict hook
# --------------------------------------------------------------------------


def meta(result) -> dict[str, Any]:
    """``version``, ``name``, ``scenario`` (the input as a schema dict, or None
    when it holds Python functions), ``units`` and the resolved ``port``."""
    sc = result.scenario
    r_p, C_p = port_frame(sc)
    return {
        "version": VERSION,
        "name": sc.name,
        "scenario": sc.to_dict(),
        "units": "SI (m, kg, s, rad, N); vectors in main axes unless a key says port",
        "port": {"point": r_p.tolist(), "attitude": C_p.tolist()},
    }


def extend(out: dict[str, Any], result) -> dict[str, Any]:
    """Add the port loads, the compliant contact's ``capture`` section,
    ``peaks``, ``limits`` and ``meta`` to a :meth:`SimulationResult.to_dict`
    dict (in place; also returned)."""
    ports = port_loads(result)
    for phase, loads in ports.items():
        if phase in out:
            out[phase].update({k: np.asarray(val).tolist() for k, val in loads.items()})
    capture = getattr(result, "capture", None)
    if capture is not None:
        out["capture"] = capture_report.to_json(capture)
    pk = peaks(result, ports)
    out["peaks"] = pk
    out["limits"] = limits(result, pk)
    out["meta"] = meta(result)
    return out


__all__ = [
    "LOADS",
    "LimitExceeded",
    "PEAKS",
    "at_port",
    "check_limits",
    "clean",
    "column_unit",
    "closed_loop_eigenvalues",
    "exceedance",
    "exceedance_table",
    "extend",
    "is_impedance",
    "is_roundoff",
    "limits",
    "maneuver_columns",
    "margin",
    "meta",
    "parquet_metadata",
    "peaks",
    "port_frame",
    "port_loads",
    "scales",
    "stability_warning",
    "UNSTABLE_EFOLDS",
    "sweep_roundoff",
    "tracking_peaks",
    "wilson",
    "write_csv",
]
