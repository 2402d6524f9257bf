"""Static optimisation throughput: carpus (three QP backends) vs OpenSim's StaticOptimization.

Monsabert 2018's task (FE = 70° sin 2πt, 1 s) on the built-in 7-muscle wrist at 100 Hz and
10 kHz, with and without the JRF direction limits; then the same task on OpenSim's
6-muscle ``wrist_hand_wrist6.osim`` in carpus and in OpenSim 4.6, in this run.

Run: ``python benchmarks/bench_static_opt.py [--skip-opensim]``
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import carpus
from carpus.dynamics.gravity import gravity_vector
from carpus.dynamics.motion import motion_from_table, sine_motion
from carpus.geometry.kinematics import expand_coordinates
from carpus.io import read_table, table_from_arrays, write_table
from carpus.io.osim import OsimWarning
from carpus.optimization import (
    ClarabelSolver,
    JointReactionLimits,
    OsqpSolver,
    ProxsuiteSolver,
    StaticOptimizationProblem,
    static_optimization,
)

WRIST6 = Path(__file__).resolve().parents[2] / "shared" / "data" / "opensim" / "wrist_hand_wrist6.osim"


def timed(fn, repeats=3):
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--skip-opensim", action="store_true")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    model = carpus.load_model("monsabert2018")
    g = gravity_vector(model, "palm-down")
    jrf = JointReactionLimits.monsabert2018()
    static_optimization(StaticOptimizationProblem(model=model, motion=sine_motion(model, rate=10), jrf=jrf))
    print("\nmonsabert2018 (7 muscles, 2 DoF), palm-down, proxsuite batch:")
    for rate in (100, 10_000):
        motion = sine_motion(model, rate=rate)
        for label, limits in (("with JRF", jrf), ("no JRF", None)):
            prob = StaticOptimizationProblem(model=model, motion=motion, gravity=g, jrf=limits)
            dt, res = timed(lambda prob=prob: static_optimization(prob), 2 if rate > 1000 else 3)
            n = len(motion.t)
            print(f"  {rate:>6} Hz, {n:>6} frames, {label:8}: {dt * 1e3:8.1f} ms -> {n / dt:9.0f} frames/s "
                  f"(infeasible {int((~res.solved).sum())})")
    print("\nQP backends, 100 Hz with JRF (same problems):")
    motion = sine_motion(model, rate=100)
    prob = StaticOptimizationProblem(model=model, motion=motion, gravity=g, jrf=jrf)
    times = {}
    for solver in (ProxsuiteSolver(), ClarabelSolver(), OsqpSolver()):
        dt, res = timed(lambda s=solver: static_optimization(prob, s))
        times[type(solver).__name__] = dt
        print(f"  {type(solver).__name__:16}: {101 / dt:8.0f} frames/s, solved {int(res.solved.sum())}/101")
    if args.skip_opensim:
        return
    import opensim as osim

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        wrist6 = carpus.load_model(str(WRIST6))
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        os.chdir(tmp_path)
        t = np.linspace(0, 1, 101)
        q = np.tile(wrist6.coordinate_default, (len(t), 1))
        q[:, wrist6.coordinate("flexion")] = np.deg2rad(70) * np.sin(2 * np.pi * t)
        q_all, _ = expand_coordinates(wrist6, q)
        mot = write_table(table_from_arrays(t, {n: np.rad2deg(q_all[:, i]) for i, n in
                                                enumerate(wrist6.all_coordinate_names)}, in_degrees=True),
                          tmp_path / "task.mot")
        motion = motion_from_table(wrist6, read_table(mot))
        prob6 = StaticOptimizationProblem(model=wrist6, motion=motion, objective="activation")
        static_optimization(prob6)
        dt_c, _ = timed(lambda: static_optimization(prob6))
        so = osim.StaticOptimization()
        so.setUseModelForceSet(True)
        so.setActivationExponent(2)
        so.setUseMusclePhysiology(False)
        tool = osim.AnalyzeTool()
        tool.setModelFilename(str(WRIST6))
        tool.getAnalysisSet().cloneAndAppend(so)
        tool.setName("so")
        tool.setCoordinatesFileName(str(mot))
        tool.setInitialTime(0)
        tool.setFinalTime(1)
        tool.setLowpassCutoffFrequency(-1)
        tool.setResultsDir(str(tmp_path / "res"))
        tool.printToXML(str(tmp_path / "setup.xml"))
        run = osim.AnalyzeTool(str(tmp_path / "setup.xml"))
        t0 = time.perf_counter()
        run.run()
        dt_o = time.perf_counter() - t0
    print("\nwrist_hand_wrist6.osim (6 muscles), 101 frames, no JRF, Σa², no muscle physiology:")
    print(f"  carpus : {dt_c * 1e3:8.1f} ms -> {101 / dt_c:8.0f} frames/s")
    print(f"  OpenSim: {dt_o * 1e3:8.1f} ms -> {101 / dt_o:8.0f} frames/s (AnalyzeTool.run, incl. its setup)")
    print(f"  ratio carpus / OpenSim: {dt_o / dt_c:.0f}x")


if __name__ == "__main__":
    main()
