"""Wall time of ``python -c "import carpus"`` with a warm cache, against ``python -c pass``.

Run ``python benchmarks/bench_import.py [--runs 5] [-o FILE]``. Each run starts a fresh
interpreter; the runs of ``pass``, ``import carpus`` and ``import carpus.geometry`` (the
first kernel use: numba and the compiled path kernels load there) alternate, so that the
three see the same machine load. One warm-up run of each fills the bytecode and numba
caches first. Prints, and writes to ``benchmarks/results/import.json`` (strict JSON), the
best and median wall time (s) of each, the time ``import carpus`` adds to a bare
interpreter (best minus best), and the ratio. Issue 14 asks for ``import carpus`` under
1 s. The modules that ``import carpus`` loads are checked in
``tests/test_package.py`` (no numba, scipy or matplotlib), not here.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from _timing import machine, write_json  # benchmarks/ is on sys.path when a script runs

RESULTS = Path(__file__).parent / "results" / "import.json"

#: name -> the code each fresh interpreter runs.
CASES = {"python -c pass": "pass", "import carpus": "import carpus",
         "import carpus.geometry": "import carpus.geometry"}


def _wall(code: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, env=os.environ.copy())
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    info = machine(baselines=())
    for code in CASES.values():  # warm-up: bytecode and numba caches
        _wall(code)
    times: dict[str, list[float]] = {name: [] for name in CASES}
    for _ in range(args.runs):
        for name, code in CASES.items():
            times[name].append(_wall(code))
    summary = {name: {"best_s": min(t), "median_s": statistics.median(t), "runs_s": t}
               for name, t in times.items()}
    base, carpus_ = summary["python -c pass"], summary["import carpus"]
    results = {
        "machine": info,
        "runs": args.runs,
        "wall": summary,
        "carpus_over_bare_interpreter_s": carpus_["best_s"] - base["best_s"],
        "ratio_to_bare_interpreter": carpus_["best_s"] / base["best_s"],
        "goal_s": 1.0,
        "under_goal": carpus_["best_s"] < 1.0,
        "load_average_end": list(os.getloadavg()),
    }
    for name, s in summary.items():
        print(f"{name:24s} best {s['best_s']:.3f} s  median {s['median_s']:.3f} s")
    print(f"import carpus adds {results['carpus_over_bare_interpreter_s']:.3f} s to a bare "
          f"interpreter (x{results['ratio_to_bare_interpreter']:.2f}); goal < 1 s: "
          f"{'met' if results['under_goal'] else 'NOT met'}")
    write_json(results, args.output)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
