"""Monte Carlo dispersion sweeps (``docking sweep``).

A sweep runs one scenario many times with the inputs dispersed as its
``[dispersions]`` table says (:mod:`docking.dispersions`).  Samples are
processed in chunks; every chunk is a pure function of (scenario, seed, sample
indices), so the records are identical, bit for bit, whatever the chunking,
the worker count or the scheduler.

Per chunk:

1. the dispersed inputs (counter-based random numbers, vectorised), laid out
   as the docking engine's parameter vector p (:func:`docking.engine.layout`);
2. the engine (:mod:`docking.engine`: contact, Eq. 12, the maneuver's
   integrator and the latch in one CasADi function, compiled to C once per
   machine) called once per case through zero-copy buffers, so a case's
   result does not depend on its chunk-mates and equals, bit for bit,
   :func:`docking.simulate.simulate` of the same dispersed scenario;
3. the records: norms and components of the loads, θ_T, peak mechanism loads.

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
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from docking import dispersions as ds
from docking import engine
from docking._validate import InputError
from docking.profiles import axis_angle, relative_rotation
from docking.scenario import (
    CONSISTENCY_TOL,
    Scenario,
    builtin_dict,
    builtin_names,
    read_toml,
)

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
        d, name = dict(source), ""
    elif isinstance(source, str) and source in builtin_names():
        d, name = builtin_dict(source), source
    else:
        p = Path(source)
        d, name = read_toml(p), p.stem
    table = d.pop("dispersions", {})
    ds.seed_key(seed)  # validates the seed
    spec = SweepSpec(d, table, int(seed), name, compiled, compiler)
    _engine(spec)  # validates scenario and dispersions now, in the caller
    return spec


def dispersed_scenario(spec: SweepSpec, index: int) -> Scenario:
    """Sample ``index`` as an ordinary :class:`~docking.Scenario` (for
    :func:`docking.simulate.simulate`): the reference the batch path must match."""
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
    "maneuver_rotation_vector",
    "maneuver_mechanism_force",
    "maneuver_mechanism_torque",
    "maneuver_nu",
)
_LATCH_OUTPUTS = ("latch_impulse", "latch_torque", "latch_energy_loss", "latch_OmegaC_T")


def run_chunk(spec: SweepSpec, start: int, stop: int) -> dict[str, np.ndarray]:
    """Records of samples ``start`` ... ``stop - 1`` (a pure function of its arguments).

    Each sample is one evaluation of the docking engine (:mod:`docking.engine`),
    the same function :func:`docking.simulate.simulate` evaluates.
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
    m = {k.split("_", 1)[1]: out[k].reshape(n, S, -1) for k in _MANEUVER_OUTPUTS if k in out}
    _finite({k: a.reshape(n, -1) for k, a in m.items()}, "maneuver", index)
    _maneuver_columns(rec, m["rotation_vector"], m["mechanism_force"], m["mechanism_torque"])
    if not st.latch:
        return rec
    lt = {k.split("_", 1)[1]: out[k] for k in _LATCH_OUTPUTS}
    _finite(lt, "latch", index)
    _latch_columns(rec, lt)
    return rec


def _maneuver_columns(rec: dict, rotation_vector, mechanism_force, mechanism_torque) -> None:
    """θ_T and the peak mechanism loads from (n, samples, 3) arrays."""
    rec["theta_T"] = np.linalg.norm(rotation_vector[:, -1], axis=1)
    rec["peak_mechanism_force"] = np.linalg.norm(mechanism_force, axis=2).max(axis=1)
    rec["peak_mechanism_torque"] = np.linalg.norm(mechanism_torque, axis=2).max(axis=1)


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
            rec, m.rotation_vector[None], m.mechanism_force[None], m.mechanism_torque[None]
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


def _vector_columns(rec: dict, name: str, a: np.ndarray) -> None:
    rec[name] = np.linalg.norm(a, axis=1)
    for j in range(3):
        rec[f"{name}.{_AXES[j]}"] = np.ascontiguousarray(a[:, j])


def _finite(d: dict, phase: str, index: np.ndarray) -> None:
    for key, a in d.items():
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


@dataclass(frozen=True)
class SweepResult:
    """Per-sample records (columns, one row per sample, in sample order)."""

    columns: dict[str, np.ndarray]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    compiled: bool

    def __len__(self) -> int:
        return int(self.columns["sample"].size)

    def percentiles(self) -> dict[str, dict[str, float]]:
        """output -> {"p50", "p90", "p99", "p99.87", "max"} (numpy's linear percentiles)."""
        return percentiles(self.columns, self.outputs)

    def summary(self) -> str:
        return summary_table(self.columns, self.outputs)


def _chunks(samples: int, chunk: int) -> list[tuple[int, int]]:
    return [(a, min(a + chunk, samples)) for a in range(0, samples, chunk)]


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
) -> SweepResult:
    """Run a Monte Carlo sweep of ``samples`` dispersed dockings.

    ``workers``: processes of a local pool (``None`` = the core count, 1 = this
    process).  ``scheduler``: address of an existing Dask cluster
    (``tcp://host:port``), which then replaces the local pool.  ``chunk``:
    samples per task (default: about 8 tasks per worker, at most 2,000).
    Records do not depend on ``workers``, ``scheduler`` or ``chunk``.
    """
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise InputError("--samples", f"must be an integer >= 1, got {samples!r}")
    spec = (
        source
        if isinstance(source, SweepSpec)
        else load_spec(source, seed=seed, compiled=compiled, compiler=compiler)
    )
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError("--workers", f"must be an integer >= 1, got {workers!r}")
    if chunk is None:
        chunk = max(64, min(2000, math.ceil(samples / (8 * workers))))
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise InputError("chunk", f"must be an integer >= 1, got {chunk!r}")
    parts = _chunks(int(samples), chunk)
    bar = _progress(int(samples), progress)
    try:
        if scheduler is not None:
            results = _run_dask(spec, parts, scheduler, bar)
        elif workers == 1:
            results = {}
            for a, b in parts:
                results[a] = run_chunk(spec, a, b)
                bar(b - a)
        else:
            results = _run_pool(spec, parts, workers, bar)
    finally:
        bar(None)
    cols = _concatenate([results[a] for a, _ in parts])
    outputs = tuple(k for k in OUTPUTS if k in cols)
    inputs = tuple(k for k in cols if k != "sample" and not _is_output(k))
    return SweepResult(cols, inputs, outputs, _engine(spec).compiled)


