"""Monte Carlo dispersion sweeps (``docking sweep``).

A sweep runs one scenario many times with the inputs dispersed as its
``[dispersions]`` table says (:mod:`docking.studies.dispersions`).  Samples are
processed in chunks; every chunk is a pure function of (scenario, seed, sample
indices), so the records are identical, bit for bit, whatever the chunking,
the worker count or the scheduler.

Per chunk:

1. the dispersed inputs (counter-based random numbers, vectorised), laid out
   as the docking engine's parameter vector p (:func:`docking.engine.core.layout`);
2. the engine (:mod:`docking.engine.core`: contact, Eq. 12, the maneuver's
   integrator and the latch in one CasADi function, compiled to C once per
   machine) called once per case through zero-copy buffers, so a case's
   result does not depend on its chunk-mates and equals, bit for bit,
   :func:`docking.phases.simulate.simulate` of the same dispersed scenario;
3. the records: norms and components of the loads, θ_T, peak mechanism,
   port (:func:`docking.io.report.at_port`) and control loads.

Chunks run in this process (``workers=1``), in a local pool of processes
(``workers=K``), or on an existing Dask cluster (``scheduler="tcp://..."``).
Workers import only ``docking`` (never sympy).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from docking.engine import api as engine
from docking.io import paths as _paths
from docking.io import report
from docking.io.scenario import (
    CONSISTENCY_TOL,
    Scenario,
    builtin_dict,
    builtin_names,
    read_toml,
)
from docking.model.validate import InputError, short
from docking.phases.profiles import axis_angle, relative_rotation
from docking.studies import dispersions as ds

#: Deepest nesting of a scenario dict given to :func:`load_spec`.
MAX_SPEC_DEPTH = 32

#: Percentiles of the summary table.
PERCENTILES: tuple[float, ...] = (50.0, 90.0, 99.0, 99.87)

#: Key outputs (scalars): name -> description.
OUTPUTS: dict[str, str] = {
    "contact_impulse": "|I_c|, contact impulse on M, Eq. (9) [N s]",
    "contact_torque": "|tau_c|, concentrated contact torque on M, Eq. (10) [N m s]",
    "contact_energy_loss": "kinetic energy dissipated at contact [J]",
    "theta_T": "|theta(T)|, M's rotation during the maneuver [rad]",
    "peak_mechanism_force": "max over the maneuver of |mechanism force on M| [N]",
    "peak_mechanism_torque": "max over the maneuver of |mechanism torque on M| [N m]",
    "peak_port_force": "max over the maneuver of |port_force|, mechanism force at [port] [N]",
    "peak_port_moment": "max over the maneuver of |port_moment|, about the interface point [N m]",
    "peak_control_force": "max over the maneuver and the forces (if any) of |control force| [N]",
    "latch_impulse": "|I_L|, latch impulse on M, Eq. (31) [N s]",
    "latch_torque": "|tau_L|, concentrated latch torque on M, Eq. (32) [N m s]",
    "latch_energy_loss": "kinetic energy dissipated at latching [J]",
    "final_rate": "|Omega_T^c|, angular rate of the latched vehicles, Eq. (29) [rad/s]",
}
_CONTACT_ONLY = ("contact_impulse", "contact_torque", "contact_energy_loss")
_AXES = "xyz"


# --------------------------------------------------------------------------
# the sweep description (picklable: it is what travels to the workers)
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: the nominal scenario dict, its dispersions, the seed, and how
    to evaluate (``compiled``, ``compiler``).  Plain data, sent to workers."""

    scenario: dict
    dispersions: dict = field(default_factory=dict)
    seed: int = 0
    name: str = ""
    compiled: bool = True
    compiler: str | None = None

    def digest(self) -> str:
        text = json.dumps(
            [self.scenario, self.dispersions, self.seed, self.compiled, self.compiler],
            sort_keys=True,
            default=repr,
        )
        return hashlib.sha256(text.encode()).hexdigest()


def load_spec(
    source: str | Path | Mapping,
    *,
    seed: int = 0,
    compiled: bool = True,
    compiler: str | None = None,
) -> SweepSpec:
    """A :class:`SweepSpec` from a TOML path, a built-in name or a dict.

    The ``[dispersions]`` table is split off; the rest must be a valid
    scenario.  Raises :class:`~docking.InputError` naming the key.
    """
    if isinstance(source, Mapping):
        d, name = _plain(source, "scenario", 0), ""
    elif isinstance(source, str) and source in builtin_names():
        d, name = builtin_dict(source), source
    elif isinstance(source, (str, Path)):
        p = Path(source)
        d, name = read_toml(p), p.stem
    else:
        raise InputError(
            "scenario", f"expected a TOML path, a built-in name or a dict, got {short(source)}"
        )
    table = d.pop("dispersions", None)
    if not table:
        raise InputError(
            "dispersions",
            f"{name or 'the scenario'} has no [dispersions] table, so every sample would be "
            'the same docking; add one, e.g. [dispersions] "main.mass" = '
            '{ distribution = "normal", sigma = 100 } (see docking/dispersions.py)',
        )
    ds.seed_key(seed)  # validates the seed
    spec = SweepSpec(d, table, int(seed), name, compiled, compiler)
    _engine(spec)  # validates scenario and dispersions now, in the caller
    return spec


