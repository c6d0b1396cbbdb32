"""The apparent restitution of the clipped Kelvin-Voigt contact, and its inverse.

A compliant contact (issue 22) pushes with F_n = max(0, k delta + c delta_dot).
For one impact reduced to its normal direction (effective mass
m_eff = 1/(n^T K n), K the collision matrix at the contact point, Eq. (I.5)),
the bodies separate when k delta + c delta_dot returns to zero, and the ratio
of the separation speed to the approach speed is the apparent coefficient of
restitution

    e(zeta) = exp(-2 zeta G(zeta)),   zeta = c / (2 sqrt(k m_eff)),

G = arccos(zeta)/sqrt(1 - zeta^2), 1, arccosh(zeta)/sqrt(zeta^2 - 1) (under-,
critically, over-damped); the contact lasts t_s = 2 G(zeta)/omega_n,
omega_n = sqrt(k/m_eff).  Both are derived in closed form in
derive/compliant_restitution.py and emitted as the CasADi functions
``compliant_restitution`` (e and de/dzeta) and ``compliant_contact_duration``.
e decreases strictly from e(0) = 1 to 0 as zeta -> oo (proven there), so a
given e in (0, 1] has one damping ratio: :func:`damping_ratio_from_restitution`
finds it by safeguarded Newton steps on log e.  A scenario's ``restitution = e``
gives c = 2 zeta(e) sqrt(k m_eff), m_eff at each episode's onset.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from docking.engine import loader as _loader
from docking.model.validate import InputError

#: e at critical damping (zeta = 1): exp(-2).
E_CRITICAL = float(np.exp(-2.0))
#: Newton steps allowed before the solver gives up (each safeguarded by bisection;
#: from the starting points below it takes about 6).
MAX_STEPS = 200


@functools.cache
def _function(name: str) -> ca.Function:
    return _loader.load(name).function


@functools.lru_cache(maxsize=8)
def _mapped(name: str, n: int) -> ca.Function:
    return _function(name).map(n)


def _call(name: str, *columns: np.ndarray) -> list[np.ndarray]:
    """The generated function ``name`` on equal-length 1-D arrays, one per input."""
    n = columns[0].size
    if n == 0:
        return [np.empty(0) for _ in range(_function(name).n_out())]
    fun = _function(name) if n == 1 else _mapped(name, n)
    out = fun(*(c.reshape(1, n) for c in columns))
    out = out if isinstance(out, (list, tuple)) else [out]
    return [np.asarray(o, dtype=float).reshape(n) for o in out]


def _real_array(value: ArrayLike, field: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, f"must be a number or an array of numbers; got {value!r}") from None
    if np.asarray(value).dtype.kind not in "iuf":
        raise InputError(field, f"must be a real number or an array of them; got {value!r}")
    if np.isnan(a).any():
        raise InputError(field, "must be a number; got nan")
    return a


def _shaped(a: np.ndarray, flat: np.ndarray) -> float | np.ndarray:
    return float(flat[0]) if a.ndim == 0 else flat.reshape(a.shape)


def _damping_ratios(zeta: ArrayLike, field: str) -> np.ndarray:
    a = _real_array(zeta, field)
    if not np.isfinite(a).all() or (a < 0).any():
        bad = a[~(np.isfinite(a) & (a >= 0))].ravel()[0]
        raise InputError(field, f"a damping ratio must be finite and >= 0; got {bad!r}")
    return a


def restitution_from_damping_ratio(
    zeta: ArrayLike, *, field: str = "damping_ratio"
) -> float | np.ndarray:
    """The apparent coefficient of restitution e(zeta) of the clipped
    Kelvin-Voigt contact (separation when k delta + c delta_dot = 0).

    ``zeta`` (a number or an array, finite, >= 0) is c/(2 sqrt(k m_eff)).
    Returns e in (0, 1], of the same shape (a float for a number): 1 at
    zeta = 0, exp(-2) at zeta = 1, about 1/(4 zeta^2) for large zeta.
    Raises InputError naming ``field`` for a negative, infinite or NaN ratio.
    """
    a = _damping_ratios(zeta, field)
    (e, _) = _call("compliant_restitution", a.ravel())
    return _shaped(a, e)


def contact_duration(
    zeta: ArrayLike, natural_frequency: ArrayLike, *, field: str = "damping_ratio"
) -> float | np.ndarray:
    """t_s = 2 G(zeta)/omega_n [s]: first touch to the force-zero separation of
    the clipped contact, omega_n = sqrt(k/m_eff) [1/s] (broadcast with zeta):
    pi/omega_n undamped, 2/omega_n critically damped."""
    a = _damping_ratios(zeta, field)
    w = _real_array(natural_frequency, "natural_frequency")
    if not np.isfinite(w).all() or (w <= 0).any():
        raise InputError("natural_frequency", "must be finite and > 0")
    a, w = np.broadcast_arrays(a, w)
    (ts,) = _call("compliant_contact_duration", a.ravel().copy(), w.ravel().copy())
    return _shaped(a, ts)


def _log_restitution(zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """g = -log e(zeta) and dg/dzeta (positive)."""
    e, de = _call("compliant_restitution", zeta)
    return -np.log(e), -de / e


def damping_ratio_from_restitution(
    e: ArrayLike, *, field: str = "contact.restitution"
) -> float | np.ndarray:
    """The damping ratio zeta >= 0 whose clipped contact restitutes ``e``.

    ``e`` (a number or an array) must lie in (0, 1]: e = 1 is zeta = 0, and
    e = 0 is reached only as zeta -> oo (an infinitely strong dashpot), so it
    is refused, as are e outside [0, 1] and NaN (InputError naming ``field``).
    The result (same shape; a float for a number) solves e(zeta) = e to
    rounding: a Newton iteration on g(zeta) = -log e(zeta) = -log e, each step
    kept inside a bracket that bisection shrinks when Newton would leave it.
    Below critical damping (e >= exp(-2)) it iterates on zeta from
    -log(e)/pi, which is below the root (g is concave with g'(0) = pi); above,
    on log(zeta), in which g is nearly linear (g ~ 2 log(2 zeta)), in the
    bracket 1 <= zeta <= e^(-1/2) (g(zeta) > 2 log(zeta) for zeta > 1).
    """
    a = _real_array(e, field)
    if (a == 0).any():
        raise InputError(
            field,
            "e = 0 is reached only as the damping ratio tends to infinity; "
            "give a restitution in (0, 1]",
        )
    if ((a < 0) | (a > 1)).any():
        bad = a[(a < 0) | (a > 1)].ravel()[0]
        raise InputError(field, f"a coefficient of restitution must lie in (0, 1]; got {bad!r}")
    target = -np.log(a.ravel())
    zeta = np.zeros_like(target)
    under = target <= 2.0
    # Iterate in x = zeta (under) or x = log(zeta) (over), both brackets valid:
    # g(0) = 0 and g(1.5) > 2 (under); g(1) = 2 and g(exp(L/2)) > L (over).
    lo = np.where(under, 0.0, 0.0)
    hi = np.where(under, 1.5, np.maximum(target / 2.0, 1e-300))
    x = np.where(under, target / np.pi, np.maximum(target / 2.0 - np.log(2.0), 0.0))
    x = np.clip(x, lo, hi)
    active = target > 0.0  # e = 1: zeta = 0 exactly
    for _ in range(MAX_STEPS):
        if not active.any():
            break
        z = np.where(under, x, np.exp(x))
        g, dg = _log_restitution(z)
        r = g - target
        slope = np.where(under, dg, dg * z)
        lo = np.where(active & (r <= 0), x, lo)
        hi = np.where(active & (r >= 0), x, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(slope > 0, r / slope, np.nan)
        new = x - step
        bad = ~np.isfinite(new) | (new <= lo) | (new >= hi)
        new = np.where(bad, 0.5 * (lo + hi), new)
        # Converged: Newton moved by a few ulps, or the bracket collapsed.
        scale = np.maximum(np.abs(x), np.where(under, np.finfo(float).tiny, 1.0))
        done = (r == 0) | (np.abs(new - x) <= 4 * np.finfo(float).eps * scale)
        done |= hi - lo <= 4 * np.finfo(float).eps * scale
        x = np.where(active & (r != 0), new, x)
        active &= ~done
    else:
        raise RuntimeError("damping_ratio_from_restitution: no convergence")  # pragma: no cover
    zeta = np.where(under, x, np.exp(x))
    zeta = np.where(target > 0.0, zeta, 0.0)
    return _shaped(a, zeta)
