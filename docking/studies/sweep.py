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
3. the records (:mod:`docking.studies.sweep_records`): norms and components of
   the loads, θ_T, peak mechanism, port (:func:`docking.io.report.at_port`) and
   control loads.

Records stream to Parquet or CSV (:mod:`docking.studies.records_file`).
Chunks run (:mod:`docking.studies.pool`) in this process (``workers=1``), in a
local pool of processes (``workers=K``), or on an existing Dask cluster
(``scheduler="tcp://..."``).
Workers import only ``docking`` (never sympy).
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from docking.engine import api as engine
from docking.io import report, schema
from docking.io.scenario import (
    CONSISTENCY_TOL,
    Scenario,
    builtin_dict,
    builtin_names,
    read_toml,
)
from docking.model.interrupts import keeps_interrupts
from docking.model.rotations import axis_angle, relative_rotation
from docking.model.validate import InputError, short
from docking.studies import dispersions as ds
from docking.studies import pool
from docking.studies import records_file as rf
from docking.studies import sweep_records as rc
from docking.studies.pool import cores
from docking.studies.records_file import check_records_path, read_records, write_records
from docking.studies.sweep_records import records
from docking.studies.sweep_summary import PERCENTILES, percentiles, summary_table, wilson

#: Deepest nesting of a scenario dict given to :func:`load_spec`.
MAX_SPEC_DEPTH = 32


#: Key outputs (scalars): name -> description [unit] (``docking.io.schema.OUTPUTS``).
OUTPUTS: dict[str, str] = {k: f"{text} [{unit}]" for k, (unit, text) in schema.OUTPUTS.items()}
_CONTACT_ONLY = ("contact_impulse", "contact_torque", "contact_energy_loss")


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
        d, name = _plain(read_toml(p), "", 0), p.stem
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
        return {str(k): _plain(val, f"{key}.{k}".lstrip("."), depth + 1) for k, val in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(val, f"{key}[{j}]", depth + 1) for j, val in enumerate(x)]
    if isinstance(x, (np.ndarray, np.generic)):
        if x.dtype.kind not in "iuf":  # bools, strings, ...: refused by the scenario checks
            return x.tolist()
        return np.asarray(x, dtype=float).tolist()
    if x is None or isinstance(x, (str, int, float)):
        return x
    what = "expected a number, a string, a boolean, an array or a table"  # not a date, Decimal...
    raise InputError(key or "scenario", f"{short(x)} is a {type(x).__name__}: {what}")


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
    structure: engine.Structure | None  # None: a compliant contact (no batch engine)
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
    if sc.contact.model == "compliant":  # no batch engine: one simulate() a case
        return _Engine(spec, sc, disp, None)
    engine.refuse_mechanism(sc, "sweeps")
    if not engine.supports(sc):
        raise InputError("maneuver", "a sweep needs a maneuver given by profiles and ControlForces")
    st = engine.structure(sc)
    # builds (and compiles, once per machine) the function run_chunk evaluates, now
    ok = engine.prepare(st, _wanted(st), spec.compiled, spec.compiler)
    return _Engine(spec, sc, disp, st, ok)


def engine_outputs(st: engine.Structure) -> list[str]:
    """The engine outputs a sweep of this structure evaluates (its compiled
    function is keyed by them: ``docking compile`` builds it ahead of time)."""
    return _wanted(st)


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
    if st.model == "impact":
        wanted += _IMPACT_OUTPUTS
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
    if ct.model == "impact":  # the impact's own inputs; q̇_c and ν0 are its outputs
        for k in ("normal", "restitution", "friction"):
            nominal[f"contact.{k}"] = getattr(ct, k)
        if mvs is not None:
            nominal["maneuver.duration"] = mvs.duration
            nominal["maneuver.gravity"] = mvs.gravity
    elif mvs is None:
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
    # (after an impact the from-contact start is computed from each case's impact
    # in the engine: nothing to refuse)
    from_contact = "from-contact" in (mvs.translation, mvs.rotation) if mvs is not None else False
    if st.model != "impact" and eng.dispersions and from_contact:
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
#: Engine outputs of an impact's record columns (:func:`impact_columns`).
_IMPACT_OUTPUTS = (
    "contact_normal_impulse",
    "contact_friction_impulse",
    "contact_separation_velocity",
    "contact_energy_loss_friction",
)


