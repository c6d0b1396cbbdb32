"""Monte Carlo dispersions: the ``[dispersions]`` table of a sweep scenario.

A sweep scenario is an ordinary scenario (:mod:`docking.io.scenario`) plus a
``[dispersions]`` table keyed by dotted scenario keys::

    [dispersions]
    "rendezvous.velocity" = { distribution = "normal", sigma = [0.01, 0.005, 0.005] }
    "rendezvous.angular_velocity" = { distribution = "uniform",
                                      low = [-0.003, -0.003, -0.003], high = [0.003, 0.003, 0.003] }
    "rendezvous.attitude" = { distribution = "rotation", max_angle = 0.05 }
    "rendezvous.inertia" = { distribution = "normal", sigma = [300, 300, 300], max_angle = 0.02 }
    "main.mass" = { distribution = "uniform", low = 58000, high = 62000 }

(nested tables, ``[dispersions.main.mass]``, mean the same.)

Distributions
-------------
``normal``
    mean = the nominal value, ``sigma`` per component (a number applies to every
    component).
``uniform``
    ``low`` and ``high`` per component: absolute bounds, not offsets.
``rotation`` (attitudes: ``rendezvous.attitude``, ``latch.relative_attitude``)
    the nominal DCM premultiplied by a rotation about a uniformly distributed
    axis, by an angle uniform in [0, ``max_angle``] [rad] (or ``max_angle_deg``
    [deg]): C = R C_nominal (the perturbation is expressed in main axes).
``maneuver.mechanism.stiffness`` and ``.damping`` (issue 23): ``normal`` or ``uniform``
    per entry (six: k_t or c_t, then k_r or c_r, port axes; entries stay >= 0),
    for LinCov (:mod:`docking.studies.covariance`): the sweeps refuse the mechanism.

``grid`` (scalars and vectors)
    not random: the points ``values = [...]`` (numbers for a scalar key, 3-vectors
    for a vector key), or ``count`` points evenly from ``low`` to ``high``
    (inclusive; for a vector, along the segment between the two vectors).
    A sweep with grids runs their full factorial: G = the product of the grids'
    point counts, sample k at grid point ``k mod G`` (the first key in sorted
    order varies slowest), and ``samples`` must be a multiple of G: the random
    dispersions ride along as ``samples / G`` replicates per grid point.  The
    records carry ``grid_point`` (0 ... G - 1) and the grid inputs' values.

Inertia tensors (``main.inertia``, ``rendezvous.inertia``) stay physical: the
``normal`` or ``uniform`` distribution applies to the nominal *principal
moments* (ascending, as ``numpy.linalg.eigh`` orders them; ``low``/``high``
are absolute moments); a moment that would exceed the sum of the other two is
clipped to that sum (the triangle inequality, met with equality at the
clip), a non-positive moment is an error naming the sample; then the principal
axes are turned by a random rotation up to ``max_angle`` (default 0; the
``rotation`` distribution turns the axes only).  The tensor is therefore
symmetric positive-definite and obeys the triangle inequality in every
sample.  Masses and the duration must stay positive: a sample that is not is
an error naming the key and the sample.

Reproducibility
---------------
Every random number of sample ``k`` is a function of (seed, k, key) alone: a
counter-based generator (Philox-4x32-10, Salmon et al. 2011, vectorised in
numpy) keyed by the seed, with the sample index and a stable hash of the
dotted key in the counter.  A sample is the same whatever batch, worker or
chunk computes it, and adding a dispersion does not change the draws of the
others.  Normals come from the uniforms by the Box-Muller transform.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from docking.io.scenario import Scenario
from docking.model.validate import InputError, clip, real_array, short

#: Dispersible keys -> kind of value.
KEYS: dict[str, str] = {
    "main.mass": "positive",
    "main.inertia": "inertia",
    "main.velocity": "vector",
    "main.angular_velocity": "vector",
    "rendezvous.mass": "positive",
    "rendezvous.inertia": "inertia",
    "rendezvous.attitude": "attitude",
    "rendezvous.velocity": "vector",
    "rendezvous.angular_velocity": "vector",
    "rendezvous.position": "vector",
    "contact.main_point": "vector",
    "contact.rendezvous_point": "vector",
    "contact.relative_velocity": "vector",
    "contact.relative_angular_velocity": "vector",
    "contact.normal": "vector",
    "contact.restitution": "fraction",
    "contact.friction": "nonnegative",
    "contact.stiffness": "positive",
    "contact.damping": "nonnegative",
    "maneuver.duration": "positive",
    "maneuver.gravity": "vector",
    "latch.main_point": "vector",
    "latch.port_position": "vector",
    "latch.relative_attitude": "attitude",
    # the impedance mechanism (issue 23): six entries, k_t (or c_t) then k_r (c_r), port axes
    "maneuver.mechanism.stiffness": "vector6",
    "maneuver.mechanism.damping": "vector6",
}

#: Component labels of a vector6 (k_t or c_t, then k_r or c_r; port axes).
ENTRIES6 = ("t.x", "t.y", "t.z", "r.x", "r.y", "r.z")

#: Kinds of scalar value, and the range every sample must stay in (as the scenario's).
SCALARS: dict[str, tuple[float, float, str]] = {
    "positive": (0.0, math.inf, "> 0"),
    "fraction": (0.0, 1.0, "in [0, 1]"),
    "nonnegative": (0.0, math.inf, ">= 0"),
}

_DISTRIBUTIONS = {
    "positive": ("normal", "uniform", "grid"),
    "fraction": ("normal", "uniform", "grid"),
    "nonnegative": ("normal", "uniform", "grid"),
    "vector": ("normal", "uniform", "grid"),
    "vector6": ("normal", "uniform"),  # LinCov only: the sweeps refuse the mechanism
    "inertia": ("normal", "uniform", "rotation"),
    "attitude": ("rotation",),
}
_FIELDS = {"normal": ("sigma",), "uniform": ("low", "high"), "rotation": ("max_angle",)}
#: A grid's fields: ``values``, or ``low``, ``high`` and ``count`` (checked in _grid_points).
GRID_FIELDS = ("values", "low", "high", "count")
#: Most points of one grid (a full factorial multiplies them; the sweep bounds the total).
MAX_GRID_POINTS = 10_000


@dataclass(frozen=True, eq=False)
class Dispersion:
    """One entry of ``[dispersions]`` (validated against the nominal scenario)."""

    key: str
    distribution: str
    nominal: np.ndarray
    sigma: np.ndarray | None = None
    low: np.ndarray | None = None
    high: np.ndarray | None = None
    max_angle: float = 0.0
    #: a grid's points, (count, components)
    points: np.ndarray | None = None

    @property
    def kind(self) -> str:
        return KEYS[self.key]

    @property
    def stream(self) -> int:
        """Stable 32-bit id of the key: part of every counter of this dispersion."""
        return zlib.crc32(self.key.encode())

    def draws(self) -> tuple[int, int]:
        """(normals, uniforms) per sample."""
        n_comp = len(component_labels(self.key))
        normals, uniforms = 0, 0
        if self.distribution == "grid":  # not random
            return 0, 0
        if self.distribution == "normal":
            normals += n_comp
        elif self.distribution == "uniform":
            uniforms += n_comp
        if self.distribution == "rotation" or (self.kind == "inertia" and self.max_angle > 0):
            normals += 3
            uniforms += 1
        return normals, uniforms


def component_labels(key: str) -> list[str]:
    """``key`` of a scalar, else ``key.x`` ... (``key.t.x`` ... ``key.r.z`` of a vector6)."""
    names = ENTRIES6 if KEYS[key] == "vector6" else "xyz"
    return [key] if KEYS[key] in SCALARS else [f"{key}.{a}" for a in names]


# --------------------------------------------------------------------------
# parsing
# --------------------------------------------------------------------------


#: Deepest nesting of [dispersions] tables (the longest dispersible key has 2 parts).
MAX_DEPTH = 8


def _flatten(table: Mapping) -> dict[str, Any]:
    """Nested tables ([dispersions.main.mass]) -> dotted keys; a leaf has 'distribution'.

    Iterative and depth-limited: a 3,000-deep table is an error, not a RecursionError.
    """
    out: dict[str, Any] = {}
    stack: list[tuple[Mapping, str, int]] = [(table, "", 0)]
    while stack:
        tab, prefix, depth = stack.pop()
        for k, val in tab.items():
            key = f"{prefix}.{k}" if prefix else str(k)
            if isinstance(val, Mapping) and "distribution" not in val and key not in KEYS:
                if depth + 1 >= MAX_DEPTH:
                    raise InputError(
                        f"dispersions.{clip(key, 60)}",
                        f"tables nested deeper than {MAX_DEPTH} levels (unknown key)",
                    )
                stack.append((val, key, depth + 1))
            else:
                out[key] = val
    return out


def _components(x, field_: str, n: int, *, nonneg: bool = False) -> np.ndarray:
    want = "a number" if n == 1 else f"a number or a list of {n} numbers"
    if isinstance(x, Mapping):
        raise InputError(field_, f"expected {want}, got a table {short(x)}")
    try:
        a = real_array(x, field_)  # the one coercion rule of numeric inputs
    except InputError as exc:
        raise InputError(field_, f"expected {want}: {exc.reason}") from exc
    if a.shape not in ((), (n,)):
        raise InputError(field_, f"expected {want}, got {short(x)}")
    a = np.broadcast_to(a, (n,)).copy()
    if not np.all(np.isfinite(a)):
        raise InputError(field_, "contains NaN or inf")
    if nonneg and np.any(a < 0):
        raise InputError(field_, f"must be >= 0, got {short(x)}")
    return a


def _compliant_nominal(sc: Scenario, key: str) -> np.ndarray:
    """The nominal value of a compliant contact's dispersible key: the start
    position, k, and the damping, restitution or friction the scenario gives
    (friction 0 when not given); the socket (main_point, rendezvous_point) is
    the capture's, not dispersible."""
    ct, field_ = sc.contact, f"dispersions.{key}"
    if key == "rendezvous.position":
        if sc.rendezvous_position is None:
            raise InputError(field_, "only with contact.model = 'compliant'")
        return np.array(sc.rendezvous_position, dtype=float)
    name = key.split(".", 1)[1]
    if name not in ("stiffness", "damping", "restitution", "friction"):
        raise InputError(field_, "not with contact.model = 'compliant'")
    val = getattr(ct, name)
    if val is None and name == "friction":
        val = 0.0
    if val is None:
        raise InputError(field_, f"contact.{name} is not in the scenario (give it to disperse it)")
    return np.array(val, dtype=float)


