"""Sweep records from the phases' outputs: the reductions of a batch of cases
(rows) to the record columns, the same for the engine's outputs
(:func:`docking.studies.sweep.run_chunk`) and for one
:class:`~docking.phases.simulate.SimulationResult` (:func:`records`).

Norms, θ_T, and the peak mechanism, port and control loads over the
maneuver's samples; the loads at the port are :func:`docking.io.report.at_port`,
the one port transform.  Every reduction sums in a fixed order, so a case's
record has the same bits in any batch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from docking.io import report
from docking.model.validate import InputError

_AXES = "xyz"


def maneuver_columns(
    rec: dict, rotation_vector_T, mechanism_force, mechanism_torque, control_force, port
) -> None:
    """θ_T from the rotation vectors at T (n, 3), and the peak mechanism, port
    and control loads from (n, samples, 3) arrays, control_force (n, samples,
    forces, 3) or None (no control forces: no column) and port = (r_p, C_p),
    r_p (3,) or per case (n, 3) (:func:`docking.io.report.port_frame`).

    Peaks are √(max |x|²): √ is monotonic and correctly rounded, so the same
    bits as max √|x|² (``np.linalg.norm``'s sum) with one root per case."""
    n = rotation_vector_T.shape[0]
    rec["theta_T"] = np.linalg.norm(rotation_vector_T, axis=1)
    f, m = mechanism_force, mechanism_torque
    rec["peak_mechanism_force"] = peak(f, 1)
    rec["peak_mechanism_torque"] = peak(m, 1)
    r_p, C_p = port
    # The peaks are norms: main port axes need no rotation (report.at_port's None).
    axes = None if np.array_equal(C_p, _IDENTITY) else C_p
    f_p, n_p = report.at_port(np.broadcast_to(r_p, (n, 3))[:, None, :], axes, f, m)
    rec["peak_port_force"] = peak(f_p, 1)
    rec["peak_port_moment"] = peak(n_p, 1)
    if control_force is not None:
        rec["peak_control_force"] = peak(control_force, (1, 2))


_IDENTITY = np.eye(3)


def peak(x: np.ndarray, over) -> np.ndarray:
    """max over the axes ``over`` of |x| (rows x (..., 3))."""
    return largest(x[..., 0], x[..., 1], x[..., 2], over)


def largest(x0, x1, x2, over) -> np.ndarray:
    """max over the axes ``over`` of |(x0, x1, x2)|.

    |x|² is summed left to right as ``np.linalg.norm`` sums three squares (its
    reduction over an axis of length 3), term by term: the same bits, faster."""
    return np.sqrt((x0 * x0 + x1 * x1 + x2 * x2).max(axis=over))


def latch_columns(rec: dict, lt: Mapping[str, np.ndarray]) -> None:
    n = lt["impulse"].shape[0]
    vector_columns(rec, "latch_impulse", lt["impulse"])
    vector_columns(rec, "latch_torque", lt["torque"])
    rec["latch_energy_loss"] = np.asarray(lt["energy_loss"]).reshape(n)
    vector_columns(rec, "final_rate", lt["OmegaC_T"])


def records(result) -> dict[str, np.ndarray]:
    """The record columns (one row) of a :class:`~docking.phases.simulate.SimulationResult`,
    by the same reductions :func:`docking.studies.sweep.run_chunk` applies to the
    engine's outputs.  A compliant contact adds :func:`capture_columns`, and an
    escape (no socket contact, maneuver or latch) leaves those phases' columns out
    (:func:`capture_records` fills them with NaN)."""
    rec: dict[str, np.ndarray] = {}
    capture = getattr(result, "capture", None)
    if capture is not None:
        capture_columns(rec, capture)
    c = result.contact
    if c is None:
        return rec
    vector_columns(rec, "contact_impulse", np.asarray(c.impulse)[None, :])
    vector_columns(rec, "contact_torque", np.asarray(c.torque)[None, :])
    rec["contact_energy_loss"] = np.asarray(c.energy_loss).reshape(1)
    if result.maneuver is not None:
        m = result.maneuver
        maneuver_columns(
            rec,
            m.rotation_vector[None, -1],
            m.mechanism_force[None],
            m.mechanism_torque[None],
            control_forces(m),
            report.port_frame(result.scenario),
        )
    if result.latch is not None:
        la = result.latch
        latch_columns(
            rec,
            {
                "impulse": np.asarray(la.impulse)[None, :],
                "torque": np.asarray(la.torque)[None, :],
                "energy_loss": np.asarray(la.energy_loss).reshape(1),
                "OmegaC_T": np.asarray(la.OmegaC_T)[None, :],
            },
        )
    return rec


def capture_columns(rec: dict, capture) -> None:
    """A compliant contact's record columns (one row): ``captured`` (1.0 or 0.0),
    ``t_capture`` [s] (NaN for an escape), ``bumps`` (episodes) and
    ``peak_contact_force`` [N]."""
    rec["captured"] = np.array([1.0 if capture.captured else 0.0])
    rec["t_capture"] = np.array([float(capture.t_capture) if capture.captured else math.nan])
    rec["bumps"] = np.array([float(capture.bumps)])
    rec["peak_contact_force"] = np.array([float(capture.peak_contact_force)])


def record_names(scenario) -> list[str]:
    """The record columns of a compliant scenario's run that captures, in
    :func:`records`'s order (an escape has only the first four)."""
    names = ["captured", "t_capture", "bumps", "peak_contact_force"]
    xyz = [f".{a}" for a in _AXES]
    names += [f"contact_impulse{a}" for a in ("", *xyz)]
    names += [f"contact_torque{a}" for a in ("", *xyz)]
    names.append("contact_energy_loss")
    mv = scenario.maneuver
    if mv is not None:
        names += [
            "theta_T",
            "peak_mechanism_force",
            "peak_mechanism_torque",
            "peak_port_force",
            "peak_port_moment",
        ]
        if not callable(mv.forces) and len(mv.forces):
            names.append("peak_control_force")
    if scenario.latch is not None:
        names += [f"latch_impulse{a}" for a in ("", *xyz)]
        names += [f"latch_torque{a}" for a in ("", *xyz)]
        names.append("latch_energy_loss")
        names += [f"final_rate{a}" for a in ("", *xyz)]
    return names


def capture_records(scenarios, names: list[str]) -> dict[str, np.ndarray]:
    """The output columns of compliant cases, one :func:`docking.simulate` each
    (the compliant contact has no batch engine): ``names`` (:func:`record_names`),
    NaN where a case escaped and so has no later phase."""
    from docking.phases.simulate import simulate  # local: simulate imports the io layer

    rows = [records(simulate(sc)) for sc in scenarios]
    return {
        k: np.array([float(r[k][0]) if k in r else math.nan for r in rows], dtype=float)
        for k in names
    }


def capture_chunk(scenario: dict, name: str, values: Mapping, index: np.ndarray) -> dict:
    """The output columns of the compliant cases ``index`` of a sweep: the nominal
    scenario dict with each case's dispersed ``values`` ({key: (n, ...)}), run
    one by one (:func:`capture_records`)."""
    import json

    from docking.io.scenario import Scenario  # local: the io layer imports the studies' names

    base = json.dumps(scenario)
    cases = []
    for j, k in enumerate(index):
        d = json.loads(base)
        for key, val in values.items():
            section, field_ = key.split(".", 1)
            d.setdefault(section, {})[field_] = np.asarray(val[j]).tolist()
        try:
            cases.append(Scenario.from_dict(d, name=f"{name}#{int(k)}"))
        except InputError as exc:
            raise InputError("dispersions", f"sample {int(k)}: {exc}") from exc
    return capture_records(cases, record_names(cases[0]) if cases else [])


def control_forces(m) -> np.ndarray | None:
    """A ManeuverResult's control forces as (1, samples, forces, 3) (None without any)."""
    cf = np.asarray(m.control_force, dtype=float)
    return cf[None] if cf.ndim == 3 and cf.shape[1] else None


def vector_columns(rec: dict, name: str, a: np.ndarray) -> None:
    rec[name] = np.linalg.norm(a, axis=1)
    for j in range(3):
        rec[f"{name}.{_AXES[j]}"] = np.ascontiguousarray(a[:, j])


def finite(d: dict, phase: str, index: np.ndarray) -> None:
    for key, a in d.items():
        if math.isfinite(a.sum()):  # a finite sum has finite terms
            continue
        ok = np.all(np.isfinite(a), axis=1)
        if not np.all(ok):
            raise InputError(
                "dispersions",
                f"sample {int(index[np.flatnonzero(~ok)[0]])}: the {phase} phase "
                f"produced non-finite {key!r} (numerically degenerate case)",
            )


__all__ = [
    "capture_chunk",
    "capture_columns",
    "capture_records",
    "control_forces",
    "finite",
    "largest",
    "latch_columns",
    "maneuver_columns",
    "peak",
    "record_names",
    "records",
    "vector_columns",
]
