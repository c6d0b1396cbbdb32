"""Is the control law stable?  The eigenvalues of M's attitude loop under the
scenario's control forces (Eq. 44 in 3-D), linearised about the initial state,
and the warning ``docking check`` and ``docking run`` print for a law that
drives M away."""

from __future__ import annotations

import functools

import numpy as np


@functools.cache
def _loop_jacobian(n_forces: int, bodies: tuple[str, ...] | None = None):
    """(Ω0, p) -> the state matrix A of :func:`closed_loop_eigenvalues`: the
    Jacobian of the maneuver's right-hand side (:func:`docking.phases.maneuver.ode_function`,
    the generated ``maneuver_rates`` with the Eq. (44) forces) in (θ, Ω) at θ = 0,
    for m held at its contact configuration (profiles ``none``) and T = 1."""
    import casadi as ca

    from docking.model.rotations import rotation_vector
    from docking.phases import maneuver, profiles

    held = profiles.motion(
        duration=1.0, rendezvous_point=np.zeros(3), main_point=np.zeros(3), attitude=np.eye(3)
    )
    # the scenario's C(0) is in P: m's forces (bodies) act in its rendezvous axes
    ode = maneuver.ode_function(held, bodies or n_forces, first_integral=False)
    theta, Omega = ca.SX.sym("theta", 3), ca.SX.sym("Omega", 3)
    quat = ca.vertcat(1, theta / 2)  # rotation vector θ + O(θ³): exact to first order
    quat = quat / ca.norm_2(quat)
    P = ca.SX.sym("P", ode.size1_in(2))
    rates = ode(0.0, ca.vertcat(quat, Omega, ca.SX.zeros(3)), P)
    q = ca.SX.sym("q", 4)
    dtheta_dq = ca.Function("dtheta_dq", [q], [ca.jacobian(rotation_vector(q), q)])(quat)
    z = ca.vertcat(theta, Omega)
    J = ca.jacobian(ca.vertcat(dtheta_dq @ rates[0:4], rates[4:7]), z)
    # θ's own drift at the operating point (θ̇ = Ω0, not an equilibrium) is not
    # a mode of the control loop: the attitude block keeps only θ̇ = Ω.
    A = ca.vertcat(ca.horzcat(ca.SX.zeros(3, 3), J[0:3, 3:6]), J[3:6, :])
    at = ca.substitute(A, theta, ca.SX.zeros(3))
    return ca.Function("closed_loop", [Omega, P], [at], ["Omega0", "P"], ["A"])


def closed_loop_eigenvalues(scenario, Omega0=None) -> np.ndarray:
    """Eigenvalues [1/s] of M's attitude loop under the scenario's control
    forces (Eq. 44 in 3-D), linearised about the initial state.

    Model: m held at its contact configuration (both vehicles one rigid body
    about the CMC), state (θ, Ω) with θ̇ = Ω and Ω̇ from Eq. (16) with the
    Eq. (44) forces: the Jacobian of the maneuver's own right-hand side
    (:func:`docking.phases.maneuver.ode_function`), taken at θ = 0, Ω = Ω0
    (``Omega0``, default the contact's).  A positive real part means the law
    drives M away: usually a sign error in ``k_attitude``/``k_rate``.  Empty
    without control forces."""
    from docking.phases import forces, maneuver, profiles

    mv = scenario.maneuver
    if mv is None or callable(mv.forces) or not mv.forces:
        return np.zeros(0, dtype=complex)
    if Omega0 is None:
        Omega0 = np.asarray(scenario.solve_contact().Omega0, dtype=float)
    held = profiles.motion(
        duration=1.0,
        rendezvous_point=scenario.contact.rendezvous_point,
        main_point=scenario.contact.main_point,
        attitude=scenario.rendezvous.attitude,
    )
    P = maneuver.parameter_vector(
        M=float(scenario.main.mass),
        I=np.ravel(scenario.main.inertia),
        m=float(scenario.rendezvous.mass),
        i=np.ravel(scenario.rendezvous.inertia),
        g=np.zeros(3),
        T=1.0,
        vs=1.0,
        VC0=np.zeros(3),
        H0c=np.zeros(3),
        motion=held.params,
        forces=forces.params(mv.forces),
    )
    A = _loop_jacobian(len(mv.forces), forces.bodies(mv.forces))(np.asarray(Omega0, dtype=float), P)
    return np.linalg.eigvals(np.asarray(A, dtype=float))


#: Growth, in e-folds over the maneuver (max Re(lambda) T), above which the loop is
#: called unstable.  A correctly signed law has eigenvalues near zero whose real
#: part is round-off or a slow drift (1e-5 e-folds): not a growth that matters.
UNSTABLE_EFOLDS = 0.1


def stability_warning(scenario) -> str | None:
    """A one-line warning when :func:`closed_loop_eigenvalues` has one whose
    growth over the maneuver, Re(lambda) T, exceeds :data:`UNSTABLE_EFOLDS`
    (0.1 e-fold, a 10.5 % growth), else None."""
    eig = closed_loop_eigenvalues(scenario)
    if eig.size == 0:
        return None
    k = int(np.argmax(eig.real))
    lam = eig[k]
    if lam.real * scenario.maneuver.duration <= UNSTABLE_EFOLDS:
        return None
    text = f"{lam.real:.4g}" + (
        f" {'+' if lam.imag >= 0 else '-'} {abs(lam.imag):.4g}j" if abs(lam.imag) > 1e-12 else ""
    )
    return (
        f"the control law is unstable about the initial state: eigenvalue {text} 1/s "
        f"(grows e-fold every {1 / lam.real:.3g} s, {scenario.maneuver.duration * lam.real:.3g} "
        "e-folds over the maneuver); check the signs of k_attitude and k_rate (Eq. 44)"
    )
