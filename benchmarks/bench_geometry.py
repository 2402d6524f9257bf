"""Length + moment arms of every muscle over a 10,000-pose grid (Monsabert 2018 wrist).

Prints muscle·pose evaluations per second for the vectorised call, beside a plain
per-pose Python loop over the same code, measured in the same run.

Run: ``python benchmarks/bench_geometry.py [--poses 10000]``
"""

from __future__ import annotations

import argparse
import os
import platform

import numpy as np

import carpus
from _timing import best_of  # benchmarks/ is on sys.path when a script runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--poses", type=int, default=10_000)
    parser.add_argument("--loop-poses", type=int, default=300)
    args = parser.parse_args()
    model = carpus.load_model("monsabert2018")
    side = int(round(np.sqrt(args.poses)))
    fe, rud = np.meshgrid(np.deg2rad(np.linspace(-70, 70, side)), np.deg2rad(np.linspace(-30, 40, side)))
    q = np.column_stack([fe.ravel(), rud.ravel()])
    n_eval = len(q) * model.n_muscles

    carpus.path_geometry(model, q[:10])  # warm-up
    t_vec = best_of(lambda: carpus.path_geometry(model, q), 5)
    sub = q[: args.loop_poses]
    t_loop = best_of(lambda: [carpus.path_geometry(model, qq) for qq in sub], 2) * len(q) / len(sub)

    print(f"machine: {platform.machine()} {platform.processor() or ''}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, numpy {np.__version__}")
    print(f"model: monsabert2018, {model.n_muscles} muscles, {model.n_dof} DoF, 14 cylinders; "
          f"grid {side}x{side} = {len(q)} poses")
    print(f"vectorised : {t_vec * 1e3:8.2f} ms  -> {n_eval / t_vec / 1e6:6.2f} M muscle·pose/s")
    print(f"per-pose loop ({len(sub)} poses, scaled): {t_loop * 1e3:8.1f} ms  -> "
          f"{n_eval / t_loop / 1e6:6.3f} M muscle·pose/s")
    print(f"ratio vectorised / loop: {t_loop / t_vec:.0f}x")


if __name__ == "__main__":
    main()