def _nominal(sc: Scenario, key: str) -> np.ndarray:
    """The nominal value of ``key`` in ``sc`` (raises when it cannot be dispersed)."""
    section, name = key.split(".", 1)
    mv, la, ct = sc.maneuver, sc.latch, sc.contact
    field_ = f"dispersions.{key}"
    if key == "rendezvous.position" or (section == "contact" and ct.model == "compliant"):
        return _compliant_nominal(sc, key)
    if section in ("main", "rendezvous"):
        return np.array(getattr(getattr(sc, section), name), dtype=float)
    if section == "contact":
        if name in ("relative_velocity", "relative_angular_velocity"):
            if mv is not None:
                raise InputError(
                    field_,
                    "with a [maneuver] the contact prescriptions are implied by the "
                    "maneuver at t = 0+; disperse the vehicles' velocities or the geometry instead",
                )
            val = getattr(ct, name)
            if val is None:
                raise InputError(field_, f"contact.{name} is not in the scenario")
            return np.array(val, dtype=float)
        impact = ("normal", "restitution", "friction")
        if name in ("stiffness", "damping"):
            raise InputError(field_, "only with contact.model = 'compliant'")
        if (name in impact) != (ct.model == "impact"):
            which = "only with" if name in impact else "not with"
            raise InputError(field_, f"{which} contact.model = 'impact'")
        if ct.model == "impact" and name == "friction" and not np.isfinite(ct.friction):
            raise InputError(field_, "a rough contact (friction = inf) cannot be dispersed")
        return np.array(getattr(ct, name), dtype=float)
    if section == "maneuver":
        if mv is None:
            raise InputError(field_, "the scenario has no [maneuver]")
        if name.startswith("mechanism."):
            mech = getattr(mv, "mechanism", None)
            if mech is None:
                raise InputError(field_, "the scenario has no [maneuver.mechanism]")
            return np.array(getattr(mech, name.split(".", 1)[1]), dtype=float).reshape(6)
        if not (isinstance(mv.translation, str) and isinstance(mv.rotation, str)):
            raise InputError(field_, "dispersions need a maneuver given by profile names")
        return np.array(getattr(mv, name), dtype=float)
    if la is None:
        raise InputError(field_, "the scenario has no [latch]")
    if name == "port_position":
        if mv.translation == "none":
            raise InputError(field_, "translation 'none' holds the port at the contact point")
        return np.array(ct.main_point if la.port_position is None else la.port_position)
    if name == "relative_attitude":
        if mv.rotation == "none":
            raise InputError(field_, "rotation 'none' holds m's attitude at C(0)")
        att = sc.rendezvous.attitude if la.relative_attitude is None else la.relative_attitude
        return np.array(att, dtype=float)
    return np.array(la.main_point, dtype=float)


