"""EMG-driven pipeline benchmarks: open-loop throughput and calibration wall time.

Run: ``python benchmarks/bench_emg.py [--annealing-budget N] [--repeats N] [-o FILE]``.
Prints, and writes to ``benchmarks/results/emg.json`` (strict JSON). Goals (issue 7):
open-loop ≥ 100,000 frames/s (6 MTU, elastic tendon); ``fast`` calibration ≤ 10 s
on 2 trials × 6 MTU; ``annealing`` is given a budget and its objective reported.

Baselines: open-loop throughput is compared with real time at the trials' 100 Hz (no
other EMG-driven code runs here; CEINMS is C++ and not installed: recorded as skipped);
``fast`` calibration is compared with the simulated annealing of CEINMS's execution
example settings on the same trials, start and objective, in this run (like for like
except the optimiser and its evaluation budget). The held-out R are on same-model
synthetic data (the torque made by the ``forward`` being fitted): a check of the
optimiser, not of the model; the cross-model figure is the EMG calibration test's.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np
from _timing import machine, skipped, write_json  # benchmarks/ is on sys.path when a script runs

from carpus.emg import (
    FAST_ANNEALING,
    EMGDrivenModel,
    SyntheticSettings,
    Trial,
    default_parameters,
    forward,
    synthetic_subject,
)

RESULTS = Path(__file__).parent / "results" / "emg.json"


def open_loop(sub, repeats: int = 5) -> float:
    """Frames per second of forward() (EET, no stiffness) on all trials joined."""
    trials = sub.trials
    big = Trial(
        name="all", time=np.arange(sum(t.time.size for t in trials)) / 100.0, groups=trials[0].groups,
        excitation=np.concatenate([t.excitation for t in trials]),
        kinematics=dataclasses.replace(
            trials[0].kinematics,
            time=np.arange(sum(t.time.size for t in trials)) / 100.0,
            length=np.concatenate([t.kinematics.length for t in trials]),
            velocity=np.concatenate([t.kinematics.velocity for t in trials]),
            moment_arm=np.concatenate([t.kinematics.moment_arm for t in trials]),
            moment_arm_derivative=None, angle=None))
    forward(sub.truth, big, stiffness=False)
    t0 = time.perf_counter()
    for _ in range(repeats):
        forward(sub.truth, big, stiffness=False)
    return repeats * big.time.size / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--annealing-budget", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5, help="open-loop repeats")
    ap.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    info = machine(baselines=())
    sub = synthetic_subject(SyntheticSettings())
    fps = open_loop(sub, args.repeats)
    print(f"open-loop (6 MTU, EET): {fps:,.0f} frames/s  (goal >= 100,000; "
          f"{fps / 100:,.0f} x real time at 100 Hz)")
    cal = [sub.trials[3], sub.trials[4]]
    frames = sum(t.time.size for t in cal)
    init = default_parameters()
    fast = EMGDrivenModel(parameters=init).fit(cal)
    print(f"fast: objective {fast.objective_:.5g} (from {fast.initial_objective_:.5g}) in "
          f"{fast.fit_time_:.2f} s, {fast.n_evaluations_} runs, 2 trials x 6 MTU, {frames} frames "
          f"(goal <= 10 s)")
    sa = EMGDrivenModel(parameters=init, optimizer="annealing",
                        annealing=dataclasses.replace(FAST_ANNEALING,
                                                      max_evaluations=args.annealing_budget)
                        ).fit(cal)
    print(f"annealing (CEINMS execution-example settings, {args.annealing_budget} evaluations): "
          f"objective {sa.objective_:.5g} in {sa.fit_time_:.2f} s "
          f"(ratio to fast: {sa.objective_ / fast.objective_:.2f}, time ratio "
          f"{sa.fit_time_ / fast.fit_time_:.1f})")
    held = []
    for tr in sub.trials:
        if tr not in cal:
            r_fast, r_sa = float(fast.score(tr)), float(sa.score(tr))
            held.append({"trial": tr.name, "R_fast": r_fast, "R_annealing": r_sa})
            print(f"  held-out {tr.name} (same-model data, optimiser check): R fast "
                  f"{r_fast:.4f}, annealing {r_sa:.4f}")
    unident = list(fast.not_identifiable())
    print("not identifiable (fast, SE > 10 % of range):", ", ".join(unident))
    info["load_average_end"] = list(os.getloadavg())
    n_mtu = int(sub.trials[0].kinematics.length.shape[-1])
    n_groups = int(sub.trials[0].excitation.shape[-1])
    write_json({
        "machine": info,
        "sizes": {"mtu": n_mtu, "excitation_groups": n_groups, "trials": len(sub.trials),
                  "open_loop_frames": int(sum(t.time.size for t in sub.trials)),
                  "open_loop_repeats": args.repeats, "calibration_trials": [t.name for t in cal],
                  "calibration_frames": frames, "annealing_budget": args.annealing_budget,
                  "sample_rate_hz": 100, "tendon": "elastic (EET)"},
        "open_loop": {"frames_per_s": fps, "real_time_factor_at_100Hz": fps / 100,
                      "goal_frames_per_s": 100_000},
        "fast": {"fit_s": float(fast.fit_time_), "objective": float(fast.objective_),
                 "initial_objective": float(fast.initial_objective_),
                 "evaluations": int(fast.n_evaluations_), "goal_s": 10.0,
                 "not_identifiable": unident},
        "annealing": {"fit_s": float(sa.fit_time_), "objective": float(sa.objective_),
                      "max_evaluations": args.annealing_budget,
                      "settings": "CEINMS execution-example (FAST_ANNEALING)"},
        "ratios": {"annealing_over_fast_time": float(sa.fit_time_ / fast.fit_time_),
                   "annealing_over_fast_objective": float(sa.objective_ / fast.objective_)},
        "held_out_same_model": {"note": "same-model synthetic data: an optimiser check",
                                "trials": held},
        "ceinms": skipped("CEINMS (C++) is not installed here: no same-run comparison"),
    }, args.output)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