def _plain(x: Any, key: str, depth: int) -> Any:
    """A scenario dict as plain JSON-able data: numpy scalars and arrays become
    Python numbers and lists (a sweep spec is hashed and sent to workers)."""
    if depth > MAX_SPEC_DEPTH:
        raise InputError(key, f"nested deeper than {MAX_SPEC_DEPTH} levels")
    if isinstance(x, Mapping):
        return {str(k): _plain(val, f"{key}.{k}", depth + 1) for k, val in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(val, f"{key}[{j}]", depth + 1) for j, val in enumerate(x)]
    if isinstance(x, (np.ndarray, np.generic)):
        if x.dtype.kind not in "iuf":  # bools, strings, ...: refused by the scenario checks
            return x.tolist()
        return np.asarray(x, dtype=float).tolist()
    return x


def dispersed_scenario(spec: SweepSpec, index: int) -> Scenario:
    """Sample ``index`` as an ordinary :class:`~docking.Scenario` (for
    :func:`docking.phases.simulate.simulate`): the reference the batch path must match."""
    eng = _engine(spec)
    s = ds.sample(eng.dispersions, spec.seed, np.array([index]))
    d = json.loads(json.dumps(spec.scenario))
    for key, val in s.values.items():
        section, name = key.split(".", 1)
        d.setdefault(section, {})[name] = np.asarray(val[0]).tolist()
    return Scenario.from_dict(d, name=f"{spec.name}#{index}")


# --------------------------------------------------------------------------
# the per-process engine
# --------------------------------------------------------------------------


@dataclass
class _Engine:
    """What a process needs to run chunks of a sweep: the nominal scenario,
    its dispersions and the docking engine's structure (built once)."""

    spec: SweepSpec
    scenario: Scenario
    dispersions: tuple
    structure: engine.Structure
    compiled: bool = False


@functools.lru_cache(maxsize=8)
def _engine_cached(digest: str, spec_json: str) -> _Engine:
    spec = SweepSpec(**json.loads(spec_json))
    return _build_engine(spec)


def _engine(spec: SweepSpec) -> _Engine:
    text = json.dumps(
        {
            "scenario": spec.scenario,
            "dispersions": spec.dispersions,
            "seed": spec.seed,
            "name": spec.name,
            "compiled": spec.compiled,
            "compiler": spec.compiler,
        },
        sort_keys=True,
    )
    return _engine_cached(spec.digest(), text)


def _build_engine(spec: SweepSpec) -> _Engine:
    sc = Scenario.from_dict(spec.scenario, name=spec.name)
    disp = ds.parse(spec.dispersions, sc)
    if not engine.supports(sc):
        raise InputError("maneuver", "a sweep needs a maneuver given by profiles and ControlForces")
    st = engine.structure(sc)
    # builds (and compiles, once per machine) the function run_chunk evaluates, now
    ok = engine.prepare(st, _wanted(st), spec.compiled, spec.compiler)
    return _Engine(spec, sc, disp, st, ok)


def _wanted(st: engine.Structure) -> list[str]:
    """The engine outputs a record of this structure is made of."""
    wanted = list(_RECORD_OUTPUTS)
    if st.maneuver:
        wanted += _MANEUVER_OUTPUTS
        if st.model != "torque-free":  # ν(0+) is only needed for the torque-free check
            wanted.remove("maneuver_nu")
        if st.n_forces == 0:  # no control forces: no peak_control_force column
            wanted.remove("maneuver_control_force")
    if st.latch:
        wanted += _LATCH_OUTPUTS
    return wanted


# --------------------------------------------------------------------------
# one chunk
# --------------------------------------------------------------------------


def _values(eng: _Engine, s: ds.Samples, n: int) -> dict[str, np.ndarray]:
    """Every input of the chunk, (n, *shape): dispersed or the nominal broadcast."""
    sc = eng.scenario
    ct, la, mvs = sc.contact, sc.latch, sc.maneuver
    nominal: dict[str, Any] = {}
    for veh in ("main", "rendezvous"):
        V = getattr(sc, veh)
        for k in ("mass", "inertia", "velocity", "angular_velocity", "attitude"):
            nominal[f"{veh}.{k}"] = getattr(V, k)
    nominal["contact.main_point"] = ct.main_point
    nominal["contact.rendezvous_point"] = ct.rendezvous_point
    if mvs is None:
        nominal["contact.relative_velocity"] = ct.relative_velocity
        nominal["contact.relative_angular_velocity"] = (
            ct.relative_angular_velocity
            if ct.relative_angular_velocity is not None
            else np.zeros(3)
        )
    else:
        nominal["maneuver.duration"] = mvs.duration
        nominal["maneuver.gravity"] = mvs.gravity
    if la is not None:
        nominal["latch.main_point"] = la.main_point
    out = {}
    for k, val in nominal.items():
        a = np.asarray(val, dtype=float)
        out[k] = s.values[k] if k in s.values else np.broadcast_to(a, (n, *a.shape))
    if la is not None:
        # defaults follow the (possibly dispersed) contact values, as in Scenario.motion()
        out["latch.port_position"] = s.values.get(
            "latch.port_position",
            out["contact.main_point"]
            if la.port_position is None
            else np.broadcast_to(la.port_position, (n, 3)),
        )
        out["latch.relative_attitude"] = s.values.get(
            "latch.relative_attitude",
            out["rendezvous.attitude"]
            if la.relative_attitude is None
            else np.broadcast_to(la.relative_attitude, (n, 3, 3)),
        )
    elif mvs is not None:
        out["latch.port_position"] = out["contact.main_point"]
        out["latch.relative_attitude"] = out["rendezvous.attitude"]
    return out


