"""The human-readable summary table printed by ``docking run``.

Round-off is shown as round-off: a number below ``report.ROUNDOFF`` (1e-9) of
its phase's natural scale (:func:`docking.io.report.scales`: the contact impulse
for impulses, and so on) prints as 0.  The JSON keeps the raw numbers.
"""

from __future__ import annotations

import numpy as np

from docking.io import capture_report, report


def _vec(a) -> str:
    a = np.atleast_1d(np.asarray(a, dtype=float))
    return "[" + ", ".join(f"{x + 0.0: .6g}" for x in a) + "]"


def _row(label: str, unit: str, value) -> str:
    shown = _vec(value) if np.ndim(value) else f"{float(value) + 0.0: .6g}"
    return f"  {label:<38s} {unit:<10s} {shown}"


def summary(result) -> str:
    """Contact, maneuver and latch figures with units (main axes at the instant),
    then the peak loads and, with [limits], each limit, peak and margin."""
    sc = result.scenario
    c = result.contact
    s = report.scales(result)

    def r(label, unit, value, kind):
        return _row(label, unit, report.clean(value, s[kind]))

    lines = [f"Scenario: {sc.name or '(unnamed)'}"]
    capture = getattr(result, "capture", None)
    if capture is not None:
        lines += capture_report.summary_rows(sc, capture)
    if c is not None:  # None: a compliant contact that escaped
        lines += _contact_rows(result, r, s)
    m = result.maneuver
    if m is not None:
        theta_T = m.rotation_vector[-1]
        lines += [
            # the prescribed mechanism (the paper's) goes unsaid, as it always has
            f"Continuous maneuver, T = {m.t[-1]:.6g} s ({len(m.t)} samples)"
            + ("" if sc.maneuver.mechanism is None else ", mechanism impedance"),
            *_mechanism_rows(sc),
            r("M rotation vector at T, theta_T", "rad", theta_T, "angle"),
            r(
                "M rotation angle at T, |theta_T|",
                "deg",
                np.degrees(np.linalg.norm(theta_T)),
                "angle",
            ),
            r("M angular velocity at T-, Omega_T", "rad/s", m.Omega_T, "rate"),
        ]
    la = result.latch
    if la is not None:
        lines += [
            "Latching (impulsive), main axes at T",
            r("latch impulse on M, I_L", "N s", la.impulse, "latch_impulse"),
            r("latch torque on M, tau_L", "N m s", la.torque, "latch_angular_impulse"),
            r("final angular velocity, Omega_T^c", "rad/s", la.OmegaC_T, "rate"),
            r("final velocity of M, U_T", "m/s", la.U_T, "velocity"),
            r("kinetic energy lost at latch", "J", la.energy_loss, "energy"),
        ]
        if float(la.energy_loss) < -report.ROUNDOFF * s["energy"]:
            lines.append("    (negative: the mechanism adds energy)")
    lines += _loads_table(result, s)
    lines += _tracking_rows(result)
    return "\n".join(lines)


def _mechanism_rows(sc) -> list[str]:
    """The impedance mechanism's stiffness and damping (none for the prescribed one)."""
    mech = sc.maneuver.mechanism
    if mech is None:
        return []
    k, c = np.asarray(mech.stiffness), np.asarray(mech.damping)
    return [
        _row("stiffness K_t, port axes", "N/m", k[:3]),
        _row("stiffness K_r, port axes", "N m/rad", k[3:]),
        _row("damping C_t, port axes", "N s/m", c[:3]),
        _row("damping C_r, port axes", "N m s/rad", c[3:]),
    ]


def _tracking_rows(result) -> list[str]:
    """The impedance mechanism's tracking error: its peaks and what the latch absorbs."""
    tp = report.tracking_peaks(result.maneuver) if result.maneuver is not None else {}
    if not tp:
        return []
    lines = ["Tracking error of the impedance mechanism (m's port from its reference, port axes)"]
    lines.append(f"  {'quantity':<28s} {'unit':<6s} {'value':>12s} {'at t [s]':>9s}")
    for k, p in tp.items():
        unit = report.PEAKS[k][0]
        lines.append(f"  {k:<28s} {unit:<6s} {p['value']:>12.6g} {p['t']:>9.4g}")
    return lines


