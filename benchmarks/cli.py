"""Time to the first result of ``docking run paper-example-1`` (no plots).

Wall time from process start to exit, the median of ``repeat`` runs, beside
the baseline of a bare interpreter start (``python -c pass``) run as often,
interleaved; the difference is what the toolkit itself costs.  Target: at most 1.5 s.
"""

from __future__ import annotations

import subprocess
import sys

from benchmarks import sides

NAME = "cli"
TARGET_S = 1.5


def _run(cmd: list[str]):
    return lambda: subprocess.run(
        cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )


def main(repeat: int = 5) -> dict:
    docking = [sys.executable, "-m", "docking", "run", "paper-example-1"]
    base, run, jsn = sides(
        [
            ("python -c pass", _run([sys.executable, "-c", "pass"])),
            ("docking run paper-example-1", _run(docking)),
            ("docking run paper-example-1 --json -", _run([*docking, "--json", "-"])),
        ],
        repeat,
    )
    print(f"CLI time to first result (process start to exit, median of {repeat} interleaved runs)")
    print(f"  python -c pass (baseline)                 {base.median * 1e3:8.0f} ms")
    for side in (run, jsn):
        print(
            f"  {side.label:41s} {side.median * 1e3:8.0f} ms  ({side.median / base.median:.1f}x;"
            f" {min(side.times) * 1e3:.0f}-{max(side.times) * 1e3:.0f} ms)"
        )
    verdict = "meets" if max(run.median, jsn.median) <= TARGET_S else "MISSES"
    print(f"  target <= {TARGET_S:.1f} s on the median: {verdict}")
    return {"baseline_s": base.median, "run_s": run.median, "json_s": jsn.median}


if __name__ == "__main__":
    main()
