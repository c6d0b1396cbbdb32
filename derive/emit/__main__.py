"""``python -m derive.emit [OUTDIR]``: regenerate the emitted tree."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from derive.emit import build_all, render, write_tree
from derive.emit.paper_form import prefetch_examples


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m derive.emit", description=__doc__)
    ap.add_argument("outdir", nargs="?", default="generated", type=Path)
    args = ap.parse_args(argv)
    # The examples fragment depends on derive.examples only: a worker computes
    # it while this process derives the registered forms.
    prefetch_examples()
    files = render(build_all())
    write_tree(args.outdir, files)
    print(f"wrote {len(files)} files to {args.outdir}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
