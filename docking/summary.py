"""The human-readable summary table printed by ``docking run``."""

from __future__ import annotations

import numpy as np


def _vec(a) -> str:
    a = np.atleast_1d(np.asarray(a, dtype=float))
    return "[" + ", ".join(f"{x: .6g}" for x in a) + "]"


def _row(label: str, unit: str, value) -> str:
    return f"  {label:<38s} {unit:<10s} {_vec(value) if np.ndim(value) else f'{float(value): .6g}'}"


def _peak(t: np.ndarray, x: np.ndarray) -> tuple[float, float]:
    mag = np.linalg.norm(x.reshape(len(t), -1, 3), axis=-1).max(axis=-1)
    k = int(np.argmax(mag))
    return float(mag[k]), float(t[k])


def summary(result) -> str:
    """Contact, maneuver and latch figures with units (main axes at the instant)."""
    sc = result.scenario
    c = result.contact
    lines = [f"Scenario: {sc.name or '(unnamed)'}"]
    lines += [
        f"Initial contact (impulsive, model {sc.contact.model}), main axes at contact",
        _row("contact impulse on M, I_c", "N s", c.impulse),
        _row("contact torque on M, tau_c", "N m s", c.torque),
        _row("M angular velocity after, Omega0", "rad/s", c.Omega0),
        _row("m angular velocity after, omega0", "rad/s", c.omega0),
        _row("M velocity after, V0", "m/s", c.V0),
        _row("m velocity after, v0", "m/s", c.v0),
        _row("energy dissipated at contact", "J", c.energy_loss),
    ]
    m = result.maneuver
    if m is not None:
        theta_T = m.rotation_vector[-1]
        f_pk, f_t = _peak(m.t, m.mechanism_force)
        n_pk, n_t = _peak(m.t, m.mechanism_torque)
        lines += [
            f"Continuous maneuver, T = {m.t[-1]:.6g} s ({len(m.t)} samples)",
            _row("M rotation vector at T, theta_T", "rad", theta_T),
            _row("M rotation angle at T, |theta_T|", "deg", np.degrees(np.linalg.norm(theta_T))),
            _row("M angular velocity at T-, Omega_T", "rad/s", m.Omega_T),
            _row(f"peak mechanism force on M (t={f_t:.4g} s)", "N", f_pk),
            _row(f"peak mechanism torque on M (t={n_t:.4g} s)", "N m", n_pk),
        ]
        if m.control_force.size:
            c_pk, c_t = _peak(m.t, m.control_force)
            lines.append(_row(f"peak control force (t={c_t:.4g} s)", "N", c_pk))
    la = result.latch
    if la is not None:
        lines += [
            "Latching (impulsive), main axes at T",
            _row("latch impulse on M, I_L", "N s", la.impulse),
            _row("latch torque on M, tau_L", "N m s", la.torque),
            _row("final angular velocity, Omega_T^c", "rad/s", la.OmegaC_T),
            _row("final velocity of M, U_T", "m/s", la.U_T),
            _row("energy dissipated at latch", "J", la.energy_loss),
        ]
    return "\n".join(lines)
