"""``python -m benchmarks [NAME ...] [--cases N] [--repeat R] [--update]``: run the benchmarks
(results in ``benchmarks/out/``; ``--update`` writes the tracked results and README table)."""

from __future__ import annotations

import argparse
import importlib
import inspect
import sys

from benchmarks import MODULES


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    ap.add_argument("names", nargs="*", help="benchmarks to run (default: all in MODULES)")
    ap.add_argument("--cases", type=int, default=None, help="batch size (where applicable)")
    ap.add_argument(
        "--repeat", type=int, default=None, help="runs per side (interleaved; the median is judged)"
    )
    ap.add_argument(
        "--update",
        action="store_true",
        help="write benchmarks/results*.json and the README's table (default: benchmarks/out/)",
    )
    args = ap.parse_args(argv)
    if args.update:
        import benchmarks

        benchmarks.UPDATE = True
    mods = [importlib.import_module(m) for m in MODULES]
    by_name = {getattr(m, "NAME", m.__name__.rsplit(".", 1)[-1]): m for m in mods}
    unknown = sorted(set(args.names) - set(by_name))
    if unknown:
        ap.error(f"unknown benchmark(s) {', '.join(unknown)}; known: {', '.join(by_name)}")
    options = {"cases": args.cases, "repeat": args.repeat}
    missed = []
    for name, mod in by_name.items():
        if args.names and name not in args.names:
            continue
        accepted = inspect.signature(mod.main).parameters
        out = mod.main(**{k: v for k, v in options.items() if v is not None and k in accepted})
        # a benchmark with targets returns its figures (benchmarks.targets)
        if isinstance(out, list):
            missed += [f["name"] for f in out if isinstance(f, dict) and not f.get("met", True)]
        print()
    for name in missed:
        print(f"target missed on the median: {name}", file=sys.stderr)
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
