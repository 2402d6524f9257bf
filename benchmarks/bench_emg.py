"""EMG-driven pipeline benchmarks: open-loop throughput and calibration wall time.

Run: ``python benchmarks/bench_emg.py [--annealing-budget N]``. Goals (issue 7):
open-loop ≥ 100,000 frames/s (6 MTU, elastic tendon); ``fast`` calibration ≤ 10 s
on 2 trials × 6 MTU; ``annealing`` is given a budget and its objective reported.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from carpus.emg import (
    FAST_ANNEALING,
    EMGDrivenModel,
    SyntheticSettings,
    Trial,
    default_parameters,
    forward,
    synthetic_subject,
)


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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--annealing-budget", type=int, default=20000)
    args = ap.parse_args()
    sub = synthetic_subject(SyntheticSettings())
    fps = open_loop(sub)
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
    for tr in sub.trials:
        if tr not in cal:
            print(f"  held-out {tr.name} (same-model data, optimiser check): R fast {fast.score(tr):.4f}, annealing {sa.score(tr):.4f}")
    print("not identifiable (fast, SE > 10 % of range):", ", ".join(fast.not_identifiable()))


if __name__ == "__main__":
    main()
