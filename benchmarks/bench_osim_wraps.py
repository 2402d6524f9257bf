"""carpus vs OpenSim on arm26.osim: muscles over OpenSim wrap objects (OpenSim's rules).

All 6 muscles (5 over WrapCylinders / a WrapEllipsoid, one straight), length + moment
arms about both coordinates, over a grid of poses. Times, in this process:

- carpus, compiled (``carpus.path_geometry``, numba, threads) over ``--poses`` poses;
- OpenSim 4.6 (``getLength`` + ``computeMomentArm`` for both coordinates) on a random
  subset of ``--opensim-poses``, its rate taken as constant per pose;
- carpus's plain-Python reference (``OsimWrappedPathSet.evaluate(backend="python")``)
  on ``--python-poses`` poses.

Prints muscle·pose evaluations per second, the ratios, and the largest disagreements
on the poses evaluated by several.

Run: ``python benchmarks/bench_osim_wraps.py [--poses 20000] [--opensim-poses 300]
[--python-poses 200] [-o FILE]``; it also writes every figure to
``benchmarks/results/osim_wraps.json`` (strict JSON; what could not be measured is a
``skipped`` record with its reason). The OpenSim baseline is like for like: the same
model file, muscles, poses and outputs (length and both moment arms), in double
precision; OpenSim's time includes ``assemble`` + ``realizePosition`` per pose, which its
moment arms need. Its rate is taken as constant per pose (timed on a random subset).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from _timing import best_of, machine, skipped, write_json  # benchmarks/ is on sys.path

import carpus
from carpus.geometry.osim_wrap import OsimWrappedPathSet
from carpus.io.osim import OsimWarning

RESULTS = Path(__file__).parent / "results" / "osim_wraps.json"

ARM26 = Path(__file__).resolve().parents[2] / "shared" / "data" / "opensim" / "arm26.osim"
COORDS = ("r_shoulder_elev", "r_elbow_flex")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=ARM26)
    parser.add_argument("--poses", type=int, default=20_000)
    parser.add_argument("--opensim-poses", type=int, default=300)
    parser.add_argument("--python-poses", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    info = machine(baselines=("opensim",))
    why = None
    if not args.model.is_file():
        why = f"{args.model} not found (OpenSim's arm26.osim is needed)"
    else:
        try:
            import opensim as osim
        except ImportError:
            why = "the opensim package (4.6) is not installed"
    if why is not None:
        print(f"skipped: {why}")
        write_json({"machine": info, "status": "skipped", "reason": why,
                    "carpus": skipped(why), "opensim": skipped(why)}, args.output)
        return 0

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        model = carpus.load_model(str(args.model))
    jc = [model.coordinate(c) for c in COORDS]
    side = round(np.sqrt(args.poses))
    lo, hi = model.coordinate_range[jc, 0], model.coordinate_range[jc, 1]
    a, b = np.meshgrid(np.linspace(lo[0], hi[0], side), np.linspace(lo[1], hi[1], side),
                       indexing="ij")
    q = np.tile(model.coordinate_default, (a.size, 1))
    q[:, jc[0]], q[:, jc[1]] = a.ravel(), b.ravel()
    n_pose, n_mus = len(q), model.n_muscles
    wrapped = next(s for s in model.paths if isinstance(s, OsimWrappedPathSet))
    rng = np.random.default_rng(0)

    # carpus, compiled (the first call compiles, or loads numba's cache)
    t0 = time.perf_counter()
    carpus.path_geometry(model, q[:10])
    t_first = time.perf_counter() - t0
    geom = carpus.path_geometry(model, q)
    t_carpus = best_of(lambda: carpus.path_geometry(model, q), args.repeats)
    t_serial = best_of(lambda: wrapped.evaluate(model, q, None, backend="serial"), 1)
    t_parallel = best_of(lambda: wrapped.evaluate(model, q, None, backend="parallel"), 1)

    # the plain-Python reference
    sub_py = rng.choice(n_pose, args.python_poses, replace=False)
    t0 = time.perf_counter()
    ref = wrapped.evaluate(model, q[sub_py], None, backend="python")
    t_python = (time.perf_counter() - t0) / len(sub_py) * n_pose
    cols = wrapped.muscles
    worst_py = max(np.max(np.abs(ref.length - geom.length[sub_py][:, cols])),
                   np.max(np.abs(ref.moment_arms - geom.moment_arms[sub_py][:, cols])))

    # OpenSim 4.6
    cwd = os.getcwd()
    os.chdir(os.environ.get("TMPDIR", "/tmp"))  # OpenSim writes opensim.log here
    try:
        om = osim.Model(str(args.model))
        state = om.initSystem()
    finally:
        os.chdir(cwd)
    cs, ms = om.getCoordinateSet(), om.getMuscles()
    oc = [cs.get(c) for c in COORDS]
    order = [model.muscle(ms.get(i).getName()) for i in range(ms.getSize())]
    sub = rng.choice(n_pose, args.opensim_poses, replace=False)
    out = np.empty((len(sub), ms.getSize(), 3))
    t0 = time.perf_counter()
    for k, p in enumerate(sub):
        for c, j in zip(oc, jc, strict=True):
            c.setValue(state, float(q[p, j]), False)
        om.assemble(state)
        om.realizePosition(state)
        for i in range(ms.getSize()):
            mus = ms.get(i)
            out[k, i] = (mus.getLength(state), mus.computeMomentArm(state, oc[0]),
                         mus.computeMomentArm(state, oc[1]))
    t_osim = (time.perf_counter() - t0) / len(sub) * n_pose
    ours = np.stack([geom.length[sub][:, order], geom.moment_arms[sub][:, order, jc[0]],
                     geom.moment_arms[sub][:, order, jc[1]]], axis=-1)
    worst_osim = float(np.max(np.abs(ours - out)))

    info["load_average_end"] = list(os.getloadavg())
    import numba

    def rate(t: float, muscles: int = n_mus) -> float:
        return n_pose * muscles / t

    n_w = len(cols)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores "
          f"({numba.get_num_threads()} numba threads), Python {platform.python_version()}, "
          f"numpy {np.__version__}, numba {numba.__version__}, opensim {osim.__version__}")
    print(f"model: {args.model.name}, {n_mus} muscles ({n_w} over OpenSim wrap objects), "
          f"{model.n_dof} coordinates; {n_pose} poses on a grid over the coordinate ranges")
    print("muscle·pose/s = length + moment arms about both coordinates, per second")
    print(f"carpus compiled, all {n_mus} muscles: {t_carpus * 1e3:7.1f} ms -> "
          f"{rate(t_carpus):9.0f} muscle·pose/s (first call, compiling or loading the "
          f"cache: {t_first:.1f} s)")
    print(f"  its {n_w} wrapped muscles alone: {rate(t_serial, n_w):9.0f} muscle·pose/s serial, "
          f"{rate(t_parallel, n_w):9.0f} parallel")
    print(f"OpenSim 4.6, all {n_mus} muscles  : {len(sub)} poses, scaled {t_osim:6.1f} s -> "
          f"{rate(t_osim):9.0f} muscle·pose/s ({n_pose / t_osim:.0f} poses/s)")
    print(f"carpus Python reference ({n_w})   : {len(sub_py)} poses, scaled {t_python:6.1f} s -> "
          f"{rate(t_python, n_w):9.0f} muscle·pose/s")
    print(f"ratios: compiled / OpenSim {t_osim / t_carpus:.0f}x (all muscles); compiled / "
          f"Python reference {t_python / t_parallel:.0f}x (wrapped muscles, parallel), "
          f"{t_python / t_serial:.0f}x (serial)")
    print(f"largest |difference| on the shared poses: vs OpenSim {worst_osim:.1e} m, "
          f"vs the Python reference {worst_py:.1e} m")
    write_json({
        "machine": info,
        "sizes": {"model": args.model.name, "muscles": n_mus, "wrapped_muscles": n_w,
                  "coordinates": model.n_dof, "varied": list(COORDS), "grid_side": side,
                  "poses": n_pose, "opensim_poses": len(sub), "python_poses": len(sub_py),
                  "repeats": args.repeats, "outputs": "length + moment arms about both"},
        "carpus": {"compiled_s": t_carpus, "muscle_pose_per_s": rate(t_carpus),
                   "first_call_s": t_first, "numba_threads": numba.get_num_threads(),
                   "wrapped_serial_muscle_pose_per_s": rate(t_serial, n_w),
                   "wrapped_parallel_muscle_pose_per_s": rate(t_parallel, n_w)},
        "opensim": {"label": "OpenSim 4.6 getLength + computeMomentArm x2 per muscle, "
                             "assemble + realizePosition per pose",
                    "scaled_s": t_osim, "muscle_pose_per_s": rate(t_osim),
                    "poses_per_s": n_pose / t_osim},
        "python_reference": {"scaled_s": t_python, "muscle_pose_per_s": rate(t_python, n_w)},
        "ratios": {"carpus_vs_opensim": t_osim / t_carpus,
                   "compiled_parallel_vs_python_reference": t_python / t_parallel,
                   "compiled_serial_vs_python_reference": t_python / t_serial},
        "agreement_worst_m": {"vs_opensim": worst_osim, "vs_python_reference": worst_py},
    }, args.output)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
