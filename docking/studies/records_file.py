"""Sweep records on disk: Parquet (with the scenario, seed, version and units
as metadata) or CSV (17 significant digits), streamed chunk by chunk through a
temporary file that is renamed at the end."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from docking.io import paths as _paths
from docking.model.validate import InputError, short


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


class RecordWriter:
    """Records streamed chunk by chunk to a temporary file, renamed by commit()."""

    def __init__(self, path: Path, spec=None, samples: int | None = None):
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


def write_records(result, path: str | Path) -> Path:
    """Write the records as Parquet (``.parquet``) or CSV (``.csv``, 17 digits),
    through a temporary file renamed at the end."""
    p = check_records_path(path)
    w = RecordWriter(p, result.spec, len(result))
    try:
        w.write(result.columns)
        w.commit()
    except BaseException:
        w.discard()
        raise
    return p


def read_records(path: str | Path) -> dict[str, np.ndarray]:
    """Read a records file written by :func:`write_records` or
    :func:`docking.studies.sweep.sweep`."""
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


__all__ = ["RecordWriter", "check_records_path", "read_records", "write_records"]