def _is_output(name: str) -> bool:
    return name.split(".")[0] in OUTPUTS


def _concatenate(parts: list[dict]) -> dict[str, np.ndarray]:
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _progress(total: int, enabled: bool) -> Callable[[int | None], None]:
    if not enabled:
        return lambda k: None
    from tqdm import tqdm

    bar = tqdm(total=total, unit="sim", file=sys.stderr, dynamic_ncols=True, mininterval=0.2)

    def update(k: int | None) -> None:
        if k is None:
            bar.close()
        else:
            bar.update(k)

    return update


def _worker_init() -> None:
    np.seterr(all="ignore")


def _run_pool(spec, parts, workers, bar) -> dict:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn: workers start clean (no inherited casadi threads or locks)
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init) as ex:
        futs = {ex.submit(run_chunk, spec, a, b): (a, b) for a, b in parts}
        results = {}
        for f in as_completed(futs):
            a, b = futs[f]
            results[a] = f.result()
            bar(b - a)
    return results


def _run_dask(spec, parts, address, bar) -> dict:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise InputError("--scheduler", "needs dask.distributed (pip install distributed)") from exc
    try:
        client = Client(address, timeout="10s")
    except OSError as exc:
        raise InputError("--scheduler", f"cannot connect to {address}: {exc}") from exc
    try:
        futs = [client.submit(run_chunk, spec, a, b, pure=False) for a, b in parts]
        where = {f.key: p for f, p in zip(futs, parts, strict=True)}
        results = {}
        for f in as_completed(futs):
            a, b = where[f.key]
            results[a] = f.result()
            bar(b - a)
    finally:
        client.close()
    return results


# --------------------------------------------------------------------------
# summary, files, plots
# --------------------------------------------------------------------------


def percentiles(columns: Mapping[str, np.ndarray], outputs) -> dict[str, dict[str, float]]:
    out = {}
    for name in outputs:
        a = np.asarray(columns[name], dtype=float)
        row = {f"p{p:g}": float(np.percentile(a, p)) for p in PERCENTILES}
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


def write_records(result: SweepResult, path: str | Path) -> Path:
    """Write the records as Parquet (``.parquet``) or CSV (``.csv``, 17 digits)."""
    p = Path(path)
    cols = result.columns
    if p.suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table({k: np.asarray(v) for k, v in cols.items()}), p)
    elif p.suffix == ".csv":
        names = list(cols)
        data = np.column_stack([np.asarray(cols[k], dtype=float) for k in names])
        fmt = ["%d" if k == "sample" else "%.17g" for k in names]
        np.savetxt(p, data, delimiter=",", header=",".join(names), comments="", fmt=fmt)
    else:
        raise InputError("--out", f"must end in .parquet or .csv, got {p.name!r}")
    return p


def read_records(path: str | Path) -> dict[str, np.ndarray]:
    """Read a records file written by :func:`write_records`."""
    p = Path(path)
    if p.suffix == ".parquet":
        import pyarrow.parquet as pq

        t = pq.read_table(p)
        return {k: t.column(k).to_numpy() for k in t.column_names}
    with p.open() as fh:
        names = fh.readline().strip().split(",")
    data = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
    return {k: data[:, j] for j, k in enumerate(names)}


def most_correlated(columns: Mapping[str, np.ndarray], output: str, inputs) -> str | None:
    """The input with the largest |Pearson correlation| with ``output`` (None if none varies)."""
    y = np.asarray(columns[output], dtype=float)
    if np.ptp(y) == 0:
        return None
    best, best_r = None, -1.0
    for name in inputs:
        x = np.asarray(columns[name], dtype=float)
        if np.ptp(x) == 0:
            continue
        r = abs(float(np.corrcoef(x, y)[0, 1]))
        if np.isfinite(r) and r > best_r:
            best, best_r = name, r
    return best


def write_plots(result: SweepResult, outdir: str | Path, fmt: str = "png") -> list[Path]:
    """One histogram per key output and one scatter against its most correlated input."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    cols = result.columns
    for name in result.outputs:
        y = np.asarray(cols[name], dtype=float)
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.hist(y, bins=60)
        ax.set_xlabel(OUTPUTS[name])
        ax.set_ylabel("samples")
        ax.set_title(f"{name}: p99 {np.percentile(y, 99):.4g}, max {y.max():.4g}")
        fig.tight_layout()
        path = out / f"hist_{name}.{fmt}"
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
        xname = most_correlated(cols, name, result.inputs)
        if xname is None:
            continue
        x = np.asarray(cols[xname], dtype=float)
        r = float(np.corrcoef(x, y)[0, 1])
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.scatter(x, y, s=2, alpha=0.4)
        ax.set_xlabel(xname)
        ax.set_ylabel(OUTPUTS[name])
        ax.set_title(f"{name} vs {xname} (r = {r:.3f})")
        fig.tight_layout()
        path = out / f"scatter_{name}.{fmt}"
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    return written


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
    "write_plots",
    "write_records",
]