def _parameters(eng: _Engine, val: dict, n: int) -> np.ndarray:
    """The engine's p for every case of the chunk, (n, size), by slot name."""
    st, sc = eng.structure, eng.scenario
    mvs = sc.maneuver
    if mvs is not None and eng.dispersions and "from-contact" in (mvs.translation, mvs.rotation):
        # The start rates depend on the (dispersed) contact: not in the batch path yet.
        raise InputError(
            "maneuver.rotation" if mvs.rotation == "from-contact" else "maneuver.translation",
            "'from-contact' profiles are not supported in dispersed sweeps yet",
        )
    by_slot: dict[str, np.ndarray] = {}
    for slot in engine.layout(st):
        if slot.key is not None and slot.key in val:
            by_slot[slot.name] = val[slot.key]
    if st.maneuver:
        nominal = engine.pack(sc, st)
        for slot in engine.layout(st):
            if slot.name not in by_slot:  # not dispersible: the nominal value
                by_slot[slot.name] = nominal[slot.start : slot.stop]
        keys = {"rendezvous.attitude", "latch.relative_attitude"}
        if keys & {d.key for d in eng.dispersions}:
            # the rotation C(T) C(0)^T of the attitude profile, per case
            C0, CT = val["rendezvous.attitude"], val["latch.relative_attitude"]
            by_slot["axis"], by_slot["angle"] = axis_angle(relative_rotation(CT, C0))
    return engine.pack_values(st, by_slot, n)


#: Engine outputs a sweep record is made of.
_RECORD_OUTPUTS = (
    "contact_impulse",
    "contact_torque",
    "contact_energy_loss",
    "contact_Omega0",
    "contact_omega0",
)
_MANEUVER_OUTPUTS = (
    "maneuver_rotation_vector_T",
    "maneuver_mechanism_force",
    "maneuver_mechanism_torque",
    "maneuver_control_force",
    "maneuver_nu",
)
_LATCH_OUTPUTS = ("latch_impulse", "latch_torque", "latch_energy_loss", "latch_OmegaC_T")


#: Cases evaluated and reduced to records together in :func:`run_chunk`: the
#: engine's outputs of a block stay in the cache while they are reduced.
REDUCE_BLOCK = 64


def run_chunk(spec: SweepSpec, start: int, stop: int) -> dict[str, np.ndarray]:
    """Records of samples ``start`` ... ``stop - 1`` (a pure function of its arguments).

    Each sample is one evaluation of the docking engine (:mod:`docking.engine.core`),
    the same function :func:`docking.phases.simulate.simulate` evaluates.
    """
    eng = _engine(spec)
    st = eng.structure
    index = np.arange(start, stop, dtype=np.int64)
    n = index.size
    s = ds.sample(eng.dispersions, spec.seed, index)
    val = _values(eng, s, n)
    rec: dict[str, np.ndarray] = {"sample": index}
    rec.update(s.columns)
    P = _parameters(eng, val, n)
    port = None
    if st.maneuver:
        # the port point follows a dispersed latch (or contact) point unless [port] gives it
        points = {k: val[k] for k in ("latch.main_point", "contact.main_point") if k in val}
        port = report.port_frame(eng.scenario, points)
    blocks = []
    for b0 in range(0, n, REDUCE_BLOCK):
        b1 = min(n, b0 + REDUCE_BLOCK)
        block_port = None
        if port is not None:
            r_p = port[0]
            block_port = (r_p[b0:b1] if r_p.ndim == 2 else r_p, port[1])
        blocks.append(_block_records(eng, spec, P[b0:b1], index[b0:b1], block_port))
    for k in blocks[0]:
        rec[k] = blocks[0][k] if len(blocks) == 1 else np.concatenate([r[k] for r in blocks])
    return rec


def _block_records(eng: _Engine, spec: SweepSpec, P, index, port) -> dict[str, np.ndarray]:
    """The output columns of one block of cases (p rows ``P``)."""
    st = eng.structure
    n = index.size
    rec: dict[str, np.ndarray] = {}
    try:
        out = engine.evaluate(
            st, P, outputs=_wanted(st), compiled=eng.compiled, compiler=spec.compiler, index=index
        )
    except RuntimeError as exc:
        raise RuntimeError(f"maneuver: {exc}") from exc
    c = {k.split("_", 1)[1]: out[k] for k in _RECORD_OUTPUTS}
    _finite(c, "contact", index)
    _vector_columns(rec, "contact_impulse", c["impulse"])
    _vector_columns(rec, "contact_torque", c["torque"])
    rec["contact_energy_loss"] = c["energy_loss"].reshape(n)
    if not st.maneuver:
        return rec
    S = st.samples
    if st.model == "torque-free":
        nu0 = out["maneuver_nu"][:, :3]  # ν(0+), the first sample
        after = c["omega0"] - c["Omega0"]
        scale = np.maximum(1.0, np.max(np.abs(nu0), axis=1))
        bad = np.flatnonzero(np.max(np.abs(after - nu0), axis=1) > CONSISTENCY_TOL * scale)
        if bad.size:
            raise InputError(
                "dispersions",
                f"sample {int(index[bad[0]])}: with a torque-free "
                "contact omega0 - Omega0 disagrees with the maneuver's nu(0+)",
            )
    m = {k.split("_", 1)[1]: out[k] for k in _MANEUVER_OUTPUTS if k in out}
    _finite(m, "maneuver", index)
    m = {k: a.reshape(n, S, -1) for k, a in m.items() if k != "rotation_vector_T"}
    cf = m["control_force"].reshape(n, S, st.n_forces, 3) if st.n_forces else None
    theta_T = out["maneuver_rotation_vector_T"]
    _maneuver_columns(rec, theta_T, m["mechanism_force"], m["mechanism_torque"], cf, port)
    if not st.latch:
        return rec
    lt = {k.split("_", 1)[1]: out[k] for k in _LATCH_OUTPUTS}
    _finite(lt, "latch", index)
    _latch_columns(rec, lt)
    return rec


