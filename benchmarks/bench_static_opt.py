"""Static optimisation throughput: carpus (three QP backends) vs OpenSim's StaticOptimization.

Run ``python benchmarks/bench_static_opt.py [--frames 101] [--skip-opensim] [-o FILE]``.
Prints, and writes to ``benchmarks/results/static_opt.json`` (strict JSON):

1. carpus alone, Monsabert 2018's task (FE = 70° sin 2πt, 1 s) on the built-in 7-muscle
   wrist, palm-down gravity, at 100 Hz and 10 kHz, with and without the JRF direction
   limits (OpenSim has no JRF constraint: these figures have no OpenSim counterpart);
2. the three QP backends on the 100-Hz problem with JRF;
3. the like-for-like comparison: the same task on OpenSim's 6-muscle
   ``wrist_hand_wrist6.osim``, ``--frames`` frames, no JRF, Σa², forces = a·F_max (OpenSim's
   ``UseMusclePhysiology`` off), in carpus and in OpenSim 4.6's ``AnalyzeTool`` +
   ``StaticOptimization`` in this run. OpenSim runs at its default convergence criterion
   (1e-4) and at 1e-10 (the accuracy of carpus's proxsuite default, 1e-10, and of
   tests/optimization/test_static_opensim.py); the ratio at 1e-10 is the like-for-like
   one. OpenSim's ``run()`` includes building the system from the model file; carpus is
   timed both without and with ``load_model`` + reading the motion file, and the ratio
   including them is recorded too. The largest force difference over 5-95 % of the task is
   recorded relative to each muscle's peak.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from _timing import machine, skipped, write_json  # benchmarks/ is on sys.path when a script runs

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

WRIST6 = (Path(__file__).resolve().parents[2] / "shared" / "data" / "opensim"
          / "wrist_hand_wrist6.osim")
RESULTS = Path(__file__).parent / "results" / "static_opt.json"


def timed(fn: Callable[[], Any], repeats: int = 3) -> tuple[float, Any]:
    """The shortest wall time (s) of ``repeats`` calls, and the last call's result."""
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def monsabert(repeats: int) -> tuple[dict[str, Any], dict[str, Any]]:
    """Part 1 and 2: the built-in 7-muscle wrist, with and without JRF, and the backends."""
    model = carpus.load_model("monsabert2018")
    g = gravity_vector(model, "palm-down")
    jrf = JointReactionLimits.monsabert2018()
    static_optimization(StaticOptimizationProblem(model=model, motion=sine_motion(model, rate=10),
                                                  jrf=jrf))
    print("monsabert2018 (7 muscles, 2 DoF), palm-down, proxsuite batch:")
    runs: dict[str, Any] = {}
    for rate in (100, 10_000):
        motion = sine_motion(model, rate=rate)
        for label, limits in (("jrf", jrf), ("no_jrf", None)):
            prob = StaticOptimizationProblem(model=model, motion=motion, gravity=g, jrf=limits)
            dt, res = timed(lambda prob=prob: static_optimization(prob),
                            max(1, repeats - 1) if rate > 1000 else repeats)
            n = len(motion.t)
            bad = int((~res.solved).sum())
            runs[f"{rate}Hz_{label}"] = {"rate_hz": rate, "frames": n, "jrf": limits is not None,
                                         "wall_s": dt, "frames_per_s": n / dt, "infeasible": bad}
            print(f"  {rate:>6} Hz, {n:>6} frames, {label:8}: {dt * 1e3:8.1f} ms -> "
                  f"{n / dt:9.0f} frames/s (infeasible {bad})")
    print("QP backends, 100 Hz with JRF (same problems):")
    motion = sine_motion(model, rate=100)
    prob = StaticOptimizationProblem(model=model, motion=motion, gravity=g, jrf=jrf)
    backends: dict[str, Any] = {}
    for solver in (ProxsuiteSolver(), ClarabelSolver(), OsqpSolver()):
        dt, res = timed(lambda s=solver: static_optimization(prob, s), repeats)
        n = len(motion.t)
        name = type(solver).__name__
        backends[name] = {"wall_s": dt, "frames_per_s": n / dt, "solved": int(res.solved.sum()),
                          "frames": n}
        print(f"  {name:16}: {n / dt:8.0f} frames/s, solved {int(res.solved.sum())}/{n}")
    return runs, backends


def opensim_so(osim: Any, mot: Path, out: Path, criterion: float | None,
               end: float) -> tuple[float, Any]:
    """OpenSim 4.6's StaticOptimization on ``mot``: wall time of ``run()`` and its forces."""
    so = osim.StaticOptimization()
    so.setUseModelForceSet(True)
    so.setActivationExponent(2)
    so.setUseMusclePhysiology(False)
    if criterion is not None:
        so.setConvergenceCriterion(criterion)
        so.setMaxIterations(1000)
    tool = osim.AnalyzeTool()
    tool.setModelFilename(str(WRIST6))
    tool.getAnalysisSet().cloneAndAppend(so)
    tool.setName("so")
    tool.setCoordinatesFileName(str(mot))
    tool.setInitialTime(0)
    tool.setFinalTime(end)
    tool.setLowpassCutoffFrequency(-1)
    tool.setResultsDir(str(out))
    out.mkdir(parents=True, exist_ok=True)
    tool.printToXML(str(out / "setup.xml"))
    run = osim.AnalyzeTool(str(out / "setup.xml"))
    t0 = time.perf_counter()
    run.run()
    dt = time.perf_counter() - t0
    return dt, read_table(out / "so_StaticOptimization_force.sto")


