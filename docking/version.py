"""The package version: one place, read by ``pyproject.toml`` (``dynamic``),
``docking.__version__`` and the self-describing outputs (JSON ``meta``,
Parquet metadata)."""

VERSION = "0.1.0"

__all__ = ["VERSION"]
