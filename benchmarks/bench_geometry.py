"""Length + moment arms of every muscle over a pose grid (Monsabert 2018 wrist).

Run ``python benchmarks/bench_geometry.py [--poses 10000] [--loop-poses 300] [-o FILE]``.
Prints, and writes to ``benchmarks/results/geometry.json`` (strict JSON): muscle·pose
evaluations per second of one vectorised ``carpus.path_geometry`` call over the grid,
beside the baseline, a per-pose Python loop calling the same function one pose at a time
(timed on ``--loop-poses`` poses of the grid and scaled to the grid), measured in the
same run. The baseline is like for like: the same model, poses, code and outputs
(lengths and moment arms about both coordinates); only the vectorisation differs. The
largest difference between the two is recorded.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np
from _timing import best_of, machine, write_json  # benchmarks/ is on sys.path when a script runs

import carpus

RESULTS = Path(__file__).parent / "results" / "geometry.json"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=10_000)
    parser.add_argument("--loop-poses", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    info = machine(baselines=())
    model = carpus.load_model("monsabert2018")
    side = round(np.sqrt(args.poses))
    fe, rud = np.meshgrid(np.deg2rad(np.linspace(-70, 70, side)),
                          np.deg2rad(np.linspace(-30, 40, side)))
    q = np.column_stack([fe.ravel(), rud.ravel()])
    n_eval = len(q) * model.n_muscles
    n_cyl = sum(int(getattr(p, "cylinder_radius", np.empty(0)).size) for p in model.paths)

    carpus.path_geometry(model, q[:10])  # warm-up (numba cache load)
    geom = carpus.path_geometry(model, q)
    t_vec = best_of(lambda: carpus.path_geometry(model, q), args.repeats)
    sub = q[: args.loop_poses]
    t_loop_sub = best_of(lambda: [carpus.path_geometry(model, qq) for qq in sub], 2)
    t_loop = t_loop_sub * len(q) / len(sub)
    loop = [carpus.path_geometry(model, qq) for qq in sub]
    worst = max(max(float(np.max(np.abs(g.length - geom.length[i]))),
                    float(np.max(np.abs(g.moment_arms - geom.moment_arms[i]))))
                for i, g in enumerate(loop))
    info["load_average_end"] = list(os.getloadavg())

    print(f"python {info['python']}, {info['cpu_count']} cores, {info['platform']}, "
          f"commit {info['commit']}")
    print(f"model: monsabert2018, {model.n_muscles} muscles, {model.n_dof} DoF, {n_cyl} "
          f"cylinders; grid {side}x{side} = {len(q)} poses")
    print(f"vectorised : {t_vec * 1e3:8.2f} ms  -> {n_eval / t_vec / 1e6:6.2f} M muscle·pose/s")
    print(f"per-pose loop ({len(sub)} poses, scaled): {t_loop * 1e3:8.1f} ms  -> "
          f"{n_eval / t_loop / 1e6:6.3f} M muscle·pose/s")
    print(f"ratio vectorised / loop: {t_loop / t_vec:.0f}x; largest difference {worst:.1e} m")
    write_json({
        "machine": info,
        "sizes": {"model": "monsabert2018", "muscles": model.n_muscles, "dof": model.n_dof,
                  "cylinders": n_cyl, "grid_side": side, "poses": len(q),
                  "loop_poses": len(sub), "repeats": args.repeats,
                  "fe_range_deg": [-70, 70], "rud_range_deg": [-30, 40]},
        "carpus": {"vectorised_s": t_vec, "M_muscle_pose_per_s": n_eval / t_vec / 1e6},
        "baseline": {"label": "per-pose Python loop of carpus.path_geometry (same code, "
                              "model, poses and outputs)",
                     "loop_s_scaled": t_loop, "loop_s_measured": t_loop_sub,
                     "M_muscle_pose_per_s": n_eval / t_loop / 1e6},
        "ratios": {"vectorised_vs_loop": t_loop / t_vec},
        "agreement_worst_m": worst,
    }, args.output)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