def parse(table: Any, scenario: Scenario | None) -> tuple[Dispersion, ...]:
    """Validate a ``[dispersions]`` table against its nominal scenario.

    Returns the dispersions sorted by key.  Unknown keys, distributions or
    fields, and bad parameters are :class:`~docking.InputError` naming the
    dotted key (``dispersions.rendezvous.velocity.sigma``); every problem is
    found, and several are raised together as a
    :class:`~docking.io.scenario.ScenarioError`.  With ``scenario=None`` (the
    nominal scenario is itself invalid) only what does not need the nominal
    values is checked, and nothing is returned.
    """
    from docking.io.scenario import ScenarioError

    if table is None:
        return ()
    if not isinstance(table, Mapping):
        raise InputError("dispersions", f"expected a table, got {short(table)}")
    out = []
    errors: list[InputError] = []
    for key, spec in sorted(_flatten(table).items()):
        try:
            d = _parse_one(key, spec, scenario)
        except InputError as exc:
            errors.extend(getattr(exc, "errors", [exc]))
            continue
        if d is not None:
            out.append(d)
    if errors:
        raise ScenarioError(errors)
    return tuple(out)


def _parse_one(key: str, spec: Any, scenario: Scenario | None) -> Dispersion | None:
    field_ = f"dispersions.{key}"
    if key not in KEYS:
        # the keys of the same table: the whole list is too long for one line
        section = key.split(".", 1)[0]
        near = [k for k in KEYS if k.split(".", 1)[0] == section] or list(KEYS)
        raise InputError(
            field_,
            f"unknown key (dispersible: {', '.join(near)}; all: docking.studies.dispersions.KEYS)",
        )
    if not isinstance(spec, Mapping):
        raise InputError(field_, f"expected a table with 'distribution', got {short(spec)}")
    kind = KEYS[key]
    allowed = _DISTRIBUTIONS[kind]
    dist = spec.get("distribution")
    if not isinstance(dist, str) or dist not in allowed:
        raise InputError(
            f"{field_}.distribution",
            f"must be one of {', '.join(repr(a) for a in allowed)}, got {short(dist)}",
        )
    if "max_angle_deg" in spec:  # the same angle in degrees
        if "max_angle" in spec:
            raise InputError(f"{field_}.max_angle", "give max_angle or max_angle_deg, not both")
        deg = _components(spec["max_angle_deg"], f"{field_}.max_angle_deg", 1, nonneg=True)[0]
        spec = {k: val for k, val in spec.items() if k != "max_angle_deg"}
        spec["max_angle"] = math.radians(float(deg))
    n = len(component_labels(key))
    if dist == "grid":
        for k in spec:
            if k != "distribution" and k not in GRID_FIELDS:
                raise InputError(
                    f"{field_}.{k}", f"unknown field (allowed: {', '.join(GRID_FIELDS)})"
                )
        points = _grid_points(spec, field_, n, kind)
        if scenario is None:
            return None
        return Dispersion(key, dist, _nominal(scenario, key), points=points)
    fields_ = set(_FIELDS[dist]) | ({"max_angle"} if kind == "inertia" else set())
    for k in spec:
        if k != "distribution" and k not in fields_:
            raise InputError(
                f"{field_}.{k}", f"unknown field (allowed: {', '.join(sorted(fields_))})"
            )
    for k in _FIELDS[dist]:
        if k not in spec:
            raise InputError(f"{field_}.{k}", f"missing (required by '{dist}')")
    sigma = low = high = None
    if dist == "normal":
        sigma = _components(spec["sigma"], f"{field_}.sigma", n, nonneg=True)
    elif dist == "uniform":
        low = _components(spec["low"], f"{field_}.low", n)
        high = _components(spec["high"], f"{field_}.high", n)
        if np.any(high < low):
            raise InputError(f"{field_}.high", "must be >= low in every component")
    max_angle = 0.0
    if "max_angle" in spec:
        max_angle = float(_components(spec["max_angle"], f"{field_}.max_angle", 1, nonneg=True)[0])
        if max_angle > math.pi:
            raise InputError(f"{field_}.max_angle", f"must lie in [0, pi], got {max_angle}")
    if scenario is None:
        return None
    nominal = _nominal(scenario, key)
    return Dispersion(key, dist, nominal, sigma, low, high, max_angle)