def _maneuver_columns(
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
    rec["peak_mechanism_force"] = _peak(f, 1)
    rec["peak_mechanism_torque"] = _peak(m, 1)
    r_p, C_p = port
    r_p = np.broadcast_to(r_p, (n, 3))[:, None, :]
    if np.array_equal(C_p, _IDENTITY):
        # C_pᵀ x = x up to the sign of zeros, which the norms do not see
        rec["peak_port_force"] = rec["peak_mechanism_force"]
        # n + (-r_p) × f, term by term as report.at_port (np.cross) computes it
        a0, a1, a2 = (-r_p[..., k] for k in range(3))
        f0, f1, f2 = (f[..., k] for k in range(3))
        n0 = m[..., 0] + (a1 * f2 - a2 * f1)
        n1 = m[..., 1] + (a2 * f0 - a0 * f2)
        n2 = m[..., 2] + (a0 * f1 - a1 * f0)
        rec["peak_port_moment"] = _largest(n0, n1, n2, 1)
    else:
        f_p, n_p = report.at_port(r_p, C_p, f, m)
        rec["peak_port_force"] = _peak(f_p, 1)
        rec["peak_port_moment"] = _peak(n_p, 1)
    if control_force is not None:
        rec["peak_control_force"] = _peak(control_force, (1, 2))


_IDENTITY = np.eye(3)


def _peak(x: np.ndarray, over) -> np.ndarray:
    """max over the axes ``over`` of |x| (rows x (..., 3))."""
    return _largest(x[..., 0], x[..., 1], x[..., 2], over)


def _largest(x0, x1, x2, over) -> np.ndarray:
    """max over the axes ``over`` of |(x0, x1, x2)|.

    |x|² is summed left to right as ``np.linalg.norm`` sums three squares (its
    reduction over an axis of length 3), term by term: the same bits, faster."""
    return np.sqrt((x0 * x0 + x1 * x1 + x2 * x2).max(axis=over))


def _latch_columns(rec: dict, lt: Mapping[str, np.ndarray]) -> None:
    n = lt["impulse"].shape[0]
    _vector_columns(rec, "latch_impulse", lt["impulse"])
    _vector_columns(rec, "latch_torque", lt["torque"])
    rec["latch_energy_loss"] = np.asarray(lt["energy_loss"]).reshape(n)
    _vector_columns(rec, "final_rate", lt["OmegaC_T"])


def records(result) -> dict[str, np.ndarray]:
    """The record columns (one row) of a :class:`~docking.simulate.SimulationResult`,
    by the same reductions :func:`run_chunk` applies to the engine's outputs."""
    rec: dict[str, np.ndarray] = {}
    c = result.contact
    _vector_columns(rec, "contact_impulse", np.asarray(c.impulse)[None, :])
    _vector_columns(rec, "contact_torque", np.asarray(c.torque)[None, :])
    rec["contact_energy_loss"] = np.asarray(c.energy_loss).reshape(1)
    if result.maneuver is not None:
        m = result.maneuver
        _maneuver_columns(
            rec,
            m.rotation_vector[None, -1],
            m.mechanism_force[None],
            m.mechanism_torque[None],
            _control_forces(m),
            report.port_frame(result.scenario),
        )
    if result.latch is not None:
        la = result.latch
        _latch_columns(
            rec,
            {
                "impulse": np.asarray(la.impulse)[None, :],
                "torque": np.asarray(la.torque)[None, :],
                "energy_loss": np.asarray(la.energy_loss).reshape(1),
                "OmegaC_T": np.asarray(la.OmegaC_T)[None, :],
            },
        )
    return rec


def _control_forces(m) -> np.ndarray | None:
    """A ManeuverResult's control forces as (1, samples, forces, 3) (None without any)."""
    cf = np.asarray(m.control_force, dtype=float)
    return cf[None] if cf.ndim == 3 and cf.shape[1] else None


def _vector_columns(rec: dict, name: str, a: np.ndarray) -> None:
    rec[name] = np.linalg.norm(a, axis=1)
    for j in range(3):
        rec[f"{name}.{_AXES[j]}"] = np.ascontiguousarray(a[:, j])


def _finite(d: dict, phase: str, index: np.ndarray) -> None:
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


# --------------------------------------------------------------------------
# the sweep
# --------------------------------------------------------------------------


#: Most samples of one sweep.  The summary's exact percentiles keep every key
#: output in memory (80 bytes a sample), so this bounds the sweep's memory;
#: run more with other seeds.
MAX_SWEEP_SAMPLES = 10_000_000

#: Samples whose full records a sweep keeps in memory for the figures (when it
#: does not keep them all): they are i.i.d., so the first ones are a random subset.
PREVIEW_SAMPLES = 200_000

#: Local pool size limit, as a multiple of the core count.
MAX_WORKERS_PER_CORE = 4


@dataclass(frozen=True)
class SweepResult:
    """Per-sample records (columns, one row per sample, in sample order).

    ``columns`` holds every record column, or (a sweep run with
    ``keep="outputs"``) only ``sample`` and the key outputs; ``preview`` then
    holds every column of the first :data:`PREVIEW_SAMPLES` samples.
    """

    columns: dict[str, np.ndarray]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    compiled: bool
    preview: dict[str, np.ndarray] | None = None
    #: The sweep that produced the records (scenario, dispersions, seed), if known.
    spec: SweepSpec | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return int(self.columns["sample"].size)

    def percentiles(self) -> dict[str, dict[str, float]]:
        """output -> {"p50", "p90", "p99", "p99.87", "max"} (numpy's linear percentiles)."""
        return percentiles(self.columns, self.outputs)

    def summary(self) -> str:
        return summary_table(self.columns, self.outputs)

    def for_plots(self) -> SweepResult:
        """The result with every column (the preview when not all were kept)."""
        if self.preview is None:
            return self
        return SweepResult(self.preview, self.inputs, self.outputs, self.compiled, None, self.spec)


def _chunks(samples: int, chunk: int) -> list[tuple[int, int]]:
    return [(a, min(a + chunk, samples)) for a in range(0, samples, chunk)]


def _guided_chunks(samples: int, workers: int) -> list[tuple[int, int]]:
    """Tasks of a quarter of what is left per worker (128 ... 2,000 samples):
    large while much is left (a task costs about a millisecond besides its
    dockings), small at the end, so the workers finish nearly together."""
    parts, a = [], 0
    while a < samples:
        size = max(128, min(2000, math.ceil((samples - a) / (4 * workers))))
        parts.append((a, min(samples, a + size)))
        a = parts[-1][1]
    return parts


def cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def check_workers(workers: Any) -> int:
    """Validate a local pool size: refused above 4x the cores, warned above the cores."""
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise InputError("--workers", f"must be an integer >= 1, got {short(workers)}")
    n = cores()
    if workers > MAX_WORKERS_PER_CORE * n:
        raise InputError(
            "--workers",
            f"{workers} processes on {n} core(s) would only thrash (at most "
            f"{MAX_WORKERS_PER_CORE * n}, {MAX_WORKERS_PER_CORE}x the cores; best: {n})",
        )
    if workers > n:
        import warnings

        warnings.warn(
            f"--workers {workers} is more than the {n} core(s): expect it to be slower, not faster",
            RuntimeWarning,
            stacklevel=3,
        )
    return int(workers)


_SCHEMES = ("tcp", "tls", "ws", "wss", "inproc", "ucx")


def check_scheduler(address: Any) -> str:
    """A Dask scheduler address: ``scheme://host:port`` (no spaces)."""
    import re

    if not isinstance(address, str) or not re.fullmatch(
        rf"(?:{'|'.join(_SCHEMES)})://[^\s/]+/?", address
    ):
        raise InputError(
            "--scheduler",
            f"expected a Dask scheduler address such as tcp://host:8786, got {short(address)}",
        )
    return address


def sweep(
    source: str | Path | Mapping | SweepSpec,
    samples: int,
    *,
    seed: int = 0,
    workers: int | None = 1,
    scheduler: str | None = None,
    chunk: int | None = None,
    progress: bool = False,
    compiled: bool = True,
    compiler: str | None = None,
    out: str | Path | None = None,
    keep: str = "all",
) -> SweepResult:
    """Run a Monte Carlo sweep of ``samples`` dispersed dockings.

    ``workers``: processes of a local pool (``None`` = the core count, 1 = this
    process; more than the cores warns, more than 4x is refused).
    ``scheduler``: address of an existing Dask cluster (``tcp://host:port``),
    which then replaces the local pool.  ``chunk``: samples per task (default:
    a quarter of what is left per worker, 128 to 2,000, so tasks shrink towards
    the end).  Records do not depend on ``workers``, ``scheduler`` or ``chunk``.

    ``out``: a ``.parquet`` or ``.csv`` file the records stream to, chunk by
    chunk in sample order, through a temporary file renamed at the end (an
    interrupted or failed sweep leaves no file).  ``keep="outputs"`` keeps only
    ``sample`` and the key outputs in memory (plus the first
    :data:`PREVIEW_SAMPLES` full records for figures), so memory stays
    bounded; ``keep="all"`` keeps every column.

    An interrupt (KeyboardInterrupt, or SIGTERM turned into one by the CLI)
    cancels the pending chunks and stops the workers before it propagates.
    """
    if (
        isinstance(samples, bool)
        or not isinstance(samples, (int, np.integer))
        or not 1 <= samples <= MAX_SWEEP_SAMPLES
    ):
        raise InputError(
            "--samples",
            f"must be an integer in [1, {MAX_SWEEP_SAMPLES:,}] (the summary holds every "
            f"output in memory; run more sweeps with other --seed), got {short(samples)}",
        )
    if keep not in ("all", "outputs"):
        raise InputError("keep", f"must be 'all' or 'outputs', got {short(keep)}")
    if scheduler is not None:
        scheduler = check_scheduler(scheduler)
    if workers is None:
        workers = cores()
    # with a scheduler, --workers is not used (the cluster has its own): chunks as for a pool
    workers = check_workers(workers) if scheduler is None else cores()
    out_path = None if out is None else check_records_path(out)
    spec = (
        source
        if isinstance(source, SweepSpec)
        else load_spec(source, seed=seed, compiled=compiled, compiler=compiler)
    )
    if chunk is None:
        parts = _guided_chunks(int(samples), workers)
    elif isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise InputError("chunk", f"must be an integer >= 1, got {short(chunk)}")
    else:
        parts = _chunks(int(samples), chunk)
    bar = _progress(int(samples), progress)
    writer = None if out_path is None else _RecordWriter(out_path, spec, int(samples))
    sink = _Sink(parts, writer, keep, bar, workers if scheduler is None else None)
    try:
        if scheduler is not None:
            bar.start()
            _run_dask(spec, parts, scheduler, sink)
        elif workers == 1:
            bar.start()
            for a, b in parts:
                with np.errstate(all="ignore"):  # non-finite results are checked per case
                    rec = run_chunk(spec, a, b)
                sink.add(a, b, rec)
        else:
            _run_pool(spec, parts, workers, sink)
        result = sink.result(_engine(spec).compiled, spec)
        if writer is not None:
            writer.commit()
    except BaseException:
        if writer is not None:
            writer.discard()
        raise
    finally:
        bar.close()
    return result


def _is_output(name: str) -> bool:
    return name.split(".")[0] in OUTPUTS


class _Sink:
    """Takes chunks in completion order; writes and keeps them in sample order."""

    def __init__(self, parts, writer, keep: str, bar, workers: int | None):
        self.starts = [a for a, _ in parts]
        self.total = parts[-1][1]
        self.next = 0
        self.pending: dict[int, tuple[int, dict]] = {}
        self.writer = writer
        self.keep = keep
        self.bar = bar
        self.workers = workers
        self.columns: dict[str, np.ndarray] = {}
        self.preview: dict[str, np.ndarray] | None = None
        self.preview_n = min(PREVIEW_SAMPLES, self.total)
        self.filled = 0
        self.names: list[str] | None = None
        self.t0 = time.perf_counter()
        self.done = 0

    @property
    def backlog(self) -> int:
        """Chunks done but not yet written (they wait for an earlier one)."""
        return len(self.pending)

    def add(self, a: int, b: int, rec: dict) -> None:
        if self.done == 0:  # before anything is written
            self._estimate(b - a)
        self.pending[a] = (b, rec)
        while self.next < len(self.starts) and self.starts[self.next] in self.pending:
            _, r = self.pending.pop(self.starts[self.next])
            self.next += 1
            self._take(r)
        self.done += b - a
        self.bar.update(b - a)

    def _estimate(self, n: int) -> None:
        dt = time.perf_counter() - self.t0
        if self.workers:  # chunks run `workers` at a time
            est = dt * math.ceil(self.total / n / self.workers)
        else:
            est = dt * self.total / n
        if est > 5:
            self.bar.note(
                f"first chunk of {n} samples took {dt:.1f} s: the sweep of {self.total} "
                f"samples should take about {_duration(est)}"
            )

    def _take(self, rec: dict) -> None:
        if self.names is None:
            # preallocated, filled in sample order: no concatenation copy at the end
            self.names = list(rec)
            kept = (
                self.names
                if self.keep == "all"
                else [k for k in self.names if k == "sample" or k in OUTPUTS]
            )
            self.columns = {k: np.empty(self.total, dtype=rec[k].dtype) for k in kept}
            if self.keep != "all":
                n = min(PREVIEW_SAMPLES, self.total)
                self.preview = {k: np.empty(n, dtype=rec[k].dtype) for k in self.names}
        if self.writer is not None:
            self.writer.write(rec)
        a = self.filled
        b = a + len(rec["sample"])
        for k, col in self.columns.items():
            col[a:b] = rec[k]
        if self.preview is not None and a < self.preview_n:
            m = min(b, self.preview_n) - a
            for k, col in self.preview.items():
                col[a : a + m] = rec[k][:m]
        self.filled = b

    def result(self, compiled: bool, spec: SweepSpec | None = None) -> SweepResult:
        assert not self.pending and self.next == len(self.starts) and self.filled == self.total
        names = self.names or []
        outputs = tuple(k for k in OUTPUTS if k in names)
        inputs = tuple(k for k in names if k != "sample" and not _is_output(k))
        return SweepResult(self.columns, inputs, outputs, compiled, self.preview, spec)


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


class _Progress:
    """The progress bar (tqdm when installed, else a line now and then) and notes.

    The bar (and the import of tqdm) starts with :meth:`start`, called once
    the workers run: until then the parent has better use for the CPU."""

    def __init__(self, total: int, enabled: bool):
        self.enabled = enabled
        self.total = total
        self.done = 0
        self.last = 0.0
        self.bar = None
        self.started = False

    def start(self) -> None:
        if self.started:
            return
        self.started = True
        if self.enabled:
            try:
                from tqdm import tqdm
            except ImportError:  # the [sweep] extra is not installed: plain lines
                self.bar = None
            else:
                self.bar = tqdm(
                    total=self.total,
                    initial=self.done,
                    unit="sim",
                    file=sys.stderr,
                    dynamic_ncols=True,
                    mininterval=0.2,
                )

    def update(self, k: int) -> None:
        self.start()
        self.done += k
        if self.bar is not None:
            self.bar.update(k)
        elif self.enabled and time.perf_counter() - self.last > 5:
            self.last = time.perf_counter()
            print(f"{self.done}/{self.total} samples", file=sys.stderr)

    def note(self, text: str) -> None:
        if not self.enabled:
            return
        self.start()
        if self.bar is not None:
            self.bar.write(text, file=sys.stderr)
        else:
            print(text, file=sys.stderr)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _progress(total: int, enabled: bool) -> _Progress:
    return _Progress(total, enabled)


def _worker_init() -> None:
    import signal

    # The parent handles interrupts (and stops the workers): a Ctrl-C sent to
    # the whole process group must not print a traceback from every worker.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A forked worker inherits the parent's handlers (the CLI turns SIGTERM
    # into KeyboardInterrupt): the parent's terminate() must end it.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _chunk_quietly(spec: SweepSpec, a: int, b: int) -> dict[str, np.ndarray]:
    with np.errstate(all="ignore"):  # non-finite results are checked per case
        return run_chunk(spec, a, b)


def _reraise(exc: BaseException, a: int, b: int):
    """A chunk's error in the parent: user errors keep their field and gain the samples."""
    if isinstance(exc, InputError):
        if "sample" in exc.reason or hasattr(exc, "errors"):
            raise exc
        raise InputError(exc.field, f"{exc.reason} (in samples {a}-{b - 1})") from exc
    raise exc


def _stop_pool(ex) -> None:
    """Cancel the queued chunks and stop the workers now (not after the queue)."""
    # ProcessPoolExecutor has no public terminate before Python 3.14; shutdown
    # forgets the processes, so take them first.
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=2)
        if p.is_alive():
            p.kill()
            p.join(timeout=1)