def impact_columns(rec: dict, out: Mapping[str, np.ndarray], normal: np.ndarray) -> None:
    """An impact's record columns: ``contact_normal_impulse`` [N s],
    ``contact_friction_impulse`` (|.| and components) [N s],
    ``contact_energy_loss_friction`` [J] and ``contact_separating`` (1.0 where
    u+ . n > 0, else 0.0), from the engine's outputs and each case's normal
    (n, 3)."""
    n = normal.shape[0]
    rec["contact_normal_impulse"] = out["contact_normal_impulse"].reshape(n)
    rc.vector_columns(rec, "contact_friction_impulse", out["contact_friction_impulse"])
    rec["contact_energy_loss_friction"] = out["contact_energy_loss_friction"].reshape(n)
    sep = np.einsum("ij,ij->i", out["contact_separation_velocity"], normal) > 0
    rec["contact_separating"] = sep.astype(float)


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
    rec: dict[str, np.ndarray] = {"sample": index}
    rec.update(s.columns)
    if st is None:  # compliant
        return {**rec, **rc.capture_chunk(spec.scenario, spec.name, s.values, index)}
    val = _values(eng, s, n)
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
    rc.finite(c, "contact", index)
    rc.vector_columns(rec, "contact_impulse", c["impulse"])
    rc.vector_columns(rec, "contact_torque", c["torque"])
    rec["contact_energy_loss"] = c["energy_loss"].reshape(n)
    if st.model == "impact":
        sl = {s.name: s for s in engine.layout(st)}["normal"]
        impact_columns(rec, out, P[:, sl.start : sl.stop])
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
    rc.finite(m, "maneuver", index)
    m = {k: a.reshape(n, S, -1) for k, a in m.items() if k != "rotation_vector_T"}
    cf = m["control_force"].reshape(n, S, st.n_forces, 3) if st.n_forces else None
    theta_T = out["maneuver_rotation_vector_T"]
    rc.maneuver_columns(rec, theta_T, m["mechanism_force"], m["mechanism_torque"], cf, port)
    if not st.latch:
        return rec
    lt = {k.split("_", 1)[1]: out[k] for k in _LATCH_OUTPUTS}
    rc.finite(lt, "latch", index)
    rc.latch_columns(rec, lt)
    return rec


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


@keeps_interrupts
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
        scheduler = pool.check_scheduler(scheduler)
    if workers is None:
        workers = pool.cores()
    # with a scheduler, --workers is not used (the cluster has its own): chunks as for a pool
    workers = pool.check_workers(workers) if scheduler is None else pool.cores()
    out_path = None if out is None else rf.check_records_path(out)
    spec = (
        source
        if isinstance(source, SweepSpec)
        else load_spec(source, seed=seed, compiled=compiled, compiler=compiler)
    )
    grid = grid_size(spec)
    if samples % grid:
        raise InputError(
            "--samples",
            f"must be a multiple of the {grid} points of the grid dispersions (the full "
            f"factorial, times replicates per point), got {samples}",
        )
    if chunk is None:
        parts = pool.guided_chunks(int(samples), workers)
    elif isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise InputError("chunk", f"must be an integer >= 1, got {short(chunk)}")
    else:
        parts = pool.chunks(int(samples), chunk)
    bar = pool.progress(int(samples), progress)
    writer = None if out_path is None else rf.RecordWriter(out_path, spec, int(samples))
    kept = None if keep == "all" else (lambda k: k == "sample" or k in OUTPUTS)
    local = workers if scheduler is None else None
    sink = pool.Sink(parts, writer, kept, bar, local, PREVIEW_SAMPLES)
    try:
        if scheduler is not None:
            bar.start()
            pool.run_dask(_chunk_quietly, spec, parts, scheduler, sink)
        elif workers == 1:
            bar.start()
            for a, b in parts:
                with np.errstate(all="ignore"):  # non-finite results are checked per case
                    rec = run_chunk(spec, a, b)
                sink.add(a, b, rec)
        else:
            pool.run_pool(_chunk_quietly, spec, parts, workers, sink)
        result = _result(sink, _engine(spec).compiled, spec)
        if writer is not None:
            writer.commit()
    except BaseException:
        if writer is not None:
            writer.discard()
        raise
    finally:
        bar.close()
    return result


def grid_size(spec: SweepSpec | str | Path | Mapping) -> int:
    """G, the points of the full factorial of the sweep's grid dispersions (1: none)."""
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    sc = Scenario.from_dict(spec.scenario, name=spec.name)
    return ds.grid_size(ds.parse(spec.dispersions, sc))


def _is_output(name: str) -> bool:
    return name.split(".")[0] in OUTPUTS


def _result(sink: pool.Sink, compiled: bool, spec: SweepSpec | None = None) -> SweepResult:
    sink.finished()
    names = sink.names or []
    outputs = tuple(k for k in OUTPUTS if k in names)
    inputs = tuple(k for k in names if k not in ("sample", "grid_point") and not _is_output(k))
    return SweepResult(sink.columns, inputs, outputs, compiled, sink.preview, spec)


def _chunk_quietly(spec: SweepSpec, a: int, b: int) -> dict[str, np.ndarray]:
    with np.errstate(all="ignore"):  # non-finite results are checked per case
        return run_chunk(spec, a, b)


# --------------------------------------------------------------------------
# summary, files, plots
# --------------------------------------------------------------------------


def write_plots(
    result: SweepResult, outdir: str | Path, fmt: str = "png", map_keys=None
) -> list[Path]:
    """One histogram per key output and one scatter against its most correlated input,
    and a compliant contact's capture map (:func:`docking.io.sweep_plots.write_plots`)."""
    from docking.io.sweep_plots import write_plots as _write

    return _write(result, outdir, fmt, map_keys)


__all__ = [
    "OUTPUTS",
    "PERCENTILES",
    "SweepResult",
    "SweepSpec",
    "dispersed_scenario",
    "grid_size",
    "load_spec",
    "percentiles",
    "read_records",
    "records",
    "run_chunk",
    "summary_table",
    "sweep",
    "wilson",
    "MAX_SWEEP_SAMPLES",
    "check_records_path",
    "cores",
    "write_plots",
    "write_records",
]