def _grid_points(spec: Mapping, field_: str, n: int, kind: str) -> np.ndarray:
    """A grid's points (count, n), from ``values`` or ``low``/``high``/``count``."""
    if "values" in spec:
        extra = sorted(k for k in ("low", "high", "count") if k in spec)
        if extra:
            raise InputError(f"{field_}.{extra[0]}", "give values, or low/high/count, not both")
        raw = spec["values"]
        if isinstance(raw, (str, bytes, Mapping)) or not isinstance(raw, (list, tuple)):
            raise InputError(f"{field_}.values", f"expected a list of points, got {short(raw)}")
        if not 1 <= len(raw) <= MAX_GRID_POINTS:
            raise InputError(
                f"{field_}.values", f"expected 1 to {MAX_GRID_POINTS:,} points, got {len(raw)}"
            )
        what = "a number" if n == 1 else "a list of 3 numbers"
        pts = []
        for j, x in enumerate(raw):
            f = f"{field_}.values[{j}]"
            try:
                a = real_array(x, f)
            except InputError as exc:
                raise InputError(f, f"expected {what}: {exc.reason}") from exc
            if a.shape != (() if n == 1 else (3,)):
                raise InputError(f, f"expected {what}, got {short(x)}")
            pts.append(a.reshape(n))
        points = np.array(pts, dtype=float)
    else:
        for k in ("low", "high", "count"):
            if k not in spec:
                raise InputError(
                    f"{field_}.{k}", "missing (a grid needs values, or low, high and count)"
                )
        count = spec["count"]
        if (
            isinstance(count, bool)
            or not isinstance(count, (int, np.integer))
            or not 1 <= count <= MAX_GRID_POINTS
        ):
            raise InputError(
                f"{field_}.count",
                f"must be an integer in [1, {MAX_GRID_POINTS:,}], got {short(count)}",
            )
        low = _components(spec["low"], f"{field_}.low", n)
        high = _components(spec["high"], f"{field_}.high", n)
        if count == 1 and not np.array_equal(low, high):
            raise InputError(f"{field_}.count", "one point needs low == high")
        points = low + (high - low) * np.linspace(0.0, 1.0, int(count))[:, None]
    bad = np.flatnonzero(~np.all(np.isfinite(points), axis=1))
    if bad.size:
        raise InputError(f"{field_}.values[{int(bad[0])}]", "contains NaN or inf")
    if kind in SCALARS:
        low_, high_, text = SCALARS[kind]
        v = points[:, 0]
        ok = (v > low_) if kind == "positive" else (v >= low_) & (v <= high_)
        bad = np.flatnonzero(~ok)
        if bad.size:
            raise InputError(
                f"{field_}.values[{int(bad[0])}]" if "values" in spec else f"{field_}.low",
                f"the grid point {float(v[bad[0]])!r} is not {text}",
            )
    return points


