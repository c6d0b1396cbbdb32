"""Time to the first result of ``docking run paper-example-1`` (no plots).

Wall time from process start to exit, best of ``repeat`` runs, beside the
baseline of a bare interpreter start (``python -c pass``) measured in the same
run; the difference is what the toolkit itself costs.  Target: at most 1.5 s.
"""

from __future__ import annotations

import subprocess
import sys
import time

NAME = "cli"
TARGET_S = 1.5


def _best(cmd: list[str], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        best = min(best, time.perf_counter() - t0)
    return best


def main(repeat: int = 5) -> dict:
    base = _best([sys.executable, "-c", "pass"], repeat)
    run = _best([sys.executable, "-m", "docking", "run", "paper-example-1"], repeat)
    jsn = _best([sys.executable, "-m", "docking", "run", "paper-example-1", "--json", "-"], repeat)
    print("CLI time to first result (process start to exit, best of", repeat, "runs)")
    print(f"  python -c pass (baseline)                 {base * 1e3:8.0f} ms")
    print(f"  docking run paper-example-1               {run * 1e3:8.0f} ms  ({run / base:.1f}x)")
    print(f"  docking run paper-example-1 --json -      {jsn * 1e3:8.0f} ms  ({jsn / base:.1f}x)")
    verdict = "meets" if max(run, jsn) <= TARGET_S else "MISSES"
    print(f"  target <= {TARGET_S:.1f} s: {verdict}")
    return {"baseline_s": base, "run_s": run, "json_s": jsn}


if __name__ == "__main__":
    main()
