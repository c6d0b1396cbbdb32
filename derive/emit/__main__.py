"""``python -m derive.emit [OUTDIR]``: regenerate the emitted tree."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from derive.emit import regenerate, write_tree


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m derive.emit", description=__doc__)
    ap.add_argument("outdir", nargs="?", default="generated", type=Path)
    args = ap.parse_args(argv)
    files = regenerate()
    write_tree(args.outdir, files)
    print(f"wrote {len(files)} files to {args.outdir}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
