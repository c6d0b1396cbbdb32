"""Initial contact (impulsive): the public ``contact`` function.

Evaluates the generated closed forms of Eqs. (1)-(10) (``prescribed``), of
the appendix (``torque-free``, zero contact torque), or the physical point
impact (``impact``: Stronge's energetic restitution with Coulomb friction,
:mod:`docking.phases.impact`).  All vectors are in main axes at the instant
of contact.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from docking.engine import api as engine
from docking.model import validate as v
from docking.model.results import ContactResult
from docking.model.vehicle import Vehicle
from docking.phases import impact as _impact

Model = Literal["prescribed", "torque-free", "impact"]
_FUNCTIONS = {"prescribed": "contact_prescribed", "torque-free": "contact_torque_free"}
_MODELS = (*_FUNCTIONS, "impact")


def contact(
    main: Vehicle,
    rendezvous: Vehicle,
    *,
    main_point: ArrayLike,
    rendezvous_point: ArrayLike,
    relative_velocity: ArrayLike | None = None,
    relative_angular_velocity: ArrayLike | None = None,
    model: Model = "prescribed",
    normal: ArrayLike | None = None,
    restitution: ArrayLike | None = None,
    friction: ArrayLike | None = None,
) -> ContactResult:
    """Solve the initial-contact phase.

    Parameters
    ----------
    main, rendezvous : the vehicles M and m before contact.
    main_point : contact point C_M from M's mass centre, main axes [m]
        (so P = -main_point).
    rendezvous_point : contact point C_m from m's mass centre, rendezvous axes
        [m] (so p = -C rendezvous_point).
    relative_velocity : q̇_c, velocity of C_m relative to C_M just after
        contact, main axes [m/s], Eq. (3).  Required for ``prescribed`` and
        ``torque-free``; not allowed for ``impact`` (an output there).
    relative_angular_velocity : ν0 = ω0 - Ω0, main axes [rad/s], Eq. (4).
        Required for ``prescribed``; not allowed for ``torque-free`` or
        ``impact``, where it is an output (``omega0 - Omega0``).
    model : ``"prescribed"`` (Eqs. 1-10), ``"torque-free"`` (appendix) or
        ``"impact"`` (restitution and friction decide the outcome).
    normal : ``impact`` only: the contact normal n in main axes, pointing from
        M into m (normalised here; zero is refused).
    restitution : ``impact`` only: Stronge's energetic coefficient e in
        [0, 1], e² = -(work of the normal impulse in restitution)/(in compression).
    friction : ``impact`` only: the Coulomb coefficient mu >= 0; ``inf`` for
        a rough contact that never slips.

    Every argument may carry one leading batch axis N.

    Returns
    -------
    ContactResult
        All vectors in **main axes at the instant of contact** (the inertial
        reference), shape (3,) or (N, 3):

        - ``V0``, ``v0`` [m/s]: mass-centre velocities of M and m just after contact;
        - ``Omega0``, ``omega0`` [rad/s]: angular velocities Ω0, ω0 just after;
        - ``impulse`` [N s]: the contact impulse I_c **on M**, Eq. (9) (on m: -I_c);
        - ``torque`` [N m s]: the concentrated contact torque τ_c on M, Eq. (10)
          (zero for ``torque-free``);
        - ``energy_loss`` [J]: kinetic energy before minus after (negative when
          the mechanism adds energy); a float, or (N,) for a batch;
        - ``H0c`` [kg m²/s]: system angular momentum about the CMC.

        ``impact`` adds ``normal_impulse`` P_n = Pi.n [N s], ``friction_impulse``
        (the tangential part of the impulse on M) [N s],
        ``separation_velocity`` u⁺ and ``relative_velocity`` q̇_c (the same
        vector: the contact points' relative velocity after impact) [m/s],
        ``relative_angular_velocity`` ν0 [rad/s], ``energy_loss_friction``
        [J], ``modes`` (the mode sequence: "slip", "stick", "reversal") and
        ``separating`` (u⁺.n > 0).  ``torque`` is zero: a point impact.

    Raises
    ------
    InputError
        Naming the argument (and, in a batch, the first failing sample).
    """
    if not isinstance(model, str) or model not in _MODELS:
        raise v.InputError(
            "model", f"must be 'prescribed', 'torque-free' or 'impact', got {v.short(model)}"
        )
    if model != "impact":
        for name, value in (
            ("normal", normal),
            ("restitution", restitution),
            ("friction", friction),
        ):
            if value is not None:
                raise v.InputError(name, f"only the 'impact' model takes it (model={model!r})")
        if relative_velocity is None:
            raise v.InputError("relative_velocity", f"required by the {model} model")
    if not isinstance(main, Vehicle):
        raise v.InputError("main", f"expected a Vehicle, got {type(main).__name__}")
    if not isinstance(rendezvous, Vehicle):
        raise v.InputError("rendezvous", f"expected a Vehicle, got {type(rendezvous).__name__}")
    if np.any(np.abs(main.attitude - np.eye(3)) > v.ROTATION_TOL):
        bad = np.abs(main.attitude - np.eye(3)).reshape(-1, 9).max(axis=1) > v.ROTATION_TOL
        where = f"batch sample {int(np.argmax(bad))}: " if main.attitude.ndim == 3 else ""
        raise v.InputError(
            "main.attitude",
            f"{where}main axes are the reference frame; the main vehicle's attitude "
            "must be the identity (give the rendezvous vehicle's attitude relative to M)",
        )
    if model == "impact":
        return _impact_contact(
            main,
            rendezvous,
            main_point,
            rendezvous_point,
            relative_velocity,
            relative_angular_velocity,
            normal,
            restitution,
            friction,
        )
    args = {
        **_args(main, rendezvous),
        # shapes now; NaN and inf after the solve (see below), which reads them anyway
        "main_point": v.vector(main_point, "main_point", finite=False),
        "rendezvous_point": v.vector(rendezvous_point, "rendezvous_point", finite=False),
        "qdot_c": v.vector(relative_velocity, "relative_velocity", finite=False),
    }
    extra = [
        ("main_point", args["main_point"], 1),
        ("rendezvous_point", args["rendezvous_point"], 1),
        ("relative_velocity", args["qdot_c"], 1),
    ]
    if model == "prescribed":
        if relative_angular_velocity is None:
            raise v.InputError(
                "relative_angular_velocity",
                "required by the prescribed model (pass [0, 0, 0] for no relative rotation)",
            )
        args["nu0"] = v.vector(relative_angular_velocity, "relative_angular_velocity", finite=False)
        extra.append(("relative_angular_velocity", args["nu0"], 1))
    elif relative_angular_velocity is not None:
        raise v.InputError(
            "relative_angular_velocity",
            "not allowed with model='torque-free': the relative rate follows from zero contact "
            "torque (it is omega0 - Omega0 of the result)",
        )
    fields_ = [*main.batch_fields(), *rendezvous.batch_fields(), *extra]
    batch = v.batch_size(fields_)
    out, finite = engine.closed_form_checked(_FUNCTIONS[model], args, batch)
    if not finite:
        # The compiled kernel tests every input and output of every case as it
        # goes (one pass over memory); only when it flags one, or without it,
        # are the arguments checked for NaN and inf here, naming the first bad
        # case, before the results themselves.
        for name, a, nd in extra:
            v.indexed(v.vector, a, name, nd)
        v.check_finite("contact", out, fields_, batch)
    if batch is None:  # one case: a plain float, not a 0-d array
        out["energy_loss"] = float(np.asarray(out["energy_loss"]).reshape(()))
    return ContactResult(**out)


def _impact_contact(
    main, rendezvous, main_point, rendezvous_point, qdot_c, nu0, normal, e, mu
) -> ContactResult:
    """``contact(model="impact")``: the checks, then the closed form when every
    case is frictionless (mu = 0) or rough (mu = inf), else the integration in
    normal-impulse space; a mixed batch goes through each path for its cases.

    A long batch on one closed form reads its inputs once more than the
    kernel itself does: the compiled kernel tests every input and output for
    NaN and inf as it goes, a zero normal gives NaN there (n/|n|), and its
    normal impulse is positive exactly when the points approach (mu = 0) or
    still approach once the slip is stopped (mu = inf, u_n1 < 0); the checks
    that name the field and the case run only when one of these fails."""
    for name, value in (("relative_velocity", qdot_c), ("relative_angular_velocity", nu0)):
        if value is not None:
            raise v.InputError(
                name, "not allowed with model='impact': it is an output of the impact"
            )
    for name, value in (("normal", normal), ("restitution", e), ("friction", mu)):
        if value is None:
            raise v.InputError(name, "required by the impact model")
    args = _args(main, rendezvous)
    # shapes now; NaN and inf by the kernel or after (see _impact_inputs_finite)
    args["main_point"] = v.vector(main_point, "main_point", finite=False)
    args["rendezvous_point"] = v.vector(rendezvous_point, "rendezvous_point", finite=False)
    n = v.vector(normal, "normal", finite=False)
    e = v.real_array(e, "restitution")
    mu = v.real_array(mu, "friction")
    for name, a in (("restitution", e), ("friction", mu)):
        if a.ndim > 1:
            raise v.InputError(name, f"expected a number or one per case, got shape {a.shape}")
    fields_ = [
        *main.batch_fields(),
        *rendezvous.batch_fields(),
        ("main_point", args["main_point"], 1),
        ("rendezvous_point", args["rendezvous_point"], 1),
        ("normal", n, 1),
        ("restitution", e, 0),
        ("friction", mu, 0),
    ]
    batch = v.batch_size(fields_)
    rows = 1 if batch is None else batch
    # (NaN fails both comparisons: the detailed checks then name it)
    mu_lo, mu_hi = (mu.min(), mu.max()) if mu.size else (np.nan, np.nan)
    if not (e.size and mu.size and e.min() >= 0 and e.max() <= 1 and mu_lo >= 0):
        _inputs_finite(args)
        _check_normal(n)
        _check_coefficients(e, mu)
    if mu.size:  # mu >= 0 and not NaN here: its range says which path
        frictionless, rough = bool(mu_hi == 0), bool(mu_lo == np.inf)
    else:
        frictionless = not mu.any()
        rough = not frictionless and bool(np.all(mu == np.inf))
    closed = "frictionless" if frictionless else "sticking" if rough else None
    if closed is not None and batch is not None and batch >= engine.CLOSED_FORM_BLOCK:
        fast, done = _closed_batch(closed, args, n, e, batch)
        if fast is not None:
            return fast
    else:
        done = None
    _inputs_finite(args)
    _check_normal(n)
    mu_all = np.broadcast_to(mu, (rows,))
    if not frictionless:
        # the approach velocity (and K, for a rough contact) for the checks; the
        # frictionless closed form says whether the points approach itself:
        # P_n = -(1 + e) u.n / n.K n > 0 exactly when u.n < 0.  A batch with
        # general cases runs compiled C anyway (contact_impact): the collision
        # matrix's lane kernel then serves from _SMALL_KERNEL_BATCH cases on.
        general_any = bool(np.any((mu_all > 0) & (mu_all < np.inf)))
        col, _ = engine.closed_form_checked(
            "impact_collision",
            args,
            batch,
            min_batch=_SMALL_KERNEL_BATCH if general_any else engine.CLOSED_FORM_BLOCK,
        )
        _check_approach(col["u_minus"], n, batch)
        if np.any(mu == np.inf):
            _check_rough(col["K"], col["u_minus"], n, mu, batch)
    args["normal"], args["restitution"] = n, e
    groups = {
        "frictionless": mu_all == 0,
        "sticking": mu_all == np.inf,
    }
    general = ~(groups["frictionless"] | groups["sticking"])
    out: dict[str, np.ndarray] = {}
    codes = np.zeros((rows, 3))
    certified = True  # every output known finite (the compiled kernels test as they go)
    for path, mask in (*groups.items(), ("general", general)):
        if not mask.any():
            continue
        sub = args if mask.all() else _take(args, mask, batch)
        sub_batch = batch if mask.all() else int(mask.sum())
        if path == "general":
            sub = {**sub, "friction": mu_all[mask] if batch is not None else mu_all[0]}
            res = _impact.general(sub, sub_batch)
            certified = False
            codes[mask] = np.asarray(res.pop("mode_codes")).reshape(-1, 3)
        else:
            if done is not None and mask.all():  # evaluated already (not certified there)
                res, finite = done, False
            else:
                res, finite = engine.closed_form_checked(_impact.CLOSED_FORMS[path], sub, sub_batch)
            certified = certified and finite
            codes[mask, 0] = 1.0 if path == "frictionless" else 2.0
        for name in _impact.OUTPUTS:
            val = np.asarray(res[name], dtype=float)
            if mask.all():
                out[name] = val
                continue
            if name not in out:
                out[name] = np.empty((rows, *val.shape[1:]))
            out[name][mask] = val
    stuck = ~np.isfinite(out["normal_impulse"])
    if np.any(stuck):
        k = int(np.flatnonzero(np.atleast_1d(stuck))[0])
        where = f"batch sample {k}: " if batch is not None else ""
        raise v.InputError(
            "friction",
            f"{where}the impact does not end: the normal velocity does not return to zero "
            "(the contact jams under this friction)",
        )
    if frictionless and not np.all(out["normal_impulse"] > 0):
        # u.n >= 0 somewhere (or a NaN): the approach velocity says which
        col, _ = engine.closed_form_checked("impact_collision", args, batch)
        _check_approach(col["u_minus"], n, batch)
    if not certified:
        v.check_finite("contact", out, fields_, batch)
    separating = _separation_rate(out["separation_velocity"], n) > 0
    if batch is None:
        for name in ("energy_loss", "normal_impulse", "energy_loss_friction"):
            out[name] = float(np.asarray(out[name]).reshape(()))
        return ContactResult(**out, modes=_impact.mode_names(codes[0]), separating=bool(separating))
    if not general.any():  # a closed form: one mode sequence for every case
        first = (
            "slip"
            if groups["frictionless"].all()
            else "stick"
            if groups["sticking"].all()
            else None
        )
        if first is not None:
            return ContactResult(**out, modes=[(first,)] * rows, separating=separating)
    # one tuple per case, built once per distinct mode sequence
    keys = codes.astype(np.int64) @ np.array([16, 4, 1])
    distinct, where = np.unique(keys, return_inverse=True)
    names = [_impact.mode_names(((k >> 4) & 3, (k >> 2) & 3, k & 3)) for k in distinct]
    modes = [names[0]] * rows if len(names) == 1 else list(map(names.__getitem__, where.tolist()))
    return ContactResult(**out, modes=modes, separating=separating)


def _closed_batch(path, args, n, e, batch) -> tuple[ContactResult | None, dict]:
    """A long batch wholly on one closed form, through its compiled kernel:
    the result, and the closed form's outputs.  The result is None when it is
    not certain (no kernel, a non-finite value, a case that does not
    approach): the caller then takes the general route, whose checks name the
    field and the case, with these outputs (the same evaluation)."""
    kernel_args = {**args, "normal": n, "restitution": e}
    name = _impact.CLOSED_FORMS[path]
    out, finite = engine.closed_form_checked(
        name, kernel_args, batch, extras=_impact.LANE_EXTRAS[name]
    )
    # finite: every input and output finite, so n != 0 (n/|n| would be NaN);
    # P_n > 0: the points approach (mu = 0: P_n = -(1 + e) u.n / n.K n) or
    # still do once the slip is stopped (mu = inf: P_n = -(1 + e) u_n1 k_s)
    if not finite or not np.all(out["normal_impulse"] > 0):
        return None, out
    # u.n < 0 itself: a sticking impact's P_n does not say it (u_n1 < 0 may
    # follow from a slip, stopped at once, that turns separating points inwards)
    if path == "sticking" and not np.all(out["approach_velocity"] < 0):
        return None, out
    # u+.n from the kernel (the same operations as _separation_rate)
    rate = out.get("separation_rate")
    if rate is None:
        rate = _separation_rate(out["separation_velocity"], n)
    separating = rate > 0
    first = "slip" if path == "frictionless" else "stick"
    result = ContactResult(
        **{name: out[name] for name in _impact.OUTPUTS},
        modes=[(first,)] * batch,
        separating=separating,
    )
    return result, out


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of (..., 3) arrays (a broadcast one case included),
    in one pass and without temporaries."""
    return np.einsum("...k,...k->...", a, b)


def _separation_rate(u_plus: np.ndarray, n: np.ndarray) -> np.ndarray:
    """u+ . n of every case (n as given, one case or one per case), the three
    products summed in order, one column at a time: the same numbers for a
    batch of any length (einsum's loop over three-element rows costs about
    twice as much at 10^5 cases)."""
    u_plus, n = np.asarray(u_plus), np.asarray(n)
    n = np.broadcast_to(n, u_plus.shape)
    if u_plus.ndim == 1:  # one case
        return u_plus[0] * n[0] + u_plus[1] * n[1] + u_plus[2] * n[2]
    out = np.multiply(u_plus[..., 0], n[..., 0])
    tmp = np.multiply(u_plus[..., 1], n[..., 1])
    out += tmp
    np.multiply(u_plus[..., 2], n[..., 2], out=tmp)
    out += tmp
    return out


def _check_normal(n) -> None:
    """The normal: finite (named, with the first bad case) and not zero."""
    n = v.indexed(v.vector, n, "normal", 1)
    size2 = _dot(n, n)
    if not np.all(size2 > 0):
        where = f"batch sample {int(np.argmin(size2))}: " if n.ndim == 2 else ""
        raise v.InputError("normal", f"{where}must not be zero (it is the contact normal)")


def _inputs_finite(args) -> None:
    """The contact points finite, named with the first bad case."""
    for name in ("main_point", "rendezvous_point"):
        v.indexed(v.vector, args[name], name, 1)


def _check_coefficients(e, mu) -> None:
    """e in [0, 1] and mu >= 0 (inf: a rough contact), naming the first bad case."""
    for name, a, lo, hi in (("restitution", e, 0.0, 1.0), ("friction", mu, 0.0, np.inf)):
        bad = np.isnan(a) | (a < lo) | (a > hi) | ((a == np.inf) & (hi < np.inf))
        if name == "restitution":
            bad |= ~np.isfinite(a)
        if np.any(bad):
            k = int(np.flatnonzero(np.atleast_1d(bad))[0])
            where = f"batch sample {k}: " if a.ndim == 1 else ""
            span = "[0, 1]" if name == "restitution" else ">= 0 (inf: no slip)"
            raise v.InputError(name, f"{where}must be in {span}, got {np.atleast_1d(a)[k]}")


def _check_approach(u_minus, n, batch) -> None:
    """An impact needs the contact points to approach along n: u.n < 0."""
    approach = np.einsum("...k,...k->...", u_minus, n) / np.sqrt(np.einsum("...k,...k->...", n, n))
    if np.all(approach < 0):
        return
    k = int(np.flatnonzero(~(np.atleast_1d(approach) < 0))[0])
    where = f"batch sample {k}: " if batch is not None else ""
    raise v.InputError(
        "normal",
        f"{where}the contact points separate (u.n = {np.atleast_1d(approach)[k]:.6g} m/s "
        ">= 0): an impact needs them to approach along the normal",
    )


def _check_rough(K, u_minus, n, mu, batch) -> None:
    """friction = inf: the tangential velocity is removed at once, with no
    normal work, leaving u_n1 = n.K^-1 u^- / n.K^-1 n along n; the sticking
    closed form needs the points still approaching then (u_n1 < 0)."""
    K = np.asarray(K).reshape(-1, 3, 3)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    Kinv_n = np.linalg.solve(K, np.broadcast_to(n, (K.shape[0], 3))[..., None])[..., 0]
    u1 = np.einsum("...k,...k->...", Kinv_n, u_minus.reshape(-1, 3)) / np.einsum(
        "...k,...k->...", Kinv_n, np.broadcast_to(n, Kinv_n.shape)
    )
    bad = (u1 >= 0) & (np.broadcast_to(mu, u1.shape) == np.inf)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        where = f"batch sample {k}: " if batch is not None else ""
        raise v.InputError(
            "friction",
            f"{where}with friction = inf the slip is stopped at once, and that already "
            f"separates the contact points (u.n = {u1[k]:.6g} m/s after it): there is no "
            "sticking impact; give a finite friction coefficient",
        )


def _args(main: Vehicle, rendezvous: Vehicle) -> dict[str, np.ndarray]:
    """The vehicles' ports of the generated contact functions."""
    return {
        "M": main.mass,
        "I": main.inertia,
        "U0": main.velocity,
        "Lambda0": main.angular_velocity,
        "m": rendezvous.mass,
        "i": rendezvous.inertia,
        "C": rendezvous.attitude,
        "u0": rendezvous.velocity,
        "lambda0": rendezvous.angular_velocity,
    }


def _take(args: dict[str, np.ndarray], mask: np.ndarray, batch: int | None) -> dict:
    """The cases ``mask`` of a batch's arguments (a broadcast argument as it is)."""
    out = {}
    for name, a in args.items():
        a = np.asarray(a)
        batched = (
            batch is not None
            and a.ndim >= 1
            and a.shape[0] == batch
            and (a.ndim == _PER_CASE_NDIM.get(name, 1) + 1)
        )
        out[name] = a[mask] if batched else a
    return out


#: The shortest batch whose collision-matrix checks run through the lane kernel
#: when the batch has general (frictional) cases: a kernel call costs
#: microseconds, the VM's about 4 us per case.
_SMALL_KERNEL_BATCH = 32

_PER_CASE_NDIM = {"M": 0, "m": 0, "I": 2, "i": 2, "C": 2, "restitution": 0, "friction": 0}
