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
    engine's outputs."""
    rec: dict[str, np.ndarray] = {}
    c = result.contact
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
    "control_forces",
    "finite",
    "largest",
    "latch_columns",
    "maneuver_columns",
    "peak",
    "records",
    "vector_columns",
]