def _run_pool(spec, parts, workers, sink: _Sink) -> None:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    # fork on Linux: a worker starts as a copy of this process, with docking
    # imported and the compiled engine loaded (spawn imports and loads both
    # again in every worker, a third of a second each on 2 cores); elsewhere
    # (macOS frameworks are not fork-safe) spawn
    ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)
    # A bounded window of submitted chunks: memory (chunks done but waiting for
    # an earlier one to be written) stays bounded, and an interrupt has little
    # queued work to cancel.
    window = 2 * workers
    todo = list(parts)
    running: dict = {}
    signals = _DeferredSignals()
    try:
        with signals:
            while todo or running:
                while todo and len(running) + sink.backlog < window:
                    a, b = todo.pop(0)
                    running[ex.submit(_chunk_quietly, spec, a, b)] = (a, b)
                sink.bar.start()  # the workers run (forked at the first submit)
                done, _ = wait(running, timeout=_SIGNAL_POLL, return_when=FIRST_COMPLETED)
                signals.deliver()
                _take_done(done, running, sink, BrokenProcessPool)
    except BaseException:
        _stop_pool(ex)
        raise
    ex.shutdown(wait=True)


#: How often (s) the parent of a pool looks for a deferred interrupt.
_SIGNAL_POLL = 0.1