def wrist6(frames: int, repeats: int) -> dict[str, Any]:
    """Part 3: the same 6-muscle problem in carpus and in OpenSim 4.6."""
    import opensim as osim

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        model = carpus.load_model(str(WRIST6))
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        os.chdir(tmp_path)  # OpenSim writes opensim.log into the working folder
        try:
            t = np.linspace(0, 1, frames)
            q = np.tile(model.coordinate_default, (len(t), 1))
            q[:, model.coordinate("flexion")] = np.deg2rad(70) * np.sin(2 * np.pi * t)
            q_all, _ = expand_coordinates(model, q)
            mot = write_table(table_from_arrays(t, {n: np.rad2deg(q_all[:, i]) for i, n in
                                                    enumerate(model.all_coordinate_names)},
                                                in_degrees=True), tmp_path / "task.mot")
            motion = motion_from_table(model, read_table(mot))
            prob = StaticOptimizationProblem(model=model, motion=motion, objective="activation")
            static_optimization(prob)
            dt_c, ours = timed(lambda: static_optimization(prob), repeats)

            def end_to_end() -> Any:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", OsimWarning)
                    m = carpus.load_model(str(WRIST6))
                p = StaticOptimizationProblem(model=m, motion=motion_from_table(m, read_table(mot)),
                                              objective="activation")
                return static_optimization(p)

            dt_c_load, _ = timed(end_to_end, repeats)
            osim_runs: dict[str, Any] = {}
            inner = (t >= 0.05) & (t <= 0.95)
            for key, crit in (("default_1e-4", None), ("criterion_1e-10", 1e-10)):
                dt_o, ref = opensim_so(osim, mot, tmp_path / key, crit, float(t[-1]))
                worst = max(float(np.abs(ours.forces[:, model.muscle(n)] - ref.column(n))[inner].max()
                                  / ref.column(n).max()) for n in ref.labels[1:])
                osim_runs[key] = {"convergence_criterion": 1e-4 if crit is None else crit,
                                  "run_s": dt_o, "frames_per_s": frames / dt_o,
                                  "worst_force_diff_of_peak_5_95": worst,
                                  "ratio_opensim_over_carpus": dt_o / dt_c,
                                  "ratio_opensim_over_carpus_incl_load": dt_o / dt_c_load}
        finally:
            os.chdir(cwd)
    print(f"wrist_hand_wrist6.osim ({model.n_muscles} muscles), {frames} frames, no JRF, Σa², "
          f"no muscle physiology:")
    print(f"  carpus : {dt_c * 1e3:8.1f} ms -> {frames / dt_c:8.0f} frames/s "
          f"({dt_c_load * 1e3:.1f} ms with load_model + reading the motion)")
    for key, r in osim_runs.items():
        print(f"  OpenSim ({key}): {r['run_s'] * 1e3:8.1f} ms -> {r['frames_per_s']:8.0f} "
              f"frames/s (AnalyzeTool.run); ratio {r['ratio_opensim_over_carpus']:.1f}x "
              f"({r['ratio_opensim_over_carpus_incl_load']:.1f}x with carpus's load); forces "
              f"differ by {r['worst_force_diff_of_peak_5_95']:.1e} of peak over 5-95 %")
    return {"model": WRIST6.name, "muscles": model.n_muscles, "frames": frames, "jrf": False,
            "objective": "sum a^2", "muscle_physiology": False,
            "carpus": {"solver": "ProxsuiteSolver", "tolerance": ProxsuiteSolver().tolerance,
                       "wall_s": dt_c, "frames_per_s": frames / dt_c,
                       "wall_incl_load_s": dt_c_load},
            "opensim": osim_runs,
            "like_for_like": "criterion_1e-10"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=101, help="frames of the OpenSim task")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-opensim", action="store_true")
    parser.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    info = machine(baselines=("opensim",))
    print(f"python {info['python']}, {info['cpu_count']} cores, {info['platform']}, "
          f"commit {info['commit']}")
    runs, backends = monsabert(args.repeats)
    if args.skip_opensim:
        same: dict[str, Any] = skipped("--skip-opensim")
    elif not WRIST6.is_file():
        same = skipped(f"{WRIST6} not found")
    else:
        try:
            import opensim  # noqa: F401
        except ImportError as exc:
            same = skipped(f"opensim not importable: {exc}")
        else:
            same = wrist6(args.frames, args.repeats)
    info["load_average_end"] = list(os.getloadavg())
    write_json({"machine": info,
                "sizes": {"monsabert_rates_hz": [100, 10_000], "wrist6_frames": args.frames,
                          "repeats": args.repeats, "task": "FE = 70 deg sin(2 pi t), 1 s"},
                "monsabert2018": runs, "backends_100Hz_jrf": backends,
                "wrist6_vs_opensim": same}, args.output)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