def grid_size(dispersions: tuple[Dispersion, ...]) -> int:
    """G, the number of points of the full factorial of the grid dispersions (1: none)."""
    return math.prod(len(d.points) for d in dispersions if d.distribution == "grid")


def grid_keys(dispersions: tuple[Dispersion, ...]) -> tuple[str, ...]:
    """The keys of the grid dispersions, slowest-varying first."""
    return tuple(d.key for d in dispersions if d.distribution == "grid")


def _grid_index(dispersions: tuple[Dispersion, ...], index: np.ndarray) -> dict[str, np.ndarray]:
    """Per grid key, the point of each sample: sample k is at grid point k mod G,
    the first grid (in sorted key order) varying slowest."""
    grids = [d for d in dispersions if d.distribution == "grid"]
    g = index % grid_size(dispersions)
    out, stride = {}, 1
    for d in reversed(grids):
        out[d.key] = (g // stride) % len(d.points)
        stride *= len(d.points)
    return out


# --------------------------------------------------------------------------
# counter-based random numbers: Philox-4x32-10, vectorised
# --------------------------------------------------------------------------

_M0, _M1 = np.uint64(0xD2511F53), np.uint64(0xCD9E8D57)
_W0, _W1 = 0x9E3779B9, 0xBB67AE85
_MASK = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)