class _DeferredSignals:
    """SIGINT and SIGTERM held back while the pool loop runs, and delivered
    (:meth:`deliver`) between its steps: an interrupt raised inside
    ``ProcessPoolExecutor.submit`` or ``concurrent.futures.wait`` can leave
    one of their locks held, and stopping the pool then waits on it forever.
    Delivered means re-raised through the handler that was there before (the
    CLI's, or Python's KeyboardInterrupt), so the caller sees what it would
    have.  Outside the main thread (no handlers there) it does nothing."""

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self) -> None:
        self.pending: list[int] = []
        self.old: dict[int, object] = {}

    def __enter__(self) -> _DeferredSignals:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            for name in self.SIGNALS:
                num = getattr(signal, name)
                self.old[num] = signal.signal(num, self._hold)
        return self

    def _hold(self, signum, frame) -> None:
        self.pending.append(signum)

    def _restore(self) -> None:
        import signal

        for num, handler in self.old.items():
            signal.signal(num, handler)
        self.old = {}

    def deliver(self) -> None:
        if self.pending:
            import signal

            self._restore()
            signal.raise_signal(self.pending[0])

    def __exit__(self, *exc) -> None:
        self._restore()


def _take_done(done, running: dict, sink: _Sink, broken: type) -> None:
    """Hand the finished chunks to the sink, in sample order."""
    for f in sorted(done, key=lambda f: running[f][0]):
        a, b = running.pop(f)
        try:
            rec = f.result()
        except broken as exc:
            raise RuntimeError(
                f"a sweep worker died while computing samples {a}-{b - 1} "
                "(killed, or out of memory)"
            ) from exc
        except Exception as exc:  # noqa: BLE001 - re-raised with the samples
            _reraise(exc, a, b)
        sink.add(a, b, rec)


