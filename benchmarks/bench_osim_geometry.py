"""carpus vs OpenSim on wrist.osim: length + moment arms about flexion and deviation.

Both run in this process on the same kind of pose grid; prints muscle·pose
evaluations per second, the ratio, and the largest disagreement on the poses both
evaluated. OpenSim (``opensim`` 4.6 from PyPI) is timed on a subset and its rate
is taken as constant per pose.

Run: ``python benchmarks/bench_osim_geometry.py [--poses 10000] [--opensim-poses 200]``
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings
from pathlib import Path

import numpy as np

import carpus
from carpus.io.osim import OsimWarning

WRIST = Path(__file__).resolve().parents[2] / "shared" / "data" / "opensim" / "wrist.osim"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, default=WRIST)
    parser.add_argument("--poses", type=int, default=10_000)
    parser.add_argument("--opensim-poses", type=int, default=200)
    args = parser.parse_args()
    import opensim as osim

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        model = carpus.load_model(str(args.model))
    side = int(round(np.sqrt(args.poses)))
    fe, dev = np.meshgrid(np.linspace(-1.22, 1.22, side), np.linspace(-0.43, 0.61, side))
    q = np.tile(model.coordinate_default, (fe.size, 1))
    jf, jd = model.coordinate("flexion"), model.coordinate("deviation")
    q[:, jf], q[:, jd] = fe.ravel(), dev.ravel()
    n_mus = model.n_muscles

    carpus.path_geometry(model, q[:10])
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        geom = carpus.path_geometry(model, q)
        times.append(time.perf_counter() - t0)
    t_carpus = min(times)

    om = osim.Model(str(args.model))
    state = om.initSystem()
    cs, ms = om.getCoordinateSet(), om.getMuscles()
    c_f, c_d = cs.get("flexion"), cs.get("deviation")
    sub = np.random.default_rng(0).choice(len(q), args.opensim_poses, replace=False)
    order = [model.muscle(ms.get(i).getName()) for i in range(ms.getSize())]
    worst = 0.0
    t0 = time.perf_counter()
    for k in sub:
        c_f.setValue(state, float(q[k, jf]), False)
        c_d.setValue(state, float(q[k, jd]), False)
        om.assemble(state)
        om.realizePosition(state)
        for i in range(ms.getSize()):
            mus = ms.get(i)
            ref = (mus.getLength(state), mus.computeMomentArm(state, c_f), mus.computeMomentArm(state, c_d))
            ours = (geom.length[k, order[i]], geom.moment_arms[k, order[i], jf], geom.moment_arms[k, order[i], jd])
            worst = max(worst, *(abs(a - b) for a, b in zip(ref, ours, strict=True)))
    t_osim = (time.perf_counter() - t0) / len(sub) * len(q)

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}, opensim {osim.__version__}")
    print(f"model: {args.model.name}, {n_mus} muscles, {model.n_dof} independent coordinates "
          f"({len(model.all_coordinate_names) - model.n_dof} coupled), {model.n_segments} segments")
    print(f"carpus : {len(q)} poses in {t_carpus * 1e3:.1f} ms -> {len(q) * n_mus / t_carpus / 1e6:.2f} M muscle·pose/s")
    print(f"OpenSim: {len(sub)} poses, scaled to {len(q)}: {t_osim:.1f} s -> {len(q) * n_mus / t_osim:.0f} muscle·pose/s")
    print(f"ratio carpus / OpenSim: {t_osim / t_carpus:.0f}x")
    print(f"largest |difference| (length, moment arms) on the shared poses: {worst:.2e} m")


if __name__ == "__main__":
    main()