def _contact_rows(result, r, s) -> list[str]:
    """The impulsive contact: the paper's, an impact, or the compliant
    model's capture at the socket (the torque-free contact there)."""
    sc, c = result.scenario, result.contact
    if sc.contact.model == "compliant":
        title = "Capture at the socket (torque-free impulsive contact), main axes at capture"
    else:
        title = f"Initial contact (impulsive, model {sc.contact.model}), main axes at contact"
    lines = [
        title,
        r("contact impulse on M, I_c", "N s", c.impulse, "contact_impulse"),
        r("contact torque on M, tau_c", "N m s", c.torque, "contact_angular_impulse"),
        r("M angular velocity after, Omega0", "rad/s", c.Omega0, "rate"),
        r("m angular velocity after, omega0", "rad/s", c.omega0, "rate"),
        r("M velocity after, V0", "m/s", c.V0, "velocity"),
        r("m velocity after, v0", "m/s", c.v0, "velocity"),
        r("kinetic energy lost at contact", "J", c.energy_loss, "energy"),
    ]
    if float(c.energy_loss) < -report.ROUNDOFF * s["energy"]:
        lines.append("    (negative: the mechanism adds energy)")
    if getattr(c, "normal_impulse", None) is not None:
        lines += _impact_rows(sc.contact, c, r)
    return lines


def _impact_rows(ct, c, r) -> list[str]:
    """The point impact's own figures (``model = "impact"``)."""
    modes = " -> ".join(c.modes) if len(c.modes) else "none"
    un = float(np.dot(c.separation_velocity, ct.normal) / np.linalg.norm(ct.normal))
    return [
        f"  point impact: restitution e = {ct.restitution:g}, friction mu = {ct.friction:g}, "
        f"normal n = {_vec(np.asarray(ct.normal) / np.linalg.norm(ct.normal))}",
        r("normal impulse on m, P_n", "N s", c.normal_impulse, "contact_impulse"),
        r("friction impulse on M", "N s", c.friction_impulse, "contact_impulse"),
        r("separation velocity, u+", "m/s", c.separation_velocity, "velocity"),
        r("relative velocity after, qdot_c", "m/s", c.relative_velocity, "velocity"),
        r("relative angular velocity after, nu0", "rad/s", c.relative_angular_velocity, "rate"),
        r("energy lost to friction", "J", c.energy_loss_friction, "energy"),
        f"  {'friction modes':<38s} {'-':<10s} {modes}",
        f"  {'separating (u+.n > 0)':<38s} {'-':<10s} "
        f"{'yes' if c.separating else 'no'} (u+.n = {un:.6g} m/s)",
    ]


_KIND = {
    "port_force": "force",
    "port_moment": "moment",
    "mechanism_force": "force",
    "mechanism_torque": "moment",
    "control_force": "force",
    "contact_impulse": "contact_impulse",
    "contact_torque": "contact_angular_impulse",
    "latch_impulse": "latch_impulse",
    "latch_torque": "latch_angular_impulse",
    "contact_force": "force",
}


def _loads_table(result, s) -> list[str]:
    r_p, C_p = report.port_frame(result.scenario)
    pk = report.peaks(result)
    lim = report.limits(result, pk)
    port = f"port at {_vec(r_p)} m"
    if not np.allclose(C_p, np.eye(3)):
        port += ", port axes rotated"
    lines = [f"Peak loads on M (magnitudes; {port})"]
    head = f"  {'load':<18s} {'unit':<6s} {'peak':>12s} {'at t [s]':>9s}"
    if lim:
        head += f" {'limit':>12s} {'margin':>9s}"
    lines.append(head)
    for k, p in pk.items():
        if k not in report.LOADS:  # the tracking peaks: _tracking_rows
            continue
        value = float(report.clean(p["value"], s[_KIND[k]]))
        row = f"  {k:<18s} {report.LOADS[k][0]:<6s} {value:>12.6g} {p['t']:>9.4g}"
        if k in lim:
            # a zero (round-off) peak has no finite margin: say so rather than "inf"
            mg = "(no load)" if value == 0 else f"{lim[k]['margin']:.3g}"
            row += f" {lim[k]['limit']:>12.6g} {mg:>9s}"
            if lim[k]["peak"] > lim[k]["limit"]:
                row += "  EXCEEDED"
        lines.append(row)
    if "contact_force" in pk and result.maneuver is not None:
        lines.append("  (t: contact_force from the start of the run, the others from the capture)")
    return lines
