"""carpus vs OpenSim 4.6, lengths and moment arms about every coordinate, in one run.

Two models: ``wrist.osim`` (25 muscles, flexion x deviation grid) and MoBL-ARMS 4.1
(``MOBL_ARMS_41.osim``, 50 muscles over 7 coordinates with 13 couplers; 11 muscles
wrap tori, 17 have moving points), random poses inside the coordinate ranges. Both
run in this process; OpenSim is timed on a subset of the poses (its cost per pose is
constant) and its rate scaled. A rate counts muscle·poses per second, each with its
length and its moment arms about every independent coordinate. Also reported: the
largest disagreement on the shared poses (lengths; moment arms where OpenSim's
``computeMomentArm`` is exact: muscles without moving points). carpus is timed on all
numba threads and again on one (``ratio_1_thread``); OpenSim runs on one. The load
averages at the start and end of the run are stored with the figures: on a shared
machine both sides slow down, the ratio (measured in the same run) less than each.

OpenSim's dependent (coupled) coordinates are set from its own coupler functions, not
by ``assemble`` (whose tolerance would blur the comparison); wrist.osim's are assembled
and its moment arms taken about flexion and deviation only, as before (its figures are
comparable with earlier runs).

Run: ``python benchmarks/bench_osim_geometry.py [--poses 10000] [--opensim-poses 200]
[--mobl-poses 2000] [--mobl-opensim-poses 40]``; writes
``benchmarks/results/osim_geometry.json``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _timing import ROOT, best_of, machine, skipped, write_json

import carpus
from carpus.io.osim import OsimWarning, read_osim
from carpus.spec import MovingPathPointSpec

DATA = ROOT.parent / "shared" / "data" / "opensim"
RESULTS = ROOT / "benchmarks" / "results" / "osim_geometry.json"
sys.path.insert(0, str(ROOT / "tests"))  # the OpenSim coupler helpers: tests/opensim_couplers.py
from opensim_couplers import coupler_table, set_coupled  # noqa: E402


def _load(path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        spec = read_osim(path)
    return spec, carpus.compile(spec)


def measure(osim, path: Path, q: np.ndarray, n_osim: int, assemble: bool,
            arm_coordinates: tuple[str, ...] | None = None) -> dict:
    """Time both on ``path`` at poses ``q``; OpenSim's moment arms about ``arm_coordinates``
    (default: every independent coordinate), carpus's about all of them."""
    spec, model = _load(path)
    n_mus = model.n_muscles
    carpus.path_geometry(model, q[:10])  # compiled kernels loaded
    threads = numba.get_num_threads()
    t_carpus = best_of(lambda: carpus.path_geometry(model, q), 3)
    numba.set_num_threads(1)  # the same code on one thread
    try:
        t_carpus_1 = best_of(lambda: carpus.path_geometry(model, q), 2)
    finally:
        numba.set_num_threads(threads)
    geom = carpus.path_geometry(model, q)
    exact = np.array([not any(isinstance(p, MovingPathPointSpec) for p in m.path.points)
                      if hasattr(m.path, "points") else True for m in spec.muscles])

    om = osim.Model(str(path))
    state = om.initSystem()
    cs, ms = om.getCoordinateSet(), om.getMuscles()
    coords = [cs.get(n) for n in model.coordinate_names]
    arm_names = tuple(model.coordinate_names) if arm_coordinates is None else arm_coordinates
    arm_coords = [cs.get(n) for n in arm_names]
    arm_cols = [model.coordinate(n) for n in arm_names]
    couplers = [] if assemble else coupler_table(osim, om)
    muscles = [ms.get(n) for n in model.muscle_names]
    sub = np.random.default_rng(0).choice(len(q), min(n_osim, len(q)), replace=False)
    worst_len = worst_arm = 0.0
    t0 = time.perf_counter()
    for k in sub:
        values = {}
        for c, v in zip(coords, q[k], strict=True):
            c.setValue(state, float(v), False)
            values[c.getName()] = float(v)
        if assemble:
            om.assemble(state)
        set_coupled(osim, cs, state, couplers, values)
        om.realizePosition(state)
        for i, mus in enumerate(muscles):
            length = mus.getLength(state)
            arms = [mus.computeMomentArm(state, c) for c in arm_coords]
            worst_len = max(worst_len, abs(length - geom.length[k, i]))
            if exact[i]:
                worst_arm = max(worst_arm, float(np.max(np.abs(np.subtract(arms, geom.moment_arms[k, i, arm_cols])))))
    t_osim = (time.perf_counter() - t0) / len(sub) * len(q)
    tori = sum(type(w).__name__ == "OsimWrapTorusSpec" for w in spec.osim_wrap_objects)
    return {
        "model": path.name, "muscles": n_mus, "coordinates": model.n_dof,
        "coupled_coordinates": len(model.all_coordinate_names) - model.n_dof,
        "tori": tori, "moving_point_muscles": int((~exact).sum()),
        "poses": len(q), "opensim_poses": len(sub), "opensim_moment_arms_about": list(arm_names),
        "carpus_threads": threads,
        "carpus_s": t_carpus, "carpus_muscle_pose_per_s": len(q) * n_mus / t_carpus,
        "carpus_s_1_thread": t_carpus_1,
        "carpus_muscle_pose_per_s_1_thread": len(q) * n_mus / t_carpus_1,
        "opensim_s_scaled": t_osim, "opensim_muscle_pose_per_s": len(q) * n_mus / t_osim,
        "ratio": t_osim / t_carpus, "ratio_1_thread": t_osim / t_carpus_1,
        "max_length_difference_m": worst_len,
        "max_moment_arm_difference_m_exact_muscles": worst_arm,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--poses", type=int, default=10_000, help="wrist.osim grid poses")
    parser.add_argument("--opensim-poses", type=int, default=200)
    parser.add_argument("--mobl-poses", type=int, default=2_000)
    parser.add_argument("--mobl-opensim-poses", type=int, default=40)
    parser.add_argument("--no-json", action="store_true", help="print only")
    args = parser.parse_args()
    import opensim as osim

    osim.Logger.setLevelString("error")
    results: dict = {"machine": machine(("opensim",)), "models": {}}

    wrist = DATA / "wrist.osim"
    if wrist.exists():
        _, model = _load(wrist)
        side = int(round(np.sqrt(args.poses)))
        fe, dev = np.meshgrid(np.linspace(-1.22, 1.22, side), np.linspace(-0.43, 0.61, side))
        q = np.tile(model.coordinate_default, (fe.size, 1))
        q[:, model.coordinate("flexion")], q[:, model.coordinate("deviation")] = fe.ravel(), dev.ravel()
        results["models"]["wrist"] = measure(osim, wrist, q, args.opensim_poses, assemble=True,
                                             arm_coordinates=("flexion", "deviation"))
    else:
        results["models"]["wrist"] = skipped(f"{wrist} not present")

    mobl = DATA / "MOBL_ARMS_41.osim"
    if mobl.exists():
        _, model = _load(mobl)
        lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
        q = lo + (hi - lo) * np.random.default_rng(1).random((args.mobl_poses, model.n_dof))
        results["models"]["mobl_arms"] = measure(osim, mobl, q, args.mobl_opensim_poses,
                                                 assemble=False)
    else:
        results["models"]["mobl_arms"] = skipped(f"{mobl} not present")

    m = results["machine"]
    m["load_average_end"] = list(os.getloadavg())
    print(f"machine: {m['machine']}, {m['cpu_count']} cores, Python {m['python']}, "
          f"numpy {m['numpy']}, opensim {m.get('opensim')}, load {m['load_average_start']} "
          f"-> {m['load_average_end']}")
    for key, r in results["models"].items():
        if "status" in r:
            print(f"{key}: skipped ({r['reason']})")
            continue
        print(f"{r['model']}: {r['muscles']} muscles, {r['coordinates']} coordinates "
              f"({r['coupled_coordinates']} coupled), {r['tori']} tori, "
              f"{r['moving_point_muscles']} muscles with moving points")
        print(f"  carpus : {r['poses']} poses in {r['carpus_s'] * 1e3:.1f} ms -> "
              f"{r['carpus_muscle_pose_per_s'] / 1e6:.3f} M muscle·pose/s "
              f"({r['carpus_threads']} threads); 1 thread {r['carpus_s_1_thread'] * 1e3:.1f} ms")
        print(f"  OpenSim: {r['opensim_poses']} poses, scaled: {r['opensim_s_scaled']:.1f} s -> "
              f"{r['opensim_muscle_pose_per_s']:.0f} muscle·pose/s")
        print(f"  ratio carpus / OpenSim: {r['ratio']:.0f}x ({r['ratio_1_thread']:.0f}x on 1 thread); largest |difference|: length "
              f"{r['max_length_difference_m']:.1e} m, moment arms (muscles without moving "
              f"points) {r['max_moment_arm_difference_m_exact_muscles']:.1e} m")
    if not args.no_json:
        write_json(results, RESULTS)
        print(f"wrote {RESULTS.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
