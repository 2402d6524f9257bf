"""carpus vs MuJoCo on the same job: tendon lengths and moment arms of the Monsabert wrist.

The model is ``monsabert2018`` with one wrapping cylinder per muscle (C_flex; MuJoCo wraps
one geom between two sites), written for MuJoCo by :func:`carpus.io.mjcf_write.write_mjcf`.
Both compute, for every pose of a grid over the paper's range, the 7 tendon lengths and
their moment arms about flexion and deviation (MuJoCo: ``mj_kinematics``, ``mj_comPos``
and ``mj_tendon`` per pose, ``ten_length`` and ``-ten_J``, through
:func:`carpus.io.mjcf_write.mujoco_path_geometry`, whose time includes loading the MJCF
text once; carpus: one batched ``path_geometry`` call). Prints muscle·pose evaluations per second, the ratio and the
largest difference.

Run: ``python benchmarks/bench_mujoco.py [--poses 10000]``
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

import carpus
from _timing import best_of  # benchmarks/ is on sys.path when a script runs
from carpus.io.mjcf_write import mjcf_document, mujoco_path_geometry
from carpus.models import model_spec
from carpus.models.variants import with_cylinders


def main() -> None:
    import mujoco

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--poses", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    spec = with_cylinders(model_spec("monsabert2018"), "_flex")
    model = carpus.compile(spec)
    xml = mjcf_document(spec)
    side = int(round(np.sqrt(args.poses)))
    fe, dev = np.meshgrid(np.deg2rad(np.linspace(-70, 70, side)), np.deg2rad(np.linspace(-20, 20, side)))
    poses = np.column_stack([fe.ravel(), dev.ravel()])
    n_eval = len(poses) * model.n_muscles

    t0 = time.perf_counter()
    carpus.path_geometry(model, poses[:10])
    first = time.perf_counter() - t0
    t_carpus = best_of(lambda: carpus.path_geometry(model, poses), args.repeats)
    t_mujoco = best_of(lambda: mujoco_path_geometry(xml, model, poses), args.repeats)
    g = carpus.path_geometry(model, poses)
    lengths, arms = mujoco_path_geometry(xml, model, poses)

    import numba

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores ({numba.get_num_threads()} numba threads), "
          f"Python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}, "
          f"mujoco {mujoco.__version__}")
    print(f"model: monsabert2018 with one cylinder per muscle (C_flex), {model.n_muscles} tendons, "
          f"{model.n_dof} hinges; {len(poses)} poses over FE -70..70 x RUD -20..20 deg")
    print("muscle·pose/s = length + moment arms about both coordinates, per second")
    print(f"carpus path_geometry (batched): {t_carpus * 1e3:8.1f} ms -> {n_eval / t_carpus / 1e6:6.2f} M muscle·pose/s"
          f" (first call {first:.2f} s)")
    print(f"MuJoCo per-pose loop          : {t_mujoco * 1e3:8.1f} ms -> {n_eval / t_mujoco / 1e6:6.2f} M muscle·pose/s")
    print(f"ratio carpus / MuJoCo: {t_mujoco / t_carpus:.1f}x; largest |difference|: lengths "
          f"{np.max(np.abs(g.length - lengths)):.1e} m, moment arms {np.max(np.abs(g.moment_arms - arms)):.1e} m")


if __name__ == "__main__":
    main()