def _run_dask(spec, parts, address, sink: _Sink) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise InputError(
            "--scheduler",
            "needs dask.distributed: pip install 'docking-dynamics[sweep]'",
        ) from exc
    try:
        client = Client(address, timeout="10s")
    except (OSError, ValueError, TypeError) as exc:
        raise InputError("--scheduler", f"cannot connect to {address}: {short(exc, 200)}") from exc
    futs = []
    try:
        futs = [client.submit(_chunk_quietly, spec, a, b, pure=False) for a, b in parts]
        where = {f.key: p for f, p in zip(futs, parts, strict=True)}
        for f in as_completed(futs):
            a, b = where[f.key]
            try:
                rec = f.result()
            except Exception as exc:  # noqa: BLE001 - re-raised with the samples
                _reraise(exc, a, b)
            sink.add(a, b, rec)
    except BaseException:
        if futs:
            client.cancel(futs)
        raise
    finally:
        client.close()


# --------------------------------------------------------------------------
# summary, files, plots
# --------------------------------------------------------------------------


def percentiles(columns: Mapping[str, np.ndarray], outputs) -> dict[str, dict[str, float]]:
    out = {}
    for name in outputs:
        a = np.asarray(columns[name], dtype=float)
        # one partition for every percentile (the same values as one call each)
        values = np.percentile(a, PERCENTILES)
        row = {f"p{p:g}": float(v) for p, v in zip(PERCENTILES, values, strict=True)}
        row["max"] = float(np.max(a))
        out[name] = row
    return out