def philox4x32(counter: np.ndarray, key: tuple[int, int]) -> np.ndarray:
    """Philox-4x32-10 of ``counter`` (..., 4) uint32 words under the 2-word key.

    Returns (..., 4) uint32 words (Random123's ``philox4x32``).
    """
    c = [counter[..., j].astype(np.uint64) for j in range(4)]
    k0, k1 = int(key[0]) & 0xFFFFFFFF, int(key[1]) & 0xFFFFFFFF
    for _ in range(10):
        p0 = _M0 * c[0]
        p1 = _M1 * c[2]
        c = [
            (p1 >> _S32) ^ c[1] ^ np.uint64(k0),
            p1 & _MASK,
            (p0 >> _S32) ^ c[3] ^ np.uint64(k1),
            p0 & _MASK,
        ]
        k0, k1 = (k0 + _W0) & 0xFFFFFFFF, (k1 + _W1) & 0xFFFFFFFF
    return np.stack(c, axis=-1).astype(np.uint32)


def seed_key(seed: int) -> tuple[int, int]:
    """The Philox key of a sweep seed (any integer >= 0)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError("seed", f"must be an integer >= 0, got {short(seed)}")
    words = np.random.SeedSequence(int(seed)).generate_state(2, dtype=np.uint32)
    return int(words[0]), int(words[1])


def uniforms(key: tuple[int, int], index: np.ndarray, stream: int, count: int) -> np.ndarray:
    """(n, count) uniforms in (0, 1), each a function of (key, index, stream, position)."""
    index = np.asarray(index, dtype=np.uint64)
    blocks = (count + 1) // 2  # one Philox block -> two 52-bit doubles
    ctr = np.zeros((index.size, blocks, 4), dtype=np.uint64)
    ctr[..., 0] = (index & _MASK)[:, None]
    ctr[..., 1] = (index >> _S32)[:, None]
    ctr[..., 2] = stream & 0xFFFFFFFF
    ctr[..., 3] = np.arange(blocks, dtype=np.uint64)[None, :]
    w = philox4x32(ctr, key).astype(np.uint64).reshape(index.size, blocks * 2, 2)
    k = ((w[..., 0] >> np.uint64(6)) << np.uint64(26)) | (w[..., 1] >> np.uint64(6))
    # (2k + 1) 2^-53 with k < 2^52: exact, symmetric, never 0 or 1.
    u = (2.0 * k.astype(np.float64) + 1.0) * 2.0**-53
    return u[:, :count]


def _normals(u: np.ndarray, count: int) -> np.ndarray:
    """Box-Muller: pairs of uniforms -> pairs of standard normals."""
    n = u.shape[0]
    pairs = (count + 1) // 2
    a, b = u[:, 0 : 2 * pairs : 2], u[:, 1 : 2 * pairs : 2]
    r = np.sqrt(-2.0 * np.log(a))
    z = np.empty((n, 2 * pairs))
    z[:, 0::2] = r * np.cos(2.0 * math.pi * b)
    z[:, 1::2] = r * np.sin(2.0 * math.pi * b)
    return z[:, :count]


def _rotations(z: np.ndarray, u: np.ndarray, max_angle: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotation matrices (n, 3, 3) and rotation vectors (n, 3): uniform axis,
    angle uniform in [0, max_angle]."""
    axis = z / np.linalg.norm(z, axis=1, keepdims=True)
    angle = max_angle * u
    K = np.zeros((z.shape[0], 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = axis[:, 2], -axis[:, 1], axis[:, 0]
    s, c = np.sin(angle)[:, None, None], (1.0 - np.cos(angle))[:, None, None]
    R = np.eye(3) + s * K + c * (K @ K)
    return R, axis * angle[:, None]


# --------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Samples:
    """Dispersed values of a batch of samples.

    ``values[key]`` has shape (n, *shape of the key) and replaces the nominal
    value; ``columns`` are the record columns of the dispersed inputs (name ->
    (n,) array).
    """

    index: np.ndarray
    values: dict[str, np.ndarray]
    columns: dict[str, np.ndarray]


_AXES = "xyz"
_INERTIA_ENTRIES = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def sample(dispersions: tuple[Dispersion, ...], seed: int, index: np.ndarray) -> Samples:
    """The dispersed inputs of samples ``index`` (any order, any subset).

    Sample k depends only on (seed, k): see the module docstring.
    """
    index = np.asarray(index, dtype=np.int64)
    if index.ndim != 1 or (index.size and index.min() < 0):
        raise InputError("index", "expected a 1-D array of sample indices >= 0")
    key = seed_key(seed)
    values: dict[str, np.ndarray] = {}
    columns: dict[str, np.ndarray] = {}
    at = _grid_index(dispersions, index)
    if at:
        columns["grid_point"] = index % grid_size(dispersions)
    for d in dispersions:
        if d.distribution == "grid":
            val = d.points[at[d.key]]
            if d.kind in SCALARS:
                val = val[:, 0]
                columns[d.key] = val
            else:
                for j in range(3):
                    columns[f"{d.key}.{_AXES[j]}"] = val[:, j]
            values[d.key] = val
            continue
        nz, nu = d.draws()
        u = uniforms(key, index, d.stream, 2 * ((nz + 1) // 2) + nu)
        z = _normals(u, nz) if nz else np.zeros((index.size, 0))
        uu = u[:, 2 * ((nz + 1) // 2) :]
        values[d.key], cols = _apply(d, z, uu, index)
        columns.update(cols)
    return Samples(index, values, columns)


def _apply(d: Dispersion, z: np.ndarray, u: np.ndarray, index: np.ndarray):
    field_ = f"dispersions.{d.key}"
    n = index.size
    cols: dict[str, np.ndarray] = {}
    if d.kind in SCALARS or d.kind in ("vector", "vector6"):
        nom = np.broadcast_to(d.nominal.reshape(-1), (n, d.nominal.size))
        if d.distribution == "normal":
            val = nom + d.sigma * z
        else:
            val = d.low + (d.high - d.low) * u
        if d.kind in SCALARS:
            val = val[:, 0]
            cols[d.key] = val
        else:
            cols.update({lab: val[:, j] for j, lab in enumerate(component_labels(d.key))})
        if d.kind in SCALARS or d.kind == "vector6":  # a stiffness or damping stays >= 0
            low, high, text = SCALARS.get(d.kind, (0.0, math.inf, ">= 0"))
            ok = val > 0 if d.kind == "positive" else (val >= low) & (val <= high)
            bad = np.flatnonzero(~(ok if ok.ndim == 1 else np.all(ok, axis=1)))
            if bad.size:
                pos = d.kind == "positive"
                got = f"{val[bad[0]].tolist()!r}{' <= 0' if pos else ''}"
                raise InputError(
                    field_,
                    f"sample {int(index[bad[0]])} gives {got} (it must stay "
                    f"{'positive' if pos else text}): reduce the dispersion",
                )
        return val, cols
    if d.kind == "attitude":
        R, rv = _rotations(z[:, :3], u[:, 0], d.max_angle)
        val = R @ d.nominal
        for j in range(3):
            cols[f"{d.key}.rotation.{_AXES[j]}"] = rv[:, j]
        cols[f"{d.key}.rotation.angle"] = np.linalg.norm(rv, axis=1)
        return val, cols
    # inertia: principal moments, triangle clip, then a small rotation of the axes
    w, V = np.linalg.eigh(d.nominal)
    k = 0
    if d.distribution == "normal":
        moments = w + d.sigma * z[:, :3]
        k = 3
    elif d.distribution == "uniform":
        moments = d.low + (d.high - d.low) * u[:, :3]
        u = u[:, 3:]
    else:
        moments = np.broadcast_to(w, (n, 3)).copy()
    bad = np.flatnonzero(~np.all(moments > 0, axis=1))
    if bad.size:
        raise InputError(
            field_,
            f"sample {int(index[bad[0]])} gives principal moments "
            f"{moments[bad[0]].tolist()}, not all positive: reduce the dispersion",
        )
    total = moments.sum(axis=1, keepdims=True)
    moments = np.minimum(moments, total - moments)  # I_j <= sum of the other two
    # (clipping the largest never breaks the inequality for the others: they
    # are smaller than it, and it is still at least as large as each of them)
    E = np.broadcast_to(V, (n, 3, 3))
    if d.distribution == "rotation" or d.max_angle > 0:
        R, rv = _rotations(z[:, k : k + 3], u[:, 0], d.max_angle)
        E = R @ V
        cols[f"{d.key}.rotation.angle"] = np.linalg.norm(rv, axis=1)
    val = (E * moments[:, None, :]) @ np.swapaxes(E, 1, 2)
    val = 0.5 * (val + np.swapaxes(val, 1, 2))
    for a, b in _INERTIA_ENTRIES:
        cols[f"{d.key}.{a + 1}{b + 1}"] = val[:, a, b]
    for j in range(3):
        cols[f"{d.key}.moment{j + 1}"] = moments[:, j]
    return val, cols


def check_physical(value: np.ndarray, key: str) -> None:
    """Raise unless every tensor of ``value`` (n, 3, 3) is SPD and triangle-valid."""
    from docking.model import validate as v

    v.inertia(value, f"dispersions.{key}")