def summary_table(columns: Mapping[str, np.ndarray], outputs) -> str:
    """Text table: output, p50, p90, p99, p99.87, max."""
    stats = percentiles(columns, outputs)
    heads = ["output", *(f"p{p:g}" for p in PERCENTILES), "max"]
    rows = [[name, *(f"{v:.6g}" for v in stats[name].values())] for name in outputs]
    n = len(next(iter(columns.values())))
    widths = [max(len(r[j]) for r in [heads, *rows]) for j in range(len(heads))]
    lines = [f"{n} samples"]
    lines.append(
        "  ".join(
            h.ljust(w) if j == 0 else h.rjust(w)
            for j, (h, w) in enumerate(zip(heads, widths, strict=True))
        )
    )
    for r in rows:
        lines.append(
            "  ".join(
                c.ljust(w) if j == 0 else c.rjust(w)
                for j, (c, w) in enumerate(zip(r, widths, strict=True))
            )
        )
    return "\n".join(lines)


def check_records_path(path: str | Path, option: str = "--out") -> Path:
    """A records file we can write (suffix, directory, pyarrow for Parquet)."""
    p = Path(path)
    if p.suffix not in (".parquet", ".csv"):
        raise InputError(option, f"must end in .parquet or .csv, got {short(p.name)}")
    _paths.check_output_file(p, option)
    if p.suffix == ".parquet" and not _installed("pyarrow"):
        # found, not imported: the import waits for the first records, while
        # the workers compute
        raise InputError(
            option,
            "writing Parquet needs pyarrow: pip install 'docking-dynamics[sweep]' (or write .csv)",
        )
    return p


def _installed(module: str) -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a module set to None in sys.modules
        return False


class _RecordWriter:
    """Records streamed chunk by chunk to a temporary file, renamed by commit()."""

    def __init__(self, path: Path, spec: SweepSpec | None = None, samples: int | None = None):
        self.path = path
        self.spec, self.samples = spec, samples
        self.tmp = _paths.temporary_beside(path)
        self.names: list[str] | None = None
        self.fh = None
        self.parquet = None

    def write(self, rec: Mapping[str, np.ndarray]) -> None:
        if self.names is None:
            self.names = list(rec)
        if self.path.suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            from docking.io.report import parquet_metadata

            table = pa.table({k: np.asarray(rec[k]) for k in self.names})
            if self.parquet is None:
                # scenario, seed, version and units travel with the records
                meta = parquet_metadata(self.spec, self.names, self.samples)
                self.schema = table.schema.with_metadata(meta)
                # float records do not repeat: dictionary pages cost time and space
                self.parquet = pq.ParquetWriter(self.tmp, self.schema, use_dictionary=False)
            table = table.replace_schema_metadata(self.schema.metadata)
            self.parquet.write_table(table)
            return
        if self.fh is None:
            self.fh = self.tmp.open("w")
            self.fh.write(",".join(self.names) + "\n")
        data = np.column_stack([np.asarray(rec[k], dtype=float) for k in self.names])
        fmt = ["%d" if k == "sample" else "%.17g" for k in self.names]
        np.savetxt(self.fh, data, delimiter=",", fmt=fmt)

    def _close(self) -> None:
        if self.parquet is not None:
            self.parquet.close()
            self.parquet = None
        if self.fh is not None:
            self.fh.close()
            self.fh = None

    def commit(self) -> None:
        self._close()
        _paths.commit(self.tmp, self.path)

    def discard(self) -> None:
        try:
            self._close()
        finally:
            _paths.discard(self.tmp)


def write_records(result: SweepResult, path: str | Path) -> Path:
    """Write the records as Parquet (``.parquet``) or CSV (``.csv``, 17 digits),
    through a temporary file renamed at the end."""
    p = check_records_path(path)
    w = _RecordWriter(p, result.spec, len(result))
    try:
        w.write(result.columns)
        w.commit()
    except BaseException:
        w.discard()
        raise
    return p


def read_records(path: str | Path) -> dict[str, np.ndarray]:
    """Read a records file written by :func:`write_records` or :func:`sweep`."""
    p = Path(path)
    try:
        if p.suffix == ".parquet":
            import pyarrow.parquet as pq

            t = pq.read_table(p)
            return {k: t.column(k).to_numpy() for k in t.column_names}
        with p.open() as fh:
            names = fh.readline().strip().split(",")
        data = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise InputError(str(p), f"not a readable records file: {short(str(exc), 120)}") from exc
    if data.shape[1] != len(names):
        raise InputError(str(p), f"{data.shape[1]} columns but {len(names)} names in the header")
    return {k: data[:, j] for j, k in enumerate(names)}


def write_plots(result: SweepResult, outdir: str | Path, fmt: str = "png") -> list[Path]:
    """One histogram per key output and one scatter against its most correlated input
    (:func:`docking.io.sweep_plots.write_plots`)."""
    from docking.io.sweep_plots import write_plots as _write

    return _write(result, outdir, fmt)


__all__ = [
    "OUTPUTS",
    "PERCENTILES",
    "SweepResult",
    "SweepSpec",
    "dispersed_scenario",
    "load_spec",
    "percentiles",
    "read_records",
    "records",
    "run_chunk",
    "summary_table",
    "sweep",
    "MAX_SWEEP_SAMPLES",
    "check_records_path",
    "write_plots",
    "write_records",
]
